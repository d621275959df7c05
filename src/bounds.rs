//! Allowed ranges of the values that scene files, trajectory files, the
//! command line and recordings share, and of every count that sizes
//! memory or a run's work: written once, checked before anything is
//! allocated. `docs/config.md` lists them.
//!
//! Whole numbers are `(lo, hi)`, inclusive; reals are `(lo, lo excluded,
//! hi)`, as the scene checks (`config`) take them. A foundation beside
//! `volume`: the file (`config`), the recordings (`rt::record`) and the
//! command line (`cli`) all check against these.

/// A whole-number range `lo..=hi`.
pub type Ints = (i64, i64);
/// A real range: `(lo, lo excluded, hi)`, `hi` included.
pub type Reals = (f64, bool, f64);

/// The loop's rate, Hz (`realtime.rate_hz`, `--rate`, a recording's
/// `rate_hz`).
pub const RATE_HZ: Reals = (0.0, true, 100_000.0);
/// Simulated seconds per second (`realtime.time_scale`, `--time-scale`,
/// a recording's `time_scale`).
pub const TIME_SCALE: Reals = (0.0, true, 1000.0);
/// Model steps per tick (`realtime.min_substeps`/`max_substeps`,
/// `--substeps`, a recording's `t` lines).
pub const SUBSTEPS: Ints = (1, 64);
/// Reconstruction operations per tick (`cutting.budget_ops`, `grm cut
/// --budget`, a recording's `t` lines). `grm cut` keeps a histogram of
/// this many entries.
pub const BUDGET_OPS: Ints = (1, 1_000_000);
/// A trajectory keyframe's time, s: an hour, 3.6 million ticks at 1 kHz.
pub const TRAJECTORY_SECONDS: Reals = (0.0, false, 3600.0);
/// Ticks of one run (`grm run --ticks`, or `--seconds` and the
/// trajectory's length times the rate; `grm cut`'s ticks with the tool
/// and its `--drain-limit`): about 28 hours at 1 kHz.
pub const RUN_TICKS: Ints = (1, 100_000_000);
/// `grm cut --drain-limit`, ticks.
pub const DRAIN_TICKS: Ints = (0, RUN_TICKS.1);
/// `grm bench --steps` and `--block`.
pub const BENCH_STEPS: Ints = (1, 10_000_000);
/// `grm run --snapshot-every`, ticks (0: no snapshots).
pub const SNAPSHOT_EVERY: Ints = (0, 1_000_000);
/// `grm run --topology-chunk`, voxels per tick (0: no topology service):
/// at most a whole grid's worth.
pub const TOPOLOGY_CHUNK: Ints = (0, crate::volume::MAX_VOXELS as i64);

/// Each axis of gravity, m/s² (`model.gravity`, a recording's `gravity`).
pub const GRAVITY: Reals = (-1000.0, false, 1000.0);
/// A tool's radius and half length, metres, as a recording gives them:
/// the most a scene allows (1e7 voxels of at most 1 m; trajectory files
/// keep theirs within 1 km).
pub const TOOL_RADIUS_M: Reals = (0.0, true, 1e7);
pub const TOOL_HALF_LENGTH_M: Reals = (0.0, false, 1e7);

/// A bound as people write it: `1000`, `0.5`, `1e-6`, `1e9`.
pub(crate) fn num(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e5).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Whether `v` is in the whole-number range `r`.
pub fn holds(r: Ints, v: u64) -> bool {
    i64::try_from(v).is_ok_and(|v| (r.0..=r.1).contains(&v))
}

/// Whether `v` is in the real range `r` (and finite).
pub fn holds_real((lo, open, hi): Reals, v: f64) -> bool {
    let above = if open { v > lo } else { v >= lo };
    v.is_finite() && above && v <= hi
}

/// How a whole-number range is said: `1..=1000000`.
pub fn said(r: Ints) -> String {
    format!("{}..={}", r.0, r.1)
}

/// How a real range is said: `(0, 1e5]`.
pub fn said_real((lo, open, hi): Reals) -> String {
    let left = if open { "(" } else { "[" };
    format!("{left}{}, {}]", num(lo), num(hi))
}

/// A command-line flag's whole number, or an error naming the flag and
/// its range.
pub fn flag(name: &str, v: u64, r: Ints) -> anyhow::Result<u64> {
    anyhow::ensure!(holds(r, v), "{name} must be in {}, got {v}", said(r));
    Ok(v)
}

/// A command-line flag's real number, or an error naming the flag and
/// its range.
pub fn flag_real(name: &str, v: f64, r: Reals) -> anyhow::Result<f64> {
    anyhow::ensure!(
        holds_real(r, v),
        "{name} must be in {}, got {v}",
        said_real(r)
    );
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hold_their_ends_and_refuse_beyond() {
        assert!(holds(BUDGET_OPS, 1) && holds(BUDGET_OPS, 1_000_000));
        assert!(!holds(BUDGET_OPS, 0) && !holds(BUDGET_OPS, u32::MAX as u64));
        assert!(!holds(RUN_TICKS, u64::MAX));
        assert!(holds_real(RATE_HZ, 1e5) && !holds_real(RATE_HZ, 0.0));
        assert!(holds_real(TRAJECTORY_SECONDS, 0.0) && !holds_real(TRAJECTORY_SECONDS, 1e7));
        assert!(!holds_real(TIME_SCALE, f64::NAN));
        let e = flag("--budget", 4_294_967_295, BUDGET_OPS).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--budget must be in 1..=1000000, got 4294967295"
        );
        assert_eq!(said_real(RATE_HZ), "(0, 1e5]");
    }
}
