//! Running a loop on its own thread (pinned, SCHED_FIFO and locked memory
//! where permitted), with a scripted tool fed from another thread, a
//! progress line, and a stop on request; and replaying a recording.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use super::clock::RunClock;
use super::error::{Chain, ReplayError, RunError};
use super::input::{Command, Controls, Pose};
use super::record::{Event, Recording};
use super::report::{Report, Scheduling};
use super::setup::Script;
use super::sim::Sim;

/// SCHED_FIFO priority asked for (of 1..=99: high, below the kernel's
/// own threads at 99).
pub const FIFO_PRIORITY: i32 = 80;

/// How long a run goes and what it prints.
#[derive(Default)]
pub struct RunOptions {
    /// Stop after this many ticks.
    pub ticks: Option<u64>,
    /// Stop at the first tick scheduled this many seconds after the start.
    pub seconds: Option<f64>,
    /// Pin the loop's thread, ask for SCHED_FIFO and lock memory.
    pub scheduling: bool,
    /// Print a progress line on stderr (when it is a terminal).
    pub progress: bool,
    /// On the real clock: feed this trajectory's poses from a thread of
    /// its own, at the loop's rate.
    pub feed: Option<Arc<dyn Script>>,
    /// Makes what the loop publishes to and takes inputs from besides
    /// its channels (the CLI's shared-memory ports: `grm::ipc::outlet`),
    /// on the loop's thread.
    pub outlet: Option<super::MakeOutlet>,
}

/// Lets the calling thread run on the CPUs `cpus` only.
pub fn pin_to_cpus(cpus: std::ops::Range<usize>) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET stays in its bounds
    // for cpu < CPU_SETSIZE; the call only reads the set, for this thread.
    let ok = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for cpu in cpus {
            libc::CPU_SET(cpu, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    };
    if ok {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The number of CPUs, and so the last one's index plus one.
pub fn cpu_count() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Pins the calling thread to `cpu`, asks for SCHED_FIFO at
/// [`FIFO_PRIORITY`] and `mlockall(MCL_CURRENT | MCL_FUTURE)` (which
/// also faults in every page reserved so far), and says in one line what
/// was granted.
pub fn apply_scheduling(cpu: Option<usize>) -> Scheduling {
    let err = || std::io::Error::last_os_error();
    let mut s = Scheduling {
        policy: "SCHED_OTHER".into(),
        ..Scheduling::default()
    };
    let mut parts = Vec::new();
    if let Some(cpu) = cpu {
        match pin_to_cpus(cpu..cpu + 1) {
            Ok(()) => {
                s.pinned_cpu = Some(cpu);
                parts.push(format!("pinned to CPU {cpu}"));
            }
            Err(e) => parts.push(format!("pinning to CPU {cpu} refused ({e})")),
        }
    }
    let param = libc::sched_param {
        sched_priority: FIFO_PRIORITY,
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is this thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        s.policy = "SCHED_FIFO".into();
        s.priority = Some(FIFO_PRIORITY);
        parts.push(format!("SCHED_FIFO {FIFO_PRIORITY}"));
    } else {
        parts.push(format!("SCHED_FIFO refused ({}), SCHED_OTHER", err()));
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        s.memory_locked = true;
        parts.push("memory locked".into());
    } else {
        let e = err();
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: `lim` is a valid rlimit to write.
        unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) };
        let cur = if lim.rlim_cur == libc::RLIM_INFINITY {
            "unlimited".to_string()
        } else {
            format!("{} KiB", lim.rlim_cur / 1024)
        };
        parts.push(format!("mlockall refused ({e}; RLIMIT_MEMLOCK {cur})"));
    }
    s.summary = format!("scheduling: {}", parts.join("; "));
    s
}

/// The CPUs of the process's affinity set from the last down: the loop's
/// thread takes the first (the others keep the feeder, the recorder and
/// the rest of the system), the step's helper threads the next ones.
fn loop_cpus() -> Vec<usize> {
    let mut cpus = crate::model::allowed_cpus();
    cpus.reverse();
    cpus
}

