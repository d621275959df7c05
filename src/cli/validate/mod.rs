//! `grm validate [--json] [--png FILE] [--mode force|bounded|implicit]
//! [--iterations N] [--rho R] [--nu NU] [--rate HZ] [--quick]` (default:
//! the implicit mode, 10 iterations, ν 0.45 in the compression and 0 in
//! the cases of E): the model against analytic answers — a column's sag under
//! its own weight, Hertz indentation by the ball tool, a cantilever's tip
//! deflection, and the Poisson ratio of a compressed block — each as
//! effective over configured E, the GRM and the voxel model side by
//! side. Every scene is built in code (`cases`) and stepped to rest
//! through `rt::Sim` on the virtual clock (`settle`, which says what "at
//! rest" means). `docs/model.md`, "Validation", has today's table.

mod analytic;
mod cases;
mod chart;
mod cost;
mod settle;

use std::path::PathBuf;
use std::process::ExitCode;

use grm::model::Mode;

use cases::{Outcome, Setup, Test};

#[derive(clap::Args)]
pub struct Args {
    /// Print the cases as JSON (`{cases: [...]}`).
    #[arg(long)]
    json: bool,
    /// Write a chart of the ratios, per case and model, to this PNG.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// The stiffness mode (default: implicit, the integrator that holds
    /// the configured stiffness at 1 kHz; `bounded` is the model's
    /// default mode, `force` the plain explicit one).
    #[arg(long, value_enum, default_value = "implicit")]
    mode: ModeArg,
    /// Jacobi iterations per step of `--mode implicit`.
    #[arg(long, default_value_t = 10, value_parser = iterations)]
    iterations: u32,
    /// Chebyshev's spectral radius of `--mode implicit`, in [0, 1).
    #[arg(long, default_value_t = 0.0, value_parser = rho)]
    rho: f64,
    /// The material's Poisson ratio in every case (the volume term of
    /// `--mode implicit`). Default: 0 in the column, the cantilever and
    /// Hertz, whose ratios are of E, and 0.45 (tissue's) in the
    /// compression, whose ratio is of ν.
    #[arg(long, value_parser = poisson)]
    nu: Option<f64>,
    /// Ticks (model steps) per second.
    #[arg(long, default_value_t = 1000.0, value_parser = rate)]
    rate: f64,
    /// Young's moduli to run, Pa (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "5000,50000", value_parser = modulus)]
    young: Vec<f64>,
    /// Only these cases (comma-separated; default: all).
    #[arg(long, value_delimiter = ',', value_enum)]
    case: Vec<Test>,
    /// Only this model (default: both).
    #[arg(long, value_enum)]
    model: Option<ModelArg>,
    /// Gravity of the column and the cantilever, m/s² (the answers are
    /// linear in it; at 9.81 the soft bodies buckle or bend beyond linear
    /// theory: `docs/model.md`, "Validation").
    #[arg(long, default_value_t = cases::GRAVITY, value_parser = gravity)]
    gravity: f64,
    /// The Hertz ball's radius, mm (= voxels), 4 to 24: pressed R/5, in a
    /// block 5 R across and 4.5 R deep (over 10 contact radii).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(4..=24))]
    radius: u32,
    /// Coarser grids and a 3 s tick cap (for tests): the same code path.
    #[arg(long)]
    quick: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Force,
    Bounded,
    Implicit,
}

#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
enum ModelArg {
    Grm,
    Voxel,
}

fn rate(s: &str) -> Result<f64, String> {
    let r: f64 = s.parse().map_err(|e| format!("{e}"))?;
    grm::bounds::RATE_HZ
        .check("--rate (Hz)", r)
        .map_err(|e| e.to_string())
}

fn iterations(s: &str) -> Result<u32, String> {
    let n: i64 = s.parse().map_err(|e| format!("{e}"))?;
    grm::bounds::ITERATIONS
        .check("--iterations", n)
        .map(|n| n as u32)
        .map_err(|e| e.to_string())
}

fn rho(s: &str) -> Result<f64, String> {
    let r: f64 = s.parse().map_err(|e| format!("{e}"))?;
    grm::bounds::RHO
        .check("--rho", r)
        .map_err(|e| e.to_string())
}

fn poisson(s: &str) -> Result<f64, String> {
    let r: f64 = s.parse().map_err(|e| format!("{e}"))?;
    grm::bounds::POISSON
        .check("--nu", r)
        .map_err(|e| e.to_string())
}

fn gravity(s: &str) -> Result<f64, String> {
    let g: f64 = s.parse().map_err(|e| format!("{e}"))?;
    match grm::bounds::GRAVITY.check("--gravity (m/s²)", g) {
        Ok(g) if g > 0.0 => Ok(g),
        Ok(_) => Err("--gravity must be above 0".into()),
        Err(e) => Err(e.to_string()),
    }
}

fn modulus(s: &str) -> Result<f64, String> {
    let e: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if e.is_finite() && (1.0..=1e9).contains(&e) {
        Ok(e)
    } else {
        Err("a Young's modulus in 1..=1e9 Pa".into())
    }
}

/// The Poisson ratio of the compression when `--nu` is not given.
pub const COMPRESSION_NU: f64 = 0.45;

