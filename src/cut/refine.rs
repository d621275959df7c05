//! Reconstruction (paper §3.2–3.3): one update cycle per tick over a
//! queue ordered by level, in two scans.
//!
//! Phase 1, in increasing level, per queued element of level `l >= 1`:
//! (a) its temporary midpoints (the lattice of its block at half its
//! size); (b) the children — octants it holds, made elements of level
//! `l − 1` — that the Fig. 7 conditions ask for:
//!
//! - the child touches a released vertex (a corner of a released face):
//!   it is on the new surface. The paper asks this at level 1; a blade
//!   also releases faces inside larger elements, so here it is asked at
//!   every level, and refinement follows the cut down;
//! - (level 2 and up) an element two or more levels lower touches the
//!   child through a face: it keeps the gradation.
//!
//! Phase 2, per element that made children: (c) the midpoints no child or
//! the rebuilt parent has as a corner are removed; (d) the parent is
//! rebuilt over the octants left (or retired when none is), vertices are
//! shared as the layout's rule says, and the new ones take positions and
//! velocities from the parent's deformation (an affine fit to its
//! vertices). An element descends one level per cycle: its children wait
//! for the next.

#![allow(clippy::needless_range_loop)]

use super::fit::Fit;
use super::{CutReport, Cutter};
use crate::fixed::{FixedDeque, FixedVec};
use crate::model::{Full, Model, PhaseClock, State};
use crate::tissue::{Tissue, Topology};

/// Elements waiting, one FIFO per level.
#[derive(Debug, Clone, Default)]
pub(crate) struct Queue {
    /// Each with room for every element (an element waits at most once).
    levels: Vec<FixedDeque<u32>>,
    queued: Vec<bool>,
}

impl Queue {
    pub fn new(max_level: u8, elements: usize) -> Self {
        Self {
            levels: (0..=max_level as usize)
                .map(|_| FixedDeque::with_capacity(elements))
                .collect(),
            queued: vec![false; elements],
        }
    }

    /// Queues element `e` of level `l` unless it waits already.
    pub fn push(&mut self, e: u32, l: u8) -> Result<(), Full> {
        if l == 0 || self.queued[e as usize] {
            return Ok(());
        }
        self.levels[l as usize]
            .try_push_back(e)
            .map_err(|_| Full::Elements)?;
        self.queued[e as usize] = true;
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.levels.iter().map(FixedDeque::len).sum()
    }

    /// Per level, how many wait.
    pub(crate) fn by_level(&self) -> impl Iterator<Item = usize> + '_ {
        self.levels.iter().map(FixedDeque::len)
    }
}

/// An element that made children this cycle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Selected {
    e: u32,
    chosen: u8,
    old_mask: u8,
    fit: Fit,
    /// Its temporary midpoints: `Scratch::temp[temp.0..temp.1]`.
    temp: (u32, u32),
}

/// Room for temporary midpoints per cycle (27 per element refined).
const TEMP_POINTS: usize = 1 << 16;

/// Reserved scratch of a cycle.
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    /// Room for every element (each is selected at most once a cycle).
    selected: FixedVec<Selected>,
    /// Temporary midpoints (point indices) that were not vertex points.
    temp: FixedVec<u32>,
    /// What phase 2 has cost an operation, ns (the dearest cycle's, an
    /// eighth forgotten a cycle): kept for in phase 1 under a time budget.
    phase2_op_ns: u64,
}

impl Scratch {
    pub fn new(elements: usize) -> Self {
        Self {
            selected: FixedVec::with_capacity(elements),
            temp: FixedVec::with_capacity(TEMP_POINTS),
            phase2_op_ns: 0,
        }
    }
}

fn octant_offset(o: u32) -> [u32; 3] {
    [o & 1, (o >> 1) & 1, o >> 2]
}

