//! [`Mode::Implicit`]: implicit Euler on the element energy, solved by
//! Jacobi iterations with Chebyshev acceleration (no factorisation, so a
//! topology change costs nothing here).
//!
//! A step minimises `Φ(x) = Σ_i m_i/(2h²) |x_i − y_i|² + E(x)`, with the
//! inertial prediction `y = u + h v + h² g` and `E` the sum of eq. 1's
//! shape-matching energies `½ s_e Σ_i |x_i − x̄ − R R0_i|²` and, for
//! elements whose ν (their material's, or
//! [`Params::poisson`](super::Params::poisson) when set) is above 0, the
//! volume energies `½ κ_e (tr(Rᵀ F) − 3)²` (`F = A Arest⁻¹`, the element's
//! least-squares deformation gradient). Each iteration re-solves every
//! element's rotation (projective dynamics' local step, the same kernel as
//! the explicit modes), sums the forces `r = −∇Φ`, and moves each free
//! vertex by `r_i / D_i`, `D_i = m_i/h² + Σ_e` a bound on the energy's
//! Hessian diagonal; Chebyshev's weights turn the Jacobi sweeps into a
//! semi-iteration for the spectral radius `rho`. The velocity is the
//! step's position change over `h`, times the damping factor.
//!
//! The residual of a step is `|r|₂ = |∇Φ|₂` over the free vertices, N, at
//! the first and the last iterate evaluated ([`Residual`]).
//!
//! Every part of a step runs on the workspace's [`Pool`] (one thread by
//! default): phase (a) with the volume and isotropic-affine terms
//! (`implicit_terms`) by batches, the summation and the Jacobi update by
//! fixed chunks of vertices ([`Chunks`]), each chunk's residual, net force
//! and moment summed on its own and the chunks in order, then the tool
//! (phase (e), `pooled::collision`). What a share computes depends on its
//! index only, so the state, the feedback and the residual are the same
//! bits on any number of threads (`tests/threads_same_hash.rs`).
//!
//! Allocates nothing: every buffer is in the [`Workspace`] or the
//! [`Model`] (the rest quantities the terms read: `Arest⁻¹`,
//! `g_i = Arest⁻¹ R0_i`, kept by [`refresh_lane`]).

// Index loops over parallel arrays (lanes, components) read clearer
// than zipped iterators in these numeric loops.
#![allow(clippy::needless_range_loop)]

use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use super::build::rest_offset;
use super::kernels::{self, Span};
use super::pool::{Parts, Pool, share};
use super::step::{PhaseClock, StepReport};
use super::tool::Tool;
use super::{LANES, Model, State, Workspace, implicit_terms, pooled};

const L: usize = LANES;

/// The shape-matching weight over the element stiffness `k_e` in
/// [`Mode::Implicit`](super::Mode::Implicit), before the `1 / (1 + ν)`:
/// under any affine strain `ε` an isotropic element stores
/// `½ k_e Σ |ε R0|² = E V |ε|² / 6`, a shear modulus `E / 6` where a
/// continuum of ν = 0 has `E / 2` (the force model's column holds `E / 3`,
/// `docs/model.md`, "Validation"). Three times `k_e`, over `1 + ν`, gives
/// the shear modulus `E / (2 (1 + ν))` of the material.
pub(crate) const SHEAR_CALIBRATION: f64 = 3.0;

/// How far a step's solve got: the gradient norm `|∇Φ|₂` over the free
/// vertices, N, at the first iterate (`u + h v`) and at the
/// last one evaluated. Zero in the explicit modes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Residual {
    /// `|∇Φ|₂` at the first iterate, N.
    pub first: f32,
    /// `|∇Φ|₂` at the last iterate evaluated, N.
    pub last: f32,
    /// Iterations run.
    pub iterations: u32,
}

/// The Poisson ratio of lane `bl`: the override of
/// [`Params::poisson`](super::Params::poisson), else its material's.
fn nu(model: &Model, bl: usize) -> f64 {
    model.params.poisson.unwrap_or(model.poisson[bl] as f64)
}

