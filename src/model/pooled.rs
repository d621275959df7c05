//! The step's phases across a [`Pool`]: each phase split between the
//! workers into disjoint pieces of the arrays it writes, a barrier (the
//! end of a pool phase) between phases that read what another wrote.
//!
//! **Results do not depend on the thread count.** Phase (a) writes each
//! element's forces from its own vertices' displacements; phase (c) sums
//! each vertex over its fixed incidence list; phase (d) updates each
//! vertex from its own force; phase (e) pushes each vertex on its own and
//! sums the feedback per fixed chunk of tiles, the chunks in order. None
//! of it depends on which worker did what, so 1, 2 and N threads give the
//! same bits (`tests/threads_same_hash.rs`). The work counts are integers
//! and the same too, so the virtual clock charges the same.

use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use super::kernels::{self, Span};
use super::pool::{Parts, Pool, Scattered, share};
use super::tool::{Feedback, Tool};
use super::{Model, State, Workspace};

/// Panics unless batches hold consecutive slots in batch order and tiles
/// consecutive vertices in tile order: the pieces the workers take are
/// then disjoint.
pub(crate) fn check_pieces(model: &Model) {
    let slots = model.batches.windows(2);
    let vertices = model.tiles.windows(2);
    assert!(
        slots.into_iter().all(|w| w[0].slot0 + w[0].n <= w[1].slot0)
            && vertices
                .into_iter()
                .all(|w| w[0].vertices.1 <= w[1].vertices.0)
            && model.tiles.iter().all(|t| t.vertices.0 <= t.vertices.1)
            && model
                .tiles
                .last()
                .is_none_or(|t| t.vertices.1 as usize <= model.static_nv),
        "batches or tiles out of order"
    );
}

/// Worker `w` of `n`'s piece of a phase, `[bound(w, n), bound(w + 1, n))`
/// with the last worker's ending at `end`: consecutive, disjoint pieces
/// in worker order when `bound` grows with `w`.
fn piece(bound: &impl Fn(usize, usize) -> usize, w: usize, n: usize, end: usize) -> (usize, usize) {
    (bound(w, n), if w + 1 == n { end } else { bound(w + 1, n) })
}

/// Share `w` of `n` of the batches `range`, split by slots (the work of
/// a batch is its vertex count): the batches whose first slot is in the
/// share's part of the slots; consecutive and disjoint in share order.
pub(crate) fn batches_by_slots(
    model: &Model,
    range: std::ops::Range<usize>,
    w: usize,
    n: usize,
) -> std::ops::Range<usize> {
    let batches = &model.batches[range.clone()];
    let Some(last) = batches.last() else {
        return range;
    };
    let first = batches[0].slot0 as usize;
    let slots = (last.slot0 + last.n) as usize - first;
    let bound = |w: usize, n: usize| {
        let s = first + share(slots, w, n).start;
        range.start + batches.partition_point(|b| (b.slot0 as usize) < s)
    };
    let (b0, b1) = piece(&bound, w, n, range.end);
    b0..b1
}

/// Phase (a) for batches `range`, split between the workers by slots
/// ([`batches_by_slots`]). Returns the element lanes done.
pub(crate) fn elastic(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    range: std::ops::Range<usize>,
) -> u64 {
    if range.is_empty() {
        return 0;
    }
    let u = &state.u;
    let q = Parts::new(&mut state.q);
    let out = Parts::new(&mut ws.out);
    pool.run(&|w, n| {
        let mine = batches_by_slots(model, range.clone(), w, n);
        let (qs, os) = kernels::batch_spans(model, mine.clone());
        // SAFETY: the workers' batch ranges are consecutive and disjoint
        // (bounds in worker order), and so are their spans: batches hold
        // consecutive slots in batch order (`check_pieces`).
        let (q, out) = unsafe { (q.part(qs), out.part(os)) };
        kernels::elastic_into(model, u, q, out, mine);
    });
    (range.len() * super::LANES) as u64
}

