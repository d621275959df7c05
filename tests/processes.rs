//! The loop and its clients as separate processes over shared memory:
//! `grm run`, `grm track` and `grm log`, each test on its own iceoryx2
//! file prefix. No timing is asserted: what arrived, what moved, what was
//! counted.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn grm(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_grm"));
    c.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

/// Starts `cmd` with its stderr going to `err`.
fn spawn(mut cmd: Command, err: &str) -> Child {
    cmd.stderr(std::fs::File::create(err).unwrap());
    cmd.spawn().unwrap()
}

/// Waits until `err` (a process's stderr) says `needle`: the process is
/// ready (its ports made), whatever the machine's speed.
fn wait_for(err: &str, needle: &str) {
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(err)
        .unwrap_or_default()
        .contains(needle)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "{err} never said `{needle}`"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn finish(child: Child, what: &str) -> (String, String) {
    let out = child.wait_with_output().unwrap();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{what} failed:\n{o}\n{e}");
    (o, e)
}

/// Ticks in contact and the largest force, from a tracker's last line
/// (`… N feedback samples, C in contact, largest |F| F N`; `grm track` and
/// `track.py` print the same).
fn felt(out: &str) -> (u64, f64) {
    let last = out.lines().last().unwrap_or_default();
    let field = |i: usize| last.split(", ").nth(i).unwrap_or_default();
    let contact = field(1)
        .split_whitespace()
        .next()
        .unwrap_or("0")
        .parse()
        .unwrap();
    let force = last.rsplit(' ').nth(1).unwrap_or("0").parse().unwrap();
    (contact, force)
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The scene's ball (4 voxels) pressing 10 voxels into the top of
/// cube-32, held.
const PRESS: &str = "Trajectory(keyframes: [
    (t: 0.0, position: (16, 16, 38)),
    (t: 0.8, position: (16, 16, 26)),
    (t: 60.0, position: (16, 16, 26)),
])";

/// Far above cube:16 (which, generated, has no anchors and falls away):
/// never touches it.
const AWAY: &str = "Trajectory(keyframes: [(t: 0.0, position: (8, 8, 60))])";

