//! `grm validate`: its analytic formulas against values worked by hand,
//! and the harness on answers the model is known to give — the voxel
//! model's column in `Force` mode below the critical step sags at a third
//! of the configured E, as the energy rule says; halving E doubles the
//! sag; a time step above the critical one is caught as diverged — plus
//! the JSON and the chart. Every run is `--quick` (coarser grids, the
//! same code path).

#[path = "common/cli.rs"]
mod cli;

#[allow(dead_code)] // the harness uses all of it; these tests some
#[path = "../src/cli/validate/analytic.rs"]
mod analytic;

use cli::{grm, ok};
use serde_json::Value;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

/// `grm validate --quick --json` with `args`: its cases.
fn cases(args: &[&str]) -> Vec<Value> {
    let mut all = vec!["validate", "--quick", "--json"];
    all.extend_from_slice(args);
    let out = grm(&all);
    ok(&out);
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    v["cases"].as_array().expect("a cases array").clone()
}

fn num(c: &Value, key: &str) -> f64 {
    c[key].as_f64().unwrap_or_else(|| panic!("{key} in {c:#}"))
}

/// The step-cost keys of a case: wall times per element-step of its own
/// step and of the default bounded step, both positive and finite, their
/// ratio the one written, and each from at least the bursts' minimum of
/// steps (3 rounds of 2). Returns `cost_over_bounded`. No bound on the
/// times themselves: they are the machine's.
fn cost(c: &Value) -> f64 {
    let own = num(c, "ns_per_element_step");
    let bounded = num(c, "bounded_ns_per_element_step");
    let over = num(c, "cost_over_bounded");
    for x in [own, bounded, over] {
        assert!(x.is_finite() && x > 0.0, "cost figures in {c:#}");
    }
    assert!(close(over, own / bounded, 1e-9), "{c:#}");
    let steps = c["cost_steps"].as_array().expect("cost_steps");
    assert_eq!(steps.len(), 2);
    for s in steps {
        assert!(s.as_u64().unwrap() >= 6, "{c:#}");
    }
    over
}

#[test]
fn the_formulas_give_the_hand_values() {
    // 1 mm voxels: k = E h / 6.
    assert!(close(
        analytic::stiffness_for(5000.0, 1e-3),
        0.833_333,
        1e-6
    ));
    assert!(close(
        analytic::stiffness_for(50_000.0, 1e-3),
        8.333_333,
        1e-6
    ));
    // Column 32 mm, 5 kPa, 9.81 m/s²: 1000 · 9.81 · 0.032² / 10⁴ m.
    assert!(close(
        analytic::column_sag(1000.0, 9.81, 0.032, 5000.0),
        1.004_544e-3,
        1e-6
    ));
    // Hertz, R 8 mm, d 1.6 mm, 5 kPa: 4/3 · 5000 · 0.0894427 · 6.4e-5 N,
    // and a third more at ν = 0.5 (1 / (1 − 0.25)).
    assert!(close(
        analytic::hertz_force(5000.0, 0.0, 0.008, 0.0016),
        0.038_162_2,
        1e-5
    ));
    assert!(close(
        analytic::hertz_force(5000.0, 0.5, 0.008, 0.0016),
        0.050_883_0,
        1e-5
    ));
    assert!(close(
        analytic::hertz_contact_radius(0.008, 0.0016),
        3.577_709e-3,
        1e-6
    ));
    // Cantilever 32 × 4 mm, 0.1 m/s², 5 kPa: 3 · 100 · 0.032⁴ / (10⁴ · 0.004²).
    assert!(close(
        analytic::cantilever_tip(1000.0, 0.1, 0.032, 0.004, 5000.0),
        1.966_08e-3,
        1e-6
    ));
}

