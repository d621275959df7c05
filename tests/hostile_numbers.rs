//! Issue 13, hostile numbers: a trajectory spanning 1e7 s made `grm cut`
//! and `grm run` hang (1e10 ticks), and `grm cut --budget 4294967295`
//! aborted on a 34 GB histogram. Every count that sizes memory or a run's
//! work is now range-checked before anything is built (exit 2, the flag
//! or the key's location and the range said).

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `grm args` with its address space limited to 4 GB (so that a
/// huge allocation fails at once instead of swapping) and killed after
/// 60 s: a hang guard, not a timing assertion. `None` when it was killed.
fn grm_guarded(args: &[&str]) -> Option<Output> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grm"));
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    // SAFETY: between fork and exec only setrlimit is called, which is
    // async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 4 << 30,
                rlim_max: 4 << 30,
            };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let mut child = cmd.spawn().expect("run grm");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = child.wait().unwrap();
    let (mut stdout, mut stderr) = (Vec::new(), Vec::new());
    child
        .stdout
        .take()
        .unwrap()
        .read_to_end(&mut stdout)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_end(&mut stderr)
        .unwrap();
    Some(Output {
        status,
        stdout,
        stderr,
    })
}

/// Asserts `grm args` finished with exit 2 and said every one of `says`.
fn refused(args: &[&str], says: &[&str]) {
    let out = grm_guarded(args).unwrap_or_else(|| panic!("{args:?} still ran after 60 s"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for s in says {
        assert!(err.contains(s), "{args:?} should say `{s}`: {err}");
    }
}

const CUT_32: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/configs/trajectories/cut-cube-32.ron"
);

/// Caught: keyframes up to 1e7 s were allowed, and `grm cut` and `grm
/// run` then stepped 1e10 ticks (both hung past 60 s).
#[test]
fn issue_13_a_trajectory_spanning_1e7_s_is_refused_at_its_keyframe() {
    let dir = tempfile::tempdir().unwrap();
    let long = dir.path().join("long.ron");
    std::fs::write(
        &long,
        "Trajectory(\n    keyframes: [\n        (t: 0.0, position: (2, 2, 8)),\n        \
         (t: 1e7, position: (2, 2, 9)),\n    ],\n)\n",
    )
    .unwrap();
    let path = long.to_str().unwrap();
    let at = format!("{path}:4:10: `keyframes[1].t`");
    refused(
        &["cut", "cube:4", "--trajectory", path],
        &[&at, "[0, 3600]"],
    );
    for clock in ["virtual", "real"] {
        refused(
            &[
                "run",
                "cube:4",
                "--trajectory",
                path,
                "--clock",
                clock,
                "--no-rt",
            ],
            &[&at, "[0, 3600]"],
        );
    }
}

/// Caught: a trajectory within its hour, on a loop at a thousandth of
/// real time, still gave `grm run` 3.6e9 ticks to step by default.
#[test]
fn issue_13_a_run_longer_than_its_tick_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let hour = dir.path().join("hour.ron");
    std::fs::write(
        &hour,
        "Trajectory(keyframes: [(t: 0, position: (2, 2, 8)), (t: 3600, position: (2, 2, 9))])",
    )
    .unwrap();
    let path = hour.to_str().unwrap();
    let slow = [
        "run",
        "cube:4",
        "--trajectory",
        path,
        "--clock",
        "virtual",
        "--time-scale",
        "0.001",
    ];
    refused(&slow, &["ticks", "1..=100000000", "--ticks or --seconds"]);
    refused(
        &["run", "cube:4", "--clock", "virtual", "--seconds", "1e9"],
        &["1..=100000000"],
    );
}

/// Caught: `grm cut --budget 4294967295` sized a histogram of 2^32
/// entries (34 GB) and aborted; `--budget` now has the scene's
/// `cutting.budget_ops` range.
#[test]
fn issue_13_grm_cut_budget_4294967295_is_refused_before_it_allocates() {
    refused(
        &[
            "cut",
            "cube:4",
            "--trajectory",
            CUT_32,
            "--budget",
            "4294967295",
        ],
        &["--budget must be in 1..=1000000, got 4294967295"],
    );
    refused(
        &["cut", "cube:4", "--trajectory", CUT_32, "--budget", "0"],
        &["--budget must be in 1..=1000000"],
    );
    refused(
        &[
            "cut",
            "cube:4",
            "--trajectory",
            CUT_32,
            "--drain-limit",
            "1000000000000",
        ],
        &["--drain-limit"],
    );
    refused(
        &[
            "cut",
            "cube:4",
            "--trajectory",
            CUT_32,
            "--drain-limit",
            "18446744073709551615",
        ],
        &["--drain-limit must be in 0..=100000000"],
    );
}

/// Caught: `--ticks`, `--snapshot-every`, `--topology-chunk` and `grm
/// bench`'s `--steps` took any number (`--steps 0` was quietly 1).
#[test]
fn issue_13_every_count_flag_says_its_range() {
    for (args, says) in [
        (
            &["run", "cube:4", "--ticks", "0"][..],
            "--ticks must be in 1..=100000000",
        ),
        (
            &["run", "cube:4", "--ticks", "100000000000"][..],
            "--ticks must be in 1..=100000000",
        ),
        (
            &["run", "cube:4", "--snapshot-every", "4294967295"][..],
            "--snapshot-every must be in 0..=1000000",
        ),
        (
            &["run", "cube:4", "--topology-chunk", "4294967295"][..],
            "--topology-chunk must be in 0..=67108864",
        ),
        (
            &["run", "cube:4", "--substeps", "65"][..],
            "--substeps must be in 1..=64",
        ),
        (
            &["run", "cube:4", "--time-scale", "1e9"][..],
            "--time-scale must be in (0, 1000]",
        ),
        (
            &["bench", "cube:4", "--steps", "0"][..],
            "--steps must be in 1..=10000000",
        ),
        (
            &["bench", "cube:4", "--block", "4294967295"][..],
            "--block must be in 1..=10000000",
        ),
    ] {
        refused(args, &[says]);
    }
}