#[test]
fn a_tracker_moves_the_tool_and_a_logger_gets_every_tick() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::write(d("press.ron"), PRESS).unwrap();
    let fp = "grmp_a_".to_string();
    let ipc = ["--ipc-prefix", "e2e", "--ipc-file-prefix", fp.as_str()];
    let with = |args: &[&str]| grm(&[args, &ipc[..]].concat());
    let (log_err, run_err) = (d("log.err"), d("run.err"));
    let log = spawn(
        with(&[
            "log",
            "--csv",
            &d("ticks.csv"),
            "--summary",
            &d("log.json"),
            "--idle",
            "1.5",
        ]),
        &log_err,
    );
    wait_for(&log_err, "log:");
    let run = spawn(
        with(&[
            "run",
            "configs/scenes/cube-32.ron",
            "--seconds",
            "3",
            "--no-rt",
            "--report",
            &d("run.json"),
        ]),
        &run_err,
    );
    wait_for(&run_err, "ipc: services");
    let track = with(&[
        "track",
        "--scene",
        "configs/scenes/cube-32.ron",
        "--trajectory",
        &d("press.ron"),
        "--seconds",
        "2.2",
    ])
    .spawn()
    .unwrap();
    let (track_out, _) = finish(track, "grm track");
    finish(run, "grm run");
    let (log_out, _) = finish(log, "grm log");
    let log_out = log_out + &std::fs::read_to_string(&log_err).unwrap();

    let r = json(Path::new(&d("run.json")));
    let ticks = r["ticks"].as_u64().unwrap();
    assert!(ticks > 1000, "{r:#}");
    // Poses arrived and moved the tool; the tissue deformed under it.
    assert!(r["ipc"]["poses"].as_u64().unwrap() > 100, "{r:#}");
    assert_eq!(r["rejected_poses"], 0);
    assert_eq!(r["too_fast_poses"], 0);
    // The tracker felt the tissue: a non-zero force while in contact.
    let (contact, force) = felt(&track_out);
    assert!(contact > 100 && force > 0.0, "{track_out}");
    // The logger: a row for every tick, in one run, none missed.
    let s = json(Path::new(&d("log.json")));
    assert_eq!(s["records"].as_u64().unwrap(), ticks, "{s:#}\n{log_out}");
    assert_eq!(s["missed"], 0);
    assert_eq!(s["runs"].as_array().unwrap().len(), 1);
    let csv = std::fs::read_to_string(d("ticks.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len() as u64, ticks);
    for (i, row) in rows.iter().enumerate() {
        let tick: u64 = row.split(',').nth(1).unwrap().parse().unwrap();
        assert_eq!(tick, i as u64, "row {i}");
    }
    // The tool took part in the ticks while the tracker ran.
    let tool_col = grm::rt::stats::TickRecord::CSV_HEADER
        .split(',')
        .position(|c| c == "tool")
        .unwrap()
        + 1;
    let with_tool = rows
        .iter()
        .filter(|r| r.split(',').nth(tool_col) == Some("1"))
        .count();
    assert!(with_tool > 500, "{with_tool} ticks with the tool");
}

#[test]
fn killed_clients_change_nothing_for_the_loop_and_new_ones_attach() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::write(d("away.ron"), AWAY).unwrap();
    let fp = "grmp_k_".to_string();
    let ipc = ["--ipc-prefix", "kill", "--ipc-file-prefix", fp.as_str()];
    // On the virtual clock the loop's ticks and misses are exact: the
    // same with or without clients coming and going (the tool is kept
    // away from the tissue, so its work does not depend on them).
    let ticks = "300000";
    let with = |args: &[&str]| grm(&[args, &ipc[..]].concat());
    let e = |n: &str| d(&format!("{n}.err"));
    let run = spawn(
        with(&[
            "run",
            "cube:16",
            "--clock",
            "virtual",
            "--ticks",
            ticks,
            "--report",
            &d("run.json"),
        ]),
        &e("run"),
    );
    wait_for(&e("run"), "ipc: services");
    let away = d("away.ron");
    let track = |secs: &str| {
        with(&[
            "track",
            "--scene",
            "cube:16",
            "--trajectory",
            &away,
            "--seconds",
            secs,
        ])
    };
    let mut log1 = spawn(
        with(&["log", "--csv", &d("a.csv"), "--seconds", "60"]),
        &e("log1"),
    );
    let mut track1 = spawn(track("60"), &e("track1"));
    wait_for(&e("log1"), "log:");
    wait_for(&e("track1"), "track:");
    std::thread::sleep(Duration::from_millis(300));
    track1.kill().unwrap(); // SIGKILL
    log1.kill().unwrap();
    let _ = track1.wait();
    let _ = log1.wait();
    // New ones attach (and clean up after the dead).
    let log2 = spawn(
        with(&[
            "log",
            "--csv",
            &d("b.csv"),
            "--summary",
            &d("b.json"),
            "--idle",
            "1.0",
            "--seconds",
            "60",
        ]),
        &e("log2"),
    );
    let track2 = track("1.0").spawn().unwrap();
    let (t2, _) = finish(track2, "second grm track");
    finish(run, "grm run");
    finish(log2, "second grm log");
    let r = json(Path::new(&d("run.json")));
    assert_eq!(r["ticks"], 300_000, "{r:#}");
    assert_eq!(r["deadline_misses"], 0);
    assert!(r["ipc"]["poses"].as_u64().unwrap() > 0);
    assert!(t2.contains("poses sent"), "{t2}");
    let b = json(Path::new(&d("b.json")));
    assert!(
        b["records"].as_u64().unwrap() > 0,
        "the new logger attached: {b:#}"
    );
    // No dead node is left behind once the new clients have started.
    let opts = grm::ipc::IpcOptions {
        prefix: "kill".into(),
        file_prefix: Some(fp.clone()),
        snapshot_every: 0,
    };
    let config = grm::ipc::config(&opts).unwrap();
    let mut dead = 0;
    iceoryx2::prelude::Node::<iceoryx2::prelude::ipc::Service>::list(&config, |n| {
        if matches!(n, iceoryx2::prelude::NodeState::Dead(_)) {
            dead += 1;
        }
        iceoryx2::prelude::CallbackProgression::Continue
    })
    .unwrap();
    assert_eq!(dead, 0, "dead nodes left");
}

/// The venv with the Python tracker's pinned requirements, made on first
/// use under `target/` (the README's test command sets it up this way).
fn python_tracker_env() -> std::path::PathBuf {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("py-tracker");
    let py = venv.join("bin/python");
    let ready = py.exists()
        && Command::new(&py)
            .args(["-c", "import iceoryx2"])
            .status()
            .is_ok_and(|s| s.success());
    if !ready {
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .expect("python3 to make a venv");
        assert!(ok.success(), "python3 -m venv failed");
        let out = Command::new(venv.join("bin/pip"))
            .args(["install", "--quiet", "-r", "tools/tracker/requirements.txt"])
            .output()
            .expect("pip");
        assert!(
            out.status.success(),
            "pip install: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    py
}

#[test]
fn the_python_tracker_moves_the_tool_and_feels_the_tissue() {
    let py = python_tracker_env();
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::write(d("press.ron"), PRESS).unwrap();
    let fp = "grmp_py_".to_string();
    let ipc = ["--ipc-prefix", "e2e-py", "--ipc-file-prefix", fp.as_str()];
    let run_err = d("run.err");
    let run = spawn(
        grm(&[
            &[
                "run",
                "configs/scenes/cube-32.ron",
                "--seconds",
                "3",
                "--no-rt",
                "--report",
                &d("run.json"),
            ][..],
            &ipc[..],
        ]
        .concat()),
        &run_err,
    );
    wait_for(&run_err, "ipc: services");
    let track = Command::new(&py)
        .args([
            "tools/tracker/track.py",
            "--trajectory",
            &d("press.ron"),
            "--seconds",
            "2.2",
        ])
        .args(ipc)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (out, _) = finish(track, "track.py");
    finish(run, "grm run");
    let r = json(Path::new(&d("run.json")));
    assert!(r["ipc"]["poses"].as_u64().unwrap() > 100, "{r:#}");
    assert_eq!(r["rejected_poses"], 0);
    let (contact, force) = felt(&out);
    assert!(contact > 100 && force > 0.0, "{out}");
}
