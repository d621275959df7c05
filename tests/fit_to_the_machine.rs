//! The start-up fit (`realtime.fit`, `src/rt/fit.rs`) on the virtual
//! clock, where a step's cost is the cost table's price of its work, so
//! every choice is the scene's alone: a scene whose step does not fit its
//! share of the budget is rebuilt at the finest coarser voxel size that
//! fits, and says so in its report; one that fits keeps its voxels; `Off`
//! and `Report` change nothing in a run; a resampled tissue keeps its
//! physical extent, and its anchors hold the same faces.

#[path = "common/cli.rs"]
mod cli;

use std::path::Path;

use grm::config;
use grm::rt::{ClockKind, Fit, Sim, SimOptions, VOXEL_LADDER};

fn virtual_clock() -> SimOptions {
    SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    }
}

/// A 32³ cube held at its bottom face, at `budget_share` of a 1 kHz
/// period, fitted as `fit` says.
fn cube(budget_share: f64, fit: &str) -> config::Scene {
    let src = format!(
        "Scene(volume: (voxel_size: 0.001, dims: (32, 32, 32), \
         shapes: [Add(Box(min: (0, 0, 0), max: (32, 32, 32)))]), \
         material: (material: \"liver\"), \
         anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))], \
         realtime: (budget_share: {budget_share}, fit: {fit}))"
    );
    config::parse(&src, Path::new("cube.ron"), None).unwrap()
}

#[test]
fn a_step_over_its_share_is_fitted_to_the_finest_coarser_voxel_that_fits() {
    let scene = cube(0.3, "Resolution");
    let (sim, _c) = Sim::new(&scene, virtual_clock()).unwrap();
    let fit = sim.fit().expect("fitted").clone();
    assert_eq!(fit.mode, "resolution");
    assert_eq!(fit.measured, "cost table");
    assert!(
        !fit.scene.fits,
        "the scene's own voxels do not fit: {fit:?}"
    );
    assert!(fit.chosen.fits, "{fit:?}");
    assert!(fit.chosen.voxel_scale > 1.0, "{fit:?}");
    assert!(VOXEL_LADDER.contains(&fit.chosen.voxel_scale));
    // The finest that fits: every finer one tried did not.
    for t in &fit.tried {
        if t.voxel_scale < fit.chosen.voxel_scale {
            assert!(!t.fits, "{t:?} is finer and fits");
        }
    }
    // The margin times the chosen step is within the share; the scene's is not.
    assert!(grm::rt::FIT_MARGIN * fit.chosen.step_us <= fit.share_us);
    assert!(grm::rt::FIT_MARGIN * fit.scene.step_us > fit.share_us);
    // The loop is built at the chosen size, with fewer elements.
    let mm = sim.tissue.model.voxel_size() * 1e3;
    assert!((mm - fit.chosen.voxel_size_mm).abs() < 1e-9, "{mm} mm");
    assert!((mm - fit.chosen.voxel_scale).abs() < 1e-9);
    assert_eq!(sim.tissue.element_count(), fit.chosen.elements);
    assert!(fit.chosen.elements < fit.scene.elements);
    assert!(
        fit.summary
            .starts_with(&format!("fit: {} mm voxels", fit.chosen.voxel_scale))
    );
    // The report carries it.
    let report = sim.report(Default::default());
    assert_eq!(report.fit.as_ref(), Some(&fit));
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(
        json["fit"]["chosen"]["voxel_size_mm"].as_f64(),
        Some(fit.chosen.voxel_size_mm)
    );
}

#[test]
fn report_says_the_step_does_not_fit_and_changes_nothing() {
    let (sim, _c) = Sim::new(&cube(0.3, "Report"), virtual_clock()).unwrap();
    let fit = sim.fit().unwrap();
    assert!(!fit.scene.fits && !fit.chosen.fits);
    assert_eq!(fit.tried.len(), 1);
    assert!(fit.summary.contains("does not fit"), "{}", fit.summary);
    assert_eq!(sim.tissue.model.voxel_size(), 1e-3);
}

#[test]
fn a_scene_that_fits_keeps_its_voxels() {
    // The embedded demo, which asks for `fit: Resolution`.
    let (scene, _t) = config::demo();
    assert_eq!(scene.realtime.fit, Fit::Resolution);
    let (sim, _c) = Sim::new(&scene, virtual_clock()).unwrap();
    let fit = sim.fit().unwrap();
    assert!(fit.scene.fits, "{fit:?}");
    assert_eq!(fit.chosen, fit.scene);
    assert_eq!(fit.tried.len(), 1);
    assert_eq!(sim.tissue.model.voxel_size(), scene.grid.voxel_size());
    assert!(fit.summary.ends_with(": fits"), "{}", fit.summary);
}