/// Phases (a) and (c) of the layout fused per worker, as one thread runs
/// them: the tiles split between the workers by slots, each worker's
/// tiles in order, each tile's elements and then its vertices while
/// their forces are in cache. A vertex sits in the tile of the last batch
/// that touches it, so a worker has every force of its vertices but
/// those with an element in an earlier worker's tiles (or made by
/// topology change: those are summed again with the made batches); it
/// leaves those, the crossing vertices, in its list, and they are summed
/// after the barrier. Each vertex is summed over its incidence list in
/// its order, as on one thread: the same bits. Returns the element lanes
/// done and the element-vertex terms summed.
pub(crate) fn elastic_summed(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
) -> (u64, u64) {
    let tiles = &model.tiles;
    if tiles.is_empty() {
        return (0, 0);
    }
    let batches = &model.batches;
    let first = batches[tiles[0].batches.0 as usize].slot0 as usize;
    let last = batches[model.static_batches - 1];
    let slots = (last.slot0 + last.n) as usize - first;
    // The first tile of worker w's share of the slots.
    let bound = |w: usize, n: usize| {
        let s = first + share(slots, w, n).start;
        tiles.partition_point(|t| (batches[t.batches.0 as usize].slot0 as usize) < s)
    };
    let workers = AtomicUsize::new(1);
    let terms = AtomicUsize::new(0);
    let u = &state.u;
    let q = Parts::new(&mut state.q);
    let out = Parts::new(&mut ws.out);
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Parts::new(f.as_mut_slice()));
    let crossing = Parts::new(ws.crossing.as_mut_slice());
    let crossing_len = Parts::new(ws.crossing_len.as_mut_slice());
    pool.run(&|w, n| {
        let (t0, t1) = piece(&bound, w, n, tiles.len());
        if w == 0 {
            workers.store(n, Relaxed);
        }
        // SAFETY: each worker writes its own count (`crossing_len` has
        // one per share of the pool's phases, and `n` is that).
        let len = unsafe { &mut crossing_len.part(w..w + 1)[0] };
        *len = 0;
        if t0 == t1 {
            return;
        }
        let (b0, b1) = (
            tiles[t0].batches.0 as usize,
            tiles[t1 - 1].batches.1 as usize,
        );
        let (v0, v1) = (
            tiles[t0].vertices.0 as usize,
            tiles[t1 - 1].vertices.1 as usize,
        );
        let (qs, os) = kernels::batch_spans(model, b0..b1);
        // SAFETY: the workers' tile ranges are consecutive and disjoint
        // (bounds in worker order), and so are their batches' spans and
        // their vertices (`check_pieces`).
        let (q, out, f, cross) = unsafe {
            (
                q.part(qs.clone()),
                out.part(os.clone()),
                force.each_ref().map(|f| f.part(v0..v1)),
                crossing.part(v0..v1),
            )
        };
        let mut summed = 0;
        for tile in &tiles[t0..t1] {
            let (tb0, tb1) = (tile.batches.0 as usize, tile.batches.1 as usize);
            let (tq, to) = kernels::batch_spans(model, tb0..tb1);
            kernels::elastic_into(
                model,
                u,
                &mut q[tq.start - qs.start..tq.end - qs.start],
                &mut out[to.start - os.start..to.end - os.start],
                tb0..tb1,
            );
            for v in tile.vertices.0 as usize..tile.vertices.1 as usize {
                match kernels::sum_vertex_within(model, out, os.clone(), v) {
                    Some((sum, terms)) => {
                        for c in 0..3 {
                            f[c][v - v0] = sum[c];
                        }
                        summed += terms;
                    }
                    None => {
                        cross[*len] = v as u32;
                        *len += 1;
                    }
                }
            }
        }
        terms.fetch_add(summed, Relaxed);
    });
    // The crossing vertices, every force now written: each list by one
    // worker (lists in their workers' vertex ranges, so disjoint).
    let lists = workers.into_inner();
    let out = &ws.out;
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Parts::new(f.as_mut_slice()));
    let (cross, cross_len) = (&ws.crossing, &ws.crossing_len);
    pool.run(&|w, n| {
        let mut summed = 0;
        for l in (w..lists).step_by(n) {
            let (t0, t1) = piece(&bound, l, lists, tiles.len());
            if t0 == t1 {
                continue;
            }
            let (v0, v1) = (
                tiles[t0].vertices.0 as usize,
                tiles[t1 - 1].vertices.1 as usize,
            );
            // SAFETY: list l's vertices are in its worker's vertex range,
            // and the ranges are disjoint; each list goes to one worker.
            let f = unsafe { force.each_ref().map(|f| f.part(v0..v1)) };
            for &v in &cross[v0..v0 + cross_len[l]] {
                let v = v as usize;
                let (sum, n) = kernels::sum_vertex(model, out, v);
                for c in 0..3 {
                    f[c][v - v0] = sum[c];
                }
                summed += n;
            }
        }
        terms.fetch_add(summed, Relaxed);
    });
    (
        (model.static_batches * super::LANES) as u64,
        terms.into_inner() as u64,
    )
}

