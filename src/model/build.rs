//! Building a [`Model`] from a layout: batches by vertex count, rest
//! shapes, element stiffness scaled to size, masses, damping, incidence,
//! and the broad-phase grid.

use std::fmt;

use super::{Batch, LANES, Model, Params};
use crate::config::Material;
use crate::layout::Layout;

/// Why a model cannot be built.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The layout has no element.
    Empty,
    /// An element's material index has no entry in the materials.
    UnknownMaterial(u8),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Empty => f.write_str("the layout has no element"),
            ModelError::UnknownMaterial(m) => write!(f, "no material with index {m}"),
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

impl RestGrid {
    fn new(layout: &Layout) -> Self {
        let lat = layout.lut().lattice_dims();
        let dims = lat.map(|d| d.div_ceil(CELL_VOXELS));
        let cell_of = |p: [u32; 3]| {
            let c = p.map(|x| x / CELL_VOXELS);
            (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as usize
        };
        let n = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut start = vec![0u32; n + 1];
        for v in 0..layout.vertex_count() as u32 {
            start[cell_of(layout.position(v)) + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut vertices = vec![0u32; layout.vertex_count()];
        for v in 0..layout.vertex_count() as u32 {
            let c = cell_of(layout.position(v));
            vertices[fill[c] as usize] = v;
            fill[c] += 1;
        }
        Self {
            cell: (CELL_VOXELS as f64 * layout.voxel_size()) as f32,
            dims,
            start,
            vertices,
        }
    }

    /// Cells overlapping the box `[lo, hi]` (metres, rest frame), as
    /// inclusive ranges per axis; `None` when the box misses the grid.
    pub fn cells(&self, lo: [f32; 3], hi: [f32; 3]) -> Option<([u32; 3], [u32; 3])> {
        let mut a = [0u32; 3];
        let mut b = [0u32; 3];
        for i in 0..3 {
            let l = (lo[i] / self.cell).floor();
            let h = (hi[i] / self.cell).floor();
            if !(h >= 0.0 && l < self.dims[i] as f32) {
                return None;
            }
            a[i] = l.max(0.0) as u32;
            b[i] = (h as u32).min(self.dims[i] - 1);
        }
        Some((a, b))
    }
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
        let dummy = nv as u32;

        // Elements grouped by vertex count, in layout order within a group.
        let mut by_n: Vec<(usize, u32)> = (0..ne as u32)
            .map(|e| (layout.vertices(e).len(), e))
            .collect();
        by_n.sort_unstable();
        let mut batches = Vec::new();
        let mut lanes: Vec<[u32; LANES]> = Vec::new();
        let mut slot0 = 0u32;
        let mut i = 0;
        while i < by_n.len() {
            let n = by_n[i].0;
            let mut lane = [u32::MAX; LANES];
            let mut l = 0;
            while l < LANES && i < by_n.len() && by_n[i].0 == n {
                lane[l] = by_n[i].1;
                l += 1;
                i += 1;
            }
            batches.push(Batch { n: n as u32, slot0 });
            lanes.push(lane);
            slot0 += n as u32;
        }
        let slots = slot0 as usize;
        let nb = batches.len();

        let mut m = Model {
            params,
            voxel_size: h,
            nv,
            elements: ne,
            rest: [vec![0.0; nv + 1], vec![0.0; nv + 1], vec![0.0; nv + 1]],
            mass: vec![0.0; nv + 1],
            inv_mass: vec![0.0; nv + 1],
            free: vec![0.0; nv + 1],
            damp: vec![1.0; nv + 1],
            damping: vec![0.0; nv + 1],
            batches,
            idx: vec![dummy; slots * LANES],
            r0: vec![0.0; slots * 3 * LANES],
            arest: vec![0.0; nb * 6 * LANES],
            stiffness: vec![0.0; nb * LANES],
            element_mass: vec![0.0; nb * LANES],
            scale: vec![0.0; nb * LANES],
            lane_element: vec![u32::MAX; nb * LANES],
            inc_start: Vec::new(),
            inc: Vec::new(),
            grid: RestGrid::new(layout),
        };
        for v in 0..nv {
            let p = layout.position(v as u32);
            for c in 0..3 {
                m.rest[c][v] = (p[c] as f64 * h) as f32;
            }
            let mass = layout.vertex_mass(v as u32);
            m.mass[v] = mass as f32;
            if !layout.is_fixed(v as u32) && mass > 0.0 {
                m.inv_mass[v] = (1.0 / mass) as f32;
                m.free[v] = 1.0;
            }
        }

        let mut damping_sum = vec![0f64; nv];
        let mut count = vec![0u32; nv + 1];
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
                let vs = layout.vertices(e);
                let pts: Vec<[f64; 3]> = vs
                    .iter()
                    .map(|&v| layout.position(v).map(|x| x as f64 * h))
                    .collect();
                let centre = [0, 1, 2].map(|c| pts.iter().map(|p| p[c]).sum::<f64>() / n as f64);
                let mut a = [0f64; 6];
                let mut spread = 0f64;
                for (i, (&v, p)) in vs.iter().zip(&pts).enumerate() {
                    let slot = batch.slot0 as usize + i;
                    m.idx[slot * LANES + l] = v;
                    let r = [0, 1, 2].map(|c| (p[c] - centre[c]) as f32);
                    for c in 0..3 {
                        m.r0[(slot * 3 + c) * LANES + l] = r[c];
                    }
                    let r = r.map(|x| x as f64);
                    a[0] += r[0] * r[0];
                    a[1] += r[1] * r[1];
                    a[2] += r[2] * r[2];
                    a[3] += r[0] * r[1];
                    a[4] += r[0] * r[2];
                    a[5] += r[1] * r[2];
                    spread += (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / (h * h);
                    count[v as usize + 1] += 1;
                }
                for (d, x) in a.iter().enumerate() {
                    m.arest[(b * 6 + d) * LANES + l] = *x as f32;
                }
                // Uniform strain ε stores ½ k_e ε² Σ|R0|² in the element and
                // ½ E V ε² in a continuum: k_e = E V / Σ|R0|², with E fixed
                // by a single voxel (V = 1, Σ|R0|² = 6 voxel²) having k.
                let voxels = layout.element_voxels(e) as f64;
                m.stiffness[bl] = (mat.stiffness * 6.0 * voxels / spread) as f32;
                let me = layout.element_mass(e);
                m.element_mass[bl] = me as f32;
                for &v in vs {
                    damping_sum[v as usize] += me / n as f64 * mat.damping;
                }
            }
        }
        for v in 0..nv {
            let mass = layout.vertex_mass(v as u32);
            if mass > 0.0 {
                m.damping[v] = (damping_sum[v] / mass) as f32;
            }
        }

        // Incidence: for each vertex, where its forces are in the buffer.
        for v in 0..nv {
            count[v + 1] += count[v];
        }
        let mut fill = count.clone();
        let mut inc = vec![0u32; count[nv] as usize];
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
        count.truncate(nv + 1);
        m.inc_start = count;
        m.inc = inc;
        m.set_params(params);
        Ok(m)
    }
}
