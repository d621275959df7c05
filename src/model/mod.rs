//! The elastic element model (paper §2.1–2.2) and its dynamics, with the
//! rigid tool (§3.4), as the five timed phases of §3.5: (a) elastic force,
//! (b) reconstruction, (c) force summation, (d) velocity and position
//! update, (e) collision.
//!
//! **Contract of a step.** [`step`] allocates nothing, takes no lock and
//! makes no system call other than reading the clock it is given: every
//! buffer it touches is in [`Model`], [`State`] or [`Workspace`], sized
//! when they are made. On a workspace given a [`Pool`] of more than one
//! thread it runs its phases across the pool's helpers, which it wakes
//! without a system call unless they have been idle long enough to park
//! ([`SPIN`]), and ends in the same bits on any number of threads
//! (`tests/threads_same_hash.rs`, `tests/step_allocates_nothing.rs`).
//!
//! - [`Model`] is the static part, built once from a
//!   [`crate::layout::Layout`]: elements batched by vertex count into
//!   groups of [`LANES`] (structure of arrays, one lane per element), rest
//!   shapes, stiffness per element, vertex masses, the vertex→element
//!   incidence for the summation, and a broad-phase grid.
//! - [`State`] is what a step changes: vertex displacements from rest and
//!   velocities, and each element's rotation (the warm start of the next
//!   rotation extraction).
//! - [`Workspace`] is scratch: per-element-vertex forces and per-vertex
//!   sums.
//!
//! The element (eq. 1): with rest offsets `R0_i` from the element's centre
//! and current offsets `r_i`, the rotation `R` is the rotational part of
//! `A = Σ r_i R0_iᵀ`, which makes `Σ r_i × R R0_i` vanish; goals are
//! `c + R R0_i` and forces `s_e (goal − x)`. Each element shares its mass
//! equally among its vertices, so its centre of mass is the mean of its
//! vertices, and the forces of an element sum to zero with zero moment:
//! momentum is conserved. Everything is computed on displacements from
//! rest, so single precision loses nothing at rest and little anywhere.
//! See `docs/model.md`.

mod build;
mod edit;
mod grasp;
mod implicit;
mod implicit_terms;
mod kernels;
mod material;
mod params;
mod pool;
mod pooled;
mod step;
mod tool;

pub use build::ModelError;
pub use edit::{Full, LaneRef, RestElement};
pub use grasp::{GRASP_CAPACITY, Grasp};
pub use implicit::Residual;
pub(crate) use kernels::min_max;
pub use kernels::{Kernel, force_kernel, kernel};
pub use material::{Damping, Material};
pub use params::{Mode, Params};
pub use pool::{Pool, SHARES_PER_THREAD, SPIN, allowed_cpus, share};
pub use step::{PhaseClock, Phases, StepReport, WallClock, step, step_tools};
pub use tool::{Feedback, TOOL_CAPACITY, Tool, ToolMode, ToolShape, pose_parts};

use crate::fixed::FixedVec;

/// The phases one at a time, for benches and tests; [`step`] runs them in
/// order with their timing.
pub mod phases {
    pub use super::kernels::{collision, elastic, elastic_energy, elastic_of, summation, update};
}

/// Elements per batch: one SIMD lane each.
pub const LANES: usize = 8;

/// Where a model's elements live ([`Model::origins`]): in the layout's
/// batches (built, in tiles) or in batches made by topology change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Origins {
    pub layout_batches: usize,
    pub layout_elements: usize,
    pub made_batches: usize,
    pub made_elements: usize,
}

/// One batch of [`LANES`] elements with the same vertex count.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Batch {
    /// Vertices per element.
    pub n: u32,
    /// First slot: element-vertex arrays hold `n` slots of `LANES` per
    /// batch, in batch order.
    pub slot0: u32,
}

/// A run of batches over one region, and the vertices whose last element
/// is among them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tile {
    /// Morton code of the tile.
    pub key: u32,
    /// Batches `[start, end)`.
    pub batches: (u32, u32),
    /// Vertices `[start, end)` (model order).
    pub vertices: (u32, u32),
}

