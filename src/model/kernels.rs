//! The inner loops of the step. Each loop over lanes is written on
//! fixed-size arrays so that the compiler turns it into SIMD; on x86-64
//! the same code is compiled a second time with AVX2 and FMA and chosen at
//! run time when the processor has them.

// Index loops over several parallel arrays (lanes, components) read
// clearer than zipped iterators in these numeric loops.
#![allow(clippy::needless_range_loop)]

use super::build::rest_offset;
use super::tool::{Feedback, Tool, closest_on_segment};
use super::{LANES, Model, State, Workspace};

const L: usize = LANES;
type Lanes = [f32; L];

#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// A version of the kernels: the results of a step differ between them in
/// the last bits (fused multiply-adds round once), so a state hash is per
/// kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Plain Rust, no fused multiply-add: runs everywhere.
    Portable,
    /// AVX2 and FMA (x86-64).
    Avx2Fma,
    /// AVX2 and FMA, phase (a) with AVX-512F and VL's 32 registers.
    Avx512Vl,
}

impl Kernel {
    /// Every version, portable first.
    pub const ALL: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2Fma, Kernel::Avx512Vl];

    /// Its name: `portable`, `avx2-fma`, `avx512vl`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2Fma => "avx2-fma",
            Kernel::Avx512Vl => "avx512vl",
        }
    }

    /// True when this processor can run it (checked once).
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            Kernel::Avx2Fma => have_avx2_fma(),
            Kernel::Avx512Vl => have_avx2_fma() && have_avx512vl(),
        }
    }
}

/// 0: the best available; otherwise 1 + the forced kernel's index.
static FORCED: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// The version every step of this process runs: the best this processor
/// has, unless [`force_kernel`] chose another.
pub fn kernel() -> Kernel {
    match FORCED.load(std::sync::atomic::Ordering::Relaxed) {
        0 => {
            if Kernel::Avx512Vl.available() {
                Kernel::Avx512Vl
            } else if Kernel::Avx2Fma.available() {
                Kernel::Avx2Fma
            } else {
                Kernel::Portable
            }
        }
        i => Kernel::ALL[i as usize - 1],
    }
}

/// Makes every step of this process run `k` (`None`: the best available
/// again), for tests that compare kernels or hold one to its golden state
/// hash. Returns false, changing nothing, when the processor cannot run it.
pub fn force_kernel(k: Option<Kernel>) -> bool {
    let v = match k {
        None => 0,
        Some(k) if k.available() => 1 + Kernel::ALL.iter().position(|&x| x == k).unwrap() as u8,
        Some(_) => return false,
    };
    FORCED.store(v, std::sync::atomic::Ordering::Relaxed);
    true
}

