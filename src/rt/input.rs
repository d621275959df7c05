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
    /// What the tool does; `None` takes it away.
    Tool(Option<ToolMode>),
    /// End the run (the report is still written).
    Stop,
}

impl Command {
    /// The command's name in recordings and messages.
    pub fn name(&self) -> &'static str {
        match self {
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
            _ => return None,
        })
    }
}

/// A tool pose, metres in the grid's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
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
    /// A pose numbered `seq` at `pose`.
    pub fn at(seq: u64, pose: &nalgebra::Isometry3<f32>) -> Self {
        let (position, orientation) = crate::model::pose_parts(pose);
        Self {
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
    /// how many were waiting. Never waits, allocates nothing.
    pub fn latest_pose(&self) -> (Option<Pose>, u32) {
        let mut last = None;
        let mut n = 0;
        while let Ok(p) = self.poses.try_recv() {
            last = Some(p);
            n += 1;
        }
        (last, n)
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
