//! Cutting and tearing (paper §1.1, §3.1–3.3, in 3D): face connections
//! between elements, released by tearing or by a scalpel's blade; vertices
//! split where their elements fall apart; and the amortized two-scan
//! reconstruction that refines the large elements a cut exposes, under a
//! work budget per tick.
//!
//! Cutting is functions over a [`Tissue`] (whose topology holds what
//! cutting changes) and a [`Cutter`], its workspace: tunables, work
//! queues, visit stamps, the momentum ledger, scratch, the blade's cache
//! and the totals — no copy of the tissue. A tick's phases run in one
//! place, [`Pipeline::tick`], with a [`Plan`] deciding what each may do.
//!
//! **Connections.** Two face-adjacent tissue voxels are joined through
//! their shared voxel face; the topology keeps one *released* bit per
//! voxel face. The connection between two elements is the set of voxel
//! faces between them, so "deconstruction is performed only by
//! administrating element connections": nothing else is ever cut. A face
//! inside a large element may be released too (a blade passing through
//! it); it takes effect once reconstruction has refined the element down
//! to the voxels on either side.
//!
//! **Vertex release.** At a lattice point, the tissue voxels around it are
//! grouped by their unreleased faces through the point (and by belonging
//! to one element); each group of elements gets its own copy of the
//! vertex there, with the mass of its elements' shares, the same
//! displacement and the same velocity.
//!
//! **Reconstruction.** One update cycle per tick, over a queue ordered by
//! level: phase 1, in increasing level, makes an element's temporary
//! midpoints and the children (octants, one level down) that the Fig. 7
//! conditions ask for; phase 2 removes the midpoints no child uses and
//! rebuilds the parent over the octants left. See `docs/cutting.md`.
//!
//! **Contract.** [`Pipeline::tick`] allocates nothing: every buffer is
//! reserved by [`Cutter::new`] and the [`Tissue`] from the scene's
//! capacity. When the room
//! runs out it counts a [`CapacityEvent`], stops refining and cutting, and
//! the model keeps running.

mod check;
mod edit;
mod fit;
mod pipeline;
mod records;
mod refine;
mod separate;
pub mod surface;

use crate::fixed::FixedVec;
use crate::model::{Full, Model, PhaseClock, Tool, Workspace};
use crate::tissue::{Tissue, Topology};

pub use crate::model::ToolMode;

pub use check::{Check, MASS_TOLERANCE, check};
pub use pipeline::{FixedPlan, Pipeline, Plan};

/// Work allowed per tick for reconstruction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Element operations (an element checked or rebuilt, a child made).
    pub ops: u32,
    /// Time on the tick's clock, ns, when given. An operation is started
    /// only when the longest one seen this cycle (at first,
    /// [`Budget::op_ns`]) would still end within it, with the second scan
    /// for every operation done (at what it has cost an operation in the
    /// dearest recent cycle).
    pub ns: Option<u64>,
    /// What one operation is expected to take at most, ns, before one has
    /// been timed this cycle (used with `ns` only).
    pub op_ns: u64,
}

impl Default for Budget {
    fn default() -> Self {
        Self {
            ops: 64,
            ns: None,
            op_ns: 0,
        }
    }
}

/// The room that ran out, and where.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CapacityEvent {
    /// The tick it happened on (counted by the cutter).
    pub tick: u64,
    pub full: Full,
}

/// What one tick's separation and reconstruction did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CutReport {
    /// Voxel faces released this tick (tearing + blade).
    pub released: u32,
    /// Faces found torn this tick (released now, or waiting).
    pub torn: u32,
    /// Faces waiting to be released after the tick (over the face
    /// budget).
    pub pending: u32,
    /// Vertex copies made this tick by vertex release.
    pub splits: u32,
    /// Reconstruction operations done this tick.
    pub ops: u32,
    /// Children made this tick.
    pub children: u32,
    /// Elements waiting in the queue after the tick.
    pub queued: u32,
    /// Level-0 lanes screened for tearing.
    pub screened: u32,
    /// Tissue voxels the blade's sweep examined.
    pub swept: u32,
    /// Set when room ran out this tick.
    pub full: Option<Full>,
}

/// Totals since the start.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CutTotals {
    pub ticks: u64,
    /// Voxel faces released (each a piece of a connection).
    pub separations: u64,
    pub torn: u64,
    /// Vertex copies made by vertex release.
    pub splits: u64,
    /// Reconstruction operations.
    pub ops: u64,
    /// Children made.
    pub children: u64,
    /// Elements removed because all their octants became children.
    pub retired: u64,
    /// Times room ran out.
    pub capacity_events: u64,
    /// The first time it did.
    pub first_full: Option<CapacityEvent>,
    /// The most operations one tick did.
    pub max_tick_ops: u32,
}

