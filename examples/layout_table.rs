//! Prints the layout tables of `docs/layout.md`: cubes and balls of side
//! (diameter) n = 16 … 256, elements against the paper's 8n², per level,
//! with build time and peak memory of the layout.
//!
//! ```text
//! cargo run --release --example layout_table
//! ```

use std::time::Instant;

use grm::layout::deepest_level;
use grm::layout::{self, BuildOptions, Layout};
use grm::volume::VoxelGrid;

fn row(name: &str, n: u32, grid: &VoxelGrid) {
    let opts = BuildOptions::plain(deepest_level(grid.dims()));
    // Best of three: the first run also pays for page faults.
    let mut best = f64::INFINITY;
    let mut l: Option<Layout> = None;
    for _ in 0..3 {
        let t = Instant::now();
        let built = layout::build(grid, &opts);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        l = Some(built);
    }
    let l = l.unwrap();
    let ok = layout::validate(&l, grid, &opts.densities).all();
    let mut per_level = vec![0usize; l.max_level() as usize + 1];
    for e in 0..l.element_count() as u32 {
        per_level[l.level(e) as usize] += 1;
    }
    while per_level.len() > 1 && per_level.last() == Some(&0) {
        per_level.pop();
    }
    let e = l.element_count();
    let bound = 8.0 * (n as f64).powi(2);
    println!(
        "| {name} | {n} | {} | {e} | {:.3} | {:.4} | {} | {} | {best:.1} | {} |",
        grid.occupied_count(),
        e as f64 / bound,
        e as f64 / grid.occupied_count() as f64,
        l.vertex_count(),
        per_level
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(" / "),
        if ok { "all hold" } else { "FAILED" },
    );
}

fn main() {
    println!(
        "| volume | n | voxels | elements | elements / 8n² | elements / voxels | vertices | per level (0, 1, …) | build ms (best of 3) | invariants |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for n in [16u32, 32, 64, 128, 256] {
        row("cube", n, &VoxelGrid::full([n; 3], 1e-3));
    }
    for n in [16u32, 32, 64, 128, 256] {
        row("ball", n, &VoxelGrid::ball(n, 1e-3));
    }
}
