//! The model step's contract: no allocation. A counting global allocator
//! (per thread, so the test harness's other threads do not count,
//! `tests/common/counting.rs`) sees every allocation, free and
//! reallocation made while steps and ticks run, with the tool in contact,
//! cutting, tearing and reconstructing.

#[path = "common/looped.rs"]
mod looped;
#[path = "common/strip.rs"]
mod strip;

use std::path::Path;

use grm::config;
use grm::layout;
use grm::model::{self, Model, State, Tool, WallClock, Workspace};

#[path = "common/counting.rs"]
mod counting;
use counting::{Counts, counts};
#[path = "common/tissue.rs"]
mod tissue;

/// cube-32 with its scene's parameters as `params` makes them, and the
/// scene's tool half a radius into its top face.
fn pressed_cube(
    params: impl Fn(model::Params) -> model::Params,
) -> (Model, State, Workspace, Tool) {
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let l = layout::build(&scene.grid, &scene.build_options());
    let m = Model::new(&l, &scene.materials, params(scene.params)).unwrap();
    let (s, ws) = (State::new(&m), Workspace::new(&m));
    let tool = Tool::at(
        scene.tool,
        [0.016, 0.016, 0.032 + scene.tool.radius() * 0.5],
    );
    (m, s, ws, tool)
}

#[test]
fn a_step_allocates_nothing() {
    let (m, mut s, mut ws, tool) = pressed_cube(|p| p);
    let mut clock = WallClock::default();
    counting::assert_the_counter_counts();
    let mut contacts = 0;
    let n = counts(|| {
        for _ in 0..200 {
            contacts += model::step(&m, &mut s, &mut ws, Some(&tool), &mut clock)
                .feedback
                .contacts;
        }
    });
    assert!(contacts > 0, "the tool touched the tissue");
    assert_eq!(n, Counts::NONE, "in 200 steps");
}

/// The implicit mode's iterations, with the volume term, allocate
/// nothing either.
/// The step across a pool of 3 threads (made before counting): waking
/// the helpers, the phases' shares, the per-chunk feedback — nothing
/// allocates, on the caller or on a helper (each counts its own, started
/// and read by a phase of the pool itself).
#[test]
fn a_step_on_a_pool_allocates_nothing_on_any_thread() {
    let (m, mut s, mut ws, tool) = pressed_cube(|p| p);
    let pool = std::sync::Arc::new(model::Pool::new(3));
    assert_eq!(pool.threads(), 3);
    ws.set_pool(pool.clone());
    let mut clock = WallClock::default();
    counting::assert_the_counter_counts();
    let mut contacts = 0;
    // Made before counting starts: the threads' counts go in it.
    let all = std::sync::Mutex::new(Vec::with_capacity(3));
    on_every_thread(&pool, &|| counting::start());
    for k in 0..200 {
        if k == 100 {
            // Long enough for the helpers to park: the next phase wakes
            // them.
            std::thread::sleep(model::SPIN * 3);
        }
        contacts += model::step(&m, &mut s, &mut ws, Some(&tool), &mut clock)
            .feedback
            .contacts;
    }
    on_every_thread(&pool, &|| {
        let n = counting::stop();
        all.lock().unwrap().push(n);
    });
    let all = all.into_inner().unwrap();
    assert_eq!(all.len(), 3);
    assert!(contacts > 0, "the tool touched the tissue");
    for (w, n) in all.into_iter().enumerate() {
        assert_eq!(n, Counts::NONE, "thread {w}, in 200 steps");
    }
}

/// Runs `f` once on each of `pool`'s threads, in one phase: a phase has
/// several shares per thread and any thread may take any of them, so a
/// thread's first share runs `f` and then holds it until every thread has
/// (a thread held so takes no second share before the others have taken
/// theirs). A thread knows its first share by a thread-local mark, which
/// allocates nothing.
fn on_every_thread(pool: &model::Pool, f: &(dyn Fn() + Sync)) {
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::SeqCst};
    thread_local! {
        static MARK: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
    }
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, SeqCst) + 1;
    let threads = pool.threads();
    let ran = AtomicUsize::new(0);
    pool.run(&|_, _| {
        if MARK.with(|m| m.replace(call)) == call {
            return;
        }
        f();
        ran.fetch_add(1, SeqCst);
        while ran.load(SeqCst) < threads {
            std::hint::spin_loop();
        }
    });
    assert_eq!(ran.into_inner(), threads, "every thread ran");
}

