//! Issue 15, must show: a tracker pressing a ball into liver through
//! shared memory reads a force within 25 % of Hertz,
//! `F = 4/3 · E/(1−ν²) · √R · d^1.5`.
//!
//! The loop runs `rt::run` with the shared-memory outlet (`ipc::outlet`)
//! on a thread of its own; the tracker is this test's thread, with a node
//! and ports of its own, as a tracker process has: it publishes the
//! ball's pose on `<prefix>/pose` and reads the force the loop sends back
//! on `<prefix>/feedback` — the force compared with Hertz is the feedback
//! sample's, as a haptic device would render it. It also reads the stats
//! records (`<prefix>/stats`) for the iterations each tick ran, and stops
//! the loop on `<prefix>/control`.
//!
//! The geometry is `grm validate`'s Hertz case (`src/cli/validate/`): a
//! block of 40 × 40 × 36 voxels of 1 mm anchored at its base, no gravity,
//! a ball of R = 8 mm pressed d = R/5 = 1.6 mm into the middle of its top
//! face over 0.2 s. The contact radius `√(R d)` is 3.58 mm (3.6 voxels),
//! the block 11.2 contact radii across and 10.1 deep. The material is the
//! library's liver as it is (`configs/materials.ron`: E 5 kPa, ν 0.45,
//! 1060 kg/m³, damping ratio 0.1 at 10 Hz). The model is
//! `Implicit(iterations: 10, rho: 0)`, the iterations `grm validate`'s
//! figures use (docs/model.md, "The implicit mode"), with liver's ν held
//! by the volume term.
//!
//! The loop runs on the **virtual clock** (`ClockKind::Virtual`): on the
//! real clock a tick of this block (40–60 ms in a release build) is far
//! over the 1 ms budget, and the planner would trade the implicit mode's
//! iterations for time, down to a quarter of them — the force would then
//! depend on how fast and how loaded the machine is. On the virtual clock
//! time advances only by the cost table's charges and the next tick
//! starts as soon as the last one is done, so every tick runs the same
//! work whatever the machine. The cost table prices this block's tick
//! over the budget too (10 virtual seconds passed in 1,112 ticks), so
//! `SimOptions::fixed_iterations` keeps the planner from trading the
//! iterations on that price, as `grm validate` does; the test checks on
//! the stats service that every tick ran all ten.
//!
//! The tracker answers each feedback sample with the pose for the tick
//! after it (a ramp of the depth over 200 ticks, then held), so the ramp
//! is in simulated time however far the loop runs ahead; it is at rest
//! when two consecutive windows of 100 ticks' feedback differ by less
//! than 1 % of their mean and the force moved by less than 1 % within
//! the last one, and then it stops the loop over the control service.

use std::path::Path;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use grm::config;
use grm::ipc::{self, IpcOptions, msg};
use grm::rt::{self, ClockKind, RunOptions, Sim, SimOptions};

/// Voxel edge, m.
const H: f64 = 1e-3;
/// The block, voxels: `grm validate`'s Hertz case at R = 8.
const DIMS: [u32; 3] = [40, 40, 36];
/// The ball's radius, m.
const R: f64 = 8e-3;
/// How deep it is pressed, m (R/5).
const D: f64 = R / 5.0;
/// Ticks over which the ball reaches its depth (0.2 s at 1 kHz).
const RAMP_TICKS: u64 = 200;
/// Ticks per window of the rest test (0.1 s).
const WINDOW_TICKS: u64 = 100;
/// At rest: two consecutive windows' mean forces within this share of
/// each other, and the force within this share of its mean inside the
/// last one — 25 times finer than the bound the force is held to.
const REST: f64 = 0.01;
/// Liver, `configs/materials.ron`.
const LIVER_E_PA: f64 = 5000.0;
const LIVER_NU: f64 = 0.45;
/// Most ticks the loop runs (a backstop: it comes to rest in about
/// 1,200).
const CAP_TICKS: u64 = 5000;
/// A generous wall-clock deadline for a loaded machine.
const DEADLINE: Duration = Duration::from_secs(1800);

