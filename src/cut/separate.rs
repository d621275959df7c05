//! Separation: tearing (paper §3.2: a connection is released when the
//! force across it exceeds the separation threshold) and the scalpel's
//! blade, then vertex release at every corner of a released face.
//!
//! **Tearing.** Across the voxel face between level-0 elements `A`
//! (below, along axis `n`) and `B` (above), the tension is
//! `T = ½ Σ (f_B − f_A) · n` over the face's four vertices, with `f_X`
//! the restoring force element `X` puts on the vertex in phase (a): the
//! two sides pulling the face apart. The face is released when `T`
//! exceeds the smaller tear force of the two materials (the failure
//! stress over the face, `σ_f h²`).
//! Elements are screened in a round robin over the batches (every
//! level-0 element once per `tear_sweep` ticks): a face can only carry
//! `T > t` if one side pulls a vertex with more than `t / 4`, so the
//! screen misses nothing. Tearing acts between level-0 elements; larger
//! elements at a crack are refined first, so the crack spreads inward one
//! level per cycle.
//!
//! **Blade.** The cutting edge is the tool's segment (a capsule's axis).
//! Between two ticks it sweeps the quadrilateral of its old and new
//! segments; every connection whose dual edge (the segment between the
//! two voxels' deformed centres) crosses that surface is released, so a
//! fast stroke cuts without gaps.

#![allow(clippy::needless_range_loop)]

use super::{CutReport, Cutter, ToolMode};
use crate::model::{LaneRef, Model, State, Tool, Workspace};
use crate::tissue::{Tissue, Topology};