/// Runs `sim` on a thread of its own until the ticks or seconds are done,
/// a stop command arrives, or `interrupt` is set (then a stop is sent, so
/// the report is still made). Returns the loop (for its state) and its
/// report.
pub fn run(
    mut sim: Sim,
    controls: Controls,
    opts: RunOptions,
    interrupt: Option<&'static AtomicBool>,
) -> Result<(Sim, Report), RunError> {
    let origin = Arc::new(AtomicU64::new(0));
    let progress = sim.progress.clone();
    let period = sim.params().period_ns();
    let time_scale = sim.params().time_scale;
    let limit_ticks = opts.ticks.unwrap_or(u64::MAX);
    let limit_ns = opts.seconds.map_or(u64::MAX, |s| (s * 1e9) as u64);
    let sched = opts.scheduling;
    let make_outlet = opts.outlet;
    let origin_rt = origin.clone();
    let rt = std::thread::Builder::new()
        .name("grm-rt".into())
        .spawn(move || {
            let s = if sched {
                let cpus = loop_cpus();
                let mut s = apply_scheduling(cpus.first().copied());
                if sim.threads() > 1 {
                    let helpers = sim.pipeline.ws.pool().schedule(&cpus, Some(FIFO_PRIORITY));
                    s.summary = format!("{}; {helpers}", s.summary);
                }
                s
            } else {
                Scheduling {
                    policy: "SCHED_OTHER".into(),
                    summary: "scheduling: not asked for".into(),
                    ..Scheduling::default()
                }
            };
            eprintln!("{}", s.summary);
            // The outlet is made here: shared-memory ports may not cross
            // threads.
            let mut outlet = match make_outlet.map(|make| make(&sim)).transpose() {
                Ok(o) => o,
                Err(e) => {
                    sim.progress.done.store(true, Relaxed);
                    return Err(RunError::Outlet(e));
                }
            };
            sim.restart_clock();
            if let RunClock::Real { origin } = sim.clock {
                origin_rt.store(origin, Relaxed);
            }
            while sim.ticks() < limit_ticks && sim.next_start_ns() < limit_ns {
                let r = match outlet.as_mut() {
                    Some(p) => {
                        let r = sim.tick_with(p.as_mut());
                        let n = p.unknown_commands();
                        sim.progress.unknown_commands.store(n, Relaxed);
                        r
                    }
                    None => sim.tick(),
                };
                if r.is_none() {
                    break;
                }
            }
            sim.end_recording();
            if let Some(p) = outlet.as_mut() {
                match p.finish(sim.stats().last()) {
                    Ok(c) => sim.outlet_counts = c,
                    Err(e) => eprintln!("{}", Chain(&e)),
                }
            }
            sim.progress.done.store(true, Relaxed);
            Ok((sim, s))
        })
        .map_err(|source| RunError::Spawn {
            thread: "the loop's",
            source,
        })?;
    let feeder = match opts.feed {
        Some(traj) => {
            let c = controls.clone();
            let progress = progress.clone();
            let origin = origin.clone();
            Some(
                std::thread::Builder::new()
                    .name("grm-feeder".into())
                    .spawn(move || feed(traj, c, (period, time_scale), &origin, &progress.done))
                    .map_err(|source| RunError::Spawn {
                        thread: "the feeder",
                        source,
                    })?,
            )
        }
        None => None,
    };
    let show = opts.progress && std::io::stderr().is_terminal();
    let total = opts
        .ticks
        .or(opts.seconds.map(|s| (s * 1e9 / period as f64) as u64));
    // The progress bar draws on stderr only (never stdout), and only on
    // a terminal; messages go above it.
    let bar = show.then(|| progress_bar(total));
    let say = |line: &str| match &bar {
        Some(b) => b.println(line),
        None => eprintln!("{line}"),
    };
    let mut stop_sent = false;
    // Bad input from outside is said once per kind, here (the loop only
    // counts it).
    let mut said = [false; 4];
    while !progress.done.load(Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
        for (k, (n, what)) in [
            (
                &progress.bad_poses,
                "a pose that is not finite or not a unit rotation",
            ),
            (
                &progress.jumps,
                "a pose further than the tool's top speed allows (max_tool_speed)",
            ),
            (
                &progress.parked,
                "no acceptable pose for pose_timeout_ms: the tool is parked until one arrives",
            ),
            (
                &progress.unknown_commands,
                "a control message whose command is none of the loop's (1 to 8)",
            ),
        ]
        .into_iter()
        .enumerate()
        {
            if !said[k] && n.load(Relaxed) > 0 {
                said[k] = true;
                say(&format!(
                    "run: {what} (rejected and counted in the report; said once)"
                ));
            }
        }
        if !stop_sent && interrupt.is_some_and(|f| f.load(Relaxed)) {
            stop_sent = controls.command(Command::Stop);
            say("run: stopping (interrupted); the report is still written");
        }
        if let Some(b) = &bar {
            b.set_position(progress.ticks.load(Relaxed));
            b.set_message(format!(
                "misses {} · {} elements · queue {}",
                progress.misses.load(Relaxed),
                progress.elements.load(Relaxed),
                progress.queue.load(Relaxed)
            ));
        }
    }
    if let Some(b) = bar {
        // The last line stays, as the hand-drawn one did.
        b.abandon();
    }
    let joined = rt.join().map_err(|_| RunError::Panicked)?;
    let (sim, sched) = joined?;
    if let Some(f) = feeder {
        let _ = f.join();
    }
    let mut report = sim.report(sched);
    report.invariants = Some(sim.invariants());
    Ok((sim, report))
}

