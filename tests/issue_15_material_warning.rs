//! Issue 15: when a scene's material cannot be held at its rate within
//! its budget, the loop says so at start-up, with what would hold it
//! (`Sim::material_warning`, printed by `grm run` after the fit's line;
//! the report's `material_warning`). On the virtual clock, so the fit's
//! measurement is the cost table's price.

use std::path::Path;

use grm::config;
use grm::rt::{ClockKind, Scheduling, Sim, SimOptions};

fn sim(material: &str, mode: &str) -> Sim {
    let src = format!(
        "Scene(
            volume: (voxel_size: 0.001, dims: (8, 8, 8), shapes: [Add(Box(min: (0, 0, 0), max: (8, 8, 8)))]),
            material: (material: \"{material}\"),
            anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
            model: (mode: {mode}),
        )"
    );
    let scene = config::parse(&src, Path::new("held.ron"), None).unwrap();
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    Sim::new(&scene, opts).unwrap().0
}

#[test]
fn a_bounded_step_that_caps_the_material_says_so_and_names_the_implicit_mode() {
    let s = sim("liver", "Bounded(alpha: 1.0)");
    let (held, capped) = s.tissue.model.stiffness_held().unwrap();
    // Liver (5 kPa) in 1 mm voxels at 1 kHz: the cap `m / (n dt²)` is
    // below the elements' stiffness (0.20 of it held here), and a
    // stiffer material is held less.
    assert!(held < 0.5, "{held}");
    assert!(capped > 0);
    let (stiffer, _) = sim("vessel_wall", "Bounded(alpha: 1.0)")
        .tissue
        .model
        .stiffness_held()
        .unwrap();
    assert!(stiffer < held, "{stiffer} against {held}");
    let w = s.material_warning().expect("a warning");
    assert!(
        w.starts_with("material: at 1000 Hz the bounded step holds"),
        "{w}"
    );
    assert!(w.contains("Implicit"), "{w}");
    assert_eq!(s.report(Scheduling::default()).material_warning, Some(w));
}

#[test]
fn a_step_that_holds_its_material_within_the_budget_says_nothing() {
    // The implicit mode at a count whose step fits the budget.
    let s = sim("liver", "Implicit(iterations: 4, rho: 0)");
    assert_eq!(s.tissue.model.stiffness_held(), None);
    assert!(s.fit().unwrap().chosen.fits);
    assert_eq!(s.material_warning(), None);
    assert_eq!(s.report(Scheduling::default()).material_warning, None);
    // The force model holds every element's stiffness (when stable).
    assert_eq!(sim("liver", "Force").material_warning(), None);
}

#[test]
fn an_implicit_step_too_dear_for_the_budget_says_the_planner_will_cut_its_iterations() {
    let s = sim("liver", "Implicit(iterations: 1000, rho: 0)");
    assert!(!s.fit().unwrap().chosen.fits);
    let w = s.material_warning().expect("a warning");
    assert!(w.contains("at 1000 iterations"), "{w}");
    assert!(w.contains("down to 250"), "{w}");
    assert!(w.contains("fewer iterations"), "{w}");
}
