//! Changing the model's topology in place, within the room reserved when
//! it was built: new vertices, elements moved to or written into lanes,
//! vertex masses recomputed from their elements. Nothing here allocates;
//! when the room runs out the edit is refused with [`Full`] before
//! anything has changed.
//!
//! An element whose vertex count is unchanged is rewritten in its own
//! lane; one whose count changed, or a new one, goes to a lane of a
//! *made* batch (after the layout's batches, run after the tiles). A
//! vertex that gains an element in a way the tile order does not cover
//! is *deferred*: summed again after the made batches, so that its sum
//! sees every force of this step.

#![allow(clippy::needless_range_loop)]

use std::fmt;

use super::Material;
use super::build::{MAX_OPEN_N, add_moment, rest_offset};
use super::{Batch, LANES, Mode, Model, Params, State};

/// Where an element lives: a batch and a lane in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneRef {
    pub batch: u32,
    pub lane: u8,
}

/// Which reserved room ran out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Full {
    /// Vertices (the scene's `layout.capacity.vertices`).
    Vertices,
    /// Batches or element-vertex slots (`layout.capacity.elements`).
    Elements,
    /// Vertex-element incidences.
    Incidences,
    /// An element with more vertices than a made batch may have.
    VertexCount,
}

impl fmt::Display for Full {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Full::Vertices => "vertex capacity",
            Full::Elements => "element capacity",
            Full::Incidences => "incidence capacity",
            Full::VertexCount => "vertices per element",
        })
    }
}

/// An element's rest shape and constants, to write into a lane.
#[derive(Debug, Clone, Copy)]
pub struct RestElement<'a> {
    /// The element's id (what `lane_element` records).
    pub element: u32,
    /// Its vertices (model indices).
    pub vertices: &'a [u32],
    /// Their lattice points, voxel corners.
    pub lattice: &'a [[u32; 3]],
    /// The origin of the element's block, voxels.
    pub origin: [u32; 3],
    /// Voxels it holds.
    pub voxels: u64,
    /// Its mass, kg.
    pub mass: f64,
    pub material: Material,
    /// Warm start of its rotation `(w, x, y, z)`.
    pub rotation: [f32; 4],
}

/// The force scale `s_e` of an element of stiffness `k_e` and material
/// Poisson ratio `nu` under `params`.
pub(crate) fn lane_scale(params: &Params, stiffness: f64, nu: f64, mass: f64, n: usize) -> f32 {
    let dt = params.timestep;
    (match params.mode {
        Mode::Force => stiffness,
        Mode::Bounded { alpha } => stiffness.min(alpha * mass / (n as f64 * dt * dt)),
        Mode::Implicit { .. } => {
            stiffness * super::implicit::SHEAR_CALIBRATION / (1.0 + params.poisson.unwrap_or(nu))
        }
    }) as f32
}

