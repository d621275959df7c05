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

use super::kernels::{self, Displacements, Span};
use super::pool::{Parts, Pool, Scattered, share};
use super::tool::{Feedback, Tool};
use super::{Model, State, Workspace};

/// Panics unless batches hold consecutive slots in batch order and tiles
/// consecutive vertices in tile order, every layout vertex in one: the
/// pieces the workers take are then disjoint, and the tile pass updates
/// every layout vertex.
pub(crate) fn check_pieces(model: &Model) {
    let slots = model.batches.windows(2);
    let vertices = model.tiles.windows(2);
    assert!(
        slots.into_iter().all(|w| w[0].slot0 + w[0].n <= w[1].slot0)
            && vertices
                .into_iter()
                .all(|w| w[0].vertices.1 == w[1].vertices.0)
            && model.tiles.iter().all(|t| t.vertices.0 <= t.vertices.1)
            && model.tiles.first().is_none_or(|t| t.vertices.0 == 0)
            && model.tiles.last().map_or(0, |t| t.vertices.1 as usize) == model.static_nv,
        "batches or tiles out of order"
    );
}

/// Worker `w` of `n`'s piece of a phase, `[bound(w, n), bound(w + 1, n))`
/// with the last worker's ending at `end`: consecutive, disjoint pieces
/// in worker order when `bound` grows with `w`.
fn piece(bound: &impl Fn(usize, usize) -> usize, w: usize, n: usize, end: usize) -> (usize, usize) {
    (bound(w, n), if w + 1 == n { end } else { bound(w + 1, n) })
}

/// Phase (a) for batches `range`, split between the workers by slots (the
/// work of a batch is its vertex count). Returns the element lanes done.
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
    let batches = &model.batches[range.clone()];
    let first = batches[0].slot0 as usize;
    let slots = (batches[batches.len() - 1].slot0 + batches[batches.len() - 1].n) as usize - first;
    // The first batch of worker w's share of the slots.
    let bound = |w: usize, n: usize| {
        let s = first + share(slots, w, n).start;
        range.start + batches.partition_point(|b| (b.slot0 as usize) < s)
    };
    let u = Displacements::of(&state.u);
    let q = Parts::new(&mut state.q);
    let out = Parts::new(&mut ws.out);
    pool.run(&|w, n| {
        let (b0, b1) = piece(&bound, w, n, range.end);
        let mine = b0..b1;
        let (qs, os) = kernels::batch_spans(model, mine.clone());
        // SAFETY: the workers' batch ranges are consecutive and disjoint
        // (bounds in worker order), and so are their spans: batches hold
        // consecutive slots in batch order (`check_pieces`).
        let (q, out) = unsafe { (q.part(qs), out.part(os)) };
        kernels::elastic_into(model, u, q, out, mine);
    });
    (range.len() * super::LANES) as u64
}

