//! `grm replay FILE [--report FILE.json]`: steps the recorded scene
//! through a recording's inputs and decisions, on the virtual clock, and
//! checks the end state's hash against the recording's.

use std::path::PathBuf;
use std::process::ExitCode;

use grm::rt::{self, ClockKind, Sim, SimOptions, record};

#[derive(clap::Args)]
pub struct Args {
    /// A recording made by `grm run --record`.
    file: PathBuf,
    /// Write the report (JSON, as `grm run`'s) here.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let report_out = args
        .report
        .as_deref()
        .map(|p| super::output::OutFile::prepare(p, "the report"))
        .transpose()?;
    let rec = record::read(&args.file)?;
    let (mut scene, _) = super::run::scene_and_trajectory(rec.header.scene.as_deref(), None)?;
    scene.realtime.rate_hz = rec.header.rate_hz;
    scene.realtime.time_scale = rec.header.time_scale;
    scene.params.gravity = rec.header.gravity;
    let (mut sim, _controls) = Sim::new(
        &scene,
        SimOptions {
            voxel_model: rec.header.voxel_model,
            clock: ClockKind::Virtual,
            trajectory: None,
            ring_ticks: None,
        },
    )?;
    sim.set_shape(rec.header.shape);
    let (_sim, report) = rt::replay(sim, &rec)?;
    if let Some(out) = report_out {
        super::run::write_report(out, &report)?;
    }
    super::run::print_summary(&report);
    match rec.end {
        Some((ticks, hash, _)) => {
            let same = report.state_hash == format!("{hash:016x}") && report.ticks == ticks;
            if same {
                println!("replay: {ticks} ticks, state hash {hash:016x} — the same as recorded");
                Ok(ExitCode::SUCCESS)
            } else {
                println!(
                    "replay: DIFFERS — recorded {ticks} ticks to {hash:016x}, replayed {} to {}",
                    report.ticks, report.state_hash
                );
                Ok(ExitCode::from(super::EXIT_INVARIANT))
            }
        }
        None => {
            println!(
                "replay: the recording has no end line (the run did not finish); nothing to compare"
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
