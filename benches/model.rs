//! Each phase of a model step and the whole step, on cube-32 and cube-64,
//! with the tool pressing into the top face. `cargo bench --bench model`.

use std::path::Path;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use grm::config;
use grm::layout;
use grm::model::{self, Model, State, Tool, WallClock, Workspace, phases};

fn setup(file: &str) -> (Model, State, Workspace, Tool) {
    let scene = config::load(Path::new(file)).unwrap();
    let l = layout::build(&scene.grid, &scene.build_options());
    // Gravity off, as in `grm bench`: the block stays under the tool.
    let params = grm::model::Params {
        gravity: [0.0; 3],
        ..scene.params
    };
    let m = Model::new(&l, &scene.materials, params).unwrap();
    let [nx, ny, nz] = scene.grid.dims();
    let h = scene.grid.voxel_size() as f32;
    let r = scene.tool.radius();
    let tool = Tool::at(
        scene.tool,
        [
            nx as f32 * h / 2.0,
            ny as f32 * h / 2.0,
            nz as f32 * h + r * 0.5,
        ],
    );
    let (mut s, mut ws) = (State::new(&m), Workspace::new(&m));
    for _ in 0..100 {
        model::step(&m, &mut s, &mut ws, Some(&tool), &mut WallClock::default());
    }
    (m, s, ws, tool)
}

fn bench(c: &mut Criterion) {
    for (name, file) in [
        ("cube-32", "configs/scenes/cube-32.ron"),
        ("cube-64", "configs/scenes/cube-64.ron"),
    ] {
        let (m, mut s, mut ws, tool) = setup(file);
        let mut g = c.benchmark_group(name);
        // Phases that change the state start each run from the same one.
        let fresh = || s.clone();
        g.bench_function("a_elastic", |b| {
            b.iter_batched_ref(
                fresh,
                |s| phases::elastic(&m, s, &mut ws),
                BatchSize::LargeInput,
            )
        });
        g.bench_function("c_summation", |b| b.iter(|| phases::summation(&m, &mut ws)));
        g.bench_function("d_update", |b| {
            b.iter_batched_ref(fresh, |s| phases::update(&m, s, &ws), BatchSize::LargeInput)
        });
        g.bench_function("e_collision", |b| {
            b.iter_batched_ref(
                fresh,
                |s| phases::collision(&m, s, &tool),
                BatchSize::LargeInput,
            )
        });
        let mut clock = WallClock::default();
        g.bench_function("step", |b| {
            b.iter(|| model::step(&m, &mut s, &mut ws, Some(&tool), &mut clock))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
