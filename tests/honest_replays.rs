//! Issue 13, honest replays: `grm replay` took whatever a recording said
//! (a pose the loop would have rejected, 65 substeps, ticks out of order)
//! and stepped it; a recording named its scene by path only, so an edited
//! scene replayed to "DIFFERS" and a moved one could not be replayed; and
//! a recording with no end line passed. Each test below caught one.

#[path = "common/cli.rs"]
mod cli;

use std::path::{Path, PathBuf};
use std::process::Output;

use cli::{grm, said};

const SCENE: &str = "Scene(
    volume: (voxel_size: 0.001, dims: (8, 8, 8), shapes: [Add(Box(min: (0, 0, 0), max: (8, 8, 8)))]),
    material: (youngs_modulus_pa: 3e6),
    anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
)
";

const PRESS: &str = "Trajectory(keyframes: [
    (t: 0.0, position: (4, 4, 12)),
    (t: 0.1, position: (4, 4, 9), orientation: (0.70710678, 0.70710678, 0, 0)),
])
";

/// A scene file, a trajectory and a recording of 80 virtual ticks of it,
/// in a fresh directory.
struct Recorded {
    dir: tempfile::TempDir,
    scene: PathBuf,
    rec: PathBuf,
}

fn recorded() -> Recorded {
    record(SCENE, &["--clock", "virtual", "--ticks", "80"])
}

