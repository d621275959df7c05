//! The real-time loop: a dedicated thread steps the model at a fixed
//! rate under a deadline budget, cutting and reconstructing within what
//! the budget leaves, with per-tick stats, a virtual clock for
//! deterministic deadline accounting, and record and replay.
//!
//! # The RT contract
//!
//! What a tick ([`Sim::tick`]) may and may not do. Every rule is what a
//! haptic loop needs to hold its rate; the tests named check them.
//!
//! 1. **No allocation, no free.** Every buffer — the tissue's room for
//!    topology change (its topology's and model's), the cutter's queues
//!    and scratch, the grasp's held vertices, the stats ring,
//!    the histogram, the channels — is reserved when the [`Sim`] is made.
//!    Topology change takes its room from [`crate::fixed::FixedVec`]s and
//!    [`crate::fixed::FixedDeque`]s: a push past the room is an error
//!    value (a counted capacity event), never a reallocation.
//!    `tests/step_allocates_nothing.rs` runs ticks that press, cut,
//!    separate and reconstruct under a counting global allocator and
//!    fails on any allocation, free or reallocation;
//!    `tests/capacity_exhausted_inside_ticks.rs` does the same with
//!    ticks that run out of the reserved room and keep going.
//! 2. **No waiting on anyone.** Inputs arrive on bounded crossbeam
//!    channels that the tick only `try_recv`s; the newest pose wins. The
//!    recorder's channel is `try_send`: a full one drops the event and
//!    counts it (`record_dropped`), and a recording with drops is refused
//!    by replay. No locks, no I/O, no system calls but the clock. An
//!    [`Outlet`]'s `poll` and `publish` run inside the tick under the same
//!    rules: the shared-memory ports (`grm::ipc::Ports`, a layer above;
//!    the CLI hands them in through [`RunOptions::outlet`]) receive on
//!    the loop's thread and hand what they send to a publisher thread
//!    (`tests/step_allocates_nothing.rs` counts those ticks too). The one
//!    exception: when a process attaches, or a tracker's connection is
//!    nudged (`docs/ipc.md`), iceoryx2 allocates for the new connection on
//!    the thread that receives, the loop's. And the ports wake their
//!    publisher thread once per tick (`Thread::unpark`: no allocation or
//!    lock; one futex wake when that thread is parked).
//! 3. **Absolute deadlines.** Tick `k` is scheduled at a multiple of the
//!    period from the start (`CLOCK_MONOTONIC`); the thread sleeps to
//!    `start − spin` with `clock_nanosleep(TIMER_ABSTIME)` and spins the
//!    rest. A tick misses its deadline when its work ends more than the
//!    budget after its scheduled start (wake-up lateness included).
//! 4. **Overruns skip, never burst.** A tick that runs past its period
//!    puts the next one at the next period boundary after its end; the
//!    periods in between are counted as skipped, not made up.
//! 5. **The fixed work is never cut; reconstruction gets what is left.**
//!    The [`plan::Planner`] takes at least one model step, more when the
//!    budget allows (`max_substeps`), and gives reconstruction the
//!    operations that fit in the rest, from costs it measures as it runs;
//!    on the real clock the cycle also stops on time. The tick's phases
//!    run in `cut::Pipeline::tick`, which asks the loop's plan
//!    (`tick_plan.rs`) phase by phase and tells it what each cost.
//! 6. **Deterministic on the virtual clock.** There, time advances only
//!    by the cost table's charges ([`Costs`]), so the planner's decisions
//!    and the miss count are a function of the scene and the inputs.
//! 7. **Replayable.** With a recorder, every input consumed and every
//!    decision taken is written with its tick index; [`replay`] steps a
//!    new model through them to the same state hash.
//!
//! Start-up (building the model, fitting it to the machine — `fit.rs`,
//! `realtime.fit` —, reserving, pinning, `mlockall`) and the end (the
//! report) are outside the contract.

mod clock;
mod coupling;
mod error;
mod fit;
pub mod hdr_log;
mod input;
mod intake;
mod params;
pub mod plan;
pub mod record;
mod report;
mod run;
mod setup;
mod sim;
pub mod stats;
mod tick_plan;
mod totals;

