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
//! voxel_scale <x>         # only when the start-up fit coarsened the voxels (1 < x <= 3)
//! c <tick> <command>      # a command consumed at the start of the tick
//! i <tick> <iterations>   # the implicit mode's iterations a step from this tick on
//! t <tick> <substeps> <faces> <ops> <paused 0|1> <mode|-> <px> <py> <pz> <qw> <qx> <qy> <qz>
//! end <ticks> <state_hash hex> <events dropped>
//! ```
//!
//! A run of several tools (the scene's `tools`) writes version 3: after
//! tool 0's `tool` line, `tools <n>` and a `tool` line for each of the
//! others (ids 1 to n − 1), and every `t` line carries n tools, each
//! `<mode|-> <px> … <qz>` (or `-`) in id order. A single-tool run writes
//! version 2, as before.
//!
//! An `i` line (any version; written by runs in the implicit mode) comes
//! before the `t` line of the tick it names, at the first tick that
//! steps and wherever the count of iterations a step changes: the
//! planner trades them for time ([`crate::rt::plan::Planner::iterations`]), so
//! on the real clock they follow the machine, and replay runs the
//! recorded count instead of planning its own. A recording without `i`
//! lines (explicit modes, or one written before them) replays with the
//! planner, as the virtual clock ran it.
//!
//! `t` lines carry the tool's mode (`push`, `blade`, `grasp`, or `-` when
//! there is no tool), the pose it used, how many model steps were taken,
//! and how many faces were released and reconstruction operations done.
//!
//! [`read`] checks what it reads as the live loop checks its inputs, and
//! names the file and line of anything else: poses finite with a unit
//! rotation ([`crate::rt::Pose::is_valid`]), the tool's shape, the rate, time scale
//! and gravity in the scene's ranges, substeps in range (none when
//! paused), operations within a budget, ticks one after another, and an
//! `end` line last. Version 1 (before the scene's hash) is still read,
//! with `scene_hash` `None`.
//!
//! The writer ([`Recorder`], `write.rs`) and the reader ([`read`],
//! `read.rs`) each have their error ([`RecordError`], [`ReadError`],
//! `error.rs`); a reading error names the file and, where there is one,
//! the line.

mod error;
mod read;
mod write;

pub use error::{ReadError, RecordError};
pub use read::read;
pub use write::Recorder;

use super::input::Command;
use crate::cut::ToolMode;
use crate::model::ToolShape;

/// A tool's mode and pose (position, m; quaternion `[w, x, y, z]`) as a
/// tick used them.
pub type ToolInput = (ToolMode, [f32; 3], [f32; 4]);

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
    /// Tool 0's mode and pose, when it took part.
    pub tool: Option<ToolInput>,
    /// The same for the tools with ids 1, 2, … (`None` beyond the scene's
    /// tools).
    pub more_tools: [Option<ToolInput>; crate::model::TOOL_CAPACITY - 1],
    /// The implicit mode's iterations a step, when the tick stepped in
    /// it (`None`: paused, an explicit mode, or a recording without `i`
    /// lines).
    pub iterations: Option<u32>,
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
    /// Tool 0's shape.
    pub shape: ToolShape,
    /// The shapes of the tools with ids 1, 2, … (empty: one tool; a
    /// version-3 recording).
    pub more_shapes: Vec<ToolShape>,
    /// `"real"` or `"virtual"`.
    pub clock: String,
    pub rate_hz: f64,
    pub time_scale: f64,
    /// The multiple of the scene's voxel size the loop ran at (1: the
    /// scene's; `realtime.fit: Resolution` may coarsen it). Replay builds
    /// its loop at it (`rt::Sim::at_voxel_scale`).
    pub voxel_scale: f64,
}

/// Room for events between the loop and the writer thread.
pub const EVENT_CAPACITY: usize = 1 << 16;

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
