//! `Mode::Implicit` (issue 15's integrator): at 1 kHz a voxel column of
//! E = 50 kPa — four times past the force model's critical step — stays
//! bounded and sags as `ρ g L² / (2E)` says, within 15 %; the residual
//! of a step falls with its iterations; the volume term makes a
//! compressed block bulge.

use grm::layout::{self, Anchor, BuildOptions};
use grm::model::{self, Damping, Material, Mode, Model, Params, State, WallClock, Workspace};
use grm::volume::VoxelGrid;

const H: f64 = 1e-3;
const RHO: f64 = 1000.0;

/// A 4 × 4 × 16 voxel column of `e` Pa, its base (z ≤ 2 voxels) anchored,
/// as `grm validate --quick`'s; the voxel model when `voxel`.
fn column(e: f64, voxel: bool, mode: Mode, gravity: f64, damping: f64) -> Model {
    column_with(e, voxel, mode, gravity, damping, (0.0, None))
}

/// [`column`] of a material of Poisson's ratio `nu.0`, with the scene's
/// override `nu.1` (`Params::poisson`).
fn column_with(
    e: f64,
    voxel: bool,
    mode: Mode,
    gravity: f64,
    damping: f64,
    nu: (f64, Option<f64>),
) -> Model {
    let grid = VoxelGrid::full([4, 4, 16], H);
    let mut opts = BuildOptions::plain(if voxel { 0 } else { 2 });
    opts.densities = vec![RHO];
    opts.anchors = vec![Anchor::HalfSpace {
        point: [0.0, 0.0, 2.0],
        normal: [0.0, 0.0, 1.0],
    }];
    let l = layout::build(&grid, &opts);
    let mat = Material {
        youngs_modulus: e,
        poisson: nu.0,
        density: RHO,
        damping: Damping::from_rate(damping),
        failure_stress: f64::MAX,
    };
    let params = Params {
        mode,
        gravity: [0.0, 0.0, -gravity],
        poisson: nu.1,
        ..Params::default()
    };
    Model::new(&l, &[mat], params).unwrap()
}

/// Mean z displacement of the top face's vertices.
fn top_sag(m: &Model, s: &State) -> f64 {
    let top: Vec<usize> = (0..m.vertex_count())
        .filter(|&i| (m.rest_position(i)[2] as f64 / H).round() as i64 == 16)
        .collect();
    -top.iter().map(|&i| s.u[2][i] as f64).sum::<f64>() / top.len() as f64
}

/// The analytic sag of the column's free part (14 mm above the anchored
/// layers) under `g`, for `e` Pa.
fn analytic_sag(e: f64, g: f64) -> f64 {
    RHO * g * 0.014f64.powi(2) / (2.0 * e)
}

fn implicit(iterations: u32) -> Mode {
    Mode::Implicit {
        iterations,
        rho: 0.0,
    }
}

/// Steps `m` from rest `n` times; the state and the last report.
fn run(m: &Model, n: usize) -> (State, model::StepReport) {
    let (mut s, mut ws) = (State::new(m), Workspace::new(m));
    let mut clock = WallClock::default();
    let mut r = model::StepReport::default();
    for _ in 0..n {
        r = model::step(m, &mut s, &mut ws, None, &mut clock);
    }
    (s, r)
}

#[test]
fn the_column_sags_as_its_modulus_says_at_1_khz() {
    // 1 kHz is 4× the force model's critical step here (0.24 ms).
    for voxel in [true, false] {
        let m = column(50_000.0, voxel, implicit(10), 0.1, 500.0);
        assert!(m.critical_timestep() < 0.3e-3);
        let (s, _) = run(&m, 1500);
        let ratio = analytic_sag(50_000.0, 0.1) / top_sag(&m, &s);
        // The GRM's coarse elements hold E as a voxel does: the
        // isotropic-affine term (before it they were stiffer, 1.14 here).
        let within = 0.85..=1.15;
        if !voxel {
            assert!(m.anisotropic_elements() > 0);
        }
        assert!(
            within.contains(&ratio),
            "effective over configured E {ratio} (voxel model: {voxel})"
        );
    }
}

#[test]
fn the_residual_falls_with_the_iterations() {
    let m0 = column(50_000.0, true, implicit(10), 9.81, 0.0);
    // A state in motion: 30 steps of falling from rest.
    let (s0, _) = run(&m0, 30);
    let mut last = f32::INFINITY;
    for it in [1, 4, 16, 64] {
        let mut m = m0.clone();
        m.set_params(Params {
            mode: implicit(it),
            ..*m0.params()
        });
        let (mut s, mut ws) = (s0.clone(), Workspace::new(&m));
        let r = model::step(&m, &mut s, &mut ws, None, &mut WallClock::default());
        assert_eq!(r.residual.iterations, it);
        assert!(r.residual.first > 0.0);
        assert!(
            r.residual.last < last,
            "{it} iterations: residual {} after {last}",
            r.residual.last
        );
        if it > 1 {
            assert!(r.residual.last < r.residual.first);
        }
        last = r.residual.last;
    }
    assert!(last < first_one_iteration(&m0, &s0));
}