/// True when AVX-512F and VL can run here too (checked once).
fn have_avx512vl() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static HAVE: OnceLock<bool> = OnceLock::new();
        *HAVE.get_or_init(|| {
            std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// True when the AVX2 + FMA versions can run here (checked once).
fn have_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static HAVE: OnceLock<bool> = OnceLock::new();
        *HAVE.get_or_init(|| {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Phase (a): every element's rotation (warm-started) and its forces on
/// its vertices, into `ws.out`. Returns the number of element lanes done.
pub fn elastic(model: &Model, state: &mut State, ws: &mut Workspace) -> usize {
    check_state(model, state);
    check_workspace(model, ws);
    elastic_batches(model, state, ws, 0..model.batches.len())
}

/// Phase (a) on the layout's batches only (`made` false) or on the
/// batches made by topology change only (`made` true), for measuring
/// what each costs; a step runs both. Returns the element lanes done.
pub fn elastic_of(model: &Model, state: &mut State, ws: &mut Workspace, made: bool) -> usize {
    check_state(model, state);
    check_workspace(model, ws);
    let s = model.static_batches;
    let range = if made { s..model.batches.len() } else { 0..s };
    elastic_batches(model, state, ws, range)
}

/// Panics unless `state` has the sizes `State::new(model)` gives: the
/// unsafe kernels rely on them, and `State`'s vectors are public.
pub(crate) fn check_state(model: &Model, state: &State) {
    let n = model.nv_cap + 1;
    assert!(
        state.u.iter().chain(&state.v).all(|a| a.len() == n)
            && state.q.len() == model.batch_cap * 4 * L
            && state.tile_u.len() == model.tiles.len(),
        "the state was not made for this model (State::new)"
    );
}

/// Panics unless `ws` has the sizes `Workspace::new(model)` gives.
pub(crate) fn check_workspace(model: &Model, ws: &Workspace) {
    assert!(
        ws.out.len() == model.slot_cap * 3 * L && ws.force.iter().all(|f| f.len() == model.nv_cap),
        "the workspace was not made for this model (Workspace::new)"
    );
}

/// Phase (a) on batches `range` only.
pub(crate) fn elastic_batches(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    range: std::ops::Range<usize>,
) -> usize {
    let (qs, os) = batch_spans(model, range.clone());
    elastic_into(model, &state.u, &mut state.q[qs], &mut ws.out[os], range)
}

/// Where in `State::q` and in `Workspace::out` the batches `range` write:
/// their rotations, and their slots from the first batch's first slot to
/// the last batch's last (batches hold consecutive slots in batch order).
pub(crate) fn batch_spans(
    model: &Model,
    range: std::ops::Range<usize>,
) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    if range.is_empty() {
        return (0..0, 0..0);
    }
    let first = model.batches[range.start].slot0 as usize;
    let last = model.batches[range.end - 1];
    (
        range.start * 4 * L..range.end * 4 * L,
        first * 3 * L..(last.slot0 + last.n) as usize * 3 * L,
    )
}

/// Phase (a) on batches `range`, writing `q` and `out`, the pieces of
/// `State::q` and `Workspace::out` that [`batch_spans`] gives for it.
///
/// # Panics
///
/// When a batch's rotation or slots are not inside `q` or `out`.
pub(crate) fn elastic_into(
    model: &Model,
    u: &[Vec<f32>; 3],
    q: &mut [f32],
    out: &mut [f32],
    range: std::ops::Range<usize>,
) -> usize {
    if range.is_empty() {
        return 0;
    }
    let at = Pieces {
        batch0: range.start,
        slot0: model.batches[range.start].slot0 as usize,
    };
    #[cfg(target_arch = "x86_64")]
    match kernel() {
        // SAFETY: `kernel()` names a version only where the processor has
        // its features (`Kernel::available`).
        Kernel::Avx512Vl => return unsafe { elastic_avx512vl(model, u, q, out, at, range) },
        // SAFETY: as above, AVX2 and FMA.
        Kernel::Avx2Fma => return unsafe { elastic_avx2(model, u, q, out, at, range) },
        Kernel::Portable => {}
    }
    elastic_body::<false>(model, u, q, out, at, range)
}

/// The first batch and slot of the pieces of `q` and `out` a phase (a)
/// kernel writes.
#[derive(Clone, Copy)]
struct Pieces {
    batch0: usize,
    slot0: usize,
}

impl Pieces {
    /// Offsets of batch `b`'s rotation in `q` and of its first slot in
    /// `out`, after checking that all its `n` slots are inside them.
    #[inline(always)]
    fn of(self, b: usize, s0: usize, n: usize, q: &[f32], out: &[f32]) -> (usize, usize) {
        assert!(
            b >= self.batch0
                && (b - self.batch0 + 1) * 4 * L <= q.len()
                && s0 >= self.slot0
                && (s0 - self.slot0 + n) * 3 * L <= out.len(),
            "a batch outside the pieces its phase was given"
        );
        ((b - self.batch0) * 4 * L, (s0 - self.slot0) * 3 * L)
    }
}

/// Vertices per element whose gathered displacements are kept for the
/// force pass; larger elements gather twice.
#[cfg(target_arch = "x86_64")]
const CACHED: usize = 48;

/// Batches whose rotations phase (a) turns side by side.
#[cfg(target_arch = "x86_64")]
const GROUP: usize = 4;

/// Defines phase (a) in AVX2 + FMA intrinsics — the same arithmetic as
/// [`elastic_body`], eight elements per register — for a set of target
/// features: AVX2 + FMA, and again with AVX-512VL, whose 32 registers
/// keep the moment matrix and the rotation out of memory.
macro_rules! elastic_x86 {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name(
            model: &Model,
            u: &[Vec<f32>; 3],
            q_all: &mut [f32],
            out_all: &mut [f32],
            at: Pieces,
            range: std::ops::Range<usize>,
        ) -> usize {
            use std::arch::x86_64::*;

            let iters = model.params.rotation_iterations;
            let (ux, uy, uz) = (u[0].as_ptr(), u[1].as_ptr(), u[2].as_ptr());
            let zero = _mm256_setzero_ps();
            let h = _mm256_set1_ps(model.voxel_size as f32);
            // One per batch of a pair. Written for vertex `i` of a batch
            // before it is read for that batch (both passes run `i` below
            // `n` and `CACHED`), so left unset: zeroing them was a memset
            // on every call.
            let mut caches = std::mem::MaybeUninit::<[[[__m256; 6]; CACHED]; GROUP]>::uninit();
            let caches = caches.as_mut_ptr() as *mut [__m256; 6];
            // Batch `b`'s vertex count, and the offsets of its rotation in
            // `q_all` and of its first slot in `out_all` (checked).
            let place = |b: usize, q_all: &[f32], out_all: &[f32]| {
                let batch = model.batches[b];
                let n = batch.n as usize;
                let (qo, oo) = at.of(b, batch.slot0 as usize, n, q_all, out_all);
                (n, qo, oo)
            };
            // SAFETY (of the closures' unsafe blocks below): `Pieces::of`
            // (in `place`) checked that batch `b`'s rotation (`4 · LANES`
            // from `qo`) and slots (`n · 3 · LANES` from `oo`) are inside
            // `q_all` and `out_all`. `Model::new` sizes `idx` and `offset`
            // to `slots · LANES` and `slots · 3 · LANES`, `arest` to
            // `batches · 6 · LANES`, `centre` to `batches · 3 · LANES` and
            // `scale` to `batches · LANES`; batch `b` (below the batch
            // count) owns slots `slot0..slot0 + n`. Every index in `idx` is
            // below the length of the displacement arrays (vertices plus
            // the dummy), and below 2^31 so the signed gather offsets are
            // right. `cache` (one of `caches`) has `CACHED` entries, each
            // written for vertex `i < CACHED` in `moments` before `forces`
            // reads it for the same batch.
            let gather = |idx: *const __m256i, i: usize| unsafe {
                let id = _mm256_loadu_si256(idx.add(i));
                [
                    _mm256_i32gather_ps::<4>(ux, id),
                    _mm256_i32gather_ps::<4>(uy, id),
                    _mm256_i32gather_ps::<4>(uz, id),
                ]
            };
            // R0 = (offset − centre) · h, as `build::rest_offset`.
            let rest = |offset: *const u16, centre: &[__m256; 3], i: usize, c: usize| unsafe {
                let o = _mm_loadu_si128(offset.add((i * 3 + c) * L) as *const __m128i);
                let o = _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(o));
                _mm256_mul_ps(_mm256_sub_ps(o, centre[c]), h)
            };
            let inputs = |b: usize| unsafe {
                let s0 = model.batches[b].slot0 as usize;
                let idx = model.idx.as_ptr().add(s0 * L) as *const __m256i;
                let offset = model.offset.as_ptr().add(s0 * 3 * L);
                let centre = model.centre.as_ptr().add(b * 3 * L);
                let centre = [0, 1, 2].map(|c| _mm256_loadu_ps(centre.add(c * L)));
                (idx, offset, centre)
            };
            // Σ u and A = Arest + Σ u R0ᵀ of batch `b` (`n` vertices).
            let moments = |b: usize, n: usize, cache: *mut [__m256; 6]| unsafe {
                let (idx, offset, centre) = inputs(b);
                let (mut sx, mut sy, mut sz) = (zero, zero, zero);
                let mut a = [zero; 9];
                for i in 0..n {
                    let g = gather(idx, i);
                    let (rx, ry, rz) = (
                        rest(offset, &centre, i, 0),
                        rest(offset, &centre, i, 1),
                        rest(offset, &centre, i, 2),
                    );
                    if i < CACHED {
                        cache.add(i).write([g[0], g[1], g[2], rx, ry, rz]);
                    }
                    sx = _mm256_add_ps(sx, g[0]);
                    sy = _mm256_add_ps(sy, g[1]);
                    sz = _mm256_add_ps(sz, g[2]);
                    for row in 0..3 {
                        a[row * 3] = _mm256_fmadd_ps(g[row], rx, a[row * 3]);
                        a[row * 3 + 1] = _mm256_fmadd_ps(g[row], ry, a[row * 3 + 1]);
                        a[row * 3 + 2] = _mm256_fmadd_ps(g[row], rz, a[row * 3 + 2]);
                    }
                }
                let ar = model.arest.as_ptr().add(b * 6 * L);
                let arest = |k: usize| _mm256_loadu_ps(ar.add(k * L));
                a[0] = _mm256_add_ps(a[0], arest(0));
                a[4] = _mm256_add_ps(a[4], arest(1));
                a[8] = _mm256_add_ps(a[8], arest(2));
                a[1] = _mm256_add_ps(a[1], arest(3));
                a[3] = _mm256_add_ps(a[3], arest(3));
                a[2] = _mm256_add_ps(a[2], arest(4));
                a[6] = _mm256_add_ps(a[6], arest(4));
                a[5] = _mm256_add_ps(a[5], arest(5));
                a[7] = _mm256_add_ps(a[7], arest(5));
                ([sx, sy, sz], a)
            };

            let one = _mm256_set1_ps(1.0);
            let two = _mm256_set1_ps(2.0);
            let matrix = |[w, x, y, z]: [__m256; 4]| {
                let (xx, yy, zz) = (
                    _mm256_mul_ps(x, x),
                    _mm256_mul_ps(y, y),
                    _mm256_mul_ps(z, z),
                );
                let (xy, xz, yz) = (
                    _mm256_mul_ps(x, y),
                    _mm256_mul_ps(x, z),
                    _mm256_mul_ps(y, z),
                );
                let (wx, wy, wz) = (
                    _mm256_mul_ps(w, x),
                    _mm256_mul_ps(w, y),
                    _mm256_mul_ps(w, z),
                );
                let m2 = |p: __m256, q: __m256| _mm256_mul_ps(two, _mm256_sub_ps(p, q));
                let p2 = |p: __m256, q: __m256| _mm256_mul_ps(two, _mm256_add_ps(p, q));
                [
                    _mm256_fnmadd_ps(two, _mm256_add_ps(yy, zz), one),
                    m2(xy, wz),
                    p2(xz, wy),
                    p2(xy, wz),
                    _mm256_fnmadd_ps(two, _mm256_add_ps(xx, zz), one),
                    m2(yz, wx),
                    m2(xz, wy),
                    p2(yz, wx),
                    _mm256_fnmadd_ps(two, _mm256_add_ps(xx, yy), one),
                ]
            };
            let sign = _mm256_set1_ps(-0.0);
            let half = _mm256_set1_ps(0.5);
            let tiny = _mm256_set1_ps(1e-30);
            // One turn of the rotation (see `rotation`) of one batch.
            let turn = |a: &[__m256; 9], [qw, qx, qy, qz]: [__m256; 4]| {
                let r = matrix([qw, qx, qy, qz]);
                let (mut wx, mut wy, mut wz, mut dot) = (zero, zero, zero, zero);
                for k in 0..3 {
                    let (p0, p1, p2) = (r[k], r[3 + k], r[6 + k]);
                    let (s0, s1, s2) = (a[k], a[3 + k], a[6 + k]);
                    wx = _mm256_add_ps(wx, _mm256_fmsub_ps(p1, s2, _mm256_mul_ps(p2, s1)));
                    wy = _mm256_add_ps(wy, _mm256_fmsub_ps(p2, s0, _mm256_mul_ps(p0, s2)));
                    wz = _mm256_add_ps(wz, _mm256_fmsub_ps(p0, s1, _mm256_mul_ps(p1, s0)));
                    dot = _mm256_fmadd_ps(
                        p0,
                        s0,
                        _mm256_fmadd_ps(p1, s1, _mm256_fmadd_ps(p2, s2, dot)),
                    );
                }
                let f = _mm256_div_ps(half, _mm256_add_ps(_mm256_andnot_ps(sign, dot), tiny));
                let (hx, hy, hz) = (
                    _mm256_mul_ps(wx, f),
                    _mm256_mul_ps(wy, f),
                    _mm256_mul_ps(wz, f),
                );
                let nw = _mm256_sub_ps(
                    qw,
                    _mm256_fmadd_ps(hx, qx, _mm256_fmadd_ps(hy, qy, _mm256_mul_ps(hz, qz))),
                );
                let nx = _mm256_fmadd_ps(
                    hx,
                    qw,
                    _mm256_add_ps(qx, _mm256_fmsub_ps(hy, qz, _mm256_mul_ps(hz, qy))),
                );
                let ny = _mm256_fmadd_ps(
                    hy,
                    qw,
                    _mm256_add_ps(qy, _mm256_fmsub_ps(hz, qx, _mm256_mul_ps(hx, qz))),
                );
                let nz = _mm256_fmadd_ps(
                    hz,
                    qw,
                    _mm256_add_ps(qz, _mm256_fmsub_ps(hx, qy, _mm256_mul_ps(hy, qx))),
                );
                let norm2 = _mm256_fmadd_ps(
                    nw,
                    nw,
                    _mm256_fmadd_ps(nx, nx, _mm256_fmadd_ps(ny, ny, _mm256_mul_ps(nz, nz))),
                );
                let inv = _mm256_div_ps(one, _mm256_sqrt_ps(norm2));
                [
                    _mm256_mul_ps(nw, inv),
                    _mm256_mul_ps(nx, inv),
                    _mm256_mul_ps(ny, inv),
                    _mm256_mul_ps(nz, inv),
                ]
            };
            let load_q =
                |q: *const f32| unsafe { [0, 1, 2, 3].map(|c| _mm256_loadu_ps(q.add(c * L))) };
            let store_q = |q: *mut f32, v: [__m256; 4]| unsafe {
                for c in 0..4 {
                    _mm256_storeu_ps(q.add(c * L), v[c]);
                }
            };

            // Forces of batch `b` into `out`, with the rounded mean taken
            // out again.
            let forces = |b: usize,
                          n: usize,
                          sum: [__m256; 3],
                          r: [__m256; 9],
                          cache: *mut [__m256; 6],
                          out: *mut f32| unsafe {
                let (idx, offset, centre) = inputs(b);
                let scale = _mm256_loadu_ps(model.scale.as_ptr().add(b * L));
                let inv_n = _mm256_set1_ps(1.0 / n as f32);
                let mean = sum.map(|s| _mm256_mul_ps(s, inv_n));
                let mut net = [zero; 3];
                for i in 0..n {
                    let [gx, gy, gz, rx, ry, rz] = if i < CACHED {
                        // Written by `moments` for this batch.
                        cache.add(i).read()
                    } else {
                        let g = gather(idx, i);
                        [
                            g[0],
                            g[1],
                            g[2],
                            rest(offset, &centre, i, 0),
                            rest(offset, &centre, i, 1),
                            rest(offset, &centre, i, 2),
                        ]
                    };
                    let (g, rr) = ([gx, gy, gz], [rx, ry, rz]);
                    for row in 0..3 {
                        let mut d = _mm256_sub_ps(_mm256_sub_ps(mean[row], g[row]), rr[row]);
                        d = _mm256_fmadd_ps(r[row * 3], rx, d);
                        d = _mm256_fmadd_ps(r[row * 3 + 1], ry, d);
                        d = _mm256_fmadd_ps(r[row * 3 + 2], rz, d);
                        _mm256_storeu_ps(out.add((i * 3 + row) * L), d);
                        net[row] = _mm256_add_ps(net[row], d);
                    }
                }
                let net = net.map(|x| _mm256_mul_ps(x, inv_n));
                for i in 0..n {
                    for (row, m) in net.iter().enumerate() {
                        let o = out.add((i * 3 + row) * L);
                        _mm256_storeu_ps(
                            o,
                            _mm256_mul_ps(scale, _mm256_sub_ps(_mm256_loadu_ps(o), *m)),
                        );
                    }
                }
            };

            // Batches two at a time: each one's arithmetic as alone, but the
            // two rotations — a chain of dependent divisions and square roots
            // that one batch alone waits on — turn side by side.
            let count = range.len();
            let mut b = range.start;
            while b < range.end {
                let m = GROUP.min(range.end - b);
                let bs: [usize; GROUP] = std::array::from_fn(|k| b + k.min(m - 1));
                let mut n = [0; GROUP];
                let mut q = [std::ptr::null_mut(); GROUP];
                let mut out = [std::ptr::null_mut(); GROUP];
                let mut sum = [[zero; 3]; GROUP];
                let mut a = [[zero; 9]; GROUP];
                let mut p = [[zero; 4]; GROUP];
                for k in 0..m {
                    let (nk, qo, oo) = place(bs[k], q_all, out_all);
                    // SAFETY: as above; the two caches are `CACHED` apart.
                    (n[k], q[k], out[k]) =
                        unsafe { (nk, q_all.as_mut_ptr().add(qo), out_all.as_mut_ptr().add(oo)) };
                    (sum[k], a[k]) = moments(bs[k], nk, unsafe { caches.add(k * CACHED) });
                    p[k] = load_q(q[k]);
                }
                for _ in 0..iters {
                    // Both turns, one batch's or not (a lone batch's
                    // second is on zeros and dropped).
                    for k in 0..GROUP {
                        p[k] = turn(&a[k], p[k]);
                    }
                }
                for k in 0..m {
                    store_q(q[k], p[k]);
                    forces(
                        bs[k],
                        n[k],
                        sum[k],
                        matrix(p[k]),
                        unsafe { caches.add(k * CACHED) },
                        out[k],
                    );
                }
                b += m;
            }
            count * L
        }
    };
}

elastic_x86!(elastic_avx2, "avx2,fma");
elastic_x86!(elastic_avx512vl, "avx2,fma,avx512f,avx512vl");

#[inline(always)]
fn elastic_body<const FMA: bool>(
    model: &Model,
    u: &[Vec<f32>; 3],
    q_all: &mut [f32],
    out_all: &mut [f32],
    at: Pieces,
    range: std::ops::Range<usize>,
) -> usize {
    let iters = model.params.rotation_iterations;
    let [ux, uy, uz] = u;
    let h = model.voxel_size as f32;
    let count = range.len();
    for b in range {
        let batch = model.batches[b];
        let n = batch.n as usize;
        let s0 = batch.slot0 as usize;
        let idx = &model.idx[s0 * L..(s0 + n) * L];
        let offset = &model.offset[s0 * 3 * L..(s0 + n) * 3 * L];
        let centre = &model.centre[b * 3 * L..(b + 1) * 3 * L];
        let rest = |i: usize| -> [f32; 3 * L] {
            let mut r = [0f32; 3 * L];
            for c in 0..3 {
                for l in 0..L {
                    let k = c * L + l;
                    r[k] = rest_offset(offset[i * 3 * L + k], centre[k], h);
                }
            }
            r
        };
        let (qo, oo) = at.of(b, s0, n, q_all, out_all);
        let out = &mut out_all[oo..oo + n * 3 * L];
        let q = &mut q_all[qo..qo + 4 * L];
        let arest = &model.arest[b * 6 * L..(b + 1) * 6 * L];
        let scale = &model.scale[b * L..(b + 1) * L];

        // Σ u and A = Arest + Σ u R0ᵀ (Σ R0 = 0, so the centre drops out).
        let mut sum = [[0f32; L]; 3];
        let mut a = [[0f32; L]; 9];
        for i in 0..n {
            let g = gather(&idx[i * L..(i + 1) * L], ux, uy, uz);
            let r = &rest(i);
            for c in 0..3 {
                for l in 0..L {
                    sum[c][l] += g[c][l];
                }
            }
            for row in 0..3 {
                for col in 0..3 {
                    for l in 0..L {
                        a[row * 3 + col][l] =
                            madd::<FMA>(g[row][l], r[col * L + l], a[row * 3 + col][l]);
                    }
                }
            }
        }
        for l in 0..L {
            let (xx, yy, zz) = (arest[l], arest[L + l], arest[2 * L + l]);
            let (xy, xz, yz) = (arest[3 * L + l], arest[4 * L + l], arest[5 * L + l]);
            a[0][l] += xx;
            a[4][l] += yy;
            a[8][l] += zz;
            a[1][l] += xy;
            a[3][l] += xy;
            a[2][l] += xz;
            a[6][l] += xz;
            a[5][l] += yz;
            a[7][l] += yz;
        }
        let rot = rotation::<FMA>(&a, q, iters);

        // Forces: s (g − x) = s ((R − I) R0 + ū − u). In exact arithmetic
        // they sum to zero; rounding ū does not, by an amount that grows
        // with |u| — so the mean is taken out again, leaving round-off of
        // the (small) differences only.
        let inv_n = 1.0 / n as f32;
        let mean = sum.map(|s| s.map(|x| x * inv_n));
        let mut net = [[0f32; L]; 3];
        for i in 0..n {
            let g = gather(&idx[i * L..(i + 1) * L], ux, uy, uz);
            let r = &rest(i);
            let o = &mut out[i * 3 * L..(i + 1) * 3 * L];
            for row in 0..3 {
                for l in 0..L {
                    let mut d = mean[row][l] - g[row][l] - r[row * L + l];
                    d = madd::<FMA>(rot[row * 3][l], r[l], d);
                    d = madd::<FMA>(rot[row * 3 + 1][l], r[L + l], d);
                    d = madd::<FMA>(rot[row * 3 + 2][l], r[2 * L + l], d);
                    o[row * L + l] = d;
                    net[row][l] += d;
                }
            }
        }
        let net = net.map(|s| s.map(|x| x * inv_n));
        for i in 0..n {
            let o = &mut out[i * 3 * L..(i + 1) * 3 * L];
            for row in 0..3 {
                for l in 0..L {
                    o[row * L + l] = scale[l] * (o[row * L + l] - net[row][l]);
                }
            }
        }
    }
    count * L
}

#[inline(always)]
fn gather(idx: &[u32], ux: &[f32], uy: &[f32], uz: &[f32]) -> [Lanes; 3] {
    let mut g = [[0f32; L]; 3];
    for l in 0..L {
        let k = idx[l] as usize;
        debug_assert!(k < ux.len() && k < uy.len() && k < uz.len());
        // SAFETY: every index in `Model::idx` is below the vertex count
        // plus one (the dummy), the length of each displacement array;
        // `Model::new` writes only such indices.
        unsafe {
            g[0][l] = *ux.get_unchecked(k);
            g[1][l] = *uy.get_unchecked(k);
            g[2][l] = *uz.get_unchecked(k);
        }
    }
    g
}

/// The rotational part of `a` (row-major 3×3 per lane), by the iteration
/// that turns `R` by `Σ_k R_k × a_k / |Σ_k R_k · a_k|` (columns `k`):
/// its fixed point makes `Rᵀ a` symmetric, which is eq. 1's vanishing
/// moment. Each turn is applied as the unit quaternion `(1, ω/2)`
/// normalised — an under-relaxed step for large ω, so it never
/// overshoots, and it stays a rotation (no reflection) when the element
/// is inverted or flat. `q` (w x y z per lane) is the warm start and
/// receives the result; the returned matrix is its rotation.
#[inline(always)]
fn rotation<const FMA: bool>(a: &[Lanes; 9], q: &mut [f32], iters: u32) -> [Lanes; 9] {
    let mut r = quat_to_matrix(q);
    for _ in 0..iters {
        for l in 0..L {
            let col = |m: &[Lanes; 9], k: usize| [m[k][l], m[3 + k][l], m[6 + k][l]];
            let (mut wx, mut wy, mut wz, mut dot) = (0f32, 0f32, 0f32, 0f32);
            for k in 0..3 {
                let (p, s) = (col(&r, k), col(a, k));
                wx += p[1] * s[2] - p[2] * s[1];
                wy += p[2] * s[0] - p[0] * s[2];
                wz += p[0] * s[1] - p[1] * s[0];
                dot = madd::<FMA>(
                    p[0],
                    s[0],
                    madd::<FMA>(p[1], s[1], madd::<FMA>(p[2], s[2], dot)),
                );
            }
            let f = 0.5 / (dot.abs() + 1e-30);
            let (hx, hy, hz) = (wx * f, wy * f, wz * f);
            let (w, x, y, z) = (q[l], q[L + l], q[2 * L + l], q[3 * L + l]);
            let nw = w - hx * x - hy * y - hz * z;
            let nx = x + hx * w + (hy * z - hz * y);
            let ny = y + hy * w + (hz * x - hx * z);
            let nz = z + hz * w + (hx * y - hy * x);
            let inv = 1.0 / (nw * nw + nx * nx + ny * ny + nz * nz).sqrt();
            q[l] = nw * inv;
            q[L + l] = nx * inv;
            q[2 * L + l] = ny * inv;
            q[3 * L + l] = nz * inv;
        }
        r = quat_to_matrix(q);
    }
    r
}

#[inline(always)]
pub(crate) fn quat_to_matrix(q: &[f32]) -> [Lanes; 9] {
    let mut r = [[0f32; L]; 9];
    for l in 0..L {
        let (w, x, y, z) = (q[l], q[L + l], q[2 * L + l], q[3 * L + l]);
        r[0][l] = 1.0 - 2.0 * (y * y + z * z);
        r[1][l] = 2.0 * (x * y - w * z);
        r[2][l] = 2.0 * (x * z + w * y);
        r[3][l] = 2.0 * (x * y + w * z);
        r[4][l] = 1.0 - 2.0 * (x * x + z * z);
        r[5][l] = 2.0 * (y * z - w * x);
        r[6][l] = 2.0 * (x * z - w * y);
        r[7][l] = 2.0 * (y * z + w * x);
        r[8][l] = 1.0 - 2.0 * (x * x + y * y);
    }
    r
}

/// Phase (c): each vertex's elastic force, the sum of its elements'.
/// Returns the number of element-vertex terms summed.
pub fn summation(model: &Model, ws: &mut Workspace) -> usize {
    check_workspace(model, ws);
    summation_vertices(model, ws, 0..model.nv)
}

/// The summed force of vertex `v`.
#[inline(always)]
pub(crate) fn sum_vertex(model: &Model, out: &[f32], v: usize) -> ([f32; 3], usize) {
    let (a, b) = (model.inc_start[v] as usize, model.inc_end[v] as usize);
    let list = &model.inc[a..b];
    (sum_list(out, list), list.len())
}

/// The sum of the forces at the incidences `list`, in its order, each
/// component from 0: `((0 + f₀) + f₁) + …`.
#[inline(always)]
fn sum_list(out: &[f32], list: &[u32]) -> [f32; 3] {
    debug_assert!(list.iter().all(|&o| o as usize + 2 * L < out.len()));
    let (mut x, mut y, mut z) = (0f32, 0f32, 0f32);
    let at = |o: u32, c: usize| {
        // SAFETY: every incidence is written (by `Model::new` and the
        // edits) as the offset of a slot's x component,
        // `slot · 3 · LANES + lane`, with the slot below `slot_cap`, and
        // the buffer is `slot_cap · 3 · LANES` long (checked by
        // `check_workspace`), so `o + 2·LANES` is inside it.
        unsafe { *out.get_unchecked(o as usize + c * L) }
    };
    for &o in list {
        x += at(o, 0);
        y += at(o, 1);
        z += at(o, 2);
    }
    [x, y, z]
}

/// Phase (c) for the deferred vertices (those made or joined by topology
/// change), after the batches made by it.
pub(crate) fn summation_deferred(model: &Model, ws: &mut Workspace) -> usize {
    sum_into(model, ws, model.deferred.iter().map(|&v| v as usize))
}

/// The summed force of vertex `v` when every incidence is in the slots
/// `span` covers (`out` is that piece of `Workspace::out`), summed as
/// [`sum_vertex`] sums it (the same bits); `None` when one is not.
#[inline(always)]
pub(crate) fn sum_vertex_within(
    model: &Model,
    out: &[f32],
    span: std::ops::Range<usize>,
    v: usize,
) -> Option<([f32; 3], usize)> {
    let (a, b) = (model.inc_start[v] as usize, model.inc_end[v] as usize);
    let (mut x, mut y, mut z) = (0f32, 0f32, 0f32);
    for &o in &model.inc[a..b] {
        // An incidence is a slot's x component, `o`; its y and z are at
        // `o + LANES` and `o + 2·LANES`, inside the same slot.
        let o = o as usize;
        if o < span.start || o + 2 * L >= span.end {
            return None;
        }
        let o = o - span.start;
        // SAFETY: `o + 2·LANES` is inside `span`, checked above, and
        // `out` is `span`'s piece of `Workspace::out`.
        unsafe {
            x += *out.get_unchecked(o);
            y += *out.get_unchecked(o + L);
            z += *out.get_unchecked(o + 2 * L);
        }
    }
    Some(([x, y, z], b - a))
}

/// Phase (c) for the vertices `vs`.
#[inline(always)]
fn sum_into(model: &Model, ws: &mut Workspace, vs: impl Iterator<Item = usize>) -> usize {
    let out = &ws.out;
    let [fx, fy, fz] = &mut ws.force;
    let mut terms = 0;
    for v in vs {
        let (f, n) = sum_vertex(model, out, v);
        fx[v] = f[0];
        fy[v] = f[1];
        fz[v] = f[2];
        terms += n;
    }
    terms
}

/// Phase (c) for vertices `range` only.
pub(crate) fn summation_vertices(
    model: &Model,
    ws: &mut Workspace,
    range: std::ops::Range<usize>,
) -> usize {
    let [fx, fy, fz] = &mut ws.force;
    let (fx, fy, fz) = (
        &mut fx[range.clone()],
        &mut fy[range.clone()],
        &mut fz[range.clone()],
    );
    summation_into(model, &ws.out, [fx, fy, fz], range)
}

/// Phase (c) for vertices `range`, into `force`, the pieces of
/// `Workspace::force` that begin at `range.start`.
pub(crate) fn summation_into(
    model: &Model,
    out: &[f32],
    [fx, fy, fz]: [&mut [f32]; 3],
    range: std::ops::Range<usize>,
) -> usize {
    let n = range.len();
    let (starts, ends) = (&model.inc_start[range.clone()], &model.inc_end[range]);
    let (fx, fy, fz) = (&mut fx[..n], &mut fy[..n], &mut fz[..n]);
    let inc = &model.inc[..];
    let mut terms = 0;
    for i in 0..n {
        let list = &inc[starts[i] as usize..ends[i] as usize];
        let f = sum_list(out, list);
        fx[i] = f[0];
        fy[i] = f[1];
        fz[i] = f[2];
        terms += list.len();
    }
    terms
}

/// The displacements and velocities of the vertices from `base` on (a
/// piece of a [`State`]'s, or all of them), for the phases that write
/// per vertex.
pub(crate) struct Span<'a> {
    pub base: usize,
    pub u: [&'a mut [f32]; 3],
    pub v: [&'a mut [f32]; 3],
}

impl<'a> Span<'a> {
    /// Every vertex of `state`, with its tile ranges beside.
    pub(crate) fn all(state: &'a mut State) -> (Self, &'a mut [[[f32; 3]; 2]]) {
        let [ux, uy, uz] = &mut state.u;
        let [vx, vy, vz] = &mut state.v;
        let span = Span {
            base: 0,
            u: [ux, uy, uz].map(|x| x.as_mut_slice()),
            v: [vx, vy, vz].map(|x| x.as_mut_slice()),
        };
        (span, &mut state.tile_u)
    }

    /// Current position of vertex `i` (in the span), m.
    #[inline(always)]
    fn position(&self, model: &Model, i: usize) -> [f32; 3] {
        [0, 1, 2].map(|c| model.rest[c][i] + self.u[c][i - self.base])
    }
}

/// Phase (d): semi-implicit Euler with damping, gravity and anchors:
/// `v ← (v + dt (f/m + g)) · exp(−c dt)`, `u ← u + dt v`; fixed vertices
/// keep `u` and `v`. Returns the number of vertices updated.
pub fn update(model: &Model, state: &mut State, ws: &Workspace) -> usize {
    check_state(model, state);
    check_workspace(model, ws);
    update_checked(model, state, ws)
}

/// Phase (d) for a state and workspace already checked (by `step`).
pub(crate) fn update_checked(model: &Model, state: &mut State, ws: &Workspace) -> usize {
    let tiles = model.tiles.len();
    let (mut span, tile_u) = Span::all(state);
    update_tiles(model, &mut span, &ws.force, 0..model.nv, tile_u, 0..tiles);
    model.nv
}

/// Phase (d) for the vertices `range` of `span`, and the displacement
/// ranges of tiles `tiles` (whose vertices lie in `range`) into `tile_u`,
/// the piece of `State::tile_u` that begins at `tiles.start`: what
/// [`update_body`] and then [`tile_ranges_into`] give, bit for bit, with
/// each tile's ranges taken as its displacements are written (one pass
/// over them, not two).
///
/// # Panics
///
/// When a tile's vertices are not inside `range` or tiles overlap.
pub(crate) fn update_tiles(
    model: &Model,
    span: &mut Span,
    force: &[Vec<f32>; 3],
    range: std::ops::Range<usize>,
    tile_u: &mut [[[f32; 3]; 2]],
    tiles: std::ops::Range<usize>,
) {
    #[cfg(target_arch = "x86_64")]
    if kernel() != Kernel::Portable {
        // SAFETY: a kernel other than the portable one is chosen only where
        // the processor has AVX2 and FMA (`Kernel::available`).
        return unsafe { update_tiles_avx2(model, span, force, range, tile_u, tiles) };
    }
    update_body::<false>(model, span, force, range);
    tile_ranges_into(model, span, tile_u, tiles);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn update_tiles_avx2(
    model: &Model,
    span: &mut Span,
    force: &[Vec<f32>; 3],
    range: std::ops::Range<usize>,
    tile_u: &mut [[[f32; 3]; 2]],
    tiles: std::ops::Range<usize>,
) {
    let mut at = range.start;
    let t0 = tiles.start;
    for t in tiles {
        let (v0, v1) = (
            model.tiles[t].vertices.0 as usize,
            model.tiles[t].vertices.1 as usize,
        );
        assert!(
            at <= v0 && v0 <= v1 && v1 <= range.end,
            "a tile's vertices outside the update's range"
        );
        // Vertices between tiles (if any), then the tile's.
        update_body::<true>(model, span, force, at..v0);
        tile_u[t - t0] = update_ranged_avx2(model, span, force, v0..v1);
        at = v1;
    }
    update_body::<true>(model, span, force, at..range.end);
}

/// [`update_body`] with FMA for vertices `range` in eight-lane registers,
/// returning their displacements' ranges as [`min_max`] takes them: the
/// same lanes (vertex `k` of the range in lane `k mod 8`, the remainder
/// in lanes from 0), the same compare-and-select (`minps(x, lo)` is
/// `x < lo ? x : lo`), the same fold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn update_ranged_avx2(
    model: &Model,
    span: &mut Span,
    force: &[Vec<f32>; 3],
    range: std::ops::Range<usize>,
) -> [[f32; 3]; 2] {
    use std::arch::x86_64::*;
    let dt = model.params.timestep as f32;
    let g = model.params.gravity.map(|x| x as f32);
    let n = range.len();
    let (im, free, damp) = (
        &model.inv_mass[range.clone()],
        &model.free[range.clone()],
        &model.damp[range.clone()],
    );
    let local = range.start - span.base..range.end - span.base;
    let mut out = [[0f32; 3]; 2];
    let dtv = _mm256_set1_ps(dt);
    for c in 0..3 {
        let (u, v, f) = (
            &mut span.u[c][local.clone()],
            &mut span.v[c][local.clone()],
            &force[c][range.clone()],
        );
        let gc = _mm256_set1_ps(g[c]);
        let mut lo = _mm256_set1_ps(f32::INFINITY);
        let mut hi = _mm256_set1_ps(f32::NEG_INFINITY);
        let whole = n - n % L;
        let mut i = 0;
        while i < whole {
            // SAFETY: `i + 8 <= whole <= n`, and every slice here is `n`
            // long (all cut to `range`).
            unsafe {
                let fr = _mm256_loadu_ps(free.as_ptr().add(i));
                let acc = _mm256_fmadd_ps(
                    _mm256_loadu_ps(f.as_ptr().add(i)),
                    _mm256_loadu_ps(im.as_ptr().add(i)),
                    _mm256_mul_ps(gc, fr),
                );
                let vel = _mm256_mul_ps(
                    _mm256_fmadd_ps(dtv, acc, _mm256_loadu_ps(v.as_ptr().add(i))),
                    _mm256_loadu_ps(damp.as_ptr().add(i)),
                );
                _mm256_storeu_ps(v.as_mut_ptr().add(i), vel);
                let un = _mm256_fmadd_ps(
                    _mm256_mul_ps(dtv, fr),
                    vel,
                    _mm256_loadu_ps(u.as_ptr().add(i)),
                );
                _mm256_storeu_ps(u.as_mut_ptr().add(i), un);
                lo = _mm256_min_ps(un, lo);
                hi = _mm256_max_ps(un, hi);
            }
            i += L;
        }
        let (mut lo_l, mut hi_l) = ([0f32; L], [0f32; L]);
        // SAFETY: each array holds eight `f32`.
        unsafe {
            _mm256_storeu_ps(lo_l.as_mut_ptr(), lo);
            _mm256_storeu_ps(hi_l.as_mut_ptr(), hi);
        }
        for (l, i) in (whole..n).enumerate() {
            let acc = f[i].mul_add(im[i], g[c] * free[i]);
            let vel = dt.mul_add(acc, v[i]) * damp[i];
            v[i] = vel;
            let x = (dt * free[i]).mul_add(vel, u[i]);
            u[i] = x;
            lo_l[l] = if x < lo_l[l] { x } else { lo_l[l] };
            hi_l[l] = if x > hi_l[l] { x } else { hi_l[l] };
        }
        out[0][c] = lo_l
            .iter()
            .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
        out[1][c] = hi_l
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
    }
    out
}

#[inline(always)]
fn update_body<const FMA: bool>(
    model: &Model,
    span: &mut Span,
    force: &[Vec<f32>; 3],
    range: std::ops::Range<usize>,
) {
    let dt = model.params.timestep as f32;
    let g = model.params.gravity.map(|x| x as f32);
    let (im, free, damp) = (
        &model.inv_mass[range.clone()],
        &model.free[range.clone()],
        &model.damp[range.clone()],
    );
    let local = range.start - span.base..range.end - span.base;
    for c in 0..3 {
        let (u, v, f) = (
            &mut span.u[c][local.clone()],
            &mut span.v[c][local.clone()],
            &force[c][range.clone()],
        );
        for i in 0..range.len() {
            let acc = madd::<FMA>(f[i], im[i], g[c] * free[i]);
            let vel = madd::<FMA>(dt, acc, v[i]) * damp[i];
            v[i] = vel;
            u[i] = madd::<FMA>(dt * free[i], vel, u[i]);
        }
    }
}

/// Per tile of `tiles`, the range of each displacement component (the
/// broad phase looks for a tile's vertices where the tool is, shifted
/// back by how far they moved), from the vertices `span` holds, into
/// `tile_u`, the piece of `State::tile_u` that begins at `tiles.start`.
pub(crate) fn tile_ranges_into(
    model: &Model,
    span: &Span,
    tile_u: &mut [[[f32; 3]; 2]],
    tiles: std::ops::Range<usize>,
) {
    let t0 = tiles.start;
    for t in tiles {
        let tile = &model.tiles[t];
        let (v0, v1) = (
            tile.vertices.0 as usize - span.base,
            tile.vertices.1 as usize - span.base,
        );
        let mut range = [[0f32; 3]; 2];
        for c in 0..3 {
            (range[0][c], range[1][c]) = min_max(&span.u[c][v0..v1]);
        }
        tile_u[t - t0] = range;
    }
}

/// Least and greatest of `xs` (±∞ when empty), in eight lanes written as
/// compare-and-select so that they vectorise.
#[inline(always)]
pub(crate) fn min_max(xs: &[f32]) -> (f32, f32) {
    let mut lo = [f32::INFINITY; 8];
    let mut hi = [f32::NEG_INFINITY; 8];
    let mut chunks = xs.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            lo[l] = if c[l] < lo[l] { c[l] } else { lo[l] };
            hi[l] = if c[l] > hi[l] { c[l] } else { hi[l] };
        }
    }
    for (l, &x) in chunks.remainder().iter().enumerate() {
        lo[l] = if x < lo[l] { x } else { lo[l] };
        hi[l] = if x > hi[l] { x } else { hi[l] };
    }
    let lo = lo
        .iter()
        .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
    let hi = hi
        .iter()
        .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
    (lo, hi)
}

