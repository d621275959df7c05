//! What a run leaves: its summary, report and stats, and the exit status
//! its deadline gate and invariants give.

use std::process::ExitCode;

use grm::bounds;
use grm::rt;

use crate::cli::output::OutFile;

/// The deadline gates of a run (`--max-misses`, `--max-miss-share`).
#[derive(Debug, Clone, Copy, Default)]
pub struct MissGate {
    /// Misses allowed (more exceed the gate).
    pub misses: Option<u64>,
    /// Share of the ticks allowed to miss (more exceed the gate).
    pub share: Option<f64>,
}

impl MissGate {
    /// The gates as given, the share checked to be in 0..=1.
    pub fn new(misses: Option<u64>, share: Option<f64>) -> anyhow::Result<MissGate> {
        let share = share
            .map(|f| bounds::Reals::closed(0.0, 1.0).check("--max-miss-share (a fraction)", f))
            .transpose()?;
        Ok(MissGate { misses, share })
    }

    /// What the run exceeded, said as a sentence, if anything.
    pub fn exceeded(&self, r: &rt::Report) -> Option<String> {
        let misses = r.deadline_misses;
        if let Some(n) = self.misses.filter(|&n| misses > n) {
            return Some(format!(
                "{misses} deadline misses, more than --max-misses {n}"
            ));
        }
        let share = misses as f64 / r.ticks.max(1) as f64;
        if let Some(f) = self.share.filter(|&f| share > f) {
            return Some(format!(
                "{misses} deadline misses in {} ticks ({share:.4}), more than --max-miss-share {f}",
                r.ticks
            ));
        }
        None
    }
}

/// Success, or [`crate::cli::EXIT_MISSES`] (said on stderr) when the run
/// exceeded a deadline gate.
pub fn gate_exit(gate: &MissGate, r: &rt::Report) -> ExitCode {
    match gate.exceeded(r) {
        Some(why) => {
            eprintln!("grm: deadline gate exceeded: {why}");
            ExitCode::from(crate::cli::EXIT_MISSES)
        }
        None => ExitCode::SUCCESS,
    }
}

/// Success, or [`crate::cli::EXIT_INVARIANT`] (said on stderr) when the
/// invariants checked after the run fail.
pub fn invariants_exit(r: &rt::Report) -> ExitCode {
    match &r.invariants {
        Some(inv) if !inv.hold => {
            eprintln!(
                "grm: invariants FAIL after the run: {} (mass error {:.2e})",
                inv.failed.join(", "),
                inv.check.mass_error
            );
            ExitCode::from(crate::cli::EXIT_INVARIANT)
        }
        _ => ExitCode::SUCCESS,
    }
}

pub fn print_summary(r: &rt::Report) {
    say!(
        "{} ticks in {:.2} s ({} clock, {} model): {} deadline misses (budget {:.0} µs), {} periods skipped",
        r.ticks,
        r.seconds,
        r.clock,
        r.model,
        r.deadline_misses,
        r.budget_us,
        r.skipped_periods
    );
    let t = &r.tick_us;
    say!(
        "tick µs: p50 {:.1}, p90 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}",
        t.p50,
        t.p90,
        t.p99,
        t.p999,
        t.max
    );
    let p = &r.phases_us;
    say!(
        "mean µs per tick: input {:.1}, (a) elastic {:.1}, (b) reconstruction {:.1}, (c) summation {:.1}, \
         (d) update {:.1}, (e) collision {:.1}, publish {:.1}; substeps {}..{}",
        p.input,
        p.elastic,
        p.reconstruction,
        p.summation,
        p.update,
        p.collision,
        p.publish,
        r.substeps_min,
        r.substeps_max
    );
    say!(
        "elements {} → {}, vertices {} → {}; {} separations, {} splits, {} reconstruction ops, queue {} at the end",
        r.elements_start,
        r.elements_end,
        r.vertices_start,
        r.vertices_end,
        r.separations,
        r.splits,
        r.reconstruction_ops,
        r.queue_end
    );
    if let Some(c) = &r.coupling {
        say!(
            "coupling: the passivity controller damped {} ticks ({:.3e} J taken out), the force was clamped on {}, {} ramps after a park",
            c.damped_ticks,
            c.removed_j,
            c.clamped_ticks,
            c.ramps
        );
    }
    say!("state hash {}", r.state_hash);
    if let Some(inv) = &r.invariants {
        if inv.hold {
            say!("invariants hold (mass error {:.2e})", inv.check.mass_error);
        } else {
            say!("invariants FAIL: {}", inv.failed.join(", "));
        }
    }
}

/// The stats ring as CSV: [`TickRecord::CSV_HEADER`], then one
/// [`TickRecord::csv_fields`] per record, oldest first.
///
/// [`TickRecord::CSV_HEADER`]: grm::rt::stats::TickRecord::CSV_HEADER
/// [`TickRecord::csv_fields`]: grm::rt::stats::TickRecord::csv_fields
pub fn stats_csv(ring: &grm::rt::stats::Ring) -> anyhow::Result<Vec<u8>> {
    use grm::rt::stats::TickRecord;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(TickRecord::CSV_HEADER.split(','))?;
    for r in ring.iter() {
        w.write_record(r.csv_fields())?;
    }
    Ok(w.into_inner().map_err(|e| e.into_error())?)
}

/// Writes the report (JSON) whole, through its temporary file.
pub fn write_report(out: OutFile, r: &rt::Report) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(r)? + "\n";
    let path = out.path().display().to_string();
    out.write(json.as_bytes())?;
    eprintln!("run: report written to {path}");
    Ok(())
}
