//! A golden state hash: one shipped virtual-clock cutting run (cube-32
//! cut by the `cut-cube-32` scalpel, 1,500 ticks: the first row of the
//! `docs/realtime.md` virtual-clock table) must end in exactly this state.
//! Any change in behaviour — of the step, the planner, separation,
//! reconstruction — fails here instead of surprising a user whose
//! recordings stop replaying. A deliberate change updates the figures and
//! says why in its commit.
//!
//! The kernels differ in their last bits (fused multiply-adds round once),
//! and over a cut that changes which faces tear when: each kernel has its
//! own counts and hash (the AVX-512 one does the AVX2 one's arithmetic, so
//! they agree). Every kernel this processor can run is held to its own;
//! the portable one runs everywhere. The kernel is chosen per process, so
//! this file holds one test.

use std::path::Path;

use grm::config::{self, trajectory};
use grm::model::{Kernel, force_kernel};
use grm::rt::{ClockKind, Scheduling, Sim, SimOptions};

/// (misses, faces released, vertex splits, reconstruction operations,
/// elements at the end, state hash) for each kernel.
type Golden = (u64, u64, u64, u64, usize, &'static str);

fn golden(k: Kernel) -> Golden {
    match k {
        Kernel::Portable => (0, 538, 399, 1424, 8707, "c0c208eb629f5d24"),
        Kernel::Avx2Fma | Kernel::Avx512Vl => (0, 542, 377, 1477, 8748, "e3a3df862227ba43"),
    }
}

#[test]
fn the_cube_32_scalpel_run_ends_in_its_golden_state_on_every_kernel() {
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let traj = trajectory::load(
        Path::new("configs/trajectories/cut-cube-32.ron"),
        scene.grid.voxel_size(),
    )
    .unwrap();
    let mut ran = 0;
    for k in Kernel::ALL {
        if !force_kernel(Some(k)) {
            continue;
        }
        let (mut sim, _controls) = Sim::new(
            &scene,
            SimOptions {
                clock: ClockKind::Virtual,
                trajectory: Some(std::sync::Arc::new(traj.clone())),
                ..SimOptions::default()
            },
        )
        .unwrap();
        for _ in 0..1500 {
            sim.tick().expect("not stopped");
        }
        let r = sim.report(Scheduling::default());
        let (misses, faces, splits, ops, elements, hash) = golden(k);
        assert_eq!(r.elements_start, 7480);
        assert_eq!(
            (
                r.deadline_misses,
                r.separations,
                r.splits,
                r.reconstruction_ops,
                r.elements_end,
                r.state_hash.as_str()
            ),
            (misses, faces, splits, ops, elements, hash),
            "kernel {}",
            k.name()
        );
        ran += 1;
    }
    force_kernel(None);
    assert!(ran >= 1, "the portable kernel runs everywhere");
}