/// Phase (e): push every vertex inside the tool out to its surface; the
/// push is a position change `Δx`, with `Δx / dt` added to the velocity,
/// i.e. a force `m Δx / dt²` on the vertex. Only vertices in broad-phase
/// cells near the tool are looked at. Returns the feedback and the number
/// of vertices tested.
pub fn collision(model: &Model, state: &mut State, tool: &Tool) -> (Feedback, usize) {
    check_state(model, state);
    collision_checked(model, state, tool)
}

/// Phase (e) for a state already checked against the model (by `step`).
/// The feedback is summed per [`COLLISION_CHUNK`] tiles, the chunks in
/// order, as the step does on any number of threads.
pub(crate) fn collision_checked(
    model: &Model,
    state: &mut State,
    tool: &Tool,
) -> (Feedback, usize) {
    let (mut span, tile_u) = Span::all(state);
    let mut fb = Feedback::default();
    let mut tested = 0;
    for c in 0..collision_chunks(model) {
        let (f, n) = collide_tiles(model, &mut span, tile_u, chunk_tiles(model, c), tool);
        add_feedback(&mut fb, &f);
        tested += n;
    }
    let (f, n) = collide_made(model, &mut span, tool);
    add_feedback(&mut fb, &f);
    (fb, tested + n)
}

