//! The real-time loop on the virtual clock: deadline accounting that a
//! test can assert exactly — the shipped scenes hold their budgets, a
//! budget below the fixed work misses every tick, the miss boundary is
//! exact, overruns skip and never burst — and the planner, the commands,
//! and record and replay.

use std::path::Path;

use grm::config::{self, Scene, trajectory};
use grm::rt::{self, ClockKind, Command, Pose, Report, Scheduling, Sim, SimOptions, record};

fn scene(name: &str) -> Scene {
    config::load(Path::new(&format!("configs/scenes/{name}.ron"))).unwrap()
}

fn traj(name: &str, s: &Scene) -> trajectory::Trajectory {
    trajectory::load(
        Path::new(&format!("configs/trajectories/{name}.ron")),
        s.grid.voxel_size(),
    )
    .unwrap()
}

fn virtual_sim(s: &Scene, t: Option<trajectory::Trajectory>) -> (Sim, rt::Controls) {
    Sim::new(
        s,
        SimOptions {
            clock: ClockKind::Virtual,
            trajectory: t.map(|t| -> std::sync::Arc<dyn rt::Script> { std::sync::Arc::new(t) }),
            ..SimOptions::default()
        },
    )
    .unwrap()
}

fn run(sim: &mut Sim, ticks: u64) -> Report {
    for _ in 0..ticks {
        sim.tick().expect("not stopped");
    }
    sim.report(Scheduling::default())
}

#[test]
fn shipped_scenes_and_the_scalpel_hold_their_budgets() {
    let (demo, demo_traj) = config::demo();
    let cases: Vec<(Scene, Option<trajectory::Trajectory>, u64, bool)> = vec![
        (demo, Some(demo_traj), 2000, true),
        {
            let s = scene("cube-32");
            let t = traj("cut-cube-32", &s);
            (s, Some(t), 1300, true)
        },
        {
            let s = scene("strip");
            let t = traj("pull-strip", &s);
            (s, Some(t), 2500, true)
        },
        {
            // The first stroke of the 60 s trajectory (it starts at 1 s;
            // the loop runs at half speed).
            let s = scene("sphere-64");
            let t = traj("cut-sphere-64", &s);
            (s, Some(t), 1400, true)
        },
        {
            let s = scene("cube-64");
            let t = traj("press-cube-64", &s);
            (s, Some(t), 300, false)
        },
        (scene("organ"), None, 200, false),
        (scene("cube-128"), None, 20, false),
    ];
    for (s, t, ticks, cuts) in cases {
        let name = s.name.clone();
        let (mut sim, _c) = virtual_sim(&s, t);
        let r = run(&mut sim, ticks);
        assert_eq!(r.clock, "virtual");
        assert_eq!(r.ticks, ticks);
        assert_eq!(r.deadline_misses, 0, "{name}: {r:#?}");
        assert_eq!(r.skipped_periods, 0, "{name}");
        if cuts {
            assert!(r.separations > 0 && r.splits > 0, "{name}: {r:#?}");
            assert!(r.reconstruction_ops > 0, "{name}");
        }
    }
}

#[test]
fn a_budget_below_the_fixed_work_misses_every_tick() {
    // cube-64 and the scalpel, with a budget of 100 µs: one step of its
    // 31,296 elements alone is charged more than that (25 ns a lane).
    let mut s = scene("cube-64");
    let t = traj("cut-cube-64", &s);
    s.realtime.budget_share = 100e3 / s.realtime.period_ns() as f64;
    let lanes_cost = 31_296.0 * s.realtime.costs.elastic_ns;
    assert!(lanes_cost > 100e3);
    let (mut sim, _c) = virtual_sim(&s, Some(t));
    let r = run(&mut sim, 400);
    assert_eq!(r.deadline_misses, 400, "every tick misses");
    assert_eq!(r.budget_us, 100.0);
    // The fixed work still ran every tick; an overloaded tick releases
    // only the least (16 faces) and refines nothing (the least, 0), so the
    // cut shows and its refining waits.
    let p = s.realtime;
    assert!(sim.stats().iter().all(|t| t.substeps == 1 && t.miss == 1));
    assert!(
        sim.stats()
            .iter()
            .all(|t| t.separations <= p.min_faces && t.recon_ops <= p.min_operations)
    );
    assert!(r.separations > 0);
    assert_eq!(r.reconstruction_ops, 0, "refining waits by default");
    assert!(
        sim.stats().iter().any(|t| t.pending_faces > 0),
        "faces waited"
    );
    s.realtime.min_operations = 1;
    let (mut sim, _c) = virtual_sim(&s, Some(traj("cut-cube-64", &s)));
    let r = run(&mut sim, 400);
    assert_eq!(r.deadline_misses, 400);
    assert!(sim.stats().iter().all(|t| t.recon_ops <= 1));
    assert!(r.reconstruction_ops > 0);
    // Without the least, an overloaded tick releases and refines nothing.
    s.realtime.min_faces = 0;
    s.realtime.min_operations = 0;
    let (mut sim, _c) = virtual_sim(&s, Some(traj("cut-cube-64", &s)));
    let r = run(&mut sim, 400);
    assert_eq!(r.deadline_misses, 400);
    assert_eq!((r.separations, r.reconstruction_ops), (0, 0));
}

