//! Solids, tested at voxel centres.

/// A solid, in voxel coordinates once a scene is loaded (in a scene file,
/// in the scene's `units`). A voxel belongs to it when the voxel's centre
/// does.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    /// Axis-aligned box `min <= p <= max`.
    Box { min: [f64; 3], max: [f64; 3] },
    /// Ball.
    Sphere { center: [f64; 3], radius: f64 },
    /// Axis-aligned ellipsoid.
    Ellipsoid { center: [f64; 3], radii: [f64; 3] },
    /// Solid cylinder from end-disc centre `a` to `b`.
    Cylinder {
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
    },
    /// Segment `a`–`b` swept by a ball.
    Capsule {
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
    },
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Shape {
    /// True when point `p` lies in the closed solid.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        match *self {
            Shape::Box { min, max } => (0..3).all(|a| p[a] >= min[a] && p[a] <= max[a]),
            Shape::Sphere { center, radius } => {
                let d = sub(p, center);
                dot(d, d) <= radius * radius
            }
            Shape::Ellipsoid { center, radii } => {
                let d = sub(p, center);
                (0..3).map(|a| (d[a] / radii[a]).powi(2)).sum::<f64>() <= 1.0
            }
            Shape::Cylinder { a, b, radius } => {
                let (ab, ap) = (sub(b, a), sub(p, a));
                let len2 = dot(ab, ab);
                let t = dot(ap, ab) / len2;
                (0.0..=1.0).contains(&t) && dot(ap, ap) - t * t * len2 <= radius * radius
            }
            Shape::Capsule { a, b, radius } => {
                let (ab, ap) = (sub(b, a), sub(p, a));
                let t = (dot(ap, ab) / dot(ab, ab)).clamp(0.0, 1.0);
                let d = sub(ap, [ab[0] * t, ab[1] * t, ab[2] * t]);
                dot(d, d) <= radius * radius
            }
        }
    }

    /// Axis-aligned bounds `[lo, hi)` in voxel coordinates.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Shape::Box { min, max } => (min, max),
            Shape::Sphere { center, radius } => {
                (center.map(|c| c - radius), center.map(|c| c + radius))
            }
            Shape::Ellipsoid { center, radii } => (
                [0, 1, 2].map(|a| center[a] - radii[a]),
                [0, 1, 2].map(|a| center[a] + radii[a]),
            ),
            Shape::Cylinder { a, b, radius } | Shape::Capsule { a, b, radius } => (
                [0, 1, 2].map(|i| a[i].min(b[i]) - radius),
                [0, 1, 2].map(|i| a[i].max(b[i]) + radius),
            ),
        }
    }

    /// The voxels whose centres may lie in the shape, clipped to a grid of
    /// `dims`: `[lo, hi)` per axis, or `None` if there are none.
    pub fn voxel_bounds(&self, dims: [u32; 3]) -> Option<([u32; 3], [u32; 3])> {
        let (lo, hi) = self.bounds();
        let mut l = [0u32; 3];
        let mut h = [0u32; 3];
        for a in 0..3 {
            // Voxel i has its centre at i + 0.5.
            let first = (lo[a] - 0.5).ceil().max(0.0);
            let last = (hi[a] - 0.5).floor().min(dims[a] as f64 - 1.0);
            if lo[a].is_nan() || hi[a].is_nan() || first > last {
                return None;
            }
            l[a] = first as u32;
            h[a] = last as u32 + 1;
        }
        Some((l, h))
    }

    /// The same shape with every coordinate and length multiplied by `s`.
    pub fn scaled(&self, s: f64) -> Shape {
        let m = |v: [f64; 3]| v.map(|x| x * s);
        match *self {
            Shape::Box { min, max } => Shape::Box {
                min: m(min),
                max: m(max),
            },
            Shape::Sphere { center, radius } => Shape::Sphere {
                center: m(center),
                radius: radius * s,
            },
            Shape::Ellipsoid { center, radii } => Shape::Ellipsoid {
                center: m(center),
                radii: m(radii),
            },
            Shape::Cylinder { a, b, radius } => Shape::Cylinder {
                a: m(a),
                b: m(b),
                radius: radius * s,
            },
            Shape::Capsule { a, b, radius } => Shape::Capsule {
                a: m(a),
                b: m(b),
                radius: radius * s,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_and_capsule_differ_at_the_ends() {
        let (a, b, radius) = ([0.0; 3], [10.0, 0.0, 0.0], 2.0);
        let cyl = Shape::Cylinder { a, b, radius };
        let cap = Shape::Capsule { a, b, radius };
        assert!(cyl.contains([5.0, 1.9, 0.0]) && cap.contains([5.0, 1.9, 0.0]));
        assert!(!cyl.contains([-1.0, 0.0, 0.0]));
        assert!(cap.contains([-1.0, 0.0, 0.0]));
        assert!(!cap.contains([-2.1, 0.0, 0.0]));
    }

    #[test]
    fn voxel_bounds_clip_to_the_grid() {
        let s = Shape::Sphere {
            center: [0.0; 3],
            radius: 3.0,
        };
        assert_eq!(s.voxel_bounds([10, 10, 10]), Some(([0; 3], [3; 3])));
        let far = Shape::Sphere {
            center: [100.0; 3],
            radius: 1.0,
        };
        assert_eq!(far.voxel_bounds([10, 10, 10]), None);
    }
}
