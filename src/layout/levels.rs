//! The level field: for every voxel, the level of the element that will
//! hold it.
//!
//! The layout rule (DESIGN.md, "Gradational layout") says a level-l element
//! keeps each aligned child block (side 2^(l-1)) of its 2^l block unless
//! the child is not whole or an element two or more levels lower touches
//! it through a face. Per voxel, with λ(v) the level of v's element, that
//! is the largest field such that
//!
//! 1. λ = 0 on every voxel that is not *deep* (deep: tissue whose six face
//!    neighbours are tissue of the same material) — empty space, the
//!    surface and material interfaces are level 0;
//! 2. λ(v) = m >= 1 only if v's level-(m-1) block is whole at level m:
//!    every voxel in it has λ = m ("alignment");
//! 3. |λ(u) − λ(v)| <= 1 for face neighbours ("gradation").
//!
//! Both constraints only ever lower λ and are monotone, so alternating
//! them from the top (λ = max level on deep voxels) reaches the greatest
//! field that satisfies both: each element as coarse as the rule allows.
//! Gradation is an L1 distance transform (six 1D passes, exact on the
//! grid); alignment is a min-pyramid walked top-down. A few rounds
//! suffice in practice; the count is returned for the record.

use crate::volume::{EMPTY, VoxelGrid};

/// Per-voxel levels (x-fastest, like the grid) and the number of
/// alignment/gradation rounds it took.
pub(super) fn level_field(grid: &VoxelGrid, max_level: u8) -> (Vec<u8>, u32) {
    let dims = grid.dims();
    let mut lam = deep_voxels(grid, max_level);
    if max_level == 0 {
        return (lam, 0);
    }
    let mut pyramid = Pyramid::new(dims, max_level);
    let mut rounds = 0;
    loop {
        rounds += 1;
        pyramid.align(&mut lam);
        if !lipschitz(&mut lam, dims) {
            break;
        }
    }
    (lam, rounds)
}

/// `top` on deep voxels, 0 elsewhere (empty voxels included).
fn deep_voxels(grid: &VoxelGrid, top: u8) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims().map(|d| d as usize);
    let c = grid.cells();
    let mut lam = vec![0u8; c.len()];
    if top == 0 {
        return lam;
    }
    let (sy, sz) = (nx, nx * ny);
    for k in 1..nz.saturating_sub(1) {
        for j in 1..ny.saturating_sub(1) {
            let row = j * sy + k * sz;
            for i in 1..nx.saturating_sub(1) {
                let v = row + i;
                let m = c[v];
                let deep = m != EMPTY
                    && c[v - 1] == m
                    && c[v + 1] == m
                    && c[v - sy] == m
                    && c[v + sy] == m
                    && c[v - sz] == m
                    && c[v + sz] == m;
                lam[v] = if deep { top } else { 0 };
            }
        }
    }
    lam
}

/// Enforces |λ(u) − λ(v)| <= 1 between face neighbours by lowering; true
/// if anything changed. Forward and backward passes along each axis give
/// the exact min-plus convolution with the L1 distance.
fn lipschitz(lam: &mut [u8], dims: [u32; 3]) -> bool {
    let [nx, ny, nz] = dims.map(|d| d as usize);
    let mut changed = 0u8;
    // x: along each row.
    for row in lam.chunks_exact_mut(nx) {
        for i in 1..nx {
            let lim = row[i - 1] + 1;
            changed |= (row[i] > lim) as u8;
            row[i] = row[i].min(lim);
        }
        for i in (0..nx - 1).rev() {
            let lim = row[i + 1] + 1;
            changed |= (row[i] > lim) as u8;
            row[i] = row[i].min(lim);
        }
    }
    // y and z: whole rows (planes) at a time, so the inner loop vectorises.
    changed |= sweep(lam, nx, ny, nx * ny);
    changed |= sweep(lam, nx * ny, nz, nx * ny * nz);
    changed != 0
}

/// One axis of [`lipschitz`]: `lam` is a sequence of groups of `group`
/// elements; within each chunk of `chunk` elements, `n` consecutive groups
/// are lines along the axis.
fn sweep(lam: &mut [u8], group: usize, n: usize, chunk: usize) -> u8 {
    let mut changed = 0u8;
    for c in lam.chunks_exact_mut(chunk) {
        for s in 1..n {
            let (a, b) = c.split_at_mut(s * group);
            let (prev, cur) = (&a[(s - 1) * group..], &mut b[..group]);
            for (x, &p) in cur.iter_mut().zip(prev) {
                changed |= (*x > p + 1) as u8;
                *x = (*x).min(p + 1);
            }
        }
        for s in (0..n - 1).rev() {
            let (a, b) = c.split_at_mut((s + 1) * group);
            let (cur, next) = (&mut a[s * group..], &b[..group]);
            for (x, &p) in cur.iter_mut().zip(next) {
                changed |= (*x > p + 1) as u8;
                *x = (*x).min(p + 1);
            }
        }
    }
    changed
}