/// Tunables of cutting, from the scene's `cutting` key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutParams {
    /// Reconstruction budget per tick.
    pub budget: Budget,
    /// Ticks over which every level-0 element is screened once for
    /// tearing (a round robin over the batches).
    pub tear_sweep: u32,
    /// Whether connections tear at all.
    pub tearing: bool,
}

impl Default for CutParams {
    fn default() -> Self {
        Self {
            budget: Budget::default(),
            tear_sweep: 4,
            tearing: true,
        }
    }
}

/// Free room below which the cutter stops (one operation's worst case,
/// with a margin).
const HEADROOM_VERTICES: usize = 256;
const HEADROOM_LIST: usize = 4096;
/// Room for faces waiting to be released; past it a face is released at
/// once, over the budget.
pub(crate) const PENDING_FACES: usize = 1 << 16;
/// Bit of `released` that marks a pending face of axis 0 (1 and 2 above).
pub(crate) const PENDING: u8 = 1 << 3;
/// Faces the blade's sweep finds crossed in one tick, kept to be queued
/// in sweep order; past it a face is queued as it is found.
pub(crate) const BLADE_HITS: usize = 1 << 16;

/// The cutter's workspace: its tunables, work queues, visit stamps,
/// momentum ledger, scratch, blade cache and totals — no tissue data.
/// Cutting is its functions over a [`Tissue`]; one is made for a tissue
/// and sized by it.
#[derive(Debug, Clone)]
pub struct Cutter {
    pub(crate) params: CutParams,
    /// Faces found crossed or torn but not yet released (over the tick's
    /// face budget), oldest first, as `voxel index << 2 | axis`; bit
    /// `PENDING << axis` of the topology's `released` marks them.
    pub(crate) pending: crate::fixed::FixedDeque<u32>,
    // Queues and scratch.
    pub(crate) queue: refine::Queue,
    pub(crate) dirty: FixedVec<u32>,
    pub(crate) is_dirty: Vec<bool>,
    pub(crate) touched_points: FixedVec<u32>,
    pub(crate) point_stamp: Vec<u32>,
    pub(crate) stamp: u32,
    pub(crate) momentum: edit::MomentumLedger,
    pub(crate) scratch: refine::Scratch,
    pub(crate) sweep_batch: usize,
    /// Per tool id: its blade's edge a tick ago (`None`: not a blade then).
    pub(crate) blade_prev: [Option<([f32; 3], [f32; 3])>; crate::model::TOOL_CAPACITY],
    /// The faces (`voxel << 2 | axis`) the blade's sweep found crossed
    /// this tick, sorted before they are queued (room for
    /// [`BLADE_HITS`]).
    pub(crate) blade_hits: FixedVec<u32>,
    /// Per element: the sweep round its mean displacement was last
    /// computed in, and that mean (so a coarse element's is computed once
    /// per sweep, not once per voxel).
    pub(crate) mean_round: Vec<u32>,
    pub(crate) mean_u: Vec<[f64; 3]>,
    pub(crate) sweep_round: u32,
    /// Per tile: the sweep round its displacement range was last taken
    /// in, and that range (the blade's prune by blocks).
    pub(crate) tile_round: Vec<u32>,
    pub(crate) tile_ranges: Vec<[[f32; 3]; 2]>,
    pub(crate) range_round: u32,
    pub(crate) totals: CutTotals,
    pub(crate) stopped: bool,
}

impl Cutter {
    /// The cutter's workspace for `tissue`, with room for every element
    /// and vertex its topology and model have room for.
    pub fn new(tissue: &Tissue, params: CutParams) -> Self {
        let t = &tissue.topology;
        let ecap = t.level.capacity();
        let vcap = tissue.model.vertex_capacity();
        let npts = t.rel_point.len();
        Cutter {
            params,
            pending: crate::fixed::FixedDeque::with_capacity(PENDING_FACES),
            queue: refine::Queue::new(t.max_level, ecap),
            dirty: FixedVec::with_capacity(ecap),
            is_dirty: vec![false; ecap],
            touched_points: FixedVec::with_capacity(npts),
            point_stamp: vec![0; npts],
            stamp: 0,
            momentum: edit::MomentumLedger {
                vertices: FixedVec::with_capacity(vcap),
                stamp: vec![0; vcap + 1],
                epoch: 0,
                before: [0.0; 3],
            },
            scratch: refine::Scratch::new(ecap),
            sweep_batch: 0,
            blade_prev: [None; crate::model::TOOL_CAPACITY],
            blade_hits: FixedVec::with_capacity(BLADE_HITS),
            mean_round: vec![0; ecap],
            mean_u: vec![[0.0; 3]; ecap],
            sweep_round: 0,
            tile_round: vec![0; tissue.model.tiles.len()],
            tile_ranges: vec![[[0.0; 3]; 2]; tissue.model.tiles.len()],
            range_round: 0,
            totals: Default::default(),
            stopped: false,
        }
    }

