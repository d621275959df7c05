//! The cutter's topology: built from the layout, element vertex lists,
//! look-ups through the LUT, vertex release at a lattice point, and
//! writing changed elements back into the model.

#![allow(clippy::needless_range_loop)]

use super::{CutParams, Cutter, Grasp, Home, refine};
use crate::fixed::FixedVec;
use crate::layout::Anchor;
use crate::layout::groups::{around, voxel_groups};
use crate::layout::{Layout, octant};
use crate::model::Material;
use crate::model::{Full, Model, RestElement, State};

/// Momentum of the vertices an edit touches, before it touched them, so
/// that the change can be undone exactly afterwards.
#[derive(Debug, Clone, Default)]
pub(crate) struct MomentumLedger {
    pub vertices: FixedVec<u32>,
    pub stamp: Vec<u32>,
    pub epoch: u32,
    pub before: [f64; 3],
}

impl MomentumLedger {
    pub fn begin(&mut self) {
        self.vertices.clear();
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.epoch = 1;
        }
        self.before = [0.0; 3];
    }

    /// Notes vertex `v` (its momentum now) unless already noted (so the
    /// list, with room for every vertex, never runs out).
    pub fn touch(&mut self, model: &Model, state: &State, v: u32) -> Result<(), Full> {
        let i = v as usize;
        if self.stamp[i] == self.epoch {
            return Ok(());
        }
        self.vertices.try_push(v).map_err(|_| Full::Vertices)?;
        self.stamp[i] = self.epoch;
        let m = model.vertex_mass(i) as f64;
        for c in 0..3 {
            self.before[c] += m * state.v[c][i] as f64;
        }
        Ok(())
    }
}

pub(super) fn build(
    layout: &Layout,
    model: &Model,
    materials: &[Material],
    anchors: &[Anchor],
    params: CutParams,
) -> Cutter {
    let dims = layout.dims();
    let lattice = layout.lut().lattice_dims();
    let nvox = dims.iter().map(|&d| d as usize).product::<usize>();
    let npts = lattice.iter().map(|&d| d as usize).product::<usize>();
    let ne = layout.element_count();
    let ecap = layout.element_capacity().max(ne);
    let vcap = model.vertex_capacity();

    let mut cells = vec![0u8; nvox];
    let idx = |p: [u32; 3]| {
        p[0] as usize + dims[0] as usize * (p[1] as usize + dims[1] as usize * p[2] as usize)
    };
    for e in 0..ne as u32 {
        let (l, b) = (layout.level(e) as u32, layout.block(e));
        let s = 1u32 << l;
        for z in 0..s {
            for y in 0..s {
                for x in 0..s {
                    let p = [(b[0] << l) + x, (b[1] << l) + y, (b[2] << l) + z];
                    if (0..3).all(|a| p[a] < dims[a]) && layout.contains(e, p) {
                        cells[idx(p)] = layout.material(e) + 1;
                    }
                }
            }
        }
    }
    let mut point = vec![false; npts];
    for (i, pt) in point.iter_mut().enumerate() {
        let (lx, ly) = (lattice[0] as usize, lattice[1] as usize);
        let p = [
            (i % lx) as u32,
            ((i / lx) % ly) as u32,
            (i / (lx * ly)) as u32,
        ];
        *pt = layout.lut().vertex_at(p).is_some();
    }

    // Model vertex of each layout vertex.
    let nv = model.vertex_count();
    let mut model_of = vec![0u32; layout.vertex_count()];
    for mv in 0..nv {
        model_of[model.layout_vertex(mv) as usize] = mv as u32;
    }
    let vertices = (0..nv).map(|mv| model.layout_vertex(mv));
    let vlattice = FixedVec::from_vec(vertices.clone().map(|v| layout.position(v)).collect(), vcap);
    let fixed = FixedVec::from_vec(vertices.map(|v| layout.is_fixed(v)).collect(), vcap);

    let mut home = vec![Home::Retired; ne];
    for (e, at) in model.lanes() {
        home[e as usize] = Home::Placed(at);
    }

    let pairs: usize = (0..ne as u32).map(|e| layout.vertices(e).len()).sum();
    let vpool_room = 2 * pairs + (ecap - ne) * 24 + 4096;
    let mut vpool = Vec::with_capacity(pairs);
    let mut vstart = Vec::with_capacity(ne);
    let mut vlen = Vec::with_capacity(ne);
    for e in 0..ne as u32 {
        vstart.push(vpool.len() as u32);
        vlen.push(layout.vertices(e).len() as u32);
        vpool.extend(layout.vertices(e).iter().map(|&v| model_of[v as usize]));
    }
    let vroom = FixedVec::from_vec(vlen.clone(), ecap);

    let elements = || 0..ne as u32;
    let mass: Vec<f64> = elements().map(|e| layout.element_mass(e)).collect();
    let total_mass = crate::sum::compensated(mass.iter().copied());

    Cutter {
        params,
        dims,
        lattice,
        voxel_size: layout.voxel_size(),
        max_level: layout.max_level(),
        cells,
        released: vec![0; nvox],
        pending: crate::fixed::FixedDeque::with_capacity(super::PENDING_FACES),
        point,
        rel_point: vec![false; npts],
        lut: layout.lut().clone(),
        materials: materials.to_vec(),
        anchors: anchors.to_vec(),
        // Per element, with room for the elements reconstruction makes.
        level: FixedVec::from_vec(elements().map(|e| layout.level(e)).collect(), ecap),
        mask: FixedVec::from_vec(elements().map(|e| layout.mask(e)).collect(), ecap),
        block: FixedVec::from_vec(elements().map(|e| layout.block(e)).collect(), ecap),
        material: FixedVec::from_vec(elements().map(|e| layout.material(e)).collect(), ecap),
        mass: FixedVec::from_vec(mass, ecap),
        alive: FixedVec::from_vec(vec![true; ne], ecap),
        alive_count: ne,
        home: FixedVec::from_vec(home, ecap),
        vstart: FixedVec::from_vec(vstart, ecap),
        vlen: FixedVec::from_vec(vlen, ecap),
        vroom,
        vpool: FixedVec::from_vec(vpool, vpool_room),
        vlattice,
        fixed,
        queue: refine::Queue::new(layout.max_level(), ecap),
        dirty: FixedVec::with_capacity(ecap),
        is_dirty: vec![false; ecap],
        touched_points: FixedVec::with_capacity(npts),
        point_stamp: vec![0; npts],
        stamp: 0,
        momentum: MomentumLedger {
            vertices: FixedVec::with_capacity(vcap),
            stamp: vec![0; vcap + 1],
            epoch: 0,
            before: [0.0; 3],
        },
        scratch: refine::Scratch::new(ecap),
        sweep_batch: 0,
        blade_prev: None,
        blade_centres: FixedVec::with_capacity(super::BLADE_BOX),
        mean_round: vec![0; ecap],
        mean_u: vec![[0.0; 3]; ecap],
        sweep_round: 0,
        grasp: Grasp {
            active: false,
            held: FixedVec::with_capacity(super::GRASP_CAPACITY),
        },
        totals: Default::default(),
        stopped: false,
        total_mass,
    }
}