/// The demo's cut for `ticks` ticks with `fit`: the state hash, misses and
/// faces released.
fn demo_run(fit: Fit, ticks: u64) -> (u64, u64, u64) {
    let (mut scene, traj) = config::demo();
    scene.realtime.fit = fit;
    let opts = SimOptions {
        trajectory: Some(std::sync::Arc::new(traj)),
        ..virtual_clock()
    };
    let (mut sim, _c) = Sim::new(&scene, opts).unwrap();
    assert_eq!(sim.fit().is_none(), fit == Fit::Off);
    for _ in 0..ticks {
        sim.tick().unwrap();
    }
    let r = sim.report(Default::default());
    (sim.state_hash(), r.deadline_misses, r.separations)
}

#[test]
fn off_report_and_a_fitting_resolution_step_the_same() {
    let off = demo_run(Fit::Off, 600);
    assert!(off.2 > 0, "the blade cut: {off:?}");
    assert_eq!(demo_run(Fit::Report, 600), off);
    assert_eq!(demo_run(Fit::Resolution, 600), off);
}

/// The tissue's extent on each axis from the model's rest positions, m.
fn extent(sim: &Sim) -> [(f32, f32); 3] {
    let m = &sim.tissue.model;
    let mut e = [(f32::MAX, f32::MIN); 3];
    for i in 0..sim.tissue.vertex_count() {
        let p = m.rest_position(i);
        for a in 0..3 {
            e[a] = (e[a].0.min(p[a]), e[a].1.max(p[a]));
        }
    }
    e
}

#[test]
fn a_resampled_tissue_keeps_its_extent_and_its_anchors_hold_the_same_faces() {
    // The demo's block (40 × 32 × 16 mm, held at z = 0), with a second
    // anchor holding its far x face (x = 40 voxels) alone.
    let (mut scene, _t) = config::demo();
    scene.realtime.fit = Fit::Off;
    let far = grm::layout::Anchor::Box {
        min: [40.0, -1.0, -1.0],
        max: [40.0, 33.0, 17.0],
    };
    scene.anchors.push(far);
    for scale in VOXEL_LADDER {
        let (sim, _c) = Sim::at_voxel_scale(&scene, virtual_clock(), scale).unwrap();
        let h = scale as f32 * 1e-3;
        assert!((sim.tissue.model.voxel_size() - scale * 1e-3).abs() < 1e-12);
        let e = extent(&sim);
        for (a, size) in [(0, 40e-3f32), (1, 32e-3), (2, 16e-3)] {
            assert!(
                e[a].0.abs() < 1e-7,
                "×{scale} axis {a} starts at {}",
                e[a].0
            );
            assert!(
                (e[a].1 - size).abs() <= 0.5 * h + 1e-6,
                "×{scale} axis {a}: {} m against {size}",
                e[a].1
            );
        }
        let m = &sim.tissue.model;
        let (mut bottom, mut far_face) = (0, 0);
        for i in 0..sim.tissue.vertex_count() {
            let p = m.rest_position(i);
            let on_bottom = p[2].abs() < 1e-7;
            let on_far = (p[0] - e[0].1).abs() < 1e-7;
            assert_eq!(
                m.is_fixed(i),
                on_bottom || on_far,
                "×{scale}: vertex at {p:?} (held: {})",
                m.is_fixed(i)
            );
            bottom += on_bottom as usize;
            far_face += on_far as usize;
        }
        assert!(bottom > 0 && far_face > 0, "×{scale}");
    }
}

#[test]
fn a_fitted_run_replays_at_its_voxel_size() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("cube.ron");
    let src = "Scene(volume: (voxel_size: 0.001, dims: (24, 24, 24), \
               shapes: [Add(Box(min: (0, 0, 0), max: (24, 24, 24)))]), \
               material: (material: \"liver\"), \
               anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))], \
               realtime: (budget_share: 0.15))";
    std::fs::write(&scene, src).unwrap();
    let (rec, r) = (dir.path().join("run.rec"), dir.path().join("r.json"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = cli::grm(&[
        "run",
        &s(&scene),
        "--clock",
        "virtual",
        "--ticks",
        "50",
        "--fit",
        "resolution",
        "--record",
        &s(&rec),
        "--report",
        &s(&r),
    ]);
    let err = cli::ok(&out);
    let report = cli::json(&r);
    let scale = report["fit"]["chosen"]["voxel_scale"].as_f64().unwrap();
    assert!(scale > 1.0, "{report}");
    assert!(err.contains("fit: "), "{err}");
    let text = std::fs::read_to_string(&rec).unwrap();
    assert!(
        text.contains(&format!("\nvoxel_scale {scale:?}\n")),
        "{text}"
    );
    let out = cli::grm(&["replay", &s(&rec)]);
    cli::ok(&out);
    let said = cli::said(&out);
    assert!(said.contains("the same as recorded"), "{said}");
}