/// The implicit mode, 4 iterations at ρ 0.9, with the volume term.
fn implicit(p: model::Params) -> model::Params {
    model::Params {
        mode: model::Mode::Implicit {
            iterations: 4,
            rho: 0.9,
        },
        poisson: Some(0.45),
        ..p
    }
}

#[test]
fn an_implicit_step_allocates_nothing() {
    let (m, mut s, mut ws, tool) = pressed_cube(implicit);
    assert!(
        m.anisotropic_elements() > 0,
        "the isotropic-affine term has elements to work on"
    );
    let mut clock = WallClock::default();
    counting::assert_the_counter_counts();
    let (mut contacts, mut iterations) = (0, 0);
    let n = counts(|| {
        for _ in 0..50 {
            let r = model::step(&m, &mut s, &mut ws, Some(&tool), &mut clock);
            contacts += r.feedback.contacts;
            iterations += r.residual.iterations;
        }
    });
    assert!(contacts > 0, "the tool touched the tissue");
    assert_eq!(iterations, 50 * 4, "the implicit mode ran");
    assert_eq!(n, Counts::NONE, "in 50 steps");
}

/// The implicit mode's sweeps on a pool of 2 threads (the pool made
/// before counting), with the volume term and the tool: nothing
/// allocates on the caller or on the helper.
#[test]
fn an_implicit_step_on_a_pool_allocates_nothing_on_any_thread() {
    let (m, mut s, mut ws, tool) = pressed_cube(implicit);
    let pool = std::sync::Arc::new(model::Pool::new(2));
    assert_eq!(pool.threads(), 2);
    ws.set_pool(pool.clone());
    let mut clock = WallClock::default();
    counting::assert_the_counter_counts();
    let (mut contacts, mut iterations) = (0, 0);
    let all = std::sync::Mutex::new(Vec::with_capacity(2));
    on_every_thread(&pool, &|| counting::start());
    for k in 0..30 {
        if k == 15 {
            // Long enough for the helper to park: the next phase wakes it.
            std::thread::sleep(model::SPIN * 3);
        }
        let r = model::step(&m, &mut s, &mut ws, Some(&tool), &mut clock);
        contacts += r.feedback.contacts;
        iterations += r.residual.iterations;
    }
    on_every_thread(&pool, &|| {
        let n = counting::stop();
        all.lock().unwrap().push(n);
    });
    let all = all.into_inner().unwrap();
    assert_eq!(all.len(), 2);
    assert!(contacts > 0, "the tool touched the tissue");
    assert_eq!(iterations, 30 * 4, "the implicit mode ran");
    for (w, n) in all.into_iter().enumerate() {
        assert_eq!(n, Counts::NONE, "thread {w}, in 30 implicit steps");
    }
}

#[test]
fn ticks_that_cut_tear_and_reconstruct_allocate_nothing() {
    use grm::cut::ToolMode;
    for (scene, traj) in [
        ("configs/scenes/cube-32.ron", None),
        (
            "configs/scenes/strip.ron",
            Some("configs/trajectories/pull-strip.ron"),
        ),
    ] {
        let scene = config::load(Path::new(scene)).unwrap();
        let mut cut = tissue::Cut::of_scene(&scene);
        let traj =
            traj.map(|t| config::trajectory::load(Path::new(t), scene.grid.voxel_size()).unwrap());
        let dt = scene.params.timestep;
        // cube-32: a blade along y coming down through x = 16 voxels.
        let blade = model::ToolShape::Capsule {
            radius: 0.5e-3,
            half_length: 20e-3,
        };
        let f = std::f32::consts::FRAC_1_SQRT_2;
        let n = counts(|| {
            for i in 0..600 {
                let (tool, mode) = match &traj {
                    Some(t) => {
                        let (p, q) = grm::model::pose_parts(&t.pose_at(i as f64 * dt));
                        (
                            Tool {
                                shape: t.tool.unwrap(),
                                position: p,
                                orientation: q,
                            },
                            t.mode,
                        )
                    }
                    None => (
                        Tool {
                            shape: blade,
                            position: [0.016, 0.016, 0.034 - 0.00003 * i as f32],
                            orientation: [f, f, 0.0, 0.0],
                        },
                        ToolMode::Blade,
                    ),
                };
                cut.tick(Some((&tool, mode)));
            }
        });
        let t = cut.cutter().totals();
        assert!(t.separations > 0 && t.splits > 0 && t.ops > 0, "{t:?}");
        assert_eq!(n, Counts::NONE, "in 600 cutting ticks");
    }
}

