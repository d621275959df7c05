//! The reader of a recording: its header and lines, each checked as the
//! live loop checks its inputs.

use std::io::BufRead;
use std::path::{Path, PathBuf};

use super::{Event, Header, ReadError, Recording, TickInput, ToolInput};
use crate::bounds::{self, BoundsError, Reals};
use crate::cut::ToolMode;
use crate::model::ToolShape;
use crate::rt::input::{Command, Pose};

/// A fitted run's voxel scale: the range of `rt::VOXEL_LADDER`.
const VOXEL_SCALE: Reals = Reals::closed(1.0, 3.0);

/// Lines of a recording with their numbers, for errors that name them.
struct Lines<'a> {
    file: &'a Path,
    lines: std::iter::Enumerate<std::io::Lines<std::io::BufReader<std::fs::File>>>,
    /// The last line's number (1-based).
    at: usize,
}

impl Lines<'_> {
    fn path(&self) -> PathBuf {
        self.file.to_path_buf()
    }

    /// The last line's fault `message`.
    fn malformed(&self, message: impl Into<String>) -> ReadError {
        ReadError::Malformed {
            path: self.path(),
            line: self.at,
            message: message.into(),
        }
    }

    /// The last line's value out of its range.
    fn out_of_bounds(&self, error: BoundsError) -> ReadError {
        ReadError::OutOfBounds {
            path: self.path(),
            line: self.at,
            error,
        }
    }

    fn next_line(&mut self) -> Result<Option<String>, ReadError> {
        match self.lines.next() {
            None => Ok(None),
            Some((i, l)) => {
                self.at = i + 1;
                l.map(Some).map_err(|source| ReadError::Io {
                    path: self.path(),
                    line: i + 1,
                    source,
                })
            }
        }
    }

    /// The rest of the next line, which must start with `key`.
    fn key(&mut self, key: &'static str) -> Result<String, ReadError> {
        let Some(l) = self.next_line()? else {
            return Err(ReadError::EndsBefore {
                path: self.path(),
                key,
            });
        };
        match l
            .strip_prefix(key)
            .filter(|r| r.is_empty() || r.starts_with(' '))
        {
            Some(rest) => Ok(rest.trim().to_string()),
            None => Err(ReadError::Expected {
                path: self.path(),
                line: self.at,
                key,
                found: l,
            }),
        }
    }

    /// The next line's number after `key`, in the real range `r`.
    fn real(&mut self, key: &'static str, r: Reals) -> Result<f64, ReadError> {
        let v = self.key(key)?;
        let x: f64 = v
            .parse()
            .map_err(|_| self.malformed(format!("`{key}` `{v}` is not a number")))?;
        r.check(&format!("`{key}`"), x)
            .map_err(|e| self.out_of_bounds(e))
    }
}

/// Reads a recording and checks it as the live loop checks its inputs;
/// an error names the file and line.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let f = std::fs::File::open(path).map_err(|source| ReadError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let mut r = Lines {
        file: path,
        lines: std::io::BufReader::new(f).lines().enumerate(),
        at: 0,
    };
    let mut header = read_header(&mut r)?;
    let tools = 1 + header.more_shapes.len();
    let mut events = Vec::new();
    let mut end = None;
    let mut ticks = 0u64;
    // The implicit mode's iterations from the last `i` line.
    let mut iterations = None;
    while let Some(l) = r.next_line()? {
        if end.is_some() {
            return Err(ReadError::AfterEnd {
                path: r.path(),
                line: r.at,
            });
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        let bad = || r.malformed(format!("bad line `{l}`"));
        let order = |command: bool, tick: u64| ReadError::OutOfOrder {
            path: r.path(),
            line: r.at,
            command,
            tick,
            next: ticks,
        };
        match w.as_slice() {
            ["voxel_scale", x] if events.is_empty() && header.voxel_scale == 1.0 => {
                let x: f64 = x.parse().map_err(|_| bad())?;
                header.voxel_scale = VOXEL_SCALE
                    .check("`voxel_scale`", x)
                    .map_err(|e| r.out_of_bounds(e))?;
            }
            ["c", t, c] => {
                let t: u64 = t.parse().map_err(|_| bad())?;
                if t != ticks {
                    return Err(order(true, t));
                }
                let c =
                    Command::parse(c).ok_or_else(|| r.malformed(format!("no command `{c}`")))?;
                events.push(Event::Command(t, c));
            }
            ["i", t, k] => {
                let t: u64 = t.parse().map_err(|_| bad())?;
                if t != ticks {
                    return Err(r.malformed(format!(
                        "an `i` line names the tick it comes before ({ticks}), got {t}"
                    )));
                }
                let k: u64 = k.parse().map_err(|_| bad())?;
                bounds::ITERATIONS
                    .flag("iterations", k)
                    .map_err(|e| r.out_of_bounds(e))?;
                iterations = Some(k as u32);
            }
            ["t", rest @ ..] => {
                let mut t = tick_line(rest, tools).map_err(|e| match e {
                    Fault::Bounds(e) => r.out_of_bounds(e),
                    Fault::Bad(e) => r.malformed(format!("bad line `{l}`: {e}")),
                })?;
                if t.tick != ticks {
                    return Err(order(false, t.tick));
                }
                if !t.paused {
                    t.iterations = iterations;
                }
                ticks += 1;
                events.push(Event::Tick(t));
            }
            ["end", t, h, d] => {
                end = Some((
                    t.parse().map_err(|_| bad())?,
                    u64::from_str_radix(h, 16).map_err(|_| bad())?,
                    d.parse().map_err(|_| bad())?,
                ))
            }
            _ => return Err(bad()),
        }
    }
    let Some(end) = end else {
        return Err(ReadError::NoEnd {
            path: r.path(),
            last_line: r.at,
        });
    };
    Ok(Recording {
        header,
        events,
        end,
    })
}

