//! What a loop is made from, in the loop's own types: a scene's parts
//! ([`SimScene`]) and a scripted tool ([`Script`]). `config` turns its
//! checked scene and trajectory files into them, a layer above.

use crate::cut::{CutParams, ToolMode};
use crate::layout::{Anchor, BuildOptions};
use crate::model::{Material, Params, ToolShape};
use crate::volume::VoxelGrid;

use super::{CouplingParams, RtParams, ToolShapeError};

/// A checked scene's parts, borrowed, as [`super::Sim::new`] builds a
/// loop from them (`&config::Scene` converts into one).
#[derive(Debug, Clone)]
pub struct SimScene<'a> {
    /// The scene's name (reports; the default prefix of its services).
    pub name: &'a str,
    /// The tissue volume.
    pub grid: &'a VoxelGrid,
    /// How its layout is built: deepest level, densities, anchors, room.
    pub layout: BuildOptions,
    /// Materials by index (the grid's codes minus one).
    pub materials: &'a [Material],
    /// Vertices inside any anchor are fixed.
    pub anchors: &'a [Anchor],
    /// Step parameters of the elastic model.
    pub params: Params,
    /// Tool 0's shape, metres.
    pub tool: ToolShape,
    /// What tool 0 does at the start (a trajectory's mode overrides it).
    pub tool_mode: ToolMode,
    /// The tools with ids 1, 2, … (empty: tool 0 alone), at most
    /// [`crate::model::TOOL_CAPACITY`]` − 1`. Tool 0's coupling is
    /// `realtime.coupling`.
    pub more_tools: Vec<ToolSpec>,
    /// Cutting and reconstruction tunables.
    pub cut: CutParams,
    /// The loop's tunables and the virtual clock's costs.
    pub realtime: RtParams,
}

/// A scripted tool: poses over time and what the tool is
/// (`config::trajectory::Trajectory` is one).
pub trait Script: Send + Sync + std::fmt::Debug {
    /// The pose at `t` seconds from the start, in the grid's frame
    /// (metres).
    fn pose_at(&self, t: f64) -> nalgebra::Isometry3<f32>;
    /// What the tool does.
    fn mode(&self) -> ToolMode;
    /// The shape the tool runs with, given the scene's; an error when the
    /// mode cannot work with it (a blade needs an edge).
    fn tool_shape(&self, scene_tool: ToolShape) -> Result<ToolShape, ToolShapeError>;
}

/// A tool besides tool 0, as the loop runs it: its shape, what it does at
/// the start, and its coupling to its device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolSpec {
    /// Metres.
    pub shape: ToolShape,
    /// What it does at the start (a blade needs a capsule: `config`
    /// refuses a sphere).
    pub mode: ToolMode,
    /// Its device's virtual coupling (`None`: the tool is at its device's
    /// pose).
    pub coupling: Option<CouplingParams>,
}
