//! The tissue volume: an occupancy grid of cubic voxels, each empty or made
//! of one material, built from shapes or loaded from a label volume.
//!
//! Voxel `(i, j, k)` spans `[i, i+1) × [j, j+1) × [k, k+1)` in voxel
//! coordinates; lattice points (element vertices) sit at integer
//! coordinates. Storage is x-fastest: index `i + nx·(j + ny·k)`.

mod components;
mod mesh;
mod nifti;
mod shapes;

pub use components::{ComponentReport, ComponentRule};
pub use mesh::{MeshReadError, Openness, TriMesh, VOTES_INSIDE, read_mesh};
pub use nifti::{
    LabelHeader, LabelVolumeError, ScanCounts, ScanRule, read_label_header, read_label_volume,
    read_scan,
};
pub use shapes::Shape;

/// Largest grid edge, in voxels.
pub const MAX_DIM: u32 = 1024;
/// Largest number of voxels in a grid (2^26, e.g. 406³). The gradational
/// layout holds about 15 bytes per voxel; the full voxel model about 134
/// plus 37 while it is built: about 11.5 GB at this limit, within a
/// 24 GB machine.
pub const MAX_VOXELS: u64 = 1 << 26;

/// Material index of an empty voxel in [`VoxelGrid::cells`].
pub const EMPTY: u8 = 0;

/// An occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    dims: [u32; 3],
    voxel_size: f64,
    /// Per voxel: [`EMPTY`], or `1 + material index`.
    cells: Vec<u8>,
}

impl VoxelGrid {
    /// An empty grid. `dims` must be within [`MAX_DIM`] and [`MAX_VOXELS`]
    /// (the scene loader checks this before it calls here).
    pub fn new(dims: [u32; 3], voxel_size: f64) -> Self {
        let n = dims.iter().map(|&d| d as usize).product();
        Self {
            dims,
            voxel_size,
            cells: vec![EMPTY; n],
        }
    }

    /// A grid with every voxel tissue of material 0.
    pub fn full(dims: [u32; 3], voxel_size: f64) -> Self {
        let mut g = Self::new(dims, voxel_size);
        g.cells.fill(1);
        g
    }

    /// A ball `diameter` voxels across in a grid of that side, tissue of
    /// material 0.
    pub fn ball(diameter: u32, voxel_size: f64) -> Self {
        let mut g = Self::new([diameter; 3], voxel_size);
        let r = diameter as f64 / 2.0;
        g.paint(
            &Shape::Sphere {
                center: [r; 3],
                radius: r,
            },
            |_| 1,
        );
        g
    }

    /// Grid size in voxels.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// Voxel edge length in metres.
    pub fn voxel_size(&self) -> f64 {
        self.voxel_size
    }

    /// Number of voxels in the grid, occupied or not.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True when the grid has no voxel at all (never for a loaded scene).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Per-voxel material codes: [`EMPTY`] or `1 + material index`.
    pub fn cells(&self) -> &[u8] {
        &self.cells
    }

    /// Linear index of voxel `p` (which must be inside the grid).
    #[inline]
    pub fn index(&self, p: [u32; 3]) -> usize {
        let [nx, ny, _] = self.dims;
        p[0] as usize + nx as usize * (p[1] as usize + ny as usize * p[2] as usize)
    }

    /// True when `p` (possibly outside the grid) is a tissue voxel.
    #[inline]
    pub fn occupied(&self, p: [i64; 3]) -> bool {
        self.material_at(p).is_some()
    }

    /// Material index of the voxel at `p`, `None` if empty or outside.
    #[inline]
    pub fn material_at(&self, p: [i64; 3]) -> Option<u8> {
        let inside = (0..3).all(|a| p[a] >= 0 && p[a] < self.dims[a] as i64);
        if !inside {
            return None;
        }
        let c = self.cells[self.index([p[0] as u32, p[1] as u32, p[2] as u32])];
        (c != EMPTY).then(|| c - 1)
    }

    /// Sets voxel `p` (inside the grid) to [`EMPTY`] or `1 + material`.
    pub fn set(&mut self, p: [u32; 3], code: u8) {
        let i = self.index(p);
        self.cells[i] = code;
    }

    /// Number of tissue voxels.
    pub fn occupied_count(&self) -> usize {
        self.cells.iter().filter(|&&c| c != EMPTY).count()
    }