/// True when some element has a volume term (ν above 0).
fn has_volume(model: &Model) -> bool {
    match model.params.poisson {
        Some(nu) => nu > 0.0,
        None => model.poisson[..model.batches.len() * L]
            .iter()
            .any(|&nu| nu > 0.0),
    }
}

/// Per element, the volume stiffness `κ_e = λ V_e`, N·m: `V_e` from the
/// energy rule `E V_e = k_e tr(Arest)`, λ from ν (0 without a volume
/// term).
fn kappa(model: &Model, bl: usize) -> f32 {
    let nu = nu(model, bl);
    let ar = &model.arest;
    let b = bl / L;
    let l = bl % L;
    let tr = (0..3).map(|d| ar[(b * 6 + d) * L + l] as f64).sum::<f64>();
    (model.stiffness[bl] as f64 * tr * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))) as f32
}

/// `Arest⁻¹` of lane `l` of batch `b`, row-major, or `None` when the
/// element is flat (fewer than four vertices off a plane).
fn arest_inverse(model: &Model, b: usize, l: usize) -> Option<[f32; 9]> {
    let a = |d: usize| model.arest[(b * 6 + d) * L + l] as f64;
    let (xx, yy, zz, xy, xz, yz) = (a(0), a(1), a(2), a(3), a(4), a(5));
    let c = [
        yy * zz - yz * yz,
        xz * yz - xy * zz,
        xy * yz - xz * yy,
        xx * zz - xz * xz,
        xy * xz - xx * yz,
        xx * yy - xy * xy,
    ];
    let det = xx * c[0] + xy * c[1] + xz * c[2];
    let tr = xx + yy + zz;
    if det.is_nan() || det <= 1e-6 * tr * tr * tr {
        return None;
    }
    let i = 1.0 / det;
    Some([c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]].map(|x| (x * i) as f32))
}

/// How far from isotropic `μ Arest⁻¹` may be (largest entry of
/// `I − μ Arest⁻¹`, `μ = tr(Arest) / 3`) for an element to count as
/// isotropic: a cube of 8 corners, or of every vertex of a full lattice,
/// is exactly so; rounding of `Arest` in `f32` is far below this.
const ISOTROPIC: f32 = 1e-4;

/// Recomputes lane `l` of batch `b`'s rest quantities from
/// `Model::arest`, its offsets and centre: `Arest⁻¹`, whether it is
/// anisotropic, and (for a batch in use) per vertex `g_i = Arest⁻¹ R0_i`
/// and `|g_i|`, their largest and their sum, which the volume term and
/// the Jacobi diagonal read instead of recomputing them each sweep.
/// Called wherever those are written (the model's build, a made element,
/// a vacated lane).
pub(crate) fn refresh_lane(model: &mut Model, b: usize, l: usize) {
    let inv = arest_inverse(model, b, l);
    let m = inv.unwrap_or([0.0; 9]);
    for k in 0..9 {
        model.arest_inv[(b * 9 + k) * L + l] = m[k];
    }
    let mu = (0..3)
        .map(|d| model.arest[(b * 6 + d) * L + l])
        .sum::<f32>()
        / 3.0;
    model.anisotropic[b * L + l] = inv.is_some()
        && (0..9).any(|k| {
            let id = if k % 4 == 0 { 1.0 } else { 0.0 };
            (id - mu * m[k]).abs() > ISOTROPIC
        });
    if b < model.batches.len() {
        let batch = model.batches[b];
        let (mut most, mut sum) = (0f32, 0f32);
        for i in 0..batch.n as usize {
            let slot = batch.slot0 as usize + i;
            let g = mat_vec(&m, rest(model, b, i, l));
            for c in 0..3 {
                model.rest_g[(slot * 3 + c) * L + l] = g[c];
            }
            let gn = norm(g);
            model.rest_gn[slot * L + l] = gn;
            most = most.max(gn);
            sum += gn;
        }
        model.g_most[b * L + l] = most;
        model.g_sum[b * L + l] = sum;
    }
}

fn mat_vec(m: &[f32; 9], v: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|r| m[r * 3] * v[0] + m[r * 3 + 1] * v[1] + m[r * 3 + 2] * v[2])
}

