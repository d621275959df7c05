//! Recordings: every input the loop consumed, with its tick index, and
//! the planner's decisions, so that `grm replay` steps the same model
//! through the same ticks and ends in the same state.
//!
//! The file is text, one item per line (floats in Rust's shortest
//! round-trip form, so they read back to the same bits):
//!
//! ```text
//! grm-recording 2
//! scene <spec>            # the scene as given to grm run, or `-` (default)
//! scene_hash <hex>        # the scene's content hash (Scene::content_hash)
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
//!
//! [`read`] checks what it reads as the live loop checks its inputs, and
//! names the file and line of anything else: poses finite with a unit
//! rotation ([`Pose::is_valid`]), the tool's shape, the rate, time scale
//! and gravity in the scene's ranges, substeps in range (none when
//! paused), operations within a budget, ticks one after another, and an
//! `end` line last. Version 1 (before the scene's hash) is still read,
//! with `scene_hash` `None`.

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use anyhow::{Context, bail};
use crossbeam_channel::{Receiver, Sender, bounded};

use super::input::{Command, Pose};
use crate::bounds;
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
    /// The scene's content hash (`config::Scene::content_hash`) as loaded,
    /// before the command line's overrides (`None`: a version-1
    /// recording, made before the hash was written).
    pub scene_hash: Option<u64>,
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
        writeln!(w, "grm-recording 2")?;
        writeln!(w, "scene {}", header.scene.as_deref().unwrap_or("-"))?;
        match header.scene_hash {
            Some(h) => writeln!(w, "scene_hash {h:016x}")?,
            None => writeln!(w, "scene_hash -")?,
        }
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
    /// `(ticks, state_hash, dropped)`: the end line, which every recording
    /// read has (one without is refused: its run did not finish).
    pub end: (u64, u64, u64),
}

/// Lines of a recording with their numbers, for errors that name them.
struct Lines<'a> {
    file: &'a Path,
    lines: std::iter::Enumerate<std::io::Lines<std::io::BufReader<std::fs::File>>>,
    /// The last line's number (1-based).
    at: usize,
}

impl Lines<'_> {
    /// `file:line`.
    fn here(&self) -> String {
        format!("{}:{}", self.file.display(), self.at)
    }

    fn next_line(&mut self) -> anyhow::Result<Option<String>> {
        match self.lines.next() {
            None => Ok(None),
            Some((i, l)) => {
                self.at = i + 1;
                Ok(Some(l.with_context(|| {
                    format!("{}:{}", self.file.display(), i + 1)
                })?))
            }
        }
    }

    /// The rest of the next line, which must start with `key`.
    fn key(&mut self, key: &str) -> anyhow::Result<String> {
        let Some(l) = self.next_line()? else {
            bail!("{}: ends before `{key}`", self.file.display());
        };
        let rest = l
            .strip_prefix(key)
            .filter(|r| r.is_empty() || r.starts_with(' '))
            .with_context(|| format!("{}: expected `{key}`, found `{l}`", self.here()))?;
        Ok(rest.trim().to_string())
    }

    /// The next line's number after `key`, in the real range `r`.
    fn real(&mut self, key: &str, r: bounds::Reals) -> anyhow::Result<f64> {
        let v = self.key(key)?;
        let x: f64 = v
            .parse()
            .with_context(|| format!("{}: `{key}` `{v}` is not a number", self.here()))?;
        anyhow::ensure!(
            bounds::holds_real(r, x),
            "{}: `{key}` must be in {}, got {x}",
            self.here(),
            bounds::said_real(r)
        );
        Ok(x)
    }
}