/// True when segment `[p, q]` crosses triangle `(a, b, c)`
/// (Möller–Trumbore, in double precision).
fn segment_hits_triangle(p: [f64; 3], q: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> bool {
    let sub = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let cross = |x: [f64; 3], y: [f64; 3]| {
        [
            x[1] * y[2] - x[2] * y[1],
            x[2] * y[0] - x[0] * y[2],
            x[0] * y[1] - x[1] * y[0],
        ]
    };
    let dot = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let d = sub(q, p);
    let (e1, e2) = (sub(b, a), sub(c, a));
    let h = cross(d, e2);
    let det = dot(e1, h);
    if det.abs() < 1e-30 {
        return false;
    }
    let f = 1.0 / det;
    let s = sub(p, a);
    let u = f * dot(s, h);
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let qv = cross(s, e1);
    let v = f * dot(d, qv);
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = f * dot(e2, qv);
    (0.0..=1.0).contains(&t)
}

/// The mean displacement of element `e`'s vertices.
fn mean_u_of(t: &Topology, state: &State, e: u32) -> [f64; 3] {
    let vs = t.verts(e);
    let n = vs.len() as f64;
    let mut mean_u = [0f64; 3];
    for &v in vs {
        for k in 0..3 {
            mean_u[k] += state.u[k][v as usize] as f64 / n;
        }
    }
    mean_u
}

/// Deformed centre of voxel `p`: the mean of its element's vertices
/// for a level-0 element; for a larger one the rest centre moved by
/// the element's mean displacement.
fn centre(t: &Topology, state: &State, p: [u32; 3]) -> [f64; 3] {
    let h = t.voxel_size;
    let rest = p.map(|x| (x as f64 + 0.5) * h);
    let Some(e) = t.element_at(p) else {
        return rest;
    };
    let mean_u = mean_u_of(t, state, e);
    [0, 1, 2].map(|k| rest[k] + mean_u[k])
}

impl Cutter {
    /// Finding: tearing and the blade. Every face found goes to the
    /// pending queue (released by [`Cutter::release_faces`]).
    pub(crate) fn find(
        &mut self,
        tissue: &mut Tissue,
        ws: &Workspace,
        tools: &[Option<(Tool, ToolMode)>],
    ) -> CutReport {
        let Tissue {
            topology: t,
            model,
            state,
        } = tissue;
        let mut c = CutReport::default();
        self.touched_points.clear();
        self.new_visit_round();
        let blade = |i: usize| {
            tools
                .get(i)
                .copied()
                .flatten()
                .filter(|(_, m)| *m == ToolMode::Blade)
                .map(|(edge, _)| edge)
        };
        for (i, prev) in self.blade_prev.iter_mut().enumerate() {
            if blade(i).is_none() {
                *prev = None;
            }
        }
        if !self.room_for_one(t, model, &mut c) {
            return c;
        }
        if self.params.tearing {
            self.tear(t, model, ws, &mut c);
        }
        for i in 0..tools.len().min(self.blade_prev.len()) {
            if let Some(edge) = blade(i) {
                self.blade(t, model, state, i, &edge, &mut c);
            }
        }
        c.pending = self.pending.len() as u32;
        c
    }

    /// Releasing: up to `faces` waiting faces, oldest first, then vertex
    /// release where they were released, on top of this tick's report.
    pub(crate) fn release_faces(&mut self, tissue: &mut Tissue, faces: u32, c: &mut CutReport) {
        let Tissue {
            topology: t,
            model,
            state,
        } = tissue;
        if !self.stopped {
            self.release_pending(t, faces, c);
        }
        c.pending = self.pending.len() as u32;
        if !self.touched_points.is_empty() {
            self.momentum.begin();
            for k in 0..self.touched_points.len() {
                let p = t.point_of(self.touched_points[k] as usize);
                match self.resolve_point(t, model, state, p, None) {
                    Ok(n) => c.splits += n,
                    Err(full) => {
                        self.out_of_room(full, c);
                        break;
                    }
                }
                // Coarse elements at the new surface wait to be refined.
                let (el, _, n) = t.groups_at(p);
                let queued = el[..n]
                    .iter()
                    .try_for_each(|&e| self.queue.push(e, t.level[e as usize]));
                if let Err(full) = queued {
                    self.out_of_room(full, c);
                    break;
                }
            }
            if let Err(full) = self.commit(t, model, state) {
                self.out_of_room(full, c);
            }
        }
        self.totals.separations += c.released as u64;
        self.totals.torn += c.torn as u64;
        self.totals.splits += c.splits as u64;
    }

    /// A face found crossed (by the blade) or torn: queued to be
    /// released (at once only when the queue is full). False when it was
    /// released or queued already.
    fn cross(&mut self, t: &mut Topology, p: [u32; 3], axis: usize, c: &mut CutReport) -> bool {
        let i = t.voxel_index(p);
        let bits = t.released[i];
        if bits & ((1 | super::PENDING) << axis) != 0 {
            return false;
        }
        if self
            .pending
            .try_push_back((i as u32) << 2 | axis as u32)
            .is_ok()
        {
            t.released[i] |= super::PENDING << axis;
        } else {
            self.release_face(t, p, axis, c);
        }
        true
    }

    /// Releases waiting faces, oldest first, while the face budget lasts.
    fn release_pending(&mut self, t: &mut Topology, faces: u32, c: &mut CutReport) {
        while c.released < faces {
            let Some(f) = self.pending.pop_front() else {
                break;
            };
            let (i, axis) = ((f >> 2) as usize, (f & 3) as usize);
            t.released[i] &= !(super::PENDING << axis);
            let p = t.voxel_at(i);
            self.release_face(t, p, axis, c);
        }
    }

    /// Releases the face between voxel `p` and `p + e_axis`.
    fn release_face(&mut self, t: &mut Topology, p: [u32; 3], axis: usize, c: &mut CutReport) {
        let i = t.voxel_index(p);
        if t.released[i] & (1 << axis) != 0 {
            return;
        }
        t.released[i] |= 1 << axis;
        c.released += 1;
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for k in 0..4u32 {
            let mut q = p;
            q[axis] += 1;
            q[u] += k & 1;
            q[v] += k >> 1;
            let pi = t.point_index(q);
            t.rel_point[pi] = true;
            // Each point at most once a round: the list's room (one per
            // lattice point) always suffices.
            if self.first_visit(pi) && self.touched_points.try_push(pi as u32).is_err() {
                self.out_of_room(crate::model::Full::Vertices, c);
            }
        }
    }

    /// Forces of a level-0 element on its corners, by corner index
    /// `x + 2y + 4z`.
    fn corner_forces(&self, model: &Model, ws: &Workspace, at: LaneRef) -> [[f32; 3]; 8] {
        let mut f = [[0f32; 3]; 8];
        for i in 0..8 {
            let o = model.lane_offset(at, i);
            let k = (o[0] + 2 * o[1] + 4 * o[2]) as usize & 7;
            f[k] = model.lane_force(ws, at, i);
        }
        f
    }

    /// One share of the tearing screen.
    fn tear(&mut self, t: &mut Topology, model: &Model, ws: &Workspace, c: &mut CutReport) {
        let nb = model.batch_count();
        if nb == 0 {
            return;
        }
        let per_tick = nb.div_ceil(self.params.tear_sweep.max(1) as usize);
        for _ in 0..per_tick {
            let b = self.sweep_batch % nb;
            self.sweep_batch = (b + 1) % nb;
            // Level-0 elements have 8 vertices: other batches are skipped.
            let Some(peak) = model.batch_peak_force2::<8>(ws, b) else {
                continue;
            };
            for lane in 0..crate::model::LANES as u8 {
                let at = LaneRef {
                    batch: b as u32,
                    lane,
                };
                let e = model.lane_element(at);
                if e == u32::MAX || t.level[e as usize] != 0 {
                    continue;
                }
                c.screened += 1;
                let thr_a =
                    t.materials[t.material[e as usize] as usize].tear_force(t.voxel_size) as f32;
                if peak[lane as usize] < (thr_a / 4.0).powi(2) {
                    continue;
                }
                let fa = self.corner_forces(model, ws, at);
                let p = t.block[e as usize];
                for axis in 0..3 {
                    for up in [false, true] {
                        let mut q = p.map(|x| x as i64);
                        q[axis] += if up { 1 } else { -1 };
                        if !t.occupied(q) {
                            continue;
                        }
                        let q = q.map(|x| x as u32);
                        let lo = if up { p } else { q };
                        if t.released[t.voxel_index(lo)] & ((1 | super::PENDING) << axis) != 0 {
                            continue;
                        }
                        let Some(n) = t.element_at(q) else {
                            continue;
                        };
                        if t.level[n as usize] != 0 {
                            continue;
                        }
                        let fb = self.corner_forces(model, ws, t.placed(n));
                        let (f_lo, f_hi) = if up { (&fa, &fb) } else { (&fb, &fa) };
                        let bit = 1usize << axis;
                        let mut tension = 0f32;
                        for k in 0..8usize {
                            if k & bit == 0 {
                                // Corner k of the upper voxel is corner
                                // k | bit of the lower one.
                                tension += 0.5 * (f_hi[k][axis] - f_lo[k | bit][axis]);
                            }
                        }
                        let thr_b = t.materials[t.material[n as usize] as usize]
                            .tear_force(t.voxel_size) as f32;
                        if tension > thr_a.min(thr_b) && self.cross(t, lo, axis, c) {
                            c.torn += 1;
                        }
                    }
                }
            }
        }
    }

    /// The mean displacement of element `e`'s vertices, computed once per
    /// sweep round.
    fn mean_displacement(&mut self, t: &Topology, state: &State, e: u32) -> [f64; 3] {
        let ei = e as usize;
        if self.mean_round[ei] != self.sweep_round {
            self.mean_u[ei] = mean_u_of(t, state, e);
            self.mean_round[ei] = self.sweep_round;
        }
        self.mean_u[ei]
    }

    /// Releases the connections the blade's edge crossed since last tick.
    fn blade(
        &mut self,
        t: &mut Topology,
        model: &Model,
        state: &State,
        id: usize,
        tool: &Tool,
        c: &mut CutReport,
    ) {
        let (a1, b1) = tool.segment();
        let Some((a0, b0)) = self.blade_prev[id].replace((a1, b1)) else {
            return;
        };
        let pts = [a0, b0, a1, b1];
        let lo = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min));
        let hi = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max));
        // Where the crossed voxels rest: the box moved back by each
        // tile's displacements, within the tile.
        let mut qlo = [f32::INFINITY; 3];
        let mut qhi = [f32::NEG_INFINITY; 3];
        for (tile, &(rlo, rhi)) in model.tile_rest.iter().enumerate() {
            let [umin, umax] = state.tile_u[tile];
            let l = [0, 1, 2].map(|k| (lo[k] - umax[k]).max(rlo[k]));
            let h = [0, 1, 2].map(|k| (hi[k] - umin[k]).min(rhi[k]));
            if (0..3).all(|k| l[k] <= h[k]) {
                for k in 0..3 {
                    qlo[k] = qlo[k].min(l[k]);
                    qhi[k] = qhi[k].max(h[k]);
                }
            }
        }
        if (0..3).any(|k| qlo[k] > qhi[k]) {
            return;
        }
        let h = t.voxel_size as f32;
        let v0 = [0, 1, 2].map(|k| ((qlo[k] / h).floor() as i64 - 1).max(0) as u32);
        let v1 =
            [0, 1, 2].map(|k| ((qhi[k] / h).ceil() as i64 + 1).clamp(0, t.dims[k] as i64) as u32);
        if a0 == a1 && b0 == b1 {
            return; // the edge did not move: it swept nothing
        }
        let f = |p: [f32; 3]| p.map(|x| x as f64);
        let (a0, b0, a1, b1) = (f(a0), f(b0), f(a1), f(b1));
        // A segment can cross a triangle only if its ends are not strictly
        // on one side of the triangle's plane: a cheap filter before the
        // full test (they can disagree only within rounding, for a
        // crossing at a segment's very end).
        let plane = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
            let (u, v) = (
                [0, 1, 2].map(|k| b[k] - a[k]),
                [0, 1, 2].map(|k| c[k] - a[k]),
            );
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            (n, n[0] * a[0] + n[1] * a[1] + n[2] * a[2])
        };
        let planes = [plane(a0, b0, b1), plane(a0, b1, a1)];
        let side =
            |(n, d): ([f64; 3], f64), x: [f64; 3]| n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - d;
        let apart =
            |k: usize, p: [f64; 3], q: [f64; 3]| side(planes[k], p) * side(planes[k], q) > 0.0;
        // Each voxel's deformed centre once: the box's centres first (when
        // the box fits the scratch), then the dual edges out of each voxel.
        let n = [0, 1, 2].map(|k| (v1[k] - v0[k]) as usize);
        let mut cached = n[0] * n[1] * n[2] <= self.blade_centres.capacity();
        self.blade_centres.clear();
        if cached {
            self.sweep_round = self.sweep_round.wrapping_add(1);
            if self.sweep_round == 0 {
                self.mean_round.fill(0);
                self.sweep_round = 1;
            }
            let h = t.voxel_size;
            for z in v0[2]..v1[2] {
                for y in v0[1]..v1[1] {
                    for x in v0[0]..v1[0] {
                        let p = [x, y, z];
                        let rest = p.map(|x| (x as f64 + 0.5) * h);
                        let c = match t.element_at(p) {
                            None => rest,
                            Some(e) => {
                                let u = self.mean_displacement(t, state, e);
                                [0, 1, 2].map(|k| rest[k] + u[k])
                            }
                        };
                        cached &= self.blade_centres.try_push(c).is_ok();
                    }
                }
            }
        }
        let at = |s: &Self, t: &Topology, p: [u32; 3]| -> [f64; 3] {
            if cached && (0..3).all(|k| p[k] < v1[k]) {
                let i = [0, 1, 2].map(|k| (p[k] - v0[k]) as usize);
                s.blade_centres[(i[2] * n[1] + i[1]) * n[0] + i[0]]
            } else {
                centre(t, state, p)
            }
        };
        for z in v0[2]..v1[2] {
            for y in v0[1]..v1[1] {
                for x in v0[0]..v1[0] {
                    let p = [x, y, z];
                    if t.cells[t.voxel_index(p)] == 0 {
                        continue;
                    }
                    c.swept += 1;
                    let cp = at(self, t, p);
                    for axis in 0..3 {
                        let mut q = p.map(|x| x as i64);
                        q[axis] += 1;
                        if !t.occupied(q)
                            || t.released[t.voxel_index(p)] & ((1 | super::PENDING) << axis) != 0
                        {
                            continue;
                        }
                        let cq = at(self, t, q.map(|x| x as u32));
                        if !apart(0, cp, cq) && segment_hits_triangle(cp, cq, a0, b0, b1)
                            || !apart(1, cp, cq) && segment_hits_triangle(cp, cq, a0, b1, a1)
                        {
                            self.cross(t, p, axis, c);
                        }
                    }
                }
            }
        }
    }
}