/// The energy rule fixes a voxel's stiffness by a uniform dilation; under
/// a uniaxial strain ε the voxel stores `½ k ε² Σ z_i² = k ε² h²`, a
/// continuum `½ E ε² h³`, so the voxel model's column sags as if E were
/// `2 k / h`, a third of the configured `6 k / h`. In `Force` mode below
/// the critical step (2 kHz: 0.5 ms against 0.775 ms at 5 kPa) the
/// harness must find that third.
#[test]
fn the_voxel_column_in_force_mode_holds_a_third_of_e() {
    let c = cases(&[
        "--mode", "force", "--rate", "2000", "--case", "column", "--model", "voxel", "--young",
        "5000",
    ]);
    assert_eq!(c.len(), 1);
    let c = &c[0];
    assert_eq!(c["settled"], true, "{c:#}");
    assert!(num(c, "timestep_s") < num(c, "critical_step_s"));
    let ratio = num(c, "ratio");
    assert!(close(ratio, 1.0 / 3.0, 0.02), "ratio {ratio}, not 1/3");
}

#[test]
fn halving_e_doubles_the_sag() {
    let c = cases(&[
        "--mode",
        "force",
        "--rate",
        "2000",
        "--case",
        "column,cantilever",
        "--model",
        "grm",
        "--young",
        "5000,2500",
    ]);
    assert_eq!(c.len(), 4);
    for test in ["column", "cantilever"] {
        let at = |e: f64| {
            c.iter()
                .find(|x| x["test"] == test && num(x, "E_pa") == e)
                .unwrap_or_else(|| panic!("{test} at {e} Pa"))
        };
        let (stiff, soft) = (at(5000.0), at(2500.0));
        assert_eq!(stiff["settled"], true, "{stiff:#}");
        assert_eq!(soft["settled"], true, "{soft:#}");
        let doubled = num(soft, "measured") / num(stiff, "measured");
        assert!(
            close(doubled, 2.0, 0.01),
            "{test}: soft / stiff sag {doubled}"
        );
        // The ratio is the model's, not the modulus'.
        assert!(close(num(soft, "ratio"), num(stiff, "ratio"), 0.01));
    }
}

#[test]
fn a_step_above_the_critical_one_is_caught_as_diverged() {
    // 50 kPa at 1 kHz: the force model's critical step is 0.245 ms.
    let c = cases(&[
        "--mode", "force", "--case", "column", "--model", "voxel", "--young", "50000",
    ]);
    let c = &c[0];
    assert!(num(c, "timestep_s") > num(c, "critical_step_s"));
    assert_eq!(c["diverged"], true, "{c:#}");
    assert_eq!(c["settled"], false);
}

