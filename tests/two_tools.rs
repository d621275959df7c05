//! Issue 17, two tools at once (forceps in one hand, scalpel in the
//! other), on the virtual clock, in-process: a strip of tissue anchored at
//! its left end is a flap; tool 0, a ball, grasps its free end and pulls
//! it; tool 1, a capsule blade, cuts down across the flap's base. Each
//! tool has its own pose (`Pose::of_tool`), mode and feedback.
//!
//! What it checks: the grasped vertices stay with the grasp throughout
//! (the blade's release and reconstruction around them included); the
//! blade released faces along its path and nowhere else; after the cut
//! the flap is no longer connected to the anchored tissue (through
//! unreleased faces) and follows the grasp as it could not while
//! attached; the grasp's force while attached is clearly above its force
//! after the cut (the flap stops pulling back); the feedbacks are per
//! tool. Also: a pose for a tool id the scene lacks is refused and
//! counted, and a scene with `tool` and `tools` is an error naming them.

use std::collections::VecDeque;
use std::path::Path;

use grm::config;
use grm::model::{Feedback, Tool, ToolMode};
use grm::rt::{ClockKind, Controls, Outlet, Pose, Scheduling, Sim, SimOptions, TickOut};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

#[path = "common/strip.rs"]
mod strip;
use strip::{SCENE, scene};

/// The grasp's centre at rest: the strip's free end.
const GRASP_AT: [f32; 3] = [0.028, 0.004, 0.002];
/// Where the blade cuts across the flap's base, and its start above the
/// strip and end below it.
const CUT_X: f32 = 0.0125;
const BLADE_TOP: f32 = 0.009;
const BLADE_BOTTOM: f32 = -0.012;

/// The script, tick by tick: the grasp pulls 3 mm along +x (ticks
/// 0–200) and holds; the blade comes down through the strip (ticks
/// 300–700) and stays below it; the grasp holds until tick 1200, then
/// pulls 10 mm more (ticks 1200–1700) and holds.
const PULL: f32 = 0.003;
const MORE: f32 = 0.010;
const TICKS: u64 = 1900;

fn grasp_x(tick: u64) -> f32 {
    let ramp =
        |t: u64, t0: u64, t1: u64| ((t.saturating_sub(t0)) as f32 / (t1 - t0) as f32).min(1.0);
    GRASP_AT[0] + PULL * ramp(tick, 0, 200) + MORE * ramp(tick, 1200, 1700)
}

fn blade_z(tick: u64) -> f32 {
    let s = (tick.saturating_sub(300) as f32 / 400.0).min(1.0);
    BLADE_TOP + s * (BLADE_BOTTOM - BLADE_TOP)
}

/// The blade's axis along y: a quarter turn about x takes local z there.
fn blade_pose(tick: u64) -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::new(CUT_X, 0.004, blade_z(tick)),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2),
    )
}

fn grasp_pose(tick: u64) -> Isometry3<f32> {
    Isometry3::translation(grasp_x(tick), GRASP_AT[1], GRASP_AT[2])
}

/// The two trackers as the loop's outlet: each tool's pose in before the
/// tick, every tool's feedback out after it.
#[derive(Default)]
struct Hands {
    tick: u64,
    feedbacks: Vec<Vec<Feedback>>,
    tools: Vec<Vec<Option<(Tool, ToolMode)>>>,
}

impl Outlet for Hands {
    fn poll(&mut self, controls: &Controls) {
        assert!(controls.pose(Pose::of_tool(0, self.tick, &grasp_pose(self.tick))));
        assert!(controls.pose(Pose::of_tool(1, self.tick, &blade_pose(self.tick))));
    }

    fn publish(&mut self, out: &TickOut<'_>) {
        // Test code: it may allocate (the loop's own work does not).
        self.feedbacks.push(out.feedbacks.to_vec());
        self.tools.push(out.tools.to_vec());
        assert_eq!(out.feedback, &out.feedbacks[0], "`feedback` is tool 0's");
        assert_eq!(out.tool, out.tools[0], "`tool` is tool 0");
        self.tick += 1;
    }
}

fn position(sim: &Sim, v: usize) -> [f32; 3] {
    sim.tissue.state.position(&sim.tissue.model, v)
}