/// Cutting ticks with the step on a pool of 2 threads: the deferred
/// vertices' summation and update and the ranges of their tiles (made
/// vertices from the first split on), the crossing vertices' update, the
/// tearing screen and the sweep on the pool allocate nothing, on the
/// caller or on the helper.
#[test]
fn ticks_that_cut_on_a_pool_allocate_nothing_on_any_thread() {
    use grm::cut::ToolMode;
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let mut cut = tissue::Cut::of_scene(&scene);
    let pool = std::sync::Arc::new(model::Pool::new(2));
    cut.pipeline.ws.set_pool(pool.clone());
    let blade = model::ToolShape::Capsule {
        radius: 0.5e-3,
        half_length: 20e-3,
    };
    let f = std::f32::consts::FRAC_1_SQRT_2;
    let tool = |i: usize| Tool {
        shape: blade,
        position: [0.016, 0.016, 0.034 - 0.00003 * i as f32],
        orientation: [f, f, 0.0, 0.0],
    };
    // Into the tissue before counting, so that the counted ticks have
    // made vertices to defer from their start.
    for i in 0..250 {
        cut.tick(Some((&tool(i), ToolMode::Blade)));
    }
    let made = cut.tissue.model.vertex_count();
    counting::assert_the_counter_counts();
    let all = std::sync::Mutex::new(Vec::with_capacity(2));
    on_every_thread(&pool, &|| counting::start());
    for i in 250..600 {
        cut.tick(Some((&tool(i), ToolMode::Blade)));
    }
    on_every_thread(&pool, &|| {
        let n = counting::stop();
        all.lock().unwrap().push(n);
    });
    let t = cut.cutter().totals();
    assert!(t.splits > 0 && t.ops > 0, "{t:?}");
    assert!(
        cut.tissue.model.vertex_count() > made,
        "vertices made while counting"
    );
    for (w, n) in all.into_inner().unwrap().into_iter().enumerate() {
        assert_eq!(n, Counts::NONE, "thread {w}, in 350 cutting ticks");
    }
}