#[test]
fn every_case_reports_both_models_at_both_moduli_with_its_chart() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("validate.png");
    // The bounded mode and ν 0 everywhere: the harness, quickly.
    let c = cases(&[
        "--mode",
        "bounded",
        "--nu",
        "0",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(c.len(), 4 * 2 * 2);
    for x in &c {
        let name = format!("{} {} {}", x["test"], x["model"], x["E_pa"]);
        assert_eq!(x["settled"], true, "{name}: {x:#}");
        assert_eq!(x["diverged"], false, "{name}");
        assert_eq!(x["mode"], "bounded(1)");
        assert!(close(
            num(x, "stiffness_n_m"),
            analytic::stiffness_for(num(x, "E_pa"), 1e-3),
            1e-12
        ));
        let measured = num(x, "measured");
        assert!(measured.is_finite());
        cost(x);
        match x["test"].as_str().unwrap() {
            "poisson" => {
                assert!(x["ratio"].is_null(), "ν 0 is configured: no ratio");
                assert_eq!(num(x, "nu"), measured);
            }
            test => {
                let (analytic, ratio) = (num(x, "analytic"), num(x, "ratio"));
                let expect = if test == "hertz" {
                    measured / analytic
                } else {
                    analytic / measured
                };
                assert!(close(ratio, expect, 1e-12), "{name}");
                assert!(ratio > 0.0, "{name}: ratio {ratio}");
            }
        }
    }
    // The analytic values are the formulas' for the geometry written.
    let col = c.iter().find(|x| x["test"] == "column").unwrap();
    let g = &col["geometry"];
    let sag = analytic::column_sag(1000.0, num(g, "g_m_s2"), num(g, "L_m"), num(col, "E_pa"));
    assert!(close(num(col, "analytic"), sag, 1e-12));
    let bytes = std::fs::read(&png).expect("the chart is written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

/// `--mode implicit` at 1 kHz: the voxel column of 50 kPa — four times
/// past the force model's critical step — holds its E within 15 %, and
/// the volume term holds a configured ν of 0.45 within 0.05, and the
/// ball's force (the tool a constraint inside the iterations) follows E:
/// the same ratio at 5 and 50 kPa (read as `m Δx / h²` only it stayed
/// near 2 mN whatever E, ratios 0.2 and 0.02). The quick block is too
/// small for Hertz's half-space (its ratio near 1 says little); the full
/// scene's is in `docs/model.md`.
#[test]
fn the_implicit_mode_holds_e_and_nu_at_1_khz() {
    let run_e = |nu: &str, case: &str, e: &str| {
        let args = [
            "--mode",
            "implicit",
            "--iterations",
            "10",
            "--nu",
            nu,
            "--model",
            "voxel",
            "--young",
            e,
            "--case",
            case,
        ];
        cases(&args)[0].clone()
    };
    let run = |nu: &str, case: &str| run_e(nu, case, "50000");
    let column = run("0", "column");
    assert!(column["settled"].as_bool().unwrap(), "{column:#}");
    let r = num(&column, "ratio");
    assert!((0.85..=1.15).contains(&r), "column ratio {r}");
    let poisson = run("0.45", "poisson");
    assert!(poisson["settled"].as_bool().unwrap(), "{poisson:#}");
    let nu = num(&poisson, "nu");
    assert!((nu - 0.45).abs() <= 0.05, "ν {nu}");
    let soft = run_e("0", "hertz", "5000");
    let stiff = run("0", "hertz");
    for h in [&soft, &stiff] {
        assert!(h["settled"].as_bool().unwrap(), "{h:#}");
    }
    let (a, b) = (num(&soft, "ratio"), num(&stiff, "ratio"));
    assert!(close(b, a, 0.02) && a > 0.5, "Hertz ratios {a} and {b}");
    // Ten Jacobi sweeps each run the elastic kernel a bounded step runs
    // once (plus the volume term's scalar work with ν): the case's step
    // costs more than the bounded one on the same model, in the same run.
    for c in [&column, &poisson, &soft, &stiff] {
        let over = cost(c);
        assert!(over > 1.0, "implicit over bounded {over}: {c:#}");
    }
}

/// Without `--mode` and `--nu`, `grm validate` runs what issue 15 asks to
/// be shown: the implicit mode at 10 iterations, the cases of E at ν 0
/// and the compression at tissue's ν 0.45, its ratio over that; Hertz's
/// formula then takes the block's own ν (0), not the compression's.
#[test]
fn the_defaults_are_the_stiffness_true_step_and_tissue_nu_in_the_compression() {
    let c = cases(&[
        "--case",
        "poisson,hertz",
        "--model",
        "voxel",
        "--young",
        "50000",
    ]);
    assert_eq!(c.len(), 2);
    for x in &c {
        assert_eq!(x["mode"], "implicit(10, rho 0)", "{x:#}");
        assert_eq!(x["settled"], true, "{x:#}");
    }
    let poisson = c.iter().find(|x| x["test"] == "poisson").unwrap();
    let nu = num(poisson, "nu");
    assert!((nu - 0.45).abs() <= 0.05, "ν {nu}");
    assert!(close(num(poisson, "ratio"), nu / 0.45, 1e-12));
    let hertz = c.iter().find(|x| x["test"] == "hertz").unwrap();
    assert_eq!(num(hertz, "nu"), 0.0, "{hertz:#}");
    assert!(
        hertz["nu_source"]
            .as_str()
            .unwrap()
            .starts_with("configured"),
        "{hertz:#}"
    );
}
