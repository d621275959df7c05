//! `grm bench [SCENE] [--json] [--steps N] [--threads 1,2,…]`: the GRM
//! and the full voxel model of the same volume stepped in one run,
//! interleaved, with the tool pressing into the top surface; with more
//! than one thread count, the GRM once more on each, interleaved too.

use std::process::ExitCode;

use grm::cut::{Pipeline, ToolMode};
use grm::layout;
use grm::model::{self, Model, Phases, Pool, Tool, WallClock};
use grm::tissue::Tissue;
use serde::Serialize;

#[derive(clap::Args)]
pub struct Args {
    /// A scene file, `cube:N`, `sphere:D`, or nothing for the embedded
    /// default.
    scene: Option<String>,
    /// Print one JSON object (keys documented in docs/performance.md).
    #[arg(long)]
    json: bool,
    /// Measured steps of each model (after 100 unmeasured ones), in
    /// 1..=10000000.
    #[arg(long, default_value_t = 1000)]
    steps: u32,
    /// Steps of one model before the other takes its turn (1: strictly
    /// alternating, each step starting on caches the other just used), in
    /// 1..=10000000.
    #[arg(long, default_value_t = 50)]
    block: u32,
    /// The cutting scenario: both models follow this trajectory (its
    /// mode, e.g. a `Blade`) with cutting, tearing and reconstruction on,
    /// from its start (warm-up included); phase (b) is then measured.
    #[arg(long)]
    trajectory: Option<std::path::PathBuf>,
    /// Threads per step, a list: the GRM and the voxel model run on the
    /// first; the GRM runs again on each of the others, in the same run
    /// (each count in 1..=1024).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    threads: Vec<u64>,
}

/// Figures of one model, per element and step.
#[derive(Debug, Clone, Serialize)]
struct PhasesNs {
    elastic: f64,
    reconstruction: f64,
    summation: f64,
    update: f64,
    collision: f64,
}

impl PhasesNs {
    fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("(a) elastic", self.elastic),
            ("(b) reconstruction", self.reconstruction),
            ("(c) summation", self.summation),
            ("(d) update", self.update),
            ("(e) collision", self.collision),
        ]
    }
}

#[derive(Debug, Serialize)]
struct ModelFigures {
    /// Elements at the end (the mean over the run divides the times).
    elements: usize,
    vertices: usize,
    /// With a trajectory: the mean element count the figures are per.
    mean_elements: f64,
    separations: u64,
    splits: u64,
    reconstruction_ops: u64,
    ns_per_element_step: f64,
    phases_ns_per_element: PhasesNs,
    steps_per_s: f64,
}

/// The GRM on one thread count.
#[derive(Debug, Serialize)]
struct ThreadFigures {
    threads: usize,
    ns_per_element_step: f64,
    phases_ns_per_element: PhasesNs,
    /// The state after the same steps: the same on every count.
    state_hash: String,
}

#[derive(Debug, Serialize)]
struct Report {
    grm: ModelFigures,
    voxel: ModelFigures,
    step_time_ratio: f64,
    threads: Vec<ThreadFigures>,
    /// With a trajectory: phase (a) of the GRM at the end, on its layout's
    /// batches and on those the cut made, per live element.
    made_elements: Option<MadeFigures>,
}

/// Phase (a) per live element on the layout's batches and on the made
/// ones, timed apart on the model the run ended with (one thread).
#[derive(Debug, Serialize)]
struct MadeFigures {
    #[serde(flatten)]
    origins: model::Origins,
    /// Live elements over lanes, in the made batches.
    made_lane_fill: f64,
    ns_per_layout_element: f64,
    ns_per_made_element: f64,
    /// `ns_per_made_element / ns_per_layout_element`.
    made_over_layout: f64,
}

/// Repetitions of each half of phase (a) in [`made_figures`].
const MADE_REPS: u32 = 200;