#[test]
fn loop_ticks_allocate_nothing_on_either_clock() {
    use grm::rt::{ClockKind, Command, Sim, SimOptions, record};
    let mut scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    // On the real clock a loaded machine can leave no room in the budget
    // for refining; one operation per overloaded tick keeps the ticks
    // reconstructing whatever the timing (what is counted is allocation).
    scene.realtime.min_operations = 1;
    let traj = config::trajectory::load(
        Path::new("configs/trajectories/cut-cube-32.ron"),
        scene.grid.voxel_size(),
    )
    .unwrap();
    for (clock, ticks) in [(ClockKind::Virtual, 900), (ClockKind::Real, 150)] {
        let (mut sim, controls) = Sim::new(
            &scene,
            SimOptions {
                clock,
                trajectory: Some(std::sync::Arc::new(traj.clone())),
                ..SimOptions::default()
            },
        )
        .unwrap();
        // A recorder's channel (its writer is not needed to count).
        let (tx, rx) = crossbeam_channel::bounded::<record::Event>(record::EVENT_CAPACITY);
        sim.record_to(tx);
        let pose = grm::rt::Pose {
            tool: 0,
            seq: 0,
            position: [0.016, 0.016, 0.036],
            orientation: [
                std::f32::consts::FRAC_1_SQRT_2,
                std::f32::consts::FRAC_1_SQRT_2,
                0.0,
                0.0,
            ],
        };
        sim.restart_clock();
        let n = counts(|| {
            for i in 0..ticks {
                // Commands and poses arrive mid-run, as from other threads.
                match i {
                    40 => _ = controls.command(Command::Pause),
                    45 => _ = controls.command(Command::Resume),
                    50 => _ = controls.command(Command::Tool(Some(grm::cut::ToolMode::Blade))),
                    _ => {}
                }
                if clock == ClockKind::Real {
                    // No feeder thread here: the test sends the poses.
                    let z = 0.036 - 0.00016 * i as f32;
                    _ = controls.pose(grm::rt::Pose {
                        position: [0.016, 0.016, z],
                        ..pose
                    });
                }
                sim.tick().unwrap();
            }
        });
        let r = sim.report(grm::rt::Scheduling::default());
        assert!(
            r.separations > 0 && r.splits > 0 && r.reconstruction_ops > 0,
            "{clock:?}: the ticks cut and reconstructed: {r:#?}"
        );
        assert_eq!(r.record_dropped, 0);
        assert!(rx.len() as u64 > ticks, "every tick was recorded");
        assert_eq!(n, Counts::NONE, "{clock:?}: in {ticks} loop ticks");
    }
}

#[test]
fn ticks_publishing_to_shared_memory_allocate_nothing() {
    use grm::ipc::{self, msg};
    use grm::rt::ClockKind;
    let scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    let opts = looped::ipc_options("alloc", 2, 512);
    let (mut sim, _controls) = looped::sim_on(&scene, ClockKind::Virtual);
    let mut ports = ipc::Ports::new(&opts, &sim.tissue.model, &sim.tissue.topology).unwrap();
    // A tracker and a viewer attached before the ticks start.
    let node = ipc::node(&opts, "alloc-client").unwrap();
    let s_pose = ipc::services::pose(&node, &opts.prefix).unwrap();
    let s_fb = ipc::services::feedback(&node, &opts.prefix).unwrap();
    let pose = s_pose.publisher_builder().create().unwrap();
    let fb = s_fb.subscriber_builder().create().unwrap();
    let send = |z: f32| {
        pose.send_copy(msg::Pose {
            position: [0.016, 0.016, z],
            orientation: [1.0, 0.0, 0.0, 0.0],
            mode: msg::MODE_PUSH,
            ..msg::Pose::default()
        })
        .unwrap();
    };
    // A pose every tick: a tracker that is registered but silent for
    // 250 ms gets its connection nudged, which makes the loop's ports
    // connect again (and allocate) inside a tick — the warm-up ticks of a
    // debug build on a loaded machine can take that long.
    for _ in 0..5 {
        send(0.040);
        sim.tick_with(&mut ports).unwrap();
    }
    // A pass of cube-32 (its elements, then 32,768 voxels, 512 a tick)
    // is far from done after five ticks: it ends in the counted ones.
    let warm = ports.counts.topology_work;
    assert!(warm > 0 && warm < 5 * 576, "{warm}");
    // Only the ticks are counted (the tracker's sends are this thread's
    // too).
    let mut n = Counts::NONE;
    for i in 0..300 {
        send(0.040 - 0.00004 * i as f32);
        n += counts(|| {
            sim.tick_with(&mut ports).unwrap();
        });
    }
    let c = ports.finish(None).unwrap();
    let mut got = 0;
    while fb.receive().unwrap().is_some() {
        got += 1;
    }
    assert!(got > 0, "the feedback arrived");
    assert!(
        c.snapshots > 0 && c.poses >= 300 && c.published > 600,
        "{c:?}"
    );
    // The topology pass (512 voxels and 64 elements a tick) ended and
    // was published within the counted ticks.
    assert!(c.topologies >= 1, "{c:?}");
    assert!(c.topology_work >= 32 * 32 * 32, "{c:?}");
    assert_eq!(n, Counts::NONE, "in 300 ticks publishing to shared memory");
}

