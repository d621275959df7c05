//! Recordings: every input the loop consumed, with its tick index, and
//! the planner's decisions, so that `grm replay` steps the same model
//! through the same ticks and ends in the same state.
//!
//! The file is text, one item per line (floats in Rust's shortest
//! round-trip form, so they read back to the same bits):
//!
//! ```text
//! grm-recording 1
//! scene <spec>            # the scene as given to grm run, or `-` (default)
//! voxel_model <0|1>
//! gravity <gx> <gy> <gz>  # m/s², as the run had it
//! tool sphere <r> | tool capsule <r> <half_length>     # metres
//! clock <real|virtual>
//! rate_hz <hz>
//! time_scale <x>
//! c <tick> <command>      # a command consumed at the start of the tick
//! t <tick> <substeps> <faces> <ops> <paused 0|1> <mode|-> <px> <py> <pz> <qw> <qx> <qy> <qz>
//! end <ticks> <state_hash hex> <events dropped>
//! ```
//!
//! `t` lines carry the tool's mode (`push`, `blade`, `grasp`, or `-` when
//! there is no tool), the pose it used, how many model steps were taken,
//! and how many faces were released and reconstruction operations done.

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use anyhow::{Context, bail};
use crossbeam_channel::{Receiver, Sender, bounded};

use super::input::Command;
use crate::cut::ToolMode;
use crate::model::ToolShape;

/// What one tick used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInput {
    pub tick: u64,
    pub substeps: u32,
    /// Faces released (replay allows exactly these).
    pub faces: u32,
    /// Reconstruction operations done (replay allows exactly these).
    pub ops: u32,
    pub paused: bool,
    /// The tool's mode and pose, when there was a tool.
    pub tool: Option<(ToolMode, [f32; 3], [f32; 4])>,
}

/// One line of a recording after its header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    Command(u64, Command),
    Tick(TickInput),
    /// The run's end: ticks done, the state's hash, events the recorder
    /// could not take.
    End {
        ticks: u64,
        state_hash: u64,
        dropped: u64,
    },
}

/// What a recording was made from.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// The scene argument (`None`: the embedded default).
    pub scene: Option<String>,
    pub voxel_model: bool,
    /// Gravity as the run had it (`--no-gravity` changes it).
    pub gravity: [f64; 3],
    pub shape: ToolShape,
    /// `"real"` or `"virtual"`.
    pub clock: String,
    pub rate_hz: f64,
    pub time_scale: f64,
}

/// Room for events between the loop and the writer thread.
pub const EVENT_CAPACITY: usize = 1 << 16;

/// The writer thread of a recording.
pub struct Recorder {
    pub events: Sender<Event>,
    handle: JoinHandle<std::io::Result<u64>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates `path`, writes the header and starts the writer thread.
    pub fn start(path: &Path, header: &Header) -> anyhow::Result<Recorder> {
        let f = std::fs::File::create(path)
            .with_context(|| format!("cannot create the recording {}", path.display()))?;
        let mut w = BufWriter::new(f);
        writeln!(w, "grm-recording 1")?;
        writeln!(w, "scene {}", header.scene.as_deref().unwrap_or("-"))?;
        writeln!(w, "voxel_model {}", header.voxel_model as u8)?;
        let [gx, gy, gz] = header.gravity;
        writeln!(w, "gravity {gx:?} {gy:?} {gz:?}")?;
        match header.shape {
            ToolShape::Sphere { radius } => writeln!(w, "tool sphere {radius:?}")?,
            ToolShape::Capsule {
                radius,
                half_length,
            } => writeln!(w, "tool capsule {radius:?} {half_length:?}")?,
        }
        writeln!(w, "clock {}", header.clock)?;
        writeln!(w, "rate_hz {:?}", header.rate_hz)?;
        writeln!(w, "time_scale {:?}", header.time_scale)?;
        let (tx, rx) = bounded(EVENT_CAPACITY);
        let handle = std::thread::Builder::new()
            .name("grm-recorder".into())
            .spawn(move || write_events(w, rx))?;
        Ok(Recorder {
            events: tx,
            handle,
            path: path.to_path_buf(),
        })
    }

    /// Waits for the writer (after the loop has sent [`Event::End`] and
    /// dropped its sender); returns the events written.
    pub fn finish(self) -> anyhow::Result<u64> {
        drop(self.events);
        let n = self
            .handle
            .join()
            .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?
            .with_context(|| format!("writing {}", self.path.display()))?;
        Ok(n)
    }
}

fn mode_name(m: ToolMode) -> &'static str {
    match m {
        ToolMode::Push => "push",
        ToolMode::Blade => "blade",
        ToolMode::Grasp => "grasp",
    }
}

/// How long the writer sleeps when it finds no event waiting.
const POLL: std::time::Duration = std::time::Duration::from_millis(2);

