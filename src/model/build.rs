//! Building a [`Model`] from a layout: batches by vertex count, rest
//! shapes, element stiffness scaled to size, masses, damping, incidence,
//! and the broad-phase grid.

// Index loops over several parallel arrays (lanes, components) read
// clearer than zipped iterators in these numeric loops.
#![allow(clippy::needless_range_loop)]

use std::fmt;

use super::Material;
use super::{Batch, LANES, Model, Params, Tile};
use crate::fixed::FixedVec;
use crate::layout::Layout;

/// Why a model cannot be built.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The layout has no element.
    Empty,
    /// An element's material index has no entry in the materials.
    UnknownMaterial(u8),
    /// The per-element-vertex force buffer would need offsets beyond 32
    /// bits (a voxel model of more than about 280³ voxels).
    TooLarge,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Empty => f.write_str("the layout has no element"),
            ModelError::UnknownMaterial(m) => write!(f, "no material with index {m}"),
            ModelError::TooLarge => f.write_str(
                "the model has too many element-vertex pairs for 32-bit offsets; \
                 use the gradational layout or a smaller volume",
            ),
        }
    }
}

impl std::error::Error for ModelError {}

/// Vertices binned by rest position, for finding those near the tool.
#[derive(Debug, Clone)]
pub(crate) struct RestGrid {
    /// Cell edge, m.
    pub cell: f32,
    pub dims: [u32; 3],
    /// CSR: vertices of cell `c` are `vertices[start[c]..start[c+1]]`.
    pub start: Vec<u32>,
    pub vertices: Vec<u32>,
}

/// Cell edge of the broad-phase grid, in voxels.
const CELL_VOXELS: u32 = 4;

/// How far, in cells, [`RestGrid::cells`] widens a box on each side, so
/// that `f32` rounding never leaves out a cell the box touches.
const CELL_SLACK: f32 = 1e-3;

