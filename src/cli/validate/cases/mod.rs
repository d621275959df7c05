//! The validation cases: each builds its scene in code, steps it to rest
//! through `rt::Sim` on the virtual clock ([`super::settle`]) and
//! compares what it measured with the analytic answer
//! ([`super::analytic`]).

use grm::cut::CutParams;
use grm::layout::{Anchor, BuildOptions, deepest_level};
use grm::model::{Damping, Material, Mode, Params, ToolShape};
use grm::rt::{ClockKind, Controls, RtParams, Sim, SimOptions, SimScene};
use grm::volume::VoxelGrid;
use nalgebra::Isometry3;
use serde_json::json;

use super::analytic as a;
use super::settle::{self, Rest, Schedule};
use measure::{hertz, poisson, sag, sim_timestep};

mod measure;

/// Voxel edge of every case, m.
pub const VOXEL_M: f64 = 1e-3;
/// Gravity of the column and the cantilever, m/s² (default of
/// `--gravity`). Both answers are linear in ρ g; at 9.81 m/s² the soft
/// bodies leave the linear regime: the cantilever's tip would fall
/// further than its length, and the `Bounded` model (effective E near
/// 250 Pa whatever the configured E) buckles — a 4 × 4 × 16 voxel column
/// sags to 5.0 mm, then folds to 36 mm after 1.3 s. At 0.1 m/s² the
/// strains stay under 1 % and the 8 × 8 × 32 column is well below its
/// buckling length (Greenhill's `(7.84 E I / (ρ g A))^⅓`) in every mode.
pub const GRAVITY: f64 = 0.1;
/// Axial strain of the compressed block.
pub const POISSON_STRAIN: f64 = 0.01;
/// Radius of the plate pressing the block: a ball so large that over
/// the block's top its surface is flat to under 2 % of the compression.
pub const PLATE_RADIUS_M: f64 = 4.0;
/// Seconds over which a tool reaches its depth.
pub const RAMP_S: f64 = 0.2;
/// Damping as a multiple of the case's lowest mode (rad/s) for the E a
/// voxel holds at the step ([`Setup::held`]): a little over critical, so
/// the case comes to rest soon. Velocity damping moves no static answer.
pub const DAMPING_PER_OMEGA: f64 = 1.4;

/// The four cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Test {
    Column,
    Hertz,
    Cantilever,
    Poisson,
}

impl Test {
    pub fn name(&self) -> &'static str {
        match self {
            Test::Column => "column",
            Test::Hertz => "hertz",
            Test::Cantilever => "cantilever",
            Test::Poisson => "poisson",
        }
    }
}

/// What every case shares.
#[derive(Debug, Clone, Copy)]
pub struct Setup {
    pub mode: Mode,
    pub rate_hz: f64,
    pub density: f64,
    /// Gravity of the column and the cantilever, m/s².
    pub gravity: f64,
    /// Coarser grids and a shorter tick cap, the same code path.
    pub quick: bool,
    /// The case's material Poisson ratio (`Material::poisson`; only the
    /// implicit mode uses it, for its volume term): `--nu`, or the case's
    /// default (`super::case_nu`).
    pub poisson: f64,
    /// The Hertz ball's radius, voxels (default 8; not with `quick`).
    pub hertz_radius_voxels: u32,
}

impl Setup {
    /// Ticks in `s` simulated seconds.
    fn ticks(&self, s: f64) -> u64 {
        (s * self.rate_hz).round().max(1.0) as u64
    }
    /// The E (Pa) a single voxel of configured `e` holds at this step:
    /// `e` in `Force` and `Implicit` mode, the one of its capped stiffness
    /// `α m / (8 dt²)` in `Bounded`. Only the damping is set from it.
    fn held(&self, e: f64) -> f64 {
        match self.mode {
            Mode::Force | Mode::Implicit { .. } => e,
            Mode::Bounded { alpha } => {
                let dt = 1.0 / self.rate_hz;
                let cap = alpha * self.density * VOXEL_M.powi(3) / (8.0 * dt * dt);
                e.min(6.0 * cap / VOXEL_M)
            }
        }
    }
    /// Most simulated seconds a case is stepped.
    fn cap_s(&self) -> f64 {
        if self.quick { 3.0 } else { 30.0 }
    }
}

