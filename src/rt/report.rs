//! The run's report: what `grm run --report` writes (keys in
//! `docs/realtime.md`).

use serde::Serialize;

use super::sim::Sim;

/// Tick times, µs.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TickUs {
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
    pub mean: f64,
}

/// Mean time per tick of each part, µs.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PhasesUs {
    pub input: f64,
    pub elastic: f64,
    pub reconstruction: f64,
    pub summation: f64,
    pub update: f64,
    pub collision: f64,
    pub publish: f64,
}

/// What the thread was granted.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Scheduling {
    /// The CPU the loop's thread is pinned to, if pinning worked.
    pub pinned_cpu: Option<usize>,
    /// `"SCHED_FIFO"` or `"SCHED_OTHER"`.
    pub policy: String,
    /// The SCHED_FIFO priority, when granted.
    pub priority: Option<i32>,
    /// Whether `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
    /// The one line printed at start-up.
    pub summary: String,
}

/// Per unit of work, ns, as measured (`sum of phase time / sum of work`):
/// the units of the cost table, to calibrate it.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct CostsMeasured {
    pub elastic_ns: f64,
    pub summation_ns: f64,
    pub update_ns: f64,
    pub collision_ns: f64,
    pub separation_ns_per_tick: f64,
    /// Separation time per level-0 lane screened for tearing (the blade
    /// and the releases included).
    pub screen_ns: f64,
    /// Faces released, level-0 lanes screened and voxels swept by the
    /// blade, per tick.
    pub released_per_tick: f64,
    pub screened_per_tick: f64,
    pub swept_per_tick: f64,
    pub reconstruction_ns: f64,
    pub publish_ns: f64,
    pub input_ns: f64,
}

/// The cut model's invariants ([`crate::cut::Check`]), checked from scratch
/// after the run, off the loop's thread.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct InvariantsReport {
    /// Every invariant that applies holds (the last two of
    /// [`crate::cut::Check::named`] apply once the queue has drained).
    pub hold: bool,
    /// The names of those that fail.
    pub failed: Vec<&'static str>,
    /// Each invariant's result, and the mass error.
    pub check: crate::cut::Check,
}

/// The report of a run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Report {
    pub scene: String,
    /// `"grm"` or `"voxel"`.
    pub model: String,
    /// `"real"` or `"virtual"`.
    pub clock: String,
    pub rate_hz: f64,
    /// Simulated seconds per second of the clock.
    pub time_scale: f64,
    pub budget_us: f64,
    pub period_us: f64,
    pub ticks: u64,
    /// Ticks whose work ended more than the budget after their scheduled
    /// start.
    pub deadline_misses: u64,
    /// Periods skipped after overruns (never made up).
    pub skipped_periods: u64,
    /// Time from the first tick's start to the last one's end, s.
    pub seconds: f64,
    pub tick_us: TickUs,
    pub phases_us: PhasesUs,
    pub substeps_min: u32,
    pub substeps_max: u32,
    pub substeps_mean: f64,
    pub elements_start: usize,
    pub elements_end: usize,
    pub vertices_start: usize,
    pub vertices_end: usize,
    /// Voxel faces released (tearing and the blade).
    pub separations: u64,
    /// Vertex copies made by vertex release.
    pub splits: u64,
    pub reconstruction_ops: u64,
    pub queue_end: usize,
    /// Faces found but not yet released at the end.
    pub pending_faces_end: usize,
    pub max_queue: u32,
    pub capacity_events: u64,
    /// Poses taken; rejected as non-finite or not of unit rotation;
    /// rejected as jumps faster than `max_tool_speed`; and times a tool
    /// was parked for want of poses (`pose_timeout_ms`); all tools'.
    pub poses: u64,
    pub rejected_poses: u64,
    pub too_fast_poses: u64,
    /// Poses refused for naming a tool id the scene lacks.
    pub unknown_tool_poses: u64,
    pub parked: u64,
    pub commands: u64,
    /// Commands refused: a blade for a tool with no edge (a sphere), or a
    /// mode for a tool id the scene lacks.
    pub refused_commands: u64,
    /// Events the recorder could not take (a recording with any is not
    /// replayable).
    pub record_dropped: u64,
    /// [`crate::model::State::hash`] at the end, 16 hex digits.
    pub state_hash: String,
    /// Threads each model step ran on, the loop's included
    /// (`realtime.threads`, `--threads`).
    pub threads: usize,
    pub scheduling: Scheduling,
    pub costs_measured: CostsMeasured,
    /// What tool 0's virtual coupling did: its passivity controller, its
    /// clamp and its ramps (`null` without `tool.coupling`).
    pub coupling: Option<super::CouplingTotals>,
    /// What the start-up fit measured and chose (`null` with
    /// `realtime.fit: Off`; `src/rt/fit.rs`).
    pub fit: Option<super::FitReport>,
    /// The start-up warning when the material cannot be held at the rate
    /// within the budget, with what would hold it (`null` when it can:
    /// [`Sim::material_warning`]).
    pub material_warning: Option<String>,
    /// What the shared-memory ports did (`null` without them).
    pub ipc: Option<super::OutletCounts>,
    /// The invariants at the end (`null` until [`Sim::invariants`] has
    /// been asked: `rt::run` and `rt::replay` do, after the loop).
    pub invariants: Option<InvariantsReport>,
}

