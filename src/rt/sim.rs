//! The loop's state and one tick of it (see the module's contract in
//! [`crate::rt`]).

use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use crossbeam_channel::Sender;

use super::clock::RunClock;
use super::input::{Command, Controls, Inputs, Pose, channels};
use super::plan::Planner;
use super::record::{Event, TickInput};
use super::setup::{Script, SimScene};
use super::stats::{Histogram, Ring, TickRecord};
use super::tick_plan::TickPlan;
use super::totals::{Progress, Totals};
use super::{ClockKind, RtParams};
use crate::cut::{Budget, CutReport, Cutter, Pipeline, ToolMode};
use crate::layout;
use crate::model::{
    Feedback, LANES, Model, PhaseClock, Phases, Pool, StepReport, TOOL_CAPACITY, Tool, ToolShape,
};
use crate::tissue::Tissue;

/// Ticks of stats the ring keeps by default (a minute at 1 kHz).
pub const RING_TICKS: usize = 65_536;

/// How a loop is made.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Step the full voxel model instead of the GRM.
    pub voxel_model: bool,
    pub clock: ClockKind,
    /// A scripted tool. On the virtual clock the loop itself sends its
    /// poses into the pose channel at each tick's start (so the run is
    /// deterministic); on the real clock a feeder thread does (see
    /// [`crate::rt::run`]).
    pub trajectory: Option<Arc<dyn Script>>,
    /// Stats records the ring keeps (default [`RING_TICKS`]).
    pub ring_ticks: Option<usize>,
    /// Run [`Mode::Implicit`](crate::model::Mode::Implicit)'s iterations
    /// as configured, never traded for time (default: `false`; `grm
    /// validate` sets it, so that `--iterations` is what runs).
    pub fixed_iterations: bool,
}

/// What a replayed tick does exactly as recorded: the faces released
/// and reconstruction operations done, and the implicit mode's
/// iterations a step (`None`: plan them, as the virtual clock did).
#[derive(Debug, Clone, Copy)]
struct Exact {
    faces: u32,
    ops: u32,
    iterations: Option<u32>,
}

/// The real-time loop's whole state: the tissue, the tick's workspaces,
/// the inputs, the planner and the stats, all reserved when made.
pub struct Sim {
    pub tissue: Tissue,
    pub(super) pipeline: Pipeline,
    pub(crate) params: RtParams,
    /// The scene's reconstruction budget: the most the planner may give.
    pub(super) cut_cap: Budget,
    /// The scene's tools by id (tool 0 first), each with its own pose,
    /// parking, jump filter, coupling and mode; as many as the scene
    /// has, made at start-up.
    pub(crate) tools: Vec<ToolState>,
    /// Per tool id, this tick's newest pose (the intake's scratch).
    pub(super) latest: [Option<Pose>; TOOL_CAPACITY],
    /// Per tool id, the tissue's reaction this tick and what its device
    /// gets.
    pub(super) feedback: [Feedback; TOOL_CAPACITY],
    pub(super) device: [Feedback; TOOL_CAPACITY],
    pub(super) paused: bool,
    pub(super) stopped: bool,
    pub(crate) planner: Planner,
    pub(crate) clock: RunClock,
    pub(super) tick: u64,
    pub(super) next_start: u64,
    /// Substeps the model's time step is set for.
    pub(super) substeps: u32,
    pub(super) inputs: Inputs,
    pub(super) controls: Controls,
    pub(super) script: Option<Arc<dyn Script>>,
    pub(crate) ring: Ring,
    pub(crate) hist: Histogram,
    pub(crate) totals: Totals,
    pub(super) recorder: Option<Sender<Event>>,
    pub progress: Arc<Progress>,
    pub(crate) elements_start: usize,
    pub(crate) vertices_start: usize,
    pub(crate) voxel_model: bool,
    pub(crate) scene_name: String,
    /// What the run's outlet did, when it had one that counts.
    pub outlet_counts: Option<super::OutletCounts>,
    /// What the start-up fit measured and chose.
    pub(super) fit: Option<super::fit::FitReport>,
}

