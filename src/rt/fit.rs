//! Fitting the loop to the machine, at start-up (outside the RT
//! contract): what one model step of the built tissue costs here against
//! the share of the tick's budget a step gets, and with
//! [`Fit::Resolution`] the finest voxel size, and the thread count, whose
//! step fits that share.
//!
//! On the real clock a short burst of real steps is timed (after a
//! warm-up) on a scratch copy of the state, so the loop's own state is
//! not touched. On the virtual clock the step's work is priced by the cost
//! table ([`super::Costs`]) instead, so the choice, and every run on that
//! clock, is a function of the scene alone.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::input::Controls;
use super::setup::SimScene;
use super::sim::{Sim, SimOptions};
use super::tick_plan::priced;
use super::{RtParams, SimError};
use crate::model::{self, Pool, State, WallClock, Workspace};

/// What the loop does about the machine at start-up (`realtime.fit`,
/// `grm run --fit`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
pub enum Fit {
    /// Nothing: no measurement.
    Off,
    /// Measure a step and say whether it fits its share of the budget
    /// (the default); change nothing.
    #[default]
    Report,
    /// Measure, and when the step does not fit, rebuild the tissue at the
    /// finest voxel size of [`VOXEL_LADDER`] whose step fits, on the
    /// fewest threads (of 1 to the CPUs the process may use) that fit
    /// there; the coarsest when none does.
    Resolution,
}

impl Fit {
    /// How the flag and the report say it.
    pub fn name(&self) -> &'static str {
        match self {
            Fit::Off => "off",
            Fit::Report => "report",
            Fit::Resolution => "resolution",
        }
    }
}

/// The voxel sizes [`Fit::Resolution`] tries, as multiples of the
/// scene's, finest first.
pub const VOXEL_LADDER: [f64; 5] = [1.0, 1.25, 1.5, 2.0, 3.0];

/// A step fits when this many times its cost is within its share: room
/// for what the measurement leaves out — the tool's collision, the
/// elements cutting adds (by the end of the demo's cut a step costs about
/// 1.8× what it did at the start: a quarter more elements, and a made
/// element costs more than a layout one), and a loop whose caches go cold
/// between ticks on a busy machine.
pub const FIT_MARGIN: f64 = 2.0;

/// Steps taken before the timed burst, on the real clock.
const WARM_UP_STEPS: usize = 3;
/// The timed burst: at least this many steps, and more up to
/// [`BURST_MAX_STEPS`] while it is shorter than [`BURST`].
const BURST_MIN_STEPS: usize = 5;
const BURST_MAX_STEPS: usize = 200;
const BURST: Duration = Duration::from_millis(20);

/// One voxel size and thread count measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FitTrial {
    /// Multiple of the scene's voxel size.
    pub voxel_scale: f64,
    pub voxel_size_mm: f64,
    pub threads: usize,
    pub elements: usize,
    /// One model step: the burst's median on the real clock, the cost
    /// table's price on the virtual one, µs.
    pub step_us: f64,
    /// `FIT_MARGIN × substeps × step_us` is within the share.
    pub fits: bool,
}

/// What the fit measured and chose (the report's `fit` key).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// `"report"` or `"resolution"`.
    pub mode: &'static str,
    /// `"timed"` (the real clock) or `"cost table"` (the virtual clock).
    pub measured: &'static str,
    /// The share of the tick's budget the model's steps get: the budget
    /// less the reconstruction share, µs.
    pub share_us: f64,
    /// Steps per tick the share is divided between (`min_substeps`).
    pub substeps: u32,
    /// The loop as built: its voxel size, threads, step and whether it
    /// fits.
    pub chosen: FitTrial,
    /// At the scene's own voxel size and threads.
    pub scene: FitTrial,
    /// Every trial, in the order made.
    pub tried: Vec<FitTrial>,
    /// The one line printed at start-up.
    pub summary: String,
}

/// Millimetres to two decimals, trailing zeros dropped.
fn mm(x_mm: f64) -> String {
    format!("{}", (x_mm * 100.0).round() / 100.0)
}