pub use crate::model::TOOL_CAPACITY;
pub use clock::{RunClock, monotonic_ns};
pub use coupling::{Coupling, CouplingParams, CouplingTotals, LATENCY_CAPACITY};
pub use error::{OutletError, ReplayError, RunError, SimError, ToolShapeError};
pub use fit::{FIT_MARGIN, Fit, FitReport, FitTrial, HELD_SHARE, VOXEL_LADDER};
pub use input::{
    COMMAND_CAPACITY, Command, Controls, Inputs, POSE_CAPACITY, Pose, UNIT_TOLERANCE, channels,
};
pub use params::{Costs, RtParams};
pub use report::{InvariantsReport, Report, Scheduling};
pub use run::{FIFO_PRIORITY, RunOptions, apply_scheduling, cpu_count, pin_to_cpus, replay, run};
pub use setup::{Script, SimScene, ToolSpec};
pub use sim::{RING_TICKS, Sim, SimOptions};
pub use totals::Progress;

/// What a tick hands to whatever publishes it ([`Outlet::publish`]).
pub struct TickOut<'a> {
    /// This tick's record (its publish time, total and miss are not known
    /// yet).
    pub record: &'a stats::TickRecord,
    /// The previous tick's record, complete.
    pub previous: Option<&'a stats::TickRecord>,
    /// What tool 0's device gets: the tissue's reaction on the tool, or
    /// with a coupling (`tool.coupling`) the coupling's force, its torque
    /// the tissue's.
    pub feedback: &'a crate::model::Feedback,
    pub model: &'a crate::model::Model,
    pub state: &'a crate::model::State,
    pub topology: &'a crate::tissue::Topology,
    /// Tool 0 as it took part in the tick, and its mode.
    pub tool: Option<(crate::model::Tool, crate::cut::ToolMode)>,
    /// Every tool of the scene by id (tool 0 first), as it took part in
    /// the tick (`None`: it took none: off, parked or without a pose yet).
    pub tools: &'a [Option<(crate::model::Tool, crate::cut::ToolMode)>],
    /// What each tool's device gets, by id (`feedback` is the first).
    pub feedbacks: &'a [crate::model::Feedback],
}

/// Where a tick's inputs come from and its results go, besides the
/// channels: shared memory (`grm::ipc::Ports`, which implements this
/// trait a layer above), or nothing (`()`). `poll` and `publish` are
/// inside the tick and timed with it: they must not allocate or wait.
pub trait Outlet {
    /// Before the tick takes its inputs: bring what arrived into the
    /// loop's channels.
    fn poll(&mut self, _controls: &Controls) {}
    /// While the tick publishes.
    fn publish(&mut self, _out: &TickOut<'_>) {}
    /// Messages taken so far whose command is not one of the loop's
    /// (read after each tick, for the progress counters).
    fn unknown_commands(&self) -> u64 {
        0
    }
    /// After the last tick, outside the contract: send what is left (the
    /// last tick's record, complete), stop, and say what the outlet did
    /// (`None`: nothing to report).
    fn finish(
        &mut self,
        _last: Option<&stats::TickRecord>,
    ) -> Result<Option<OutletCounts>, OutletError> {
        Ok(None)
    }
}

impl Outlet for () {}

/// Makes a run's outlet on the loop's own thread, from the loop as made
/// (shared-memory ports may not cross threads). [`run`] calls it before
/// the first tick; an error ([`OutletError::Make`]) ends the run before
/// it starts.
pub type MakeOutlet = Box<dyn FnOnce(&Sim) -> Result<Box<dyn Outlet>, OutletError> + Send>;

/// What an outlet did, for the report's `ipc` key (the shared-memory
/// ports fill it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct OutletCounts {
    pub poses: u64,
    pub commands: u64,
    /// Control messages whose command is not one of the loop's.
    pub unknown_commands: u64,
    pub published: u64,
    /// Samples not sent (the channel to the publisher thread full, no free
    /// snapshot buffer, no sample to loan) and commands the loop's channel
    /// could not take.
    pub dropped: u64,
    pub snapshots: u64,
    /// Topologies published.
    pub topologies: u64,
    /// Receives on the pose and control services that failed (the
    /// loop's side of a connection to a new client could not be made, or
    /// a connection broke); that tick takes nothing more from the service.
    pub receive_errors: u64,
    /// Elements and voxels the topology passes gathered.
    pub topology_work: u64,
}

/// Which clock a run keeps time on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ClockKind {
    /// Monotonic wall time; the loop sleeps and spins to its deadlines.
    #[default]
    Real,
    /// Time advances only by the cost table's charges; nothing sleeps.
    Virtual,
}

impl ClockKind {
    pub fn name(&self) -> &'static str {
        match self {
            ClockKind::Real => "real",
            ClockKind::Virtual => "virtual",
        }
    }
}
