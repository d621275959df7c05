//! `grm run [SCENE] [--trajectory FILE] [--ticks N | --seconds S]
//! [--report FILE.json] [--clock real|virtual] [--record FILE]
//! [--max-misses N] [--max-miss-share F] [--fit off|report|resolution]`: the
//! real-time loop on a thread of its own. With no scene, the embedded
//! demo: a scalpel pressing into a tissue block and cutting a flap.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use grm::bounds;
use grm::config::{self, trajectory};
use grm::rt::{self, ClockKind, RunOptions, Sim, SimOptions, record};

use super::output::{self, OutFile};

mod outputs;
pub use outputs::{MissGate, gate_exit, invariants_exit, print_summary, stats_csv, write_report};

#[derive(clap::Args)]
pub struct Args {
    /// A scene file, `cube:N`, `sphere:D`, or nothing for the embedded
    /// demo (a scalpel pressing into and cutting a tissue block).
    scene: Option<String>,
    /// The tool's trajectory (RON keyframes; its `mode` says whether it
    /// cuts). Without one (and a scene given), no tool.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Stop after N ticks, in 1..=100000000 (a run's length in ticks,
    /// however given, is at most that).
    #[arg(long, conflicts_with = "seconds")]
    ticks: Option<u64>,
    /// Stop after S seconds on the run's clock (default: the trajectory's
    /// duration (over the time scale) plus 0.5 s, or 5 s without one).
    #[arg(long)]
    seconds: Option<f64>,
    /// Write the report (JSON; keys in docs/realtime.md) here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// `real`: wall time, sleeping to each deadline. `virtual`: time
    /// advances by the scene's cost table only (deterministic).
    #[arg(long, default_value = "real", value_parser = ["real", "virtual"])]
    clock: String,
    /// Write the stats ring (the last 65,536 ticks' records) as CSV here
    /// at the end.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Write the run's tick times (ns) as an HdrHistogram interval log
    /// here at the end (one interval, the whole run; docs/realtime.md).
    #[arg(long)]
    hdr_log: Option<PathBuf>,
    /// Record every input consumed, for `grm replay`.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Step the full voxel model instead of the GRM.
    #[arg(long)]
    voxel_model: bool,
    /// Override the scene's rate, Hz.
    #[arg(long)]
    rate: Option<f64>,
    /// Override the scene's time scale (simulated seconds per second; 1 is
    /// real time).
    #[arg(long)]
    time_scale: Option<f64>,
    /// Override the scene's budget, µs per tick.
    #[arg(long)]
    budget_us: Option<f64>,
    /// Override the scene's substeps: `N` (exactly N model steps per
    /// tick) or `MIN..MAX` (the planner chooses).
    #[arg(long)]
    substeps: Option<String>,
    /// Override the scene's threads per model step (`realtime.threads`;
    /// the results are the same on any number).
    #[arg(long)]
    threads: Option<u64>,
    /// Override the scene's start-up fit (`realtime.fit`): `off` (no
    /// measurement), `report` (measure a step and say whether it fits its
    /// share of the budget) or `resolution` (also coarsen the voxels, and
    /// choose the threads, until it fits).
    #[arg(long, value_parser = ["off", "report", "resolution"])]
    fit: Option<String>,
    /// Publish to and take inputs from shared memory (iceoryx2), under
    /// the scene's name as prefix (docs/ipc.md).
    #[arg(long)]
    ipc: bool,
    /// The services' prefix (implies --ipc; default: the scene's name).
    #[arg(long)]
    ipc_prefix: Option<String>,
    /// iceoryx2's file prefix: processes with different ones never meet.
    #[arg(long)]
    ipc_file_prefix: Option<String>,
    /// A snapshot of the vertex positions every N ticks, in 0..=1000000
    /// (0: none).
    #[arg(long, default_value_t = 10)]
    snapshot_every: u32,
    /// Voxels a topology pass gathers per tick, and an eighth as many
    /// elements; a pass runs when the tissue's topology changed; in
    /// 0..=67108864 (0: no topology service).
    #[arg(long, default_value_t = grm::ipc::TOPOLOGY_CHUNK)]
    topology_chunk: u32,
    /// Turn gravity off (the full voxel model, as soft as one step allows
    /// in bounded mode, otherwise collapses under its own weight).
    #[arg(long)]
    no_gravity: bool,
    /// Do not pin the thread or ask for SCHED_FIFO and locked memory.
    #[arg(long)]
    no_rt: bool,
    /// A deadline gate: after the run (its files written), exit with
    /// status 4 if it missed more than N deadlines.
    #[arg(long)]
    max_misses: Option<u64>,
    /// A deadline gate: exit with status 4 if more than this share of the
    /// ticks (a fraction in 0..=1) missed their deadlines.
    #[arg(long)]
    max_miss_share: Option<f64>,
}