impl Cutter {
    /// The element that holds voxel `p`, through the LUT.
    pub(crate) fn element_at(&self, p: [u32; 3]) -> Option<u32> {
        if (0..3).any(|a| p[a] >= self.dims[a]) || self.cells[self.voxel_index(p)] == 0 {
            return None;
        }
        (0..self.lut.levels() as u8).find_map(|l| {
            let e = self.lut.layer(l).get(p.map(|x| x >> l))?;
            self.holds(e, p).then_some(e)
        })
    }

    /// True when element `e` holds voxel `p`.
    #[inline]
    pub(crate) fn holds(&self, e: u32, p: [u32; 3]) -> bool {
        let e = e as usize;
        let l = self.level[e] as u32;
        if !self.alive[e] || p.map(|x| x >> l) != self.block[e] {
            return false;
        }
        l == 0 || self.mask[e] & (1 << octant(p, l)) != 0
    }

    /// Voxels element `e` holds.
    pub(crate) fn voxels_of(&self, e: u32) -> u64 {
        let l = self.level[e as usize] as u32;
        if l == 0 {
            1
        } else {
            self.mask[e as usize].count_ones() as u64 * (1u64 << (3 * (l - 1)))
        }
    }

    /// Element `e`'s vertices.
    pub(crate) fn verts(&self, e: u32) -> &[u32] {
        let (s, n) = (
            self.vstart[e as usize] as usize,
            self.vlen[e as usize] as usize,
        );
        &self.vpool[s..s + n]
    }

    /// The vertex of element `e` at lattice point `p`, with its place in
    /// the list.
    pub(crate) fn vertex_at(&self, e: u32, p: [u32; 3]) -> Option<(usize, u32)> {
        self.verts(e)
            .iter()
            .enumerate()
            .find(|&(_, &v)| self.vlattice[v as usize] == p)
            .map(|(i, &v)| (i, v))
    }