/// Whether voxel `to` is reached from voxel `from` through faces not
/// released (every voxel of the strip is tissue).
fn connected(sim: &Sim, from: [u32; 3], to: [u32; 3]) -> bool {
    let t = &sim.tissue.topology;
    let d = t.dims();
    let index = |p: [u32; 3]| (p[0] + d[0] * (p[1] + d[1] * p[2])) as usize;
    let mut seen = vec![false; (d[0] * d[1] * d[2]) as usize];
    let mut queue = VecDeque::from([from]);
    seen[index(from)] = true;
    while let Some(p) = queue.pop_front() {
        if p == to {
            return true;
        }
        for a in 0..3 {
            // Up along `a` through p's face, down through the neighbour's.
            if p[a] + 1 < d[a] && !t.is_released(p, a) {
                let mut q = p;
                q[a] += 1;
                if !seen[index(q)] {
                    seen[index(q)] = true;
                    queue.push_back(q);
                }
            }
            if p[a] > 0 {
                let mut q = p;
                q[a] -= 1;
                if !t.is_released(q, a) && !seen[index(q)] {
                    seen[index(q)] = true;
                    queue.push_back(q);
                }
            }
        }
    }
    false
}

/// Every released face, as (voxel, axis).
fn released_faces(sim: &Sim) -> Vec<([u32; 3], usize)> {
    let t = &sim.tissue.topology;
    let d = t.dims();
    let mut out = Vec::new();
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                for a in 0..3 {
                    if t.is_released([x, y, z], a) {
                        out.push(([x, y, z], a));
                    }
                }
            }
        }
    }
    out
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Mean x displacement of the vertices resting with `lo <= x < hi` (m).
fn mean_dx(sim: &Sim, lo: f32, hi: f32) -> f32 {
    let m = &sim.tissue.model;
    let (mut sum, mut n) = (0.0, 0);
    for v in 0..m.vertex_count() {
        let r = m.rest_position(v);
        if r[0] >= lo && r[0] < hi {
            sum += position(sim, v)[0] - r[0];
            n += 1;
        }
    }
    assert!(n > 0, "vertices at rest in [{lo}, {hi})");
    sum / n as f32
}