/// Times (or prices) one step of `sim`'s model on `threads` threads, on
/// a scratch state: µs.
fn step_us(sim: &Sim, threads: usize) -> f64 {
    let model = &sim.tissue.model;
    let mut state = State::new(model);
    let mut ws = Workspace::new(model);
    if threads == sim.threads() {
        ws.set_pool(sim.pipeline.ws.pool.clone());
    } else {
        ws.set_pool(Arc::new(Pool::new(threads)));
    }
    let mut clock = WallClock::default();
    let mut step = || model::step(model, &mut state, &mut ws, None, &mut clock);
    if sim.clock_is_virtual() {
        let r = step();
        return priced(&sim.params.costs, &r.work).total() as f64 / 1e3;
    }
    for _ in 0..WARM_UP_STEPS {
        step();
    }
    // Each timed step starts a period after the one before, as the loop's
    // do: the pool's helpers have parked and the caches have cooled in
    // between, which a burst of steps back to back does not show.
    let period = Duration::from_nanos(sim.params.period_ns());
    let mut times = Vec::with_capacity(BURST_MAX_STEPS);
    let t0 = Instant::now();
    let mut next = t0;
    while times.len() < BURST_MIN_STEPS || (times.len() < BURST_MAX_STEPS && t0.elapsed() < BURST) {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        let t = Instant::now();
        next = t + period;
        step();
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The share of the budget a tick's steps get, µs.
fn share_us(p: &RtParams) -> f64 {
    p.budget_ns() as f64 * (1.0 - p.reconstruction_share) / 1e3
}

fn trial(sim: &Sim, scale: f64, threads: usize) -> FitTrial {
    let p = &sim.params;
    let step = step_us(sim, threads);
    FitTrial {
        voxel_scale: scale,
        voxel_size_mm: sim.tissue.model.voxel_size() * 1e3,
        threads,
        elements: sim.tissue.element_count(),
        step_us: step,
        fits: FIT_MARGIN * p.min_substeps as f64 * step <= share_us(p),
    }
}

/// The thread counts a trial tries: on the real clock 1 to the CPUs the
/// process may use (and the configured count); on the virtual clock the
/// configured count alone (the cost table has no threads).
fn thread_counts(sim: &Sim) -> Vec<usize> {
    let configured = sim.threads();
    if sim.clock_is_virtual() {
        return vec![configured];
    }
    let cpus = crate::model::allowed_cpus().len().max(1);
    let mut v: Vec<usize> = (1..=cpus).collect();
    if !v.contains(&configured) {
        v.push(configured);
    }
    v
}

/// Of the fitting trials, the one on the fewest threads (it leaves the
/// other CPUs to the rest of the machine, and a step spread over fewer
/// CPUs is less exposed to what runs on the others), or `None`.
fn best_fitting(trials: &[FitTrial]) -> Option<FitTrial> {
    trials
        .iter()
        .filter(|t| t.fits)
        .min_by_key(|t| t.threads)
        .copied()
}

impl Sim {
    /// [`Sim::new`] at `scale` times the scene's voxel size: the scene's
    /// grid resampled ([`crate::volume::VoxelGrid::resampled`]) and its
    /// anchors with it ([`crate::layout::Anchor::scaled`]); no fit. A replay
    /// of a fitted run builds its loop so.
    pub fn at_voxel_scale<'a>(
        scene: impl Into<SimScene<'a>>,
        opts: SimOptions,
        scale: f64,
    ) -> Result<(Sim, Controls), SimError> {
        let scene = scene.into();
        if scale == 1.0 {
            return Sim::build(scene, opts);
        }
        let grid = scene.grid.resampled(scale);
        let anchors: Vec<_> = scene.anchors.iter().map(|a| a.scaled(scale)).collect();
        let mut layout = scene.layout.clone();
        layout.anchors = layout.anchors.iter().map(|a| a.scaled(scale)).collect();
        Sim::build(
            SimScene {
                grid: &grid,
                anchors: &anchors,
                layout,
                ..scene
            },
            opts,
        )
    }

    /// What the start-up fit measured and chose (`None` with
    /// [`Fit::Off`]).
    pub fn fit(&self) -> Option<&FitReport> {
        self.fit.as_ref()
    }
}

/// Builds the loop of `scene` and fits it as its `realtime.fit` says.
pub(super) fn fitted(scene: SimScene<'_>, opts: SimOptions) -> Result<(Sim, Controls), SimError> {
    let mode = scene.realtime.fit;
    let (mut sim, mut controls) = Sim::build(scene.clone(), opts.clone())?;
    if mode == Fit::Off {
        return Ok((sim, controls));
    }
    let p = sim.params;
    let share = share_us(&p);
    let measured = if sim.clock_is_virtual() {
        "cost table"
    } else {
        "timed"
    };
    let first = trial(&sim, 1.0, sim.threads());
    let mut tried = vec![first];
    let mut chosen = first;
    if mode == Fit::Resolution && !first.fits {
        // The scene's voxel size on the other thread counts first, then
        // coarser ones; the finest that fits wins, the coarsest if none.
        'ladder: for (n, &scale) in VOXEL_LADDER.iter().enumerate() {
            let candidate = if n == 0 {
                None
            } else {
                match Sim::at_voxel_scale(scene.clone(), opts.clone(), scale) {
                    Ok(built) => Some(built),
                    // A voxel size the model cannot take is skipped.
                    Err(SimError::Model(_)) => continue,
                    Err(e) => return Err(e),
                }
            };
            let at = candidate.as_ref().map_or(&sim, |(s, _)| s);
            let mut here = Vec::new();
            for t in thread_counts(at) {
                if n == 0 && t == first.threads {
                    continue;
                }
                here.push(trial(at, scale, t));
            }
            tried.extend(&here);
            let best = best_fitting(&here);
            let last = n + 1 == VOXEL_LADDER.len();
            if best.is_some() || last {
                let pick = best.unwrap_or_else(|| {
                    *here
                        .iter()
                        .min_by(|a, b| a.step_us.total_cmp(&b.step_us))
                        .unwrap_or(&chosen)
                });
                if let Some(built) = candidate {
                    (sim, controls) = built;
                }
                if pick.threads != sim.threads() {
                    sim.pipeline.ws.set_pool(Arc::new(Pool::new(pick.threads)));
                    sim.params.threads = pick.threads;
                }
                chosen = pick;
                break 'ladder;
            }
        }
    }
    let summary = summary(mode, measured, share, &p, &first, &chosen);
    sim.fit = Some(FitReport {
        mode: mode.name(),
        measured,
        share_us: share,
        substeps: p.min_substeps,
        chosen,
        scene: first,
        tried,
        summary,
    });
    Ok((sim, controls))
}

