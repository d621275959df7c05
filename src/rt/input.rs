//! What reaches the loop from outside: commands and tool poses, through
//! bounded crossbeam channels that the loop only ever `try_recv`s.

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};

use crate::cut::ToolMode;

/// A command to the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Keep ticking at the rate, but do not step the model.
    Pause,
    /// Step again.
    Resume,
    /// Put the tissue back to rest (displacements, velocities, rotations);
    /// cuts and the refined elements stay.
    Reset,
    /// What tool 0 does; `None` takes it away.
    Tool(Option<ToolMode>),
    /// What the tool with id `.0` (1 and up; tool 0's is [`Command::Tool`])
    /// does; `None` takes it away. Refused (counted) for an id the scene
    /// lacks.
    ToolOf(u8, Option<ToolMode>),
    /// End the run (the report is still written).
    Stop,
}

impl Command {
    /// The command setting tool `tool`'s mode to `mode`: [`Command::Tool`]
    /// for tool 0, [`Command::ToolOf`] for the others.
    pub fn tool_mode(tool: u8, mode: Option<ToolMode>) -> Command {
        match tool {
            0 => Command::Tool(mode),
            t => Command::ToolOf(t, mode),
        }
    }

    /// The command's name in recordings and messages (tool `k`'s modes,
    /// `k` from 1: `tool<k>-off`, `tool<k>-push`, …).
    pub fn name(&self) -> &'static str {
        match self {
            Command::ToolOf(t, m) => {
                let mode = match m {
                    None => 0,
                    Some(ToolMode::Push) => 1,
                    Some(ToolMode::Blade) => 2,
                    Some(ToolMode::Grasp) => 3,
                };
                TOOL_OF_NAMES
                    .get(*t as usize)
                    .map_or("tool?-unknown", |n| n[mode])
            }
            Command::Pause => "pause",
            Command::Resume => "resume",
            Command::Reset => "reset",
            Command::Tool(None) => "tool-off",
            Command::Tool(Some(ToolMode::Push)) => "tool-push",
            Command::Tool(Some(ToolMode::Blade)) => "tool-blade",
            Command::Tool(Some(ToolMode::Grasp)) => "tool-grasp",
            Command::Stop => "stop",
        }
    }

    /// The command named `name` (see [`Command::name`]).
    pub fn parse(name: &str) -> Option<Command> {
        Some(match name {
            "pause" => Command::Pause,
            "resume" => Command::Resume,
            "reset" => Command::Reset,
            "tool-off" => Command::Tool(None),
            "tool-push" => Command::Tool(Some(ToolMode::Push)),
            "tool-blade" => Command::Tool(Some(ToolMode::Blade)),
            "tool-grasp" => Command::Tool(Some(ToolMode::Grasp)),
            "stop" => Command::Stop,
            _ => {
                let (t, names) = TOOL_OF_NAMES
                    .iter()
                    .enumerate()
                    .skip(1)
                    .find(|(_, n)| n.contains(&name))?;
                let k = names.iter().position(|n| *n == name)?;
                let mode = [
                    None,
                    Some(ToolMode::Push),
                    Some(ToolMode::Blade),
                    Some(ToolMode::Grasp),
                ][k];
                Command::ToolOf(t as u8, mode)
            }
        })
    }
}

/// The names of [`Command::ToolOf`] by tool id (row 0 is unused: tool 0's
/// commands are [`Command::Tool`]'s), then off, push, blade, grasp.
const TOOL_OF_NAMES: [[&str; 4]; crate::model::TOOL_CAPACITY] = [
    ["tool-off", "tool-push", "tool-blade", "tool-grasp"],
    ["tool1-off", "tool1-push", "tool1-blade", "tool1-grasp"],
    ["tool2-off", "tool2-push", "tool2-blade", "tool2-grasp"],
    ["tool3-off", "tool3-push", "tool3-blade", "tool3-grasp"],
];

