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
//! Allocates nothing: every buffer is in the [`Workspace`].

// Index loops over parallel arrays (lanes, components) read clearer
// than zipped iterators in these numeric loops.
#![allow(clippy::needless_range_loop)]

use super::build::rest_offset;
use super::kernels;
use super::step::{PhaseClock, StepReport};
use super::tool::Tool;
use super::{LANES, Model, State, Workspace};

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

/// The precomputed `Arest⁻¹` of lane `l` of batch `b` (row-major), or
/// `None` when the element is flat ([`arest_inverse`]).
fn lane_inverse(model: &Model, b: usize, l: usize) -> Option<[f32; 9]> {
    let m: [f32; 9] = std::array::from_fn(|k| model.arest_inv[(b * 9 + k) * L + l]);
    (m[0] != 0.0).then_some(m)
}

/// How far from isotropic `μ Arest⁻¹` may be (largest entry of
/// `I − μ Arest⁻¹`, `μ = tr(Arest) / 3`) for an element to count as
/// isotropic: a cube of 8 corners, or of every vertex of a full lattice,
/// is exactly so; rounding of `Arest` in `f32` is far below this.
const ISOTROPIC: f32 = 1e-4;

/// Recomputes lane `l` of batch `b`'s `Arest⁻¹` and whether it is
/// anisotropic, from `Model::arest`: called wherever that is written
/// (the model's build, a made element, a vacated lane).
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

/// Each element's share of its vertices' Jacobi diagonal into
/// `ws.lane_diag`, then each vertex's `D_i` into `ws.diag`: the
/// shape-matching Hessian's diagonal `s_e (1 − 1/n)`, and for the volume
/// term Gershgorin's row bound `κ_e max_i |g_i| · √3 Σ_j |g_j|`
/// (`g_i = Arest⁻¹ R0_i`), so that the iteration converges.
fn diagonal(model: &Model, ws: &mut Workspace) {
    let with_volume = has_volume(model);
    for (b, batch) in model.batches.iter().enumerate() {
        let n = batch.n as usize;
        for l in 0..L {
            let bl = b * L + l;
            let mut d = model.scale[bl] * (1.0 - 1.0 / n as f32);
            if with_volume
                && nu(model, bl) > 0.0
                && let Some(m) = lane_inverse(model, b, l)
            {
                let (mut most, mut sum) = (0f32, 0f32);
                for i in 0..n {
                    let g = norm(mat_vec(&m, rest(model, b, i, l)));
                    most = most.max(g);
                    sum += g;
                }
                d += kappa(model, bl) * most * 3f32.sqrt() * sum;
            }
            ws.lane_diag[bl] = d;
        }
    }
    let h2 = (model.params.timestep * model.params.timestep) as f32;
    for v in 0..model.nv {
        let mut d = model.mass[v] / h2;
        for &o in &model.inc[model.inc_start[v] as usize..model.inc_end[v] as usize] {
            let slot = o as usize / (3 * L);
            let lane = o as usize % (3 * L);
            let b = model.slot_batch[slot] as usize;
            d += ws.lane_diag[b * L + lane];
            if model.anisotropic[b * L + lane] {
                d += affine_diagonal(model, b, slot - model.batches[b].slot0 as usize, lane);
            }
        }
        // A vertex that lost its every element to a cut has no mass and
        // no element (it is not free, its force is 0): a positive
        // diagonal keeps its sweep at 0 / D = 0, not 0 / 0.
        ws.diag[v] = d.max(f32::MIN_POSITIVE);
    }
}