/// Tiles per chunk of phase (e): each chunk's feedback is summed on its
/// own and the chunks' in chunk order, so that the sum does not depend on
/// how many threads share the chunks.
pub(crate) const COLLISION_CHUNK: usize = 8;

/// Chunks of [`COLLISION_CHUNK`] tiles.
pub(crate) fn collision_chunks(model: &Model) -> usize {
    model.tiles.len().div_ceil(COLLISION_CHUNK)
}

/// The tiles of chunk `c`.
pub(crate) fn chunk_tiles(model: &Model, c: usize) -> std::ops::Range<usize> {
    c * COLLISION_CHUNK..((c + 1) * COLLISION_CHUNK).min(model.tiles.len())
}

/// The vertices of tiles `tiles` (tiles hold consecutive vertices).
pub(crate) fn tile_vertices(
    model: &Model,
    tiles: std::ops::Range<usize>,
) -> std::ops::Range<usize> {
    if tiles.is_empty() {
        return 0..0;
    }
    model.tiles[tiles.start].vertices.0 as usize..model.tiles[tiles.end - 1].vertices.1 as usize
}

/// Adds `b` to `a`.
pub(crate) fn add_feedback(a: &mut Feedback, b: &Feedback) {
    for k in 0..3 {
        a.force[k] += b.force[k];
        a.torque[k] += b.torque[k];
    }
    a.contacts += b.contacts;
}