/// One case's result, SI units.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Outcome {
    pub test: &'static str,
    pub model: &'static str,
    pub mode: String,
    pub rate_hz: f64,
    #[serde(rename = "E_pa")]
    pub e_pa: f64,
    /// Today's `stiffness` for `E_pa` by the energy rule, N/m.
    pub stiffness_n_m: f64,
    pub density_kg_m3: f64,
    /// The Poisson ratio: measured (poisson), the one the formula used
    /// (hertz), or none (the others do not depend on it).
    pub nu: Option<f64>,
    pub nu_source: &'static str,
    /// Effective over configured E (poisson: measured over configured ν,
    /// none while the material has no ν).
    pub ratio: Option<f64>,
    pub quantity: &'static str,
    pub unit: &'static str,
    pub measured: f64,
    pub analytic: Option<f64>,
    pub ticks: u64,
    pub settled: bool,
    pub diverged: bool,
    pub max_speed_m_s: f64,
    pub timestep_s: f64,
    pub critical_step_s: f64,
    pub elements: usize,
    /// Elements the implicit mode's isotropic-affine term applies to
    /// (`Model::anisotropic_elements`; 0 in the voxel model).
    pub anisotropic_elements: usize,
    pub vertices: usize,
    /// Wall time of the case's step (its mode, iterations and ρ), ns per
    /// element-step, one thread, measured at the end of the case from its
    /// state at rest ([`super::cost`]).
    pub ns_per_element_step: f64,
    /// The same for the default `Bounded` step on the same model and
    /// state, in the same run.
    pub bounded_ns_per_element_step: f64,
    /// `ns_per_element_step / bounded_ns_per_element_step`.
    pub cost_over_bounded: f64,
    /// Steps timed of each (`[case's, bounded]`).
    pub cost_steps: [u32; 2],
    pub geometry: serde_json::Value,
}

/// A case's scene, in voxels.
struct Scene {
    dims: [u32; 3],
    anchor: Anchor,
    gravity: f64,
    damping: f64,
    tool: ToolShape,
}

/// Builds the loop of `sc` for `e` Pa (the voxel model when `voxel`).
fn build(setup: &Setup, sc: &Scene, e: f64, voxel: bool) -> anyhow::Result<(Sim, Controls)> {
    let grid = VoxelGrid::full(sc.dims, VOXEL_M);
    let materials = [Material {
        youngs_modulus: e,
        poisson: setup.poisson,
        density: setup.density,
        damping: Damping::from_rate(sc.damping),
        failure_stress: f64::MAX,
    }];
    let anchors = [sc.anchor];
    let mut layout = BuildOptions::plain(deepest_level(sc.dims));
    layout.densities = vec![setup.density];
    layout.anchors = anchors.to_vec();
    let scene = SimScene {
        name: "validate",
        grid: &grid,
        layout,
        materials: &materials,
        anchors: &anchors,
        params: Params {
            mode: setup.mode,
            gravity: [0.0, 0.0, -sc.gravity],
            ..Params::default()
        },
        tool: sc.tool,
        tool_mode: grm::cut::ToolMode::Push,
        more_tools: Vec::new(),
        cut: CutParams {
            tearing: false,
            ..CutParams::default()
        },
        realtime: RtParams {
            rate_hz: setup.rate_hz,
            // The cases check the model, not the machine.
            fit: grm::rt::Fit::Off,
            ..RtParams::default()
        },
    };
    let opts = SimOptions {
        voxel_model: voxel,
        clock: ClockKind::Virtual,
        fixed_iterations: true,
        ..SimOptions::default()
    };
    Ok(Sim::new(scene, opts)?)
}

/// The loop's model: every read of it goes through here and [`state`],
/// so that where `Sim` keeps them is said once.
pub(super) fn model(sim: &Sim) -> &grm::model::Model {
    &sim.tissue.model
}

/// The loop's tissue state.
pub(super) fn state(sim: &Sim) -> &grm::model::State {
    &sim.tissue.state
}

/// Model vertices whose rest lattice point satisfies `keep`.
fn vertices(sim: &Sim, keep: impl Fn([i64; 3]) -> bool) -> Vec<usize> {
    (0..model(sim).vertex_count())
        .filter(|&i| {
            keep(
                model(sim)
                    .rest_position(i)
                    .map(|x| (x as f64 / VOXEL_M).round() as i64),
            )
        })
        .collect()
}

/// The mean displacement of `set` along axis `c`, m.
fn mean_u(sim: &Sim, set: &[usize], c: usize) -> f64 {
    set.iter().map(|&i| state(sim).u[c][i] as f64).sum::<f64>() / set.len().max(1) as f64
}

/// A half-space anchor holding every lattice point with coordinate
/// `axis` at most 0.
fn base(axis: usize) -> Anchor {
    let mut normal = [0.0; 3];
    normal[axis] = 1.0;
    Anchor::HalfSpace {
        point: [0.0; 3],
        normal,
    }
}

fn no_tool() -> ToolShape {
    ToolShape::Sphere { radius: 1e-3 }
}

/// What a case measured, to be made an [`Outcome`].
struct Measured {
    rest: Rest,
    sim: Sim,
    geometry: serde_json::Value,
    /// The tool where the case left it (none for a body under gravity
    /// alone): what the cost of its step is measured with.
    tool: Option<grm::model::Tool>,
}