impl Cutter {
    /// One reconstruction cycle within `budget`, on top of what
    /// separation did this tick (`c`); `t0` is when phase (b) began.
    pub(crate) fn refine(
        &mut self,
        tissue: &mut Tissue,
        clock: &mut impl PhaseClock,
        t0: u64,
        budget: crate::cut::Budget,
        c: &mut CutReport,
    ) {
        let Tissue {
            topology: t,
            model,
            state,
        } = tissue;
        self.scratch.selected.clear();
        self.scratch.temp.clear();
        // Phase 1, in increasing level. With a time budget, an operation
        // starts only if the longest one so far would still fit, and with
        // it phase 2 for every operation done (at what phase 2 has cost
        // an operation so far).
        let mut longest = budget.op_ns;
        let mut last = budget.ns.map(|_| clock.now_ns());
        let p2 = self.scratch.phase2_op_ns;
        'levels: for l in 1..=t.max_level {
            let n = self.queue.levels[l as usize].len();
            for _ in 0..n {
                let late = match (budget.ns, last) {
                    (Some(ns), Some(prev)) => {
                        let now = clock.now_ns();
                        if c.ops > 0 {
                            longest = longest.max(now - prev);
                        }
                        last = Some(now);
                        now - t0 + longest + (c.ops as u64 + 1) * p2 > ns
                    }
                    _ => false,
                };
                // The scratch of temporary midpoints bounds a cycle too
                // (`TEMP_POINTS / 27` elements); what is left waits.
                if c.ops >= budget.ops
                    || late
                    || self.scratch.temp.room() < 27
                    || !self.room_for_one(t, model, c)
                {
                    break 'levels;
                }
                let Some(e) = self.queue.levels[l as usize].pop_front() else {
                    break;
                };
                self.queue.queued[e as usize] = false;
                if !t.alive[e as usize] || t.level[e as usize] != l {
                    continue;
                }
                c.ops += 1;
                // `room_for_one` made sure of the room phase 1 takes.
                if let Err(full) = self.phase1(t, model, state, e, c) {
                    self.out_of_room(full, c);
                    break 'levels;
                }
            }
        }
        // Phase 2.
        if self.scratch.selected.is_empty() {
            c.queued = self.queue.len() as u32;
            return;
        }
        let t2 = clock.now_ns();
        self.momentum.begin();
        for k in 0..self.scratch.selected.len() {
            let s = self.scratch.selected[k];
            if let Err(full) = self.phase2(t, model, state, s) {
                self.out_of_room(full, c);
                break;
            }
        }
        if let Err(full) = self.commit(t, model, state) {
            self.out_of_room(full, c);
        }
        if budget.ns.is_some() && c.ops > 0 {
            // The longest so far, decaying by an eighth a cycle: one
            // dear cycle is remembered for a while, not for ever.
            let per = (clock.now_ns() - t2) / c.ops as u64;
            let kept = self.scratch.phase2_op_ns;
            self.scratch.phase2_op_ns = per.max(kept - kept / 8);
        }
        c.queued = self.queue.len() as u32;
    }

    /// Phase 1 for element `e`: midpoints, then children.
    fn phase1(
        &mut self,
        t: &mut Topology,
        model: &Model,
        state: &State,
        e: u32,
        c: &mut CutReport,
    ) -> Result<(), Full> {
        let ei = e as usize;
        let l = t.level[ei] as u32;
        let h = 1u32 << (l - 1);
        let origin = t.block[ei].map(|b| b << l);
        // (a) Temporary midpoints.
        let t_start = self.scratch.temp.len();
        for k in 0..27u32 {
            let q = [k % 3, (k / 3) % 3, k / 9];
            let p = [0, 1, 2].map(|a| origin[a] + q[a] * h);
            if (0..3).all(|a| p[a] < t.lattice[a]) {
                let i = t.point_index(p);
                if !t.point[i] {
                    // Room for 27 was checked before the operation.
                    self.scratch
                        .temp
                        .try_push(i as u32)
                        .map_err(|_| Full::Elements)?;
                }
            }
        }
        // (b) Children where the conditions hold.
        let mask = t.mask[ei];
        let mut chosen = 0u8;
        for o in 0..8u32 {
            if mask & (1 << o) == 0 {
                continue;
            }
            let co = octant_offset(o).map(|x| x * h);
            let lo = [0, 1, 2].map(|a| origin[a] + co[a]);
            if t.touches_release(lo, h) || (l >= 2 && t.touches_finer(lo, h, l as u8 - 2)) {
                chosen |= 1 << o;
            }
        }
        if chosen == 0 {
            self.scratch.temp.truncate(t_start);
            return Ok(());
        }
        let fit = t.fit(state, e);
        let rot = model.lane_rotation(state, t.placed(e));
        let pvox = t.voxels_of(e) as f64;
        let child_vox = if l == 1 { 1u64 } else { 1u64 << (3 * (l - 1)) };
        let mut given = 0f64;
        for o in 0..8u32 {
            if chosen & (1 << o) == 0 {
                continue;
            }
            let cb = [0, 1, 2].map(|a| (t.block[ei][a] << 1) + octant_offset(o)[a]);
            let m = t.mass[ei] * child_vox as f64 / pvox;
            given += m;
            let id = t.push_element(l as u8 - 1, cb, t.material[ei], m, rot)?;
            t.lut.layer_mut(l as u8 - 1).set(cb, id);
            // Children wait for the next cycle.
            self.queue.push(id, l as u8 - 1)?;
            c.children += 1;
            self.totals.children += 1;
        }
        t.mass[ei] -= given;
        // Coarser neighbours of the children may now break the gradation:
        // they come later in this cycle.
        for o in 0..8u32 {
            if chosen & (1 << o) != 0 {
                let co = octant_offset(o).map(|x| x * h);
                let lo = [0, 1, 2].map(|a| origin[a] + co[a]);
                self.queue_neighbours(t, lo, h, l as u8 + 1)?;
            }
        }
        self.scratch
            .selected
            .try_push(Selected {
                e,
                chosen,
                old_mask: mask,
                fit,
                temp: (t_start as u32, self.scratch.temp.len() as u32),
            })
            .map_err(|_| Full::Elements)
    }

    /// Queues the elements of level `>= min` face-adjacent to the box.
    fn queue_neighbours(
        &mut self,
        t: &Topology,
        lo: [u32; 3],
        size: u32,
        min: u8,
    ) -> Result<(), Full> {
        let q = &mut self.queue;
        let mut queued = Ok(());
        t.face_neighbours(lo, size, |s, p| {
            if let Some(e) = s.element_at(p) {
                let l = s.level[e as usize];
                if l >= min {
                    queued = q.push(e, l);
                }
            }
            queued.is_err()
        });
        queued
    }

    /// Phase 2 for one element that made children.
    fn phase2(
        &mut self,
        t: &mut Topology,
        model: &mut Model,
        state: &mut State,
        s: Selected,
    ) -> Result<(), crate::model::Full> {
        let ei = s.e as usize;
        let l = t.level[ei] as u32;
        let h = 1u32 << (l - 1);
        let origin = t.block[ei].map(|b| b << l);
        let left = s.old_mask & !s.chosen;
        t.mask[ei] = left;
        if left == 0 {
            t.alive[ei] = false;
            t.alive_count -= 1;
            t.lut
                .layer_mut(l as u8)
                .set(t.block[ei], crate::layout::lut::NONE);
            self.totals.retired += 1;
        } else {
            self.queue.push(s.e, l as u8)?;
        }
        // (c) Of the temporary midpoints of this block, those that are a
        // corner of a child or of the rebuilt parent become vertex points;
        // the others are dropped (they never were points).
        let corners = if left == 0 {
            0
        } else {
            crate::layout::corner_bits_of(left)
        };
        let mut fresh = [0u32; 27];
        let mut nfresh = 0;
        for k in s.temp.0..s.temp.1 {
            let i = self.scratch.temp[k as usize] as usize;
            if t.point[i] {
                continue; // a neighbour's phase 2 made it a point already
            }
            let p = t.point_of(i);
            let q = [0, 1, 2].map(|a| (p[a] - origin[a]) / h);
            let of_child = (0..8u32).any(|o| {
                s.chosen & (1 << o) != 0
                    && (0..3).all(|a| {
                        let lo = octant_offset(o)[a];
                        q[a] == lo || q[a] == lo + 1
                    })
            });
            if of_child || corners & (1 << (q[0] + 3 * q[1] + 9 * q[2])) != 0 {
                t.point[i] = true;
                fresh[nfresh] = i as u32;
                nfresh += 1;
            }
        }
        // (d) The parent keeps the points it still holds a voxel around.
        let mut i = 0;
        while i < t.vlen[ei] as usize {
            let v = t.verts(s.e)[i];
            let p = t.vlattice[v as usize];
            if left != 0 && t.holds_around(s.e, p) {
                i += 1;
            } else {
                self.momentum.touch(model, state, v)?;
                t.remove_vertex_at(s.e, i);
            }
        }
        self.mark_dirty(s.e)?;
        // The new points, then every other vertex point on the children's
        // closed boundaries, each shared by the elements around it, by
        // group; each point once, though siblings share faces.
        let hh = t.voxel_size;
        self.new_visit_round();
        for &i in &fresh[..nfresh] {
            let i = i as usize;
            self.first_visit(i);
            let p = t.point_of(i);
            self.resolve_point(t, model, state, p, Some(s.fit.at(p, hh)))?;
        }
        for o in 0..8u32 {
            if s.chosen & (1 << o) == 0 {
                continue;
            }
            let lo = [0, 1, 2].map(|a| origin[a] + octant_offset(o)[a] * h);
            for z in 0..=h {
                for y in 0..=h {
                    // Inside the box only the two x faces are boundary.
                    let step = if y == 0 || y == h || z == 0 || z == h {
                        1
                    } else {
                        h
                    };
                    for x in (0..=h).step_by(step as usize) {
                        let p = [lo[0] + x, lo[1] + y, lo[2] + z];
                        if (0..3).any(|a| p[a] >= t.lattice[a]) {
                            continue;
                        }
                        let i = t.point_index(p);
                        if t.point[i] && self.first_visit(i) {
                            self.resolve_point(t, model, state, p, Some(s.fit.at(p, hh)))?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
