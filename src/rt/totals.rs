//! What the loop counts: the sums over the run, and the counters another
//! thread may read while it runs.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64};

use crate::model::Phases;

/// Counters another thread may read while the loop runs.
#[derive(Debug, Default)]
pub struct Progress {
    pub ticks: AtomicU64,
    pub misses: AtomicU64,
    /// Poses rejected as bad (non-finite, not a unit rotation), as jumps,
    /// and times the tool was parked for want of poses.
    pub bad_poses: AtomicU64,
    pub jumps: AtomicU64,
    pub parked: AtomicU64,
    /// Control messages from shared memory whose command is not one of
    /// the loop's.
    pub unknown_commands: AtomicU64,
    pub elements: AtomicU32,
    pub queue: AtomicU32,
    pub done: AtomicBool,
}

/// Sums over the run.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Totals {
    pub ticks: u64,
    pub misses: u64,
    pub skipped: u64,
    pub ns: Phases,
    pub work: Phases,
    pub input_ns: u64,
    pub publish_ns: u64,
    pub separation_ns: u64,
    pub screened: u64,
    pub swept: u64,
    pub released: u64,
    pub substeps: u64,
    pub substeps_min: u32,
    pub substeps_max: u32,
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
    pub record_dropped: u64,
    pub max_queue: u32,
    pub end_ns: u64,
}
