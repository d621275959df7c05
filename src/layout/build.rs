//! Building a [`Layout`] from a voxel grid: the level field, then elements
//! and the LUT in one scan of the voxels, then corners, vertices and the
//! element-vertex lists, then masses and anchors.

use super::corners::{corner_bits, point_of_bit};
use super::groups::{NO_ELEMENT, around, face_connected, voxel_groups};
use super::levels::level_field;
use super::lut::Lut;
use super::options::BuildOptions;
use super::{ElementsAt, Layout, WHOLE, octant};
use crate::volume::{EMPTY, VoxelGrid};

/// The gradational layout of `grid`. `opts.max_level` must not exceed
/// [`super::deepest_level`] of the grid (the scene loader checks
/// this) and every material code in the grid needs a density.
pub fn build(grid: &VoxelGrid, opts: &BuildOptions) -> Layout {
    let (lam, rounds) = level_field(grid, opts.max_level);
    build_from_levels(grid, opts, lam, rounds)
}

/// The layout of `grid` for a given level field (one level per voxel,
/// x-fastest; uniform on every kept octant). Tests hand it broken fields
/// to show that the invariants catch them.
pub(super) fn build_from_levels(
    grid: &VoxelGrid,
    opts: &BuildOptions,
    lam: Vec<u8>,
    rounds: u32,
) -> Layout {
    let dims = grid.dims();
    let top = opts.max_level;
    let occupied = grid.occupied_count();
    let mut lut = Lut::new(dims, top);

    // Elements: one per level-0 voxel, one per block with kept octants.
    let guess = (occupied / 8).max(16);
    let reserve = |n: usize, f: f64| (n as f64 * f).ceil() as usize;
    let mut l = Layout {
        dims,
        voxel_size: grid.voxel_size(),
        max_level: top,
        level: Vec::with_capacity(guess),
        mask: Vec::with_capacity(guess),
        block: Vec::with_capacity(guess),
        material: Vec::with_capacity(guess),
        element_mass: Vec::with_capacity(guess),
        vert_start: Vec::new(),
        vert_list: Vec::new(),
        position: Vec::new(),
        vertex_mass: Vec::new(),
        fixed: Vec::new(),
        lut: Lut::new([0; 3], 0),
        rounds,
    };
    let voxel_volume = grid.voxel_size().powi(3);
    let cells = grid.cells();
    let [nx, ny, nz] = dims;
    let mut v = 0usize;
    for k in 0..nz {
        for j in 0..ny {
            // A run of voxels in one element along the row is looked up in
            // the LUT once; its mass and octants are added at its end.
            let mut run = Run::default();
            let mut i = 0u32;
            while i < nx {
                let c = cells[v];
                let lv = lam[v];
                if c == EMPTY || run.len == 0 || run.level != lv || run.bx != i >> lv {
                    run.flush(&mut l);
                    if c == EMPTY {
                        i += 1;
                        v += 1;
                        continue;
                    }
                    let b = [i, j, k].map(|x| x >> lv);
                    run.element = match lut.layer(lv).get(b) {
                        Some(e) => e,
                        None => {
                            let e = l.level.len() as u32;
                            l.level.push(lv);
                            l.mask.push(if lv == 0 { WHOLE } else { 0 });
                            l.block.push(b);
                            l.material.push(c - 1);
                            l.element_mass.push(0.0);
                            lut.layer_mut(lv).set(b, e);
                            e
                        }
                    };
                    run.level = lv;
                    run.bx = i >> lv;
                }
                // A kept octant is whole and of one material: its part of
                // the row is taken at once.
                let step = if lv == 0 {
                    1
                } else {
                    let h = 1u32 << (lv - 1);
                    run.mask |= 1 << octant([i, j, k], lv as u32);
                    (h - (i & (h - 1))).min(nx - i)
                };
                run.mass += opts.densities[(c - 1) as usize] * voxel_volume * step as f64;
                run.len += step as usize;
                i += step;
                v += step as usize;
            }
            run.flush(&mut l);
        }
    }
    let ne = l.level.len();
    let ecap = reserve(ne, opts.capacity.elements);
    for vec in [&mut l.level, &mut l.mask] {
        vec.reserve_exact(ecap.saturating_sub(vec.len()));
    }
    l.block.reserve_exact(ecap.saturating_sub(ne));
    l.material.reserve_exact(ecap.saturating_sub(ne));
    l.element_mass.reserve_exact(ecap.saturating_sub(ne));

    // Corners of every element mark the vertex grid.
    for e in 0..ne {
        let (lv, b) = (l.level[e] as u32, l.block[e]);
        if lv == 0 {
            for d in 0..8u32 {
                lut.set_vertex([b[0] + (d & 1), b[1] + ((d >> 1) & 1), b[2] + (d >> 2)], 0);
            }
        } else {
            let h = 1u32 << (lv - 1);
            let mut bits = corner_bits(l.mask[e]);
            while bits != 0 {
                let q = point_of_bit(bits.trailing_zeros());
                bits &= bits - 1;
                lut.set_vertex([0, 1, 2].map(|a| (b[a] << lv) + q[a] * h), 0);
            }
        }
    }
    // Number the vertices in lattice order: at each marked point, one
    // vertex per group of the voxels around it (`groups.rs`: joined through
    // faces or by one element), groups in the order of their first voxel.
    let [lx, ly, _] = lut.lattice_dims();
    let mut marked = Vec::new();
    for idx in lut.marked_points() {
        let (x, r) = (idx as u32 % lx, idx as u32 / lx);
        marked.push([x, r % ly, r / ly]);
    }
    let elements_around = |lut: &Lut, p: [u32; 3]| {
        let mut el = [NO_ELEMENT; 8];
        for d in 0..8u32 {
            let off = around(d);
            if (0..3).any(|a| p[a] < off[a] || p[a] - off[a] >= dims[a]) {
                continue;
            }
            let q = [p[0] - off[0], p[1] - off[1], p[2] - off[2]];
            let vi = grid.index(q);
            if cells[vi] != EMPTY {
                let lv = lam[vi];
                if let Some(e) = lut.layer(lv).get(q.map(|x| x >> lv)) {
                    el[d as usize] = e;
                }
            }
        }
        el
    };
    // One pass finds each vertex's elements; a counting sort by element
    // then lays them out. Almost every point has one vertex: the room
    // reserved for them is topped up if the points have more.
    l.position = Vec::with_capacity(reserve(marked.len(), opts.capacity.vertices));
    let mut found = Vec::with_capacity(marked.len() * 4);
    let mut per_vertex = Vec::with_capacity(marked.len());
    let mut count = vec![0u32; ne + 1];
    for &p in &marked {
        let el = elements_around(&lut, p);
        let occupied = (0..8).fold(0u8, |m, d| m | u8::from(el[d] != NO_ELEMENT) << d);
        let root = if face_connected(occupied) {
            [occupied.trailing_zeros() as u8; 8] // one group: most points
        } else {
            voxel_groups(&el, |_, _| true)
        };
        // The LUT's vertex grid names the first vertex at the point; the
        // others there follow it.
        lut.set_vertex(p, l.position.len() as u32);
        for g in 0..8u8 {
            if el[g as usize] == NO_ELEMENT || root[g as usize] != g {
                continue;
            }
            let mut at = ElementsAt::default();
            for d in g as usize..8 {
                if el[d] != NO_ELEMENT && root[d] == g {
                    at.push(el[d]);
                }
            }
            l.position.push(p);
            per_vertex.push(at.as_slice().len() as u8);
            for &e in at.as_slice() {
                found.push(e);
                count[e as usize + 1] += 1;
            }
        }
    }
    drop(marked);
    let nv = l.position.len();
    let vcap = reserve(nv, opts.capacity.vertices);
    l.position.reserve_exact(vcap.saturating_sub(nv));
    for e in 0..ne {
        count[e + 1] += count[e];
    }
    let mut fill = count.clone();
    let mut list = vec![0u32; count[ne] as usize];
    let mut next = found.iter();
    for (vid, &n) in per_vertex.iter().enumerate() {
        for &e in next.by_ref().take(n as usize) {
            list[fill[e as usize] as usize] = vid as u32;
            fill[e as usize] += 1;
        }
    }
    drop((found, per_vertex, fill));
    l.vert_start = count;
    drop(lam);
    l.vert_list = list;

    // Masses: each element's mass shared equally by its vertices.
    l.vertex_mass = Vec::with_capacity(vcap);
    l.vertex_mass.resize(nv, 0.0);
    for e in 0..ne {
        let vs = &l.vert_list[l.vert_start[e] as usize..l.vert_start[e + 1] as usize];
        let share = l.element_mass[e] / vs.len() as f64;
        for &v in vs {
            l.vertex_mass[v as usize] += share;
        }
    }
    l.fixed = Vec::with_capacity(vcap);
    l.fixed.extend(l.position.iter().map(|p| {
        let q = p.map(|x| x as f64);
        opts.anchors.iter().any(|a| a.holds(q))
    }));
    l.lut = lut;
    l
}

/// Consecutive voxels of a row that belong to one element.
#[derive(Default)]
struct Run {
    element: u32,
    level: u8,
    /// Block x coordinate at `level`.
    bx: u32,
    len: usize,
    mask: u8,
    /// Mass, kg.
    mass: f64,
}

impl Run {
    /// Adds the run to its element and starts it afresh.
    fn flush(&mut self, l: &mut Layout) {
        if self.len > 0 {
            let e = self.element as usize;
            l.mask[e] |= self.mask;
            l.element_mass[e] += self.mass;
        }
        *self = Run::default();
    }
}

/// The full voxel model of `grid`: every tissue voxel its own element.
pub fn build_voxel_model(grid: &VoxelGrid, opts: &BuildOptions) -> Layout {
    build(
        grid,
        &BuildOptions {
            max_level: 0,
            ..opts.clone()
        },
    )
}