/// A tool pose, metres in the grid's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Which tool it moves (its index in the scene's `tools`; 0 for the
    /// one `tool`). A pose for an id the scene lacks is refused and counted
    /// (`unknown_tool_poses`).
    pub tool: u8,
    /// Sequence number from its source.
    pub seq: u64,
    pub position: [f32; 3],
    /// Unit quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
}

/// How far a pose's quaternion may be from unit length: its squared norm
/// within this of 1.
pub const UNIT_TOLERANCE: f32 = 1e-3;

impl Pose {
    /// A pose of tool 0 numbered `seq` at `pose`.
    pub fn at(seq: u64, pose: &nalgebra::Isometry3<f32>) -> Self {
        Self::of_tool(0, seq, pose)
    }

    /// A pose of the tool with id `tool`, numbered `seq`, at `pose`.
    pub fn of_tool(tool: u8, seq: u64, pose: &nalgebra::Isometry3<f32>) -> Self {
        let (position, orientation) = crate::model::pose_parts(pose);
        Self {
            tool,
            seq,
            position,
            orientation,
        }
    }

    /// Whether a pose is one the loop takes: every coordinate finite and
    /// the rotation of unit length (within [`UNIT_TOLERANCE`]). The live
    /// loop rejects others, and a recording that holds one is refused.
    pub fn is_valid(position: &[f32; 3], orientation: &[f32; 4]) -> bool {
        let finite = position.iter().chain(orientation).all(|x| x.is_finite());
        let norm = orientation.iter().map(|x| x * x).sum::<f32>();
        finite && (norm - 1.0).abs() < UNIT_TOLERANCE
    }
}

/// Room in the command channel.
pub const COMMAND_CAPACITY: usize = 64;
/// Room in the pose channel: poses beyond it are dropped by the sender
/// (the loop only wants the latest).
pub const POSE_CAPACITY: usize = 1024;

/// The senders' end: cheap to clone, usable from any thread.
#[derive(Debug, Clone)]
pub struct Controls {
    commands: Sender<Command>,
    poses: Sender<Pose>,
}

impl Controls {
    /// Sends a command; false when the channel is full or the loop has
    /// gone.
    pub fn command(&self, c: Command) -> bool {
        self.commands.try_send(c).is_ok()
    }

    /// Sends a pose without waiting; false when it was dropped (the
    /// channel full: the loop is not reading) or the loop has gone.
    pub fn pose(&self, p: Pose) -> bool {
        !matches!(
            self.poses.try_send(p),
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_))
        )
    }
}

/// The loop's end.
#[derive(Debug)]
pub struct Inputs {
    pub(crate) commands: Receiver<Command>,
    pub(crate) poses: Receiver<Pose>,
}

impl Inputs {
    /// The next waiting command, if any. Never waits.
    pub fn next_command(&self) -> Option<Command> {
        self.commands.try_recv().ok()
    }

    /// The newest waiting pose (older ones are consumed and dropped), and
    /// how many were waiting, whatever their tool. Never waits, allocates
    /// nothing.
    pub fn latest_pose(&self) -> (Option<Pose>, u32) {
        let mut last = None;
        let mut n = 0;
        while let Ok(p) = self.poses.try_recv() {
            last = Some(p);
            n += 1;
        }
        (last, n)
    }

    /// The newest waiting pose of each tool into `latest` at its id (older
    /// ones are consumed and dropped; an id with none is left as it is);
    /// returns how many waiting poses named an id at or past
    /// `latest.len()`. Never waits, allocates nothing.
    pub fn latest_poses(&self, latest: &mut [Option<Pose>]) -> u32 {
        let mut unknown = 0;
        while let Ok(p) = self.poses.try_recv() {
            match latest.get_mut(p.tool as usize) {
                Some(slot) => *slot = Some(p),
                None => unknown += 1,
            }
        }
        unknown
    }
}

/// A connected pair of ends, with room reserved now.
pub fn channels() -> (Controls, Inputs) {
    let (ct, cr) = bounded(COMMAND_CAPACITY);
    let (pt, pr) = bounded(POSE_CAPACITY);
    (
        Controls {
            commands: ct,
            poses: pt,
        },
        Inputs {
            commands: cr,
            poses: pr,
        },
    )
}