/// Writes events until the senders are gone. It polls (`try_recv`, then a
/// short sleep) rather than blocking in `recv`: a receiver that never
/// waits leaves the channel's waker empty, so the loop's `try_send` takes
/// no lock and makes no system call to wake it.
fn write_events(mut w: BufWriter<std::fs::File>, rx: Receiver<Event>) -> std::io::Result<u64> {
    let mut n = 0;
    loop {
        let e = match rx.try_recv() {
            Ok(e) => e,
            Err(crossbeam_channel::TryRecvError::Empty) => {
                std::thread::sleep(POLL);
                continue;
            }
            Err(crossbeam_channel::TryRecvError::Disconnected) => break,
        };
        match e {
            Event::Command(t, c) => writeln!(w, "c {t} {}", c.name())?,
            Event::Tick(t) => {
                write!(
                    w,
                    "t {} {} {} {} {}",
                    t.tick, t.substeps, t.faces, t.ops, t.paused as u8
                )?;
                match t.tool {
                    None => writeln!(w, " -")?,
                    Some((m, p, q)) => writeln!(
                        w,
                        " {} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                        mode_name(m),
                        p[0],
                        p[1],
                        p[2],
                        q[0],
                        q[1],
                        q[2],
                        q[3]
                    )?,
                }
            }
            Event::End {
                ticks,
                state_hash,
                dropped,
            } => writeln!(w, "end {ticks} {state_hash:016x} {dropped}")?,
        }
        n += 1;
    }
    w.flush()?;
    Ok(n)
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    pub header: Header,
    /// Commands and ticks, in order (the end is in `end`).
    pub events: Vec<Event>,
    /// `(ticks, state_hash, dropped)`, when the run ended cleanly.
    pub end: Option<(u64, u64, u64)>,
}

/// Reads a recording, with the line of any error.
pub fn read(path: &Path) -> anyhow::Result<Recording> {
    let f = std::fs::File::open(path)
        .with_context(|| format!("cannot open the recording {}", path.display()))?;
    let mut lines = std::io::BufReader::new(f).lines().enumerate();
    let mut next = |key: &str| -> anyhow::Result<String> {
        let (i, l) = lines
            .next()
            .with_context(|| format!("{}: ends before `{key}`", path.display()))?;
        let l = l?;
        let rest = l
            .strip_prefix(key)
            .with_context(|| format!("{}:{}: expected `{key}`", path.display(), i + 1))?;
        Ok(rest.trim().to_string())
    };
    if next("grm-recording")? != "1" {
        bail!("{}: not a version-1 grm recording", path.display());
    }
    let scene = next("scene")?;
    let voxel_model = next("voxel_model")? == "1";
    let g: Vec<f64> = next("gravity")?
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .context("gravity")?;
    let gravity: [f64; 3] = g
        .try_into()
        .map_err(|_| anyhow::anyhow!("{}: gravity needs three numbers", path.display()))?;
    let tool = next("tool")?;
    let clock = next("clock")?;
    let rate_hz: f64 = next("rate_hz")?.parse().context("rate_hz")?;
    let time_scale: f64 = next("time_scale")?.parse().context("time_scale")?;
    let rate_ok = rate_hz > 0.0 && rate_hz <= 100_000.0;
    let scale_ok = time_scale > 0.0 && time_scale <= 1000.0;
    if !rate_ok || !scale_ok {
        bail!(
            "{}: rate_hz must be in (0, 100000] and time_scale in (0, 1000], got {rate_hz} and {time_scale}",
            path.display()
        );
    }
    if !gravity.iter().all(|g| g.is_finite()) {
        bail!("{}: gravity must be finite", path.display());
    }
    let t: Vec<&str> = tool.split_whitespace().collect();
    let shape = match t.as_slice() {
        ["sphere", r] => ToolShape::Sphere { radius: r.parse()? },
        ["capsule", r, h] => ToolShape::Capsule {
            radius: r.parse()?,
            half_length: h.parse()?,
        },
        _ => bail!("{}: bad tool line `{tool}`", path.display()),
    };
    let header = Header {
        scene: (scene != "-").then_some(scene),
        voxel_model,
        gravity,
        shape,
        clock,
        rate_hz,
        time_scale,
    };
    let mut events = Vec::new();
    let mut end = None;
    for (i, l) in lines {
        let l = l?;
        let bad = || format!("{}:{}: bad line `{l}`", path.display(), i + 1);
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.as_slice() {
            ["c", t, c] => events.push(Event::Command(
                t.parse().with_context(bad)?,
                Command::parse(c).with_context(bad)?,
            )),
            ["t", t, s, fc, o, pz, rest @ ..] => {
                let tool = match rest {
                    ["-"] => None,
                    [m, f @ ..] if f.len() == 7 => {
                        let m = match *m {
                            "push" => ToolMode::Push,
                            "blade" => ToolMode::Blade,
                            "grasp" => ToolMode::Grasp,
                            _ => bail!(bad()),
                        };
                        let mut x = [0f32; 7];
                        for (k, s) in f.iter().enumerate() {
                            x[k] = s.parse().with_context(bad)?;
                        }
                        Some((m, [x[0], x[1], x[2]], [x[3], x[4], x[5], x[6]]))
                    }
                    _ => bail!(bad()),
                };
                events.push(Event::Tick(TickInput {
                    tick: t.parse().with_context(bad)?,
                    substeps: s.parse().with_context(bad)?,
                    faces: fc.parse().with_context(bad)?,
                    ops: o.parse().with_context(bad)?,
                    paused: *pz == "1",
                    tool,
                }));
            }
            ["end", t, h, d] => {
                end = Some((
                    t.parse().with_context(bad)?,
                    u64::from_str_radix(h, 16).with_context(bad)?,
                    d.parse().with_context(bad)?,
                ))
            }
            _ => bail!(bad()),
        }
    }
    Ok(Recording {
        header,
        events,
        end,
    })
}