/// Phase (e) for the vertices of tiles `tiles`, which `span` holds;
/// `tile_u` is every tile's displacement range.
pub(crate) fn collide_tiles(
    model: &Model,
    span: &mut Span,
    tile_u: &[[[f32; 3]; 2]],
    tiles: std::ops::Range<usize>,
    tool: &Tool,
) -> (Feedback, usize) {
    let mut fb = Feedback::default();
    let (lo, hi) = tool.bounds();
    let (a, b) = tool.segment();
    let r = tool.shape.radius();
    let inv_dt = 1.0 / model.params.timestep as f32;
    let g = &model.grid;
    let mut tested = 0;
    for t in tiles {
        let tile = &model.tiles[t];
        let (v0, v1) = (tile.vertices.0, tile.vertices.1);
        if v0 == v1 {
            continue;
        }
        // Where this tile's vertices must rest to be in the tool now: the
        // tool's box moved back by their displacements, within the tile.
        let [umin, umax] = tile_u[t];
        let (rlo, rhi) = model.tile_rest[t];
        let qlo = [0, 1, 2].map(|c| (lo[c] - umax[c]).max(rlo[c]));
        let qhi = [0, 1, 2].map(|c| (hi[c] - umin[c]).min(rhi[c]));
        if (0..3).any(|c| qlo[c] > qhi[c] || qlo[c].is_nan() || qhi[c].is_nan()) {
            continue;
        }
        let Some((c0, c1)) = g.cells(qlo, qhi) else {
            continue;
        };
        for z in c0[2]..=c1[2] {
            for y in c0[1]..=c1[1] {
                let row = (g.dims[0] * (y + g.dims[1] * z)) as usize;
                let (s, e) = (
                    g.start[row + c0[0] as usize] as usize,
                    g.start[row + c1[0] as usize + 1] as usize,
                );
                for &v in &g.vertices[s..e] {
                    if v < v0 || v >= v1 {
                        continue; // another tile's: it is looked at there
                    }
                    let v = v as usize;
                    tested += 1;
                    if model.free[v] == 0.0 {
                        continue;
                    }
                    push_out(model, span, tool, (a, b, r), inv_dt, v, &mut fb);
                }
            }
        }
    }
    (fb, tested)
}