/// The tick-time histogram is the `hdrhistogram` crate's, with fixed
/// bounds: recording any value, the largest and past the top included,
/// must neither allocate nor resize (an auto-resizing one reallocates its
/// counts on the first value past its range).
#[test]
fn the_tick_histogram_records_without_allocating() {
    let mut h = grm::rt::stats::Histogram::new();
    let n = counts(|| {
        for k in 0..64 {
            h.record(1u64 << k);
            h.record((1u64 << k) - 1);
        }
        h.record(u64::MAX);
        for v in 0..100_000u64 {
            h.record(v * 7919);
        }
    });
    assert_eq!(n, Counts::NONE, "recording tick times");
    assert_eq!(h.count(), 128 + 1 + 100_000);
    assert_eq!(h.max(), u64::MAX);
}

/// Two tools at once (issue 17): a ball grasping a strip's free end and
/// pulling it, a capsule blade coming down across it, each its own
/// tracker over shared memory; every tick's work — two poses in, two
/// tools colliding, holding and cutting, a feedback sample per tool out —
/// allocates nothing.
#[test]
fn ticks_of_two_tools_publishing_to_shared_memory_allocate_nothing() {
    use grm::ipc::{self, msg};
    use grm::rt::ClockKind;
    let scene = strip::scene();
    let opts = looped::ipc_options("alloc-two", 0, 512);
    let (mut sim, _controls) = looped::sim_on(&scene, ClockKind::Virtual);
    let mut ports = ipc::Ports::new(&opts, &sim.tissue.model, &sim.tissue.topology).unwrap();
    let node = ipc::node(&opts, "alloc-two-client").unwrap();
    let s_pose = ipc::services::pose(&node, &opts.prefix).unwrap();
    let s_fb = ipc::services::feedback(&node, &opts.prefix).unwrap();
    let pose = s_pose.publisher_builder().create().unwrap();
    let fb = s_fb.subscriber_builder().create().unwrap();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let send = |i: u64| {
        let x = 0.028 + 0.003 * (i as f32 / 200.0).min(1.0);
        pose.send_copy(msg::Pose {
            seq: i,
            position: [x, 0.004, 0.002],
            orientation: [1.0, 0.0, 0.0, 0.0],
            tool_id: 0,
            ..msg::Pose::default()
        })
        .unwrap();
        let z = 0.009 - 0.021 * ((i as f32 - 300.0).max(0.0) / 400.0).min(1.0);
        pose.send_copy(msg::Pose {
            seq: i,
            position: [0.0125, 0.004, z],
            orientation: [h, h, 0.0, 0.0],
            tool_id: 1,
            ..msg::Pose::default()
        })
        .unwrap();
    };
    for i in 0..5 {
        send(i);
        sim.tick_with(&mut ports).unwrap();
    }
    let mut n = Counts::NONE;
    let mut ids = [0u64; 2];
    let mut blade_contacts = 0u64;
    for i in 5..800 {
        send(i);
        n += counts(|| {
            sim.tick_with(&mut ports).unwrap();
        });
        while let Some(s) = fb.receive().unwrap() {
            ids[s.tool_id as usize] += 1;
            if s.tool_id == 1 {
                blade_contacts += s.contacts as u64;
            }
            assert_eq!(s.tool, 1, "both tools took part: {:?}", *s);
        }
    }
    let c = ports.finish(None).unwrap();
    let r = sim.report(grm::rt::Scheduling::default());
    assert!(r.separations >= 32, "the blade cut the section: {r:#?}");
    assert_eq!(r.unknown_tool_poses, 0);
    assert!(c.poses >= 2 * 795, "{c:?}");
    // A sample per tool per tick, each with its id (the subscriber's
    // buffer may drop some, never mix them up).
    assert!(ids[0] > 0 && ids[1] > 0, "{ids:?}");
    assert!(blade_contacts > 0);
    assert_eq!(n, Counts::NONE, "in 795 two-tool ticks");
}