#[test]
fn the_miss_boundary_is_exact_and_overruns_skip_without_bursting() {
    // Without a tool and without tearing every tick is charged the same.
    let mut s = scene("cube-32");
    s.cut.tearing = false;
    let (mut sim, _c) = virtual_sim(&s, None);
    let first = sim.tick().unwrap();
    let t = sim.tick().unwrap().total_ns;
    assert!(
        first.total_ns > t,
        "the first tick sets the time step, and is charged for it"
    );
    assert_eq!(
        sim.tick().unwrap().total_ns,
        t,
        "then a constant cost per tick"
    );
    let period = s.realtime.period_ns();
    for (budget, misses) in [(first.total_ns, 0), (t, 1), (t - 1, 50)] {
        let mut s2 = s.clone();
        s2.realtime.budget_share = (budget as f64 + 0.25) / period as f64;
        assert_eq!(s2.realtime.budget_ns(), budget);
        let (mut sim, _c) = virtual_sim(&s2, None);
        let r = run(&mut sim, 50);
        assert_eq!(r.deadline_misses, misses, "budget {budget} ns, tick {t} ns");
    }
    // A tick of 2.5 periods: each takes three, two are skipped, and the
    // next starts on the period boundary after the end, never earlier.
    let mut s3 = s.clone();
    s3.realtime.rate_hz = 2.5e9 / t as f64;
    let p3 = s3.realtime.period_ns();
    let (mut sim, _c) = virtual_sim(&s3, None);
    let r = run(&mut sim, 40);
    assert_eq!(r.deadline_misses, 40);
    assert_eq!(r.skipped_periods, 80);
    let recs: Vec<_> = sim.stats().iter().copied().collect();
    for w in recs.windows(2) {
        assert_eq!(w[0].skipped, 2);
        assert_eq!(w[1].start_ns - w[0].start_ns, 3 * p3);
        assert!(w[1].start_ns >= w[0].start_ns + w[0].total_ns);
        assert_eq!(w[1].start_ns % p3, 0);
    }
}

#[test]
fn substeps_fill_a_generous_budget() {
    let mut s = scene("strip");
    s.realtime.max_substeps = 8;
    let (mut sim, _c) = virtual_sim(&s, None);
    let r = run(&mut sim, 300);
    assert_eq!(r.deadline_misses, 0);
    assert_eq!(r.substeps_min, 1, "one step until a step was timed");
    assert!(r.substeps_max > 1, "{r:#?}");
    let k = sim.stats().last().unwrap().substeps;
    let dt = sim.tissue.model.params().timestep;
    assert!(
        (dt - 1.0 / (1000.0 * k as f64)).abs() < 1e-12,
        "dt {dt}, k {k}"
    );
    // A fixed count: every tick takes it.
    let mut s = scene("strip");
    s.realtime.min_substeps = 3;
    s.realtime.max_substeps = 3;
    let (mut sim, _c) = virtual_sim(&s, None);
    let r = run(&mut sim, 50);
    assert_eq!((r.substeps_min, r.substeps_max), (3, 3));
    // A budget that allows no second step keeps one.
    let mut s = scene("cube-64");
    s.realtime.max_substeps = 4;
    let (mut sim, _c) = virtual_sim(&s, None);
    let r = run(&mut sim, 30);
    assert_eq!(
        r.substeps_max, 1,
        "a cube-64 step costs more than half the budget"
    );
    assert_eq!(r.deadline_misses, 0);
}

#[test]
fn commands_pause_reset_change_the_tool_and_stop() {
    let s = scene("cube-32");
    let t = traj("cut-cube-32", &s);
    let (mut sim, c) = virtual_sim(&s, Some(t));
    let rest = sim.state_hash();
    run(&mut sim, 100);
    let moved = sim.state_hash();
    assert_ne!(moved, rest);
    assert!(c.command(Command::Pause));
    let paused = run(&mut sim, 10);
    assert_eq!(sim.state_hash(), moved, "paused ticks do not step");
    assert!(
        sim.stats()
            .iter()
            .rev()
            .take(10)
            .all(|r| r.substeps == 0 && r.paused == 1)
    );
    assert_eq!(paused.ticks, 110);
    c.command(Command::Resume);
    c.command(Command::Tool(None));
    run(&mut sim, 5);
    assert!(
        sim.stats()
            .iter()
            .rev()
            .take(5)
            .all(|r| r.tool == 0 && r.substeps == 1)
    );
    c.command(Command::Reset);
    c.command(Command::Pause);
    run(&mut sim, 1);
    assert_eq!(sim.state_hash(), rest, "reset puts the tissue back at rest");
    c.command(Command::Stop);
    assert!(sim.tick().is_none());
    assert!(sim.stopped());
    assert_eq!(sim.report(Scheduling::default()).commands, 6);
}