    /// Appends vertex `v` to element `e`'s list (moving the list to the
    /// end of the pool when its room is used up; the pool's headroom is
    /// checked before every operation, so running out here is a bug
    /// reported as a capacity event).
    pub(crate) fn push_vertex(&mut self, e: u32, v: u32) -> Result<(), Full> {
        let ei = e as usize;
        if self.vlen[ei] == self.vroom[ei] {
            let (s, n) = (self.vstart[ei] as usize, self.vlen[ei] as usize);
            let room = 2 * n + 8;
            let start = self.vpool.len();
            if room > self.vpool.room() {
                return Err(Full::Elements);
            }
            let full = |_| Full::Elements;
            self.vpool.try_extend_from_within(s..s + n).map_err(full)?;
            self.vpool
                .try_resize(start + room, u32::MAX)
                .map_err(full)?;
            self.vstart[ei] = start as u32;
            self.vroom[ei] = room as u32;
        }
        let at = (self.vstart[ei] + self.vlen[ei]) as usize;
        self.vpool[at] = v;
        self.vlen[ei] += 1;
        Ok(())
    }

    /// Removes the `i`-th vertex of element `e`'s list.
    pub(crate) fn remove_vertex_at(&mut self, e: u32, i: usize) {
        let ei = e as usize;
        let s = self.vstart[ei] as usize;
        let last = s + self.vlen[ei] as usize - 1;
        self.vpool.swap(s + i, last);
        self.vlen[ei] -= 1;
    }

    /// Queues element `e` to be written into the model (once: the list
    /// has room for every element).
    pub(crate) fn mark_dirty(&mut self, e: u32) -> Result<(), Full> {
        if !self.is_dirty[e as usize] {
            self.dirty.try_push(e).map_err(|_| Full::Elements)?;
            self.is_dirty[e as usize] = true;
        }
        Ok(())
    }

    /// The elements around lattice point `p` and their groups: the tissue
    /// voxels around `p` joined by unreleased faces through `p` and by
    /// belonging to one element. Returns `(elements, group of each)`.
    pub(crate) fn groups_at(&self, p: [u32; 3]) -> ([u32; 8], [u8; 8], usize) {
        let mut el = [u32::MAX; 8];
        for d in 0..8u32 {
            let o = around(d);
            if (0..3).any(|a| p[a] < o[a]) {
                continue;
            }
            let q = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
            if let Some(e) = self.element_at(q) {
                el[d as usize] = e;
            }
        }
        // The layout's rule (`layout/groups.rs`), with released faces
        // no longer joining.
        let root = voxel_groups(&el, |d, axis| {
            let o = around(d);
            let lower = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
            self.released[self.voxel_index(lower)] & (1 << axis) == 0
        });
        // Distinct elements with the group of their first voxel.
        let mut out = [u32::MAX; 8];
        let mut grp = [0u8; 8];
        let mut k = 0;
        for d in 0..8u8 {
            let e = el[d as usize];
            if e != u32::MAX && !out[..k].contains(&e) {
                out[k] = e;
                grp[k] = root[d as usize];
                k += 1;
            }
        }
        (out, grp, k)
    }

    /// Makes the vertices at lattice point `p` follow the groups there:
    /// each group's elements share one vertex, different groups different
    /// ones. New copies take the state of the vertex their group used, or
    /// of any vertex at `p`, or `fresh` (a new point's interpolated
    /// displacement and velocity). Returns the copies made.
    pub(crate) fn resolve_point(
        &mut self,
        model: &mut Model,
        state: &mut State,
        p: [u32; 3],
        fresh: Option<([f32; 3], [f32; 3])>,
    ) -> Result<u32, Full> {
        if !self.point[self.point_index(p)] {
            return Ok(0);
        }
        let (el, grp, k) = self.groups_at(p);
        // The vertex each element uses at p now.
        let mut used = [u32::MAX; 8];
        for i in 0..k {
            if let Some((_, v)) = self.vertex_at(el[i], p) {
                used[i] = v;
            }
        }
        let any = used[..k].iter().copied().find(|&v| v != u32::MAX);
        let mut claimed = [u32::MAX; 8];
        let mut chosen_of = [u32::MAX; 8]; // per group root
        let mut copies = 0;
        for i in 0..k {
            let g = grp[i] as usize;
            if chosen_of[g] != u32::MAX {
                continue;
            }
            // First vertex this group uses that no group has claimed.
            let mine = (0..k)
                .filter(|&j| grp[j] as usize == g)
                .map(|j| used[j])
                .find(|&v| v != u32::MAX && !claimed.contains(&v));
            let v = match mine {
                Some(v) => v,
                None => {
                    let src = (0..k)
                        .filter(|&j| grp[j] as usize == g)
                        .map(|j| used[j])
                        .find(|&v| v != u32::MAX)
                        .or(any);
                    let (u, vel, fixed) = match (src, fresh) {
                        (Some(s), _) => {
                            let s = s as usize;
                            (
                                [0, 1, 2].map(|c| state.u[c][s]),
                                [0, 1, 2].map(|c| state.v[c][s]),
                                self.fixed[s],
                            )
                        }
                        (None, Some((u, vel))) => (u, vel, self.anchored(p)),
                        (None, None) => ([0.0; 3], [0.0; 3], self.anchored(p)),
                    };
                    let v = model.add_vertex(state, p, u, vel)?;
                    // As much room as the model's vertices.
                    self.vlattice.try_push(p).map_err(|_| Full::Vertices)?;
                    self.fixed.try_push(fixed).map_err(|_| Full::Vertices)?;
                    if src.is_some() {
                        copies += 1;
                    }
                    v
                }
            };
            chosen_of[g] = v;
            claimed[i] = v;
        }
        for i in 0..k {
            let (e, v) = (el[i], chosen_of[grp[i] as usize]);
            match self.vertex_at(e, p) {
                Some((_, old)) if old == v => {}
                Some((j, old)) => {
                    self.momentum.touch(model, state, old)?;
                    let s = self.vstart[e as usize] as usize;
                    self.vpool[s + j] = v;
                    self.mark_dirty(e)?;
                }
                None => {
                    self.push_vertex(e, v)?;
                    self.mark_dirty(e)?;
                }
            }
            self.momentum.touch(model, state, v)?;
        }
        Ok(copies)
    }