    /// The tunables in force.
    pub fn params(&self) -> &CutParams {
        &self.params
    }

    /// Changes the tunables.
    pub fn set_params(&mut self, params: CutParams) {
        self.params = params;
    }

    /// Totals since the start.
    pub fn totals(&self) -> &CutTotals {
        &self.totals
    }

    /// Elements waiting for reconstruction.
    pub fn queue_len(&self) -> usize {
        self.queue.len()
    }

    /// Faces found crossed or torn and waiting to be released.
    pub fn pending_faces(&self) -> usize {
        self.pending.len()
    }

    /// Elements waiting for reconstruction, per level (index = level).
    pub fn queue_by_level(&self) -> impl Iterator<Item = usize> + '_ {
        self.queue.by_level()
    }

    /// True when the cutter has stopped for want of room.
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Phase (b)'s finding, after the tick's last model step: tearing on
    /// the forces in `ws` and the blade's sweep. The faces found wait in
    /// a queue (see [`Cutter::pending_faces`]) for [`Cutter::release`]; a
    /// real-time loop looks at its clock in between. Allocates nothing.
    pub fn separate(
        &mut self,
        tissue: &mut Tissue,
        ws: &Workspace,
        tool: Option<(&Tool, ToolMode)>,
    ) -> CutReport {
        self.find(tissue, ws, &[tool.map(|(t, m)| (*t, m))])
    }

    /// [`Cutter::separate`] with several tools, by id (at most
    /// `model::TOOL_CAPACITY`): every blade among them cuts along its own
    /// path since the last tick. Allocates nothing.
    pub fn separate_tools(
        &mut self,
        tissue: &mut Tissue,
        ws: &Workspace,
        tools: &[Option<(Tool, ToolMode)>],
    ) -> CutReport {
        self.find(tissue, ws, tools)
    }

    /// Phase (b)'s releasing: up to `faces` of the waiting faces, oldest
    /// first (`u32::MAX`: all), with vertex release where they were
    /// released, added to this tick's report `c`. Allocates nothing.
    pub fn release(&mut self, tissue: &mut Tissue, faces: u32, c: &mut CutReport) {
        self.release_faces(tissue, faces, c);
    }

    /// The second half of phase (b): one reconstruction cycle within
    /// `budget` (its time, when given, counted on `clock` from `t0`), added
    /// to this tick's report `c`. Ends the cutter's tick. Allocates
    /// nothing.
    pub fn reconstruct(
        &mut self,
        tissue: &mut Tissue,
        clock: &mut impl PhaseClock,
        t0: u64,
        budget: Budget,
        c: &mut CutReport,
    ) {
        self.refine(tissue, clock, t0, budget, c);
        self.totals.ticks += 1;
        self.totals.ops += c.ops as u64;
        self.totals.max_tick_ops = self.totals.max_tick_ops.max(c.ops);
        let t = &self.totals;
        tissue.topology.changes = t.separations + t.splits + t.ops;
    }

    /// Records that `full` ran out and stops.
    pub(crate) fn out_of_room(&mut self, full: Full, c: &mut CutReport) {
        c.full = Some(full);
        self.totals.capacity_events += 1;
        if self.totals.first_full.is_none() {
            self.totals.first_full = Some(CapacityEvent {
                tick: self.totals.ticks,
                full,
            });
        }
        self.stopped = true;
    }

    /// Whether one more operation surely fits; records the event if not.
    pub(crate) fn room_for_one(&mut self, t: &Topology, model: &Model, c: &mut CutReport) -> bool {
        if self.stopped {
            return false;
        }
        let full = if model.vertex_capacity() - model.vertex_count() < HEADROOM_VERTICES {
            Some(Full::Vertices)
        } else if !model.has_room(HEADROOM_LIST)
            || t.vpool.room() < HEADROOM_LIST
            || t.level.room() < 16
        {
            Some(Full::Elements)
        } else {
            None
        };
        match full {
            Some(f) => {
                self.out_of_room(f, c);
                false
            }
            None => true,
        }
    }

    /// Starts a round of [`Cutter::first_visit`].
    pub(crate) fn new_visit_round(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.point_stamp.fill(0);
            self.stamp = 1;
        }
    }

    /// True the first time lattice point `i` is visited this round.
    pub(crate) fn first_visit(&mut self, i: usize) -> bool {
        let first = self.point_stamp[i] != self.stamp;
        self.point_stamp[i] = self.stamp;
        first
    }
}
