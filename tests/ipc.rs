//! The loop's shared-memory services, in one process: a tracker's poses
//! move the tool, the feedback and stats arrive, snapshots hold every
//! vertex, a control message stops the run. Each test has its own
//! iceoryx2 file prefix, so parallel tests never meet.

use std::path::Path;
use std::time::{Duration, Instant};

use grm::config;
use grm::ipc::{self, IpcOptions, msg};
use grm::rt::{self, ClockKind, RunOptions, Sim, SimOptions};

fn options(test: &str) -> IpcOptions {
    IpcOptions {
        prefix: format!("grm-test/{test}"),
        file_prefix: Some(format!("grmt_{test}_")),
        snapshot_every: 5,
    }
}

#[test]
fn poses_in_feedback_stats_and_snapshots_out_control_stops() {
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let opts = options("roundtrip");
    let (sim, controls) = Sim::new(
        &scene,
        SimOptions {
            clock: ClockKind::Real,
            ..SimOptions::default()
        },
    )
    .unwrap();
    let nv = sim.model.vertex_count();
    let run_opts = RunOptions {
        ticks: Some(20_000),
        ipc: Some(opts.clone()),
        ..RunOptions::default()
    };
    let loop_thread = std::thread::spawn(move || rt::run(sim, controls, run_opts, None));

    // The tracker, the viewer and the logger: this thread.
    let node = ipc::node(&opts, "test-client").unwrap();
    let s_pose = ipc::services::pose(&node, &opts.prefix).unwrap();
    let s_control = ipc::services::control(&node, &opts.prefix).unwrap();
    let s_stats = ipc::services::stats(&node, &opts.prefix).unwrap();
    let s_feedback = ipc::services::feedback(&node, &opts.prefix).unwrap();
    let s_snapshot = ipc::services::snapshot(&node, &opts.prefix).unwrap();
    let pose = s_pose.publisher_builder().create().unwrap();
    let control = s_control.publisher_builder().create().unwrap();
    let stats = s_stats.subscriber_builder().create().unwrap();
    let feedback = s_feedback.subscriber_builder().create().unwrap();
    let snapshot = s_snapshot.subscriber_builder().create().unwrap();

    let t0 = Instant::now();
    let (mut ticks, mut last_tick, mut max_force, mut snaps) = (0u64, None, 0f64, 0);
    let mut seq = 0;
    // Press a ball into the top face (z = 32 mm) for a second.
    while t0.elapsed() < Duration::from_secs(2) {
        let s = t0.elapsed().as_secs_f32().min(1.0);
        seq += 1;
        pose.send_copy(msg::Pose {
            seq,
            timestamp_ns: t0.elapsed().as_nanos() as u64,
            position: [0.016, 0.016, 0.040 - 0.012 * s],
            orientation: [1.0, 0.0, 0.0, 0.0],
            mode: msg::MODE_PUSH,
            ..msg::Pose::default()
        })
        .unwrap();
        while let Some(r) = stats.receive().unwrap() {
            if let Some(prev) = last_tick {
                assert!(r.tick > prev, "stats in order");
            }
            last_tick = Some(r.tick);
            ticks += 1;
        }
        while let Some(f) = feedback.receive().unwrap() {
            max_force = max_force.max(f.force[2]);
        }
        while let Some(s) = snapshot.receive().unwrap() {
            let h = *s.user_header();
            assert_eq!(h.vertices as usize, nv);
            assert_eq!(s.payload().len(), 3 * nv);
            assert!(s.payload().iter().all(|x| x.is_finite()));
            snaps += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    control
        .send_copy(msg::Control {
            seq: 1,
            command: 8,
            _pad: 0,
        })
        .unwrap();
    let (_sim, report) = loop_thread.join().unwrap().unwrap();
    assert!(ticks > 100, "stats arrived: {ticks}");
    assert!(snaps > 10, "snapshots arrived: {snaps}");
    assert!(max_force > 0.0, "the tool pressed and felt the tissue");
    assert!(report.ticks < 20_000, "the control message stopped the run");
    let c = report.ipc.expect("ipc counts");
    assert!(c.poses > 0 && c.commands == 1, "{c:?}");
    assert_eq!(c.unknown_commands, 0);
    assert!(report.poses > 0);
}