/// Phases (a), (c) and (d) of the layout fused per worker, as one thread
/// runs them: the tiles split between the workers by slots, each
/// worker's tiles in order, each tile's elements, then its vertices'
/// sums while their forces are in cache, then their update while their
/// state is. A vertex sits in the tile of the last batch that touches
/// it, so a worker has every force of its vertices but those with an
/// element in an earlier worker's tiles (or made by topology change:
/// those are summed again with the made batches); it leaves those, the
/// crossing vertices, in its list, and they are summed after the
/// barrier. Each vertex is summed over its incidence list in its order,
/// as on one thread: the same bits. Once summed, no element still to
/// run reads a vertex: it is updated there (a crossing vertex after its
/// sum after the barrier, a deferred one after its second sum:
/// [`summation_deferred`]), and a tile's displacement ranges are taken
/// in its update's pass, or once its crossing vertices are updated.
/// Returns the element lanes done, the element-vertex terms summed and
/// the vertices updated.
pub(crate) fn elastic_summed(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
) -> (u64, u64, u64) {
    let tiles = &model.tiles;
    if tiles.is_empty() {
        return (0, 0, 0);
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
    let updated = AtomicUsize::new(0);
    let State { u, v, q, tile_u } = state;
    let uv = Pieces::new(u, v);
    // SAFETY: the pointers are the arrays' (`Pieces::new` took them
    // whole), `nv_cap + 1` long (`check_state`). A worker gathers the
    // vertices of its elements: its own, before it updates them (in its
    // tiles' order, each after its last batch), and those of later
    // workers' tiles that it shares with them — the crossing vertices,
    // which nobody updates in this phase.
    let disp = unsafe { uv.displacements() };
    let q = Parts::new(q);
    let tile_u = Parts::new(tile_u.as_mut_slice());
    let out = Parts::new(&mut ws.out);
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Parts::new(f.as_mut_slice()));
    let crossing = Parts::new(ws.crossing.as_mut_slice());
    let crossing_len = Parts::new(ws.crossing_len.as_mut_slice());
    let tile_late = Parts::new(ws.tile_late.as_mut_slice());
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
        // (bounds in worker order), and so are their batches' spans,
        // their vertices (`check_pieces`) and their tiles.
        let (q, out, f, cross, ranges, late) = unsafe {
            (
                q.part(qs.clone()),
                out.part(os.clone()),
                force.each_ref().map(|f| f.part(v0..v1)),
                crossing.part(v0..v1),
                tile_u.part(t0..t1),
                tile_late.part(t0..t1),
            )
        };
        let (mut summed, mut done) = (0, 0);
        for (t, tile) in tiles.iter().enumerate().take(t1).skip(t0) {
            let (tb0, tb1) = (tile.batches.0 as usize, tile.batches.1 as usize);
            let (tq, to) = kernels::batch_spans(model, tb0..tb1);
            kernels::elastic_into(
                model,
                disp,
                &mut q[tq.start - qs.start..tq.end - qs.start],
                &mut out[to.start - os.start..to.end - os.start],
                tb0..tb1,
            );
            let before = *len;
            let (tv0, tv1) = (tile.vertices.0 as usize, tile.vertices.1 as usize);
            for v in tv0..tv1 {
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
            let crossed = &cross[before..*len];
            let deferred = model.tile_deferred[t] > 0;
            late[t - t0] = !crossed.is_empty() && !deferred;
            let forces = |a: usize| f.each_ref().map(|f| &f[a - v0..]);
            if crossed.is_empty() && !deferred {
                // SAFETY: the tile's vertices are this worker's, and none
                // is crossing, so no other worker reads them.
                let mut span = unsafe { uv.span(tv0..tv1) };
                ranges[t - t0] = kernels::update_ranged(model, &mut span, forces(tv0), tv0..tv1);
                done += tv1 - tv0;
                continue;
            }
            // Every vertex but the late ones (crossing, in vertex order,
            // or deferred).
            let mut next = crossed.iter().peekable();
            let late = |x: usize| {
                next.next_if(|&&c| c as usize == x).is_some() || (deferred && model.is_deferred[x])
            };
            // SAFETY: the tile's vertices are this worker's; other workers
            // read only its crossing vertices, which are late (not
            // written), and write none.
            done += unsafe { kernels::update_except(model, uv.raw(), forces(tv0), tv0..tv1, late) };
        }
        terms.fetch_add(summed, Relaxed);
        updated.fetch_add(done, Relaxed);
    });
    // The crossing vertices, every force now written: each list by one
    // worker (lists in their workers' vertex ranges, so disjoint), each
    // vertex updated after its sum unless deferred; then the ranges of
    // the list's tiles that had crossing vertices.
    let lists = workers.into_inner();
    let out = &ws.out;
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Parts::new(f.as_mut_slice()));
    let (cross, cross_len) = (&ws.crossing, &ws.crossing_len);
    let tile_late = ws.tile_late.as_slice();
    pool.run(&|w, n| {
        let (mut summed, mut done) = (0, 0);
        for l in (w..lists).step_by(n) {
            let (t0, t1) = piece(&bound, l, lists, tiles.len());
            if t0 == t1 {
                continue;
            }
            let (v0, v1) = (
                tiles[t0].vertices.0 as usize,
                tiles[t1 - 1].vertices.1 as usize,
            );
            // SAFETY: list l's vertices and tiles are in its worker's
            // ranges, and the ranges are disjoint; each list goes to one
            // worker. In this phase nothing reads a displacement.
            let (f, mut span, ranges) = unsafe {
                (
                    force.each_ref().map(|f| f.part(v0..v1)),
                    uv.span(v0..v1),
                    tile_u.part(t0..t1),
                )
            };
            for &v in &cross[v0..v0 + cross_len[l]] {
                let v = v as usize;
                let (sum, n) = kernels::sum_vertex(model, out, v);
                for c in 0..3 {
                    f[c][v - v0] = sum[c];
                }
                summed += n;
                if !model.is_deferred[v] {
                    let f = f.each_ref().map(|f| &f[..]);
                    kernels::update_vertices(model, &mut span, f, v..v + 1);
                    done += 1;
                }
            }
            for t in (t0..t1).filter(|&t| tile_late[t]) {
                kernels::tile_ranges_into(model, &span, &mut ranges[t - t0..], t..t + 1);
            }
        }
        terms.fetch_add(summed, Relaxed);
        updated.fetch_add(done, Relaxed);
    });
    (
        (model.static_batches * super::LANES) as u64,
        terms.into_inner() as u64,
        updated.into_inner() as u64,
    )
}

