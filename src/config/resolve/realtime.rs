//! The `realtime` section: the loop's rate, budget shares, substeps and
//! the virtual clock's costs.

use super::super::check::{Ctx, P};
use super::super::error::ConfigError;
use super::super::raw::RealtimeFile;
use crate::bounds::{self, Ints, Reals};

/// `budget_share` and `reconstruction_share`: a part of the period.
const SHARE: Reals = Reals::above(0.0, 1.0);
/// `max_tool_speed`, m/s.
const TOOL_SPEED: Reals = Reals::above(0.0, 1e4);
/// `pose_timeout_ms`.
const POSE_TIMEOUT_MS: Reals = Reals::closed(0.0, 1e7);
/// `min_faces` and `min_operations`, per tick.
const MIN_PER_TICK: Ints = Ints::ints(0, 1_000_000);
/// `spin_us`.
const SPIN_US: Reals = Reals::closed(0.0, 1e5);
/// Each of `costs`, ns.
const COST_NS: Reals = Reals::closed(0.0, 1e9);

pub(super) fn rt_params(
    ctx: &Ctx,
    p: &P,
    r: &RealtimeFile,
    timestep: f64,
) -> Result<crate::rt::RtParams, ConfigError> {
    // Without a rate, one tick per model step: checked the same way.
    let rate_hz = ctx.range(
        &p.k("rate_hz"),
        r.rate_hz.unwrap_or(1.0 / timestep),
        bounds::RATE_HZ,
        "the rate (Hz; without one, 1 / model.timestep)",
    )?;
    let time_scale = ctx.range(
        &p.k("time_scale"),
        r.time_scale,
        bounds::TIME_SCALE,
        "the time scale",
    )?;
    let share = |key: &str, v: f64, what: &str| ctx.range(&p.k(key), v, SHARE, what);
    let budget_share = share("budget_share", r.budget_share, "the budget share")?;
    let reconstruction_share = share(
        "reconstruction_share",
        r.reconstruction_share,
        "the reconstruction share",
    )?;
    let min_substeps = ctx.int(
        &p.k("min_substeps"),
        r.min_substeps,
        bounds::SUBSTEPS,
        "the fewest substeps",
    )? as u32;
    let max_substeps = ctx.int(
        &p.k("max_substeps"),
        r.max_substeps.unwrap_or(min_substeps as i64),
        Ints::ints(min_substeps as i64, bounds::SUBSTEPS.hi),
        "the most substeps (at least min_substeps)",
    )? as u32;
    let max_tool_speed = ctx.range(
        &p.k("max_tool_speed"),
        r.max_tool_speed,
        TOOL_SPEED,
        "the tool's top speed (m/s)",
    )?;
    let pose_timeout_ms = ctx.range(
        &p.k("pose_timeout_ms"),
        r.pose_timeout_ms,
        POSE_TIMEOUT_MS,
        "the pose timeout (ms)",
    )?;
    let min_faces = ctx.int(
        &p.k("min_faces"),
        r.min_faces,
        MIN_PER_TICK,
        "the fewest faces per tick",
    )? as u32;
    let min_operations = ctx.int(
        &p.k("min_operations"),
        r.min_operations,
        MIN_PER_TICK,
        "the fewest operations per tick",
    )? as u32;
    let spin_us = ctx.range(&p.k("spin_us"), r.spin_us, SPIN_US, "the spin (µs)")?;
    let threads = match r.threads {
        Some(n) => ctx.int(&p.k("threads"), n, bounds::THREADS, "the thread count")? as usize,
        None => crate::model::allowed_cpus().len(),
    };
    let costs = r.costs;
    for (key, v) in costs.entries() {
        ctx.range(&p.k("costs").k(key), v, COST_NS, "a cost (ns)")?;
    }
    Ok(crate::rt::RtParams {
        rate_hz,
        time_scale,
        budget_share,
        reconstruction_share,
        min_substeps,
        max_substeps,
        max_tool_speed,
        pose_timeout_ns: (pose_timeout_ms * 1e6).round() as u64,
        min_faces,
        min_operations,
        spin_ns: (spin_us * 1e3).round() as u64,
        threads,
        fit: r.fit,
        costs,
        coupling: None,
    })
}