impl Sim {
    /// Checks every invariant of the cut model from scratch. It walks every
    /// voxel and lattice point and allocates: never inside a tick.
    pub fn invariants(&self) -> InvariantsReport {
        let check = crate::cut::check(&self.tissue);
        let drained = self.pipeline.cutter.queue_len() == 0;
        InvariantsReport {
            hold: check.holds(drained),
            failed: check.failed(drained),
            check,
        }
    }

    /// The report of the ticks so far.
    pub fn report(&self, scheduling: Scheduling) -> Report {
        let t = &self.totals;
        let us = |ns: u64| ns as f64 / 1e3;
        let per_tick = |ns: u64| {
            if t.ticks == 0 {
                0.0
            } else {
                ns as f64 / 1e3 / t.ticks as f64
            }
        };
        let per = |x: u64, n: u64| if n == 0 { 0.0 } else { x as f64 / n as f64 };
        let h = &self.hist;
        let ct = self.pipeline.cutter.totals();
        Report {
            scene: self.scene_name.clone(),
            model: if self.voxel_model { "voxel" } else { "grm" }.into(),
            clock: if self.clock_is_virtual() {
                "virtual"
            } else {
                "real"
            }
            .into(),
            rate_hz: self.params.rate_hz,
            time_scale: self.params.time_scale,
            budget_us: us(self.params.budget_ns()),
            period_us: us(self.params.period_ns()),
            ticks: t.ticks,
            deadline_misses: t.misses,
            skipped_periods: t.skipped,
            seconds: t.end_ns as f64 * 1e-9,
            tick_us: TickUs {
                p50: us(h.quantile(0.5)),
                p90: us(h.quantile(0.9)),
                p99: us(h.quantile(0.99)),
                p999: us(h.quantile(0.999)),
                max: us(h.max()),
                mean: h.mean() / 1e3,
            },
            phases_us: PhasesUs {
                input: per_tick(t.input_ns),
                elastic: per_tick(t.ns.elastic),
                reconstruction: per_tick(t.ns.reconstruction),
                summation: per_tick(t.ns.summation),
                update: per_tick(t.ns.update),
                collision: per_tick(t.ns.collision),
                publish: per_tick(t.publish_ns),
            },
            substeps_min: if t.ticks == 0 { 0 } else { t.substeps_min },
            substeps_max: t.substeps_max,
            substeps_mean: per(t.substeps, t.ticks),
            elements_start: self.elements_start,
            elements_end: self.tissue.element_count(),
            vertices_start: self.vertices_start,
            vertices_end: self.tissue.vertex_count(),
            separations: ct.separations,
            splits: ct.splits,
            reconstruction_ops: ct.ops,
            queue_end: self.pipeline.cutter.queue_len(),
            pending_faces_end: self.pipeline.cutter.pending_faces(),
            max_queue: t.max_queue,
            capacity_events: ct.capacity_events,
            poses: t.poses,
            rejected_poses: t.rejected_poses,
            too_fast_poses: t.too_fast_poses,
            unknown_tool_poses: t.unknown_tool_poses,
            parked: t.parked,
            commands: t.commands,
            refused_commands: t.refused_commands,
            record_dropped: t.record_dropped,
            state_hash: format!("{:016x}", self.state_hash()),
            threads: self.threads(),
            scheduling,
            coupling: self.coupling().map(|c| c.totals),
            fit: self.fit.clone(),
            material_warning: self.material_warning(),
            ipc: self.outlet_counts,
            invariants: None,
            costs_measured: CostsMeasured {
                elastic_ns: per(t.ns.elastic, t.work.elastic),
                summation_ns: per(t.ns.summation, t.work.summation),
                update_ns: per(t.ns.update, t.work.update),
                collision_ns: per(t.ns.collision, t.work.collision),
                separation_ns_per_tick: per(t.separation_ns, t.ticks),
                screen_ns: per(t.separation_ns, t.screened),
                released_per_tick: per(t.released, t.ticks),
                screened_per_tick: per(t.screened, t.ticks),
                swept_per_tick: per(t.swept, t.ticks),
                reconstruction_ns: per(t.ns.reconstruction.saturating_sub(t.separation_ns), ct.ops),
                publish_ns: per(t.publish_ns, t.ticks),
                input_ns: per(t.input_ns, t.ticks),
            },
        }
    }
}