/// Phases (c) and (d) for the deferred vertices (made or joined by
/// topology change), after the made batches: the list split between the
/// workers in its order, each vertex summed over its incidence list as
/// on one thread (the same bits), then updated. Returns the
/// element-vertex terms summed and the vertices updated.
pub(crate) fn summation_deferred(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
) -> (u64, u64) {
    let list = model.deferred.as_slice();
    let out = &ws.out;
    let [fx, fy, fz] = &mut ws.force;
    let force = [fx, fy, fz].map(|f| Scattered::new(f.as_mut_slice()));
    let uv = Pieces::new(&mut state.u, &mut state.v);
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
            // SAFETY: as above; in this phase nothing reads another
            // vertex's displacement or velocity.
            let mut span = unsafe { uv.span(v..v + 1) };
            let f = sum.map(|x| [x]);
            kernels::update_vertices(model, &mut span, f.each_ref().map(|x| &x[..]), v..v + 1);
        }
        terms.fetch_add(summed, Relaxed);
    });
    (terms.into_inner() as u64, list.len() as u64)
}

/// The displacement ranges of the tiles that hold deferred vertices,
/// once those are updated ([`summation_deferred`]): the tiles split
/// between the workers.
pub(crate) fn deferred_ranges(pool: &Pool, model: &Model, state: &mut State) {
    let tiles = model.tiles.len();
    let State { u, v, tile_u, .. } = state;
    let uv = Pieces::new(u, v);
    let tile_u = Parts::new(tile_u.as_mut_slice());
    pool.run(&|w, n| {
        let mine = share(tiles, w, n);
        let vs = kernels::tile_vertices(model, mine.clone());
        // SAFETY: the workers' tiles are disjoint, and so their vertices
        // (`check_pieces`); in this phase nothing writes a displacement.
        let (span, ranges) = unsafe { (uv.span(vs), tile_u.part(mine.clone())) };
        for t in mine.clone().filter(|&t| model.tile_deferred[t] > 0) {
            let r = &mut ranges[t - mine.start..];
            kernels::tile_ranges_into(model, &span, r, t..t + 1);
        }
    });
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

    /// The displacements, for phase (a)'s gathers.
    ///
    /// # Safety
    ///
    /// No index a kernel gathers is in a span in use while it reads it.
    unsafe fn displacements(&self) -> Displacements<'a> {
        let ptr = self.u.each_ref().map(|p| p.as_ptr());
        // SAFETY: each pointer is its array's, `len` long, borrowed for
        // 'a; the rest is the caller's promise.
        unsafe { Displacements::from_raw(ptr, self.u[0].len()) }
    }

    /// Every vertex, through pointers.
    fn raw(&self) -> kernels::RawState {
        kernels::RawState {
            base: 0,
            u: self.u.each_ref().map(|p| p.as_mut_ptr()),
            v: self.v.each_ref().map(|p| p.as_mut_ptr()),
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
        Feedback, LaneRef, Material, Model, Params, Phases, Pool, RestElement, State, Tool,
        ToolShape, WallClock, Workspace,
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

    /// A block with edits of the kinds a cut makes: made elements on
    /// vertices of several tiles, and layout lanes
    /// rewritten in place with a vertex of another tile. Its vertices are
    /// displaced, and the touched ones are deferred.
    fn edited() -> (Model, State) {
        let grid = VoxelGrid::full([24, 24, 24], 1e-3);
        let params = Params {
            gravity: [0.0, 0.0, -9.81],
            ..Params::default()
        };
        let mut m = crate::model::test_model(&grid, 2, params);
        let mut s = State::new(&m);
        let mat = Material::from_voxel_units(3.0, 0.0, 1000.0, 1.0, 1e-3);
        let h = m.voxel_size();
        let lattice_of = |m: &Model, v: u32| {
            m.rest_position(v as usize)
                .map(|x| (x as f64 / h).round() as u32)
        };
        let place = |m: &mut Model, s: &mut State, vs: &[u32], id: u32, keep| {
            let lattice: Vec<[u32; 3]> = vs.iter().map(|&v| lattice_of(m, v)).collect();
            let origin = [0, 1, 2].map(|c| lattice.iter().map(|p| p[c]).min().unwrap());
            let el = RestElement {
                element: id,
                vertices: vs,
                lattice: &lattice,
                origin,
                voxels: 1,
                mass: 1e-6,
                material: mat,
                rotation: [1.0, 0.0, 0.0, 0.0],
            };
            m.place(s, &el, keep).unwrap();
            for &v in vs {
                m.refresh_vertex(v as usize, false);
            }
        };
        let tiles = m.tiles.clone();
        assert!(tiles.len() >= 4, "{} tiles", tiles.len());
        // Three made elements, each on vertices of three tiles (made
        // vertices are not made here: `tests/threads_same_hash.rs` cuts).
        for k in 0..3 {
            let vs: Vec<u32> = (0..4)
                .map(|j| tiles[(k + j) % 4].vertices.0 + 5 + k as u32)
                .collect();
            place(&mut m, &mut s, &vs, 1_000_000 + k as u32, None);
        }
        // Two layout lanes rewritten in place, one vertex swapped for a
        // vertex of the first tile.
        let lanes: Vec<LaneRef> = m
            .lanes()
            .filter(|&(_, at)| (at.batch as usize) < m.static_batches)
            .map(|(_, at)| at)
            .collect();
        for (k, at) in [lanes[lanes.len() / 2], lanes[lanes.len() - 3]]
            .into_iter()
            .enumerate()
        {
            let mut vs: Vec<u32> = m.lane_vertices(at).collect();
            vs[0] = tiles[0].vertices.0 + 20 + k as u32;
            let id = m.lane_element(at);
            place(&mut m, &mut s, &vs, id, Some(at));
        }
        for i in 0..m.nv {
            let x = m.rest_position(i);
            s.u[0][i] = 3e-5 * (x[1] * 900.0).sin();
            s.u[1][i] = 2e-5 * (x[2] * 700.0).cos();
            s.u[2][i] = 4e-5 * (x[0] * 500.0).sin();
        }
        (m, s)
    }

    #[test]
    fn the_update_in_the_tile_pass_keeps_the_bits_of_the_phases_one_at_a_time() {
        let (m, start) = edited();
        let deferred_tiles = m.tile_deferred.iter().filter(|&&d| d > 0).count();
        assert!(
            deferred_tiles > 0 && deferred_tiles < m.tiles.len(),
            "{deferred_tiles} of {} tiles hold deferred vertices",
            m.tiles.len()
        );
        assert!(m.batch_count() > m.static_batches);
        let tool = |k: usize| {
            let z = 24.5e-3 - 2e-5 * k as f32;
            Tool::at(ToolShape::Sphere { radius: 3e-3 }, [9e-3, 9e-3, z])
        };
        // The phases one at a time, each over every element or vertex.
        let mut s = start.clone();
        let mut ws = Workspace::new(&m);
        for k in 0..30 {
            crate::model::phases::elastic(&m, &mut s, &mut ws);
            crate::model::phases::summation(&m, &mut ws);
            crate::model::phases::update(&m, &mut s, &ws);
            crate::model::phases::collision(&m, &mut s, &tool(k));
        }
        assert_ne!(s.hash(&m), start.hash(&m));
        for threads in [1, 2, 3] {
            let mut t = start.clone();
            let mut ws = Workspace::new(&m);
            ws.set_pool(Arc::new(Pool::new(threads)));
            for k in 0..30 {
                let r = crate::model::step(
                    &m,
                    &mut t,
                    &mut ws,
                    Some(&tool(k)),
                    &mut WallClock::default(),
                );
                assert_eq!(r.work.update, m.nv as u64);
            }
            if threads > 1 {
                assert!(ws.crossing_len.iter().sum::<usize>() > 0);
            }
            assert_eq!(t.hash(&m), s.hash(&m), "{threads} threads");
            assert_eq!(t.tile_u, s.tile_u, "{threads} threads: the tiles' ranges");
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