/// Residual against iterations and Chebyshev's ρ, for `docs/model.md`:
/// its table printed and plotted to `docs/img/implicit-convergence.svg`
/// (`cargo test --release --test implicit_mode -- --ignored --nocapture`).
#[test]
#[ignore = "prints the convergence table and writes its plot"]
fn convergence_table() {
    let m0 = column(50_000.0, true, implicit(10), 9.81, 0.0);
    let (s0, _) = run(&m0, 30);
    let counts = [1u32, 2, 4, 8, 16, 32, 64, 128, 256];
    let mut curves = Vec::new();
    for rho in [0.0, 0.9, 0.99] {
        let mut line = format!("rho {rho}:");
        let mut curve = Vec::new();
        for it in counts {
            let mut m = m0.clone();
            m.set_params(Params {
                mode: Mode::Implicit {
                    iterations: it,
                    rho,
                },
                ..*m0.params()
            });
            let (mut s, mut ws) = (s0.clone(), Workspace::new(&m));
            let r = model::step(&m, &mut s, &mut ws, None, &mut WallClock::default());
            line += &format!(" {it}:{:.3e}/{:.3e}", r.residual.last, r.residual.first);
            curve.push((it as f64, r.residual.last as f64));
        }
        println!("{line}");
        curves.push((rho, curve));
    }
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/img/implicit-convergence.svg");
    plot_convergence(&path, &curves);
    println!("plot: {}", path.display());
}

/// Residual against iterations on log axes, a line per ρ.
fn plot_convergence(path: &std::path::Path, curves: &[(f64, Vec<(f64, f64)>)]) {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (720, 440)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Implicit mode: residual |∇Φ| against Jacobi iterations (voxel column, 50 kPa, 1 kHz)",
            ("sans-serif", 15),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d((1f64..256f64).log_scale(), (5e-8f64..1e-4f64).log_scale())
        .unwrap();
    chart
        .configure_mesh()
        .x_desc("iterations per step")
        .y_desc("residual, N")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .unwrap();
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
    ];
    for ((rho, curve), colour) in curves.iter().zip(colours) {
        chart
            .draw_series(LineSeries::new(
                curve.iter().copied(),
                colour.stroke_width(2),
            ))
            .unwrap()
            .label(format!("Chebyshev ρ = {rho}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(curve.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .unwrap();
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .unwrap();
    root.present().unwrap();
}

/// The residual after one iteration from `s`.
fn first_one_iteration(m0: &Model, s: &State) -> f32 {
    let mut m = m0.clone();
    m.set_params(Params {
        mode: implicit(1),
        ..*m0.params()
    });
    let (mut s, mut ws) = (s.clone(), Workspace::new(&m));
    model::step(&m, &mut s, &mut ws, None, &mut WallClock::default())
        .residual
        .last
}

#[test]
fn a_kicked_50_kpa_column_at_1_khz_stays_bounded_and_comes_to_rest() {
    for nu in [0.0, 0.45] {
        let mut m = column(50_000.0, true, implicit(5), 9.81, 20.0);
        m.set_params(Params {
            poisson: Some(nu),
            ..*m.params()
        });
        let (mut s, mut ws) = (State::new(&m), Workspace::new(&m));
        for i in 0..m.vertex_count() {
            if !m.is_fixed(i) {
                s.v[0][i] = 0.5 * ((i as f32) * 0.7).sin();
                s.v[1][i] = 0.5 * ((i as f32) * 1.3).cos();
            }
        }
        let e0 = s.kinetic_energy(&m);
        let mut most = 0f64;
        let mut clock = WallClock::default();
        for _ in 0..3000 {
            model::step(&m, &mut s, &mut ws, None, &mut clock);
            most = most.max(s.kinetic_energy(&m));
        }
        assert!(
            most <= 1.01 * e0,
            "ν {nu}: kinetic energy grew to {most} from {e0}"
        );
        assert!(s.u.iter().flatten().all(|x| x.is_finite()));
        assert!(s.kinetic_energy(&m) < 1e-6 * e0, "ν {nu}: not at rest");
        let ratio = analytic_sag(50_000.0, 9.81) / top_sag(&m, &s);
        assert!(ratio > 0.85, "ν {nu}: effective over configured E {ratio}");
    }
}

/// The 4 × 4 × 16 voxel column of 50 kPa with material ν `nu` and the
/// scene-wide override `poisson`, after 100 implicit steps under 9.81
/// m/s²: its state.
fn column_of(nu: f64, poisson: Option<f64>) -> (Model, State) {
    let m = column_with(50_000.0, true, implicit(5), 9.81, 20.0, (nu, poisson));
    let (mut s, mut ws) = (State::new(&m), Workspace::new(&m));
    for _ in 0..100 {
        model::step(&m, &mut s, &mut ws, None, &mut WallClock::default());
    }
    (m, s)
}

/// Issue 15: each element's volume term takes its material's ν; the
/// scene's `model.poisson` overrides every material's when set.
#[test]
fn the_volume_term_takes_the_material_poisson_ratio_unless_overridden() {
    let sag = |nu, poisson| {
        let (m, s) = column_of(nu, poisson);
        top_sag(&m, &s)
    };
    let plain = sag(0.0, None);
    let material = sag(0.45, None);
    let overridden = sag(0.0, Some(0.45));
    let off = sag(0.45, Some(0.0));
    assert!(
        (material - plain).abs() > 0.05 * plain,
        "ν 0.45 of the material changes the sag: {material} against {plain}"
    );
    assert!(
        (material - overridden).abs() < 1e-4 * plain,
        "the material's ν and the override agree: {material} against {overridden}"
    );
    assert_eq!(off, plain, "an override of 0 is no volume term");
}