fn norm(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The element's rest offsets `R0_i`, one lane.
fn rest(model: &Model, b: usize, i: usize, l: usize) -> [f32; 3] {
    let batch = model.batches[b];
    let slot = batch.slot0 as usize + i;
    let h = model.voxel_size as f32;
    [0, 1, 2].map(|c| {
        rest_offset(
            model.offset[(slot * 3 + c) * L + l],
            model.centre[(b * 3 + c) * L + l],
            h,
        )
    })
}

/// Chebyshev's weight of iteration `k` for spectral radius `rho`, from
/// the last one (`1` for the first, where it has no effect).
fn chebyshev(k: u32, rho: f64, last: f64) -> f64 {
    match k {
        0 => 1.0,
        1 => 2.0 / (2.0 - rho * rho),
        _ => 4.0 / (4.0 - rho * rho * last),
    }
}

/// Each component of `a`, for workers to take disjoint pieces of.
fn parts3(a: &mut [Vec<f32>; 3]) -> [Parts<'_, f32>; 3] {
    let [x, y, z] = a;
    [x, y, z].map(|x| Parts::new(x.as_mut_slice()))
}

/// The piece `range` of each of `a`.
///
/// # Safety
///
/// As [`Parts::part`]: no two pieces in use at once overlap.
unsafe fn pieces3<'a>(
    a: &[Parts<'a, f32>; 3],
    range: std::ops::Range<usize>,
) -> [&'a mut [f32]; 3] {
    // SAFETY: the caller's promise, for each component alike.
    a.each_ref().map(|x| unsafe { x.part(range.clone()) })
}

/// Vertices per chunk of the sweep's reductions past the layout's tiles
/// (the vertices made by topology change).
const MADE_CHUNK: usize = 1024;

/// The sweep's fixed chunks of vertices: first one per tile (the tile's
/// vertices, and any between it and the next), then the vertices made by
/// topology change in runs of [`MADE_CHUNK`]. Each chunk's residual, net
/// force and moment are summed on their own, the chunks in order: what a
/// chunk sums does not depend on which thread took it, so the sums are
/// the same bits on any number of threads. (Eight tiles to a chunk, as
/// phase (e)'s feedback has, left cube-32's eight tiles one chunk, on one
/// thread.)
#[derive(Clone, Copy)]
struct Chunks {
    /// Chunks of tiles: one per tile.
    tiled: usize,
    /// The first vertex after them.
    base: usize,
    /// Chunks in all.
    total: usize,
}

impl Chunks {
    fn of(model: &Model) -> Self {
        let tiled = model.tiles.len();
        let base = if tiled == 0 { 0 } else { model.static_nv };
        Self {
            tiled,
            base,
            total: tiled + (model.nv - base).div_ceil(MADE_CHUNK),
        }
    }

    /// The first vertex of chunk `c` (`model.nv` past the last).
    fn start(&self, model: &Model, c: usize) -> usize {
        if c == 0 {
            0
        } else if c < self.tiled {
            model.tiles[c].vertices.0 as usize
        } else {
            (self.base + (c - self.tiled) * MADE_CHUNK).min(model.nv)
        }
    }

    /// Chunk `c`'s vertices and tiles.
    fn get(&self, model: &Model, c: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let tiles = if c < self.tiled {
            c..c + 1
        } else {
            model.tiles.len()..model.tiles.len()
        };
        (self.start(model, c)..self.start(model, c + 1), tiles)
    }

    /// The chunks of share `w` of `n`: those whose first vertex is in the
    /// share's part of the vertices; consecutive and disjoint in share
    /// order.
    fn share(&self, model: &Model, w: usize, n: usize) -> std::ops::Range<usize> {
        let at = |v: usize| {
            let (mut lo, mut hi) = (0, self.total);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if self.start(model, mid) < v {
                    lo = mid + 1;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let end = if w + 1 == n {
            self.total
        } else {
            at(share(model.nv, w + 1, n).start)
        };
        at(share(model.nv, w, n).start)..end
    }
}

/// Room for the sweep's per-chunk sums (`Workspace::sweep_partial`): the
/// most chunks a model of this capacity can have.
pub(crate) fn sweep_chunk_capacity(model: &Model) -> usize {
    model.tiles.len() + model.nv_cap.div_ceil(MADE_CHUNK) + 1
}

/// Per lane, what the step's sweeps and its Jacobi diagonal take from
/// the rest quantities and the params: each lane's share of `D`
/// (`ws.lane_diag`: `s_e (1 − 1/n)` plus the volume term's Gershgorin
/// row bound `κ_e max_i |g_i| · √3 Σ_j |g_j|`), `s_e μ` for the
/// isotropic-affine row bound (`ws.lane_aff`), `κ_e` (`ws.lane_kappa`)
/// and which terms a lane has (`ws.lane_terms`, and per batch any,
/// `ws.batch_terms`). Across the pool by batches. Returns the lanes with
/// the volume term and those with the isotropic-affine term.
fn lanes(pool: &Pool, model: &Model, ws: &mut Workspace) -> (u64, u64) {
    let with_volume = has_volume(model);
    let counts = [AtomicUsize::new(0), AtomicUsize::new(0)];
    let diag = Parts::new(&mut ws.lane_diag);
    let aff = Parts::new(&mut ws.lane_aff);
    let kap = Parts::new(&mut ws.lane_kappa);
    let terms = Parts::new(&mut ws.lane_terms);
    let any = Parts::new(&mut ws.batch_terms);
    pool.run(&|w, n| {
        let bs = share(model.batches.len(), w, n);
        let lanes = bs.start * L..bs.end * L;
        // SAFETY: the shares' batch ranges are disjoint, and so their
        // lanes.
        let (diag, aff, kap, terms, any) = unsafe {
            (
                diag.part(lanes.clone()),
                aff.part(lanes.clone()),
                kap.part(lanes.clone()),
                terms.part(lanes),
                any.part(bs.clone()),
            )
        };
        let (mut vols, mut affs) = (0, 0);
        for b in bs.clone() {
            let nb = model.batches[b].n as usize;
            let mut all = 0u8;
            for l in 0..L {
                let bl = b * L + l;
                let at = bl - bs.start * L;
                let element = model.lane_element[bl] != u32::MAX;
                let inverse = model.arest_inv[b * 9 * L + l] != 0.0;
                let mut d = model.scale[bl] * (1.0 - 1.0 / nb as f32);
                let mut t = 0u8;
                kap[at] = 0.0;
                if with_volume && nu(model, bl) > 0.0 && inverse {
                    let k = kappa(model, bl);
                    d += k * model.g_most[bl] * 3f32.sqrt() * model.g_sum[bl];
                    if element {
                        t |= implicit_terms::VOLUME;
                        kap[at] = k;
                        vols += 1;
                    }
                }
                diag[at] = d;
                aff[at] = 0.0;
                if model.anisotropic[bl] {
                    let mu = (0..3)
                        .map(|d| model.arest[(b * 6 + d) * L + l])
                        .sum::<f32>()
                        / 3.0;
                    aff[at] = model.scale[bl] * mu;
                    if element {
                        t |= implicit_terms::AFFINE;
                        affs += 1;
                    }
                }
                terms[at] = t;
                all |= t;
            }
            any[b - bs.start] = all;
        }
        counts[0].fetch_add(vols, Relaxed);
        counts[1].fetch_add(affs, Relaxed);
    });
    let [v, a] = counts.map(|c| c.into_inner() as u64);
    (v, a)
}

/// The step's start, per vertex across the pool: the Jacobi diagonal
/// `D_i = m_i/h² + Σ_e` of the lanes' shares ([`lanes`]) over the
/// vertex's incidences in their order, the isotropic-affine term's row
/// bound `s μ |g_i| Σ_j |g_j|` for an anisotropic element; and the
/// step's start, the inertial prediction `y`, and the first iterate
/// `u + h v` (`y` without gravity, so that a body at rest in equilibrium
/// is a fixed point of any number of iterations: from `y` an unconverged
/// solve settles off equilibrium, and with 5 iterations a 50 kPa column
/// sagged 27 times too far).
fn start(pool: &Pool, model: &Model, state: &mut State, ws: &mut Workspace) {
    let h = model.params.timestep as f32;
    let h2 = (model.params.timestep * model.params.timestep) as f32;
    let g = model.params.gravity.map(|x| x as f32);
    let (lane_diag, lane_aff) = (&ws.lane_diag, &ws.lane_aff);
    let diag = Parts::new(&mut ws.diag);
    let (st, pr, pv, u) = (
        parts3(&mut ws.start),
        parts3(&mut ws.predicted),
        parts3(&mut ws.previous),
        parts3(&mut state.u),
    );
    let v = &state.v;
    pool.run(&|w, n| {
        let vs = share(model.nv, w, n);
        // SAFETY: the shares' vertex ranges are disjoint.
        let (diag, st, pr, pv, u) = unsafe {
            let p = |a| pieces3(a, vs.clone());
            (diag.part(vs.clone()), p(&st), p(&pr), p(&pv), p(&u))
        };
        for i in vs.clone() {
            let at = i - vs.start;
            let mut d = model.mass[i] / h2;
            for &o in &model.inc[model.inc_start[i] as usize..model.inc_end[i] as usize] {
                let slot = o as usize / (3 * L);
                let lane = o as usize % (3 * L);
                let bl = model.slot_batch[slot] as usize * L + lane;
                d += lane_diag[bl];
                if model.anisotropic[bl] {
                    d += lane_aff[bl] * model.rest_gn[slot * L + lane] * model.g_sum[bl];
                }
            }
            // A vertex that lost its every element to a cut has no mass
            // and no element (it is not free, its force is 0): a positive
            // diagonal keeps its sweep at 0 / D = 0, not 0 / 0.
            diag[at] = d.max(f32::MIN_POSITIVE);
            for c in 0..3 {
                let (x, vel, free) = (u[c][at], v[c][i], model.free[i]);
                st[c][at] = x;
                let guess = x + free * h * vel;
                pr[c][at] = guess + free * h * h * g[c];
                pv[c][at] = guess;
                u[c][at] = guess;
            }
        }
    });
}

/// Phase (a) of a sweep across the pool, by batches split by slots:
/// each share's batches' rotations and eq. 1's forces (the elastic
/// kernel), then their isotropic-affine and volume forces
/// (`implicit_terms`), while the batch is in cache. Returns the element
/// lanes the elastic kernel did.
fn elastic_terms(pool: &Pool, model: &Model, state: &mut State, ws: &mut Workspace) -> u64 {
    let done = AtomicUsize::new(0);
    let u = &state.u;
    let q = Parts::new(&mut state.q);
    let out = Parts::new(&mut ws.out);
    let aq = Parts::new(&mut ws.affine_q);
    let (kappa, terms, any) = (&ws.lane_kappa, &ws.lane_terms, &ws.batch_terms);
    pool.run(&|w, n| {
        let bs = pooled::batches_by_slots(model, 0..model.batches.len(), w, n);
        if bs.is_empty() {
            return;
        }
        let (qs, os) = kernels::batch_spans(model, bs.clone());
        // SAFETY: the shares' batch ranges are consecutive and disjoint,
        // and so are their spans: batches hold consecutive slots in batch
        // order (`pooled::check_pieces`).
        let (q, out, aq) = unsafe {
            (
                q.part(qs.clone()),
                out.part(os.clone()),
                aq.part(bs.start * 4 * L..bs.end * 4 * L),
            )
        };
        done.fetch_add(kernels::elastic_into(model, u, q, out, bs.clone()), Relaxed);
        for b in bs.clone() {
            if any[b] == 0 {
                continue;
            }
            let batch = model.batches[b];
            let o = batch.slot0 as usize * 3 * L - os.start;
            let at = (b - bs.start) * 4 * L;
            let inp = implicit_terms::BatchIn {
                u,
                q: &q[at..at + 4 * L],
                kappa: &kappa[b * L..(b + 1) * L],
                terms: &terms[b * L..(b + 1) * L],
            };
            implicit_terms::add_batch(
                model,
                b,
                &inp,
                &mut aq[at..at + 4 * L],
                &mut out[o..o + batch.n as usize * 3 * L],
            );
        }
    });
    done.into_inner() as u64
}

/// A sweep's summation and vertex update across the pool, by
/// [`Chunks`]: each vertex's force summed over its incidences in their
/// order (phase (c)), its residual `r_i = f_i − m_i/h² (x_i − y_i)` and
/// its Chebyshev-weighted Jacobi move by `r_i / D_i`, and per chunk the
/// sums of `|r|²`, `Σ r` and `Σ x × r` (x before the move); then, with
/// `ranges`, the chunk's tiles' displacement ranges for the tool's broad
/// phase. Returns `|r|²`, the net force, its moment about the origin and
/// the element-vertex terms summed.
fn sweep(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    w: f32,
    ranges: bool,
) -> (f64, [f64; 3], [f64; 3], u64) {
    let chunks = Chunks::of(model);
    let h = model.params.timestep as f32;
    let inv_h2 = 1.0 / (h * h);
    let terms = AtomicUsize::new(0);
    let (out, predicted, diag) = (&ws.out, &ws.predicted, &ws.diag);
    let (force, previous) = (parts3(&mut ws.force), parts3(&mut ws.previous));
    let partial = Parts::new(&mut ws.sweep_partial[..chunks.total]);
    let State { u, v, tile_u, .. } = state;
    let (u, v) = (parts3(u), parts3(v));
    let tile_u = Parts::new(tile_u.as_mut_slice());
    pool.run(&|s, n| {
        let mut summed = 0;
        for c in chunks.share(model, s, n) {
            let (vs, tiles) = chunks.get(model, c);
            // SAFETY: chunks hold disjoint vertices and tiles (tiles hold
            // consecutive vertices in tile order: `pooled::check_pieces`),
            // and each chunk goes to one share.
            let (f, prev, uu, vv, tu, p) = unsafe {
                let p = |a| pieces3(a, vs.clone());
                (
                    p(&force),
                    p(&previous),
                    p(&u),
                    p(&v),
                    tile_u.part(tiles.clone()),
                    &mut partial.part(c..c + 1)[0],
                )
            };
            let (mut norm2, mut net, mut moment) = (0f64, [0f64; 3], [0f64; 3]);
            for i in vs.clone() {
                let at = i - vs.start;
                let x = [0, 1, 2].map(|c| (model.rest[c][i] + uu[c][at]) as f64);
                let (sum, k) = kernels::sum_vertex(model, out, i);
                summed += k;
                let mut res = [0f32; 3];
                for c in 0..3 {
                    f[c][at] = sum[c];
                    let x = uu[c][at];
                    res[c] =
                        model.free[i] * (sum[c] - model.mass[i] * inv_h2 * (x - predicted[c][i]));
                    norm2 += (res[c] as f64) * (res[c] as f64);
                    let jacobi = x + res[c] / diag[i];
                    let before = prev[c][at];
                    uu[c][at] = w * (jacobi - before) + before;
                    prev[c][at] = x;
                }
                let r = res.map(|x| x as f64);
                for c in 0..3 {
                    net[c] += r[c];
                }
                moment[0] += x[1] * r[2] - x[2] * r[1];
                moment[1] += x[2] * r[0] - x[0] * r[2];
                moment[2] += x[0] * r[1] - x[1] * r[0];
            }
            *p = [
                norm2, net[0], net[1], net[2], moment[0], moment[1], moment[2],
            ];
            if ranges {
                let span = Span {
                    base: vs.start,
                    u: uu,
                    v: vv,
                };
                kernels::tile_ranges_into(model, &span, tu, tiles);
            }
        }
        terms.fetch_add(summed, Relaxed);
    });
    let mut sums = [0f64; 7];
    for p in &ws.sweep_partial[..chunks.total] {
        for k in 0..7 {
            sums[k] += p[k];
        }
    }
    (
        sums[0],
        [sums[1], sums[2], sums[3]],
        [sums[4], sums[5], sums[6]],
        terms.into_inner() as u64,
    )
}

/// The step's end across the pool, by [`Chunks`]: each free vertex's
/// velocity, its position change over `h` times the damping factor; then
/// the tiles' displacement ranges.
fn finish(pool: &Pool, model: &Model, state: &mut State, ws: &Workspace) {
    let chunks = Chunks::of(model);
    let inv_h = 1.0 / model.params.timestep as f32;
    let start = &ws.start;
    let State { u, v, tile_u, .. } = state;
    let (u, v) = (parts3(u), parts3(v));
    let tile_u = Parts::new(tile_u.as_mut_slice());
    pool.run(&|s, n| {
        for c in chunks.share(model, s, n) {
            let (vs, tiles) = chunks.get(model, c);
            // SAFETY: as in `sweep`.
            let (uu, vv, tu) = unsafe {
                let p = |a| pieces3(a, vs.clone());
                (p(&u), p(&v), tile_u.part(tiles.clone()))
            };
            for c in 0..3 {
                for i in vs.clone() {
                    let at = i - vs.start;
                    if model.free[i] != 0.0 {
                        vv[c][at] = (uu[c][at] - start[c][i]) * inv_h * model.damp[i];
                    }
                }
            }
            let span = Span {
                base: vs.start,
                u: uu,
                v: vv,
            };
            kernels::tile_ranges_into(model, &span, tu, tiles);
        }
    });
}

/// Phases (a) to (d) of one implicit step: `iterations` Jacobi sweeps,
/// then the velocity; on the workspace's pool, the same bits on any
/// number of threads (each phase writes disjoint pieces; the sums are
/// per vertex over its incidences, or per fixed chunk, the chunks in
/// order). Timed and counted into `r` as the explicit phases are
/// (elastic: element lanes, volume and isotropic-affine lanes included;
/// summation: terms; update: vertex updates); the summation is fused
/// with the update and timed with it. Returns the clock's last reading.
pub(crate) fn solve(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    (iterations, rho): (u32, f64),
    tool: Option<&Tool>,
    clock: &mut impl PhaseClock,
    r: &mut StepReport,
) -> u64 {
    assert!(
        ws.diag.len() == model.nv_cap
            && ws.lane_diag.len() == model.batch_cap * L
            && ws.lane_aff.len() == model.batch_cap * L
            && ws.lane_kappa.len() == model.batch_cap * L
            && ws.lane_terms.len() == model.batch_cap * L
            && ws.batch_terms.len() == model.batch_cap
            && ws.sweep_partial.len() >= Chunks::of(model).total,
        "the workspace was not made for this model (Workspace::new)"
    );
    pooled::check_pieces(model);
    let pool = ws.pool.clone();
    let n = model.nv;
    let t0 = clock.now_ns();
    let (volume_lanes, affine_lanes) = lanes(&pool, model, ws);
    start(&pool, model, state, ws);
    r.ns.update += clock.now_ns() - t0;
    r.work.update += n as u64;
    let mut omega = 1.0;
    let mut residual = super::Residual {
        iterations,
        ..Default::default()
    };
    for k in 0..iterations.max(1) {
        let t0 = clock.now_ns();
        r.work.elastic += elastic_terms(&pool, model, state, ws) + affine_lanes + volume_lanes;
        let t1 = clock.now_ns();
        omega = chebyshev(k, rho, omega);
        let (norm2, net, moment, terms) =
            sweep(&pool, model, state, ws, omega as f32, tool.is_some());
        r.work.summation += terms;
        // The tool as a constraint inside the iterations: vertices it
        // holds are kept on its surface, and what they cannot balance is
        // its reaction.
        if let Some(tool) = tool {
            let _ = pooled::collision(&pool, model, state, ws, tool);
            let p = tool.position.map(|x| x as f64);
            r.feedback.force = net;
            r.feedback.torque = [
                moment[0] - (p[1] * net[2] - p[2] * net[1]),
                moment[1] - (p[2] * net[0] - p[0] * net[2]),
                moment[2] - (p[0] * net[1] - p[1] * net[0]),
            ];
        }
        let norm = norm2.sqrt() as f32;
        if k == 0 {
            residual.first = norm;
        }
        residual.last = norm;
        let t3 = clock.now_ns();
        r.ns.elastic += t1 - t0;
        r.ns.update += t3 - t1;
        r.work.update += n as u64;
    }
    let t0 = clock.now_ns();
    finish(&pool, model, state, ws);
    let t1 = clock.now_ns();
    r.ns.update += t1 - t0;
    r.residual = residual;
    t1
}
