//! `grm track [--trajectory FILE]`: an external tool tracker. It publishes
//! poses on the loop's `pose` service at its own rate, from a scripted
//! trajectory (standing in for a haptic device or an optical tracker),
//! and prints the feedback force the loop sends back. Between poses it
//! waits on the loop's event service (`<prefix>/events`), reading
//! feedback as it is published.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use grm::config::trajectory;
use grm::cut::ToolMode;
use grm::ipc::msg;

mod latency;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use iceoryx2::service::port_factory::PortFactory as _;

#[derive(clap::Args)]
pub struct Args {
    /// The poses to send (RON keyframes; default: the embedded demo's
    /// scalpel). Positions in voxels use `--scene`'s voxel size.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// The loop's services (and `--scene`, for the voxel size).
    #[command(flatten)]
    client: super::ClientArgs,
    /// Poses per second.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Stop after this long (default: the trajectory's duration plus 0.5 s).
    #[arg(long)]
    seconds: Option<f64>,
    /// Times the trajectory with the loop's time scale (simulated seconds
    /// per second).
    #[arg(long, default_value_t = 1.0)]
    time_scale: f64,
    /// Measures pose-in → feedback-out instead: this many round trips
    /// waiting on the loop's feedback event, then as many polling (a look
    /// every 100 µs), holding the trajectory's first pose; prints p50,
    /// p99, p99.9 and the largest of each (docs/ipc.md, "Latency").
    #[arg(long, value_name = "ROUND_TRIPS")]
    latency: Option<u32>,
    /// The tool the poses move and whose feedback is read: its index in
    /// the scene's `tools` (default 0, the one `tool`; `--latency` is tool
    /// 0's).
    #[arg(long, default_value_t = 0)]
    tool_id: u8,
}