fn scene(mode: &str) -> config::Scene {
    let [x, y, z] = DIMS;
    let src = format!(
        "Scene(
            volume: (voxel_size: {H:?}, dims: ({x}, {y}, {z}),
                     shapes: [Add(Box(min: (0, 0, 0), max: ({x}, {y}, {z})))]),
            material: (material: \"liver\"),
            anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
            model: (mode: {mode}, gravity: (0, 0, 0)),
            tool: (shape: Sphere(radius: {r:?})),
            cutting: (tearing: false),
            realtime: (fit: Off),
        )",
        r = R / H,
    );
    config::parse(&src, Path::new("hertz.ron"), None).unwrap()
}

/// Hertz's force for liver, N.
fn hertz() -> f64 {
    4.0 / 3.0 * LIVER_E_PA / (1.0 - LIVER_NU * LIVER_NU) * R.sqrt() * D.powf(1.5)
}

/// The ball's centre for tick `t`: above the middle of the top face,
/// pressed `D · min(1, t / RAMP_TICKS)` into it.
fn place(t: u64) -> [f32; 3] {
    let depth = D * (t as f64 / RAMP_TICKS as f64).min(1.0);
    let c = DIMS[0] as f64 * H / 2.0;
    [c as f32, c as f32, (DIMS[2] as f64 * H + R - depth) as f32]
}

/// What the tracker read: the force at rest (N, up), the ticks it took,
/// whether it came to rest, the iterations the ticks ran (least, most).
#[derive(Debug)]
struct Pressed {
    force: f64,
    ticks: u64,
    settled: bool,
    iterations: (u32, u32),
    windows: Vec<f64>,
}

