//! Connected pieces of tissue: voxels joined through faces (the
//! 6-neighbourhood, as elements are), whatever their material. A
//! thresholded scan splits into many pieces, most of them single voxels;
//! [`VoxelGrid::filter_components`] keeps the largest or drops the small.

use super::{EMPTY, VoxelGrid};

/// Which pieces to keep. A piece is kept when it passes both rules.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ComponentRule {
    /// Keep only this many pieces, the largest first (ties: the piece
    /// whose first voxel in storage order comes first). `None`: all.
    pub keep_largest: Option<u32>,
    /// Drop every piece of fewer voxels. `None`: no minimum.
    pub min_voxels: Option<u64>,
}

/// What [`VoxelGrid::filter_components`] found and did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ComponentReport {
    /// Pieces of tissue before the rule.
    pub found: usize,
    /// Pieces kept.
    pub kept: usize,
    /// Pieces dropped (cleared to empty).
    pub dropped: usize,
    /// Voxels of the dropped pieces.
    pub voxels_dropped: u64,
    /// Voxels of the largest piece (0 when there is no tissue).
    pub largest_voxels: u64,
}

/// Not yet reached by the flood fill.
const UNSEEN: u32 = u32::MAX;

impl VoxelGrid {
    /// Labels the face-connected pieces of tissue: per voxel the piece's
    /// number (`u32::MAX` for empty voxels), and each piece's voxel count,
    /// pieces numbered in the storage order of their first voxel.
    /// Iterative (an explicit stack) and O(voxels).
    pub fn components(&self) -> (Vec<u32>, Vec<u64>) {
        let [nx, ny, nz] = self.dims.map(|d| d as usize);
        let cells = &self.cells;
        let mut id = vec![UNSEEN; cells.len()];
        let mut sizes: Vec<u64> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        let (sx, sy) = (1usize, nx);
        let sz = nx * ny;
        for start in 0..cells.len() {
            if cells[start] == EMPTY || id[start] != UNSEEN {
                continue;
            }
            let c = sizes.len() as u32;
            let mut size = 0u64;
            id[start] = c;
            stack.push(start);
            while let Some(v) = stack.pop() {
                size += 1;
                let (i, j, k) = (v % nx, (v / nx) % ny, v / sz);
                let mut visit = |w: usize| {
                    if cells[w] != EMPTY && id[w] == UNSEEN {
                        id[w] = c;
                        stack.push(w);
                    }
                };
                if i > 0 {
                    visit(v - sx);
                }
                if i + 1 < nx {
                    visit(v + sx);
                }
                if j > 0 {
                    visit(v - sy);
                }
                if j + 1 < ny {
                    visit(v + sy);
                }
                if k > 0 {
                    visit(v - sz);
                }
                if k + 1 < nz {
                    visit(v + sz);
                }
            }
            sizes.push(size);
        }
        (id, sizes)
    }

    /// Clears every piece of tissue that `rule` does not keep, and says how
    /// many pieces there were, were kept and dropped.
    pub fn filter_components(&mut self, rule: ComponentRule) -> ComponentReport {
        let (id, sizes) = self.components();
        let mut order: Vec<u32> = (0..sizes.len() as u32).collect();
        // Largest first; equal sizes in order of their first voxel.
        order.sort_by_key(|&c| (std::cmp::Reverse(sizes[c as usize]), c));
        let mut keep = vec![false; sizes.len()];
        let limit = rule.keep_largest.map_or(usize::MAX, |n| n as usize);
        let min = rule.min_voxels.unwrap_or(0);
        for (rank, &c) in order.iter().enumerate() {
            keep[c as usize] = rank < limit && sizes[c as usize] >= min;
        }
        let mut report = ComponentReport {
            found: sizes.len(),
            largest_voxels: sizes.iter().copied().max().unwrap_or(0),
            ..ComponentReport::default()
        };
        for (c, &k) in keep.iter().enumerate() {
            if k {
                report.kept += 1;
            } else {
                report.dropped += 1;
                report.voxels_dropped += sizes[c];
            }
        }
        if report.dropped > 0 {
            for (cell, &c) in self.cells.iter_mut().zip(&id) {
                if c != UNSEEN && !keep[c as usize] {
                    *cell = EMPTY;
                }
            }
        }
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two boxes joined only along an edge are two pieces: elements join
    /// through faces, not edges.
    #[test]
    fn pieces_touching_along_an_edge_are_separate() {
        let mut g = VoxelGrid::new([4, 4, 1], 1.0);
        g.set([0, 0, 0], 1);
        g.set([1, 0, 0], 2); // another material, same piece
        g.set([2, 1, 0], 1); // touches [1, 0, 0] along an edge only
        let (_, sizes) = g.components();
        assert_eq!(sizes, vec![2, 1]);
    }

    #[test]
    fn a_long_snake_is_one_piece_without_deep_recursion() {
        // 64³ with every voxel on: one piece of 262,144 voxels.
        let g = VoxelGrid::full([64, 64, 64], 1.0);
        let (_, sizes) = g.components();
        assert_eq!(sizes, vec![64 * 64 * 64]);
    }

    #[test]
    fn keep_largest_and_min_voxels_both_apply() {
        let mut g = VoxelGrid::new([10, 1, 1], 1.0);
        // Pieces of 3, 1, 2 voxels: x = 0..3, 4, 6..8.
        for x in [0, 1, 2, 4, 6, 7] {
            g.set([x, 0, 0], 1);
        }
        let mut a = g.clone();
        let r = a.filter_components(ComponentRule {
            keep_largest: Some(1),
            min_voxels: None,
        });
        assert_eq!((r.found, r.kept, r.dropped, r.voxels_dropped), (3, 1, 2, 3));
        assert_eq!(a.occupied_count(), 3);
        let mut b = g.clone();
        let r = b.filter_components(ComponentRule {
            keep_largest: None,
            min_voxels: Some(2),
        });
        assert_eq!((r.kept, r.dropped, r.voxels_dropped), (2, 1, 1));
        assert!(!b.occupied([4, 0, 0]) && b.occupied([6, 0, 0]));
        let mut c = g;
        let r = c.filter_components(ComponentRule {
            keep_largest: Some(2),
            min_voxels: Some(3),
        });
        assert_eq!((r.kept, r.dropped, r.largest_voxels), (1, 2, 3));
    }
}
