//! Issue 13: a tracker that attaches while the loop runs must always be
//! connected, both ways. Trackers attach to one running loop and leave,
//! again and again, each with a node and ports of its own (made and
//! dropped per attach, as a tracker process does), and every attach must
//! move the tool (a snapshot shows the tool where that tracker put it)
//! and get the loop's feedback. No timing is asserted: the waits have
//! generous deadlines, and what is checked is what arrived.

#[path = "common/looped.rs"]
mod looped;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "common/procs.rs"]
mod procs;

use grm::config;
use grm::ipc::{self, IpcOptions, msg};
use grm::rt::{self, ClockKind, RunOptions};

/// A small block (cheap ticks), anchored at its base; the trackers hold
/// the tool far above it.
const SCENE: &str = "Scene(
    volume: (voxel_size: 0.001, dims: (8, 8, 8), shapes: [Add(Box(min: (0, 0, 0), max: (8, 8, 8)))]),
    anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
)";

/// Where attach `k` holds the tool: far above the block, a millimetre to
/// one side or the other of the last attach's place (within the jump
/// limit), and a micrometre per attach apart, so that a snapshot says
/// which attach's pose the loop took.
fn place(k: u32) -> [f32; 3] {
    [
        0.004 + 0.001 * (k % 2) as f32 + 1e-6 * k as f32,
        0.004,
        0.040,
    ]
}

/// How long an attach may take to be seen both ways: generous, for a
/// loaded machine (an attach takes a few milliseconds here).
const DEADLINE: Duration = Duration::from_secs(20);

/// What one attach saw: the loop took its pose (a snapshot showed the
/// tool at its place), and feedback reached it.
#[derive(Debug, Default)]
struct Attach {
    moved: bool,
    feedback: u64,
}

