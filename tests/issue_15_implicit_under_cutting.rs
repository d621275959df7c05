//! Issue 15: the implicit mode (Jacobi on the element energy, no
//! factorisation, so that topology changes cost nothing to the solver)
//! under cutting. A block anchored at its base is cut down through the
//! middle by a blade, the cut refined by reconstruction (elements made
//! by topology change, whose implicit data `refresh_lane` writes); after
//! it each half stands under its own weight and sags as the uncut block
//! did and as `ρ g L² / (2E)` says (ν 0: the uniaxial sag does not depend
//! on the width), the vertices beside the cut, which hang on made
//! elements, included; and the anchored base made by refinement stays
//! at rest.

use grm::cut::ToolMode;
use grm::layout::{Anchor, BuildOptions, Capacity};
use grm::model::{Damping, Material, Mode, Model, Params, State, Tool, ToolShape};
use grm::volume::VoxelGrid;

#[path = "common/tissue.rs"]
mod tissue;
use tissue::Cut;

const H: f64 = 1e-3;
const RHO: f64 = 1000.0;
const E: f64 = 50_000.0;
const G: f64 = 0.1;
/// The anchored layers: z ≤ 2 voxels.
const BASE: f64 = 2.0;
/// The block's height, voxels.
const TOP: f64 = 16.0;
/// The blade's plane, x in voxels.
const CUT_X: f32 = 8.0;

fn block() -> Cut {
    let grid = VoxelGrid::full([16, 8, 16], H);
    let opts = BuildOptions {
        max_level: grm::layout::deepest_level(grid.dims()),
        densities: vec![RHO],
        anchors: vec![Anchor::HalfSpace {
            point: [0.0, 0.0, BASE],
            normal: [0.0, 0.0, 1.0],
        }],
        capacity: Capacity {
            elements: 3.0,
            vertices: 3.0,
        },
    };
    let mat = Material {
        youngs_modulus: E,
        poisson: 0.0,
        density: RHO,
        // Overdamped, as `grm validate`'s column: rest within a few
        // hundred steps.
        damping: Damping::from_rate(500.0),
        failure_stress: f64::MAX,
    };
    let params = Params {
        mode: Mode::Implicit {
            iterations: 10,
            rho: 0.0,
        },
        gravity: [0.0, 0.0, -G],
        ..Params::default()
    };
    Cut::new(&grid, &opts, &[mat], params, tissue::blade_only(16))
}

/// The mean z sag of the top face's vertices whose rest x (voxels) is
/// in `x`.
fn top_sag(m: &Model, s: &State, x: std::ops::RangeInclusive<f32>) -> f64 {
    let top: Vec<usize> = (0..m.vertex_count())
        .filter(|&i| {
            let p = m.rest_position(i).map(|c| c / H as f32);
            (p[2] as f64 - TOP).abs() < 1e-3 && x.contains(&p[0].round())
        })
        .collect();
    assert!(!top.is_empty());
    -top.iter().map(|&i| s.u[2][i] as f64).sum::<f64>() / top.len() as f64
}

/// The sag of the free height above the anchored layers.
fn analytic_sag() -> f64 {
    RHO * G * ((TOP - BASE) * H).powi(2) / (2.0 * E)
}

/// A blade along y at x = `CUT_X` voxels, its lowest point at `z` m.
fn blade_at(z: f32) -> Tool {
    let s = std::f32::consts::FRAC_1_SQRT_2;
    Tool {
        shape: ToolShape::Capsule {
            radius: 0.1e-3,
            half_length: 30e-3,
        },
        position: [CUT_X * H as f32, 4e-3, z],
        orientation: [s, s, 0.0, 0.0],
    }
}