/// What the isotropic-affine term adds to vertex `i`'s Jacobi diagonal
/// in lane `l` of batch `b`: Gershgorin's row bound of its affine part,
/// so that `D` still bounds the Hessian's row and Jacobi converges (the
/// diagonal alone, `s μ |Arest⁻¹ R0_i|²`, let a 50 kPa Hertz block
/// diverge).
fn affine_diagonal(model: &Model, b: usize, i: usize, l: usize) -> f32 {
    let Some(m) = lane_inverse(model, b, l) else {
        return 0.0;
    };
    let r0 = rest(model, b, i, l);
    let mr = mat_vec(&m, r0);
    let mu = (0..3)
        .map(|d| model.arest[(b * 6 + d) * L + l])
        .sum::<f32>()
        / 3.0;
    // Gershgorin's row of the affine part's Hessian, s μ |M⁻¹ R0_i| Σ_j
    // |M⁻¹ R0_j|: its Gram matrix of the M⁻¹ R0_j has M⁻¹'s eigenvalues,
    // up to μ / λ_min(M) times s, which a diagonal alone does not bound.
    let n = model.batches[b].n as usize;
    let sum: f32 = (0..n)
        .map(|j| norm(mat_vec(&m, rest(model, b, j, l))))
        .sum();
    model.scale[b * L + l] * mu * norm(mr) * sum
}

/// The isotropic-affine term: for every anisotropic element, turns the
/// affine part of eq. 1's energy isotropic. Split at rest-offset moment
/// `M = Σ R0 R0ᵀ`, eq. 1's energy is
/// `½ s (tr((F − R) M (F − R)ᵀ) + Σ |n_i|²)`, `F = A M⁻¹` the element's
/// least-squares deformation gradient and `n_i = x_i − x̄ − F R0_i` what
/// no affine map gives; an anisotropic `M` (hanging vertices on some
/// faces only, a partial or elongated block) makes the element stiffer
/// along its long moments and softer across them. This replaces the
/// affine part by `½ s μ |F − R*|²`, `μ = tr(M) / 3`, `R*` the rotation of
/// `F`: the energy of an isotropic element with the same `k_e`, the
/// non-affine part unchanged. Added to the forces phase (a) wrote
/// (`s (g_i − x_i)`, with the rotation `R` of `A`), per vertex:
/// `s ((F − R) − μ (F − R*) M⁻¹) R0_i`, which sums to zero. Isotropic
/// elements (every voxel) have none: their forces are eq. 1's. `R*` is
/// found by the same fixed point as phase (a)'s, warm-started from
/// `ws.affine_q`. Returns the element lanes done.
fn isotropic_affine(model: &Model, state: &State, ws: &mut Workspace) -> usize {
    let iters = model.params.rotation_iterations.max(1);
    let mut lanes = 0;
    for (b, batch) in model.batches.iter().enumerate() {
        let n = batch.n as usize;
        let s0 = batch.slot0 as usize;
        for l in 0..L {
            let bl = b * L + l;
            if !model.anisotropic[bl] || model.lane_element[bl] == u32::MAX {
                continue;
            }
            let Some(m) = lane_inverse(model, b, l) else {
                continue;
            };
            lanes += 1;
            let ar = |d: usize| model.arest[(b * 6 + d) * L + l];
            let mu = (ar(0) + ar(1) + ar(2)) / 3.0;
            // A = M + Σ u R0ᵀ (Σ R0 = 0).
            let mut a = [
                ar(0),
                ar(3),
                ar(4),
                ar(3),
                ar(1),
                ar(5),
                ar(4),
                ar(5),
                ar(2),
            ];
            for i in 0..n {
                let v = model.idx[(s0 + i) * L + l] as usize;
                let r0 = rest(model, b, i, l);
                for row in 0..3 {
                    for col in 0..3 {
                        a[row * 3 + col] += state.u[row][v] * r0[col];
                    }
                }
            }
            let f = mat_mul(&a, &m);
            let mut q = [0, 1, 2, 3].map(|c| ws.affine_q[(b * 4 + c) * L + l]);
            let rs = polar(&f, &mut q, iters);
            for c in 0..4 {
                ws.affine_q[(b * 4 + c) * L + l] = q[c];
            }
            let rk = quat_matrix([0, 1, 2, 3].map(|c| state.q[(b * 4 + c) * L + l]));
            // C = (F − R) − μ (F − R*) M⁻¹.
            let mut fr = f;
            for k in 0..9 {
                fr[k] -= rs[k];
            }
            let frm = mat_mul(&fr, &m);
            let c: [f32; 9] = std::array::from_fn(|k| (f[k] - rk[k]) - mu * frm[k]);
            let s = model.scale[bl];
            for i in 0..n {
                let g = mat_vec(&c, rest(model, b, i, l));
                for k in 0..3 {
                    ws.out[((s0 + i) * 3 + k) * L + l] += s * g[k];
                }
            }
        }
    }
    lanes
}

