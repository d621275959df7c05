//! `grm inspect` as a user runs it: the JSON keys are exactly the
//! documented ones, and exit codes say what went wrong.

#[path = "common/cli.rs"]
mod cli;

use cli::grm;

#[test]
fn json_has_exactly_the_documented_keys() {
    let out = grm(&["inspect", "configs/scenes/cube-32.ron", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let mut expected = [
        "voxels",
        "elements",
        "elements_per_level",
        "vertices",
        "vertices_per_element",
        "compression",
        "build_ms",
        "invariants",
        "failed_invariants",
        "mass_error",
        "mass_tolerance",
    ];
    let mut got = keys.clone();
    got.sort_unstable();
    expected.sort_unstable();
    assert_eq!(got, expected);
    assert_eq!(v["voxels"], 32768);
    let per_level: u64 = v["elements_per_level"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(per_level, v["elements"].as_u64().unwrap());
    assert!(v["elements"].as_u64().unwrap() <= 8 * 32 * 32);
    let vpe = v["vertices_per_element"].as_object().unwrap();
    assert_eq!(vpe.len(), 3);
    assert!(vpe["min"].as_u64().unwrap() >= 8);
    let inv = v["invariants"].as_object().unwrap();
    let mut names: Vec<&str> = inv.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "conformity",
            "coverage",
            "gradation",
            "mass",
            "materials",
            "surface_level0"
        ]
    );
    assert!(inv.values().all(|b| b == true));
    assert_eq!(v["failed_invariants"], serde_json::json!([]));
    let (err, tol) = (
        v["mass_error"].as_f64().unwrap(),
        v["mass_tolerance"].as_f64().unwrap(),
    );
    assert!(err <= tol && tol < 1e-11, "{err} {tol}");
}

#[test]
fn no_scene_inspects_the_embedded_default() {
    let out = grm(&["inspect"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("scene        organ"), "{text}");
    assert!(text.contains("conformity      ok"), "{text}");
}

#[test]
fn generated_volumes_and_the_voxel_model() {
    let out = grm(&["inspect", "cube:12", "--json", "--voxel-model"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["elements"], 1728);
    assert_eq!(v["vertices"], 13 * 13 * 13);
    assert_eq!(v["compression"], 1.0);
}

#[test]
fn a_bad_scene_exits_2_and_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.ron");
    std::fs::write(
        &path,
        "Scene(\n  volume: (voxel_size: 0.001, dims: (8, 8, 8),\n    shapes: [Add(Sphere(center: (4, 4, 4), radius: 0))]),\n)\n",
    )
    .unwrap();
    let out = grm(&["inspect", path.to_str().unwrap()]);
    cli::refused(&out, &["bad.ron:3:44: `volume.shapes[0].radius`"]);
    cli::refused(&grm(&["inspect", "cube:0"]), &[]);
    let out = grm(&["inspect", "no-such.ron"]);
    cli::refused(&out, &["no such scene file"]);
}

#[test]
fn bench_json_has_exactly_the_documented_keys() {
    let out = grm(&[
        "bench",
        "cube:12",
        "--json",
        "--steps",
        "20",
        "--threads",
        "1,2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys = |v: &serde_json::Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(
        keys(&v),
        [
            "grm",
            "made_elements",
            "step_time_ratio",
            "threads",
            "voxel"
        ]
    );
    assert!(v["made_elements"].is_null(), "no trajectory, no cut");
    let threads = v["threads"].as_array().unwrap();
    assert_eq!(threads.len(), 2);
    for (t, n) in threads.iter().zip([1, 2]) {
        assert_eq!(
            keys(t),
            [
                "ns_per_element_step",
                "phases_ns_per_element",
                "state_hash",
                "threads"
            ]
        );
        assert_eq!(t["threads"], n);
    }
    assert_eq!(
        threads[0]["state_hash"], threads[1]["state_hash"],
        "the same steps on 1 and 2 threads end in the same state"
    );
    for model in ["grm", "voxel"] {
        let m = &v[model];
        assert_eq!(
            keys(m),
            [
                "elements",
                "mean_elements",
                "ns_per_element_step",
                "phases_ns_per_element",
                "reconstruction_ops",
                "separations",
                "splits",
                "steps_per_s",
                "vertices"
            ]
        );
        assert_eq!(
            keys(&m["phases_ns_per_element"]),
            [
                "collision",
                "elastic",
                "reconstruction",
                "summation",
                "update"
            ]
        );
        assert!(m["ns_per_element_step"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(v["voxel"]["elements"], 1728);
    assert!(v["grm"]["elements"].as_u64().unwrap() < 1728);
    let ratio = v["step_time_ratio"].as_f64().unwrap();
    assert!(ratio > 0.0 && ratio.is_finite());
}

#[test]
fn bench_runs_the_default_scene() {
    let out = grm(&["bench", "--steps", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("(e) collision"));
}

#[test]
fn cut_reports_a_torn_strip_with_its_documented_keys() {
    let out = grm(&[
        "cut",
        "configs/scenes/strip.ron",
        "--trajectory",
        "configs/trajectories/pull-strip.ron",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    let mut want = [
        "scene",
        "trajectory",
        "mode",
        "budget_ops",
        "ticks_with_tool",
        "drain_ticks",
        "last_release_tick",
        "drained_at_tick",
        "ticks_to_drain",
        "drained",
        "elements_start",
        "elements_end",
        "vertices_start",
        "vertices_end",
        "separations",
        "torn",
        "splits",
        "children",
        "retired",
        "reconstruction_ops",
        "max_ops_per_tick",
        "ticks_with_reconstruction",
        "ops_per_tick",
        "max_queue",
        "capacity_events",
        "reconstruction_us_mean",
        "reconstruction_us_max",
        "step_us_mean",
        "invariants_hold",
        "failed_invariants",
        "invariants",
        "mass_error",
    ];
    want.sort();
    assert_eq!(k, want);
    assert_eq!(v["mode"], "Grasp");
    assert_eq!(v["invariants_hold"], true);
    assert_eq!(v["failed_invariants"], serde_json::json!([]));
    assert_eq!(v["invariants"]["sharing"], true);
    assert!(v["torn"].as_u64().unwrap() > 0 && v["splits"].as_u64().unwrap() > 0);
    assert!(v["max_ops_per_tick"].as_u64().unwrap() <= v["budget_ops"].as_u64().unwrap());
}
