//! `grm run` and `grm replay` as a user runs them: the report's keys are
//! exactly the documented ones, the cube-64 scalpel command holds
//! its budget on the virtual clock, and a recording replays to the same
//! state hash.

#[path = "common/cli.rs"]
mod cli;

use cli::{grm, json as report, keys, ok};

#[test]
fn the_report_has_exactly_the_documented_keys() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.json");
    let out = grm(&[
        "run",
        "cube:16",
        "--clock",
        "virtual",
        "--ticks",
        "50",
        "--report",
        r.to_str().unwrap(),
    ]);
    ok(&out);
    let v = report(&r);
    let mut expected = [
        "scene",
        "model",
        "clock",
        "rate_hz",
        "time_scale",
        "budget_us",
        "period_us",
        "ticks",
        "deadline_misses",
        "skipped_periods",
        "seconds",
        "tick_us",
        "phases_us",
        "substeps_min",
        "substeps_max",
        "substeps_mean",
        "elements_start",
        "elements_end",
        "vertices_start",
        "vertices_end",
        "separations",
        "splits",
        "reconstruction_ops",
        "queue_end",
        "pending_faces_end",
        "max_queue",
        "capacity_events",
        "poses",
        "rejected_poses",
        "too_fast_poses",
        "unknown_tool_poses",
        "parked",
        "commands",
        "refused_commands",
        "record_dropped",
        "state_hash",
        "threads",
        "scheduling",
        "costs_measured",
        "coupling",
        "fit",
        "material_warning",
        "ipc",
        "invariants",
    ];
    expected.sort_unstable();
    assert_eq!(keys(&v), expected);
    assert_eq!(
        keys(&v["fit"]),
        [
            "chosen", "measured", "mode", "scene", "share_us", "substeps", "summary", "tried"
        ]
    );
    assert_eq!(
        keys(&v["fit"]["chosen"]),
        [
            "elements",
            "fits",
            "step_us",
            "threads",
            "voxel_scale",
            "voxel_size_mm"
        ]
    );
    assert_eq!(
        keys(&v["tick_us"]),
        ["max", "mean", "p50", "p90", "p99", "p999"]
    );
    assert_eq!(
        keys(&v["phases_us"]),
        [
            "collision",
            "elastic",
            "input",
            "publish",
            "reconstruction",
            "summation",
            "update"
        ]
    );
    assert_eq!(
        keys(&v["scheduling"]),
        [
            "memory_locked",
            "pinned_cpu",
            "policy",
            "priority",
            "summary"
        ]
    );
    assert_eq!(v["clock"], "virtual");
    assert_eq!(v["ticks"], 50);
    assert_eq!(v["rate_hz"], 1000.0);
    assert_eq!(v["budget_us"], 800.0);
    assert_eq!(v["state_hash"].as_str().unwrap().len(), 16);
    assert_eq!(keys(&v["invariants"]), ["check", "failed", "hold"]);
    assert_eq!(v["invariants"]["hold"], true);
    let q = &v["tick_us"];
    let order = ["p50", "p90", "p99", "p999", "max"].map(|k| q[k].as_f64().unwrap());
    assert!(order.windows(2).all(|w| w[0] <= w[1]), "{q}");
}

#[test]
fn the_scalpel_through_cube_64_holds_its_budget_on_the_virtual_clock() {
    // The command, as written.
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.json");
    let out = grm(&[
        "run",
        "configs/scenes/cube-64.ron",
        "--trajectory",
        "configs/trajectories/cut-cube-64.ron",
        "--clock",
        "virtual",
        "--ticks",
        "3000",
        "--report",
        r.to_str().unwrap(),
    ]);
    ok(&out);
    let v = report(&r);
    assert_eq!(v["ticks"], 3000);
    assert_eq!(v["deadline_misses"], 0, "{v:#}");
    assert!(v["separations"].as_u64().unwrap() > 0);
    assert!(v["splits"].as_u64().unwrap() > 0);
    assert!(v["elements_end"].as_u64().unwrap() > v["elements_start"].as_u64().unwrap());
}

#[test]
fn a_recording_replays_to_the_same_state_hash() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("run.rec");
    let (r1, r2) = (dir.path().join("a.json"), dir.path().join("b.json"));
    // The embedded demo, on the real clock (its decisions depend on
    // timing; the recording holds them).
    let out = grm(&[
        "run",
        "--ticks",
        "300",
        "--no-rt",
        "--record",
        rec.to_str().unwrap(),
        "--report",
        r1.to_str().unwrap(),
    ]);
    ok(&out);
    let out = grm(&[
        "replay",
        rec.to_str().unwrap(),
        "--report",
        r2.to_str().unwrap(),
    ]);
    ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("the same as recorded"), "{said}");
    let (a, b) = (report(&r1), report(&r2));
    assert_eq!(a["state_hash"], b["state_hash"]);
    assert_eq!(a["ticks"], b["ticks"]);
    assert_eq!(a["separations"], b["separations"]);
    assert_eq!(b["clock"], "virtual");
    // Gravity turned off is part of the recording.
    let rec = dir.path().join("ng.rec");
    let out = grm(&[
        "run",
        "cube:16",
        "--clock",
        "virtual",
        "--ticks",
        "200",
        "--no-gravity",
        "--record",
        rec.to_str().unwrap(),
    ]);
    ok(&out);
    let out = grm(&["replay", rec.to_str().unwrap()]);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("the same as recorded"));
}