    /// The same volume at `factor` times the voxel size (`factor >= 1`):
    /// the same physical extent, `ceil(dims / factor)` voxels a side, each
    /// taking the code of the voxel of this grid its centre lies in. Works
    /// for any grid, however it was made (shapes, a scan, a mesh); material
    /// regions come along in the codes; a coarse voxel whose centre is
    /// past this grid's edge is empty. The tissue's extent on each axis
    /// stays within half a coarse voxel of this grid's.
    pub fn resampled(&self, factor: f64) -> VoxelGrid {
        assert!(
            factor.is_finite() && factor >= 1.0,
            "resampling factor {factor}"
        );
        let dims = self
            .dims
            .map(|d| ((d as f64 / factor - 1e-9).ceil() as u32).max(1));
        let mut g = VoxelGrid::new(dims, self.voxel_size * factor);
        // The voxel of this grid a coarse voxel's centre lies in (`None`
        // past this grid's edge: empty).
        let from = |i: u32, a: usize| -> Option<u32> {
            let x = ((i as f64 + 0.5) * factor).floor() as u32;
            (x < self.dims[a]).then_some(x)
        };
        for k in 0..dims[2] {
            let Some(ok) = from(k, 2) else { continue };
            for j in 0..dims[1] {
                let Some(oj) = from(j, 1) else { continue };
                for i in 0..dims[0] {
                    let Some(oi) = from(i, 0) else { continue };
                    g.set([i, j, k], self.cells[self.index([oi, oj, ok])]);
                }
            }
        }
        g
    }

    /// Applies `f` to the code of every voxel whose centre lies in `shape`.
    pub fn paint(&mut self, shape: &Shape, mut f: impl FnMut(u8) -> u8) {
        let Some((lo, hi)) = shape.voxel_bounds(self.dims) else {
            return;
        };
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    let c = [i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5];
                    if shape.contains(c) {
                        let idx = self.index([i, j, k]);
                        self.cells[idx] = f(self.cells[idx]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_of_diameter_64_spans_64_voxels() {
        let g = VoxelGrid::ball(64, 1e-3);
        let row: usize = (0..64).filter(|&i| g.occupied([i, 32, 32])).count();
        assert_eq!(row, 64);
        // Volume close to 4/3 π r³.
        let v = g.occupied_count() as f64;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 32f64.powi(3);
        assert!((v / exact - 1.0).abs() < 0.01, "{v} vs {exact}");
    }

    #[test]
    fn resampling_keeps_the_extent_and_the_codes() {
        // A 40 × 32 × 16 slab of material 0 with a region of material 1
        // in its top half.
        let mut g = VoxelGrid::full([40, 32, 16], 1e-3);
        g.paint(
            &Shape::Box {
                min: [0.0, 0.0, 8.0],
                max: [40.0, 32.0, 16.0],
            },
            |_| 2,
        );
        let h = g.resampled(2.0);
        assert_eq!(h.dims(), [20, 16, 8]);
        assert_eq!(h.voxel_size(), 2e-3);
        assert_eq!(h.occupied_count(), 20 * 16 * 8);
        assert_eq!(h.material_at([0, 0, 3]), Some(0));
        assert_eq!(h.material_at([0, 0, 4]), Some(1));
        for f in [1.25, 1.5, 3.0] {
            let h = g.resampled(f);
            let d = h.dims();
            // The last tissue voxel on each axis through the grid's
            // first row: the extent is within half a coarse voxel.
            for (a, n) in [(0, 40.0), (1, 32.0), (2, 16.0)] {
                let last = (0..d[a] as i64)
                    .filter(|&x| {
                        let mut p = [0i64; 3];
                        p[a] = x;
                        h.occupied(p)
                    })
                    .max()
                    .unwrap();
                let extent = (last + 1) as f64 * f;
                assert!((extent - n).abs() <= f / 2.0, "×{f} axis {a}: {extent} mm");
            }
        }
        assert_eq!(g.resampled(1.5).dims(), [27, 22, 11]);
        assert_eq!(g.resampled(1.0), g);
    }

    #[test]
    fn subtracting_clears_and_outside_is_empty() {
        let mut g = VoxelGrid::full([4, 4, 4], 1.0);
        let b = Shape::Box {
            min: [0.0; 3],
            max: [2.0, 4.0, 4.0],
        };
        g.paint(&b, |_| EMPTY);
        assert_eq!(g.occupied_count(), 32);
        assert!(!g.occupied([-1, 0, 0]));
        assert!(!g.occupied([0, 0, 0]));
        assert!(g.occupied([3, 3, 3]));
        assert!(!g.occupied([4, 3, 3]));
    }
}