impl RestGrid {
    /// Bins vertices given by lattice position, in model order.
    fn new(lattice: [u32; 3], positions: &[[u32; 3]], voxel_size: f64) -> Self {
        let dims = lattice.map(|d| d.div_ceil(CELL_VOXELS));
        let cell_of = |p: [u32; 3]| {
            let c = p.map(|x| x / CELL_VOXELS);
            (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as usize
        };
        let n = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut start = vec![0u32; n + 1];
        for &p in positions {
            start[cell_of(p) + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut vertices = vec![0u32; positions.len()];
        for (v, &p) in positions.iter().enumerate() {
            let c = cell_of(p);
            vertices[fill[c] as usize] = v as u32;
            fill[c] += 1;
        }
        Self {
            cell: (CELL_VOXELS as f64 * voxel_size) as f32,
            dims,
            start,
            vertices,
        }
    }

    /// Cells overlapping the box `[lo, hi]` (metres, rest frame), as
    /// inclusive ranges per axis; `None` when the box misses the grid.
    ///
    /// Widened by [`CELL_SLACK`] of a cell on each side: vertices are
    /// binned by their integer lattice point, but a box's sides are
    /// floats, often a lattice point themselves (a tile's rest bounds),
    /// and `0.036 / 0.004` rounds to 8.999 in `f32`. Unwidened, a box
    /// ending on the top face of a 36-voxel block left that face out,
    /// and the tool went through it (issue 15, Hertz).
    pub fn cells(&self, lo: [f32; 3], hi: [f32; 3]) -> Option<([u32; 3], [u32; 3])> {
        let mut a = [0u32; 3];
        let mut b = [0u32; 3];
        for i in 0..3 {
            let l = (lo[i] / self.cell - CELL_SLACK).floor();
            let h = (hi[i] / self.cell + CELL_SLACK).floor();
            if !(h >= 0.0 && l < self.dims[i] as f32) {
                return None;
            }
            a[i] = l.max(0.0) as u32;
            b[i] = (h as u32).min(self.dims[i] - 1);
        }
        Some((a, b))
    }
}

/// Edge of a tile, voxels: elements are batched tile by tile (tiles in
/// Morton order) so that the summation of a tile's vertices finds its
/// elements' forces still in cache.
const TILE_VOXELS: u32 = 16;

/// Interleaves the bits of `t` (each below 2^10) into a Morton code.
fn morton(t: [u32; 3]) -> u32 {
    let spread = |mut x: u32| {
        x &= 0x3ff;
        x = (x | (x << 16)) & 0x030000ff;
        x = (x | (x << 8)) & 0x0300f00f;
        x = (x | (x << 4)) & 0x030c30c3;
        (x | (x << 2)) & 0x09249249
    };
    spread(t[0]) | (spread(t[1]) << 1) | (spread(t[2]) << 2)
}

impl Model {
    /// The model of `layout`, with `materials` indexed as the layout's
    /// element materials (a scene's `materials`).
    pub fn new(
        layout: &Layout,
        materials: &[Material],
        params: Params,
    ) -> Result<Self, ModelError> {
        let ne = layout.element_count();
        if ne == 0 {
            return Err(ModelError::Empty);
        }
        let nv = layout.vertex_count();
        let h = layout.voxel_size();
        // Room for topology change, from the layout's reserved capacity:
        // new vertices, and for new elements batches and slots (a new
        // element has 8 vertices at level 0, rarely more than 12 on
        // average with rebuilt parents, and shares its batch).
        let nv_cap = layout.vertex_capacity().max(nv);
        let extra = layout.element_capacity().saturating_sub(ne);
        let dummy = nv_cap as u32;

        // Elements by (tile, vertex count), layout order within.
        let tile_of = |e: u32| {
            let l = layout.level(e) as u32;
            morton(layout.block(e).map(|b| (b << l) / TILE_VOXELS))
        };
        let mut order: Vec<(u32, usize, u32)> = (0..ne as u32)
            .map(|e| (tile_of(e), layout.vertices(e).len(), e))
            .collect();
        order.sort_unstable();
        let mut batches = Vec::new();
        let mut lanes: Vec<[u32; LANES]> = Vec::new();
        let mut tiles: Vec<Tile> = Vec::new();
        let mut slot0 = 0u32;
        let mut i = 0;
        while i < order.len() {
            let (tile, n, _) = order[i];
            if tiles.last().is_none_or(|t| t.key != tile) {
                tiles.push(Tile {
                    key: tile,
                    batches: (batches.len() as u32, batches.len() as u32),
                    vertices: (0, 0),
                });
            }
            let mut lane = [u32::MAX; LANES];
            let mut l = 0;
            while l < LANES && i < order.len() && order[i].0 == tile && order[i].1 == n {
                lane[l] = order[i].2;
                l += 1;
                i += 1;
            }
            batches.push(Batch { n: n as u32, slot0 });
            lanes.push(lane);
            tiles.last_mut().unwrap().batches.1 = batches.len() as u32;
            slot0 += n as u32;
        }
        let slots = slot0 as usize;
        let nb = batches.len();
        let slot_cap = slots + extra * NEW_SLOTS;
        let batch_cap = nb + extra.div_ceil(NEW_PER_BATCH) + MAX_OPEN_N;
        if slot_cap as u64 * 3 * LANES as u64 >= u32::MAX as u64 {
            return Err(ModelError::TooLarge);
        }

        // Vertices by the tile of the last batch that touches them: the
        // summation of a tile's vertices runs right after its elements.
        // One pass over the elements' vertices: the last batch at each
        // vertex, and how many elements it has (its incidence count).
        let mut last = vec![0u32; nv];
        let mut degree = vec![0u32; nv];
        for (b, lane) in lanes.iter().enumerate() {
            for &e in lane.iter().filter(|&&e| e != u32::MAX) {
                for &v in layout.vertices(e) {
                    last[v as usize] = last[v as usize].max(b as u32);
                    degree[v as usize] += 1;
                }
            }
        }
        let mut tile_of_batch = vec![0u32; nb];
        for (t, tile) in tiles.iter().enumerate() {
            for b in tile.batches.0..tile.batches.1 {
                tile_of_batch[b as usize] = t as u32;
            }
        }
        let mut vorder: Vec<u32> = (0..nv as u32).collect();
        // Within a tile, by the number of elements at the vertex: the
        // summation's inner loop then runs the same length many times in a
        // row, and its exit branch is predicted.
        vorder.sort_by_key(|&v| {
            (
                tile_of_batch[last[v as usize] as usize],
                degree[v as usize],
                v,
            )
        });
        let mut model_of = vec![0u32; nv];
        for (mv, &v) in vorder.iter().enumerate() {
            model_of[v as usize] = mv as u32;
        }
        let mut start = 0u32;
        for (t, tile) in tiles.iter_mut().enumerate() {
            let end = start
                + vorder[start as usize..]
                    .iter()
                    .take_while(|&&v| tile_of_batch[last[v as usize] as usize] == t as u32)
                    .count() as u32;
            tile.vertices = (start, end);
            start = end;
        }

        let positions: Vec<[u32; 3]> = vorder.iter().map(|&v| layout.position(v)).collect();
        let mut slot_batch = vec![u32::MAX; slot_cap];
        for (b, batch) in batches.iter().enumerate() {
            let s0 = batch.slot0 as usize;
            slot_batch[s0..s0 + batch.n as usize].fill(b as u32);
        }
        let layout_vertex = FixedVec::from_vec(vorder.clone(), nv_cap);
        let vn = nv_cap + 1;
        let mut m = Model {
            params,
            voxel_size: h,
            nv,
            static_nv: nv,
            nv_cap,
            static_batches: nb,
            batch_cap,
            slot_cap,
            slots_used: slots,
            slot_batch,
            lane_damping: vec![0.0; batch_cap * LANES],
            open_by_n: vec![u32::MAX; MAX_OPEN_N],
            open_links: vec![(u32::MAX, u32::MAX); batch_cap],
            is_open: vec![false; batch_cap],
            deferred: FixedVec::with_capacity(nv_cap),
            is_deferred: vec![false; vn],
            elements: ne,
            rest: [vec![0.0; vn], vec![0.0; vn], vec![0.0; vn]],
            mass: vec![0.0; vn],
            inv_mass: vec![0.0; vn],
            free: vec![0.0; vn],
            damp: vec![1.0; vn],
            damping: vec![0.0; vn],
            batches: FixedVec::from_vec(batches, batch_cap),
            tile_rest: Vec::new(),
            tiles,
            idx: vec![dummy; slot_cap * LANES],
            offset: vec![0; slot_cap * 3 * LANES],
            centre: vec![0.0; batch_cap * 3 * LANES],
            arest: vec![0.0; batch_cap * 6 * LANES],
            arest_inv: vec![0.0; batch_cap * 9 * LANES],
            anisotropic: vec![false; batch_cap * LANES],
            rest_g: vec![0.0; slot_cap * 3 * LANES],
            rest_gn: vec![0.0; slot_cap * LANES],
            g_most: vec![0.0; batch_cap * LANES],
            g_sum: vec![0.0; batch_cap * LANES],
            stiffness: vec![0.0; batch_cap * LANES],
            poisson: vec![0.0; batch_cap * LANES],
            element_mass: vec![0.0; batch_cap * LANES],
            scale: vec![0.0; batch_cap * LANES],
            lane_element: vec![u32::MAX; batch_cap * LANES],
            inc_start: Vec::new(),
            inc_end: Vec::new(),
            inc_room: Vec::new(),
            inc: FixedVec::default(),
            layout_vertex,
            grid: RestGrid::new(layout.lut().lattice_dims(), &positions, h),
        };
        // Lanes not yet used are padding: an identity `Σ R0 R0ᵀ` keeps
        // their rotation defined.
        for b in nb..batch_cap {
            for d in 0..3 {
                m.arest[(b * 6 + d) * LANES..(b * 6 + d + 1) * LANES].fill(1.0);
            }
        }
        for (mv, &v) in vorder.iter().enumerate() {
            let p = layout.position(v);
            for c in 0..3 {
                m.rest[c][mv] = (p[c] as f64 * h) as f32;
            }
            let mass = layout.vertex_mass(v);
            m.mass[mv] = mass as f32;
            if !layout.is_fixed(v) && mass > 0.0 {
                m.inv_mass[mv] = (1.0 / mass) as f32;
                m.free[mv] = 1.0;
            }
        }

        m.tile_rest = m
            .tiles
            .iter()
            .map(|t| {
                let mut b = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                for v in t.vertices.0 as usize..t.vertices.1 as usize {
                    for c in 0..3 {
                        b.0[c] = b.0[c].min(m.rest[c][v]);
                        b.1[c] = b.1[c].max(m.rest[c][v]);
                    }
                }
                b
            })
            .collect();
        let hf = h as f32;
        let mut damping_sum = vec![0f64; nv];
        let mut count = vec![0u32; nv + 1];
        for (v, &d) in degree.iter().enumerate() {
            count[model_of[v] as usize + 1] = d;
        }
        for (b, lane) in lanes.iter().enumerate() {
            let batch = m.batches[b];
            let n = batch.n as usize;
            for (l, &e) in lane.iter().enumerate() {
                let bl = b * LANES + l;
                // Padding lanes: dummy vertex, zero offsets, identity Arest
                // so the rotation stays well defined; scale 0.
                if e == u32::MAX {
                    for d in 0..3 {
                        m.arest[(b * 6 + d) * LANES + l] = 1.0;
                    }
                    continue;
                }
                m.lane_element[bl] = e;
                let mat = materials
                    .get(layout.material(e) as usize)
                    .ok_or(ModelError::UnknownMaterial(layout.material(e)))?;
                m.lane_damping[bl] = mat.damping_rate() as f32;
                let vs = layout.vertices(e);
                let lv = layout.level(e) as u32;
                let origin = layout.block(e).map(|x| x << lv);
                let offs: Vec<[u16; 3]> = vs
                    .iter()
                    .map(|&v| {
                        let p = layout.position(v);
                        [0, 1, 2].map(|c| (p[c] - origin[c]) as u16)
                    })
                    .collect();
                let centre = [0, 1, 2]
                    .map(|c| (offs.iter().map(|o| o[c] as f64).sum::<f64>() / n as f64) as f32);
                for c in 0..3 {
                    m.centre[(b * 3 + c) * LANES + l] = centre[c];
                }
                let mut a = [0f64; 6];
                let mut spread = 0f64;
                for (i, (&v, o)) in vs.iter().zip(&offs).enumerate() {
                    let slot = batch.slot0 as usize + i;
                    m.idx[slot * LANES + l] = model_of[v as usize];
                    // The kernels compute R0 exactly so: (offset − centre)·h
                    // in single precision, so Arest matches to the bit.
                    let r = [0, 1, 2].map(|c| rest_offset(o[c], centre[c], hf) as f64);
                    for c in 0..3 {
                        m.offset[(slot * 3 + c) * LANES + l] = o[c];
                    }
                    add_moment(&mut a, &mut spread, r, h);
                }
                for (d, x) in a.iter().enumerate() {
                    m.arest[(b * 6 + d) * LANES + l] = *x as f32;
                }
                // Uniform strain ε stores ½ k_e ε² Σ|R0|² in the element and
                // ½ E V ε² in a continuum: k_e = E V / Σ|R0|², with E fixed
                // by a single voxel (V = 1, Σ|R0|² = 6 voxel²) having
                // k = E h / 6 (spread is in voxel²).
                let voxels = layout.element_voxels(e) as f64;
                m.stiffness[bl] = (mat.voxel_stiffness(h) * 6.0 * voxels / spread) as f32;
                m.poisson[bl] = mat.poisson as f32;
                let me = layout.element_mass(e);
                m.element_mass[bl] = me as f32;
                for &v in vs {
                    damping_sum[model_of[v as usize] as usize] +=
                        me / n as f64 * mat.damping_rate();
                }
            }
        }
        for mv in 0..nv {
            let mass = m.mass[mv] as f64;
            if mass > 0.0 {
                m.damping[mv] = (damping_sum[mv] / mass) as f32;
            }
        }

        // Incidence: for each vertex, where its forces are in the buffer.
        for v in 0..nv {
            count[v + 1] += count[v];
        }
        let mut fill = count.clone();
        let n_inc = count[nv] as usize;
        let mut inc =
            FixedVec::with_capacity(n_inc + (slot_cap - slots) * LANES + 4 * (nv_cap - nv));
        inc.try_resize(n_inc, 0u32)
            .expect("within the room just reserved");
        for (b, batch) in m.batches.iter().enumerate() {
            for i in 0..batch.n as usize {
                let slot = batch.slot0 as usize + i;
                for l in 0..LANES {
                    if m.lane_element[b * LANES + l] == u32::MAX {
                        continue;
                    }
                    let v = m.idx[slot * LANES + l] as usize;
                    inc[fill[v] as usize] = (slot * 3 * LANES + l) as u32;
                    fill[v] += 1;
                }
            }
        }
        let total = count[nv];
        count.resize(vn, total);
        m.inc_end = count[1..].to_vec();
        m.inc_end.push(total);
        m.inc_room = m.inc_end.clone();
        m.inc_start = count;
        m.inc = inc;
        for b in 0..batch_cap {
            for l in 0..LANES {
                super::implicit::refresh_lane(&mut m, b, l);
            }
        }
        m.set_params(params);
        Ok(m)
    }
}

/// Slots reserved per element of the layout's extra element capacity:
/// a slot is one vertex of eight lanes, so this covers elements of 12
/// vertices in batches half full.
const NEW_SLOTS: usize = 3;
/// Elements per made batch assumed in reserving batches (lanes are
/// shared by elements of one vertex count).
const NEW_PER_BATCH: usize = 4;
/// Vertex counts a made element may have: `0..MAX_OPEN_N`.
pub(crate) const MAX_OPEN_N: usize = 512;

/// Adds rest offset `r` to `Σ R0 R0ᵀ` (xx yy zz xy xz yz) and to the
/// spread `Σ |R0|²` in voxels² (voxel edge `h`).
#[inline]
pub(crate) fn add_moment(a: &mut [f64; 6], spread: &mut f64, r: [f64; 3], h: f64) {
    a[0] += r[0] * r[0];
    a[1] += r[1] * r[1];
    a[2] += r[2] * r[2];
    a[3] += r[0] * r[1];
    a[4] += r[0] * r[2];
    a[5] += r[1] * r[2];
    *spread += (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / (h * h);
}

/// A rest offset as the kernels compute it: `(offset − centre) · h`, in
/// single precision.
#[inline(always)]
pub(crate) fn rest_offset(offset: u16, centre: f32, h: f32) -> f32 {
    (offset as f32 - centre) * h
}