fn mat_mul(x: &[f32; 9], y: &[f32; 9]) -> [f32; 9] {
    std::array::from_fn(|k| {
        let (r, c) = (k / 3, k % 3);
        (0..3).map(|j| x[r * 3 + j] * y[j * 3 + c]).sum()
    })
}

/// The rotational part of `a` by phase (a)'s fixed point (turn by
/// `Σ_k R_k × a_k / |Σ_k R_k · a_k|`, applied as the unit quaternion
/// `(1, ω/2)` normalised), `iters` turns from the warm start `q`, which
/// receives the result.
fn polar(a: &[f32; 9], q: &mut [f32; 4], iters: u32) -> [f32; 9] {
    let mut r = quat_matrix(*q);
    for _ in 0..iters {
        let (mut w, mut dot) = ([0f32; 3], 0f32);
        for k in 0..3 {
            let p = [r[k], r[3 + k], r[6 + k]];
            let s = [a[k], a[3 + k], a[6 + k]];
            w[0] += p[1] * s[2] - p[2] * s[1];
            w[1] += p[2] * s[0] - p[0] * s[2];
            w[2] += p[0] * s[1] - p[1] * s[0];
            dot += p[0] * s[0] + p[1] * s[1] + p[2] * s[2];
        }
        let f = 0.5 / (dot.abs() + 1e-30);
        let [hx, hy, hz] = w.map(|x| x * f);
        let [qw, x, y, z] = *q;
        let n = [
            qw - hx * x - hy * y - hz * z,
            x + hx * qw + (hy * z - hz * y),
            y + hy * qw + (hz * x - hx * z),
            z + hz * qw + (hx * y - hy * x),
        ];
        let inv = 1.0 / (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3]).sqrt();
        *q = n.map(|x| x * inv);
        r = quat_matrix(*q);
    }
    r
}