#[test]
fn a_grasp_holds_a_flap_while_a_blade_cuts_it_off() {
    let scene = scene();
    assert_eq!(scene.tool_count(), 2);
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, _controls) = Sim::new(&scene, opts).unwrap();
    assert_eq!(sim.tool_count(), 2);
    assert_eq!(sim.tool_mode(0), Some(ToolMode::Grasp));
    assert_eq!(sim.tool_mode(1), Some(ToolMode::Blade));
    let mut hands = Hands::default();
    let anchored = [0, 4, 2];
    let flap_end = [31, 4, 2];
    assert!(connected(&sim, anchored, flap_end));
    // The held vertices and their offsets to the grasp when it took hold.
    let mut held: Vec<(u32, [f32; 3])> = Vec::new();
    let mut worst_offset = 0f32;
    let mut cut_done = None;
    let mut flap_dx_attached = 0.0;
    let mut shift = 0.0;
    let mut base_dx_before_more = (0.0, 0.0);
    for tick in 0..TICKS {
        sim.tick_with(&mut hands).unwrap();
        let tool = hands.tools.last().unwrap()[0]
            .expect("the grasp took part")
            .0;
        let g = sim.grasp(0).unwrap();
        assert!(g.active(), "tick {tick}: the grasp holds");
        if tick == 0 {
            held = g.held_vertices().to_vec();
            for &(v, off) in &held {
                let x = position(&sim, v as usize);
                let d = [0, 1, 2].map(|k| x[k] - tool.position[k]);
                assert!((0..3).all(|k| (d[k] - off[k]).abs() < 1e-6));
            }
            assert!(held.len() > 20, "{} vertices held", held.len());
        } else {
            assert_eq!(g.held_vertices(), &held[..], "tick {tick}: the same hold");
        }
        // Measured after the whole tick: the blade's release and the
        // reconstruction came after the hold.
        for &(v, off) in &held {
            let x = position(&sim, v as usize);
            let d = [0, 1, 2].map(|k| x[k] - tool.position[k] - off[k]);
            worst_offset = worst_offset.max(d.iter().map(|x| x.abs()).fold(0.0, f32::max));
        }
        if tick == 299 {
            // Attached and pulled 3 mm: how far the flap's base came.
            flap_dx_attached = mean_dx(&sim, CUT_X + 0.001, CUT_X + 0.004);
            shift = mean_dx(&sim, CUT_X - 0.003, CUT_X + 0.0005);
            assert!(
                sim.cutter().totals().separations == 0,
                "no cut before the blade"
            );
        }
        if cut_done.is_none() && tick > 300 && !connected(&sim, anchored, flap_end) {
            cut_done = Some(tick);
        }
        if tick == 1199 {
            base_dx_before_more = (
                mean_dx(&sim, CUT_X + 0.001, CUT_X + 0.004),
                mean_dx(&sim, 0.004, CUT_X - 0.0025),
            );
        }
    }
    let report = sim.report(Scheduling::default());
    eprintln!(
        "held {} vertices, worst offset {worst_offset:e} m, cut at tick {cut_done:?}, \
         separations {}, attached flap base dx {flap_dx_attached}, shift at the cut {shift}",
        held.len(),
        report.separations
    );
    // The grasped vertices stayed with the grasp throughout.
    assert!(worst_offset < 1e-6, "{worst_offset} m");

    // The blade released faces along its path, and only there: the x
    // faces across the whole section where the tissue under it was, the
    // pull having moved that tissue `shift` along +x before the cut (a
    // face's rest position plus the shift within the blade's radius and
    // half a voxel of the blade).
    let faces = released_faces(&sim);
    assert!(!faces.is_empty());
    for &(p, a) in &faces {
        let x = (p[0] as f32 + if a == 0 { 1.0 } else { 0.5 }) * 0.001;
        assert!(
            (x + shift - CUT_X).abs() <= 0.0003 + 0.0005,
            "face {p:?} axis {a} at rest x {x} (+{shift} m) is off the blade's path"
        );
    }
    let crossed_x = faces.iter().filter(|(_, a)| *a == 0).count();
    assert!(crossed_x >= 8 * 4, "{crossed_x} x faces: the whole section");

    // After the cut the flap is on its own.
    let cut = cut_done.expect("the blade cut the flap off");
    assert!(cut < 700, "cut by tick {cut}, while the blade came down");
    assert!(!connected(&sim, anchored, flap_end));
    assert!(
        connected(&sim, anchored, [10, 4, 2]),
        "the stub is still anchored"
    );

    // ... and follows the grasp's 10 mm further pull, which it could not
    // while attached (then its base came a fraction of the 3 mm), while
    // the anchored side stays where it was.
    let flap_dx = mean_dx(&sim, CUT_X + 0.001, CUT_X + 0.004) - base_dx_before_more.0;
    let stub_dx = mean_dx(&sim, 0.004, CUT_X - 0.0025) - base_dx_before_more.1;
    eprintln!("flap base dx over the last pull {flap_dx}, stub {stub_dx}");
    // Attached, the base came about half the pull (the strip stretched
    // between the anchor and the grasp); cut off, all of it.
    assert!(
        flap_dx_attached < 0.7 * PULL,
        "{flap_dx_attached} m of {PULL}"
    );
    assert!(
        flap_dx > 0.9 * MORE,
        "the flap's base came {flap_dx} m of {MORE}"
    );
    assert!(stub_dx.abs() < 0.1 * MORE, "the stub moved {stub_dx} m");

    // The grasp's force: pulled back while attached, not after the cut.
    let grasp_force = |t: usize| norm(hands.feedbacks[t][0].force);
    let attached: f64 = (250..300).map(grasp_force).sum::<f64>() / 50.0;
    let after: f64 = (1150..1200).map(grasp_force).sum::<f64>() / 50.0;
    eprintln!("grasp force attached {attached:e} N, after the cut {after:e} N");
    assert!(attached > 0.0);
    assert!(attached > 5.0 * after, "{attached} N vs {after} N");
    // Its pull is back towards the anchor (−x) while attached.
    let fx: f64 = (250..300).map(|t| hands.feedbacks[t][0].force[0]).sum();
    assert!(fx < 0.0, "{fx}");

    // Each feedback is its own tool's: the grasp's counts its held
    // vertices, the blade's its contacts while it passes through.
    assert!(hands.feedbacks.iter().all(|f| f.len() == 2));
    assert!(
        hands
            .feedbacks
            .iter()
            .all(|f| f[0].contacts as usize == held.len())
    );
    let blade_contacts: u32 = hands.feedbacks[300..700]
        .iter()
        .map(|f| f[1].contacts)
        .sum();
    assert!(blade_contacts > 0, "the blade pushed as it cut");
    assert!(
        hands.feedbacks[..250]
            .iter()
            .all(|f| f[1].contacts == 0 && f[1].force == [0.0; 3])
    );
    assert!(
        hands
            .tools
            .iter()
            .all(|t| t[1].is_some_and(|(_, m)| m == ToolMode::Blade))
    );
}

