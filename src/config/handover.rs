//! The checked scene and trajectory handed to the loop as its own types
//! ([`crate::rt::SimScene`], [`crate::rt::Script`]): `rt` sits below
//! `config` and names neither file.

use super::Scene;
use super::trajectory::Trajectory;
use crate::cut::ToolMode;
use crate::model::ToolShape;
use crate::rt::{Script, SimScene, ToolShapeError};

impl<'a> From<&'a Scene> for SimScene<'a> {
    fn from(s: &'a Scene) -> Self {
        SimScene {
            name: &s.name,
            grid: &s.grid,
            layout: s.build_options(),
            materials: &s.materials,
            anchors: &s.anchors,
            params: s.params,
            tool: s.tool,
            tool_mode: s.tool_mode,
            more_tools: s.more_tools.iter().map(|t| t.spec).collect(),
            cut: s.cut,
            realtime: s.realtime,
        }
    }
}

impl Script for Trajectory {
    fn pose_at(&self, t: f64) -> nalgebra::Isometry3<f32> {
        Trajectory::pose_at(self, t)
    }

    fn mode(&self) -> ToolMode {
        self.mode
    }

    fn tool_shape(&self, scene_tool: ToolShape) -> Result<ToolShape, ToolShapeError> {
        Trajectory::tool_shape(self, scene_tool).map_err(|e| ToolShapeError::NeedsEdge(Box::new(e)))
    }
}
