//! One tick of the tissue, the one orchestration of its phases: the
//! model's substeps (phase (a)), then phase (b) — the grasp when the tool
//! holds, separation finding, release, reconstruction. A [`Plan`] decides
//! what each phase may do and is told what each cost; the real-time loop
//! plans against its deadline and charges its virtual clock
//! (`rt::Sim`), `grm cut`, `grm bench` and the tests use a [`FixedPlan`].
//!
//! Like rapier's physics pipeline, a [`Pipeline`] holds only workspaces
//! (the step's, the cutter's, the grasp's); the tissue is handed to it.

use super::{Budget, CutParams, CutReport, Cutter};
use crate::model::{
    self, Feedback, Grasp, PhaseClock, Phases, StepReport, TOOL_CAPACITY, Tool, ToolMode, Workspace,
};
use crate::tissue::Tissue;

/// What a tick's phases may do, decided as the tick goes, on the clock
/// `C` the tick runs on.
pub trait Plan<C: PhaseClock> {
    /// After each model step, begun at `t0`: the phase times to count for
    /// it (by default what the clock measured).
    fn stepped(&mut self, report: &StepReport, t0: u64, clock: &mut C) -> Phases {
        let _ = (t0, clock);
        report.ns
    }

    /// After separation finding, begun at `tb` (the start of phase (b)):
    /// how many of the waiting faces to release now.
    fn faces(&mut self, found: &CutReport, tb: u64, clock: &mut C) -> u32;

    /// After releasing, begun at `tf`: the reconstruction budget.
    fn budget(&mut self, released: &CutReport, tf: u64, clock: &mut C) -> Budget;

    /// After the reconstruction cycle, begun at `tr`.
    fn reconstructed(&mut self, report: &CutReport, tr: u64, clock: &mut C) {
        let _ = (report, tr, clock);
    }
}

/// Every waiting face released, reconstruction within a fixed budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPlan {
    pub budget: Budget,
}

impl<C: PhaseClock> Plan<C> for FixedPlan {
    fn faces(&mut self, _: &CutReport, _: u64, _: &mut C) -> u32 {
        u32::MAX
    }

    fn budget(&mut self, _: &CutReport, _: u64, _: &mut C) -> Budget {
        self.budget
    }
}

/// The workspaces of a tick: the step's, the cutter's and the grasps'
/// (one per tool id), all reserved when made.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub ws: Workspace,
    pub cutter: Cutter,
    /// Per tool id, its grasp.
    pub grasps: [Grasp; TOOL_CAPACITY],
}

impl Pipeline {
    /// The workspaces for `tissue`, cutting with `params`.
    pub fn new(tissue: &Tissue, params: CutParams) -> Self {
        Self {
            ws: Workspace::new(&tissue.model),
            cutter: Cutter::new(tissue, params),
            grasps: std::array::from_fn(|_| Grasp::default()),
        }
    }

    /// One tick: `steps` model steps with the tool pushing (unless it
    /// grasps); then, when it stepped, phase (b) as `plan` decides. The
    /// report's reconstruction time is phase (b)'s, its reconstruction
    /// work the operations done; its feedback the last step's, or the
    /// grasp's. Allocates nothing.
    pub fn tick<C: PhaseClock>(
        &mut self,
        tissue: &mut Tissue,
        tool: Option<(&Tool, ToolMode)>,
        steps: u32,
        plan: &mut impl Plan<C>,
        clock: &mut C,
    ) -> (StepReport, CutReport) {
        let mut fb = [Feedback::default()];
        self.tick_tools(
            tissue,
            &[tool.map(|(t, m)| (*t, m))],
            &mut fb,
            steps,
            plan,
            clock,
        )
    }