fn mode_code(m: ToolMode) -> u8 {
    match m {
        ToolMode::Push => msg::MODE_PUSH,
        ToolMode::Blade => msg::MODE_BLADE,
        ToolMode::Grasp => msg::MODE_GRASP,
    }
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0,
        "--rate must be in (0, 100000], got {}",
        args.rate
    );
    anyhow::ensure!(
        args.time_scale.is_finite() && args.time_scale > 0.0,
        "--time-scale must be positive"
    );
    let (scene, opts) = args.client.resolve()?;
    let traj = match &args.trajectory {
        Some(p) => trajectory::load(p, scene.grid.voxel_size())?,
        None => trajectory::parse(
            grm::config::DEMO_TRAJECTORY,
            std::path::Path::new(grm::config::DEMO_TRAJECTORY_NAME),
            scene.grid.voxel_size(),
        )?,
    };
    let node = grm::ipc::node(&opts, "grm-track")?;
    let s_pose = grm::ipc::services::pose(&node, &opts.prefix)?;
    let s_feedback = grm::ipc::services::feedback(&node, &opts.prefix)?;
    let pose = s_pose
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose publisher: {e:?}"))?;
    let feedback = s_feedback
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("feedback subscriber: {e:?}"))?;
    let events = (grm::ipc::services::events(&node, &opts.prefix)?)
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("events listener: {e:?}"))?;
    if let Some(n) = args.latency {
        let held = grm::model::pose_parts(&traj.pose_at(0.0));
        let ports = (&pose, &feedback, &events);
        let services = (&s_pose, &s_feedback);
        return latency::measure(n, held, mode_code(traj.mode), ports, services);
    }
    let seconds = args
        .seconds
        .unwrap_or(traj.duration() / args.time_scale + 0.5);
    let period = Duration::from_secs_f64(1.0 / args.rate);
    eprintln!(
        "track: {}/pose at {} Hz for {seconds:.1} s ({} keyframes, mode {:?})",
        opts.prefix,
        args.rate,
        traj.len(),
        traj.mode
    );
    let t0 = Instant::now();
    let mut seq = 0u64;
    let mut tally = Tally {
        tool_id: args.tool_id,
        ..Tally::default()
    };
    let mut next = t0;
    // iceoryx2 0.10 makes a connection only when it sees the other side's
    // list of ports change, and a failed one is only logged: a pose
    // publisher that reaches fewer subscribers than are registered, or
    // feedback that does not come although the loop's publisher is there,
    // is nudged (a port made and dropped on the service makes its ports
    // try again), after 250 ms and then at doubling waits.
    let (mut pose_nudge, mut feedback_nudge) =
        (grm::ipc::Nudge::default(), grm::ipc::Nudge::default());
    let (mut send_errors, mut nudges) = (0u64, 0u64);
    // Ctrl-C or SIGTERM ends it early, with its summary.
    let stop = super::output::stop_on_signals()?;
    while t0.elapsed().as_secs_f64() < seconds && !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let t = t0.elapsed().as_secs_f64() * args.time_scale;
        // The wire keeps plain arrays.
        let (p, q) = grm::model::pose_parts(&traj.pose_at(t));
        seq += 1;
        let sent = pose.send_copy(msg::Pose {
            seq,
            timestamp_ns: t0.elapsed().as_nanos() as u64,
            position: p,
            orientation: q,
            mode: mode_code(traj.mode),
            tool_id: args.tool_id,
            ..msg::Pose::default()
        });
        let short = match sent {
            Ok(n) => n < s_pose.dynamic_config().number_of_subscribers(),
            Err(e) => {
                if send_errors == 0 {
                    eprintln!("track: sending a pose failed: {e:?}");
                }
                send_errors += 1;
                false
            }
        };
        if pose_nudge.check(short, Instant::now()) {
            grm::ipc::nudge_publishers(&s_pose);
            nudges += 1;
        }
        let got = tally.drain(&feedback);
        let silent = !got && s_feedback.dynamic_config().number_of_publishers() > 0;
        if feedback_nudge.check(silent, Instant::now()) {
            grm::ipc::nudge_subscribers(&s_feedback);
            nudges += 1;
        }
        next += period;
        // Until the next pose is due, wait on the loop's events (not a
        // sleep): feedback is read as it comes.
        loop {
            let now = Instant::now();
            if next <= now {
                // Behind by more than a period: no burst to catch up.
                next = now.checked_sub(period).map_or(next, |e| next.max(e));
                break;
            }
            let _ = events.timed_wait(|_| {}, next - now);
            tally.drain(&feedback);
        }
    }
    let Tally {
        received,
        contact_ticks,
        max_force,
        receive_errors,
        ..
    } = tally;
    eprintln!("track: {send_errors} send errors, {receive_errors} receive errors, {nudges} nudges");
    say!(
        "track: {seq} poses sent; {received} feedback samples, {contact_ticks} in contact, largest |F| {max_force:.4} N"
    );
    Ok(ExitCode::SUCCESS)
}

/// What came back: feedback samples, those in contact, the largest force,
/// and a line a second.
struct Tally {
    /// The tool whose samples count (the others' are skipped).
    tool_id: u8,
    received: u64,
    contact_ticks: u64,
    max_force: f64,
    receive_errors: u64,
    last_print: Instant,
}

impl Default for Tally {
    fn default() -> Self {
        Tally {
            tool_id: 0,
            received: 0,
            contact_ticks: 0,
            max_force: 0.0,
            receive_errors: 0,
            last_print: Instant::now(),
        }
    }
}

impl Tally {
    /// Takes every waiting feedback sample; whether one came.
    fn drain(&mut self, feedback: &Subscriber<ipc::Service, msg::Feedback, ()>) -> bool {
        let mut got = false;
        loop {
            let f = match feedback.receive() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => {
                    if self.receive_errors == 0 {
                        eprintln!("track: receiving feedback failed: {e:?}");
                    }
                    self.receive_errors += 1;
                    break;
                }
            };
            got = true;
            if f.tool_id != self.tool_id {
                continue;
            }
            self.received += 1;
            let m = f.force.iter().map(|x| x * x).sum::<f64>().sqrt();
            if f.contacts > 0 {
                self.contact_ticks += 1;
            }
            self.max_force = self.max_force.max(m);
            if self.last_print.elapsed() >= Duration::from_secs(1) {
                self.last_print = Instant::now();
                say!(
                    "tick {} force ({:+.4}, {:+.4}, {:+.4}) N, |F| {m:.4} N, {} contacts",
                    f.tick,
                    f.force[0],
                    f.force[1],
                    f.force[2],
                    f.contacts
                );
            }
        }
        got
    }
}