#[test]
fn a_pose_for_a_tool_the_scene_lacks_is_refused_and_counted() {
    let scene = scene();
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, controls) = Sim::new(&scene, opts).unwrap();
    // Tool 2 is not in the scene, tool 7 not even in the capacity; tool 1
    // is, and takes its pose.
    assert!(controls.pose(Pose::of_tool(2, 1, &grasp_pose(0))));
    assert!(controls.pose(Pose::of_tool(7, 2, &grasp_pose(0))));
    assert!(controls.pose(Pose::of_tool(1, 3, &blade_pose(0))));
    let mut out = Hands::default();
    struct Quiet<'a>(&'a mut Hands);
    impl Outlet for Quiet<'_> {
        fn publish(&mut self, out: &TickOut<'_>) {
            self.0.publish(out)
        }
    }
    sim.tick_with(&mut Quiet(&mut out)).unwrap();
    let r = sim.report(Scheduling::default());
    assert_eq!(r.unknown_tool_poses, 2);
    assert_eq!(r.poses, 3);
    assert_eq!(r.rejected_poses + r.too_fast_poses, 0);
    let tools = &out.tools[0];
    assert_eq!(tools.len(), 2);
    assert!(tools[0].is_none(), "tool 0 had no pose");
    let (blade, mode) = tools[1].expect("tool 1 took its pose");
    assert_eq!(mode, ToolMode::Blade);
    assert!((blade.position[2] - BLADE_TOP).abs() < 1e-7);
    // A mode for a tool the scene lacks is refused and counted too.
    assert!(controls.command(grm::rt::Command::tool_mode(3, Some(ToolMode::Push))));
    assert!(controls.command(grm::rt::Command::tool_mode(1, None)));
    sim.tick_with(&mut Quiet(&mut out)).unwrap();
    let r = sim.report(Scheduling::default());
    assert_eq!(r.refused_commands, 1);
    assert_eq!(sim.tool_mode(1), None, "tool 1's own command took");
    assert!(out.tools[1][1].is_none(), "tool 1 is off");
}

#[test]
fn tool_and_tools_together_is_an_error_naming_both() {
    let both = SCENE.replace(
        "tools: [",
        "tool: (shape: Sphere(radius: 3)),\n    tools: [",
    );
    let e = config::parse(&both, Path::new("both.ron"), None).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("`tool`") && msg.contains("`tools`"), "{msg}");
    assert_eq!(e.path(), "tools");

    let five = SCENE.replace(
        "tools: [",
        "tools: [(shape: Sphere(radius: 1)), (shape: Sphere(radius: 1)), (shape: Sphere(radius: 1)),",
    );
    let e = config::parse(&five, Path::new("five.ron"), None).unwrap_err();
    assert!(e.to_string().contains("room for 4"), "{e}");

    let sphere_blade = SCENE.replace("(shape: Sphere(radius: 3), mode: Grasp)", "(mode: Blade)");
    let e = config::parse(&sphere_blade, Path::new("ball.ron"), None).unwrap_err();
    assert_eq!(e.path(), "tools[0].mode");
    assert!(e.to_string().contains("Capsule"), "{e}");
}

/// A two-tool run recorded (version 3: every tool's shape in the header,
/// every tool's mode and pose on each tick's line) replays to the same
/// state hash; a mid-run mode command for tool 1 is in it too.
#[test]
fn a_two_tool_run_replays_to_the_same_state() {
    use grm::rt::{self, Command, record};
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.rec");
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, controls) = Sim::new(&scene, opts.clone()).unwrap();
    let rec = record::Recorder::start(
        &path,
        &record::Header {
            scene: None,
            scene_hash: Some(scene.content_hash()),
            voxel_model: false,
            gravity: scene.params.gravity,
            shape: sim.shape(),
            more_shapes: vec![sim.tool_shape(1).unwrap()],
            clock: "virtual".into(),
            rate_hz: scene.realtime.rate_hz,
            time_scale: scene.realtime.time_scale,
            voxel_scale: sim.fit().map_or(1.0, |f| f.chosen.voxel_scale),
        },
    )
    .unwrap();
    sim.record_to(rec.events.clone());
    let mut hands = Hands::default();
    for tick in 0..800 {
        if tick == 620 {
            // The blade becomes a pusher for a while, then cuts again.
            controls.command(Command::tool_mode(1, Some(ToolMode::Push)));
        }
        if tick == 660 {
            controls.command(Command::tool_mode(1, Some(ToolMode::Blade)));
        }
        sim.tick_with(&mut hands).unwrap();
    }
    assert_eq!(hands.tools[640][1].unwrap().1, ToolMode::Push);
    controls.command(Command::Stop);
    assert!(sim.tick_with(&mut hands).is_none());
    sim.end_recording();
    let hash = sim.state_hash();
    assert!(sim.cutter().totals().separations >= 32);
    drop(sim);
    rec.finish().unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("grm-recording 3\n"), "{}", &text[..40]);
    assert!(
        text.contains("\ntools 2\ntool capsule "),
        "{}",
        &text[..300]
    );
    assert!(text.contains("\nc 620 tool1-push\n"));

    let recording = record::read(&path).unwrap();
    assert_eq!(recording.header.more_shapes.len(), 1);
    let (mut fresh, _) = Sim::new(&scene, opts).unwrap();
    fresh.set_tool_shape(1, recording.header.more_shapes[0]);
    let (fresh, report) = rt::replay(fresh, &recording).unwrap();
    assert_eq!(report.ticks, 800);
    assert_eq!(
        fresh.state_hash(),
        hash,
        "the replay ends where the run did"
    );
    assert_eq!(recording.end.1, hash);
}