/// Phase (e) for the vertices made by topology change, which are in no
/// tile: each is tested against the tool's box first. `span` holds them.
pub(crate) fn collide_made(model: &Model, span: &mut Span, tool: &Tool) -> (Feedback, usize) {
    let mut fb = Feedback::default();
    let (lo, hi) = tool.bounds();
    let (a, b) = tool.segment();
    let r = tool.shape.radius();
    let inv_dt = 1.0 / model.params.timestep as f32;
    for v in model.static_nv..model.nv {
        let x = span.position(model, v);
        let inside = (0..3).all(|c| x[c] >= lo[c] && x[c] <= hi[c]);
        if inside && model.free[v] != 0.0 {
            push_out(model, span, tool, (a, b, r), inv_dt, v, &mut fb);
        }
    }
    (fb, model.nv - model.static_nv)
}

/// Pushes vertex `v` out of the tool if it is inside, and adds the
/// reaction to `fb`.
#[inline]
fn push_out(
    model: &Model,
    span: &mut Span,
    tool: &Tool,
    (a, b, r): ([f32; 3], [f32; 3], f32),
    inv_dt: f32,
    v: usize,
    fb: &mut Feedback,
) {
    let x = span.position(model, v);
    let c = closest_on_segment(x, a, b);
    let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if d2 >= r * r {
        return;
    }
    let len = d2.sqrt();
    // A vertex on the core itself is pushed up (+z).
    let n = if len > 0.0 {
        d.map(|x| x / len)
    } else {
        [0.0, 0.0, 1.0]
    };
    let depth = r - len;
    let m = model.mass[v] as f64;
    let dt = 1.0 / inv_dt as f64;
    let mut f = [0f64; 3];
    let i = v - span.base;
    for k in 0..3 {
        let dx = n[k] * depth;
        span.u[k][i] += dx;
        span.v[k][i] += dx * inv_dt;
        f[k] = m * dx as f64 / (dt * dt);
    }
    let arm = [0, 1, 2].map(|k| (x[k] + n[k] * depth - tool.position[k]) as f64);
    for k in 0..3 {
        fb.force[k] -= f[k];
    }
    fb.torque[0] -= arm[1] * f[2] - arm[2] * f[1];
    fb.torque[1] -= arm[2] * f[0] - arm[0] * f[2];
    fb.torque[2] -= arm[0] * f[1] - arm[1] * f[0];
    fb.contacts += 1;
}

