//! The writer of a recording: the header, then a thread that takes the
//! loop's events from a bounded channel and writes them.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender, bounded};

use super::{EVENT_CAPACITY, Event, Header, RecordError};
use crate::cut::ToolMode;
use crate::model::ToolShape;

/// The writer thread of a recording.
pub struct Recorder {
    pub events: Sender<Event>,
    handle: JoinHandle<std::io::Result<u64>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates `path`, writes the header and starts the writer thread.
    pub fn start(path: &Path, header: &Header) -> Result<Recorder, RecordError> {
        let f = std::fs::File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mut w = BufWriter::new(f);
        write_header(&mut w, header).map_err(|source| RecordError::Write {
            path: path.to_path_buf(),
            source,
        })?;
        let (tx, rx) = bounded(EVENT_CAPACITY);
        let tools = 1 + header.more_shapes.len();
        let handle = std::thread::Builder::new()
            .name("grm-recorder".into())
            .spawn(move || write_events(w, rx, tools))
            .map_err(|source| RecordError::Spawn { source })?;
        Ok(Recorder {
            events: tx,
            handle,
            path: path.to_path_buf(),
        })
    }

    /// Waits for the writer (after the loop has sent [`Event::End`] and
    /// dropped its sender); returns the events written.
    pub fn finish(self) -> Result<u64, RecordError> {
        drop(self.events);
        let path = self.path;
        match self.handle.join() {
            Err(_) => Err(RecordError::Panicked { path }),
            Ok(written) => written.map_err(|source| RecordError::Write { path, source }),
        }
    }
}

fn write_shape(w: &mut impl Write, shape: ToolShape) -> std::io::Result<()> {
    match shape {
        ToolShape::Sphere { radius } => writeln!(w, "tool sphere {radius:?}"),
        ToolShape::Capsule {
            radius,
            half_length,
        } => writeln!(w, "tool capsule {radius:?} {half_length:?}"),
    }
}

fn write_header(w: &mut impl Write, header: &Header) -> std::io::Result<()> {
    let version = if header.more_shapes.is_empty() { 2 } else { 3 };
    writeln!(w, "grm-recording {version}")?;
    writeln!(w, "scene {}", header.scene.as_deref().unwrap_or("-"))?;
    match header.scene_hash {
        Some(h) => writeln!(w, "scene_hash {h:016x}")?,
        None => writeln!(w, "scene_hash -")?,
    }
    writeln!(w, "voxel_model {}", header.voxel_model as u8)?;
    let [gx, gy, gz] = header.gravity;
    writeln!(w, "gravity {gx:?} {gy:?} {gz:?}")?;
    write_shape(w, header.shape)?;
    if !header.more_shapes.is_empty() {
        writeln!(w, "tools {}", 1 + header.more_shapes.len())?;
        for &s in &header.more_shapes {
            write_shape(w, s)?;
        }
    }
    writeln!(w, "clock {}", header.clock)?;
    writeln!(w, "rate_hz {:?}", header.rate_hz)?;
    writeln!(w, "time_scale {:?}", header.time_scale)?;
    if header.voxel_scale != 1.0 {
        writeln!(w, "voxel_scale {:?}", header.voxel_scale)?;
    }
    Ok(())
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
/// One tool of a `t` line: ` <mode> <px> … <qz>`, or ` -`.
fn write_tool(w: &mut impl Write, tool: Option<super::ToolInput>) -> std::io::Result<()> {
    match tool {
        None => write!(w, " -"),
        Some((m, p, q)) => write!(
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
        ),
    }
}

fn write_events(
    mut w: BufWriter<std::fs::File>,
    rx: Receiver<Event>,
    tools: usize,
) -> std::io::Result<u64> {
    let mut n = 0;
    // The iterations the last `i` line gave.
    let mut iterations = None;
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
                if let Some(k) = t.iterations
                    && iterations != Some(k)
                {
                    writeln!(w, "i {} {k}", t.tick)?;
                    iterations = Some(k);
                }
                write!(
                    w,
                    "t {} {} {} {} {}",
                    t.tick, t.substeps, t.faces, t.ops, t.paused as u8
                )?;
                write_tool(&mut w, t.tool)?;
                for &more in &t.more_tools[..tools - 1] {
                    write_tool(&mut w, more)?;
                }
                writeln!(w)?;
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