/// Adds each element's volume force `−κ_e e_v R Arest⁻¹ R0_i`,
/// `e_v = tr(Rᵀ F) − 3`, to its forces in `ws.out` (after phase (a), whose
/// rotations it takes). It sums to zero and has zero moment at the
/// rotation's fixed point. Returns the element lanes done.
fn volume(model: &Model, state: &State, ws: &mut Workspace) -> usize {
    let mut lanes = 0;
    for (b, batch) in model.batches.iter().enumerate() {
        let n = batch.n as usize;
        let s0 = batch.slot0 as usize;
        for l in 0..L {
            let bl = b * L + l;
            if model.lane_element[bl] == u32::MAX || nu(model, bl) <= 0.0 {
                continue;
            }
            let Some(m) = lane_inverse(model, b, l) else {
                continue;
            };
            lanes += 1;
            // D = Σ u R0ᵀ, so that F − I = D Arest⁻¹ (Arest Arest⁻¹ = I).
            let mut d = [0f32; 9];
            for i in 0..n {
                let v = model.idx[(s0 + i) * L + l] as usize;
                let r0 = rest(model, b, i, l);
                for row in 0..3 {
                    for col in 0..3 {
                        d[row * 3 + col] += state.u[row][v] * r0[col];
                    }
                }
            }
            let q = [0, 1, 2, 3].map(|c| state.q[(b * 4 + c) * L + l]);
            let r = quat_matrix(q);
            // tr(Rᵀ F) − 3 = tr(Rᵀ D Arest⁻¹) + tr(R) − 3, and
            // tr(R) − 3 = −4 |q_xyz|² without the cancellation.
            let mut ev = -4.0 * (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
            for row in 0..3 {
                for col in 0..3 {
                    let dm: f32 = (0..3).map(|k| d[row * 3 + k] * m[k * 3 + col]).sum();
                    ev += r[row * 3 + col] * dm;
                }
            }
            let coef = -kappa(model, bl) * ev;
            for i in 0..n {
                let g = mat_vec(&r, mat_vec(&m, rest(model, b, i, l)));
                for c in 0..3 {
                    ws.out[((s0 + i) * 3 + c) * L + l] += coef * g[c];
                }
            }
        }
    }
    lanes
}

fn quat_matrix([w, x, y, z]: [f32; 4]) -> [f32; 9] {
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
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

/// Phases (a) to (d) of one implicit step: `iterations` Jacobi sweeps,
/// then the velocity; timed and counted into `r` as the explicit phases
/// are (elastic: element lanes, volume lanes included; summation: terms;
/// update: vertex updates). Returns the clock's last reading.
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
        ws.diag.len() == model.nv_cap && ws.lane_diag.len() == model.batch_cap * L,
        "the workspace was not made for this model (Workspace::new)"
    );
    let n = model.nv;
    let h = model.params.timestep as f32;
    let inv_h2 = 1.0 / (h * h);
    let g = model.params.gravity.map(|x| x as f32);
    let t0 = clock.now_ns();
    diagonal(model, ws);
    // The step's start, the inertial prediction `y`, and the first
    // iterate `u + h v`: `y` without gravity, so that a body at rest in
    // equilibrium is a fixed point of any number of iterations (from `y`
    // an unconverged solve settles off equilibrium: with 5 iterations a
    // 50 kPa column sagged 27 times too far).
    for c in 0..3 {
        for i in 0..n {
            let (u, v, free) = (state.u[c][i], state.v[c][i], model.free[i]);
            ws.start[c][i] = u;
            let guess = u + free * h * v;
            ws.predicted[c][i] = guess + free * h * h * g[c];
            ws.previous[c][i] = guess;
            state.u[c][i] = guess;
        }
    }
    r.ns.update += clock.now_ns() - t0;
    r.work.update += n as u64;
    let with_volume = has_volume(model);
    let mut omega = 1.0;
    let mut residual = super::Residual {
        iterations,
        ..Default::default()
    };
    for k in 0..iterations.max(1) {
        let t0 = clock.now_ns();
        r.work.elastic += kernels::elastic_batches(model, state, ws, 0..model.batches.len()) as u64;
        r.work.elastic += isotropic_affine(model, state, ws) as u64;
        if with_volume {
            r.work.elastic += volume(model, state, ws) as u64;
        }
        let t1 = clock.now_ns();
        r.work.summation += kernels::summation_vertices(model, ws, 0..n) as u64;
        let t2 = clock.now_ns();
        omega = chebyshev(k, rho, omega);
        let w = omega as f32;
        let mut norm2 = 0f64;
        let (mut net, mut moment) = ([0f64; 3], [0f64; 3]);
        for i in 0..n {
            let x = state.position(model, i).map(|x| x as f64);
            let mut res = [0f32; 3];
            for c in 0..3 {
                let x = state.u[c][i];
                res[c] = model.free[i]
                    * (ws.force[c][i] - model.mass[i] * inv_h2 * (x - ws.predicted[c][i]));
                norm2 += (res[c] as f64) * (res[c] as f64);
                let jacobi = x + res[c] / ws.diag[i];
                let prev = ws.previous[c][i];
                state.u[c][i] = w * (jacobi - prev) + prev;
                ws.previous[c][i] = x;
            }
            if tool.is_some() {
                let f = res.map(|x| x as f64);
                for c in 0..3 {
                    net[c] += f[c];
                }
                moment[0] += x[1] * f[2] - x[2] * f[1];
                moment[1] += x[2] * f[0] - x[0] * f[2];
                moment[2] += x[0] * f[1] - x[1] * f[0];
            }
        }
        // The tool as a constraint inside the iterations: vertices it
        // holds are kept on its surface, and what they cannot balance is
        // its reaction.
        if let Some(tool) = tool {
            kernels::tile_ranges(model, state);
            kernels::collision_checked(model, state, tool);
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
        r.ns.summation += t2 - t1;
        r.ns.update += t3 - t2;
        r.work.update += n as u64;
    }
    let t0 = clock.now_ns();
    let inv_h = 1.0 / h;
    for c in 0..3 {
        for i in 0..n {
            if model.free[i] != 0.0 {
                state.v[c][i] = (state.u[c][i] - ws.start[c][i]) * inv_h * model.damp[i];
            }
        }
    }
    kernels::tile_ranges(model, state);
    let t1 = clock.now_ns();
    r.ns.update += t1 - t0;
    r.residual = residual;
    t1
}