/// Elastic energy `½ Σ_e s_e Σ_i |g_i − x_i|²` of the forces in `ws`
/// (after [`elastic`]), J.
pub fn elastic_energy(model: &Model, ws: &Workspace) -> f64 {
    let mut e = 0f64;
    for (b, batch) in model.batches.iter().enumerate() {
        for i in 0..batch.n as usize {
            let slot = batch.slot0 as usize + i;
            for l in 0..L {
                let s = model.scale[b * L + l];
                if s > 0.0 {
                    let o = slot * 3 * L + l;
                    let f2: f64 = (0..3).map(|c| (ws.out[o + c * L] as f64).powi(2)).sum();
                    e += 0.5 * f2 / s as f64;
                }
            }
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Params;
    use crate::volume::VoxelGrid;

    /// A block with a hole, its model (tiles of several batches), and a
    /// state with every vertex displaced and moving.
    fn displaced_block() -> (Model, State) {
        let mut grid = VoxelGrid::full([21, 19, 17], 1e-3);
        grid.set([6, 5, 4], crate::volume::EMPTY);
        let m = crate::model::test_model(&grid, 3, Params::default());
        let mut s = State::new(&m);
        for i in 0..m.nv {
            let x = m.rest_position(i);
            s.u[0][i] = 3e-4 * (x[1] * 900.0).sin();
            s.u[1][i] = 2e-4 * (x[2] * 700.0).cos() - 1e-4;
            s.u[2][i] = 4e-4 * (x[0] * 500.0).sin();
            s.v[0][i] = 0.02 * (x[2] * 300.0).cos();
            s.v[1][i] = -0.01 * (x[0] * 800.0).sin();
            s.v[2][i] = 0.03 * (x[1] * 600.0).cos();
        }
        (m, s)
    }

    /// Phase (a) over a run of batches gives every batch the bits it gets
    /// alone: the kernel turns several batches' rotations side by side
    /// (`GROUP`), and a lone batch at the end of a run must not differ.
    #[test]
    fn elastic_batches_together_give_the_bits_of_each_alone() {
        let (m, s) = displaced_block();
        assert!(m.batches.len() > 9, "{} batches", m.batches.len());
        let (mut a, mut b) = (s.clone(), s);
        let (mut wa, mut wb) = (Workspace::new(&m), Workspace::new(&m));
        for _ in 0..3 {
            elastic_batches(&m, &mut a, &mut wa, 0..m.batches.len());
            for k in 0..m.batches.len() {
                elastic_batches(&m, &mut b, &mut wb, k..k + 1);
            }
        }
        assert!(wa.out.iter().any(|&f| f != 0.0));
        let bits = |x: &[f32]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&wa.out), bits(&wb.out));
        assert_eq!(bits(&a.q), bits(&b.q));
    }

    /// Phase (d) with each tile's ranges taken in its pass gives the bits
    /// of the update and then the ranges in a pass of their own.
    #[test]
    fn update_with_tile_ranges_gives_the_bits_of_two_passes() {
        let (m, s) = displaced_block();
        assert!(m.tiles.len() > 1);
        let odd = m
            .tiles
            .iter()
            .any(|t| (t.vertices.1 - t.vertices.0) % L as u32 != 0);
        assert!(odd, "a tile whose vertex count is not a multiple of 8");
        let mut ws = Workspace::new(&m);
        let (mut a, mut b) = (s.clone(), s);
        elastic(&m, &mut a, &mut ws);
        summation(&m, &mut ws);
        let tiles = m.tiles.len();
        {
            let (mut span, tile_u) = Span::all(&mut a);
            update_tiles(&m, &mut span, &ws.force, 0..m.nv, tile_u, 0..tiles);
        }
        {
            let (mut span, tile_u) = Span::all(&mut b);
            if kernel() == Kernel::Portable {
                update_body::<false>(&m, &mut span, &ws.force, 0..m.nv);
            } else {
                update_body::<true>(&m, &mut span, &ws.force, 0..m.nv);
            }
            tile_ranges_into(&m, &span, tile_u, 0..tiles);
        }
        let bits = |x: &[f32]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        for c in 0..3 {
            assert_eq!(bits(&a.u[c]), bits(&b.u[c]));
            assert_eq!(bits(&a.v[c]), bits(&b.v[c]));
        }
        let flat = |t: &[[[f32; 3]; 2]]| {
            t.iter()
                .flatten()
                .flatten()
                .map(|f| f.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(flat(&a.tile_u), flat(&b.tile_u));
        assert!(a.tile_u.iter().all(|r| (0..3).all(|c| r[0][c] <= r[1][c])));
    }

    /// The portable kernel and the one this processor runs agree: tests
    /// elsewhere only exercise the latter here.
    #[test]
    fn portable_and_simd_elastic_kernels_agree() {
        let mut grid = VoxelGrid::full([13, 11, 9], 1e-3);
        grid.set([6, 5, 4], crate::volume::EMPTY);
        let m = crate::model::test_model(&grid, 3, Params::default());
        let mut a = State::new(&m);
        for i in 0..m.nv {
            let x = m.rest_position(i);
            a.u[0][i] = 3e-4 * (x[1] * 900.0).sin();
            a.u[1][i] = 2e-4 * (x[2] * 700.0).cos() - 1e-4;
            a.u[2][i] = 4e-4 * (x[0] * 500.0).sin();
        }
        let mut b = a.clone();
        let (mut wa, mut wb) = (Workspace::new(&m), Workspace::new(&m));
        for _ in 0..3 {
            elastic(&m, &mut a, &mut wa);
            let all = 0..m.batches.len();
            let at = Pieces {
                batch0: 0,
                slot0: 0,
            };
            elastic_body::<false>(&m, &b.u, &mut b.q, &mut wb.out, at, all);
        }
        let scale = wa.out.iter().fold(0f32, |x, y| x.max(y.abs()));
        assert!(scale > 0.0);
        let worst = wa
            .out
            .iter()
            .zip(&wb.out)
            .fold(0f32, |x, (p, q)| x.max((p - q).abs()));
        assert!(
            worst <= 1e-4 * scale,
            "kernels differ by {worst} of {scale}"
        );
    }
}