    /// True when an anchor holds lattice point `p`.
    pub(crate) fn anchored(&self, p: [u32; 3]) -> bool {
        let q = p.map(|x| x as f64);
        self.anchors.iter().any(|a| a.holds(q))
    }

    /// Writes every dirty element into the model, refreshes the masses
    /// of the vertices touched, and restores the linear momentum they had
    /// (new vertices are given velocities by interpolation, and shares of
    /// mass move between vertices; a uniform velocity change over the
    /// touched free vertices puts back what that changed).
    pub(crate) fn commit(&mut self, model: &mut Model, state: &mut State) -> Result<(), Full> {
        let mut lattice = [[0u32; 3]; 512];
        let mut i = 0;
        while i < self.dirty.len() {
            let e = self.dirty[i];
            i += 1;
            let ei = e as usize;
            self.is_dirty[ei] = false;
            let (keep, rotation) = match self.home[ei] {
                Home::Placed(at) => (Some(at), model.lane_rotation(state, at)),
                Home::New(rotation) => (None, rotation),
                Home::Retired => continue,
            };
            if !self.alive[ei] {
                if let Some(at) = keep {
                    for v in model.lane_vertices(at) {
                        self.momentum.touch(model, state, v)?;
                    }
                    model.vacate(state, at);
                }
                self.home[ei] = Home::Retired;
                continue;
            }
            let n = self.vlen[ei] as usize;
            if n > lattice.len() {
                return Err(Full::VertexCount);
            }
            for (j, &v) in self.verts(e).iter().enumerate() {
                lattice[j] = self.vlattice[v as usize];
            }
            if let Some(at) = keep {
                for v in model.lane_vertices(at) {
                    self.momentum.touch(model, state, v)?;
                }
            }
            let l = self.level[ei] as u32;
            let el = RestElement {
                element: e,
                vertices: &self.vpool[self.vstart[ei] as usize..self.vstart[ei] as usize + n],
                lattice: &lattice[..n],
                origin: self.block[ei].map(|b| b << l),
                voxels: self.voxels_of(e),
                mass: self.mass[ei],
                material: self.materials[self.material[ei] as usize],
                rotation,
            };
            self.home[ei] = Home::Placed(model.place(state, &el, keep)?);
            for j in 0..n {
                let v = self.vpool[self.vstart[ei] as usize + j];
                self.momentum.touch(model, state, v)?;
            }
        }
        self.dirty.clear();
        // Masses, then momentum.
        let mut after = [0f64; 3];
        let mut free_mass = 0f64;
        for k in 0..self.momentum.vertices.len() {
            let v = self.momentum.vertices[k] as usize;
            model.refresh_vertex(v, self.fixed[v]);
            let m = model.vertex_mass(v) as f64;
            for c in 0..3 {
                after[c] += m * state.v[c][v] as f64;
            }
            if !model.is_fixed(v) {
                free_mass += m;
            }
        }
        if free_mass > 0.0 {
            let dv = [0, 1, 2].map(|c| ((self.momentum.before[c] - after[c]) / free_mass) as f32);
            for k in 0..self.momentum.vertices.len() {
                let v = self.momentum.vertices[k] as usize;
                if !model.is_fixed(v) {
                    for c in 0..3 {
                        state.v[c][v] += dv[c];
                    }
                }
            }
        }
        Ok(())
    }
}
