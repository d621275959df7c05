//! [`Mode::Implicit`](super::Mode::Implicit)'s two terms beside eq. 1's
//! forces, the isotropic affine part and the volume term
//! (`super::implicit`'s module doc says what they are), one batch of
//! [`LANES`] elements at a time: every quantity an array over the lanes,
//! each lane's arithmetic the same operations in the same order as one
//! element computed alone, so that the compiler vectorises the lanes and
//! the bits do not depend on it. Lanes a term does not apply to compute
//! alongside and write nothing.
//!
//! The rest quantities are read, not recomputed: `Arest⁻¹`
//! (`Model::arest_inv`) and `g_i = Arest⁻¹ R0_i` per element-vertex
//! (`Model::rest_g`), kept by `implicit::refresh_lane` wherever the rest
//! shape is written.

// Index loops over parallel arrays (lanes, components) read clearer
// than zipped iterators in these numeric loops.
#![allow(clippy::needless_range_loop)]

use super::build::rest_offset;
use super::{LANES, Model};

const L: usize = LANES;

/// One value per lane.
type V = [f32; L];

/// A lane has the volume term (bit of `Workspace::lane_terms`).
pub(crate) const VOLUME: u8 = 1;
/// A lane has the isotropic-affine term.
pub(crate) const AFFINE: u8 = 2;

/// What batch `b`'s terms read beside the model: its lanes' rotations
/// from phase (a) (`q`, 4 components of [`LANES`]), their volume
/// stiffnesses `κ_e` (N·m) and which terms each lane has.
pub(crate) struct BatchIn<'a> {
    pub u: &'a [Vec<f32>; 3],
    pub q: &'a [f32],
    pub kappa: &'a [f32],
    pub terms: &'a [u8],
}

/// Adds batch `b`'s isotropic-affine forces and then its volume forces to
/// `out` (the batch's slots of `Workspace::out`, `n · 3 · LANES` long),
/// updating the affine rotations' warm start `aq` (the batch's piece of
/// `Workspace::affine_q`) in the lanes that have the term.
pub(crate) fn add_batch(model: &Model, b: usize, inp: &BatchIn, aq: &mut [f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if super::kernels::kernel() != super::Kernel::Portable {
        // SAFETY: a kernel other than the portable one is chosen only where
        // the processor has AVX2 and FMA (`Kernel::available`).
        return unsafe { add_batch_avx2(model, b, inp, aq, out) };
    }
    add_batch_body(model, b, inp, aq, out);
}

/// [`add_batch_body`] compiled for AVX2: the same operations (no fused
/// multiply-add is written, and none is made without being written), so
/// the same bits, eight lanes to a register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_batch_avx2(model: &Model, b: usize, inp: &BatchIn, aq: &mut [f32], out: &mut [f32]) {
    add_batch_body(model, b, inp, aq, out);
}

/// The sum `(s + a) + b + c` as `Iterator::sum` makes it, from its
/// starting value: the scalar version summed so, and these are its bits.
#[inline(always)]
fn sum3(a: f32, b: f32, c: f32) -> f32 {
    [a, b, c].into_iter().sum()
}