impl Sim {
    /// Builds the layout and the model of `scene` (a `&config::Scene`
    /// will do), the cutter and every buffer the loop uses, and fits the
    /// loop to the machine as the scene's `realtime.fit` says (measures a
    /// step; with [`Fit::Resolution`](super::Fit::Resolution) may rebuild
    /// at a coarser voxel size: `src/rt/fit.rs`, [`Sim::fit`]); returns
    /// the loop and the senders of its input channels.
    pub fn new<'a>(
        scene: impl Into<SimScene<'a>>,
        opts: SimOptions,
    ) -> Result<(Sim, Controls), super::SimError> {
        super::fit::fitted(scene.into(), opts)
    }

    /// [`Sim::new`] without the fit.
    pub(super) fn build(
        scene: SimScene<'_>,
        opts: SimOptions,
    ) -> Result<(Sim, Controls), super::SimError> {
        let bo = &scene.layout;
        let l = if opts.voxel_model {
            layout::build_voxel_model(scene.grid, bo)
        } else {
            layout::build(scene.grid, bo)
        };
        let params = scene.realtime;
        let mut mp = scene.params;
        mp.timestep = params.timestep(params.min_substeps);
        let model = Model::new(&l, scene.materials, mp)?;
        let tissue = Tissue::new(l, model, scene.materials, scene.anchors);
        let mut pipeline = Pipeline::new(&tissue, scene.cut);
        // The step's helper threads, started before the loop.
        pipeline.ws.set_pool(Arc::new(Pool::new(params.threads)));
        let (controls, inputs) = channels();
        let traj = opts.trajectory;
        let shape = match &traj {
            Some(t) => t.tool_shape(scene.tool)?,
            None => scene.tool,
        };
        let mode = traj.as_ref().map_or(scene.tool_mode, |t| t.mode());
        assert!(
            scene.more_tools.len() < TOOL_CAPACITY,
            "at most {TOOL_CAPACITY} tools (config checks it)"
        );
        let mut tools = Vec::with_capacity(1 + scene.more_tools.len());
        tools.push(ToolState::new(shape, mode, params.coupling));
        for t in &scene.more_tools {
            tools.push(ToolState::new(t.shape, t.mode, t.coupling));
        }
        let clock = RunClock::new(opts.clock);
        let script = if clock.is_virtual() { traj } else { None };
        let mut planner = Planner::new(
            params.costs.reconstruction_ns,
            params.costs.release_ns,
            params.costs.publish_ns,
        );
        if let crate::model::Mode::Implicit { iterations, .. } = mp.mode
            && !opts.fixed_iterations
        {
            planner.iteration_bounds = Some(Planner::iteration_bounds_for(iterations));
        }
        let elements_start = tissue.element_count();
        let vertices_start = tissue.vertex_count();
        let sim = Sim {
            tissue,
            pipeline,
            cut_cap: scene.cut.budget,
            tools,
            latest: [None; TOOL_CAPACITY],
            feedback: [Feedback::default(); TOOL_CAPACITY],
            device: [Feedback::default(); TOOL_CAPACITY],
            paused: false,
            stopped: false,
            planner,
            clock,
            tick: 0,
            next_start: 0,
            substeps: 0,
            inputs,
            controls: controls.clone(),
            script,
            ring: Ring::new(opts.ring_ticks.unwrap_or(RING_TICKS)),
            hist: Histogram::new(),
            totals: Totals {
                substeps_min: u32::MAX,
                ..Totals::default()
            },
            recorder: None,
            progress: Arc::new(Progress::default()),
            elements_start,
            vertices_start,
            voxel_model: opts.voxel_model,
            scene_name: scene.name.to_string(),
            outlet_counts: None,
            fit: None,
            params,
        };
        Ok((sim, controls))
    }

    /// Sends every input consumed, and every tick's decisions, to a
    /// recorder ([`crate::rt::record::Recorder`]).
    pub fn record_to(&mut self, events: Sender<Event>) {
        self.recorder = Some(events);
    }

    /// Starts the clock again at zero (before the first tick), so that
    /// time spent setting up does not count against it.
    pub fn restart_clock(&mut self) {
        let kind = if self.clock.is_virtual() {
            ClockKind::Virtual
        } else {
            ClockKind::Real
        };
        self.clock = RunClock::new(kind);
    }

    /// Tool 0's shape.
    pub fn shape(&self) -> ToolShape {
        self.tools[0].shape
    }

    /// Changes tool 0's shape (a replay takes the recorded one).
    pub fn set_shape(&mut self, shape: ToolShape) {
        self.tools[0].shape = shape;
    }

    /// How many tools the scene has (ids `0..tool_count()`).
    pub fn tool_count(&self) -> usize {
        self.tools.len()
    }

    /// Tool `id`'s shape (`None`: no such tool).
    pub fn tool_shape(&self, id: usize) -> Option<ToolShape> {
        self.tools.get(id).map(|t| t.shape)
    }

    /// Changes tool `id`'s shape (a replay takes the recorded one); false
    /// when the scene has no such tool.
    pub fn set_tool_shape(&mut self, id: usize, shape: ToolShape) -> bool {
        match self.tools.get_mut(id) {
            Some(t) => {
                t.shape = shape;
                true
            }
            None => false,
        }
    }

    /// What tool `id` does now (`None`: it is off, or no such tool).
    pub fn tool_mode(&self, id: usize) -> Option<ToolMode> {
        self.tools.get(id).and_then(|t| t.mode)
    }

    /// Tool `id`'s grasp (what it holds while in `Grasp` mode).
    pub fn grasp(&self, id: usize) -> Option<&crate::model::Grasp> {
        self.pipeline
            .grasps
            .get(id)
            .filter(|_| id < self.tools.len())
    }

    /// Tool 0's coupling to its device, when the scene has one.
    pub fn coupling(&self) -> Option<&super::Coupling> {
        self.tools[0].coupling.as_ref()
    }

    /// Tool `id`'s coupling to its device, when it has one.
    pub fn tool_coupling(&self, id: usize) -> Option<&super::Coupling> {
        self.tools.get(id).and_then(|t| t.coupling.as_ref())
    }

    /// True on the virtual clock.
    pub fn clock_is_virtual(&self) -> bool {
        self.clock.is_virtual()
    }

    /// The loop's tunables.
    pub fn params(&self) -> &RtParams {
        &self.params
    }

    /// Threads each model step runs on, the loop's included.
    pub fn threads(&self) -> usize {
        self.pipeline.ws.pool().threads()
    }

    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// True once a stop command was consumed.
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// When the next tick is scheduled, ns from the start.
    pub fn next_start_ns(&self) -> u64 {
        self.next_start
    }

    /// The stats ring.
    pub fn stats(&self) -> &Ring {
        &self.ring
    }

    /// Every tick's time so far (ns), in the HDR histogram.
    pub fn tick_histogram(&self) -> &super::stats::Histogram {
        &self.hist
    }

    /// The hash of the tissue's state (see [`crate::model::State::hash`]).
    pub fn state_hash(&self) -> u64 {
        self.tissue.state_hash()
    }

    /// The cutter's workspace (its queues and totals).
    pub fn cutter(&self) -> &Cutter {
        &self.pipeline.cutter
    }

    pub(super) fn send(&mut self, e: Event) {
        if let Some(tx) = &self.recorder
            && tx.try_send(e).is_err()
        {
            self.totals.record_dropped += 1;
        }
    }

    /// One tick, live: waits for its start, takes the inputs, plans,
    /// steps, separates and reconstructs, publishes its record. Returns
    /// `None` (and does nothing else) once a stop command has arrived.
    /// Allocates nothing.
    pub fn tick(&mut self) -> Option<TickRecord> {
        self.tick_with(&mut ())
    }

    /// [`Sim::tick`], with `outlet` polled before the inputs are taken and
    /// given the tick's results when it publishes.
    pub fn tick_with(&mut self, outlet: &mut (impl super::Outlet + ?Sized)) -> Option<TickRecord> {
        let start = self.next_start;
        self.clock.wait_until(start, self.params.spin_ns);
        let woke = self.clock.now_ns();
        outlet.poll(&self.controls);
        if let Some(traj) = &self.script {
            let pose = traj.pose_at(start as f64 * 1e-9 * self.params.time_scale);
            self.controls.pose(Pose::at(self.tick, &pose));
        }
        if !self.take_inputs(start) {
            return None;
        }
        self.clock.charge(self.params.costs.tick_ns as u64);
        let budget = self.params.budget_ns() as f64;
        let steps = if self.paused {
            0
        } else {
            let left = budget - (self.clock.now_ns() - start) as f64;
            let blade = self
                .tools
                .iter()
                .any(|t| t.mode == Some(ToolMode::Blade) && t.pose.is_some());
            let posed = self.tools.iter().any(|t| t.pose.is_some());
            let pending = (self.pipeline.cutter.queue_len() > 0 && posed) || blade;
            self.planner.substeps(
                left,
                budget,
                self.params.reconstruction_share,
                pending,
                self.substeps,
                (self.params.min_substeps, self.params.max_substeps),
            )
        };
        Some(self.execute(start, woke, steps, None, outlet))
    }

    /// Applies commands outside a tick, as a tick would take them (replay:
    /// those the stopping tick consumed).
    pub fn apply_commands(&mut self, commands: &[Command]) {
        for &c in commands {
            self.apply(c);
        }
    }

    /// Replays one recorded tick: its commands first, then its pose,
    /// mode, substeps and exactly its reconstruction operations.
    pub fn replay_tick(&mut self, commands: &[Command], t: &TickInput) -> TickRecord {
        let start = self.next_start;
        self.clock.wait_until(start, 0);
        let woke = self.clock.now_ns();
        for &c in commands {
            self.apply(c);
        }
        self.paused = t.paused;
        let n = self.tools.len();
        for (i, tool) in self.tools.iter_mut().enumerate() {
            let recorded = match i {
                0 => t.tool,
                i if i < n => t.more_tools[i - 1],
                _ => None,
            };
            match recorded {
                Some((m, p, q)) => {
                    tool.mode = Some(m);
                    tool.pose = Some((p, q));
                    tool.parked = false;
                    // The recorded tool is already where the coupling put it.
                    if let Some(c) = &mut tool.coupling {
                        c.forget();
                    }
                }
                None => tool.mode = None,
            }
        }
        self.clock.charge(self.params.costs.tick_ns as u64);
        let exact = Exact {
            faces: t.faces,
            ops: t.ops,
            iterations: t.iterations,
        };
        self.execute(start, woke, t.substeps, Some(exact), &mut ())
    }

    /// The tick after its inputs: `steps` model steps, then separation
    /// and reconstruction within what is left of the budget — or, when
    /// replaying, exactly the faces, operations and iterations recorded.
    fn execute(
        &mut self,
        start: u64,
        woke: u64,
        steps: u32,
        exact: Option<Exact>,
        outlet: &mut (impl super::Outlet + ?Sized),
    ) -> TickRecord {
        let n = self.tools.len();
        let mut tools = [None; TOOL_CAPACITY];
        for (i, t) in tools[..n].iter_mut().enumerate() {
            *t = self.tool_of(i);
        }
        self.retime(steps);
        match exact.and_then(|e| e.iterations) {
            Some(k) => self.set_iterations(k),
            None => self.plan_iterations(start, steps),
        }
        let t_in = self.clock.now_ns();
        let mut plan = TickPlan {
            params: &self.params,
            planner: &mut self.planner,
            totals: &mut self.totals,
            cap: self.cut_cap,
            start,
            exact: exact.map(|e| (e.faces, e.ops)),
            tb: 0,
            planned: 0,
        };
        let (r, c) = self.pipeline.tick_tools(
            &mut self.tissue,
            &tools[..n],
            &mut self.feedback[..n],
            steps,
            &mut plan,
            &mut self.clock,
        );
        let planned = plan.planned;
        let at = (start, woke, t_in);
        self.publish(at, steps, &tools[..n], (&r, &c, planned), outlet)
    }

    /// In [`Mode::Implicit`](crate::model::Mode::Implicit), sets the
    /// iterations of the tick's `steps` steps to what the planner says fits
    /// in what is left of the budget (between the floor and the
    /// configured count). On the virtual clock the planner's state, and so
    /// the count, replays as it ran.
    fn plan_iterations(&mut self, start: u64, steps: u32) {
        let Some(bounds) = self.planner.iteration_bounds else {
            return;
        };
        let crate::model::Mode::Implicit { rho, .. } = self.tissue.model.params.mode else {
            return;
        };
        let left = self.params.budget_ns() as f64 - (self.clock.now_ns() - start) as f64;
        let iterations = self.planner.iterations(left, steps, bounds);
        self.tissue.model.params.mode = crate::model::Mode::Implicit { iterations, rho };
    }

    /// In [`Mode::Implicit`](crate::model::Mode::Implicit), sets the
    /// iterations of the tick's steps to `iterations` (replay: what the
    /// recording says the tick ran).
    fn set_iterations(&mut self, iterations: u32) {
        if let crate::model::Mode::Implicit { rho, .. } = self.tissue.model.params.mode {
            self.tissue.model.params.mode = crate::model::Mode::Implicit { iterations, rho };
        }
    }

    /// Sets the model's time step for `steps` substeps a tick, when it
    /// changes (charged per lane on the virtual clock).
    fn retime(&mut self, steps: u32) {
        if steps > 0 && steps != self.substeps {
            let model = &mut self.tissue.model;
            let mut p = *model.params();
            p.timestep = self.params.timestep(steps);
            model.set_params(p);
            let lanes = (model.batch_count() * LANES) as f64;
            self.clock
                .charge((lanes * self.params.costs.retime_ns).round() as u64);
            self.substeps = steps;
        }
    }

    /// The tick's end: its record into the ring and to `outlet`, its
    /// inputs to the recorder, the next tick's start, the totals. `at` is
    /// when the tick started, woke and had taken its inputs; `done` what
    /// its phases did and the operations its plan allowed.
    fn publish(
        &mut self,
        (start, woke, t_in): (u64, u64, u64),
        steps: u32,
        tools: &[Option<(Tool, ToolMode)>],
        (r, c, planned): (&StepReport, &CutReport, u32),
        outlet: &mut (impl super::Outlet + ?Sized),
    ) -> TickRecord {
        let ns = r.ns;
        // The record's and the single-tool wire's feedback is tool 0's.
        let (tool, feedback) = (tools[0], self.feedback[0]);
        for (i, t) in tools.iter().enumerate() {
            self.device[i] = self.device_feedback(i, self.feedback[i], t.is_some());
        }
        // Publish: the record into the ring, the inputs to the recorder.
        let tp = self.clock.now_ns();
        let mut rec = TickRecord {
            tick: self.tick,
            start_ns: start,
            wake_ns: woke - start,
            input_ns: t_in - woke,
            elastic_ns: ns.elastic,
            reconstruction_ns: ns.reconstruction,
            summation_ns: ns.summation,
            update_ns: ns.update,
            collision_ns: ns.collision,
            elements: self.tissue.element_count() as u32,
            vertices: self.tissue.vertex_count() as u32,
            separations: c.released,
            splits: c.splits,
            screened: c.screened,
            swept: c.swept,
            recon_ops: c.ops,
            recon_budget: planned,
            queue: self.pipeline.cutter.queue_len() as u32,
            pending_faces: self.pipeline.cutter.pending_faces() as u32,
            substeps: steps,
            tool_force: feedback.force.map(|f| f as f32),
            paused: self.paused as u8,
            tool: tool.is_some() as u8,
            residual: r.residual.last,
            iterations: r.residual.iterations,
            ..TickRecord::default()
        };
        let recorded =
            |t: &Option<(Tool, ToolMode)>| t.map(|(t, m)| (m, t.position, t.orientation));
        let mut more_tools = [None; TOOL_CAPACITY - 1];
        for (m, t) in more_tools.iter_mut().zip(&tools[1..]) {
            *m = recorded(t);
        }
        self.send(Event::Tick(TickInput {
            tick: self.tick,
            substeps: steps,
            faces: c.released,
            ops: c.ops,
            paused: self.paused,
            tool: recorded(&tool),
            more_tools,
            iterations: (steps > 0
                && matches!(
                    self.tissue.model.params.mode,
                    crate::model::Mode::Implicit { .. }
                ))
            .then_some(r.residual.iterations),
        }));
        outlet.publish(&super::TickOut {
            record: &rec,
            previous: self.ring.last(),
            feedback: &self.device[0],
            model: &self.tissue.model,
            state: &self.tissue.state,
            topology: &self.tissue.topology,
            tool,
            tools,
            feedbacks: &self.device[..tools.len()],
        });
        self.ring.push(rec);
        self.clock.charge(self.params.costs.publish_ns as u64);
        let end = self.clock.now_ns();
        rec.publish_ns = end - tp;
        rec.total_ns = end - start;
        let budget = self.params.budget_ns();
        rec.slack_ns = budget as i64 - rec.total_ns as i64;
        rec.miss = (rec.total_ns > budget) as u8;
        // Overrun: skip to the next period boundary after the end, never
        // burst to catch up.
        let period = self.params.period_ns();
        let periods = (end - start).div_ceil(period).max(1);
        rec.skipped = (periods - 1) as u32;
        self.next_start = start + periods * period;
        self.ring.patch_last(rec);
        self.planner.observe_publish(rec.publish_ns as f64);
        self.account(&rec, &ns, end);
        rec
    }

    fn account(&mut self, rec: &TickRecord, ns: &Phases, end: u64) {
        let t = &mut self.totals;
        t.ticks += 1;
        t.misses += rec.miss as u64;
        t.skipped += rec.skipped as u64;
        t.ns.add(ns);
        t.input_ns += rec.input_ns;
        t.publish_ns += rec.publish_ns;
        t.substeps += rec.substeps as u64;
        t.substeps_min = t.substeps_min.min(rec.substeps);
        t.substeps_max = t.substeps_max.max(rec.substeps);
        t.max_queue = t.max_queue.max(rec.queue);
        t.end_ns = end;
        self.hist.record(rec.total_ns);
        self.tick += 1;
        let p = &self.progress;
        p.ticks.store(self.tick, Relaxed);
        p.misses.store(t.misses, Relaxed);
        p.elements.store(rec.elements, Relaxed);
        p.queue.store(rec.queue, Relaxed);
    }

    /// Sends the end of the recording (after the last tick), waiting for
    /// room: the loop is over.
    pub fn end_recording(&mut self) {
        if let Some(tx) = self.recorder.take() {
            let _ = tx.send(Event::End {
                ticks: self.tick,
                state_hash: self.state_hash(),
                dropped: self.totals.record_dropped,
            });
        }
    }
}

/// One tool of the loop: its shape and mode, its device's latest pose,
/// whether it is parked, and its coupling. Made at start-up; a tick only
/// changes its numbers.
#[derive(Debug, Clone)]
pub(crate) struct ToolState {
    pub(crate) shape: ToolShape,
    pub(super) mode: Option<ToolMode>,
    pub(super) pose: Option<([f32; 3], [f32; 4])>,
    /// When the pose was taken (run clock), and whether the tool is
    /// parked for want of newer ones.
    pub(super) pose_at: u64,
    pub(super) parked: bool,
    /// The device's coupling to the tool (`tool.coupling`), when the
    /// scene has one.
    pub(crate) coupling: Option<super::coupling::Coupling>,
}

impl ToolState {
    fn new(shape: ToolShape, mode: ToolMode, coupling: Option<super::CouplingParams>) -> ToolState {
        ToolState {
            shape,
            mode: Some(mode),
            pose: None,
            pose_at: 0,
            parked: false,
            coupling: coupling.map(super::coupling::Coupling::new),
        }
    }
}