/// The material's ν in `test`: `--nu` when given, else 0 in the cases
/// of E and [`COMPRESSION_NU`] in the compression.
fn case_nu(given: Option<f64>, test: Test) -> f64 {
    given.unwrap_or(match test {
        Test::Poisson => COMPRESSION_NU,
        _ => 0.0,
    })
}

/// The cases in the order they run: the compression first, so that Hertz
/// takes the model's measured ν.
const ORDER: [Test; 4] = [Test::Poisson, Test::Column, Test::Cantilever, Test::Hertz];

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let setup = Setup {
        mode: match args.mode {
            ModeArg::Force => Mode::Force,
            ModeArg::Bounded => grm::model::Params::default().mode,
            ModeArg::Implicit => Mode::Implicit {
                iterations: args.iterations.max(1),
                rho: args.rho,
            },
        },
        poisson: 0.0,
        rate_hz: args.rate,
        density: 1000.0,
        gravity: args.gravity,
        quick: args.quick,
        hertz_radius_voxels: args.radius,
    };
    let tests: Vec<Test> = ORDER
        .into_iter()
        .filter(|t| args.case.is_empty() || args.case.contains(t))
        .collect();
    let models: Vec<bool> = [false, true]
        .into_iter()
        .filter(|&voxel| match args.model {
            None => true,
            Some(m) => (m == ModelArg::Voxel) == voxel,
        })
        .collect();
    let total = tests.len() * models.len() * args.young.len();
    let bar = progress_bar(total as u64);
    let mut out: Vec<Outcome> = Vec::new();
    for &e in &args.young {
        for &voxel in &models {
            // The compression's measured ν, and the ν it was run at.
            let mut nu = None;
            for &test in &tests {
                let setup = Setup {
                    poisson: case_nu(args.nu, test),
                    ..setup
                };
                let label = format!(
                    "{} {} E {e} Pa",
                    test.name(),
                    if voxel { "voxel" } else { "grm" }
                );
                bar.set_message(label.clone());
                // Hertz takes the compression's measured ν when the
                // compression ran at Hertz's own (the model's ν is what
                // the dent feels); else the configured one.
                let measured = nu.and_then(|(at, nu)| (at == setup.poisson).then_some(nu));
                let o = cases::run(&setup, test, e, voxel, measured, &|t| {
                    bar.set_message(format!("{label}: tick {t}"))
                })?;
                if test == Test::Poisson && o.settled {
                    nu = o.nu.map(|nu| (setup.poisson, nu));
                }
                out.push(o);
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    if let Some(path) = &args.png {
        chart::write(path, &setup, &out)?;
    }
    if args.json {
        say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "cases": out }))?
        );
    } else {
        text(&setup, &out);
    }
    Ok(ExitCode::SUCCESS)
}

fn text(setup: &Setup, out: &[Outcome]) {
    say!(
        "grm validate: mode {}, {} Hz, 1 mm voxels, density {} kg/m³{}",
        cases::mode_name(setup.mode),
        setup.rate_hz,
        setup.density,
        if setup.quick { ", quick" } else { "" }
    );
    say!("stiffness by the energy rule k = E h / 6; ratio = effective / configured E");
    say!(
        "ns/el: wall time of the case's step per element-step (one thread, at the end of the case); \
         bnd: the default bounded step's on the same model and state; ×bnd: their ratio"
    );
    say!(
        "{:<10} {:<5} {:>8} {:>8} {:>6} {:>8} {:>12} {:>12} {:<2} {:>6} {:>9} {:>9} {:>7} {}",
        "test",
        "model",
        "E_Pa",
        "k_N/m",
        "nu",
        "ratio",
        "measured",
        "analytic",
        "",
        "ticks",
        "ns/el",
        "bnd ns/el",
        "×bnd",
        "at rest"
    );
    for o in out {
        let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |x| format!("{x:.p$}"));
        let rest = if o.diverged {
            "diverged".to_string()
        } else if o.settled {
            "yes".to_string()
        } else {
            "no (cap)".to_string()
        };
        say!(
            "{:<10} {:<5} {:>8} {:>8.4} {:>6} {:>8} {:>12.4e} {:>12} {:<2} {:>6} {:>9.1} {:>9.1} {:>7.2} {}",
            o.test,
            o.model,
            o.e_pa,
            o.stiffness_n_m,
            opt(o.nu, 3),
            opt(o.ratio, 4),
            o.measured,
            o.analytic.map_or("-".to_string(), |x| format!("{x:.4e}")),
            o.unit,
            o.ticks,
            o.ns_per_element_step,
            o.bounded_ns_per_element_step,
            o.cost_over_bounded,
            rest
        );
    }
    if let Some(o) = out.iter().find(|o| o.timestep_s > o.critical_step_s) {
        say!(
            "note: the time step {:.3e} s is above the force model's critical step ({:.3e} s for {} {} at {} Pa): `--mode force` diverges at this rate",
            o.timestep_s,
            o.critical_step_s,
            o.test,
            o.model,
            o.e_pa
        );
    }
}

/// The run's progress bar: cases done, the current one and its tick.
fn progress_bar(n: u64) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    let bar = ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("validate: {bar:20} [{pos}/{len}] {msg}")
            .expect("a valid template"),
    );
    bar
}