#[inline(always)]
fn add_batch_body(model: &Model, b: usize, inp: &BatchIn, aq: &mut [f32], out: &mut [f32]) {
    let batch = model.batches[b];
    let n = batch.n as usize;
    let s0 = batch.slot0 as usize;
    let h = model.voxel_size as f32;
    let (mut vol, mut aff) = ([false; L], [false; L]);
    for l in 0..L {
        vol[l] = inp.terms[l] & VOLUME != 0;
        aff[l] = inp.terms[l] & AFFINE != 0;
    }
    let (any_vol, any_aff) = (vol.contains(&true), aff.contains(&true));
    assert!(out.len() >= n * 3 * L && aq.len() >= 4 * L && inp.q.len() >= 4 * L);
    let ar: [V; 6] = load(&model.arest, b * 6);
    let centre: [V; 3] = load(&model.centre, b * 3);
    let rest = |i: usize| -> [V; 3] {
        let slot = s0 + i;
        let off = &model.offset[slot * 3 * L..(slot + 1) * 3 * L];
        let mut r0 = [[0f32; L]; 3];
        for c in 0..3 {
            for l in 0..L {
                r0[c][l] = rest_offset(off[c * L + l], centre[c][l], h);
            }
        }
        r0
    };
    // D = Σ u R0ᵀ (the volume term's) and A = M + Σ u R0ᵀ (the affine
    // part's), summed apart as each term did alone.
    let mut d = [[0f32; L]; 9];
    let mut a: [V; 9] = [
        ar[0], ar[3], ar[4], ar[3], ar[1], ar[5], ar[4], ar[5], ar[2],
    ];
    for i in 0..n {
        let slot = s0 + i;
        let r0 = rest(i);
        let idx = &model.idx[slot * L..(slot + 1) * L];
        let mut uu = [[0f32; L]; 3];
        for l in 0..L {
            let v = idx[l] as usize;
            for c in 0..3 {
                uu[c][l] = inp.u[c][v];
            }
        }
        for row in 0..3 {
            for col in 0..3 {
                for l in 0..L {
                    let p = uu[row][l] * r0[col][l];
                    d[row * 3 + col][l] += p;
                    a[row * 3 + col][l] += p;
                }
            }
        }
    }
    let m: [V; 9] = load(&model.arest_inv, b * 9);
    let qk: [V; 4] = load(inp.q, 0);
    let rk = quat_matrix(&qk);
    if any_aff {
        let f = mat_mul(&a, &m);
        let mut qa: [V; 4] = load(aq, 0);
        let rs = polar(&f, &mut qa, model.params.rotation_iterations.max(1));
        for c in 0..4 {
            for l in 0..L {
                if aff[l] {
                    aq[c * L + l] = qa[c][l];
                }
            }
        }
        // C = (F − R) − μ (F − R*) M⁻¹.
        let mut fr = [[0f32; L]; 9];
        for k in 0..9 {
            for l in 0..L {
                fr[k][l] = f[k][l] - rs[k][l];
            }
        }
        let frm = mat_mul(&fr, &m);
        let mut mu = [0f32; L];
        for l in 0..L {
            mu[l] = (ar[0][l] + ar[1][l] + ar[2][l]) / 3.0;
        }
        let mut cm = [[0f32; L]; 9];
        for k in 0..9 {
            for l in 0..L {
                cm[k][l] = (f[k][l] - rk[k][l]) - mu[l] * frm[k][l];
            }
        }
        let s = &model.scale[b * L..(b + 1) * L];
        for i in 0..n {
            let g = mat_vec(&cm, &rest(i));
            for k in 0..3 {
                let o = &mut out[(i * 3 + k) * L..(i * 3 + k + 1) * L];
                for l in 0..L {
                    let x = o[l] + s[l] * g[k][l];
                    o[l] = if aff[l] { x } else { o[l] };
                }
            }
        }
    }
    if any_vol {
        // tr(Rᵀ F) − 3 = tr(Rᵀ D Arest⁻¹) + tr(R) − 3, and
        // tr(R) − 3 = −4 |q_xyz|² without the cancellation.
        let mut ev = [0f32; L];
        for l in 0..L {
            ev[l] = -4.0 * (qk[1][l] * qk[1][l] + qk[2][l] * qk[2][l] + qk[3][l] * qk[3][l]);
        }
        for row in 0..3 {
            for col in 0..3 {
                for l in 0..L {
                    let dm = sum3(
                        d[row * 3][l] * m[col][l],
                        d[row * 3 + 1][l] * m[3 + col][l],
                        d[row * 3 + 2][l] * m[6 + col][l],
                    );
                    ev[l] += rk[row * 3 + col][l] * dm;
                }
            }
        }
        let mut coef = [0f32; L];
        for l in 0..L {
            coef[l] = -inp.kappa[l] * ev[l];
        }
        for i in 0..n {
            let gi: [V; 3] = load(&model.rest_g, (s0 + i) * 3);
            let g = mat_vec(&rk, &gi);
            for c in 0..3 {
                let o = &mut out[(i * 3 + c) * L..(i * 3 + c + 1) * L];
                for l in 0..L {
                    let x = o[l] + coef[l] * g[c][l];
                    o[l] = if vol[l] { x } else { o[l] };
                }
            }
        }
    }
}