/// Sends the trajectory's pose (at the run's time times `time_scale`) at
/// each period's start until `done`.
fn feed(
    traj: Arc<dyn Script>,
    c: Controls,
    (period, time_scale): (u64, f64),
    origin: &AtomicU64,
    done: &AtomicBool,
) {
    while origin.load(Relaxed) == 0 && !done.load(Relaxed) {
        std::thread::sleep(Duration::from_micros(100));
    }
    let origin = origin.load(Relaxed);
    let mut seq = 0;
    while !done.load(Relaxed) {
        let mut clock = RunClock::Real { origin };
        let now = crate::model::PhaseClock::now_ns(&mut clock);
        let (p, q) = crate::model::pose_parts(&traj.pose_at(now as f64 * 1e-9 * time_scale));
        c.pose(Pose {
            tool: 0,
            seq,
            position: p,
            orientation: q,
        });
        seq += 1;
        let next = (now / period + 1) * period;
        std::thread::sleep(Duration::from_nanos(next.saturating_sub(now)));
    }
}

/// Steps `sim` through `rec`'s ticks (on its own clock; nothing waits on
/// the virtual one) and returns its report. Refuses a recording that
/// dropped events.
pub fn replay(mut sim: Sim, rec: &Recording) -> Result<(Sim, Report), ReplayError> {
    let (_, _, dropped) = rec.end;
    if dropped > 0 {
        return Err(ReplayError::DroppedEvents { dropped });
    }
    sim.restart_clock();
    let mut commands = Vec::new();
    for e in &rec.events {
        match *e {
            Event::Command(_, c) => commands.push(c),
            Event::Tick(t) => {
                if t.tick != sim.ticks() {
                    return Err(ReplayError::SkippedTicks {
                        expected: sim.ticks(),
                        recorded: t.tick,
                    });
                }
                sim.replay_tick(&commands, &t);
                commands.clear();
            }
            Event::End { .. } => {}
        }
    }
    // Commands consumed by the tick that stopped (a reset with the stop).
    sim.apply_commands(&commands);
    let mut report = sim.report(Scheduling {
        policy: "SCHED_OTHER".into(),
        summary: "scheduling: replay".into(),
        ..Scheduling::default()
    });
    report.invariants = Some(sim.invariants());
    Ok((sim, report))
}

/// `grm run`'s progress bar: ticks done of `total` (a spinner when the
/// length is not known), with the misses, elements and queue after it.
fn progress_bar(total: Option<u64>) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    let (bar, template) = match total {
        Some(n) => (
            ProgressBar::new(n),
            "run: {bar:30} tick {pos}/{len} · {msg} · ETA {eta}",
        ),
        None => (
            ProgressBar::new_spinner(),
            "run: {spinner} tick {pos} · {msg}",
        ),
    };
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar.set_style(ProgressStyle::with_template(template).expect("a valid template"));
    bar
}