/// The scene and the trajectory of a run: as given, or the demo.
pub fn scene_and_trajectory(
    scene: Option<&str>,
    traj: Option<&std::path::Path>,
) -> anyhow::Result<(config::Scene, Option<trajectory::Trajectory>)> {
    let (scene, demo) = match scene {
        None => {
            let (s, t) = config::demo();
            (s, Some(t))
        }
        Some(spec) => (super::inspect::load(Some(spec))?, None),
    };
    let traj = match traj {
        Some(p) => Some(trajectory::load(p, scene.grid.voxel_size())?),
        None => demo,
    };
    Ok((scene, traj))
}

/// Applies `--rate` and `--budget-us` to the scene.
pub fn override_timing(
    scene: &mut config::Scene,
    rate: Option<f64>,
    budget_us: Option<f64>,
) -> anyhow::Result<()> {
    if let Some(hz) = rate {
        scene.realtime.rate_hz = bounds::RATE_HZ.check("--rate (Hz)", hz)?;
    }
    if let Some(us) = budget_us {
        let period_us = 1e6 / scene.realtime.rate_hz;
        let us =
            bounds::Reals::above(0.0, period_us).check("--budget-us (the period at most)", us)?;
        scene.realtime.budget_share = us / period_us;
    }
    Ok(())
}

/// `N` or `MIN..MAX`, each in [`bounds::SUBSTEPS`].
pub fn parse_substeps(s: &str) -> anyhow::Result<(u32, u32)> {
    let num = |x: &str| -> anyhow::Result<u32> {
        let n: u32 = x
            .trim()
            .parse()
            .with_context(|| format!("--substeps: `{x}` is not a whole number"))?;
        Ok(bounds::SUBSTEPS.flag("--substeps", n.into())? as u32)
    };
    let (lo, hi) = match s.split_once("..") {
        Some((a, b)) => (num(a)?, num(b)?),
        None => (num(s)?, num(s)?),
    };
    anyhow::ensure!(lo <= hi, "--substeps {s}: MIN is above MAX");
    Ok((lo, hi))
}

