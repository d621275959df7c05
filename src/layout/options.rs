//! What a layout is built with besides the grid: the deepest level, the
//! material densities, the anchors that hold vertices fixed, and the room
//! reserved for topology change.

/// A region whose vertices are held fixed, in voxel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Anchor {
    /// `min <= p <= max` on every axis.
    Box { min: [f64; 3], max: [f64; 3] },
    /// `(p - point) · normal <= 0`, `normal` of unit length.
    HalfSpace { point: [f64; 3], normal: [f64; 3] },
}

impl Anchor {
    /// True when lattice point `p` (voxel coordinates) is held by this
    /// anchor. Points on the boundary are held.
    pub fn holds(&self, p: [f64; 3]) -> bool {
        match *self {
            Anchor::Box { min, max } => (0..3).all(|a| p[a] >= min[a] && p[a] <= max[a]),
            Anchor::HalfSpace { point, normal } => {
                (0..3).map(|a| (p[a] - point[a]) * normal[a]).sum::<f64>() <= 1e-9
            }
        }
    }
}

impl Anchor {
    /// The anchor in the voxel coordinates of a grid whose voxels are
    /// `factor` times as large (`volume::VoxelGrid::resampled`): the same
    /// physical place, with a box's bounds and an axis-aligned half-space's
    /// plane put on the coarse grid's nearest lattice plane, so that an
    /// anchor holding a face of the tissue holds the coarse tissue's face.
    pub fn scaled(&self, factor: f64) -> Anchor {
        let on_lattice = |x: f64| {
            let y = x / factor;
            if x.is_finite() { y.round() } else { y }
        };
        match *self {
            Anchor::Box { min, max } => Anchor::Box {
                min: min.map(on_lattice),
                max: max.map(on_lattice),
            },
            Anchor::HalfSpace { point, normal } => {
                let axis_aligned = normal.iter().filter(|&&n| n != 0.0).count() == 1;
                let mut p = point.map(|x| x / factor);
                if axis_aligned {
                    for a in 0..3 {
                        if normal[a] != 0.0 {
                            p[a] = on_lattice(point[a]);
                        }
                    }
                }
                Anchor::HalfSpace { point: p, normal }
            }
        }
    }
}

/// Capacity reserved at start-up, as multiples of the initial counts
/// (each in `1.0..=64.0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capacity {
    pub elements: f64,
    pub vertices: f64,
}

/// What a layout needs besides the grid.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// Deepest element level (0 gives the full voxel model).
    pub max_level: u8,
    /// Density per material index, kg/m³.
    pub densities: Vec<f64>,
    /// Vertices inside any of these are fixed.
    pub anchors: Vec<Anchor>,
    /// Room reserved for later topology change.
    pub capacity: Capacity,
}

impl BuildOptions {
    /// Deepest level `max_level`, one material of density 1000 kg/m³, no
    /// anchors, no extra capacity (for tests and generated volumes).
    pub fn plain(max_level: u8) -> Self {
        Self {
            max_level,
            densities: vec![1000.0],
            anchors: Vec::new(),
            capacity: Capacity {
                elements: 1.0,
                vertices: 1.0,
            },
        }
    }
}

/// The deepest level whose blocks fit in a grid of `dims`:
/// `floor(log2(max(dims)))`.
pub fn deepest_level(dims: [u32; 3]) -> u8 {
    let m = dims.iter().copied().max().unwrap_or(1).max(1);
    (31 - m.leading_zeros()) as u8
}