/// The static part of the model.
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) params: Params,
    pub(crate) voxel_size: f64,
    /// Vertices in use, `0..nv`: the layout's (`0..static_nv`, summed
    /// tile by tile) then those made by topology change.
    pub(crate) nv: usize,
    /// Vertices of the layout, in tiles.
    pub(crate) static_nv: usize,
    /// Room for vertices; per-vertex arrays hold one more, a dummy at
    /// index `nv_cap` that padding lanes point at.
    pub(crate) nv_cap: usize,
    /// Batches of the layout, in tiles; batches after them were made by
    /// topology change and run after the tiles.
    pub(crate) static_batches: usize,
    /// Room for batches and element-vertex slots: per-batch and per-slot
    /// arrays are this long from the start.
    pub(crate) batch_cap: usize,
    pub(crate) slot_cap: usize,
    /// Slots in use (the next new batch starts here).
    pub(crate) slots_used: usize,
    /// Per slot: its batch.
    pub(crate) slot_batch: Vec<u32>,
    /// Per batch and lane: the element's material damping rate, 1/s.
    pub(crate) lane_damping: Vec<f32>,
    /// Per vertex count: the first of the made batches of that count
    /// with a free lane (`u32::MAX`: none), where new elements of that
    /// count go; the others follow it through `open_links`.
    pub(crate) open_by_n: Vec<u32>,
    /// Per batch: the previous and the next batch in its vertex count's
    /// list of made batches with a free lane (`u32::MAX`: none).
    pub(crate) open_links: Vec<(u32, u32)>,
    /// Per batch: whether it is in its vertex count's list.
    pub(crate) is_open: Vec<bool>,
    /// Vertices summed after the dynamic batches (every vertex made by
    /// topology change, and every one that gained an element since).
    pub(crate) deferred: FixedVec<u32>,
    pub(crate) is_deferred: Vec<bool>,
    pub(crate) elements: usize,
    pub(crate) rest: [Vec<f32>; 3],
    pub(crate) mass: Vec<f32>,
    pub(crate) inv_mass: Vec<f32>,
    /// 1 for free vertices, 0 for fixed ones (and the dummy).
    pub(crate) free: Vec<f32>,
    /// Velocity factor per step, `exp(−damping · dt)`.
    pub(crate) damp: Vec<f32>,
    pub(crate) damping: Vec<f32>,
    pub(crate) batches: FixedVec<Batch>,
    pub(crate) tiles: Vec<Tile>,
    /// Per tile: the bounds of its vertices' rest positions, m.
    pub(crate) tile_rest: Vec<([f32; 3], [f32; 3])>,
    /// Per slot and lane: vertex index.
    pub(crate) idx: Vec<u32>,
    /// Per slot, component and lane: the vertex's lattice offset from its
    /// element's block origin, voxels. The rest offset from the element's
    /// centre is `(offset − centre) · voxel size`.
    pub(crate) offset: Vec<u16>,
    /// Per batch, component and lane: the element centre's offset from
    /// its block origin, voxels.
    pub(crate) centre: Vec<f32>,
    /// Per batch, 6 components (xx yy zz xy xz yz) and lane: `Σ R0 R0ᵀ`.
    pub(crate) arest: Vec<f32>,
    /// Per batch, 9 components (row-major) and lane: `Arest⁻¹`, all zero
    /// for an element flat at rest (fewer than four vertices off a
    /// plane). Kept by [`implicit::refresh_lane`] wherever `arest` is
    /// written; the implicit mode's volume and isotropic-affine terms use
    /// it.
    pub(crate) arest_inv: Vec<f32>,
    /// Per batch and lane: `Σ R0 R0ᵀ` is not isotropic (a coarse element
    /// with hanging vertices on some faces only, or a partial block), so
    /// the implicit mode's isotropic-affine term applies to it.
    pub(crate) anisotropic: Vec<bool>,
    /// Per slot, component and lane: `g_i = Arest⁻¹ R0_i`, 1/m, and per
    /// slot and lane its length `|g_i|` (zero for an element flat at
    /// rest, and for lanes of no element); per batch and lane the largest
    /// `|g_i|` of the element and their sum. Rest quantities, kept by
    /// [`implicit::refresh_lane`] with `arest_inv`: the implicit mode's
    /// volume term and Jacobi diagonal read them.
    pub(crate) rest_g: Vec<f32>,
    pub(crate) rest_gn: Vec<f32>,
    pub(crate) g_most: Vec<f32>,
    pub(crate) g_sum: Vec<f32>,
    /// Per batch and lane: size-scaled stiffness `k_e`, N/m.
    pub(crate) stiffness: Vec<f32>,
    /// Per batch and lane: the material's Poisson ratio ν (0 for
    /// padding), which [`Mode::Implicit`]'s shear calibration and volume
    /// term take unless [`Params::poisson`] overrides it.
    pub(crate) poisson: Vec<f32>,
    /// Per batch and lane: element mass, kg (0 for padding).
    pub(crate) element_mass: Vec<f32>,
    /// Per batch and lane: the force scale `s_e` of the current params.
    pub(crate) scale: Vec<f32>,
    /// Per batch and lane: the layout element, or `u32::MAX` for padding.
    pub(crate) lane_element: Vec<u32>,
    /// Per vertex: its incidences are `inc[inc_start[v]..inc_end[v]]`,
    /// offsets into the per-slot force buffer; `inc_room[v]` is where its
    /// room in `inc` ends (a list that outgrows it moves to the end).
    pub(crate) inc_start: Vec<u32>,
    pub(crate) inc_end: Vec<u32>,
    pub(crate) inc_room: Vec<u32>,
    pub(crate) inc: FixedVec<u32>,
    /// Per model vertex: the layout vertex it is.
    pub(crate) layout_vertex: FixedVec<u32>,
    pub(crate) grid: build::RestGrid,
}