    /// [`Pipeline::tick`] with several tools, by id (`None`: the id takes
    /// no part; at most [`TOOL_CAPACITY`]): every pushing and cutting
    /// tool collides in each step, every grasping tool holds its own
    /// vertices after them, every blade cuts along its own path. Each
    /// tool's feedback goes into `feedback` at its id (its last step's
    /// reaction, or its grasp's); the report's feedback is the first
    /// tool's that took part. With one tool it is [`Pipeline::tick`], bit
    /// for bit. Allocates nothing.
    ///
    /// # Panics
    ///
    /// With more than [`TOOL_CAPACITY`] tools, or `feedback` shorter than
    /// `tools`.
    pub fn tick_tools<C: PhaseClock>(
        &mut self,
        tissue: &mut Tissue,
        tools: &[Option<(Tool, ToolMode)>],
        feedback: &mut [Feedback],
        steps: u32,
        plan: &mut impl Plan<C>,
        clock: &mut C,
    ) -> (StepReport, CutReport) {
        let n = tools.len();
        assert!(n <= TOOL_CAPACITY, "at most {TOOL_CAPACITY} tools");
        assert!(feedback.len() >= n, "a feedback for every tool");
        let mut push = [None; TOOL_CAPACITY];
        for (p, t) in push.iter_mut().zip(tools) {
            *p = t.filter(|(_, m)| *m != ToolMode::Grasp).map(|(t, _)| t);
        }
        let push = &push[..n];
        let mut r = StepReport::default();
        for f in feedback[..n].iter_mut() {
            *f = Feedback::default();
        }
        for _ in 0..steps {
            let t0 = clock.now_ns();
            let s = model::step_tools(
                &tissue.model,
                &mut tissue.state,
                &mut self.ws,
                push,
                feedback,
                clock,
            );
            r.ns.add(&plan.stepped(&s, t0, clock));
            r.work.add(&s.work);
            r.feedback = s.feedback;
            r.residual = s.residual;
        }
        let mut c = CutReport::default();
        let tb = clock.now_ns();
        if steps > 0 {
            let mut first = true;
            for (i, t) in tools.iter().enumerate() {
                match t {
                    Some((t, ToolMode::Grasp)) => {
                        feedback[i] =
                            self.grasps[i].hold(&tissue.model, &mut tissue.state, &self.ws, t)
                    }
                    _ => self.grasps[i].let_go(),
                }
                if first && t.is_some() {
                    r.feedback = feedback[i];
                    first = false;
                }
            }
            for g in &mut self.grasps[n..] {
                g.let_go();
            }
            c = self.cutter.separate_tools(tissue, &self.ws, tools);
            let faces = plan.faces(&c, tb, clock);
            let tf = clock.now_ns();
            self.cutter.release(tissue, faces, &mut c);
            let budget = plan.budget(&c, tf, clock);
            let tr = clock.now_ns();
            self.cutter.reconstruct(tissue, clock, tr, budget, &mut c);
            plan.reconstructed(&c, tr, clock);
            c.queued = self.cutter.queue_len() as u32;
        }
        r.ns.reconstruction = clock.now_ns() - tb;
        r.work.reconstruction = c.ops as u64;
        (r, c)
    }

    /// One tick of one model step with a [`FixedPlan`] of the cutter's
    /// own budget: what `grm cut`, `grm bench` and the tests run.
    pub fn fixed_tick(
        &mut self,
        tissue: &mut Tissue,
        tool: Option<(&Tool, ToolMode)>,
        clock: &mut impl PhaseClock,
    ) -> (StepReport, CutReport) {
        let mut plan = FixedPlan {
            budget: self.cutter.params.budget,
        };
        self.tick(tissue, tool, 1, &mut plan, clock)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ToolShape, WallClock};

    /// Says which phase it was asked about, and holds back every face.
    #[derive(Default)]
    struct Holding {
        calls: Vec<&'static str>,
    }

    impl<C: PhaseClock> Plan<C> for Holding {
        fn stepped(&mut self, r: &StepReport, _: u64, _: &mut C) -> Phases {
            self.calls.push("step");
            r.ns
        }
        fn faces(&mut self, _: &CutReport, _: u64, _: &mut C) -> u32 {
            self.calls.push("faces");
            0
        }
        fn budget(&mut self, _: &CutReport, _: u64, _: &mut C) -> Budget {
            self.calls.push("budget");
            Budget::default()
        }
        fn reconstructed(&mut self, _: &CutReport, _: u64, _: &mut C) {
            self.calls.push("reconstructed");
        }
    }

