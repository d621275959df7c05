//! Errors a caller can match (issue 14): each fallible operation of the
//! library returns its own enum, and a caller tells the cases apart by
//! variant, not by reading the message. Each test makes one case happen
//! and matches it: a prefix that is not a valid service name (directly,
//! and through the loop's outlet, where the ports' error arrives boxed
//! and is downcast), a bad iceoryx2 file prefix, a blade given a sphere,
//! and replays of a recording with drops and of one with a tick missing.

#[path = "common/looped.rs"]
mod looped;

use std::path::Path;

use grm::config::{self, trajectory};
use grm::ipc::{self, NodeError, PortsError, ServiceError};
use grm::rt::record::{self, Event};
use grm::rt::{
    self, ClockKind, OutletError, ReplayError, RunError, RunOptions, Sim, SimError, SimOptions,
    ToolShapeError,
};

fn cube() -> config::Scene {
    config::load(Path::new("configs/scenes/cube-32.ron")).unwrap()
}

/// Longer than iceoryx2's longest service name.
fn too_long() -> String {
    "p".repeat(300)
}

#[test]
fn a_prefix_too_long_for_a_service_name_is_a_name_error() {
    match ipc::service_name(&too_long(), "stats") {
        Err(ServiceError::Name { name, .. }) => assert!(name.ends_with("/stats"), "{name}"),
        other => panic!("expected ServiceError::Name, got {other:?}"),
    }
}

#[test]
fn a_bad_file_prefix_is_a_file_prefix_error() {
    let mut opts = looped::ipc_options("bad-file-prefix", 0, 0);
    opts.file_prefix = Some("no/slashes".into());
    match ipc::node(&opts, "grm-test") {
        Err(NodeError::FilePrefix { prefix, .. }) => assert_eq!(prefix, "no/slashes"),
        other => panic!("expected NodeError::FilePrefix, got {:?}", other.err()),
    }
}

#[test]
fn the_outlet_s_error_reaches_the_caller_of_run_and_downcasts_to_the_ports_error() {
    let scene = cube();
    let (sim, controls) = looped::sim_on(&scene, ClockKind::Virtual);
    let mut opts = looped::ipc_options("outlet-error", 0, 0);
    opts.prefix = too_long();
    let run = rt::run(
        sim,
        controls,
        RunOptions {
            ticks: Some(10),
            outlet: Some(ipc::outlet(opts)),
            ..RunOptions::default()
        },
        None,
    );
    let Err(RunError::Outlet(OutletError::Make(e))) = run else {
        panic!("expected RunError::Outlet(OutletError::Make(_))");
    };
    match e.downcast_ref::<PortsError>() {
        Some(PortsError::Service(ServiceError::Name { .. })) => {}
        other => panic!("expected PortsError::Service(ServiceError::Name), got {other:?}"),
    }
}

#[test]
fn a_blade_with_a_sphere_is_a_tool_shape_error_at_its_mode() {
    let scene = cube();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("blade.ron");
    std::fs::write(
        &path,
        "Trajectory(\n    mode: Blade,\n    keyframes: [(t: 0.0, position: (8, 8, 20))],\n)\n",
    )
    .unwrap();
    let t = trajectory::load(&path, scene.grid.voxel_size()).unwrap();
    let made = Sim::new(
        &scene,
        SimOptions {
            clock: ClockKind::Virtual,
            trajectory: Some(std::sync::Arc::new(t)),
            ..SimOptions::default()
        },
    );
    match made {
        Err(SimError::ToolShape(ToolShapeError::NeedsEdge(e))) => {
            // The trajectory file's own error, located at its `mode`.
            assert!(e.to_string().contains("blade.ron:2:5: `mode`"), "{e}");
        }
        Err(e) => panic!("expected SimError::ToolShape, got {e:?}"),
        Ok(_) => panic!("a blade with a sphere was taken"),
    }
}

/// A recording of `ticks` ticks of the cube on the virtual clock, read
/// back.
fn recording(scene: &config::Scene, ticks: u64) -> (record::Recording, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rec");
    let (mut sim, _c) = looped::sim_on(scene, ClockKind::Virtual);
    let rec = record::Recorder::start(
        &path,
        &record::Header {
            scene: None,
            scene_hash: Some(scene.content_hash()),
            voxel_model: false,
            gravity: scene.params.gravity,
            shape: sim.shape(),
            more_shapes: Vec::new(),
            clock: "virtual".into(),
            rate_hz: scene.realtime.rate_hz,
            time_scale: scene.realtime.time_scale,
            voxel_scale: 1.0,
        },
    )
    .unwrap();
    sim.record_to(rec.events.clone());
    for _ in 0..ticks {
        sim.tick().unwrap();
    }
    sim.end_recording();
    rec.finish().unwrap();
    (record::read(&path).unwrap(), dir)
}

#[test]
fn replays_of_a_recording_with_drops_or_a_missing_tick_are_told_apart() {
    let scene = cube();
    let (rec, _dir) = recording(&scene, 5);
    let fresh = || looped::sim_on(&scene, ClockKind::Virtual).0;
    assert!(rt::replay(fresh(), &rec).is_ok(), "the recording as made");

    let mut dropped = rec.clone();
    dropped.end.2 = 3;
    match rt::replay(fresh(), &dropped) {
        Err(ReplayError::DroppedEvents { dropped: 3 }) => {}
        other => panic!("expected ReplayError::DroppedEvents, got {:?}", other.err()),
    }

    let mut gap = rec.clone();
    let tick_1 = |e: &Event| matches!(e, Event::Tick(t) if t.tick == 1);
    assert!(gap.events.iter().any(tick_1), "five ticks recorded");
    gap.events.retain(|e| !tick_1(e));
    match rt::replay(fresh(), &gap) {
        Err(ReplayError::SkippedTicks {
            expected: 1,
            recorded: 2,
        }) => {}
        other => panic!("expected ReplayError::SkippedTicks, got {:?}", other.err()),
    }
}
