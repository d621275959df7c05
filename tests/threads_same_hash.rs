//! Issue 16: the step runs on every core, and its results do not depend
//! on how many. The golden run (cube-32 cut by the `cut-cube-32` scalpel,
//! 1,500 ticks on the virtual clock) on 1, 2 and 3 threads ends in the
//! same state, bit for bit, with the same faces, splits, operations,
//! elements and deadline misses: the virtual clock charges work counts,
//! which the thread count does not change, and the step sums in a fixed
//! order on any number of threads (a per-vertex gather over a fixed
//! incidence list; the tool's feedback per fixed chunk of tiles, the
//! chunks in order). A phase that split a sum by worker, or let a worker
//! read another's half-written piece, would fail here.

use std::path::Path;

#[path = "common/scalpel.rs"]
#[allow(dead_code)] // the every-kernel run is the golden test's
mod scalpel;

use grm::config;

#[test]
fn the_scalpel_run_ends_in_the_same_state_on_1_2_and_3_threads() {
    let mut scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let traj = scalpel::scalpel(&scene);
    let mut got = Vec::new();
    for threads in [1, 2, 3] {
        scene.realtime.threads = threads;
        let r = scalpel::cut(&scene, &traj);
        assert_eq!(r.threads, threads, "the report says the threads used");
        got.push((
            r.deadline_misses,
            r.separations,
            r.splits,
            r.reconstruction_ops,
            r.elements_end,
            r.state_hash,
        ));
    }
    assert!(got[0].1 > 0, "the scalpel cut: {:?}", got[0]);
    assert_eq!(got[1], got[0], "2 threads against 1");
    assert_eq!(got[2], got[0], "3 threads against 1");
}

/// The implicit mode's sweeps run on the pool too: a block of GRM
/// elements (coarse ones with the isotropic-affine term among them; nine
/// tiles of 16 voxels, so nine of the sweep's fixed chunks), the
/// volume term on (ν 0.45), pressed by a ball going down, for `steps`
/// steps on `threads`. Its state hash, and each step's feedback and
/// residual as bits.
fn implicit_pressed(threads: usize, steps: usize, depth: f32) -> (u64, Vec<[u64; 8]>, u32) {
    use grm::layout::{self, Anchor, BuildOptions};
    use grm::model::{
        self, Damping, Material, Mode, Model, Params, Pool, State, Tool, ToolShape, WallClock,
        Workspace,
    };
    let grid = grm::volume::VoxelGrid::full([48, 48, 12], 1e-3);
    let mut opts = BuildOptions::plain(2);
    opts.densities = vec![1000.0];
    opts.anchors = vec![Anchor::HalfSpace {
        point: [0.0, 0.0, 1.0],
        normal: [0.0, 0.0, 1.0],
    }];
    let l = layout::build(&grid, &opts);
    let mat = Material {
        youngs_modulus: 5_000.0,
        poisson: 0.45,
        density: 1000.0,
        damping: Damping::from_rate(50.0),
        failure_stress: f64::MAX,
    };
    let params = Params {
        mode: Mode::Implicit {
            iterations: 4,
            rho: 0.9,
        },
        gravity: [0.0, 0.0, -9.81],
        ..Params::default()
    };
    let m = Model::new(&l, &[mat], params).unwrap();
    assert!(m.anisotropic_elements() > 0, "coarse elements to work on");
    let (mut s, mut ws) = (State::new(&m), Workspace::new(&m));
    ws.set_pool(std::sync::Arc::new(Pool::new(threads)));
    assert_eq!(ws.pool().threads(), threads);
    let mut out = Vec::new();
    let mut contacts = 0;
    for k in 0..steps {
        let z = 0.012 + 3e-3 - depth * k as f32 / steps as f32;
        let tool = Tool::at(ToolShape::Sphere { radius: 3e-3 }, [24e-3, 24e-3, z]);
        let r = model::step(&m, &mut s, &mut ws, Some(&tool), &mut WallClock::default());
        contacts += r.feedback.contacts;
        let f = r.feedback;
        out.push([
            f.force[0].to_bits(),
            f.force[1].to_bits(),
            f.force[2].to_bits(),
            f.torque[0].to_bits(),
            f.torque[1].to_bits(),
            f.torque[2].to_bits(),
            r.residual.first.to_bits() as u64,
            r.residual.last.to_bits() as u64,
        ]);
    }
    (s.hash(&m), out, contacts)
}

#[test]
fn an_implicit_run_pressed_with_the_volume_term_is_the_same_on_1_2_and_3_threads() {
    let one = implicit_pressed(1, 60, 2e-3);
    assert!(one.2 > 100, "the ball presses ({} contacts)", one.2);
    let last = one.1.last().unwrap();
    assert!(
        f64::from_bits(last[2]) > 1e-4,
        "the ball feels the block: {} N up",
        f64::from_bits(last[2])
    );
    assert_eq!(implicit_pressed(2, 60, 2e-3), one, "2 threads against 1");
    assert_eq!(implicit_pressed(3, 60, 2e-3), one, "3 threads against 1");
    // A different input ends elsewhere: the comparison can fail.
    let other = implicit_pressed(2, 60, 1.9e-3);
    assert_ne!(other.0, one.0, "a shallower press, the same hash");
    assert_ne!(other.1, one.1, "a shallower press, the same feedback");
}
