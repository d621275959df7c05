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

/// The least and greatest corner of the box around `pts`.
fn box_of(pts: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let lo = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min));
    let hi = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max));
    (lo, hi)
}

/// A rest box (least, greatest corner), m.
type RestBox = ([f32; 3], [f32; 3]);

/// The made vertices' (`static_nv..nv`) rest box and displacement range
/// now; `None` when there are none.
fn made_ranges(model: &Model, state: &State) -> Option<(RestBox, [[f32; 3]; 2])> {
    let (v0, v1) = (model.static_nv, model.nv);
    if v0 == v1 {
        return None;
    }
    let (mut rest, mut u) = (([0f32; 3], [0f32; 3]), [[0f32; 3]; 2]);
    for k in 0..3 {
        (rest.0[k], rest.1[k]) = crate::model::min_max(&model.rest[k][v0..v1]);
        (u[0][k], u[1][k]) = crate::model::min_max(&state.u[k][v0..v1]);
    }
    Some((rest, u))
}

/// The level of the blocks by which the blade's sweep passes over tissue
/// that cannot come near it (8 voxels a side).
const PRUNE_LEVEL: u8 = 3;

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
        let (lo, hi) = box_of(&[a0, b0, a1, b1]);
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
        // Candidates by element: a voxel's deformed centre is its rest
        // centre moved by its element's mean displacement, so each
        // element that meets the box gives the sub-box of its voxels whose
        // centres can be within a voxel of the swept quad's box (`near`);
        // only those are examined. A face is tested from its lower voxel
        // when that one is near, else from its upper one when that one is
        // near: every face with an end near the quad, each once. A dual
        // edge that crosses the quad with neither end within a voxel of
        // its box would be longer than two voxels.
        let hh = t.voxel_size;
        let glo = [0, 1, 2].map(|k| lo[k] as f64 - hh);
        let ghi = [0, 1, 2].map(|k| hi[k] as f64 + hh);
        let near = |c: [f64; 3]| (0..3).all(|k| c[k] >= glo[k] && c[k] <= ghi[k]);
        let crosses = |cp: [f64; 3], cq: [f64; 3]| {
            !apart(0, cp, cq) && segment_hits_triangle(cp, cq, a0, b0, b1)
                || !apart(1, cp, cq) && segment_hits_triangle(cp, cq, a0, b1, a1)
        };
        self.sweep_round = self.sweep_round.wrapping_add(1);
        if self.sweep_round == 0 {
            self.mean_round.fill(0);
            self.sweep_round = 1;
        }
        self.blade_hits.clear();
        // The voxels whose faces can be tested: the box and one layer
        // above it along each axis (upper voxels of the box's faces).
        let w1 = [0, 1, 2].map(|k| (v1[k] + 1).min(t.dims[k]));
        // Elements above the level of 8-voxel blocks (few) each on its
        // own; the rest by those blocks: a block is passed over when its
        // voxels' centres, moved by any displacement of a vertex resting
        // in it (the ranges, taken now, of the tiles and of the made
        // vertices whose rest boxes meet it), cannot come near.
        let top = (t.lut.levels() - 1) as u8;
        let g = [glo, ghi];
        for l in PRUNE_LEVEL.min(top) + 1..=top {
            let b0 = v0.map(|x| x >> l);
            let b1 = w1.map(|x| ((x - 1) >> l) + 1);
            self.blade_block(t, state, l, [b0, b1], [v0, v1, w1], g, near, crosses, c);
        }
        let pl = PRUNE_LEVEL.min(top);
        self.range_round = self.range_round.wrapping_add(1);
        if self.range_round == 0 {
            self.tile_round.fill(0);
            self.range_round = 1;
        }
        let made = made_ranges(model, state);
        let tol = 1e-6 * hh;
        let t0 = v0.map(|x| x >> pl);
        let t1 = w1.map(|x| ((x - 1) >> pl) + 1);
        for tz in t0[2]..t1[2] {
            for ty in t0[1]..t1[1] {
                for tx in t0[0]..t1[0] {
                    let tb = [tx, ty, tz];
                    let bm0 = tb.map(|x| (x << pl) as f64 * hh - tol);
                    let bm1 = tb.map(|x| ((x + 1) << pl) as f64 * hh + tol);
                    let meets = |(lo, hi): RestBox| {
                        (0..3).all(|k| lo[k] as f64 <= bm1[k] && hi[k] as f64 >= bm0[k])
                    };
                    let (mut ulo, mut uhi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                    for tile in 0..model.tile_rest.len() {
                        if meets(model.tile_rest[tile]) {
                            let [lo, hi] = self.tile_range(model, state, tile);
                            for k in 0..3 {
                                ulo[k] = ulo[k].min(lo[k]);
                                uhi[k] = uhi[k].max(hi[k]);
                            }
                        }
                    }
                    if let Some((rest, [lo, hi])) = made
                        && meets(rest)
                    {
                        for k in 0..3 {
                            ulo[k] = ulo[k].min(lo[k]);
                            uhi[k] = uhi[k].max(hi[k]);
                        }
                    }
                    let reach = (0..3).all(|k| {
                        ulo[k] <= uhi[k]
                            && bm1[k] - 0.5 * hh + uhi[k] as f64 + tol >= glo[k]
                            && bm0[k] + 0.5 * hh + ulo[k] as f64 - tol <= ghi[k]
                    });
                    if !reach {
                        continue;
                    }
                    for l in 0..=pl {
                        let sh = pl - l;
                        let b0 = [0, 1, 2].map(|k| (tb[k] << sh).max(v0[k] >> l));
                        let b1 = [0, 1, 2].map(|k| ((tb[k] + 1) << sh).min(((w1[k] - 1) >> l) + 1));
                        self.blade_block(t, state, l, [b0, b1], [v0, v1, w1], g, near, crosses, c);
                    }
                }
            }
        }
        // Queued in the order of a sweep over the box (voxel index, then
        // axis), whatever order the elements gave them.
        self.blade_hits.as_mut_slice().sort_unstable();
        for k in 0..self.blade_hits.len() {
            let f = self.blade_hits[k];
            let p = t.voxel_at((f >> 2) as usize);
            self.cross(t, p, (f & 3) as usize, c);
        }
    }

    /// The blade's candidates among the elements of level `l` at blocks
    /// `b0..b1` (of that level): each element whose voxels can come
    /// within a voxel of the swept quad's box (`[glo, ghi]`) gives the
    /// voxels of the box `v0..v1` and of its layer above (to `w1`) whose
    /// deformed centres are near, to [`Cutter::blade_voxel`].
    #[allow(clippy::too_many_arguments)]
    fn blade_block(
        &mut self,
        t: &mut Topology,
        state: &State,
        l: u8,
        [b0, b1]: [[u32; 3]; 2],
        [v0, v1, w1]: [[u32; 3]; 3],
        [glo, ghi]: [[f64; 3]; 2],
        near: impl Fn([f64; 3]) -> bool + Copy,
        crosses: impl Fn([f64; 3], [f64; 3]) -> bool + Copy,
        c: &mut CutReport,
    ) {
        let hh = t.voxel_size;
        for bz in b0[2]..b1[2] {
            for by in b0[1]..b1[1] {
                for bx in b0[0]..b1[0] {
                    let b = [bx, by, bz];
                    let Some(e) = t.lut.layer(l).get(b) else {
                        continue;
                    };
                    let ei = e as usize;
                    if !t.alive[ei] || t.level[ei] != l || t.block[ei] != b {
                        continue;
                    }
                    // Its mean displacement lies within its vertices'
                    // range: an element whose voxels cannot come near is
                    // passed over without computing its mean.
                    let (mut ulo, mut uhi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                    for &v in t.verts(e) {
                        for k in 0..3 {
                            let x = state.u[k][v as usize];
                            ulo[k] = ulo[k].min(x);
                            uhi[k] = uhi[k].max(x);
                        }
                    }
                    let tol = 1e-6 * hh;
                    let reach = (0..3).all(|k| {
                        let r0 = ((b[k] << l) as f64 + 0.5) * hh + ulo[k] as f64 - tol;
                        let r1 = (((b[k] + 1) << l) as f64 - 0.5) * hh + uhi[k] as f64 + tol;
                        r1 >= glo[k] && r0 <= ghi[k]
                    });
                    if !reach {
                        continue;
                    }

                    let m = self.mean_displacement(t, state, e);
                    // Rest centres `(x + ½) h` with `(x + ½) h + m` inside
                    // `[glo, ghi]`, a voxel of room for rounding.
                    let p0 = [0, 1, 2].map(|k| {
                        let x = ((glo[k] - m[k]) / hh - 0.5).floor() as i64 - 1;
                        x.max((b[k] << l) as i64).max(v0[k] as i64) as u32
                    });
                    let p1 = [0, 1, 2].map(|k| {
                        let x = ((ghi[k] - m[k]) / hh - 0.5).ceil() as i64 + 2;
                        x.min(((b[k] + 1) << l) as i64).min(w1[k] as i64).max(0) as u32
                    });
                    for z in p0[2]..p1[2] {
                        for y in p0[1]..p1[1] {
                            for x in p0[0]..p1[0] {
                                let p = [x, y, z];
                                if (l > 0 && !t.holds(e, p)) || t.cells[t.voxel_index(p)] == 0 {
                                    continue;
                                }
                                let rest = p.map(|x| (x as f64 + 0.5) * hh);
                                let cp = [0, 1, 2].map(|k| rest[k] + m[k]);
                                if near(cp) {
                                    self.blade_voxel(t, state, p, cp, [v0, v1], near, crosses, c);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// Tile `tile`'s displacement range now (its vertices' least and
    /// greatest), taken once per sweep round.
    fn tile_range(&mut self, model: &Model, state: &State, tile: usize) -> [[f32; 3]; 2] {
        if self.tile_round[tile] != self.range_round {
            let (v0, v1) = model.tiles[tile].vertices;
            let (v0, v1) = (v0 as usize, v1 as usize);
            let mut r = [[0f32; 3]; 2];
            for k in 0..3 {
                (r[0][k], r[1][k]) = crate::model::min_max(&state.u[k][v0..v1]);
            }
            self.tile_ranges[tile] = r;
            self.tile_round[tile] = self.range_round;
        }
        self.tile_ranges[tile]
    }

    /// The blade's tests at voxel `p` (deformed centre `cp`, near the
    /// swept quad): its faces towards `+axis` when `p` is in the box
    /// `v`, and towards `−axis` when the voxel below is in the box and not
    /// near (a near one tests that face itself). A crossed face is kept
    /// in `blade_hits` (crossed at once when they are full).
    #[allow(clippy::too_many_arguments)]
    fn blade_voxel(
        &mut self,
        t: &mut Topology,
        state: &State,
        p: [u32; 3],
        cp: [f64; 3],
        [v0, v1]: [[u32; 3]; 2],
        near: impl Fn([f64; 3]) -> bool,
        crosses: impl Fn([f64; 3], [f64; 3]) -> bool,
        c: &mut CutReport,
    ) {
        let inside = |p: [u32; 3]| (0..3).all(|k| p[k] >= v0[k] && p[k] < v1[k]);
        let open = |t: &Topology, p: [u32; 3], axis: usize| {
            t.released[t.voxel_index(p)] & ((1 | super::PENDING) << axis) == 0
        };
        let mut examined = false;
        for axis in 0..3 {
            if inside(p) {
                examined = true;
                let mut q = p.map(|x| x as i64);
                q[axis] += 1;
                if t.occupied(q) && open(t, p, axis) {
                    let cq = self.centre_of(t, state, q.map(|x| x as u32));
                    if crosses(cp, cq) {
                        self.hit(t, p, axis, c);
                    }
                }
            }
            if p[axis] > v0[axis] {
                let mut r = p;
                r[axis] -= 1;
                if inside(r) && t.cells[t.voxel_index(r)] != 0 && open(t, r, axis) {
                    examined = true;
                    let cr = self.centre_of(t, state, r);
                    if !near(cr) && crosses(cr, cp) {
                        self.hit(t, r, axis, c);
                    }
                }
            }
        }
        c.swept += examined as u32;
    }

    /// Keeps the blade's crossing of face `(p, axis)` for this tick's
    /// queueing in sweep order (crossed at once if the room is used up).
    fn hit(&mut self, t: &mut Topology, p: [u32; 3], axis: usize, c: &mut CutReport) {
        let key = (t.voxel_index(p) as u32) << 2 | axis as u32;
        if self.blade_hits.try_push(key).is_err() {
            self.cross(t, p, axis, c);
        }
    }

    /// The deformed centre of voxel `p`, as [`centre`] gives it, its
    /// element's mean displacement computed once per sweep round.
    fn centre_of(&mut self, t: &Topology, state: &State, p: [u32; 3]) -> [f64; 3] {
        let rest = p.map(|x| (x as f64 + 0.5) * t.voxel_size);
        match t.element_at(p) {
            None => rest,
            Some(e) => {
                let u = self.mean_displacement(t, state, e);
                [0, 1, 2].map(|k| rest[k] + u[k])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cut::CutParams;
    use crate::model::ToolShape;

    /// A 16³ cube (1 mm voxels) bent far from rest: its top sags by up
    /// to 10 mm along x and leans by up to 4 mm along y, so the tiles'
    /// displacement ranges, and the box they give the sweep, are wide.
    fn bent() -> (Tissue, Workspace, Cutter) {
        displaced(|r| {
            let s = (r[2] / 16.0) * (r[0] / 16.0) * (1.0 - r[0] / 16.0) * 4.0;
            [0.3 * (r[1] / 16.0), 4.0 * s * (r[0] / 16.0), -10.0 * s]
        })
    }

    /// A 16³ cube (1 mm voxels) whose vertex at rest `r` (mm) is
    /// displaced by `u(r)` (mm), with its tiles' ranges taken.
    fn displaced(u: impl Fn([f32; 3]) -> [f32; 3]) -> (Tissue, Workspace, Cutter) {
        let (l, model) = crate::tissue::testing::cube(16, &[]);
        let mat = crate::tissue::testing::MATERIAL;
        let mut tissue = Tissue::new(l, model, &[mat], &[]);
        let (model, state) = (&tissue.model, &mut tissue.state);
        for v in 0..model.nv {
            let d = u([0, 1, 2].map(|k| model.rest[k][v] * 1e3));
            for k in 0..3 {
                state.u[k][v] = d[k] * 1e-3;
            }
        }
        for (tile, t) in model.tiles.iter().enumerate() {
            let vs = t.vertices.0 as usize..t.vertices.1 as usize;
            for k in 0..3 {
                let (lo, hi) = crate::model::min_max(&state.u[k][vs.clone()]);
                state.tile_u[tile][0][k] = lo;
                state.tile_u[tile][1][k] = hi;
            }
        }
        let ws = Workspace::new(&tissue.model);
        let cut = CutParams {
            tearing: false,
            ..CutParams::default()
        };
        let cutter = Cutter::new(&tissue, cut);
        (tissue, ws, cutter)
    }

    /// A blade along y at `x` mm, its edge at height `z` mm.
    fn blade(x: f32, z: f32) -> Tool {
        let r = std::f32::consts::FRAC_1_SQRT_2;
        Tool {
            shape: ToolShape::Capsule {
                radius: 0.1e-3,
                half_length: 30e-3,
            },
            position: [x * 1e-3, 8e-3, z * 1e-3],
            orientation: [r, r, 0.0, 0.0],
        }
    }

    /// Voxel `p`'s deformed centre, computed on its own.
    fn centre_at(tissue: &Tissue, p: [u32; 3]) -> [f64; 3] {
        let t = &tissue.topology;
        let rest = p.map(|x| (x as f64 + 0.5) * t.voxel_size);
        let u = t
            .element_at(p)
            .map_or([0.0; 3], |e| mean_u_of(t, &tissue.state, e));
        [0, 1, 2].map(|k| rest[k] + u[k])
    }

    /// The box the edge swept from `a` to `b`.
    fn swept(a: &Tool, b: &Tool) -> ([f32; 3], [f32; 3]) {
        let ((a0, b0), (a1, b1)) = (a.segment(), b.segment());
        box_of(&[a0, b0, a1, b1])
    }

    /// Every face of the grid whose dual edge crosses the quad the edge
    /// swept from `a` to `b`, tested one by one, in the queue's order.
    fn every_face_crossed(tissue: &Tissue, a: &Tool, b: &Tool) -> Vec<u32> {
        let t = &tissue.topology;
        let centre = |p: [u32; 3]| centre_at(tissue, p);
        let f = |p: [f32; 3]| p.map(|x| x as f64);
        let ((a0, b0), (a1, b1)) = (a.segment(), b.segment());
        let (a0, b0, a1, b1) = (f(a0), f(b0), f(a1), f(b1));
        let mut found = Vec::new();
        for i in 0..t.cells.len() {
            let p = t.voxel_at(i);
            if t.cells[i] == 0 {
                continue;
            }
            for axis in 0..3 {
                let mut q = p.map(|x| x as i64);
                q[axis] += 1;
                if !t.occupied(q) {
                    continue;
                }
                let (cp, cq) = (centre(p), centre(q.map(|x| x as u32)));
                if segment_hits_triangle(cp, cq, a0, b0, b1)
                    || segment_hits_triangle(cp, cq, a0, b1, a1)
                {
                    found.push((i as u32) << 2 | axis as u32);
                }
            }
        }
        found
    }

    #[test]
    fn the_sweep_finds_every_crossed_face_and_examines_only_voxels_near_the_blade() {
        for (x, z0, dz) in [(9.0, 5.0, 1.0), (5.5, 6.0, 1.5), (11.0, 4.5, 1.2)] {
            let (mut tissue, ws, mut cutter) = bent();
            let (a, b) = (blade(x, z0), blade(x, z0 - dz));
            cutter.separate(&mut tissue, &ws, Some((&a, ToolMode::Blade)));
            let c = cutter.separate(&mut tissue, &ws, Some((&b, ToolMode::Blade)));
            let queued: Vec<u32> = cutter.pending.iter().copied().collect();
            let every = every_face_crossed(&tissue, &a, &b);
            assert!(!every.is_empty(), "x {x}: the stroke crosses faces");
            assert_eq!(queued, every, "x {x}: the faces crossed, in sweep order");
            // The box the tiles' ranges give: what the sweep examined in
            // full before; now only the voxels whose deformed centres come
            // within a voxel of the swept quad's box.
            let t = &tissue.topology;
            let (lo, hi) = swept(&a, &b);
            let mut boxed = [[f32::INFINITY; 3], [f32::NEG_INFINITY; 3]];
            for (tile, &(rlo, rhi)) in tissue.model.tile_rest.iter().enumerate() {
                let [umin, umax] = tissue.state.tile_u[tile];
                let l = [0, 1, 2].map(|k| (lo[k] - umax[k]).max(rlo[k]));
                let h = [0, 1, 2].map(|k| (hi[k] - umin[k]).min(rhi[k]));
                if (0..3).all(|k| l[k] <= h[k]) {
                    for k in 0..3 {
                        boxed[0][k] = boxed[0][k].min(l[k]);
                        boxed[1][k] = boxed[1][k].max(h[k]);
                    }
                }
            }
            let in_box: u32 = (0..3)
                .map(|k| ((boxed[1][k] - boxed[0][k]) / 1e-3).ceil() as u32 + 2)
                .map(|n| n.min(t.dims[0]))
                .product();
            // Bounded by the swept area: no more than the voxels whose
            // deformed centres are within two voxels of the quad's box.
            let near2 = (0..t.cells.len())
                .filter(|&i| t.cells[i] != 0)
                .filter(|&i| {
                    let c = centre_at(&tissue, t.voxel_at(i));
                    (0..3).all(|k| c[k] >= lo[k] as f64 - 2e-3 && c[k] <= hi[k] as f64 + 2e-3)
                })
                .count() as u32;
            assert!(
                c.swept <= near2 && c.swept * 2 < in_box,
                "x {x}: {} voxels examined; {near2} within two voxels of the quad, {in_box} in the box",
                c.swept
            );
        }
    }

    #[test]
    fn faces_with_an_end_near_the_blade_are_found_and_only_long_edges_are_not() {
        // Stretched along x (a voxel's centre moves with its element's
        // mean, so the stretch shows between elements): the half x > 8 mm
        // to three times its length, the other half at rest, and a blade
        // along y at x = 12 mm crosses dual edges whose lower end is more
        // than a voxel from the quad's box and whose upper end is near it
        // (tested from above); the whole cube to twice its length, and a
        // blade at x = 14.7 mm crosses long ones with neither end near too.
        let half = |r: [f32; 3]| [2.0 * (r[0] - 8.0).max(0.0), 0.0, 0.0];
        let whole = |r: [f32; 3]| [r[0], 0.0, 0.0];
        faces_near_the_blade(&half, 12.0, true, false);
        faces_near_the_blade(&whole, 14.7, true, true);
    }

    /// The sweep's faces for a blade at `x` mm in a cube displaced by
    /// `u`: every crossed face with an end near the quad; whether some
    /// are near only at their upper end (`above`) and whether long ones
    /// with neither end near are crossed (`long`).
    fn faces_near_the_blade(u: &dyn Fn([f32; 3]) -> [f32; 3], x: f32, above: bool, long: bool) {
        let (mut tissue, ws, mut cutter) = displaced(u);
        let (a, b) = (blade(x, 12.0), blade(x, 9.0));
        cutter.separate(&mut tissue, &ws, Some((&a, ToolMode::Blade)));
        cutter.separate(&mut tissue, &ws, Some((&b, ToolMode::Blade)));
        let queued: Vec<u32> = cutter.pending.iter().copied().collect();
        let every = every_face_crossed(&tissue, &a, &b);
        let t = &tissue.topology;
        let centre = |p: [u32; 3]| centre_at(&tissue, p);
        let (lo, hi) = swept(&a, &b);
        let near = |c: [f64; 3]| {
            (0..3).all(|k| c[k] >= lo[k] as f64 - 1e-3 && c[k] <= hi[k] as f64 + 1e-3)
        };
        let ends = |f: u32| {
            let p = t.voxel_at((f >> 2) as usize);
            let mut q = p;
            q[(f & 3) as usize] += 1;
            (centre(p), centre(q))
        };
        let reached: Vec<u32> = every
            .iter()
            .copied()
            .filter(|&f| {
                let (cp, cq) = ends(f);
                near(cp) || near(cq)
            })
            .collect();
        let from_above = reached.iter().filter(|&&f| !near(ends(f).0)).count();
        assert_eq!(from_above > 0, above, "x {x}: {from_above} near only above");
        let short = reached.len() < every.len();
        assert_eq!(short, long, "x {x}: {} of {}", reached.len(), every.len());
        assert_eq!(
            queued, reached,
            "every crossed face with an end near the quad"
        );
        // What is not found: edges longer than two voxels.
        for &f in every.iter().filter(|f| !reached.contains(f)) {
            let (cp, cq) = ends(f);
            let len = (0..3).map(|k| (cq[k] - cp[k]).powi(2)).sum::<f64>().sqrt();
            assert!(
                len > 2e-3,
                "x {x}, face {f}: a {len} m edge, neither end near"
            );
        }
    }
}
