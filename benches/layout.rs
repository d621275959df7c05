//! Layout build time: the shipped cube-64 and sphere-64 scenes and the
//! embedded organ. `cargo bench --bench layout`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use grm::config;
use grm::layout;

fn build(c: &mut Criterion) {
    let scenes = [
        config::load(Path::new("configs/scenes/cube-64.ron")).unwrap(),
        config::load(Path::new("configs/scenes/sphere-64.ron")).unwrap(),
        config::default_scene(),
    ];
    let mut g = c.benchmark_group("layout_build");
    for scene in &scenes {
        let opts = scene.build_options();
        g.bench_function(&scene.name, |b| {
            b.iter(|| layout::build(&scene.grid, &opts))
        });
    }
    g.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