/// Phase (c) for the deferred vertices (made or joined by topology
/// change), after the made batches: the list split between the workers
/// in its order, each vertex summed over its incidence list as on one
/// thread (the same bits). Returns the element-vertex terms summed.
pub(crate) fn summation_deferred(pool: &Pool, model: &Model, ws: &mut Workspace) -> u64 {
    let list = model.deferred.as_slice();
    let out = &ws.out;
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Scattered::new(f.as_mut_slice()));
    let terms = AtomicUsize::new(0);
    pool.run(&|w, n| {
        let mut summed = 0;
        for &v in &list[share(list.len(), w, n)] {
            let v = v as usize;
            let (sum, k) = kernels::sum_vertex(model, out, v);
            for c in 0..3 {
                // SAFETY: the deferred list holds each vertex once
                // (`Model::defer` marks it), and the workers take disjoint
                // pieces of the list.
                unsafe { force[c].write(v, sum[c]) };
            }
            summed += k;
        }
        terms.fetch_add(summed, Relaxed);
    });
    terms.into_inner() as u64
}

/// The first vertex of the tiles from `t` on (every vertex when `t` is
/// past the last tile: the made vertices go with the last tiles).
fn vertex_bound(model: &Model, t: usize) -> usize {
    model
        .tiles
        .get(t)
        .map_or(model.nv, |tile| tile.vertices.0 as usize)
}

/// Phase (d), split between the workers by whole tiles (each worker
/// updates its tiles' vertices, then their displacement ranges); the
/// made vertices go with the last tiles. Returns the vertices updated.
pub(crate) fn update(pool: &Pool, model: &Model, state: &mut State, ws: &Workspace) -> u64 {
    let tiles = &model.tiles;
    // The first tile of worker w's share of the vertices.
    let bound = |w: usize, n: usize| {
        let v = share(model.nv, w, n).start;
        tiles.partition_point(|t| (t.vertices.0 as usize) < v)
    };
    let State { u, v, tile_u, .. } = state;
    let parts = Pieces::new(u, v);
    let tile_u = Parts::new(tile_u.as_mut_slice());
    let force = &ws.force;
    pool.run(&|w, n| {
        let (t0, t1) = piece(&bound, w, n, tiles.len());
        let (v0, v1) = (vertex_bound(model, t0), vertex_bound(model, t1));
        // SAFETY: tile bounds in worker order give consecutive, disjoint
        // tile ranges, and so vertex ranges (tiles hold consecutive
        // vertices: `check_pieces`).
        let (mut span, tile_u) = unsafe { (parts.span(v0..v1), tile_u.part(t0..t1)) };
        kernels::update_tiles(model, &mut span, force, v0..v1, tile_u, t0..t1);
    });
    model.nv as u64
}

/// Phase (e): the chunks of tiles dealt to the workers in turn (the tool
/// is in a few neighbouring tiles, which then go to different workers),
/// each chunk's feedback kept apart and summed in chunk order; then the
/// made vertices on the caller. Returns the feedback and the vertices
/// tested.
pub(crate) fn collision(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    tool: &Tool,
) -> (Feedback, usize) {
    let chunks = kernels::collision_chunks(model);
    {
        let State { u, v, tile_u, .. } = &mut *state;
        let tile_u = tile_u.as_slice();
        let parts = Pieces::new(u, v);
        let partial = Parts::new(&mut ws.partial[..chunks]);
        pool.run(&|w, n| {
            for c in (w..chunks).step_by(n) {
                let tiles = kernels::chunk_tiles(model, c);
                // SAFETY: each chunk goes to one worker; chunks hold
                // disjoint tiles, and tiles disjoint vertices
                // (`check_pieces`).
                let (mut span, p) = unsafe {
                    (
                        parts.span(kernels::tile_vertices(model, tiles.clone())),
                        partial.part(c..c + 1),
                    )
                };
                p[0] = kernels::collide_tiles(model, &mut span, tile_u, tiles, tool);
            }
        });
    }
    let mut fb = Feedback::default();
    let mut tested = 0;
    for (f, n) in &ws.partial[..chunks] {
        kernels::add_feedback(&mut fb, f);
        tested += n;
    }
    let (mut span, _) = Span::all(state);
    let (f, n) = kernels::collide_made(model, &mut span, tool);
    kernels::add_feedback(&mut fb, &f);
    (fb, tested + n)
}