/// What a step changes.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Displacement from rest per vertex and component, m (plus the
    /// dummy vertex at the end).
    pub u: [Vec<f32>; 3],
    /// Velocity per vertex and component, m/s.
    pub v: [Vec<f32>; 3],
    /// Per batch, component (w x y z) and lane: element rotation.
    pub(crate) q: Vec<f32>,
    /// Per tile: the least and greatest displacement of its vertices per
    /// component after the last update, m (for the broad phase).
    pub(crate) tile_u: Vec<[[f32; 3]; 2]>,
}

/// Scratch for a step.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Per slot, component and lane: force of an element on a vertex, N.
    pub(crate) out: Vec<f32>,
    /// Per vertex: summed elastic force, N.
    pub(crate) force: [Vec<f32>; 3],
    /// [`Mode::Implicit`] only, per vertex and component: the step's
    /// starting displacement, the inertial prediction, and the iterate
    /// before the current one, m.
    pub(crate) start: [Vec<f32>; 3],
    pub(crate) predicted: [Vec<f32>; 3],
    pub(crate) previous: [Vec<f32>; 3],
    /// [`Mode::Implicit`] only: per vertex, the Jacobi diagonal `D_i`,
    /// N/m; per batch and lane, an element's share of it.
    pub(crate) diag: Vec<f32>,
    pub(crate) lane_diag: Vec<f32>,
    /// [`Mode::Implicit`] only, per batch and lane, from the params and
    /// the rest quantities at the step's start: `s_e μ` of an anisotropic
    /// element (its isotropic-affine row bound's factor), N/m; the volume
    /// stiffness `κ_e` of a lane with the volume term, N·m; which of the
    /// two terms the lane has (`implicit_terms::VOLUME`, `AFFINE`); per
    /// batch, those of any of its lanes.
    pub(crate) lane_aff: Vec<f32>,
    pub(crate) lane_kappa: Vec<f32>,
    pub(crate) lane_terms: Vec<u8>,
    pub(crate) batch_terms: Vec<u8>,
    /// [`Mode::Implicit`] only, per fixed chunk of vertices: a sweep's
    /// `|r|²`, net force and moment over the chunk, summed in chunk order.
    pub(crate) sweep_partial: Vec<[f64; 7]>,
    /// [`Mode::Implicit`] only, per batch, component (w x y z) and lane:
    /// the rotation of an anisotropic element's least-squares deformation
    /// gradient `F = A Arest⁻¹` (the isotropic-affine term's), warm start
    /// of the next iteration.
    pub(crate) affine_q: Vec<f32>,
    /// The threads a step runs on (shared by clones of the workspace).
    pub(crate) pool: std::sync::Arc<Pool>,
    /// Per chunk of tiles in phase (e): its feedback and vertices tested.
    pub(crate) partial: Vec<(Feedback, usize)>,
    /// Phases (a) and (c) fused on the pool: per layout vertex, room for
    /// the vertices a worker could not sum with its own elements (some
    /// of theirs were another worker's), each worker's list in its own
    /// vertices' range; and per worker, how many it left.
    pub(crate) crossing: Vec<u32>,
    pub(crate) crossing_len: Vec<usize>,
}

