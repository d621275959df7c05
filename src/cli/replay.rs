//! `grm replay FILE [--scene SCENE] [--report FILE.json]`: steps the
//! recorded scene through a recording's inputs and decisions, on the
//! virtual clock, and checks the end state's hash against the
//! recording's. The scene is found by the argument recorded (or
//! `--scene`) and must have the content hash recorded.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use grm::rt::{self, ClockKind, Sim, SimOptions, record};

#[derive(clap::Args)]
pub struct Args {
    /// A recording made by `grm run --record` (checked line by line as the
    /// live loop checks its inputs; one without an end line is refused).
    file: PathBuf,
    /// The scene, when it is no longer where the recording names it (a
    /// file moved, renamed): it must have the recorded content hash.
    #[arg(long)]
    scene: Option<String>,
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
    let spec = args.scene.as_deref().or(rec.header.scene.as_deref());
    let (mut scene, _) = super::run::scene_and_trajectory(spec, None).with_context(|| {
        match (&args.scene, &rec.header.scene) {
            (None, Some(s)) => format!(
                "the recorded scene `{s}` cannot be loaded (if it moved, give it with --scene)"
            ),
            _ => "the scene cannot be loaded".to_string(),
        }
    })?;
    let now = scene.content_hash();
    match rec.header.scene_hash {
        Some(then) if then != now => bail!(
            "{}: the scene changed since recording (hash {then:016x}, now {now:016x}): \
             `{}` is not the scene this run stepped",
            args.file.display(),
            spec.unwrap_or("the embedded demo")
        ),
        Some(_) => {}
        None => eprintln!(
            "replay: {} is a version-1 recording, without the scene's hash: the scene's \
             content is not checked",
            args.file.display()
        ),
    }
    scene.realtime.rate_hz = rec.header.rate_hz;
    scene.realtime.time_scale = rec.header.time_scale;
    scene.params.gravity = rec.header.gravity;
    // The loop at the voxel size the run's fit chose, not fitted again.
    scene.realtime.fit = rt::Fit::Off;
    let (mut sim, _controls) = Sim::at_voxel_scale(
        &scene,
        SimOptions {
            voxel_model: rec.header.voxel_model,
            clock: ClockKind::Virtual,
            trajectory: None,
            ring_ticks: None,
            fixed_iterations: false,
        },
        rec.header.voxel_scale,
    )?;
    let tools = 1 + rec.header.more_shapes.len();
    if tools != sim.tool_count() {
        bail!(
            "{} was recorded with {tools} tool(s) and the scene has {}: replay it with the \
             scene it was recorded with",
            args.file.display(),
            sim.tool_count()
        );
    }
    sim.set_shape(rec.header.shape);
    for (i, &s) in rec.header.more_shapes.iter().enumerate() {
        sim.set_tool_shape(i + 1, s);
    }
    let (_sim, report) = rt::replay(sim, &rec)?;
    if let Some(out) = report_out {
        super::run::write_report(out, &report)?;
    }
    super::run::print_summary(&report);
    let (ticks, hash, _) = rec.end;
    if report.state_hash == format!("{hash:016x}") && report.ticks == ticks {
        say!("replay: {ticks} ticks, state hash {hash:016x} — the same as recorded");
        Ok(ExitCode::SUCCESS)
    } else {
        say!(
            "replay: DIFFERS — recorded {ticks} ticks to {hash:016x}, replayed {} to {}",
            report.ticks,
            report.state_hash
        );
        Ok(ExitCode::from(super::EXIT_INVARIANT))
    }
}
