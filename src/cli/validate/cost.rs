//! What a case's step costs, per element, against today's default
//! `Bounded` step on the same model, measured in the same run (issue 15's
//! "the step cost of each against today's bounded step, per element").
//!
//! At the end of a case, from its state at rest and with its tool where it
//! was, copies of the model step on one thread of their own (a fresh
//! workspace, [`grm::model::Workspace::new`]: one thread): the case's own
//! mode (its iterations and ρ) and, on a second copy set to
//! [`Params::default`]'s mode, the bounded step, in alternating bursts so
//! that both see the same machine. Each burst runs at least
//! [`BURST_STEPS`] steps and until [`BURST_NS`] of wall time; there are
//! [`ROUNDS`] rounds after one warm-up step of each. The figure is the
//! five phases' wall time ([`grm::model::WallClock`], as `grm bench`
//! reads them) over steps × elements. Wall-clock figures: they move with
//! the machine's load; their ratio much less.

use grm::model::{Model, Params, State, Tool, WallClock, Workspace, step};

/// Steps in a burst, at least.
pub const BURST_STEPS: u32 = 2;
/// Wall time of a burst, at least, ns.
pub const BURST_NS: u64 = 10_000_000;
/// Bursts of each step.
pub const ROUNDS: u32 = 3;

/// The figures, ns per element-step.
#[derive(Debug, Clone, Copy)]
pub struct Cost {
    /// The case's own step (its mode).
    pub ns_per_element_step: f64,
    /// The default `Bounded` step on the same model and state.
    pub bounded_ns_per_element_step: f64,
    /// Steps timed of each.
    pub steps: u32,
    pub bounded_steps: u32,
}

impl Cost {
    /// The case's step over the bounded one.
    pub fn over_bounded(&self) -> f64 {
        self.ns_per_element_step / self.bounded_ns_per_element_step
    }
}

/// One copy of the model stepping on its own.
struct Copy {
    model: Model,
    state: State,
    ws: Workspace,
    clock: WallClock,
    ns: u64,
    steps: u32,
}

impl Copy {
    fn new(model: Model, state: &State) -> Self {
        let ws = Workspace::new(&model);
        Self {
            model,
            state: state.clone(),
            ws,
            clock: WallClock::default(),
            ns: 0,
            steps: 0,
        }
    }
    /// A step, its phases' ns added when `timed`.
    fn step(&mut self, tool: Option<&Tool>, timed: bool) {
        let r = step(
            &self.model,
            &mut self.state,
            &mut self.ws,
            tool,
            &mut self.clock,
        );
        if timed {
            self.ns += r.ns.total();
            self.steps += 1;
        }
    }
    fn burst(&mut self, tool: Option<&Tool>) {
        let (ns0, s0) = (self.ns, self.steps);
        while self.steps - s0 < BURST_STEPS || self.ns - ns0 < BURST_NS {
            self.step(tool, true);
        }
    }
    fn per_element_step(&self) -> f64 {
        self.ns as f64 / (self.steps as f64 * self.model.element_count().max(1) as f64)
    }
}

/// Times `model`'s step from `state` with `tool`, and the default bounded
/// step on a copy of it.
pub fn measure(model: &Model, state: &State, tool: Option<&Tool>) -> Cost {
    let mut own = Copy::new(model.clone(), state);
    let mut bounded = model.clone();
    bounded.set_params(Params {
        mode: Params::default().mode,
        ..*model.params()
    });
    let mut bounded = Copy::new(bounded, state);
    own.step(tool, false);
    bounded.step(tool, false);
    for _ in 0..ROUNDS {
        own.burst(tool);
        bounded.burst(tool);
    }
    Cost {
        ns_per_element_step: own.per_element_step(),
        bounded_ns_per_element_step: bounded.per_element_step(),
        steps: own.steps,
        bounded_steps: bounded.steps,
    }
}