/// The block settled under gravity (its top's mean sag, m), then cut
/// down through the plane from above the top to just above the anchored
/// layers and out the way the blade came, the queue drained and the
/// halves come to rest; the invariants checked at every tick.
fn cut_and_settled() -> (Cut, f64) {
    let mut c = block();
    assert!(c.check().all());
    let settle = |c: &mut Cut, n: usize| {
        for _ in 0..n {
            let (r, _) = c.tick(None);
            assert!(r.residual.iterations > 0, "an implicit step");
        }
    };
    settle(&mut c, 800);
    let whole = top_sag(&c.tissue.model, &c.tissue.state, 0.0..=16.0);
    let (down, hold) = (300, 50);
    for i in 0..down + hold + down {
        let t = if i < down {
            i as f32 / down as f32
        } else if i < down + hold {
            1.0
        } else {
            1.0 - (i - down - hold) as f32 / down as f32
        };
        let z = ((TOP + 2.0) as f32 - (TOP + 2.0 - BASE - 0.5) as f32 * t) * H as f32;
        let tool = blade_at(z);
        c.tick(Some((&tool, ToolMode::Blade)));
        // Caught: a vertex left with no element and no mass by the cut
        // had a Jacobi diagonal of 0, and its sweep 0 / 0 made the state
        // NaN at the cut's first tick.
        let k = c.check();
        assert!(k.always(), "tick {i}: {k:?}");
    }
    for _ in 0..2000 {
        if c.cutter().queue_len() == 0 {
            break;
        }
        c.tick(None);
    }
    assert_eq!(c.cutter().queue_len(), 0);
    settle(&mut c, 1000);
    (c, whole)
}

#[test]
fn a_block_cut_in_the_implicit_mode_stands_in_two_halves_that_sag_as_e_says() {
    let (c, whole) = cut_and_settled();
    let ratio = analytic_sag() / whole;
    assert!(
        (0.85..=1.15).contains(&ratio),
        "uncut: effective over configured E {ratio}"
    );
    let totals = *c.cutter().totals();
    let made = c.tissue.model.origins();
    assert!(totals.separations > 100, "{totals:?}");
    assert!(totals.ops > 0, "reconstruction made elements: {totals:?}");
    assert!(made.made_elements > 0, "{made:?}");
    let k = c.check();
    assert!(k.all(), "{k:?}");
    let (m, s) = (&c.tissue.model, &c.tissue.state);
    // Each half's top as a whole sags as E says.
    for (half, x) in [("left", 0.0..=CUT_X), ("right", CUT_X..=16.0)] {
        let ratio = analytic_sag() / top_sag(m, s, x);
        assert!(
            (0.85..=1.15).contains(&ratio),
            "{half} half: effective over configured E {ratio} (uncut {:.4})",
            analytic_sag() / whole
        );
    }
    // Caught: beside the cut, where reconstruction made the elements, the
    // top sagged as 0.82 of E and the outer sides as 1.12 of it, each
    // half leaning towards the cut (`Mode::Force` the same). A lattice
    // point made by refining an element took the element's interpolated
    // displacement even where an anchor holds it, and was held there: the
    // anchored base sank under the cut by 0.7–1.7e-7 m, most of the sag.
    let ratio = analytic_sag() / top_sag(m, s, CUT_X - 1.0..=CUT_X + 1.0);
    assert!(
        (0.85..=1.15).contains(&ratio),
        "beside the cut: effective over configured E {ratio}"
    );
    // (A vertex the cut left without an element has no mass and is not
    // free either; it keeps where it was.)
    let sunk: Vec<[f32; 3]> = (0..m.vertex_count())
        .filter(|&i| m.is_fixed(i) && m.vertex_mass(i) > 0.0)
        .filter(|&i| (0..3).any(|k| s.u[k][i] != 0.0))
        .map(|i| m.rest_position(i).map(|x| x / H as f32))
        .collect();
    assert!(
        sunk.is_empty(),
        "anchored vertices displaced, at (voxels): {sunk:?}"
    );
    // At rest: no free vertex moves (one left with no element keeps the
    // velocity it was made with, and no mass to move).
    let fastest = (0..m.vertex_count())
        .filter(|&i| m.vertex_mass(i) > 0.0 && !m.is_fixed(i))
        .map(|i| {
            (0..3)
                .map(|c| (s.v[c][i] as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    assert!(
        fastest < 1e-5,
        "at rest: the fastest vertex moves {fastest} m/s"
    );
}
