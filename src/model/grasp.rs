//! Grasping, a mode of the tool: on the first tick of the mode the free
//! vertices inside the tool are held, with their offsets in its frame;
//! every tick after they are carried with its pose (the tool pulls).
//!
//! The rotation of an offset is written out in `f32` rather than through
//! nalgebra's `UnitQuaternion`: nalgebra sums the same three terms in
//! another order, which rounds differently and would move the state hash
//! of the shipped grasping run (the `strip` row of the virtual-clock
//! table).

use super::{Feedback, Model, State, Tool, Workspace};
use crate::fixed::FixedVec;

/// Vertices a grasp may hold.
pub const GRASP_CAPACITY: usize = 4096;

/// Vertices held by a grasping tool, with their offsets in its frame.
/// Room for [`GRASP_CAPACITY`] vertices, reserved when made; a full
/// grasp holds what it has.
#[derive(Debug, Clone)]
pub struct Grasp {
    active: bool,
    held: FixedVec<(u32, [f32; 3])>,
}

impl Default for Grasp {
    fn default() -> Self {
        Self {
            active: false,
            held: FixedVec::with_capacity(GRASP_CAPACITY),
        }
    }
}

/// `v` rotated by the unit quaternion `q = [w, x, y, z]`.
fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let [w, x, y, z] = q;
    let t = [
        2.0 * (y * v[2] - z * v[1]),
        2.0 * (z * v[0] - x * v[2]),
        2.0 * (x * v[1] - y * v[0]),
    ];
    [
        v[0] + w * t[0] + (y * t[2] - z * t[1]),
        v[1] + w * t[1] + (z * t[0] - x * t[2]),
        v[2] + w * t[2] + (x * t[1] - y * t[0]),
    ]
}

/// Squared distance from `x` to the segment `[a, b]`.
fn dist2_to_segment(x: [f32; 3], a: [f32; 3], b: [f32; 3]) -> f32 {
    let ab = [0, 1, 2].map(|k| b[k] - a[k]);
    let ax = [0, 1, 2].map(|k| x[k] - a[k]);
    let l2: f32 = ab.iter().map(|v| v * v).sum();
    let t = if l2 > 0.0 {
        ((0..3).map(|k| ab[k] * ax[k]).sum::<f32>() / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (0..3).map(|k| (ax[k] - t * ab[k]).powi(2)).sum()
}

impl Grasp {
    /// True while vertices are held.
    pub fn active(&self) -> bool {
        self.active
    }

    /// Vertices held.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// The vertices held, with their offsets in the tool's frame (m).
    pub fn held_vertices(&self) -> &[(u32, [f32; 3])] {
        &self.held
    }

    /// Lets go (the tool left the mode); the next [`Grasp::hold`] takes
    /// hold anew.
    pub fn let_go(&mut self) {
        self.active = false;
    }

    /// One tick of the mode, after the model's step: takes hold on the
    /// first, carries the held vertices with the tool's pose. Returns the
    /// feedback: the elastic force on them (from `ws`). Allocates
    /// nothing.
    pub fn hold(
        &mut self,
        model: &Model,
        state: &mut State,
        ws: &Workspace,
        tool: &Tool,
    ) -> Feedback {
        let q = tool.orientation;
        let qc = [q[0], -q[1], -q[2], -q[3]];
        if !self.active {
            self.active = true;
            self.held.clear();
            let r2 = tool.shape.radius().powi(2);
            let (a, b) = tool.segment();
            for v in 0..model.vertex_count() {
                if model.is_fixed(v) {
                    continue;
                }
                let x = state.position(model, v);
                if dist2_to_segment(x, a, b) < r2 {
                    let d = [0, 1, 2].map(|k| x[k] - tool.position[k]);
                    if self.held.try_push((v as u32, rotate(qc, d))).is_err() {
                        break;
                    }
                }
            }
        }
        let dt = model.params().timestep as f32;
        let mut fb = Feedback::default();
        let f = ws.force();
        for &(v, off) in &self.held {
            let v = v as usize;
            let d = rotate(q, off);
            let rest = model.rest_position(v);
            for k in 0..3 {
                let u = tool.position[k] + d[k] - rest[k];
                state.v[k][v] = (u - state.u[k][v]) / dt;
                state.u[k][v] = u;
                fb.force[k] += f[k][v] as f64;
            }
            fb.contacts += 1;
        }
        fb
    }
}