#[test]
fn poses_from_the_channel_take_the_newest_and_reject_bad_ones() {
    let s = scene("cube-32");
    let (mut sim, c) = virtual_sim(&s, None);
    run(&mut sim, 3);
    assert!(sim.stats().iter().all(|r| r.tool == 0), "no pose, no tool");
    let pose = |seq, z: f32| Pose {
        tool: 0,
        seq,
        position: [0.016, 0.016, z],
        orientation: [1.0, 0.0, 0.0, 0.0],
    };
    // Only the newest of those waiting is used: the tool pressing in.
    assert!(c.pose(pose(1, 0.040)) && c.pose(pose(2, 0.028)));
    let r = run(&mut sim, 20);
    assert_eq!((r.poses, r.rejected_poses), (1, 0));
    let last = *sim.stats().last().unwrap();
    assert_eq!(last.tool, 1);
    assert!(
        last.tool_force[2] > 0.0,
        "pressing down, pushed up: {last:?}"
    );
    // Non-finite, or not a unit rotation: rejected, counted, and the last
    // good pose kept — the run goes on exactly as one that never saw them.
    let (mut twin, tc) = virtual_sim(&s, None);
    run(&mut twin, 3);
    tc.pose(pose(2, 0.028));
    run(&mut twin, 20);
    assert_eq!(twin.state_hash(), sim.state_hash());
    c.pose(Pose {
        position: [f32::NAN, 0.0, 0.0],
        ..pose(3, 0.0)
    });
    run(&mut sim, 1);
    c.pose(Pose {
        orientation: [0.5, 0.0, 0.0, 0.0],
        ..pose(4, 0.0)
    });
    let r = run(&mut sim, 1);
    assert_eq!((r.poses, r.rejected_poses), (3, 2));
    run(&mut twin, 2);
    assert_eq!(twin.state_hash(), sim.state_hash());
}

fn record_run(
    s: &Scene,
    t: trajectory::Trajectory,
    ticks: u64,
    clock: ClockKind,
) -> (Report, std::path::PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rec");
    let (mut sim, c) = Sim::new(
        s,
        SimOptions {
            clock,
            trajectory: Some(std::sync::Arc::new(t.clone())),
            ..SimOptions::default()
        },
    )
    .unwrap();
    let rec = record::Recorder::start(
        &path,
        &record::Header {
            scene: Some(format!("configs/scenes/{}.ron", s.name)),
            scene_hash: Some(s.content_hash()),
            voxel_model: false,
            gravity: s.params.gravity,
            shape: sim.shape(),
            more_shapes: Vec::new(),
            clock: clock.name().into(),
            rate_hz: s.realtime.rate_hz,
            time_scale: s.realtime.time_scale,
            // What the start-up fit chose (on the real clock the demo's
            // `fit: Resolution` may coarsen its voxels).
            voxel_scale: sim.fit().map_or(1.0, |f| f.chosen.voxel_scale),
        },
    )
    .unwrap();
    sim.record_to(rec.events.clone());
    let report = if clock == ClockKind::Virtual {
        for i in 0..ticks {
            if i == 200 {
                c.command(Command::Pause);
            }
            if i == 230 {
                c.command(Command::Resume);
            }
            sim.tick().unwrap();
        }
        // A reset taken with the stop, in the tick that stops: replay must
        // apply it too.
        c.command(Command::Reset);
        c.command(Command::Stop);
        assert!(sim.tick().is_none());
        sim.end_recording();
        sim.report(Scheduling::default())
    } else {
        let (_sim, r) = rt::run(
            sim,
            c,
            rt::RunOptions {
                ticks: Some(ticks),
                feed: Some(std::sync::Arc::new(t)),
                ..rt::RunOptions::default()
            },
            None,
        )
        .unwrap();
        r
    };
    rec.finish().unwrap();
    (report, path, dir)
}