/// The counts that size memory or a run's work, before anything is built:
/// the run's length in ticks (from `seconds` on the run's clock, which
/// the trajectory's length gives by default) and the shared-memory flags.
fn check_counts(args: &Args, seconds: Option<f64>, scene: &config::Scene) -> anyhow::Result<()> {
    if let Some(s) = seconds {
        let ticks = (s * scene.realtime.rate_hz).ceil();
        anyhow::ensure!(
            ticks <= bounds::RUN_TICKS.hi as f64,
            "the run would be {ticks:e} ticks ({s} s at {} Hz); a run may have {}: \
             give --ticks or --seconds",
            scene.realtime.rate_hz,
            bounds::RUN_TICKS.said()
        );
    }
    let every = args.snapshot_every.into();
    bounds::SNAPSHOT_EVERY.flag("--snapshot-every", every)?;
    let chunk = args.topology_chunk.into();
    bounds::TOPOLOGY_CHUNK.flag("--topology-chunk", chunk)?;
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Every file the run writes is checked before anything is built, and
    // a stop signal from here on ends the run cleanly.
    let report_out = args
        .report
        .as_deref()
        .map(|p| OutFile::prepare(p, "the report"))
        .transpose()?;
    let stats_out = args
        .stats
        .as_deref()
        .map(|p| OutFile::prepare(p, "the stats"))
        .transpose()?;
    let hdr_out = args
        .hdr_log
        .as_deref()
        .map(|p| OutFile::prepare(p, "the HDR log"))
        .transpose()?;
    if let Some(p) = &args.record {
        output::check_creatable(p, "the recording")?;
    }
    let gate = MissGate::new(args.max_misses, args.max_miss_share)?;
    let stop = output::stop_on_signals()?;
    let (mut scene, mut traj) =
        scene_and_trajectory(args.scene.as_deref(), args.trajectory.as_deref())?;
    // The scene as loaded, before the overrides below (a recording names
    // it by this).
    let scene_hash = scene.content_hash();
    let ipc_on = args.ipc || args.ipc_prefix.is_some();
    if ipc_on && args.trajectory.is_none() {
        // With shared memory and no trajectory asked for, the tool is a
        // tracker's (not the demo's scalpel).
        traj = None;
    }
    override_timing(&mut scene, args.rate, args.budget_us)?;
    if let Some(x) = args.time_scale {
        scene.realtime.time_scale = bounds::TIME_SCALE.check("--time-scale", x)?;
    }
    if args.no_gravity {
        scene.params.gravity = [0.0; 3];
    }
    if let Some(s) = &args.substeps {
        let (lo, hi) = parse_substeps(s)?;
        scene.realtime.min_substeps = lo;
        scene.realtime.max_substeps = hi;
    }
    if let Some(n) = args.threads {
        scene.realtime.threads = bounds::THREADS.flag("--threads", n)? as usize;
    }
    if let Some(f) = &args.fit {
        scene.realtime.fit = match f.as_str() {
            "off" => rt::Fit::Off,
            "report" => rt::Fit::Report,
            _ => rt::Fit::Resolution,
        };
    }
    let clock = if args.clock == "virtual" {
        ClockKind::Virtual
    } else {
        ClockKind::Real
    };
    let seconds = match (args.ticks, args.seconds) {
        (Some(n), _) => {
            bounds::RUN_TICKS.flag("--ticks", n)?;
            None
        }
        (None, Some(s)) => {
            anyhow::ensure!(
                s.is_finite() && s > 0.0,
                "--seconds must be positive, got {s}"
            );
            Some(s)
        }
        (None, None) => Some(
            traj.as_ref()
                .map_or(5.0, |t| t.duration() / scene.realtime.time_scale + 0.5),
        ),
    };
    check_counts(&args, seconds, &scene)?;
    // The loop takes the trajectory as its scripted tool.
    let bladed = traj
        .as_ref()
        .is_some_and(|t| t.mode == grm::cut::ToolMode::Blade);
    let script = traj.map(|t| -> std::sync::Arc<dyn rt::Script> { std::sync::Arc::new(t) });
    let t0 = std::time::Instant::now();
    let (mut sim, controls) = Sim::new(
        &scene,
        SimOptions {
            voxel_model: args.voxel_model,
            clock,
            trajectory: script.clone(),
            ring_ticks: None,
            fixed_iterations: false,
        },
    )?;
    let p = sim.params();
    eprintln!(
        "run: {} ({}) — {} elements, {} vertices; {} Hz at {}× real time, budget {:.0} µs of {:.0} µs, \
         {}..{} substeps, {} clock, {} threads; built in {:.2} s",
        scene.name,
        if args.voxel_model {
            "voxel model"
        } else {
            "GRM"
        },
        sim.tissue.element_count(),
        sim.tissue.vertex_count(),
        p.rate_hz,
        p.time_scale,
        p.budget_ns() as f64 / 1e3,
        p.period_ns() as f64 / 1e3,
        p.min_substeps,
        p.max_substeps,
        clock.name(),
        sim.threads(),
        t0.elapsed().as_secs_f64()
    );
    if let Some(f) = sim.fit() {
        eprintln!("{}", f.summary);
    }
    if let Some(w) = sim.material_warning() {
        eprintln!("{w}");
    }
    let recorder = match &args.record {
        Some(path) => {
            let r = record::Recorder::start(
                path,
                &record::Header {
                    scene: args.scene.clone(),
                    scene_hash: Some(scene_hash),
                    voxel_model: args.voxel_model,
                    gravity: scene.params.gravity,
                    shape: sim.shape(),
                    more_shapes: (1..sim.tool_count())
                        .filter_map(|i| sim.tool_shape(i))
                        .collect(),
                    clock: clock.name().into(),
                    rate_hz: sim.params().rate_hz,
                    time_scale: sim.params().time_scale,
                    voxel_scale: sim.fit().map_or(1.0, |f| f.chosen.voxel_scale),
                },
            )?;
            sim.record_to(r.events.clone());
            Some(r)
        }
        None => None,
    };
    let started = std::time::SystemTime::now();
    let (sim, report) = rt::run(
        sim,
        controls,
        RunOptions {
            ticks: args.ticks,
            seconds,
            scheduling: !args.no_rt,
            progress: true,
            feed: if clock == ClockKind::Real {
                script
            } else {
                None
            },
            outlet: ipc_on.then(|| {
                grm::ipc::outlet_in_frames(
                    grm::ipc::IpcOptions {
                        prefix: args
                            .ipc_prefix
                            .clone()
                            .unwrap_or_else(|| scene.name.clone()),
                        file_prefix: args.ipc_file_prefix.clone(),
                        snapshot_every: args.snapshot_every,
                        topology_chunk: args.topology_chunk,
                    },
                    &scene.device_frames(),
                )
            }),
        },
        Some(stop),
    )?;
    // Files first: a closed stdout must not cost them.
    if let Some(r) = recorder {
        let n = r.finish()?;
        eprintln!(
            "run: recorded {n} events to {}",
            args.record.as_ref().unwrap().display()
        );
    }
    if let Some(out) = report_out {
        write_report(out, &report)?;
    }
    if let Some(out) = stats_out {
        let path = out.path().display().to_string();
        out.write(&stats_csv(sim.stats())?)?;
        eprintln!("run: {} tick records written to {path}", sim.stats().len());
    }
    if let Some(out) = hdr_out {
        let length = std::time::Duration::from_secs_f64(report.seconds.max(0.0));
        let log = grm::rt::hdr_log::to_bytes(sim.tick_histogram(), &scene.name, started, length)?;
        let path = out.path().display().to_string();
        out.write(&log)?;
        eprintln!("run: tick-time interval log written to {path}");
    }
    print_summary(&report);
    if bladed && report.separations == 0 {
        say!(
            "warning: the trajectory's tool is a Blade, and no face separated: it cut nothing \
             (does its path reach the tissue, edge first?)"
        );
    }
    let code = invariants_exit(&report);
    if code != ExitCode::SUCCESS {
        return Ok(code);
    }
    Ok(gate_exit(&gate, &report))
}
