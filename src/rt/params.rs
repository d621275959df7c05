//! The loop's tunables (the scene's `realtime` key) and the virtual
//! clock's cost table, with their defaults.

/// What each unit of work costs on the virtual clock, ns. The defaults
/// were measured on the reference machine (a 2-vCPU Xeon VM) by
/// `grm run … --clock real`, whose report gives `costs_measured` in the
/// same units; `docs/realtime.md` has the command.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Costs")]
pub struct Costs {
    /// Fixed cost of a tick (inputs, planning, bookkeeping).
    pub tick_ns: f64,
    /// Per element lane of phase (a), elastic forces.
    pub elastic_ns: f64,
    /// Per element-vertex term of phase (c), summation.
    pub summation_ns: f64,
    /// Per vertex of phase (d), the update.
    pub update_ns: f64,
    /// Per vertex tested against the tool in phase (e), collision.
    pub collision_ns: f64,
    /// Per level-0 lane screened for tearing.
    pub screen_ns: f64,
    /// Per tissue voxel the blade's sweep examines.
    pub blade_ns: f64,
    /// Per voxel face released (tearing or blade), vertex release included.
    pub release_ns: f64,
    /// Per reconstruction operation.
    pub reconstruction_ns: f64,
    /// Per element lane, when the substep count (so the time step) changes.
    pub retime_ns: f64,
    /// Per tick, publishing its record (with shared memory, the topology
    /// pass's chunk is not charged: when a pass runs depends on when the
    /// publisher thread gives a buffer back, and the virtual clock depends
    /// on nothing but the loop's own work).
    pub publish_ns: f64,
}

impl Default for Costs {
    fn default() -> Self {
        Self {
            tick_ns: 1_800.0,
            elastic_ns: 25.0,
            summation_ns: 1.3,
            update_ns: 2.4,
            collision_ns: 10.0,
            screen_ns: 8.0,
            blade_ns: 80.0,
            release_ns: 7_000.0,
            reconstruction_ns: 30_000.0,
            retime_ns: 3.0,
            publish_ns: 300.0,
        }
    }
}

impl Costs {
    /// Every entry with its key in the scene file (for checking).
    pub fn entries(&self) -> [(&'static str, f64); 11] {
        [
            ("tick_ns", self.tick_ns),
            ("elastic_ns", self.elastic_ns),
            ("summation_ns", self.summation_ns),
            ("update_ns", self.update_ns),
            ("collision_ns", self.collision_ns),
            ("screen_ns", self.screen_ns),
            ("blade_ns", self.blade_ns),
            ("release_ns", self.release_ns),
            ("reconstruction_ns", self.reconstruction_ns),
            ("retime_ns", self.retime_ns),
            ("publish_ns", self.publish_ns),
        ]
    }
}

/// Tunables of the real-time loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RtParams {
    /// Ticks per second (default: `1 / model.timestep`, so 1000).
    pub rate_hz: f64,
    /// Simulated seconds per second of the run's clock (default: `1`,
    /// real time). Each tick advances the model by `time_scale /
    /// rate_hz`, in `substeps` steps; a scene too large for real time
    /// can run its loop at half speed (`0.5`) and keep its time step.
    pub time_scale: f64,
    /// The tick's budget as a share of its period (default: `0.8`): a
    /// tick whose work ends later than `budget_share / rate_hz` after
    /// its scheduled start misses its deadline. The rest of the period
    /// is headroom for wake-up jitter and the other processes.
    pub budget_share: f64,
    /// Share of the budget that extra substeps leave to phase (b) while
    /// reconstruction has work or the tool is a blade (default: `0.25`).
    pub reconstruction_share: f64,
    /// Fewest model steps per tick (default: `1`): the fixed work.
    pub min_substeps: u32,
    /// Most model steps per tick (default: `1`); each is `1 / (rate_hz ·
    /// substeps)` long. More than `min_substeps` are taken when the
    /// budget allows.
    pub max_substeps: u32,
    /// Faces released and reconstruction operations done by a tick that
    /// is already past its budget when it gets to them (defaults: `16`
    /// and `0`), so that an overloaded loop's cuts still show. A tick
    /// within its budget never goes over it for them. Refining waits by
    /// default: it adds elements, so work, to a loop already overloaded.
    pub min_faces: u32,
    pub min_operations: u32,
    /// Fastest a tool may move between two poses, m/s (default: `2`): a
    /// pose further from the last one is rejected as a jump.
    pub max_tool_speed: f64,
    /// With no pose for this long the tool is parked (taken away until a
    /// pose arrives), ns (default: 250 ms; 0: never).
    pub pose_timeout_ns: u64,
    /// The last part of the wait that is spun rather than slept, ns
    /// (default: 50 µs).
    pub spin_ns: u64,
    /// Threads a model step runs on, the loop's included (default: the
    /// CPUs this process may run on, [`crate::model::allowed_cpus`]). The
    /// results are the same on any number.
    pub threads: usize,
    /// What the loop does about the machine at start-up (default:
    /// [`Fit::Report`](super::Fit::Report): measure a step and say whether
    /// it fits its share of the budget; `src/rt/fit.rs`).
    pub fit: super::Fit,
    /// The virtual clock's cost table.
    pub costs: Costs,
    /// The device's virtual coupling to the tool (the scene's
    /// `tool.coupling`; default: none, the tool is at the device's pose).
    pub coupling: Option<super::CouplingParams>,
}

impl Default for RtParams {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            time_scale: 1.0,
            budget_share: 0.8,
            reconstruction_share: 0.25,
            min_substeps: 1,
            max_substeps: 1,
            max_tool_speed: 2.0,
            pose_timeout_ns: 250_000_000,
            min_faces: 16,
            min_operations: 0,
            spin_ns: 50_000,
            threads: crate::model::allowed_cpus().len(),
            fit: super::Fit::default(),
            costs: Costs::default(),
            coupling: None,
        }
    }
}

impl RtParams {
    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// The model's time step at `substeps` steps per tick, s.
    pub fn timestep(&self, substeps: u32) -> f64 {
        self.time_scale / (self.rate_hz * substeps.max(1) as f64)
    }

    /// The budget, ns.
    pub fn budget_ns(&self) -> u64 {
        (self.budget_share * 1e9 / self.rate_hz).round() as u64
    }
}