/// Min-pyramid over the level field: `min[k]` (k >= 1) holds, per aligned
/// block of side 2^k, the least λ in it (0 if the block sticks out of the
/// grid). Reused across rounds.
struct Pyramid {
    dims: [u32; 3],
    top: u8,
    /// `min[k]` for k in 1..top; `min[0]` is unused (λ itself).
    min: Vec<Vec<u8>>,
    bdims: Vec<[usize; 3]>,
}

impl Pyramid {
    fn new(dims: [u32; 3], top: u8) -> Self {
        let mut min = Vec::with_capacity(top as usize);
        let mut bdims = Vec::with_capacity(top as usize);
        for k in 0..top as u32 {
            let d = dims.map(|n| n.div_ceil(1 << k) as usize);
            bdims.push(d);
            min.push(if k == 0 { Vec::new() } else { vec![0; d[0] * d[1] * d[2]] });
        }
        Self {
            dims,
            top,
            min,
            bdims,
        }
    }

    /// λ(v) := the largest m <= top such that v's level-(m−1) block has
    /// least λ >= m (0 if none). The result is uniform on kept blocks.
    fn align(&mut self, lam: &mut [u8]) {
        self.build(lam);
        let t = self.top as usize;
        let d = self.bdims[t - 1];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    self.fill(lam, t - 1, [x, y, z]);
                }
            }
        }
    }

    fn build(&mut self, lam: &[u8]) {
        let fine = |k: usize, p: [usize; 3], this: &Self| -> u8 {
            let d = this.bdims[k];
            if p[0] >= d[0] || p[1] >= d[1] || p[2] >= d[2] {
                return 0;
            }
            let idx = p[0] + d[0] * (p[1] + d[1] * p[2]);
            if k == 0 { lam[idx] } else { this.min[k][idx] }
        };
        for k in 1..self.top as usize {
            let d = self.bdims[k];
            let mut out = std::mem::take(&mut self.min[k]);
            for z in 0..d[2] {
                for y in 0..d[1] {
                    for x in 0..d[0] {
                        let mut m = u8::MAX;
                        for c in 0..8 {
                            let p = [2 * x + (c & 1), 2 * y + ((c >> 1) & 1), 2 * z + (c >> 2)];
                            m = m.min(fine(k - 1, p, self));
                        }
                        out[x + d[0] * (y + d[1] * z)] = m;
                    }
                }
            }
            self.min[k] = out;
        }
    }

    /// Decides the voxels of block `b` at level `k`: all get k + 1 if the
    /// block is whole at that level, else its children decide.
    fn fill(&self, lam: &mut [u8], k: usize, b: [usize; 3]) {
        let [nx, ny, _] = self.dims.map(|n| n as usize);
        if k == 0 {
            let v = b[0] + nx * (b[1] + ny * b[2]);
            lam[v] = lam[v].min(1);
            return;
        }
        let d = self.bdims[k];
        let least = self.min[k][b[0] + d[0] * (b[1] + d[1] * b[2])];
        if least as usize > k {
            // Whole: the block is in the grid (else its least would be 0).
            let s = 1usize << k;
            let level = (k + 1) as u8;
            for z in b[2] * s..(b[2] + 1) * s {
                for y in b[1] * s..(b[1] + 1) * s {
                    let row = nx * (y + ny * z);
                    lam[row + b[0] * s..row + (b[0] + 1) * s].fill(level);
                }
            }
            return;
        }
        let c = self.bdims[k - 1];
        for o in 0..8 {
            let p = [2 * b[0] + (o & 1), 2 * b[1] + ((o >> 1) & 1), 2 * b[2] + (o >> 2)];
            if p[0] < c[0] && p[1] < c[1] && p[2] < c[2] {
                self.fill(lam, k - 1, p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Slab through the middle of a cube: levels grow by one per voxel of
    /// depth, as far as alignment allows.
    #[test]
    fn depth_profile_of_a_cube() {
        let grid = VoxelGrid::full([16, 16, 16], 1.0);
        let (lam, _) = level_field(&grid, 4);
        let at = |i: usize| lam[i + 16 * (8 + 16 * 8)];
        let row: Vec<u8> = (0..16).map(at).collect();
        // depth 0: surface; 1: level-1 half of a 2-block; 2..3: level 2; 4..7: level 3.
        assert_eq!(row, [0, 1, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3, 2, 2, 1, 0]);
    }

    #[test]
    fn level_zero_everywhere_when_capped() {
        let grid = VoxelGrid::full([5, 6, 7], 1.0);
        let (lam, rounds) = level_field(&grid, 0);
        assert!(lam.iter().all(|&l| l == 0));
        assert_eq!(rounds, 0);
    }
}