fn replay(s: &Scene, path: &Path) -> Report {
    let rec = record::read(path).unwrap();
    // As `grm replay` builds it: at the recorded voxel scale, not fitted
    // again.
    let mut s = s.clone();
    s.realtime.fit = rt::Fit::Off;
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, _c) = Sim::at_voxel_scale(&s, opts, rec.header.voxel_scale).unwrap();
    sim.set_shape(rec.header.shape);
    let (_sim, r) = rt::replay(sim, &rec).unwrap();
    let (ticks, hash, dropped) = rec.end;
    assert_eq!(dropped, 0);
    assert_eq!(ticks, r.ticks);
    assert_eq!(
        format!("{hash:016x}"),
        r.state_hash,
        "the recording's end line"
    );
    r
}

#[test]
fn a_recorded_cutting_run_replays_to_the_same_state() {
    let s = scene("cube-32");
    let t = traj("cut-cube-32", &s);
    let (original, path, _dir) = record_run(&s, t, 900, ClockKind::Virtual);
    assert!(original.separations > 0 && original.splits > 0 && original.reconstruction_ops > 0);
    let again = replay(&s, &path);
    assert_eq!(again.state_hash, original.state_hash);
    assert_eq!(again.separations, original.separations);
    assert_eq!(again.splits, original.splits);
    assert_eq!(again.reconstruction_ops, original.reconstruction_ops);
    assert_eq!(again.elements_end, original.elements_end);
    // The hash does tell runs apart: one pose changed, another state.
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().find(|l| l.starts_with("t 300 ")).unwrap();
    let mut w: Vec<String> = line.split_whitespace().map(String::from).collect();
    let z: f32 = w[9].parse().unwrap();
    w[9] = format!("{:?}", z - 0.002);
    let changed = text.replacen(line, &w.join(" "), 1);
    let other = path.with_extension("changed");
    std::fs::write(&other, changed).unwrap();
    let rec = record::read(&other).unwrap();
    let (mut sim, _c) = virtual_sim(&s, None);
    sim.set_shape(rec.header.shape);
    let (_sim, r) = rt::replay(sim, &rec).unwrap();
    assert_ne!(r.state_hash, original.state_hash);
}

#[test]
fn a_real_clock_run_replays_to_the_same_state() {
    // On the real clock the planner's decisions depend on timing; the
    // recording holds them, so the replay still ends in the same state.
    let (mut s, t) = config::demo();
    s.name = "block".into();
    let (original, path, _dir) = record_run(&s, t, 500, ClockKind::Real);
    assert_eq!(original.clock, "real");
    assert_eq!(original.ticks, 500);
    assert!(original.poses > 0, "the feeder's poses arrived");
    let again = replay(&s, &path);
    assert_eq!(again.state_hash, original.state_hash);
    assert_eq!(again.separations, original.separations);
}

#[test]
fn jumps_are_rejected_and_a_silent_tracker_parks_the_tool() {
    let s = scene("cube-32");
    let (mut sim, c) = virtual_sim(&s, None);
    let pose = |seq, x: f32| Pose {
        tool: 0,
        seq,
        position: [x, 0.016, 0.040],
        orientation: [1.0, 0.0, 0.0, 0.0],
    };
    c.pose(pose(1, 0.016));
    run(&mut sim, 1);
    // 1 m in one 1 ms tick: 1000 m/s, far above the 2 m/s limit.
    c.pose(pose(2, 1.016));
    let r = run(&mut sim, 1);
    assert_eq!((r.poses, r.too_fast_poses), (2, 1));
    // 1 mm in a tick is 1 m/s: taken.
    c.pose(pose(3, 0.017));
    let r = run(&mut sim, 1);
    assert_eq!(r.too_fast_poses, 1);
    assert_eq!(sim.stats().last().unwrap().tool, 1);
    // Silent for longer than the 250 ms timeout: parked.
    let r = run(&mut sim, 300);
    assert_eq!(r.parked, 1);
    assert_eq!(sim.stats().last().unwrap().tool, 0);
    assert_eq!(
        sim.stats()
            .iter()
            .rev()
            .take(40)
            .filter(|t| t.tool == 1)
            .count(),
        0
    );
    // A pose after parking is taken wherever it is.
    c.pose(pose(4, 0.030));
    let r = run(&mut sim, 1);
    assert_eq!((r.too_fast_poses, r.parked), (1, 1));
    assert_eq!(sim.stats().last().unwrap().tool, 1);
}

/// Issue 13: a blade command for a sphere tool was taken and the tool cut
/// nothing; it is refused and counted.
#[test]
fn a_blade_command_for_a_sphere_tool_is_refused() {
    let s = scene("cube-32");
    let (mut sim, c) = virtual_sim(&s, None);
    assert!(!sim.shape().has_edge(), "the scene's tool is a sphere");
    c.command(Command::Tool(Some(grm::cut::ToolMode::Push)));
    c.command(Command::Tool(Some(grm::cut::ToolMode::Blade)));
    let r = run(&mut sim, 3);
    assert_eq!((r.commands, r.refused_commands), (2, 1));
}