fn summary(
    mode: Fit,
    measured: &str,
    share: f64,
    p: &RtParams,
    first: &FitTrial,
    chosen: &FitTrial,
) -> String {
    let steps = match p.min_substeps {
        1 => String::new(),
        n => format!("{n} × "),
    };
    let verdict = |t: &FitTrial| if t.fits { "fits" } else { "does not fit" };
    let of = format!(
        "of {share:.0} µs ({measured}; the budget {:.0} µs less the reconstruction share {:.0} %, \
         with a margin of {FIT_MARGIN}×)",
        p.budget_ns() as f64 / 1e3,
        p.reconstruction_share * 100.0
    );
    let threads = |n: usize| {
        if n == 1 {
            "1 thread".into()
        } else {
            format!("{n} threads")
        }
    };
    if mode == Fit::Resolution && chosen != first {
        format!(
            "fit: {} mm voxels, {}: step {steps}{:.0} µs {of}: {}; at the scene's {} mm voxels \
             on {} a step cost {:.0} µs",
            mm(chosen.voxel_size_mm),
            threads(chosen.threads),
            chosen.step_us,
            verdict(chosen),
            mm(first.voxel_size_mm),
            threads(first.threads),
            first.step_us
        )
    } else {
        let hint = if !first.fits && mode == Fit::Report {
            " (realtime.fit: Resolution, or --fit resolution, would coarsen the voxels)"
        } else if !first.fits {
            " even at the coarsest voxel size tried"
        } else {
            ""
        };
        format!(
            "fit: {} mm voxels, {}: step {steps}{:.0} µs {of}: {}{hint}",
            mm(first.voxel_size_mm),
            threads(first.threads),
            first.step_us,
            verdict(first)
        )
    }
}

/// The share of its configured stiffness a bounded step must hold for
/// the loop not to warn at start-up.
pub const HELD_SHARE: f64 = 0.9;

impl Sim {
    /// A start-up warning when the scene's material cannot be held at its
    /// rate within its budget, saying what would hold it (`grm run`
    /// prints it after the fit's line; the report's `material_warning`):
    ///
    /// - `Bounded` mode holding less than [`HELD_SHARE`] of the
    ///   configured stiffness (its cap `α m / (n dt²)` is below the
    ///   element's `k_e`): the implicit mode holds it.
    /// - `Implicit` mode whose step at the configured iterations does not
    ///   fit the steps' share of the budget (the fit's measurement; none
    ///   with `realtime.fit: Off`): the planner will trade iterations
    ///   down to its floor.
    pub fn material_warning(&self) -> Option<String> {
        let model = &self.tissue.model;
        let rate = self.params.rate_hz;
        match model.params().mode {
            model::Mode::Bounded { alpha } => {
                let (share, capped) = model.stiffness_held()?;
                (share < HELD_SHARE).then(|| {
                    format!(
                        "material: at {rate:.0} Hz the bounded step holds {:.3} % of the configured \
                         stiffness ({capped} of {} elements capped at α·m/(n·dt²), α {alpha}): the \
                         tissue is that much softer than its material; `model: (mode: \
                         Implicit(iterations: 10, rho: 0))` holds it (docs/model.md, \"The implicit mode\")",
                        share * 100.0,
                        model.element_count()
                    )
                })
            }
            model::Mode::Implicit { iterations, .. } => {
                let fit = self.fit.as_ref()?;
                let c = &fit.chosen;
                (!c.fits).then(|| {
                    let (floor, _) = super::plan::Planner::iteration_bounds_for(iterations);
                    format!(
                        "material: at {iterations} iterations a step costs {:.0} µs and {} a tick \
                         (with the fit's margin of {FIT_MARGIN}) need more than the {:.0} µs the steps \
                         get: the planner will trade iterations down to {floor}, and the solve will \
                         stop short of the configured stiffness; fewer iterations, a lower rate or \
                         `realtime.fit: Resolution` would hold it",
                        c.step_us, fit.substeps, fit.share_us
                    )
                })
            }
            model::Mode::Force => None,
        }
    }
}
