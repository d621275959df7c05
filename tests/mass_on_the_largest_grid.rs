//! Issue 13: `grm inspect` said "mass FAILED" on a 1024×1024×64 grid at
//! 1 mm (and a 406³ label file at 1.5 mm) whose masses were right: the
//! check compared a plain sum of 67 M voxel masses at a 1e-9 relative
//! tolerance, below that sum's own rounding. The check now sums
//! compensated, with a tolerance derived from the arithmetic; here it is
//! held on the largest grid a scene may have.

use grm::layout::{self, BuildOptions};
use grm::volume::{MAX_VOXELS, VoxelGrid};

#[test]
fn the_mass_invariant_holds_on_the_largest_grid_accepted() {
    let dims = [1024, 1024, 64];
    assert_eq!(dims.iter().map(|&d| d as u64).product::<u64>(), MAX_VOXELS);
    let grid = VoxelGrid::full(dims, 1e-3);
    let opts = BuildOptions::plain(grm::layout::deepest_level(dims));
    let l = layout::build(&grid, &opts);
    let err = layout::mass_error(&l, &grid, &opts.densities);
    let tol = layout::mass_tolerance(&l);
    // The old plain sum was off by more than 1e-9 here; the compensated
    // one is far inside the derived tolerance, which stays far below any
    // real loss (a vertex of 2^26 would be 1.5e-8 of the mass).
    assert!(
        err <= tol,
        "mass error {err:.3e} over its tolerance {tol:.3e}"
    );
    assert!(tol < 1e-11, "tolerance {tol:.3e}");
}