/// A tracker in this process: its own node, a pose publisher and a
/// feedback subscriber, made here. It sends its place until `watch`'s
/// snapshots show the tool there and its own feedback has arrived, or
/// `deadline` passes. `previous` (the last tracker's node and ports, if
/// it has not left yet) is dropped once this one's ports exist. Returns
/// what it saw, and its own node and ports (dropping them detaches it).
fn attach(
    opts: &IpcOptions,
    k: u32,
    previous: &mut Option<Box<dyn std::any::Any>>,
    watch: &mut dyn FnMut() -> Option<[f32; 3]>,
    deadline: Duration,
) -> (Attach, Box<dyn std::any::Any>) {
    let node = ipc::node(opts, &format!("tracker-{k}")).unwrap();
    let s_pose = ipc::services::pose(&node, &opts.prefix).unwrap();
    let s_feedback = ipc::services::feedback(&node, &opts.prefix).unwrap();
    let pose = s_pose.publisher_builder().create().unwrap();
    let feedback = s_feedback.subscriber_builder().create().unwrap();
    let p = place(k);
    let mut a = Attach::default();
    // The last tracker leaves now, after this one's ports exist (a new
    // tracker started before the old one has quit), or already has.
    drop(previous.take());
    let t0 = Instant::now();
    let mut seq = 0;
    while !(a.moved && a.feedback > 0) && t0.elapsed() < deadline {
        // A tracker restarts its sequence numbers: each its own.
        seq += 1;
        let _ = pose.send_copy(msg::Pose {
            seq,
            timestamp_ns: t0.elapsed().as_nanos() as u64,
            position: p,
            orientation: [1.0, 0.0, 0.0, 0.0],
            mode: msg::MODE_PUSH,
            ..msg::Pose::default()
        });
        while let Ok(Some(_)) = feedback.receive() {
            a.feedback += 1;
        }
        while let Some(at) = watch() {
            a.moved |= at == p;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let ports: Box<dyn std::any::Any> = Box::new((pose, feedback, s_pose, s_feedback, node));
    (a, ports)
}

#[test]
fn issue_13_every_one_of_120_attaches_moves_the_tool_and_gets_feedback() {
    let scene = config::parse(SCENE, Path::new("attach.ron"), None).unwrap();
    let opts = looped::ipc_options("attach", 1, 0);
    let (sim, controls) = looped::sim_on(&scene, ClockKind::Real);
    let progress = sim.progress.clone();
    let run_opts = RunOptions {
        seconds: Some(600.0),
        outlet: Some(ipc::outlet(opts.clone())),
        ..RunOptions::default()
    };
    let loop_thread = std::thread::spawn(move || rt::run(sim, controls, run_opts, None));

    // A viewer that stays for the whole run: it reads where the loop had
    // the tool, from the snapshots' headers.
    let viewer = ipc::node(&opts, "viewer").unwrap();
    let s_snapshot = ipc::services::snapshot(&viewer, &opts.prefix).unwrap();
    let snapshots = s_snapshot.subscriber_builder().create().unwrap();
    let s_control = ipc::services::control(&viewer, &opts.prefix).unwrap();
    let control = s_control.publisher_builder().create().unwrap();
    let t0 = Instant::now();
    while progress.ticks.load(std::sync::atomic::Ordering::Relaxed) == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the loop never ticked"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut watch = || {
        snapshots
            .receive()
            .ok()
            .flatten()
            .map(|s| s.user_header().tool_position)
    };

    let attaches = 120;
    let mut failed = Vec::new();
    let mut previous = None;
    for k in 0..attaches {
        let (a, ports) = attach(&opts, k, &mut previous, &mut watch, DEADLINE);
        if !(a.moved && a.feedback > 0) {
            failed.push((k, a));
        }
        // Every other tracker leaves before the next one comes; the
        // others stay until the next one's ports are made.
        if k % 2 == 0 {
            drop(ports);
        } else {
            previous = Some(ports);
        }
    }
    drop(previous);
    control
        .send_copy(msg::Control {
            seq: 1,
            command: 8,
            _pad: 0,
        })
        .unwrap();
    let (_sim, report) = loop_thread.join().unwrap().unwrap();
    assert!(
        failed.is_empty(),
        "{} of {attaches} attaches were not connected both ways: {failed:?}\n{:?}",
        failed.len(),
        report.ipc
    );
    assert_eq!(report.rejected_poses, 0);
    // No receive on the loop's side failed (a connection it could not make).
    assert_eq!(report.ipc.expect("ipc counts").receive_errors, 0);
}

/// Feedback samples a tracker's last line says it received (`grm track`
/// and `track.py` print the same line).
fn feedback_samples(out: &str) -> u64 {
    let last = out.lines().last().unwrap_or_default();
    last.split("; ")
        .nth(1)
        .and_then(|f| f.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

/// The same with tracker processes, `grm track` and the Python tracker,
/// against a `grm run` process: each one's pose reaches the loop (a
/// viewer here sees the tool at its place) and feedback reaches it (it
/// says how many samples it got).
#[test]
fn issue_13_every_tracker_process_that_attaches_moves_the_tool_and_gets_feedback() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let grm = |args: &[&str]| procs::command(Path::new(env!("CARGO_BIN_EXE_grm")), root, args);
    let py = procs::python_env(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("py-tracker"),
        root,
        &["tools/tracker/requirements.txt"],
        "import iceoryx2",
    );
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let fp = "grmp_attach_";
    let ipc = ["--ipc-prefix", "attach", "--ipc-file-prefix", fp];
    let opts = IpcOptions {
        prefix: "attach".into(),
        file_prefix: Some(fp.into()),
        snapshot_every: 1,
        topology_chunk: 0,
    };
    let run_err = d("run.err");
    let run = procs::spawn(
        grm(&[
            &[
                "run",
                "cube:8",
                "--seconds",
                "600",
                "--no-rt",
                "--snapshot-every",
                "1",
                "--topology-chunk",
                "0",
                "--report",
                &d("run.json"),
            ][..],
            &ipc[..],
        ]
        .concat()),
        &run_err,
    );
    procs::wait_for(&run_err, "ipc: services");
    let viewer = ipc::node(&opts, "viewer").unwrap();
    let s_snapshot = ipc::services::snapshot(&viewer, &opts.prefix).unwrap();
    let snapshots = s_snapshot.subscriber_builder().create().unwrap();
    let s_control = ipc::services::control(&viewer, &opts.prefix).unwrap();
    let control = s_control.publisher_builder().create().unwrap();

    let mut failed = Vec::new();
    let (rust, python) = (12, 4);
    for k in 0..rust + python {
        let p = place(k);
        let traj = d(&format!("t{k}.ron"));
        std::fs::write(
            &traj,
            format!(
                "Trajectory(units: Metres, keyframes: [(t: 0.0, position: ({:?}, {:?}, {:?}))])",
                p[0], p[1], p[2]
            ),
        )
        .unwrap();
        // Each tracker runs until the viewer has seen it move the tool (or
        // the deadline), then is stopped as a user would (SIGTERM), so a
        // loaded machine's slow start-up cannot end it first.
        let mut tracker = if k < rust {
            grm(&[
                &["track", "--trajectory", &traj, "--seconds", "120"][..],
                &ipc[..],
            ]
            .concat())
        } else {
            let mut c = Command::new(&py);
            c.current_dir(root)
                .args([
                    "tools/tracker/track.py",
                    "--trajectory",
                    &traj,
                    "--seconds",
                    "120",
                ])
                .args(ipc)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped());
            c
        };
        let mut child = tracker.spawn().unwrap();
        let mut moved = false;
        // Watch the snapshots while the tracker runs.
        let t0 = std::time::Instant::now();
        while !moved && t0.elapsed() < DEADLINE && child.try_wait().unwrap().is_none() {
            while let Ok(Some(s)) = snapshots.receive() {
                moved |= s.user_header().tool_position == p;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // A moment more for its feedback, then stop it.
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: sends SIGTERM to the child we spawned.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let (out, err) = procs::finish(child, "a tracker");
        let n = feedback_samples(&out);
        if !(moved && n > 0) {
            failed.push(format!(
                "attach {k}: moved {moved}, {n} feedback samples\n{out}{err}"
            ));
        }
    }
    control
        .send_copy(msg::Control {
            seq: 1,
            command: 8,
            _pad: 0,
        })
        .unwrap();
    procs::finish(run, "grm run");
    let r = procs::json(Path::new(&d("run.json")));
    assert!(
        failed.is_empty(),
        "{} of {} tracker processes were not connected both ways:\n{}\n{r:#}",
        failed.len(),
        rust + python,
        failed.join("\n")
    );
    assert_eq!(r["rejected_poses"], 0);
    assert_eq!(r["ipc"]["receive_errors"], 0, "{r:#}");
}
