//! Helpers for tests that run grm's processes (`grm run`, `grm track`,
//! `grm log`, `grm-viz`, the Python tools) side by side over shared
//! memory. Used by `tests/processes.rs` and `tools/viz/tests/`. No timing
//! is asserted: the waits are for what a process says, however long the
//! machine takes.

#![allow(dead_code)] // each test crate uses its own part

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// `bin args…`, run from the repository's root `root`, its output piped.
pub fn command(bin: &Path, root: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(bin);
    c.args(args)
        .current_dir(root)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Starts `cmd` with its stderr going to `err`.
pub fn spawn(mut cmd: Command, err: &str) -> Child {
    cmd.stderr(std::fs::File::create(err).unwrap());
    cmd.spawn().unwrap()
}

/// Waits until `err` (a process's stderr) says `needle`: the process is
/// ready (its ports made), whatever the machine's speed.
pub fn wait_for(err: &str, needle: &str) {
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(err)
        .unwrap_or_default()
        .contains(needle)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "{err} never said `{needle}`:\n{}",
            std::fs::read_to_string(err).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits for `child` and checks it succeeded; its stdout and stderr.
pub fn finish(child: Child, what: &str) -> (String, String) {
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
pub fn felt(out: &str) -> (u64, f64) {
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

pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The scene's ball (4 voxels) pressing 10 voxels into the top of
/// cube-32, held.
pub const PRESS: &str = "Trajectory(keyframes: [
    (t: 0.0, position: (16, 16, 38)),
    (t: 0.8, position: (16, 16, 26)),
    (t: 60.0, position: (16, 16, 26)),
])";

/// Far above cube:16 (which, generated, has no anchors and falls away):
/// never touches it.
pub const AWAY: &str = "Trajectory(keyframes: [(t: 0.0, position: (8, 8, 60))])";

/// A venv at `venv` with `requirements` (files, relative to `root`)
/// installed, made on first use; `probe` is a Python statement that
/// succeeds once it is ready. Its python.
pub fn python_env(venv: &Path, root: &Path, requirements: &[&str], probe: &str) -> PathBuf {
    let py = venv.join("bin/python");
    let ready = py.exists()
        && Command::new(&py)
            .args(["-c", probe])
            .status()
            .is_ok_and(|s| s.success());
    if !ready {
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(venv)
            .status()
            .expect("python3 to make a venv");
        assert!(ok.success(), "python3 -m venv failed");
        let mut pip = Command::new(venv.join("bin/pip"));
        pip.current_dir(root).args(["install", "--quiet"]);
        for r in requirements {
            pip.args(["-r", r]);
        }
        let out = pip.output().expect("pip");
        assert!(
            out.status.success(),
            "pip install: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    py
}

/// Dead iceoryx2 nodes under file prefix `fp`.
pub fn dead_nodes(fp: &str) -> usize {
    let opts = grm::ipc::IpcOptions {
        prefix: "any".into(),
        file_prefix: Some(fp.to_string()),
        snapshot_every: 0,
        topology_chunk: 0,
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
    dead
}
