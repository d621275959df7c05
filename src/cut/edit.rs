//! Editing the tissue's topology: vertex release at a lattice point, and
//! writing changed elements back into the model with the momentum of the
//! vertices touched kept.

#![allow(clippy::needless_range_loop)]

use super::Cutter;
use crate::fixed::FixedVec;
use crate::model::{Full, Model, RestElement, State};
use crate::tissue::{Home, Topology};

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

impl Cutter {
    /// Queues element `e` to be written into the model (once: the list
    /// has room for every element).
    pub(crate) fn mark_dirty(&mut self, e: u32) -> Result<(), Full> {
        if !self.is_dirty[e as usize] {
            self.dirty.try_push(e).map_err(|_| Full::Elements)?;
            self.is_dirty[e as usize] = true;
        }
        Ok(())
    }

    /// Makes the vertices at lattice point `p` follow the groups there:
    /// each group's elements share one vertex, different groups different
    /// ones. New copies take the state of the vertex their group used, or
    /// of any vertex at `p`, or `fresh` (a new point's interpolated
    /// displacement and velocity; at rest when an anchor holds `p`).
    /// Returns the copies made.
    pub(crate) fn resolve_point(
        &mut self,
        t: &mut Topology,
        model: &mut Model,
        state: &mut State,
        p: [u32; 3],
        fresh: Option<([f32; 3], [f32; 3])>,
    ) -> Result<u32, Full> {
        if !t.point[t.point_index(p)] {
            return Ok(0);
        }
        let (el, grp, k) = t.groups_at(p);
        // The vertex each element uses at p now.
        let mut used = [u32::MAX; 8];
        for i in 0..k {
            if let Some((_, v)) = t.vertex_at(el[i], p) {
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
                                t.fixed[s],
                            )
                        }
                        // An anchor holds its points at rest: a point made
                        // there stays at rest, not where the element's
                        // displacement would put it (it would be held
                        // there, sunk, for good).
                        (None, Some(_)) if t.anchored(p) => ([0.0; 3], [0.0; 3], true),
                        (None, Some((u, vel))) => (u, vel, false),
                        (None, None) => ([0.0; 3], [0.0; 3], t.anchored(p)),
                    };
                    let v = model.add_vertex(state, p, u, vel)?;
                    // As much room as the model's vertices.
                    t.vlattice.try_push(p).map_err(|_| Full::Vertices)?;
                    t.fixed.try_push(fixed).map_err(|_| Full::Vertices)?;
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
            match t.vertex_at(e, p) {
                Some((_, old)) if old == v => {}
                Some((j, old)) => {
                    self.momentum.touch(model, state, old)?;
                    let s = t.vstart[e as usize] as usize;
                    t.vpool[s + j] = v;
                    self.mark_dirty(e)?;
                }
                None => {
                    t.push_vertex(e, v)?;
                    self.mark_dirty(e)?;
                }
            }
            self.momentum.touch(model, state, v)?;
        }
        Ok(copies)
    }

    /// Writes every dirty element into the model, refreshes the masses
    /// of the vertices touched, and restores the linear momentum they had
    /// (new vertices are given velocities by interpolation, and shares of
    /// mass move between vertices; a uniform velocity change over the
    /// touched free vertices puts back what that changed).
    pub(crate) fn commit(
        &mut self,
        t: &mut Topology,
        model: &mut Model,
        state: &mut State,
    ) -> Result<(), Full> {
        let mut lattice = [[0u32; 3]; 512];
        let mut i = 0;
        while i < self.dirty.len() {
            let e = self.dirty[i];
            i += 1;
            let ei = e as usize;
            self.is_dirty[ei] = false;
            let (keep, rotation) = match t.home[ei] {
                Home::Placed(at) => (Some(at), model.lane_rotation(state, at)),
                Home::New(rotation) => (None, rotation),
                Home::Retired => continue,
            };
            if !t.alive[ei] {
                if let Some(at) = keep {
                    for v in model.lane_vertices(at) {
                        self.momentum.touch(model, state, v)?;
                    }
                    model.vacate(state, at);
                }
                t.home[ei] = Home::Retired;
                continue;
            }
            let n = t.vlen[ei] as usize;
            if n > lattice.len() {
                return Err(Full::VertexCount);
            }
            for (j, &v) in t.verts(e).iter().enumerate() {
                lattice[j] = t.vlattice[v as usize];
            }
            if let Some(at) = keep {
                for v in model.lane_vertices(at) {
                    self.momentum.touch(model, state, v)?;
                }
            }
            let l = t.level[ei] as u32;
            let el = RestElement {
                element: e,
                vertices: &t.vpool[t.vstart[ei] as usize..t.vstart[ei] as usize + n],
                lattice: &lattice[..n],
                origin: t.block[ei].map(|b| b << l),
                voxels: t.voxels_of(e),
                mass: t.mass[ei],
                material: t.materials[t.material[ei] as usize],
                rotation,
            };
            t.home[ei] = Home::Placed(model.place(state, &el, keep)?);
            for j in 0..n {
                let v = t.vpool[t.vstart[ei] as usize + j];
                self.momentum.touch(model, state, v)?;
            }
        }
        self.dirty.clear();
        // Masses, then momentum.
        let mut after = [0f64; 3];
        let mut free_mass = 0f64;
        for k in 0..self.momentum.vertices.len() {
            let v = self.momentum.vertices[k] as usize;
            model.refresh_vertex(v, t.fixed[v]);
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