fn read_header(r: &mut Lines) -> Result<Header, ReadError> {
    let version = r.key("grm-recording")?;
    let (v2, v3) = match version.as_str() {
        "1" => (false, false),
        "2" => (true, false),
        "3" => (true, true),
        _ => {
            return Err(ReadError::Version {
                path: r.path(),
                line: r.at,
                version,
            });
        }
    };
    let scene = r.key("scene")?;
    if scene.is_empty() {
        return Err(r.malformed("the scene is empty"));
    }
    let scene_hash = if v2 {
        let h = r.key("scene_hash")?;
        match h.as_str() {
            "-" => None,
            _ => Some(
                u64::from_str_radix(&h, 16)
                    .map_err(|_| r.malformed(format!("`scene_hash` `{h}` is not 16 hex digits")))?,
            ),
        }
    } else {
        None
    };
    let voxel_model = match r.key("voxel_model")?.as_str() {
        "0" => false,
        "1" => true,
        v => return Err(r.malformed(format!("`voxel_model` must be 0 or 1, got `{v}`"))),
    };
    let g = r.key("gravity")?;
    let g: Vec<f64> = g
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| r.malformed(format!("`gravity` `{g}` is not three numbers")))?;
    let gravity: [f64; 3] = g
        .try_into()
        .map_err(|_| r.malformed("gravity needs three numbers"))?;
    for x in gravity {
        bounds::GRAVITY
            .check("gravity", x)
            .map_err(|e| r.out_of_bounds(e.with_unit("m/s² on each axis")))?;
    }
    let tool = r.key("tool")?;
    let shape = tool_shape(&tool).map_err(|e| match e {
        Fault::Bounds(e) => r.out_of_bounds(e),
        Fault::Bad(e) => r.malformed(e),
    })?;
    let mut more_shapes = Vec::new();
    if v3 {
        let n = r.key("tools")?;
        let n: usize = n
            .parse()
            .ok()
            .filter(|n| (2..=crate::model::TOOL_CAPACITY).contains(n))
            .ok_or_else(|| {
                r.malformed(format!(
                    "`tools` must be 2 to {} (a single tool writes version 2), got `{n}`",
                    crate::model::TOOL_CAPACITY
                ))
            })?;
        for _ in 1..n {
            let tool = r.key("tool")?;
            more_shapes.push(tool_shape(&tool).map_err(|e| match e {
                Fault::Bounds(e) => r.out_of_bounds(e),
                Fault::Bad(e) => r.malformed(e),
            })?);
        }
    }
    let clock = r.key("clock")?;
    if clock != "real" && clock != "virtual" {
        return Err(r.malformed(format!("`clock` must be real or virtual, got `{clock}`")));
    }
    let rate_hz = r.real("rate_hz", bounds::RATE_HZ)?;
    let time_scale = r.real("time_scale", bounds::TIME_SCALE)?;
    Ok(Header {
        scene: (scene != "-").then_some(scene),
        scene_hash,
        voxel_model,
        gravity,
        shape,
        more_shapes,
        clock,
        rate_hz,
        time_scale,
        voxel_scale: 1.0,
    })
}