/// Phase (a) on `run`'s layout batches and on its made ones, alternated
/// [`MADE_REPS`] times, per live element; `None` without made elements.
fn made_figures(run: &mut Run) -> Option<MadeFigures> {
    let t = &mut run.tissue;
    let origins = t.model.origins();
    if origins.made_elements == 0 || origins.layout_elements == 0 {
        return None;
    }
    let ws = &mut run.pipeline.ws;
    let mut ns = [0u128; 2];
    for _ in 0..MADE_REPS {
        for (made, total) in [false, true].into_iter().zip(&mut ns) {
            let t0 = std::time::Instant::now();
            std::hint::black_box(model::phases::elastic_of(&t.model, &mut t.state, ws, made));
            *total += t0.elapsed().as_nanos();
        }
    }
    let per = |ns: u128, n: usize| ns as f64 / (MADE_REPS as f64 * n as f64);
    let layout = per(ns[0], origins.layout_elements);
    let made = per(ns[1], origins.made_elements);
    Some(MadeFigures {
        origins,
        made_lane_fill: origins.made_elements as f64 / (origins.made_batches * model::LANES) as f64,
        ns_per_layout_element: layout,
        ns_per_made_element: made,
        made_over_layout: made / layout,
    })
}

const WARMUP: u32 = 100;

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    use grm::bounds;
    bounds::BENCH_STEPS.flag("--steps", args.steps.into())?;
    bounds::BENCH_STEPS.flag("--block", args.block.into())?;
    let mut threads = Vec::new();
    for &n in &args.threads {
        threads.push(bounds::THREADS.flag("--threads", n)? as usize);
    }
    anyhow::ensure!(!threads.is_empty(), "--threads: no thread count");
    let scene = super::inspect::load(args.scene.as_deref())?;
    let steps = args.steps;
    let opts = scene.build_options();

    // Without gravity: under its own weight a block can sag away from the
    // fixed tool (cube-64 in bounded mode at 1 kHz sags about 20 mm) and
    // the collision phase would find nothing to push. Gravity does not
    // change what a step costs.
    let params = model::Params {
        gravity: [0.0; 3],
        ..scene.params
    };
    let traj = match &args.trajectory {
        Some(p) => Some(grm::config::trajectory::load(p, scene.grid.voxel_size())?),
        None => None,
    };
    // The pools are made before this thread is pinned (helpers would
    // inherit its one CPU), then pinned to the other CPUs.
    let make = |l: layout::Layout, threads: usize| -> anyhow::Result<Run> {
        let m = Model::new(&l, &scene.materials, params)?;
        let tissue = Tissue::new(l, m, &scene.materials, &scene.anchors);
        let mut pipeline = Pipeline::new(&tissue, scene.cut);
        pipeline
            .ws
            .set_pool(std::sync::Arc::new(Pool::new(threads)));
        Ok(Run::new(tissue, pipeline, traj.is_some()))
    };
    // The GRM and the voxel model on the first count, then the GRM on
    // each other count.
    let mut runs = vec![
        make(layout::build(&scene.grid, &opts), threads[0])?,
        make(layout::build_voxel_model(&scene.grid, &opts), threads[0])?,
    ];
    for &n in &threads[1..] {
        runs.push(make(layout::build(&scene.grid, &opts), n)?);
    }
    let tool = scene.pressing_tool();
    let scripted = match &traj {
        Some(t) => Some((t, t.tool_shape(scene.tool)?)),
        None => None,
    };
    let pinned = pin_to_last_cpu();
    let mut cpus = model::allowed_cpus();
    cpus.reverse();
    let helpers: Vec<String> = runs
        .iter()
        .filter(|r| r.pipeline.ws.pool().threads() > 1)
        .map(|r| r.pipeline.ws.pool().schedule(&cpus, None))
        .collect();
    if !args.json {
        let fill =
            |m: &Model| 100.0 * m.element_count() as f64 / (m.batch_count() * model::LANES) as f64;
        eprintln!(
            "bench: {} — {} GRM and {} voxel elements ({:.1} % and {:.1} % of SIMD lanes used), \
             {steps} steps each after {WARMUP} warm-up, in blocks of {}, {}",
            scene.name,
            runs[0].tissue.model.element_count(),
            runs[1].tissue.model.element_count(),
            fill(&runs[0].tissue.model),
            fill(&runs[1].tissue.model),
            args.block.max(1),
            match pinned {
                Some(cpu) => format!("on CPU {cpu}"),
                None => "not pinned (sched_setaffinity refused)".into(),
            }
        );
        if threads.len() > 1 || threads[0] > 1 {
            eprintln!(
                "bench: the GRM on {threads:?} threads, interleaved with the above; {}",
                helpers.join("; ")
            );
        }
    }
    // Interleaved in blocks: both models see the same machine over the
    // run, and each runs a block of steps as a real-time loop would run
    // it, with its own data in cache (step by step, each model would
    // start every step on caches the other has just evicted).
    let mut done = 0;
    while done < WARMUP + steps {
        let block = args.block.max(1).min(WARMUP + steps - done);
        for r in &mut runs {
            for s in done..done + block {
                match scripted {
                    None => r.step(&tool, ToolMode::Push, s >= WARMUP),
                    Some((t, shape)) => {
                        let pose = t.pose_at(s as f64 * scene.params.timestep);
                        let tool = Tool::posed(shape, &pose);
                        r.step(&tool, t.mode, s >= WARMUP)
                    }
                }
            }
        }
        done += block;
    }
    let critical = [0, 1].map(|i| runs[i].tissue.model.critical_timestep());
    let contacts = [0, 1].map(|i| runs[i].contacts as f64 / steps as f64);
    let hashes: Vec<String> = runs
        .iter()
        .map(|r| format!("{:016x}", r.tissue.state.hash(&r.tissue.model)))
        .collect();
    let made = if traj.is_some() {
        made_figures(&mut runs[0])
    } else {
        None
    };
    let mut figures: Vec<ModelFigures> = runs.into_iter().map(|r| r.figures(steps)).collect();
    // Every GRM run: the first (index 0), then the others (from 2).
    let on = |i: usize, k: usize, f: &ModelFigures| ThreadFigures {
        threads: threads[k],
        ns_per_element_step: f.ns_per_element_step,
        phases_ns_per_element: f.phases_ns_per_element.clone(),
        state_hash: hashes[i].clone(),
    };
    let mut per_thread = vec![on(0, 0, &figures[0])];
    for (k, i) in (2..figures.len()).enumerate() {
        per_thread.push(on(i, k + 1, &figures[i]));
    }
    figures.truncate(2);
    let v = figures.pop().expect("the voxel model's");
    let g = figures.pop().expect("the GRM's");
    let report = Report {
        step_time_ratio: (g.ns_per_element_step * g.mean_elements)
            / (v.ns_per_element_step * v.mean_elements),
        grm: g,
        voxel: v,
        threads: per_thread,
        made_elements: made,
    };
    if args.json {
        say!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
        say!(
            "tool contacts per step: {:.1} (GRM), {:.1} (voxel); gravity off for the bench",
            contacts[0],
            contacts[1]
        );
        say!(
            "Force mode would be stable below dt = {:.3} ms (GRM), {:.3} ms (voxel); this run: {:.3} ms, {:?}",
            critical[0] * 1e3,
            critical[1] * 1e3,
            scene.params.timestep * 1e3,
            scene.params.mode
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Pins this thread to the highest-numbered CPU, so the bench runs on one
/// core; the CPU, or `None` if the system refused.
fn pin_to_last_cpu() -> Option<usize> {
    let cpu = grm::rt::cpu_count() - 1;
    grm::rt::pin_to_cpus(cpu..cpu + 1).ok().map(|_| cpu)
}

struct Run {
    tissue: Tissue,
    pipeline: Pipeline,
    /// Whether it cuts (a scripted tool): each step is a whole tick.
    cutting: bool,
    clock: WallClock,
    ns: Phases,
    contacts: u64,
    /// Σ element count over measured steps.
    element_steps: u64,
}

impl Run {
    fn new(tissue: Tissue, pipeline: Pipeline, cutting: bool) -> Self {
        Self {
            tissue,
            pipeline,
            cutting,
            clock: WallClock::default(),
            ns: Phases::default(),
            contacts: 0,
            element_steps: 0,
        }
    }

    /// One step with the tool, or with a cutter one tick in the tool's
    /// `mode`.
    fn step(&mut self, tool: &Tool, mode: ToolMode, measure: bool) {
        let t = &mut self.tissue;
        let r = if self.cutting {
            let tool = Some((tool, mode));
            self.pipeline.fixed_tick(t, tool, &mut self.clock).0
        } else {
            let ws = &mut self.pipeline.ws;
            model::step(&t.model, &mut t.state, ws, Some(tool), &mut self.clock)
        };
        if measure {
            self.ns.add(&r.ns);
            self.contacts += r.feedback.contacts as u64;
            self.element_steps += self.tissue.model.element_count() as u64;
        }
    }

    fn figures(self, steps: u32) -> ModelFigures {
        let mean = self.element_steps as f64 / steps as f64;
        let per = |ns: u64| ns as f64 / (steps as f64 * mean);
        let t = if self.cutting {
            *self.pipeline.cutter.totals()
        } else {
            Default::default()
        };
        ModelFigures {
            elements: self.tissue.model.element_count(),
            vertices: self.tissue.vertex_count(),
            mean_elements: mean,
            separations: t.separations,
            splits: t.splits,
            reconstruction_ops: t.ops,
            ns_per_element_step: per(self.ns.total()),
            phases_ns_per_element: PhasesNs {
                elastic: per(self.ns.elastic),
                reconstruction: per(self.ns.reconstruction),
                summation: per(self.ns.summation),
                update: per(self.ns.update),
                collision: per(self.ns.collision),
            },
            steps_per_s: steps as f64 / (self.ns.total() as f64 * 1e-9),
        }
    }
}

fn print_text(r: &Report) {
    say!("                    GRM        voxel");
    say!(
        "elements     {:>10} {:>12}",
        r.grm.elements,
        r.voxel.elements
    );
    say!(
        "vertices     {:>10} {:>12}",
        r.grm.vertices,
        r.voxel.vertices
    );
    say!("ns per element-step by phase");
    let (g, v) = (&r.grm.phases_ns_per_element, &r.voxel.phases_ns_per_element);
    let mut rows: Vec<(&str, f64, f64)> = g
        .named()
        .iter()
        .zip(v.named())
        .map(|(&(n, a), (_, b))| (n, a, b))
        .collect();
    rows.push((
        "total",
        r.grm.ns_per_element_step,
        r.voxel.ns_per_element_step,
    ));
    for (name, g, v) in rows {
        say!("  {name:<20} {g:>8.2} {v:>12.2}");
    }
    say!(
        "steps per s  {:>10.0} {:>12.0}",
        r.grm.steps_per_s,
        r.voxel.steps_per_s
    );
    if r.grm.separations + r.voxel.separations > 0 {
        say!(
            "cutting: separations {} / {}, vertex splits {} / {}, reconstruction ops {} / {}; mean elements {:.0} / {:.0}",
            r.grm.separations,
            r.voxel.separations,
            r.grm.splits,
            r.voxel.splits,
            r.grm.reconstruction_ops,
            r.voxel.reconstruction_ops,
            r.grm.mean_elements,
            r.voxel.mean_elements
        );
    }
    if r.threads.len() > 1 {
        let one = r.threads[0].ns_per_element_step;
        for t in &r.threads {
            let p = &t.phases_ns_per_element;
            say!(
                "GRM on {:>3} threads {:>8.2} ns per element-step ({:.3}× the first; \
                 (a) {:.2} (c) {:.2} (d) {:.2} (e) {:.2}), state {}",
                t.threads,
                t.ns_per_element_step,
                t.ns_per_element_step / one,
                p.elastic,
                p.summation,
                p.update,
                p.collision,
                t.state_hash
            );
        }
    }
    if let Some(m) = &r.made_elements {
        say!(
            "phase (a) at the end, one thread: {:.2} ns per layout element ({} in {} batches), \
             {:.2} per made element ({} in {} batches, {:.0} % of their lanes): {:.2}×",
            m.ns_per_layout_element,
            m.origins.layout_elements,
            m.origins.layout_batches,
            m.ns_per_made_element,
            m.origins.made_elements,
            m.origins.made_batches,
            100.0 * m.made_lane_fill,
            m.made_over_layout
        );
    }
    let element_ratio = r.grm.mean_elements / r.voxel.mean_elements;
    say!(
        "step time GRM / voxel {:.4}; element ratio {:.4}; ({:.2}× the element ratio)",
        r.step_time_ratio,
        element_ratio,
        r.step_time_ratio / element_ratio
    );
}