/// Runs `test` for `e` Pa on the GRM or the voxel model. `hertz_nu` is
/// the ν the Hertz formula takes (the model's measured one).
pub fn run(
    setup: &Setup,
    test: Test,
    e: f64,
    voxel: bool,
    hertz_nu: Option<f64>,
    progress: &dyn Fn(u64),
) -> anyhow::Result<Outcome> {
    let rho = setup.density;
    let h = VOXEL_M;
    let (m, quantity, unit, analytic, nu, nu_source) = match test {
        Test::Column => {
            let (side, len) = if setup.quick { (4, 16) } else { (8, 32) };
            let l = len as f64 * h;
            let sc = Scene {
                dims: [side, side, len],
                anchor: base(2),
                gravity: setup.gravity,
                damping: DAMPING_PER_OMEGA * a::column_omega(setup.held(e), rho, l),
                tool: no_tool(),
            };
            let m = sag(setup, &sc, e, voxel, 2, len as i64, progress)?;
            let geometry = json!({"L_m": l, "side_m": side as f64 * h, "g_m_s2": setup.gravity});
            let analytic = a::column_sag(rho, setup.gravity, l, e);
            (
                Measured { geometry, ..m },
                "top sag",
                "m",
                Some(analytic),
                None,
                "none",
            )
        }
        Test::Cantilever => {
            let (len, t) = if setup.quick { (16, 4) } else { (32, 4) };
            let (l, tm) = (len as f64 * h, t as f64 * h);
            let sc = Scene {
                dims: [len, t, t],
                anchor: base(0),
                gravity: setup.gravity,
                damping: DAMPING_PER_OMEGA * a::cantilever_omega(setup.held(e), rho, l, tm),
                tool: no_tool(),
            };
            let m = sag(setup, &sc, e, voxel, 0, len as i64, progress)?;
            let geometry = json!({"L_m": l, "t_m": tm, "b_m": tm, "g_m_s2": setup.gravity});
            let analytic = a::cantilever_tip(rho, setup.gravity, l, tm, e);
            (
                Measured { geometry, ..m },
                "tip deflection",
                "m",
                Some(analytic),
                None,
                "none",
            )
        }
        Test::Poisson => {
            let m = poisson(setup, e, voxel, progress)?;
            let nu = m.rest.value;
            let configured = (setup.poisson > 0.0).then_some(setup.poisson);
            (
                m,
                "lateral over axial strain",
                "1",
                configured,
                Some(nu),
                "measured",
            )
        }
        Test::Hertz => {
            let (nu, source) = match hertz_nu {
                Some(nu) => (
                    nu,
                    "measured (poisson, same model and E), clamped to [0, 0.49]",
                ),
                None => (
                    setup.poisson,
                    "configured (the block's material; the poisson case not run at it), \
                     clamped to [0, 0.49]",
                ),
            };
            let nu = nu.clamp(0.0, 0.49);
            let (m, r, d) = hertz(setup, e, voxel, progress)?;
            let analytic = a::hertz_force(e, nu, r, d);
            (m, "tool force", "N", Some(analytic), Some(nu), source)
        }
    };
    let measured = m.rest.value;
    let cost = super::cost::measure(model(&m.sim), state(&m.sim), m.tool.as_ref());
    let ratio = match (test, analytic) {
        (Test::Hertz | Test::Poisson, Some(f)) => Some(measured / f),
        (_, Some(x)) => Some(x / measured),
        (_, None) => None,
    };
    Ok(Outcome {
        test: test.name(),
        model: if voxel { "voxel" } else { "grm" },
        mode: mode_name(setup.mode),
        rate_hz: setup.rate_hz,
        e_pa: e,
        stiffness_n_m: a::stiffness_for(e, h),
        density_kg_m3: rho,
        nu,
        nu_source,
        ratio,
        quantity,
        unit,
        measured,
        analytic,
        ticks: m.rest.ticks,
        settled: m.rest.settled,
        diverged: m.rest.diverged,
        max_speed_m_s: m.rest.max_speed,
        timestep_s: sim_timestep(&m.sim),
        critical_step_s: model(&m.sim).critical_timestep(),
        elements: model(&m.sim).element_count(),
        anisotropic_elements: model(&m.sim).anisotropic_elements(),
        vertices: model(&m.sim).vertex_count(),
        ns_per_element_step: cost.ns_per_element_step,
        bounded_ns_per_element_step: cost.bounded_ns_per_element_step,
        cost_over_bounded: cost.over_bounded(),
        cost_steps: [cost.steps, cost.bounded_steps],
        geometry: m.geometry,
    })
}

pub fn mode_name(mode: Mode) -> String {
    match mode {
        Mode::Force => "force".into(),
        Mode::Bounded { alpha } => format!("bounded({alpha})"),
        Mode::Implicit { iterations, rho } => format!("implicit({iterations}, rho {rho})"),
    }
}