/// Runs the loop of `mode` and the tracker against it.
fn press(test: &str, mode: &str) -> Pressed {
    let scene = scene(mode);
    // Services of this test's own (prefix and file prefix), so that
    // parallel tests never meet; no snapshots or topology.
    let opts = IpcOptions {
        prefix: format!("grm-test/{test}"),
        file_prefix: Some(format!("grmt_{test}_")),
        snapshot_every: 0,
        topology_chunk: 0,
    };
    let (sim, controls) = Sim::new(
        &scene,
        SimOptions {
            clock: ClockKind::Virtual,
            fixed_iterations: true,
            ..SimOptions::default()
        },
    )
    .unwrap();
    let progress = sim.progress.clone();
    let run_opts = RunOptions {
        ticks: Some(CAP_TICKS),
        outlet: Some(ipc::outlet(opts.clone())),
        ..RunOptions::default()
    };
    let loop_thread = std::thread::spawn(move || rt::run(sim, controls, run_opts, None));

    let node = ipc::node(&opts, "tracker").unwrap();
    let s_pose = ipc::services::pose(&node, &opts.prefix).unwrap();
    let s_feedback = ipc::services::feedback(&node, &opts.prefix).unwrap();
    let s_stats = ipc::services::stats(&node, &opts.prefix).unwrap();
    let s_control = ipc::services::control(&node, &opts.prefix).unwrap();
    let pose = s_pose.publisher_builder().create().unwrap();
    let feedback = s_feedback.subscriber_builder().create().unwrap();
    let stats = s_stats.subscriber_builder().create().unwrap();
    let control = s_control.publisher_builder().create().unwrap();

    let t0 = Instant::now();
    let mut seq = 0u64;
    let mut send = |tick: u64| {
        seq += 1;
        let _ = pose.send_copy(msg::Pose {
            seq,
            timestamp_ns: t0.elapsed().as_nanos() as u64,
            position: place(tick),
            orientation: [1.0, 0.0, 0.0, 0.0],
            mode: msg::MODE_PUSH,
            ..msg::Pose::default()
        });
    };
    let mut out = Pressed {
        force: f64::NAN,
        ticks: 0,
        settled: false,
        iterations: (u32::MAX, 0),
        windows: Vec::new(),
    };
    // The window being summed: its index, sum, least, most, samples.
    let (mut window, mut sum, mut lo, mut hi, mut n) = (0u64, 0.0, f64::INFINITY, 0.0f64, 0u64);
    let mut last_tick = None;
    let mut last_send = Instant::now();
    send(0);
    while !out.settled && t0.elapsed() < DEADLINE && !loop_thread.is_finished() {
        let mut got = false;
        while let Ok(Some(f)) = feedback.receive() {
            if f.tool_id != 0 {
                continue;
            }
            got = true;
            last_tick = Some(f.tick);
            out.ticks = f.tick + 1;
            // Only ticks after the ramp, with the ball in the tissue.
            if f.tick < RAMP_TICKS || f.tool == 0 {
                continue;
            }
            let w = (f.tick - RAMP_TICKS) / WINDOW_TICKS;
            if w != window {
                if n > 0 {
                    let mean = sum / n as f64;
                    let still = out
                        .windows
                        .last()
                        .is_some_and(|p| (mean - p).abs() < REST * mean.abs());
                    out.windows.push(mean);
                    out.force = mean;
                    if still && hi - lo < REST * mean.abs() && w == window + 1 {
                        out.settled = true;
                    }
                }
                (window, sum, lo, hi, n) = (w, 0.0, f64::INFINITY, 0.0, 0);
            }
            let fz = f.force[2];
            sum += fz;
            lo = lo.min(fz);
            hi = hi.max(fz);
            n += 1;
        }
        while let Ok(Some(s)) = stats.receive() {
            let it = s.iterations;
            out.iterations = (out.iterations.0.min(it), out.iterations.1.max(it));
        }
        // Each tick's feedback answered with the next tick's pose; and
        // the last pose again now and then while the loop is busy, as a
        // tracker keeps sending.
        if got || last_send.elapsed() > Duration::from_millis(50) {
            send(last_tick.map_or(0, |t| t + 1));
            last_send = Instant::now();
        }
        if !got {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    control
        .send_copy(msg::Control {
            seq: 1,
            command: 8,
            _pad: 0,
        })
        .unwrap();
    let (_sim, report) = loop_thread.join().unwrap().unwrap();
    assert_eq!(report.rejected_poses, 0, "{report:?}");
    assert_eq!(report.too_fast_poses, 0, "poses rejected as jumps");
    assert!(progress.ticks.load(Relaxed) > 0);
    while let Ok(Some(s)) = stats.receive() {
        let it = s.iterations;
        out.iterations = (out.iterations.0.min(it), out.iterations.1.max(it));
    }
    out
}

/// 11 s in a release build (801 ticks of 10 sweeps, load 2.3) and 29 s
/// in a test build (load 2.9; 57 s at load 5.4); 337 s there before the
/// volume and isotropic-affine terms were lane-wide kernels and the
/// sweeps ran on the pool, when it was left out of the test build.
#[test]
fn a_tracker_pressing_a_ball_into_liver_through_shared_memory_reads_hertz_within_25_percent() {
    // The geometry the issue asks for.
    let a = (R * D).sqrt();
    const { assert!(D <= R / 5.0 + 1e-12, "depth at most R/5") };
    assert!(a / H >= 3.0, "contact radius {:.2} voxels", a / H);
    assert!(DIMS[0] as f64 * H >= 10.0 * a && DIMS[2] as f64 * H >= 10.0 * a);

    let p = press("hertz_liver", "Implicit(iterations: 10, rho: 0.0)");
    let f = hertz();
    let ratio = p.force / f;
    eprintln!(
        "tracker read {:.2} mN at rest after {} ticks, Hertz {:.2} mN (E {LIVER_E_PA} Pa, ν {LIVER_NU}): ratio {ratio:.3}; iterations {:?}; windows {:?}",
        p.force * 1e3,
        p.ticks,
        f * 1e3,
        p.iterations,
        p.windows
    );
    assert!(p.settled, "not at rest: {p:?}");
    assert!(
        (0.75..=1.25).contains(&ratio),
        "the tracker read {:.2} mN, Hertz {:.2} mN: ratio {ratio:.3} ({p:?})",
        p.force * 1e3,
        f * 1e3
    );
    assert_eq!(p.iterations, (10, 10), "every tick ran the ten iterations");
}
