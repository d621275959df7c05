//! Issue 15: the GRM holds its configured E in the implicit mode at
//! 1 kHz, 1 mm voxels, on the full-size `grm validate` scenes — the
//! column under its own weight within ±15 % and Hertz indentation within
//! ±20 %, at 5 kPa and 50 kPa. Before the isotropic-affine term
//! (`docs/model.md`, "The implicit mode") the GRM read 1.195 on the
//! column and 0.738 on Hertz: its coarse elements, their `Σ R0 R0ᵀ` made
//! anisotropic by hanging vertices on some faces only, were stiff along
//! their long moments and soft across them. The voxel model has no
//! anisotropic element and is unchanged.

#[path = "common/cli.rs"]
mod cli;

use cli::{grm, ok};
use serde_json::Value;

/// `grm validate --mode implicit --iterations 10 --json --model grm`
/// (full size, not `--quick`) with `args`: its cases.
fn grm_cases(args: &[&str]) -> Vec<Value> {
    let mut all = vec![
        "validate",
        "--mode",
        "implicit",
        "--iterations",
        "10",
        "--json",
        "--model",
        "grm",
    ];
    all.extend_from_slice(args);
    let out = grm(&all);
    ok(&out);
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    v["cases"].as_array().expect("a cases array").clone()
}

fn ratio(c: &Value) -> f64 {
    assert_eq!(c["settled"], true, "{c:#}");
    assert_eq!(c["diverged"], false, "{c:#}");
    c["ratio"]
        .as_f64()
        .unwrap_or_else(|| panic!("ratio in {c:#}"))
}

#[test]
fn the_grm_column_holds_e_within_15_percent_at_both_moduli() {
    let cases = grm_cases(&["--case", "column", "--young", "5000,50000"]);
    assert_eq!(cases.len(), 2);
    for c in &cases {
        let r = ratio(c);
        assert!((0.85..=1.15).contains(&r), "column ratio {r}: {c:#}");
    }
}

/// The full-size Hertz block (40 × 40 × 36 voxels, 11,062 GRM elements,
/// 10 sweeps a tick): minutes in a test build while the implicit solve
/// was scalar and on one thread, about 10 s now.
#[test]
fn the_grm_feels_hertz_within_20_percent() {
    // ν is not measured here (no poisson case): Hertz takes ν = 0, the
    // model's own without a volume term.
    let cases = grm_cases(&["--case", "hertz", "--young", "50000"]);
    assert_eq!(cases.len(), 1);
    let r = ratio(&cases[0]);
    assert!((0.8..=1.2).contains(&r), "Hertz ratio {r}: {:#}", cases[0]);
}