/// What is wrong with a line's fields: a value out of its range, or
/// anything else, said.
enum Fault {
    Bounds(BoundsError),
    Bad(String),
}

impl From<String> for Fault {
    fn from(s: String) -> Fault {
        Fault::Bad(s)
    }
}

/// A `tool` line's shape, checked as a scene's.
fn tool_shape(line: &str) -> Result<ToolShape, Fault> {
    let num = |s: &str, what: &str, r: Reals| -> Result<f32, Fault> {
        let x: f64 = s
            .parse()
            .map_err(|_| format!("the {what} `{s}` is not a number"))?;
        r.check(&format!("the tool's {what}"), x)
            .map(|x| x as f32)
            .map_err(|e| Fault::Bounds(e.with_unit("m")))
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
        _ => return Err(format!("bad tool line `{line}` (sphere R, or capsule R H)").into()),
    })
}

/// A `t` line's fields after the `t`, with `tools` tools, checked as the
/// loop checks its inputs and decisions.
fn tick_line(w: &[&str], tools: usize) -> Result<TickInput, Fault> {
    let [t, s, fc, o, pz, rest @ ..] = w else {
        return Err(Fault::Bad("too few fields".into()));
    };
    let int = |s: &str, what: &str| -> Result<u64, String> {
        s.parse()
            .map_err(|_| format!("the {what} `{s}` is not a whole number"))
    };
    let paused = match *pz {
        "0" => false,
        "1" => true,
        _ => return Err(format!("`paused` must be 0 or 1, got `{pz}`").into()),
    };
    let substeps = int(s, "substeps")?;
    if paused && substeps != 0 {
        return Err(format!("a paused tick takes no steps, got {substeps}").into());
    }
    if !paused {
        bounds::SUBSTEPS
            .flag("substeps", substeps)
            .map_err(Fault::Bounds)?;
    }
    let ops = int(o, "operations")?;
    let most = bounds::BUDGET_OPS.hi as u64;
    if ops > most {
        return Err(format!("at most {most} operations in a tick, got {ops}").into());
    }
    let faces = u32::try_from(int(fc, "faces")?).map_err(|_| format!("{fc} faces"))?;
    let mut rest = rest;
    let mut tool = None;
    let mut more_tools = [None; crate::model::TOOL_CAPACITY - 1];
    for id in 0..tools {
        let (t, after) = tool_fields(rest)?;
        match id {
            0 => tool = t,
            id => more_tools[id - 1] = t,
        }
        rest = after;
    }
    if !rest.is_empty() {
        return Err(Fault::Bad(match tools {
            1 => "the tool needs a mode and 7 numbers, or `-`".into(),
            n => format!("{} fields after the {n} tools", rest.len()),
        }));
    }
    Ok(TickInput {
        tick: int(t, "tick")?,
        substeps: substeps as u32,
        faces,
        ops: ops as u32,
        paused,
        tool,
        more_tools,
        iterations: None,
    })
}

/// One tool at the start of `w`: `-`, or a mode and 7 numbers (a pose
/// the loop would take); and the fields after it.
fn tool_fields<'a, 'b>(w: &'a [&'b str]) -> Result<(Option<ToolInput>, &'a [&'b str]), Fault> {
    match w {
        ["-", after @ ..] => Ok((None, after)),
        [m, f @ ..] if f.len() >= 7 && *m != "-" => {
            let m = match *m {
                "push" => ToolMode::Push,
                "blade" => ToolMode::Blade,
                "grasp" => ToolMode::Grasp,
                _ => return Err(format!("no tool mode `{m}` (push, blade, grasp or -)").into()),
            };
            let mut x = [0f32; 7];
            for (k, s) in f[..7].iter().enumerate() {
                x[k] = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
            }
            let (p, q) = ([x[0], x[1], x[2]], [x[3], x[4], x[5], x[6]]);
            if !Pose::is_valid(&p, &q) {
                return Err(Fault::Bad(
                    "a pose that is not finite or not a unit rotation (the loop would have \
                     rejected it)"
                        .into(),
                ));
            }
            Ok((Some((m, p, q)), &f[7..]))
        }
        _ => Err(Fault::Bad(
            "the tool needs a mode and 7 numbers, or `-`".into(),
        )),
    }
}