    fn cube() -> (Tissue, Pipeline) {
        let (l, model) = crate::tissue::testing::cube(16, &[]);
        let mat = crate::tissue::testing::MATERIAL;
        let tissue = Tissue::new(l, model, &[mat], &[]);
        let cut = CutParams {
            tearing: false,
            ..CutParams::default()
        };
        let pipeline = Pipeline::new(&tissue, cut);
        (tissue, pipeline)
    }

    /// A blade along y, down through x = 9 voxels, at tick `i`.
    fn blade(i: usize) -> Tool {
        let r = std::f32::consts::FRAC_1_SQRT_2;
        Tool {
            shape: ToolShape::Capsule {
                radius: 0.1e-3,
                half_length: 30e-3,
            },
            position: [9e-3, 8e-3, (18.0 - 0.1 * i as f32) * 1e-3],
            orientation: [r, r, 0.0, 0.0],
        }
    }

    #[test]
    fn the_plan_is_asked_phase_by_phase_and_its_face_budget_holds() {
        let (mut tissue, mut p) = cube();
        let mut clock = WallClock::default();
        let mut plan = Holding::default();
        // No step, no phase (b).
        p.tick(&mut tissue, None, 0, &mut plan, &mut clock);
        assert!(plan.calls.is_empty());
        for i in 0..40 {
            let tool = blade(i);
            plan.calls.clear();
            let (_, c) = p.tick(
                &mut tissue,
                Some((&tool, ToolMode::Blade)),
                2,
                &mut plan,
                &mut clock,
            );
            assert_eq!(
                plan.calls,
                ["step", "step", "faces", "budget", "reconstructed"]
            );
            assert_eq!(c.released, 0, "tick {i}: the plan held every face back");
        }
        let waiting = p.cutter.pending_faces();
        assert!(waiting > 0, "the blade found faces");
        assert_eq!(p.cutter.totals().separations, 0);
        // The fixed plan releases every waiting face.
        let (_, c) = p.fixed_tick(&mut tissue, None, &mut clock);
        assert!(c.released as usize >= waiting, "{c:?}");
        assert_eq!(p.cutter.pending_faces(), 0);
        assert!(crate::cut::check(&tissue).always());
    }

    /// A clock 100 µs later at every reading.
    struct Steady(u64);

    impl PhaseClock for Steady {
        fn now_ns(&mut self) -> u64 {
            self.0 += 100_000;
            self.0
        }
    }

    #[test]
    fn under_a_time_budget_the_first_scan_keeps_room_for_the_second() {
        // Faces found, then released at once: their elements wait to be
        // refined.
        let (mut tissue, mut p) = cube();
        let mut wall = WallClock::default();
        for i in 0..40 {
            let tool = blade(i);
            p.tick(
                &mut tissue,
                Some((&tool, ToolMode::Blade)),
                1,
                &mut Holding::default(),
                &mut wall,
            );
        }
        p.cutter
            .release(&mut tissue, u32::MAX, &mut CutReport::default());
        assert!(p.cutter.queue_len() > 10, "{} queued", p.cutter.queue_len());
        let mut clock = Steady(0);
        let mut cycle = |ns: u64| {
            let mut c = CutReport::default();
            let t0 = clock.now_ns();
            let budget = Budget {
                ops: 64,
                ns: Some(ns),
                op_ns: 100_000,
            };
            p.cutter
                .reconstruct(&mut tissue, &mut clock, t0, budget, &mut c);
            c.ops
        };
        // Every reading 100 µs on: the fifth operation would start at
        // 600 µs past `t0` and its 100 µs end after 650; nothing is known
        // of the second scan yet, so four.
        assert_eq!(cycle(650_000), 4);
        // The second scan took a reading's 100 µs over those four, 25 µs
        // an operation: the fourth would now end at 600 µs with 100 µs of
        // second scan after it, so three. (Without the reserve: four.)
        assert_eq!(cycle(650_000), 3);
        assert!(crate::cut::check(&tissue).always());
    }
}
