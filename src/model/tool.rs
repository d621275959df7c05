//! The rigid tool (paper §3.4): a sphere or capsule that pushes vertices
//! out of itself, and the reaction it feels.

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

    /// End points of the core segment (equal for a sphere).
    pub fn segment(&self) -> ([f32; 3], [f32; 3]) {
        let [w, x, y, z] = self.orientation;
        // Local z axis rotated into the grid frame.
        let axis = [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ];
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
