//! Steps a scene's GRM as `grm bench` does (gravity off,
//! the scene's tool pressed half its radius into the top face) and prints
//! the end state's hash: a fixed workload for counting the step's
//! instructions, which repeat from run to run where wall time does not.
//!
//! ```text
//! cargo build --release --example step_count
//! valgrind --tool=callgrind --cache-sim=yes --LL=1048576,16,64 \
//!     target/release/examples/step_count configs/scenes/cube-32.ron 100
//! callgrind_annotate --inclusive=yes callgrind.out.<pid>    # the `step` line
//! ```
//!
//! Arguments: the scene file, the number of steps (default 100) and the
//! threads a step runs on (default 1; the hash is the same on any).
//! It also prints the least wall time of a block of 50 steps, per
//! element-step (none under 50 steps).

use grm::config;
use grm::layout;
use grm::model::{self, Model, WallClock, Workspace};
use grm::tissue::Tissue;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: step_count SCENE [STEPS [THREADS]]");
    let steps: u32 = args
        .next()
        .map_or(100, |s| s.parse().expect("STEPS: a count"));
    let threads: usize = args
        .next()
        .map_or(1, |s| s.parse().expect("THREADS: a count"));
    let scene = config::load(std::path::Path::new(&path)).expect("the scene");
    let params = model::Params {
        gravity: [0.0; 3],
        ..scene.params
    };
    let l = layout::build(&scene.grid, &scene.build_options());
    let m = Model::new(&l, &scene.materials, params).expect("the model");
    let mut t = Tissue::new(l, m, &scene.materials, &scene.anchors);
    let mut ws = Workspace::new(&t.model);
    ws.set_pool(std::sync::Arc::new(model::Pool::new(threads)));
    let tool = scene.pressing_tool();
    let mut clock = WallClock::default();
    // The least wall time of a block of 50 steps: a busy machine only
    // ever adds time, so the least is the figure closest to a quiet one.
    let mut best = f64::INFINITY;
    let mut done = 0;
    while done < steps {
        let block = (steps - done).min(50);
        let t0 = std::time::Instant::now();
        for _ in 0..block {
            model::step(&t.model, &mut t.state, &mut ws, Some(&tool), &mut clock);
        }
        let ns = t0.elapsed().as_nanos() as f64 / block as f64;
        if block == 50 {
            best = best.min(ns);
        }
        done += block;
    }
    let per = best / t.model.element_count() as f64;
    println!(
        "{} elements, {steps} steps, {threads} threads, kernel {}, state hash {:016x}, least block {per:.1} ns per element-step",
        t.model.element_count(),
        model::kernel().name(),
        t.state_hash()
    );
}