#[test]
fn bad_arguments_exit_2_and_say_why() {
    for (args, says) in [
        (&["run", "cube:16", "--budget-us", "0"][..], "--budget-us"),
        (&["run", "cube:16", "--rate", "0"][..], "--rate"),
        (
            &["run", "cube:16", "--substeps", "3..2"][..],
            "MIN is above MAX",
        ),
        (&["run", "no-such.ron"][..], "no such scene file"),
    ] {
        cli::refused(&grm(args), &[says]);
    }
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.rec");
    std::fs::write(&bad, "grm-recording 1\nscene -\nvoxel_model 0\ngravity 0.0 0.0 -9.81\ntool sphere 0.004\nclock virtual\nrate_hz 1000.0\ntime_scale 1.0\nt 0 1 0 0 0 push 1 2\n").unwrap();
    let out = grm(&["replay", bad.to_str().unwrap()]);
    cli::refused(&out, &["bad.rec:9: bad line"]);
}

#[test]
fn ctrl_c_stops_the_run_and_the_report_is_still_written() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.json");
    let child = cli::command()
        .args(["run", "cube:16", "--seconds", "60", "--no-rt", "--report"])
        .arg(&r)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once it has ticked for a while (the loop prints its scheduling line
    // first), interrupt it as a terminal would.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: sends SIGINT to the child we spawned.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let out = child.wait_with_output().unwrap();
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stopping (interrupted)"), "{err}");
    let v = report(&r);
    let ticks = v["ticks"].as_u64().unwrap();
    assert!(ticks > 0 && ticks < 60_000, "stopped early: {ticks} ticks");
    assert_eq!(v["commands"], 1, "the stop command");
}

/// Issue 13: `grm cut` and `grm run` took a Blade with the scene's sphere
/// tool and cut nothing; both refuse it at the trajectory's `mode`.
#[test]
fn a_blade_with_the_scene_s_sphere_is_refused_at_its_mode() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("blade.ron");
    std::fs::write(
        &t,
        "Trajectory(\n    mode: Blade,\n    keyframes: [(t: 0.0, position: (8, 8, 20)), (t: 0.1, position: (8, 8, 10))],\n)\n",
    )
    .unwrap();
    for cmd in [
        &["cut", "configs/scenes/cube-32.ron", "--trajectory"][..],
        &[
            "run",
            "configs/scenes/cube-32.ron",
            "--clock",
            "virtual",
            "--trajectory",
        ],
    ] {
        let out = cli::command().args(cmd).arg(&t).output().unwrap();
        cli::refused(
            &out,
            &["blade.ron:2:5: `mode`: a Blade cuts along a capsule's axis"],
        );
    }
}

/// `--hdr-log` writes the run's tick times in HdrHistogram's interval log
/// format: the crate's own reader finds one interval holding every tick,
/// and its quantiles are the report's (the same histogram).
#[test]
fn the_hdr_log_reads_back_as_the_reports_histogram() {
    use base64::Engine as _;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let dir = tempfile::tempdir().unwrap();
    let (r, log) = (dir.path().join("r.json"), dir.path().join("t.hlog"));
    ok(&grm(&[
        "run",
        "cube:16",
        "--clock",
        "virtual",
        "--ticks",
        "300",
        "--report",
        r.to_str().unwrap(),
        "--hdr-log",
        log.to_str().unwrap(),
    ]));
    let v = report(&r);
    let bytes = std::fs::read(&log).unwrap();
    let mut intervals = Vec::new();
    let mut start_time = None;
    for e in IntervalLogIterator::new(&bytes) {
        match e.expect("a well-formed log") {
            LogEntry::Interval(i) => intervals.push(i),
            LogEntry::StartTime(t) => start_time = Some(t),
            LogEntry::BaseTime(_) => {}
        }
    }
    assert!(start_time.is_some(), "the log says when the run started");
    assert_eq!(intervals.len(), 1, "one interval, the whole run");
    let i = &intervals[0];
    assert_eq!(i.tag().map(|t| t.as_str()), Some("ticks"));
    assert_eq!(i.start_timestamp(), std::time::Duration::ZERO);
    let secs = v["seconds"].as_f64().unwrap();
    assert!((i.duration().as_secs_f64() - secs).abs() < 1e-3);
    let raw = base64::engine::general_purpose::STANDARD
        .decode(i.encoded_histogram())
        .unwrap();
    let h: hdrhistogram::Histogram<u64> = Deserializer::new().deserialize(&mut &raw[..]).unwrap();
    assert_eq!(h.len(), 300);
    assert_eq!(h.len(), v["ticks"].as_u64().unwrap());
    let t = &v["tick_us"];
    let max_ns = (t["max"].as_f64().unwrap() * 1e3).round() as u64;
    for (q, key) in [(0.5, "p50"), (0.9, "p90"), (0.99, "p99")] {
        let want = t[key].as_f64().unwrap();
        let got = h.value_at_quantile(q).min(max_ns) as f64 / 1e3;
        assert!(
            (got - want).abs() < 1e-6,
            "{key}: log {got} µs, report {want} µs"
        );
    }
}