impl Model {
    /// Vertices of the element in lane `at`.
    pub fn lane_vertices(&self, at: LaneRef) -> impl Iterator<Item = u32> + '_ {
        let b = self.batches[at.batch as usize];
        (0..b.n as usize).map(move |i| self.idx[(b.slot0 as usize + i) * LANES + at.lane as usize])
    }

    /// The element in lane `at` (`u32::MAX` for padding).
    pub fn lane_element(&self, at: LaneRef) -> u32 {
        self.lane_element[at.batch as usize * LANES + at.lane as usize]
    }

    /// Every element's lane, as `(element, lane)`.
    pub fn lanes(&self) -> impl Iterator<Item = (u32, LaneRef)> + '_ {
        (0..self.batches.len() * LANES).filter_map(|bl| {
            let e = self.lane_element[bl];
            (e != u32::MAX).then_some((
                e,
                LaneRef {
                    batch: (bl / LANES) as u32,
                    lane: (bl % LANES) as u8,
                },
            ))
        })
    }

    /// Force of the element in lane `at` on its `i`-th vertex in the
    /// last step's phase (a), N.
    pub fn lane_force(&self, ws: &super::Workspace, at: LaneRef, i: usize) -> [f32; 3] {
        let b = self.batches[at.batch as usize];
        let o = (b.slot0 as usize + i) * 3 * LANES + at.lane as usize;
        [ws.out[o], ws.out[o + LANES], ws.out[o + 2 * LANES]]
    }

    /// A new vertex at lattice point `lattice` with displacement `u` and
    /// velocity `v`; massless until an element is placed on it and
    /// [`Model::refresh_vertex`] runs.
    pub fn add_vertex(
        &mut self,
        state: &mut State,
        lattice: [u32; 3],
        u: [f32; 3],
        v: [f32; 3],
    ) -> Result<u32, Full> {
        // One entry per vertex: its room is the vertex capacity.
        self.layout_vertex
            .try_push(u32::MAX)
            .map_err(|_| Full::Vertices)?;
        let i = self.nv;
        self.nv += 1;
        let h = self.voxel_size;
        for c in 0..3 {
            self.rest[c][i] = (lattice[c] as f64 * h) as f32;
            state.u[c][i] = u[c];
            state.v[c][i] = v[c];
        }
        self.mass[i] = 0.0;
        self.inv_mass[i] = 0.0;
        self.free[i] = 0.0;
        self.damping[i] = 0.0;
        self.damp[i] = 1.0;
        // Its room in the incidence list is made on its first element.
        let end = self.inc.len() as u32;
        self.inc_start[i] = end;
        self.inc_end[i] = end;
        self.inc_room[i] = end;
        self.defer(i)?;
        Ok(i as u32)
    }

    /// Marks `v` to be summed after the made batches. Each vertex is in
    /// the list at most once, and the list has room for every vertex.
    fn defer(&mut self, v: usize) -> Result<(), Full> {
        if !self.is_deferred[v] {
            self.deferred
                .try_push(v as u32)
                .map_err(|_| Full::Vertices)?;
            self.is_deferred[v] = true;
        }
        Ok(())
    }

    /// Turns lane `at` into padding: its vertices lose it.
    pub fn vacate(&mut self, state: &mut State, at: LaneRef) {
        let (b, l) = (at.batch as usize, at.lane as usize);
        let bl = b * LANES + l;
        if self.lane_element[bl] == u32::MAX {
            return;
        }
        let batch = self.batches[b];
        let dummy = self.nv_cap as u32;
        for i in 0..batch.n as usize {
            let slot = batch.slot0 as usize + i;
            let v = self.idx[slot * LANES + l] as usize;
            self.remove_incidence(v, (slot * 3 * LANES + l) as u32);
            self.idx[slot * LANES + l] = dummy;
            for c in 0..3 {
                self.offset[(slot * 3 + c) * LANES + l] = 0;
            }
        }
        for c in 0..3 {
            self.centre[(b * 3 + c) * LANES + l] = 0.0;
        }
        for d in 0..6 {
            self.arest[(b * 6 + d) * LANES + l] = if d < 3 { 1.0 } else { 0.0 };
        }
        super::implicit::refresh_lane(self, b, l);
        self.stiffness[bl] = 0.0;
        self.poisson[bl] = 0.0;
        self.element_mass[bl] = 0.0;
        self.scale[bl] = 0.0;
        self.lane_damping[bl] = 0.0;
        self.lane_element[bl] = u32::MAX;
        state.q[b * 4 * LANES + l] = 1.0;
        for c in 1..4 {
            state.q[(b * 4 + c) * LANES + l] = 0.0;
        }
        self.elements -= 1;
        if b >= self.static_batches {
            self.open_push(batch.n as usize, b);
        }
    }

    /// Puts made batch `b` (of `n`-vertex elements) first in `n`'s list
    /// of batches with a free lane, unless it is in it.
    fn open_push(&mut self, n: usize, b: usize) {
        if self.is_open[b] {
            return;
        }
        let head = self.open_by_n[n];
        self.open_links[b] = (u32::MAX, head);
        if head != u32::MAX {
            self.open_links[head as usize].0 = b as u32;
        }
        self.open_by_n[n] = b as u32;
        self.is_open[b] = true;
    }

    /// Takes made batch `b` out of `n`'s list, if it is in it.
    fn open_remove(&mut self, n: usize, b: usize) {
        if !self.is_open[b] {
            return;
        }
        let (prev, next) = self.open_links[b];
        match prev {
            u32::MAX => self.open_by_n[n] = next,
            p => self.open_links[p as usize].1 = next,
        }
        if next != u32::MAX {
            self.open_links[next as usize].0 = prev;
        }
        self.open_links[b] = (u32::MAX, u32::MAX);
        self.is_open[b] = false;
    }

    /// Whether every lane of batch `b` holds an element.
    fn batch_full(&self, b: usize) -> bool {
        self.lane_element[b * LANES..(b + 1) * LANES]
            .iter()
            .all(|&e| e != u32::MAX)
    }

    fn remove_incidence(&mut self, v: usize, o: u32) {
        let (a, e) = (self.inc_start[v] as usize, self.inc_end[v] as usize);
        if let Some(k) = self.inc[a..e].iter().position(|&x| x == o) {
            self.inc.swap(a + k, e - 1);
            self.inc_end[v] -= 1;
        }
    }

    /// Room the incidence list of `v` needs moved to take one more.
    fn growth(&self, v: usize) -> usize {
        if self.inc_end[v] < self.inc_room[v] {
            0
        } else {
            2 * (self.inc_end[v] - self.inc_start[v]) as usize + 4
        }
    }

    /// Adds incidence `o` to vertex `v`, moving its list to the end of
    /// the room when it is full (`place` checks first that every move
    /// fits, so that a refused edit changes nothing).
    fn add_incidence(&mut self, v: usize, o: u32) -> Result<(), Full> {
        if self.inc_end[v] == self.inc_room[v] {
            let (a, e) = (self.inc_start[v] as usize, self.inc_end[v] as usize);
            let room = 2 * (e - a) + 4;
            let start = self.inc.len();
            let full = |_| Full::Incidences;
            self.inc.try_extend_from_within(a..e).map_err(full)?;
            self.inc.try_resize(start + room, 0).map_err(full)?;
            self.inc_start[v] = start as u32;
            self.inc_end[v] = (start + e - a) as u32;
            self.inc_room[v] = (start + room) as u32;
        }
        let e = self.inc_end[v] as usize;
        self.inc[e] = o;
        self.inc_end[v] += 1;
        Ok(())
    }

    /// The lane a new element of `n` vertices would go to, and whether a
    /// batch must be made for it.
    fn free_lane(&self, n: usize) -> Result<(LaneRef, bool), Full> {
        if n >= MAX_OPEN_N {
            return Err(Full::VertexCount);
        }
        let open = self.open_by_n[n];
        if open != u32::MAX {
            let b = open as usize;
            if let Some(l) = (0..LANES).find(|&l| self.lane_element[b * LANES + l] == u32::MAX) {
                return Ok((
                    LaneRef {
                        batch: open,
                        lane: l as u8,
                    },
                    false,
                ));
            }
        }
        if self.batches.room() == 0 || self.slots_used + n > self.slot_cap {
            return Err(Full::Elements);
        }
        Ok((
            LaneRef {
                batch: self.batches.len() as u32,
                lane: 0,
            },
            true,
        ))
    }

    /// Writes element `el` into the model: into `keep`'s lane when it is
    /// given and has the same vertex count, else into a free lane of a
    /// made batch (vacating `keep`). Returns its lane. Nothing changes
    /// when it returns `Full`.
    pub fn place(
        &mut self,
        state: &mut State,
        el: &RestElement<'_>,
        keep: Option<LaneRef>,
    ) -> Result<LaneRef, Full> {
        let n = el.vertices.len();
        assert_eq!(n, el.lattice.len());
        let same = keep.filter(|at| self.batches[at.batch as usize].n as usize == n);
        let (at, make) = match same {
            Some(at) => (at, false),
            None => self.free_lane(n)?,
        };
        let need: usize = el.vertices.iter().map(|&v| self.growth(v as usize)).sum();
        if need > self.inc.room() {
            return Err(Full::Incidences);
        }
        // Nothing may fail from here on unless the checks above are wrong
        // (each `?` below is such a check's own push).
        // Vertices of the lane before, which keep their place in the tile
        // order when the lane is rewritten in place.
        let mut before = [u32::MAX; 64];
        let mut nb = 0;
        if let Some(at) = same {
            for v in self.lane_vertices(at) {
                if nb < before.len() {
                    before[nb] = v;
                    nb += 1;
                }
            }
        }
        if let Some(k) = keep {
            self.vacate(state, k);
        }
        if make {
            let slot0 = self.slots_used as u32;
            let b = self.batches.len();
            self.batches
                .try_push(Batch { n: n as u32, slot0 })
                .map_err(|_| Full::Elements)?;
            self.slot_batch[self.slots_used..self.slots_used + n].fill(b as u32);
            self.slots_used += n;
            self.open_push(n, b);
        }
        let (b, l) = (at.batch as usize, at.lane as usize);
        let bl = b * LANES + l;
        let batch = self.batches[b];
        let h = self.voxel_size;
        let hf = h as f32;
        let offs = |i: usize| [0, 1, 2].map(|c| (el.lattice[i][c] - el.origin[c]) as u16);
        let mut centre = [0f64; 3];
        for i in 0..n {
            let o = offs(i);
            for c in 0..3 {
                centre[c] += o[c] as f64;
            }
        }
        let centre = centre.map(|x| (x / n as f64) as f32);
        let mut a = [0f64; 6];
        let mut spread = 0f64;
        let in_tiles = b < self.static_batches;
        for i in 0..n {
            let slot = batch.slot0 as usize + i;
            let v = el.vertices[i];
            let o = offs(i);
            self.idx[slot * LANES + l] = v;
            for c in 0..3 {
                self.offset[(slot * 3 + c) * LANES + l] = o[c];
            }
            let r = [0, 1, 2].map(|c| rest_offset(o[c], centre[c], hf) as f64);
            add_moment(&mut a, &mut spread, r, h);
            self.add_incidence(v as usize, (slot * 3 * LANES + l) as u32)?;
            let was_here = (v as usize) < self.static_nv && before[..nb].contains(&v);
            if !(in_tiles && was_here) {
                self.defer(v as usize)?;
            }
        }
        for c in 0..3 {
            self.centre[(b * 3 + c) * LANES + l] = centre[c];
        }
        for d in 0..6 {
            self.arest[(b * 6 + d) * LANES + l] = a[d] as f32;
        }
        super::implicit::refresh_lane(self, b, l);
        let k = el.material.voxel_stiffness(h) * 6.0 * el.voxels as f64 / spread;
        self.stiffness[bl] = k as f32;
        self.poisson[bl] = el.material.poisson as f32;
        self.element_mass[bl] = el.mass as f32;
        self.scale[bl] = lane_scale(&self.params, k, el.material.poisson, el.mass, n);
        self.lane_damping[bl] = el.material.damping_rate() as f32;
        self.lane_element[bl] = el.element;
        for c in 0..4 {
            state.q[(b * 4 + c) * LANES + l] = el.rotation[c];
        }
        self.elements += 1;
        // A made batch leaves its count's list when its last lane fills:
        // the list holds only batches with room, so a vacated lane of any
        // of them is found again (not only the last batch vacated).
        if b >= self.static_batches && self.batch_full(b) {
            self.open_remove(n, b);
        }
        Ok(at)
    }

    /// Recomputes vertex `v`'s mass (its elements' equal shares), inverse
    /// mass, damping, and whether it moves (`fixed` holds it).
    pub fn refresh_vertex(&mut self, v: usize, fixed: bool) {
        let (a, e) = (self.inc_start[v] as usize, self.inc_end[v] as usize);
        let (mut m, mut d) = (0f64, 0f64);
        for &o in &self.inc[a..e] {
            let (slot, lane) = (o as usize / (3 * LANES), o as usize % (3 * LANES));
            let b = self.slot_batch[slot] as usize;
            let bl = b * LANES + lane;
            let share = self.element_mass[bl] as f64 / self.batches[b].n as f64;
            m += share;
            d += share * self.lane_damping[bl] as f64;
        }
        self.mass[v] = m as f32;
        let moves = !fixed && m > 0.0;
        self.inv_mass[v] = if moves { (1.0 / m) as f32 } else { 0.0 };
        self.free[v] = if moves { 1.0 } else { 0.0 };
        let c = if m > 0.0 { d / m } else { 0.0 };
        self.damping[v] = c as f32;
        self.damp[v] = (-c * self.params.timestep).exp() as f32;
    }

    /// The rotation `(w, x, y, z)` of the element in lane `at`.
    pub fn lane_rotation(&self, state: &State, at: LaneRef) -> [f32; 4] {
        let (b, l) = (at.batch as usize, at.lane as usize);
        [0, 1, 2, 3].map(|c| state.q[(b * 4 + c) * LANES + l])
    }

    /// The `i`-th vertex offset of the element in lane `at` from its
    /// block origin, voxels.
    pub fn lane_offset(&self, at: LaneRef, i: usize) -> [u16; 3] {
        let b = self.batches[at.batch as usize];
        let slot = b.slot0 as usize + i;
        [0, 1, 2].map(|c| self.offset[(slot * 3 + c) * LANES + at.lane as usize])
    }

    /// True when at least `list` more incidences, 64 batches and
    /// 1,024 slots fit.
    pub fn has_room(&self, list: usize) -> bool {
        self.inc.room() >= list
            && self.batches.room() >= 64
            && self.slot_cap - self.slots_used >= 1024
    }

    /// For a batch of `N`-vertex elements, the largest squared force each
    /// lane's element put on one of its vertices in the last phase (a);
    /// `None` for a batch of another vertex count.
    pub fn batch_peak_force2<const N: usize>(
        &self,
        ws: &super::Workspace,
        b: usize,
    ) -> Option<[f32; LANES]> {
        let batch = self.batches[b];
        if batch.n as usize != N {
            return None;
        }
        let mut peak = [0f32; LANES];
        for i in 0..N {
            let o = (batch.slot0 as usize + i) * 3 * LANES;
            let f = &ws.out[o..o + 3 * LANES];
            for l in 0..LANES {
                let f2 =
                    f[l] * f[l] + f[LANES + l] * f[LANES + l] + f[2 * LANES + l] * f[2 * LANES + l];
                peak[l] = peak[l].max(f2);
            }
        }
        Some(peak)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::VoxelGrid;

    /// A vacated lane of any made batch takes the next element of its
    /// vertex count, not only one of the batch vacated last: after lanes
    /// are vacated in two full made batches, two new elements fill both
    /// holes and no batch is made.
    #[test]
    fn every_vacated_lane_of_a_made_batch_is_used_again() {
        let grid = VoxelGrid::full([6, 6, 6], 1e-3);
        let mat = Material::from_voxel_units(3.0, 0.0, 1000.0, 1.0, 1e-3);
        let mut m = super::super::test_model(&grid, 2, Params::default());
        let mut s = State::new(&m);
        // A four-vertex element on the first voxel's corners.
        let vertices = [0u32, 1, 2, 3];
        let lattice = [[0u32, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]];
        let el = |element| RestElement {
            element,
            vertices: &vertices,
            lattice: &lattice,
            origin: [0, 0, 0],
            voxels: 1,
            mass: 1e-6,
            material: mat,
            rotation: [1.0, 0.0, 0.0, 0.0],
        };
        let before = m.batch_count();
        let mut lanes = Vec::new();
        for e in 0..3 * LANES as u32 {
            lanes.push(m.place(&mut s, &el(1_000_000 + e), None).unwrap());
        }
        assert_eq!(m.batch_count(), before + 3, "three full made batches");
        // One lane of the first batch, then one of the second.
        let holes = [lanes[2], lanes[LANES + 5]];
        for at in holes {
            m.vacate(&mut s, at);
        }
        let mut filled: Vec<LaneRef> = (0..2)
            .map(|e| m.place(&mut s, &el(2_000_000 + e), None).unwrap())
            .collect();
        filled.sort_by_key(|at| (at.batch, at.lane));
        assert_eq!(m.batch_count(), before + 3, "no batch made");
        assert_eq!(filled, holes.to_vec());
        // Full again: the next element goes to a new batch.
        m.place(&mut s, &el(3_000_000), None).unwrap();
        assert_eq!(m.batch_count(), before + 4);
    }
}
