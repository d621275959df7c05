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
//!
//! Re-pinned for materials in SI units (issue 15): cube-32 is now the
//! library's vessel wall (0.5 MPa, failure stress 450 kPa, ζ 0.05 at
//! 10 Hz, 1060 kg/m³) instead of 500 N/m (3 MPa at 1 mm), 1 N faces
//! (1 MPa) and 5 1/s: softer, weaker tissue tears more under the blade.
//! The old figures (portable 538 faces, 399 splits, 1,424 operations,
//! 8,707 elements, `c0c208eb629f5d24`; AVX2/AVX-512 542, 377, 1,477,
//! 8,748, `e3a3df862227ba43`) are what the old material written in SI
//! still gives, to the bit (`tests/issue_15_materials_in_si.rs`).
//!
//! Re-pinned when made batches began to reuse every vacated lane (issue
//! 16): the elements' arithmetic is unchanged, but the cost table charges
//! phase (a) per batch lane, and fewer made batches make a cutting tick
//! cheaper on the virtual clock, so the planner does more in it. Before:
//! portable 590 faces, 410 splits, 1,918 operations, 8,864 elements,
//! `0990a9f083818789`; AVX2/AVX-512 768, 596, 2,017, 8,908,
//! `5e6e56919293a3f5` (`docs/realtime.md`, "The virtual clock").
//!
//! Re-pinned when the blade's sweep began to examine only the voxels
//! whose deformed centres come within a voxel of the swept quad (issue
//! 16): it finds the same faces in the same order (with the cost table's
//! `blade_ns` at 0 every shipped run ends in the same state before and
//! after), but the cost table charges `blade_ns` per voxel examined, so a
//! sweeping tick is cheaper on the virtual clock and the planner does
//! more in it. Before: portable 577 faces, 390 splits, 1,960 operations,
//! 8,868 elements, `da4052262b27ab20`; AVX2/AVX-512 767, 594, 1,987,
//! 8,910, `29bc6834a9ba2ebb`.

use std::path::Path;

#[path = "common/scalpel.rs"]
mod scalpel;

use grm::config;
use grm::model::Kernel;

/// (misses, faces released, vertex splits, reconstruction operations,
/// elements at the end, state hash) for each kernel.
type Golden = (u64, u64, u64, u64, usize, &'static str);

fn golden(k: Kernel) -> Golden {
    match k {
        Kernel::Portable => (0, 552, 351, 1919, 8835, "0f4e189b77efb54b"),
        Kernel::Avx2Fma | Kernel::Avx512Vl => (0, 756, 577, 2030, 8910, "e5db9ba064db0a11"),
    }
}

#[test]
fn the_cube_32_scalpel_run_ends_in_its_golden_state_on_every_kernel() {
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let (mut got, mut want) = (Vec::new(), Vec::new());
    for (k, r) in scalpel::on_every_kernel(&scene) {
        assert_eq!(r.elements_start, 7480);
        // Every kernel's figures in one message when any differs.
        got.push((
            k.name(),
            r.deadline_misses,
            r.separations,
            r.splits,
            r.reconstruction_ops,
            r.elements_end,
            r.state_hash,
        ));
        let (misses, faces, splits, ops, elements, hash) = golden(k);
        want.push((
            k.name(),
            misses,
            faces,
            splits,
            ops,
            elements,
            hash.to_string(),
        ));
    }
    assert_eq!(got, want);
}