/// `scene` pressed by `PRESS` under `grm run … args`, recorded.
fn record(scene_text: &str, args: &[&str]) -> Recorded {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("cube-8.ron");
    let traj = dir.path().join("press.ron");
    let rec = dir.path().join("run.rec");
    std::fs::write(&scene, scene_text).unwrap();
    std::fs::write(&traj, PRESS).unwrap();
    let mut all = vec![
        "run",
        scene.to_str().unwrap(),
        "--trajectory",
        traj.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let out = grm(&all);
    assert!(out.status.success(), "{}", said(&out));
    Recorded { dir, scene, rec }
}

fn replay(rec: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["replay", rec.to_str().unwrap()];
    args.extend_from_slice(extra);
    grm(&args)
}

/// `rec`'s text with `f` applied to its lines, written beside it as
/// `name`.
fn edited(rec: &Path, name: &str, f: impl Fn(Vec<String>) -> Vec<String>) -> PathBuf {
    let text = std::fs::read_to_string(rec).unwrap();
    let lines = f(text.lines().map(String::from).collect());
    let out = rec.with_file_name(name);
    std::fs::write(&out, lines.join("\n") + "\n").unwrap();
    out
}

/// A change to a recording's lines.
type Edit = dyn Fn(Vec<String>) -> Vec<String>;

/// The number (1-based) of the first line starting with `prefix`.
fn line_of(rec: &Path, prefix: &str) -> usize {
    let text = std::fs::read_to_string(rec).unwrap();
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

#[test]
fn a_recording_replays_as_recorded() {
    let r = recorded();
    let out = replay(&r.rec, &[]);
    assert!(out.status.success(), "{}", said(&out));
    assert!(said(&out).contains("the same as recorded"));
    let text = std::fs::read_to_string(&r.rec).unwrap();
    assert!(text.starts_with("grm-recording 2\n"), "{text}");
    assert!(text.contains("\nscene_hash "), "{text}");
}

/// Caught: a recording cut short (no end line) printed "nothing to
/// compare" and exited 0.
#[test]
fn issue_13_a_recording_with_no_end_line_is_an_error_not_a_pass() {
    let r = recorded();
    let cut = edited(&r.rec, "cut.rec", |mut l| {
        assert!(l.pop().unwrap().starts_with("end "));
        l
    });
    let out = replay(&cut, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", said(&out));
    let s = said(&out);
    assert!(
        s.contains(&format!("{}: the recording has no end line", cut.display())),
        "{s}"
    );
}

/// Caught: the reader took any `t` line that parsed — a pose the live
/// loop rejects, substeps past 64, steps while paused, operations past
/// any budget, ticks out of order, lines after the end — and a header
/// with a bad rate or tool; each is now refused at its file and line.
#[test]
fn issue_13_a_recording_is_checked_as_a_live_run_checks_its_inputs() {
    let r = recorded();
    let t5 = line_of(&r.rec, "t 5 ");
    // Replaces field `k` of the line numbered `n` with `v`.
    let field = |n: usize, k: usize, v: &'static str| {
        move |mut l: Vec<String>| {
            let mut w: Vec<String> = l[n - 1].split_whitespace().map(String::from).collect();
            w[k] = v.into();
            l[n - 1] = w.join(" ");
            l
        }
    };
    // `t tick substeps faces ops paused mode px py pz qw qx qy qz`
    let cases: Vec<(&str, Box<Edit>, usize, &str)> = vec![
        (
            "nan",
            Box::new(field(t5, 7, "NaN")),
            t5,
            "not finite or not a unit rotation",
        ),
        (
            "inf",
            Box::new(field(t5, 9, "inf")),
            t5,
            "not finite or not a unit rotation",
        ),
        (
            "quat",
            Box::new(field(t5, 10, "2.0")),
            t5,
            "not a unit rotation",
        ),
        (
            "subst",
            Box::new(field(t5, 2, "65")),
            t5,
            "substeps must be in 1..=64, got 65",
        ),
        (
            "zero",
            Box::new(field(t5, 2, "0")),
            t5,
            "substeps must be in 1..=64, got 0",
        ),
        (
            "paused",
            Box::new(field(t5, 5, "1")),
            t5,
            "a paused tick takes no steps",
        ),
        (
            "ops",
            Box::new(field(t5, 4, "4294967295")),
            t5,
            "at most 1000000 operations",
        ),
        (
            "order",
            Box::new(field(t5, 1, "7")),
            t5,
            "tick 7 where tick 5 comes next",
        ),
        (
            "mode",
            Box::new(field(t5, 6, "scalpel")),
            t5,
            "no tool mode `scalpel`",
        ),
        (
            "rate",
            Box::new(field(8, 1, "1e9")),
            8,
            "`rate_hz` must be in (0, 1e5]",
        ),
        (
            "scale",
            Box::new(field(9, 1, "0")),
            9,
            "`time_scale` must be in (0, 1000]",
        ),
        (
            "radius",
            Box::new(field(6, 2, "-1")),
            6,
            "the tool's radius must be in (0, 1e7] m",
        ),
        (
            "gravity",
            Box::new(field(5, 3, "NaN")),
            5,
            "gravity must be in [-1000, 1000]",
        ),
        (
            "after",
            Box::new(|mut l: Vec<String>| {
                let t = l[l.len() - 2].clone();
                l.push(t);
                l
            }),
            0,
            "a line after the end line",
        ),
    ];
    for (name, f, line, says) in cases {
        let bad = edited(&r.rec, &format!("{name}.rec"), f);
        let line = if line == 0 {
            std::fs::read_to_string(&bad).unwrap().lines().count()
        } else {
            line
        };
        let out = replay(&bad, &[]);
        let s = said(&out);
        assert_eq!(out.status.code(), Some(2), "{name}: {s}");
        let at = format!("{}:{line}: ", bad.display());
        assert!(
            s.contains(&at) && s.contains(says),
            "{name}: wanted `{at}…{says}`: {s}"
        );
    }
}

/// Caught: a recording named its scene by path only; after the scene
/// file was edited the replay said "DIFFERS", as if the loop had broken.
#[test]
fn issue_13_an_edited_scene_is_said_to_have_changed_not_differs() {
    let r = recorded();
    std::fs::write(
        &r.scene,
        SCENE.replace("youngs_modulus_pa: 3e6", "youngs_modulus_pa: 3.006e6"),
    )
    .unwrap();
    let out = replay(&r.rec, &[]);
    let s = said(&out);
    assert_eq!(out.status.code(), Some(2), "{s}");
    assert!(
        s.contains("the scene changed since recording (hash "),
        "{s}"
    );
    assert!(s.contains(", now "), "{s}");
    assert!(!s.contains("DIFFERS"), "{s}");
}

/// Caught: a scene moved after recording could not be replayed at all;
/// found again by `--scene` with the same content, it replays.
#[test]
fn issue_13_a_moved_scene_is_found_by_its_content() {
    let r = recorded();
    let moved = r.dir.path().join("moved.ron");
    std::fs::rename(&r.scene, &moved).unwrap();
    let out = replay(&r.rec, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        said(&out).contains("if it moved, give it with --scene"),
        "{}",
        said(&out)
    );
    let out = replay(&r.rec, &["--scene", moved.to_str().unwrap()]);
    assert!(out.status.success(), "{}", said(&out));
    assert!(said(&out).contains("the same as recorded"));
    // Another scene given for it is said to be another scene.
    let out = replay(&r.rec, &["--scene", "cube:8"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(said(&out).contains("the scene changed since recording"));
}

/// A version-1 recording (no scene hash) still replays, and says that
/// its scene is not checked.
#[test]
fn a_version_1_recording_replays_unchecked_and_says_so() {
    let r = recorded();
    let v1 = edited(&r.rec, "v1.rec", |l| {
        let mut l: Vec<String> = l
            .into_iter()
            .filter(|l| !l.starts_with("scene_hash "))
            .collect();
        l[0] = "grm-recording 1".into();
        l
    });
    let out = replay(&v1, &[]);
    assert!(out.status.success(), "{}", said(&out));
    let s = said(&out);
    assert!(
        s.contains("version-1 recording") && s.contains("the same as recorded"),
        "{s}"
    );
}

const IMPLICIT_SCENE: &str = "Scene(
    volume: (voxel_size: 0.001, dims: (8, 8, 8), shapes: [Add(Box(min: (0, 0, 0), max: (8, 8, 8)))]),
    material: (material: \"liver\"),
    anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
    model: (mode: Implicit(iterations: 12, rho: 0.0)),
)
";

/// Issue 15: the implicit mode's planner trades iterations for time, so
/// on the real clock the counts follow the machine. A recording did not
/// carry them: replay (on the virtual clock) planned its own and a
/// real-clock run replayed to another state. With a 20 µs budget the
/// planner cuts every tick after the first to its floor; the recording
/// now says so in `i` lines, and replay runs them.
#[test]
fn issue_15_a_real_clock_implicit_run_replays_its_iterations() {
    let r = record(
        IMPLICIT_SCENE,
        &["--clock", "real", "--ticks", "60", "--budget-us", "20"],
    );
    let rec = r.rec;
    let text = std::fs::read_to_string(&rec).unwrap();
    let counts: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("i ")).collect();
    // The first tick runs the configured 12 (no iteration timed yet),
    // then the floor, a quarter of them.
    assert_eq!(counts.first(), Some(&"0 12"), "{text}");
    assert!(counts.iter().any(|c| c.ends_with(" 3")), "{text}");
    let out = replay(&rec, &[]);
    assert!(out.status.success(), "{}", said(&out));
    assert!(
        said(&out).contains("the same as recorded"),
        "{}",
        said(&out)
    );
    // Without its `i` lines replay plans its own (12 a step within the
    // scene's budget on the virtual clock) and ends elsewhere.
    let stripped = edited(&rec, "no-iterations.rec", |l| {
        l.into_iter().filter(|l| !l.starts_with("i ")).collect()
    });
    let out = replay(&stripped, &[]);
    assert!(said(&out).contains("DIFFERS"), "{}", said(&out));
    // An `i` line is checked as the loop's own count is.
    let first = line_of(&rec, "i 0 ");
    for (name, line, says) in [
        ("zero", "i 0 0", "iterations must be in 1..=1000, got 0"),
        (
            "tick",
            "i 4 3",
            "an `i` line names the tick it comes before (0), got 4",
        ),
    ] {
        let bad = edited(&rec, &format!("{name}.rec"), |mut l| {
            l[first - 1] = line.into();
            l
        });
        let out = replay(&bad, &[]);
        let s = said(&out);
        assert_eq!(out.status.code(), Some(2), "{name}: {s}");
        let at = format!("{}:{first}: ", bad.display());
        assert!(
            s.contains(&at) && s.contains(says),
            "{name}: wanted `{at}…{says}`: {s}"
        );
    }
}