impl Model {
    /// Number of elements.
    pub fn element_count(&self) -> usize {
        self.elements
    }
    /// Elements whose `Σ R0 R0ᵀ` is not isotropic (coarse elements with
    /// hanging vertices on some faces only, partial blocks): those the
    /// implicit mode's isotropic-affine term applies to (`docs/model.md`,
    /// "The implicit mode"). None in the voxel model.
    pub fn anisotropic_elements(&self) -> usize {
        (0..self.batches.len() * LANES)
            .filter(|&bl| self.anisotropic[bl] && self.lane_element[bl] != u32::MAX)
            .count()
    }
    /// In [`Mode::Bounded`], how much of the configured stiffness the
    /// step holds: `Σ s_e / Σ k_e` over the elements, and how many of
    /// them are held below their `k_e` by the cap. `None` in the other
    /// modes ([`Mode::Force`] holds every element's; [`Mode::Implicit`]
    /// holds it as far as its iterations converge).
    pub fn stiffness_held(&self) -> Option<(f64, usize)> {
        let Mode::Bounded { .. } = self.params.mode else {
            return None;
        };
        let (mut held, mut configured, mut capped) = (0f64, 0f64, 0);
        for bl in 0..self.batches.len() * LANES {
            if self.lane_element[bl] == u32::MAX {
                continue;
            }
            let (s, k) = (self.scale[bl] as f64, self.stiffness[bl] as f64);
            held += s;
            configured += k;
            capped += (s < k * (1.0 - 1e-6)) as usize;
        }
        Some((
            if configured > 0.0 {
                held / configured
            } else {
                1.0
            },
            capped,
        ))
    }
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.nv
    }
    /// Voxel edge, m.
    pub fn voxel_size(&self) -> f64 {
        self.voxel_size
    }
    /// The step parameters in force.
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// Rest position of vertex `i`, m.
    pub fn rest_position(&self, i: usize) -> [f32; 3] {
        [self.rest[0][i], self.rest[1][i], self.rest[2][i]]
    }
    /// Mass of vertex `i`, kg.
    pub fn vertex_mass(&self, i: usize) -> f32 {
        self.mass[i]
    }
    /// True when vertex `i` is held by an anchor.
    pub fn is_fixed(&self, i: usize) -> bool {
        self.free[i] == 0.0
    }
    /// The layout vertex that model vertex `i` is (model vertices are
    /// ordered for the summation's locality, not as the layout's).
    pub fn layout_vertex(&self, i: usize) -> u32 {
        self.layout_vertex[i]
    }
    /// Vertices the model has room for without allocating.
    pub fn vertex_capacity(&self) -> usize {
        self.nv_cap
    }
    /// Number of batches (of [`LANES`] elements).
    pub fn batch_count(&self) -> usize {
        self.batches.len()
    }

    /// Live elements and batches of the layout's batches and of those
    /// made by topology change (cutting, tearing, reconstruction).
    pub fn origins(&self) -> Origins {
        let live = |bs: std::ops::Range<usize>| {
            self.lane_element[bs.start * LANES..bs.end * LANES]
                .iter()
                .filter(|&&e| e != u32::MAX)
                .count()
        };
        let (s, n) = (self.static_batches, self.batches.len());
        Origins {
            layout_batches: s,
            layout_elements: live(0..s),
            made_batches: n - s,
            made_elements: live(s..n),
        }
    }

    /// The largest time step at which the plain force model
    /// ([`Mode::Force`]) stays stable: `2 / ω_max` with
    /// `ω_max² = max over vertices of Σ k_e / m_i` (Gershgorin's bound on
    /// the stiffness over the mass). `Mode::Bounded` has no such limit.
    pub fn critical_timestep(&self) -> f64 {
        let mut ksum = vec![0f64; self.nv_cap + 1];
        for (b, batch) in self.batches.iter().enumerate() {
            for i in 0..batch.n as usize {
                let slot = batch.slot0 as usize + i;
                for l in 0..LANES {
                    let k = self.stiffness[b * LANES + l] as f64;
                    ksum[self.idx[slot * LANES + l] as usize] += k;
                }
            }
        }
        let w2 = (0..self.nv)
            .filter(|&i| self.free[i] != 0.0)
            .map(|i| ksum[i] * self.inv_mass[i] as f64)
            .fold(0.0, f64::max);
        if w2 > 0.0 {
            2.0 / w2.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// Changes the step parameters: recomputes each element's force scale
    /// and each vertex's damping factor (no allocation).
    pub fn set_params(&mut self, params: Params) {
        self.params = params;
        let dt = params.timestep;
        for (b, batch) in self.batches.iter().enumerate() {
            for l in 0..LANES {
                let i = b * LANES + l;
                self.scale[i] = edit::lane_scale(
                    &params,
                    self.stiffness[i] as f64,
                    self.poisson[i] as f64,
                    self.element_mass[i] as f64,
                    batch.n as usize,
                );
            }
        }
        for (d, &c) in self.damp.iter_mut().zip(&self.damping) {
            *d = (-(c as f64) * dt).exp() as f32;
        }
    }
}

impl State {
    /// At rest: no displacement, no velocity, every rotation the identity.
    pub fn new(model: &Model) -> Self {
        let n = model.nv_cap + 1;
        let mut q = vec![0f32; model.batch_cap * 4 * LANES];
        for b in 0..model.batch_cap {
            q[b * 4 * LANES..b * 4 * LANES + LANES].fill(1.0);
        }
        Self {
            u: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            v: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            q,
            tile_u: vec![[[0.0; 3]; 2]; model.tiles.len()],
        }
    }

    /// Back to rest in place, as [`State::new`] makes it (no allocation):
    /// no displacement, no velocity, every rotation the identity.
    pub fn reset(&mut self) {
        for c in 0..3 {
            self.u[c].fill(0.0);
            self.v[c].fill(0.0);
        }
        for q in self.q.chunks_exact_mut(4 * LANES) {
            q.fill(0.0);
            q[..LANES].fill(1.0);
        }
        self.tile_u.fill([[0.0; 3]; 2]);
    }

    /// A 64-bit FNV-1a hash of the bits of every vertex's displacement
    /// and velocity in use by `model`, and of its vertex and element
    /// counts: equal states of equal models hash equal.
    pub fn hash(&self, model: &Model) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let mut eat = |x: u32| {
            for b in x.to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        eat(model.vertex_count() as u32);
        eat(model.element_count() as u32);
        for c in 0..3 {
            for i in 0..model.vertex_count() {
                eat(self.u[c][i].to_bits());
                eat(self.v[c][i].to_bits());
            }
        }
        h
    }

    /// Current position of vertex `i`, m.
    pub fn position(&self, model: &Model, i: usize) -> [f32; 3] {
        [0, 1, 2].map(|c| model.rest[c][i] + self.u[c][i])
    }

    /// Linear momentum, kg·m/s.
    pub fn momentum(&self, model: &Model) -> [f64; 3] {
        let mut p = [0f64; 3];
        for i in 0..model.nv {
            for (c, pc) in p.iter_mut().enumerate() {
                *pc += model.mass[i] as f64 * self.v[c][i] as f64;
            }
        }
        p
    }

    /// Angular momentum about the origin, kg·m²/s.
    pub fn angular_momentum(&self, model: &Model) -> [f64; 3] {
        let mut l = [0f64; 3];
        for i in 0..model.nv {
            let x = self.position(model, i).map(|c| c as f64);
            let v = [0, 1, 2].map(|c| self.v[c][i] as f64);
            let m = model.mass[i] as f64;
            l[0] += m * (x[1] * v[2] - x[2] * v[1]);
            l[1] += m * (x[2] * v[0] - x[0] * v[2]);
            l[2] += m * (x[0] * v[1] - x[1] * v[0]);
        }
        l
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy(&self, model: &Model) -> f64 {
        (0..model.nv)
            .map(|i| {
                let v2: f64 = (0..3).map(|c| (self.v[c][i] as f64).powi(2)).sum();
                0.5 * model.mass[i] as f64 * v2
            })
            .sum()
    }
}

impl Workspace {
    /// Summed elastic force per vertex after [`phases::summation`], N.
    pub fn force(&self) -> &[Vec<f32>; 3] {
        &self.force
    }

    /// Scratch sized for `model`.
    pub fn new(model: &Model) -> Self {
        let per_vertex = || [0, 1, 2].map(|_| vec![0.0; model.nv_cap]);
        Self {
            out: vec![0.0; model.slot_cap * 3 * LANES],
            force: per_vertex(),
            start: per_vertex(),
            predicted: per_vertex(),
            previous: per_vertex(),
            diag: vec![0.0; model.nv_cap],
            lane_diag: vec![0.0; model.batch_cap * LANES],
            lane_aff: vec![0.0; model.batch_cap * LANES],
            lane_kappa: vec![0.0; model.batch_cap * LANES],
            lane_terms: vec![0; model.batch_cap * LANES],
            batch_terms: vec![0; model.batch_cap],
            sweep_partial: vec![[0.0; 7]; implicit::sweep_chunk_capacity(model)],
            affine_q: {
                let mut q = vec![0f32; model.batch_cap * 4 * LANES];
                for b in 0..model.batch_cap {
                    q[b * 4 * LANES..b * 4 * LANES + LANES].fill(1.0);
                }
                q
            },
            pool: std::sync::Arc::new(Pool::new(1)),
            partial: vec![Default::default(); kernels::collision_chunks(model)],
            crossing: vec![0; model.static_nv],
            crossing_len: vec![0; 1],
        }
    }

    /// Steps with this workspace run on `pool`'s threads (made before the
    /// loop starts: see [`Pool`]). Their results do not change.
    pub fn set_pool(&mut self, pool: std::sync::Arc<Pool>) {
        self.crossing_len = vec![0; pool.shares()];
        self.pool = pool;
    }

    /// The threads a step with this workspace runs on.
    pub fn pool(&self) -> &Pool {
        &self.pool
    }
}

/// For unit tests: `grid`'s GRM built plain up to `max_level`, with room
/// for as many elements and vertices again, of one material (per element
/// 3 N/m, no damping, 1000 kg/m³, 1 N faces, at 1 mm voxels), stepped
/// with `params`.
#[cfg(test)]
pub(crate) fn test_model(grid: &crate::volume::VoxelGrid, max_level: u8, params: Params) -> Model {
    use crate::layout::{self, BuildOptions, Capacity};
    let opts = BuildOptions {
        capacity: Capacity {
            elements: 1.0,
            vertices: 1.0,
        },
        ..BuildOptions::plain(max_level)
    };
    let l = layout::build(grid, &opts);
    let mat = Material::from_voxel_units(3.0, 0.0, 1000.0, 1.0, 1e-3);
    Model::new(&l, &[mat], params).unwrap()
}
