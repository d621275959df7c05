//! The rigid tool (paper §3.4): a sphere or capsule that pushes vertices
//! out of itself, and the reaction it feels.
//!
//! Poses are nalgebra's ([`Isometry3`]) where code reasons about them
//! (trajectories, [`Tool::posed`], [`Tool::pose`]); the tool itself keeps
//! plain arrays, the layout the SIMD kernels, the cutter and the wire
//! read.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Tools a scene may have at once (ids `0..TOOL_CAPACITY`): every
/// per-tool buffer of the step, the grasp, the cutter and the loop is
/// reserved for them when made.
pub const TOOL_CAPACITY: usize = 4;

/// What the tool does besides pushing tissue out of itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ToolMode {
    /// Pushes only.
    #[default]
    Push,
    /// Pushes, and its axis (the capsule's segment, or the sphere's
    /// centre) is a cutting edge: every connection whose dual edge the
    /// edge's path between two ticks crosses is released (`cut`).
    Blade,
    /// Holds the vertices inside it when the mode starts and carries them
    /// with its pose (it pulls): [`crate::model::Grasp`].
    Grasp,
}

/// Shape of the tool, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToolShape {
    /// Ball of `radius` around the tool's position.
    Sphere { radius: f32 },
    /// Segment of `2 · half_length` along the tool's local z axis, swept by
    /// a ball of `radius`.
    Capsule { radius: f32, half_length: f32 },
}

impl ToolShape {
    /// True for a shape with an edge a blade cuts along (a capsule's
    /// axis); a sphere has none.
    pub fn has_edge(&self) -> bool {
        matches!(self, ToolShape::Capsule { .. })
    }

    /// Radius of the swept ball.
    pub fn radius(&self) -> f32 {
        match *self {
            ToolShape::Sphere { radius } | ToolShape::Capsule { radius, .. } => radius,
        }
    }
    fn half_length(&self) -> f32 {
        match *self {
            ToolShape::Sphere { .. } => 0.0,
            ToolShape::Capsule { half_length, .. } => half_length,
        }
    }
}

/// The tool where it is now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tool {
    pub shape: ToolShape,
    /// Centre, metres, in the grid's frame (its corner at the origin).
    pub position: [f32; 3],
    /// Unit quaternion `[w, x, y, z]`, local to grid frame.
    pub orientation: [f32; 4],
}

/// What the tool feels from one step: the haptic feedback.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Feedback {
    /// Reaction force on the tool, N: minus the sum of the collision forces
    /// on the vertices.
    pub force: [f64; 3],
    /// Reaction torque on the tool about its position, N·m.
    pub torque: [f64; 3],
    /// Vertices pushed out this step.
    pub contacts: u32,
}

impl Tool {
    /// A tool at `position` with the identity orientation.
    pub fn at(shape: ToolShape, position: [f32; 3]) -> Self {
        Self {
            shape,
            position,
            orientation: [1.0, 0.0, 0.0, 0.0],
        }
    }

    /// The tool of `shape` at `pose` (its local z axis is a capsule's).
    pub fn posed(shape: ToolShape, pose: &Isometry3<f32>) -> Self {
        let (position, orientation) = pose_parts(pose);
        Self {
            shape,
            position,
            orientation,
        }
    }

    /// Where the tool is, as a pose. Its quaternion is taken as given
    /// (the loop admits unit ones only, within `rt::UNIT_TOLERANCE`).
    pub fn pose(&self) -> Isometry3<f32> {
        let [w, x, y, z] = self.orientation;
        Isometry3::from_parts(
            Translation3::from(self.position),
            UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        )
    }

    /// End points of the core segment (equal for a sphere).
    pub fn segment(&self) -> ([f32; 3], [f32; 3]) {
        // Local z axis rotated into the grid frame. nalgebra's rotation
        // of z rounds exactly as `[2(xz + wy), 2(yz − wx), 1 − 2(x² + y²)]`
        // (tests/golden_state_hash.rs holds it to that).
        let axis: [f32; 3] = (self.pose().rotation * Vector3::z()).into();
        let h = self.shape.half_length();
        let p = self.position;
        (
            [0, 1, 2].map(|i| p[i] - axis[i] * h),
            [0, 1, 2].map(|i| p[i] + axis[i] * h),
        )
    }

    /// Axis-aligned bounds of the tool.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let (a, b) = self.segment();
        let r = self.shape.radius();
        (
            [0, 1, 2].map(|i| a[i].min(b[i]) - r),
            [0, 1, 2].map(|i| a[i].max(b[i]) + r),
        )
    }
}

/// Closest point to `p` on segment `a`–`b`.
#[inline]
pub(crate) fn closest_on_segment(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    if len2 <= 0.0 {
        return a;
    }
    let t = (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1] + (p[2] - a[2]) * ab[2]) / len2)
        .clamp(0.0, 1.0);
    [a[0] + ab[0] * t, a[1] + ab[1] * t, a[2] + ab[2] * t]
}

/// The position and the `[w, x, y, z]` quaternion of a pose, as the tool,
/// the loop's inputs and the wire hold them.
pub fn pose_parts(pose: &Isometry3<f32>) -> ([f32; 3], [f32; 4]) {
    let t = pose.translation;
    let q = pose.rotation;
    ([t.x, t.y, t.z], [q.w, q.i, q.j, q.k])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The axis as it was written before nalgebra (the golden runs were
    /// recorded with it): nalgebra's rotation must round the same.
    fn axis_by_hand([w, x, y, z]: [f32; 4]) -> [f32; 3] {
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ]
    }

    #[test]
    fn the_rotated_axis_is_bit_for_bit_the_hand_written_one() {
        let shape = ToolShape::Capsule {
            radius: 0.001,
            half_length: 1.0,
        };
        // A cheap deterministic spread of quaternions, normalised in f32.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        };
        for _ in 0..100_000 {
            let q = [next(), next(), next(), next()];
            let len = q.iter().map(|x| x * x).sum::<f32>().sqrt();
            let q = q.map(|x| x / len);
            let tool = Tool {
                shape,
                position: [0.0; 3],
                orientation: q,
            };
            let (_, b) = tool.segment();
            let want = axis_by_hand(q);
            assert_eq!(b.map(f32::to_bits), want.map(f32::to_bits), "{q:?}");
        }
    }

    #[test]
    fn a_pose_round_trips_through_the_tool() {
        let t = Tool {
            shape: ToolShape::Sphere { radius: 0.002 },
            position: [0.01, -0.02, 0.03],
            orientation: [0.5, 0.5, -0.5, 0.5],
        };
        assert_eq!(Tool::posed(t.shape, &t.pose()), t);
    }
}