/// Reads a recording and checks it as the live loop checks its inputs;
/// an error names the file and line.
pub fn read(path: &Path) -> anyhow::Result<Recording> {
    let f = std::fs::File::open(path)
        .with_context(|| format!("cannot open the recording {}", path.display()))?;
    let mut r = Lines {
        file: path,
        lines: std::io::BufReader::new(f).lines().enumerate(),
        at: 0,
    };
    let header = read_header(&mut r)?;
    let mut events = Vec::new();
    let mut end = None;
    let mut ticks = 0u64;
    while let Some(l) = r.next_line()? {
        let here = r.here();
        if end.is_some() {
            bail!("{here}: a line after the end line");
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        let bad = || format!("{here}: bad line `{l}`");
        match w.as_slice() {
            ["c", t, c] => {
                let t: u64 = t.parse().with_context(bad)?;
                anyhow::ensure!(
                    t == ticks,
                    "{here}: a command at tick {t}, but the next tick is {ticks}"
                );
                let c = Command::parse(c).with_context(|| format!("{here}: no command `{c}`"))?;
                events.push(Event::Command(t, c));
            }
            ["t", rest @ ..] => {
                let t =
                    tick_line(rest).map_err(|e| anyhow::anyhow!("{here}: bad line `{l}`: {e}"))?;
                anyhow::ensure!(
                    t.tick == ticks,
                    "{here}: tick {} where tick {ticks} comes next (ticks follow one another \
                     from 0)",
                    t.tick
                );
                ticks += 1;
                events.push(Event::Tick(t));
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
    let Some(end) = end else {
        bail!(
            "{}: the recording has no end line (its run did not finish, or the file was cut \
             short after line {}): it cannot be checked",
            path.display(),
            r.at
        );
    };
    Ok(Recording {
        header,
        events,
        end,
    })
}

fn read_header(r: &mut Lines) -> anyhow::Result<Header> {
    let version = r.key("grm-recording")?;
    let v2 = match version.as_str() {
        "1" => false,
        "2" => true,
        _ => bail!(
            "{}: a grm recording of version {version}; this grm reads versions 1 and 2",
            r.here()
        ),
    };
    let scene = r.key("scene")?;
    anyhow::ensure!(!scene.is_empty(), "{}: the scene is empty", r.here());
    let scene_hash = if v2 {
        let h = r.key("scene_hash")?;
        match h.as_str() {
            "-" => None,
            _ => Some(u64::from_str_radix(&h, 16).with_context(|| {
                format!("{}: `scene_hash` `{h}` is not 16 hex digits", r.here())
            })?),
        }
    } else {
        None
    };
    let voxel_model = match r.key("voxel_model")?.as_str() {
        "0" => false,
        "1" => true,
        v => bail!("{}: `voxel_model` must be 0 or 1, got `{v}`", r.here()),
    };
    let g = r.key("gravity")?;
    let g: Vec<f64> = g
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: `gravity` `{g}` is not three numbers", r.here()))?;
    let gravity: [f64; 3] = g
        .try_into()
        .map_err(|_| anyhow::anyhow!("{}: gravity needs three numbers", r.here()))?;
    if let Some(x) = gravity
        .iter()
        .find(|&&x| !bounds::holds_real(bounds::GRAVITY, x))
    {
        bail!(
            "{}: gravity must be in {} m/s² on each axis, got {x}",
            r.here(),
            bounds::said_real(bounds::GRAVITY)
        );
    }
    let tool = r.key("tool")?;
    let shape = tool_shape(&tool).map_err(|e| anyhow::anyhow!("{}: {e}", r.here()))?;
    let clock = r.key("clock")?;
    anyhow::ensure!(
        clock == "real" || clock == "virtual",
        "{}: `clock` must be real or virtual, got `{clock}`",
        r.here()
    );
    let rate_hz = r.real("rate_hz", bounds::RATE_HZ)?;
    let time_scale = r.real("time_scale", bounds::TIME_SCALE)?;
    Ok(Header {
        scene: (scene != "-").then_some(scene),
        scene_hash,
        voxel_model,
        gravity,
        shape,
        clock,
        rate_hz,
        time_scale,
    })
}

/// A `tool` line's shape, checked as a scene's.
fn tool_shape(line: &str) -> Result<ToolShape, String> {
    let num = |s: &str, what: &str, r: bounds::Reals| -> Result<f32, String> {
        let x: f64 = s
            .parse()
            .map_err(|_| format!("the {what} `{s}` is not a number"))?;
        if bounds::holds_real(r, x) {
            Ok(x as f32)
        } else {
            Err(format!(
                "the tool's {what} must be in {} m, got {x}",
                bounds::said_real(r)
            ))
        }
    };
    let t: Vec<&str> = line.split_whitespace().collect();
    Ok(match t.as_slice() {
        ["sphere", r] => ToolShape::Sphere {
            radius: num(r, "radius", bounds::TOOL_RADIUS_M)?,
        },
        ["capsule", r, h] => ToolShape::Capsule {
            radius: num(r, "radius", bounds::TOOL_RADIUS_M)?,
            half_length: num(h, "half length", bounds::TOOL_HALF_LENGTH_M)?,
        },
        _ => return Err(format!("bad tool line `{line}` (sphere R, or capsule R H)")),
    })
}

/// A `t` line's fields after the `t`, checked as the loop checks its
/// inputs and decisions.
fn tick_line(w: &[&str]) -> Result<TickInput, String> {
    let [t, s, fc, o, pz, rest @ ..] = w else {
        return Err("too few fields".into());
    };
    let int = |s: &str, what: &str| -> Result<u64, String> {
        s.parse()
            .map_err(|_| format!("the {what} `{s}` is not a whole number"))
    };
    let paused = match *pz {
        "0" => false,
        "1" => true,
        _ => return Err(format!("`paused` must be 0 or 1, got `{pz}`")),
    };
    let substeps = int(s, "substeps")?;
    if paused && substeps != 0 {
        return Err(format!("a paused tick takes no steps, got {substeps}"));
    }
    if !paused && !bounds::holds(bounds::SUBSTEPS, substeps) {
        return Err(format!(
            "substeps must be in {}, got {substeps}",
            bounds::said(bounds::SUBSTEPS)
        ));
    }
    let ops = int(o, "operations")?;
    if ops > bounds::BUDGET_OPS.1 as u64 {
        return Err(format!(
            "at most {} operations in a tick, got {ops}",
            bounds::BUDGET_OPS.1
        ));
    }
    let faces = u32::try_from(int(fc, "faces")?).map_err(|_| format!("{fc} faces"))?;
    let tool = match rest {
        ["-"] => None,
        [m, f @ ..] if f.len() == 7 => {
            let m = match *m {
                "push" => ToolMode::Push,
                "blade" => ToolMode::Blade,
                "grasp" => ToolMode::Grasp,
                _ => return Err(format!("no tool mode `{m}` (push, blade, grasp or -)")),
            };
            let mut x = [0f32; 7];
            for (k, s) in f.iter().enumerate() {
                x[k] = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
            }
            let (p, q) = ([x[0], x[1], x[2]], [x[3], x[4], x[5], x[6]]);
            if !Pose::is_valid(&p, &q) {
                return Err(
                    "a pose that is not finite or not a unit rotation (the loop would have \
                     rejected it)"
                        .into(),
                );
            }
            Some((m, p, q))
        }
        _ => return Err("the tool needs a mode and 7 numbers, or `-`".into()),
    };
    Ok(TickInput {
        tick: int(t, "tick")?,
        substeps: substeps as u32,
        faces,
        ops: ops as u32,
        paused,
        tool,
    })
}