/// A state's displacements and velocities, for workers to take disjoint
/// spans of.
struct Pieces<'a> {
    u: [Parts<'a, f32>; 3],
    v: [Parts<'a, f32>; 3],
}

impl<'a> Pieces<'a> {
    fn new(u: &'a mut [Vec<f32>; 3], v: &'a mut [Vec<f32>; 3]) -> Self {
        let [ux, uy, uz] = u;
        let [vx, vy, vz] = v;
        Self {
            u: [ux, uy, uz].map(|x| Parts::new(x.as_mut_slice())),
            v: [vx, vy, vz].map(|x| Parts::new(x.as_mut_slice())),
        }
    }

    /// The vertices `range`.
    ///
    /// # Safety
    ///
    /// As [`Parts::part`]: no two spans in use at once overlap.
    unsafe fn span(&self, range: std::ops::Range<usize>) -> Span<'a> {
        // SAFETY: the caller's promise, for each array alike.
        let part = |p: &Parts<'a, f32>| unsafe { p.part(range.clone()) };
        Span {
            base: range.start,
            u: self.u.each_ref().map(part),
            v: self.v.each_ref().map(part),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use crate::layout::{self, BuildOptions};
    use crate::model::{
        Feedback, Material, Model, Params, Phases, Pool, State, Tool, ToolShape, WallClock,
        Workspace,
    };
    use crate::volume::VoxelGrid;

    /// A block pressed by a ball for `steps` steps on `threads`: its state
    /// hash, the work of all steps and each step's feedback.
    fn pressed(threads: usize, steps: usize) -> (u64, Phases, Vec<Feedback>) {
        let grid = VoxelGrid::full([20, 14, 9], 1e-3);
        let params = Params {
            gravity: [0.0; 3],
            ..Params::default()
        };
        let m = crate::model::test_model(&grid, 2, params);
        let mut s = State::new(&m);
        let mut ws = Workspace::new(&m);
        ws.set_pool(Arc::new(Pool::new(threads)));
        assert_eq!(ws.pool().threads(), threads);
        let (mut work, mut feedback) = (crate::model::Phases::default(), Vec::new());
        for k in 0..steps {
            let z = 9.5e-3 - 2e-5 * k as f32;
            let tool = Tool::at(ToolShape::Sphere { radius: 3e-3 }, [7e-3, 6e-3, z]);
            let r = crate::model::step(&m, &mut s, &mut ws, Some(&tool), &mut WallClock::default());
            work.add(&r.work);
            feedback.push(r.feedback);
        }
        (s.hash(&m), work, feedback)
    }

    #[test]
    fn the_fused_phase_leaves_only_the_vertices_on_a_workers_border() {
        let grid = VoxelGrid::full([24, 24, 24], 1e-3);
        let l = layout::build(&grid, &BuildOptions::plain(0));
        let mat = Material::from_voxel_units(3.0, 0.0, 1000.0, 1.0, 1e-3);
        let m = Model::new(&l, &[mat], Params::default()).unwrap();
        assert!(m.tiles.len() >= 3, "{} tiles", m.tiles.len());
        for threads in [2, 3] {
            let mut s = State::new(&m);
            let mut ws = Workspace::new(&m);
            ws.set_pool(Arc::new(Pool::new(threads)));
            crate::model::step(&m, &mut s, &mut ws, None, &mut WallClock::default());
            let crossing: usize = ws.crossing_len.iter().sum();
            // The first worker has every force of its vertices; the others
            // leave the vertices they share with an earlier worker's tiles:
            // some, and far fewer than their own.
            assert_eq!(ws.crossing_len[0], 0);
            assert!(crossing > 0, "{threads} threads");
            assert!(
                crossing * 8 < m.static_nv,
                "{threads} threads: {crossing} of {} vertices crossing",
                m.static_nv
            );
        }
    }

    #[test]
    fn one_two_and_three_threads_step_to_the_same_bits() {
        let one = pressed(1, 60);
        let contacts: u32 = one.2.iter().map(|f| f.contacts).sum();
        assert!(contacts > 500, "the ball presses ({contacts} contacts)");
        assert_eq!(pressed(2, 60), one);
        assert_eq!(pressed(3, 60), one);
    }
}