/// `m v` per lane.
#[inline(always)]
fn mat_vec(m: &[V; 9], v: &[V; 3]) -> [V; 3] {
    let mut o = [[0f32; L]; 3];
    for r in 0..3 {
        for l in 0..L {
            o[r][l] = m[r * 3][l] * v[0][l] + m[r * 3 + 1][l] * v[1][l] + m[r * 3 + 2][l] * v[2][l];
        }
    }
    o
}

/// `x y` per lane.
#[inline(always)]
fn mat_mul(x: &[V; 9], y: &[V; 9]) -> [V; 9] {
    let mut o = [[0f32; L]; 9];
    for k in 0..9 {
        let (r, c) = (k / 3, k % 3);
        for l in 0..L {
            o[k][l] = sum3(
                x[r * 3][l] * y[c][l],
                x[r * 3 + 1][l] * y[3 + c][l],
                x[r * 3 + 2][l] * y[6 + c][l],
            );
        }
    }
    o
}

/// The rotation matrix of the unit quaternion `(w, x, y, z)` per lane:
/// the kernels' own (`kernels::quat_to_matrix`), the same arithmetic.
#[inline(always)]
fn quat_matrix(q: &[V; 4]) -> [V; 9] {
    super::kernels::quat_to_matrix(q.as_flattened())
}

/// `K` components of [`LANES`] from `src`, component `c` at
/// `src[(at + c) · LANES..]`.
#[inline(always)]
fn load<const K: usize>(src: &[f32], at: usize) -> [V; K] {
    let mut o = [[0f32; L]; K];
    for c in 0..K {
        o[c].copy_from_slice(&src[(at + c) * L..(at + c + 1) * L]);
    }
    o
}

/// The rotational part of `a` by phase (a)'s fixed point (turn by
/// `Σ_k R_k × a_k / |Σ_k R_k · a_k|`, applied as the unit quaternion
/// `(1, ω/2)` normalised), `iters` turns from the warm start `q`, which
/// receives the result; per lane.
#[inline(always)]
fn polar(a: &[V; 9], q: &mut [V; 4], iters: u32) -> [V; 9] {
    let mut r = quat_matrix(q);
    for _ in 0..iters {
        let (mut w, mut dot) = ([[0f32; L]; 3], [0f32; L]);
        for k in 0..3 {
            for l in 0..L {
                let p = [r[k][l], r[3 + k][l], r[6 + k][l]];
                let s = [a[k][l], a[3 + k][l], a[6 + k][l]];
                w[0][l] += p[1] * s[2] - p[2] * s[1];
                w[1][l] += p[2] * s[0] - p[0] * s[2];
                w[2][l] += p[0] * s[1] - p[1] * s[0];
                dot[l] += p[0] * s[0] + p[1] * s[1] + p[2] * s[2];
            }
        }
        for l in 0..L {
            let f = 0.5 / (dot[l].abs() + 1e-30);
            let (hx, hy, hz) = (w[0][l] * f, w[1][l] * f, w[2][l] * f);
            let (qw, x, y, z) = (q[0][l], q[1][l], q[2][l], q[3][l]);
            let n = [
                qw - hx * x - hy * y - hz * z,
                x + hx * qw + (hy * z - hz * y),
                y + hy * qw + (hz * x - hx * z),
                z + hz * qw + (hx * y - hy * x),
            ];
            let inv = 1.0 / (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + n[3] * n[3]).sqrt();
            for c in 0..4 {
                q[c][l] = n[c] * inv;
            }
        }
        r = quat_matrix(q);
    }
    r
}
