//! One model step: the paper's five phases, each timed on a clock the
//! caller gives (wall time, or a virtual clock that charges fixed costs).

use std::time::Instant;

use super::implicit::{self, Residual};
use super::tool::{Feedback, Tool};
use super::{Mode, Model, Pool, State, Workspace};
use super::{kernels, pooled};

/// A source of time for phase accounting, in nanoseconds.
pub trait PhaseClock {
    /// Time now, ns, monotonic.
    fn now_ns(&mut self) -> u64;
}

/// Wall time from a monotonic clock (`Instant`, a vDSO read on Linux).
#[derive(Debug, Clone, Copy)]
pub struct WallClock(Instant);

impl Default for WallClock {
    fn default() -> Self {
        Self(Instant::now())
    }
}

impl PhaseClock for WallClock {
    fn now_ns(&mut self) -> u64 {
        self.0.elapsed().as_nanos() as u64
    }
}

/// Per-phase figures of one step, in the paper's order: (a) elastic,
/// (b) reconstruction, (c) summation, (d) update, (e) collision.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Phases {
    pub elastic: u64,
    pub reconstruction: u64,
    pub summation: u64,
    pub update: u64,
    pub collision: u64,
}

impl Phases {
    /// Sum of the five.
    pub fn total(&self) -> u64 {
        self.elastic + self.reconstruction + self.summation + self.update + self.collision
    }
    /// Adds `other` field by field.
    pub fn add(&mut self, other: &Phases) {
        self.elastic += other.elastic;
        self.reconstruction += other.reconstruction;
        self.summation += other.summation;
        self.update += other.update;
        self.collision += other.collision;
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// Duration of each phase on the given clock, ns.
    pub ns: Phases,
    /// Work of each phase: element lanes, (reconstruction operations),
    /// element-vertex terms summed, vertices updated, vertices tested
    /// against the tool. A virtual clock charges these.
    pub work: Phases,
    /// The tool's feedback (zero without a tool).
    pub feedback: Feedback,
    /// How far [`Mode::Implicit`]'s solve got (zero in the other modes);
    /// the tick record carries the last substep's (`residual`,
    /// `iterations`).
    pub residual: Residual,
}

/// Advances `state` by one time step of `model.params().timestep`, on
/// the threads of the workspace's pool ([`Workspace::set_pool`]; one by
/// default). Allocates nothing (see the module's contract). The result
/// and the report's work are the same on any number of threads.
///
/// # Panics
///
/// If `state` or `ws` was not made for `model` (by `State::new` and
/// `Workspace::new`) or has been resized since.
pub fn step(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    tool: Option<&Tool>,
    clock: &mut impl PhaseClock,
) -> StepReport {
    let mut fb = [Feedback::default()];
    step_tools(model, state, ws, &[tool.copied()], &mut fb, clock)
}

/// [`step`] with several tools (ids `0..tools.len()`, at most
/// [`super::TOOL_CAPACITY`]): phase (e) pushes the tissue out of each
/// tool present, in id order, and writes each one's reaction into
/// `feedback` at its id (zero for an absent one); the report's
/// `feedback` is the first present tool's, its collision work all of
/// theirs. With one tool it is [`step`], bit for bit. In
/// [`Mode::Implicit`] the first present tool is the constraint inside the
/// iterations; the others push after them. Allocates nothing.
///
/// # Panics
///
/// As [`step`]; and when `feedback` is shorter than `tools`.
pub fn step_tools(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    tools: &[Option<Tool>],
    feedback: &mut [Feedback],
    clock: &mut impl PhaseClock,
) -> StepReport {
    assert!(feedback.len() >= tools.len(), "a feedback for every tool");
    kernels::check_state(model, state);
    kernels::check_workspace(model, ws);
    let mut r = StepReport::default();
    if let Mode::Implicit { iterations, rho } = model.params.mode {
        let first = tools.iter().flatten().next();
        let t4 = implicit::solve(model, state, ws, (iterations, rho), first, clock, &mut r);
        // The tool's reaction is what the iterations left unbalanced at
        // the vertices it held, plus the last push out, as in phase (e).
        let held = r.feedback;
        collide(model, state, ws, tools, feedback, clock, t4, &mut r);
        for c in 0..3 {
            r.feedback.force[c] += held.force[c];
            r.feedback.torque[c] += held.torque[c];
        }
        if let Some(i) = tools.iter().position(Option::is_some) {
            feedback[i] = r.feedback;
        }
        return r;
    }
    let pool = ws.pool.clone();
    if pool.threads() > 1 {
        pooled_phases(&pool, model, state, ws, clock, &mut r);
    } else {
        tiled_phases(model, state, ws, clock, &mut r);
    }
    if !model.deferred.is_empty() {
        let t1 = clock.now_ns();
        r.work.summation += if pool.threads() > 1 {
            pooled::summation_deferred(&pool, model, ws)
        } else {
            kernels::summation_deferred(model, ws) as u64
        };
        r.ns.summation += clock.now_ns() - t1;
    }
    let t3 = clock.now_ns();
    r.work.update = if pool.threads() > 1 {
        pooled::update(&pool, model, state, ws)
    } else {
        kernels::update_checked(model, state, ws) as u64
    };
    let t4 = clock.now_ns();
    r.ns.update = t4 - t3;
    collide(model, state, ws, tools, feedback, clock, t4, &mut r);
    r
}

/// Phases (a) and (c) on one thread, tile by tile, so that a tile's
/// vertices are summed while its elements' forces are in cache; then the
/// batches made by topology change. Each is timed on its own.
fn tiled_phases(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    clock: &mut impl PhaseClock,
    r: &mut StepReport,
) {
    for tile in &model.tiles {
        let t0 = clock.now_ns();
        let (b0, b1) = tile.batches;
        r.work.elastic +=
            kernels::elastic_batches(model, state, ws, b0 as usize..b1 as usize) as u64;
        let t1 = clock.now_ns();
        let (v0, v1) = tile.vertices;
        r.work.summation += kernels::summation_vertices(model, ws, v0 as usize..v1 as usize) as u64;
        let t2 = clock.now_ns();
        r.ns.elastic += t1 - t0;
        r.ns.summation += t2 - t1;
    }
    if model.batches.len() > model.static_batches {
        let t0 = clock.now_ns();
        r.work.elastic +=
            kernels::elastic_batches(model, state, ws, model.static_batches..model.batches.len())
                as u64;
        let t1 = clock.now_ns();
        r.ns.elastic += t1 - t0;
    }
}

/// Phases (a) and (c) across the pool: every layout batch, then (after
/// the barrier) every layout vertex, then the batches made by topology
/// change. Each is timed on its own.
fn pooled_phases(
    pool: &Pool,
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    clock: &mut impl PhaseClock,
    r: &mut StepReport,
) {
    pooled::check_pieces(model);
    let t0 = clock.now_ns();
    let (lanes, terms) = pooled::elastic_summed(pool, model, state, ws);
    r.work.elastic += lanes;
    r.work.summation += terms;
    // Fused, the layout's summation is timed with its elements: (c)
    // keeps no time of its own here.
    let made = model.static_batches..model.batches.len();
    r.work.elastic += pooled::elastic(pool, model, state, ws, made);
    let t1 = clock.now_ns();
    r.ns.elastic += t1 - t0;
}

/// Phase (e), timed into `r` from `t4`, the clock's last reading: each
/// tool present in id order, its reaction into `feedback` at its id; the
/// report's the first present tool's.
#[allow(clippy::too_many_arguments)]
fn collide(
    model: &Model,
    state: &mut State,
    ws: &mut Workspace,
    tools: &[Option<Tool>],
    feedback: &mut [Feedback],
    clock: &mut impl PhaseClock,
    t4: u64,
    r: &mut StepReport,
) {
    let mut first = true;
    for (i, tool) in tools.iter().enumerate() {
        let Some(tool) = tool else {
            feedback[i] = Feedback::default();
            continue;
        };
        let pool = ws.pool.clone();
        let (fb, tested) = if pool.threads() > 1 {
            pooled::collision(&pool, model, state, ws, tool)
        } else {
            kernels::collision_checked(model, state, tool)
        };
        feedback[i] = fb;
        if first {
            r.feedback = fb;
            first = false;
        }
        r.work.collision += tested as u64;
    }
    r.ns.collision = clock.now_ns() - t4;
}
