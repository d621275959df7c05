//! Running out of reserved room inside the real-time loop. A scene whose
//! topology capacity is barely more than its layout is cut through on
//! the virtual clock until the room runs out. What this catches: a
//! topology change that reallocates (or frees) when its reserved room is
//! used up instead of reporting it, and a loop that stops or fails when
//! it is. The loop must keep ticking, report the capacity event, and
//! allocate, free and reallocate nothing in any counted tick.

use std::path::Path;

use grm::config;
use grm::cut::CapacityEvent;
use grm::rt::{ClockKind, Scheduling, Sim, SimOptions};

#[path = "common/counting.rs"]
mod counting;
use counting::{Counts, counts};

const TICKS: u64 = 900;

/// The cut-cube-32 scalpel run with room for `elements` and `vertices`
/// times the layout's counts: what it allocated in its ticks, and its
/// report.
fn cut_cube_32(elements: f64, vertices: f64) -> (Counts, grm::rt::Report, Option<CapacityEvent>) {
    let mut scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    scene.capacity.elements = elements;
    scene.capacity.vertices = vertices;
    let traj = config::trajectory::load(
        Path::new("configs/trajectories/cut-cube-32.ron"),
        scene.grid.voxel_size(),
    )
    .unwrap();
    let (mut sim, _controls) = Sim::new(
        &scene,
        SimOptions {
            clock: ClockKind::Virtual,
            trajectory: Some(std::sync::Arc::new(traj)),
            ..SimOptions::default()
        },
    )
    .unwrap();
    let n = counts(|| {
        for _ in 0..TICKS {
            sim.tick().unwrap();
        }
    });
    let first = sim.cutter().totals().first_full;
    (n, sim.report(Scheduling::default()), first)
}

#[test]
fn the_loop_runs_out_of_topology_room_and_keeps_ticking_without_allocating() {
    use grm::model::Full;
    counting::assert_the_counter_counts();
    // Room for a tenth more elements than the layout has, or a tenth
    // more vertices: the blade gets some way in first. (A fifth more
    // elements lasted until tick 855 once made batches reused their
    // vacated lanes.)
    let mut cut = 0;
    for (elements, vertices, full) in [(1.1, 2.0, Full::Elements), (2.0, 1.1, Full::Vertices)] {
        let (n, r, first) = cut_cube_32(elements, vertices);
        let what = format!("room × ({elements}, {vertices})");
        let first = first.unwrap_or_else(|| panic!("{what}: the room ran out"));
        assert_eq!(first.full, full, "{what}");
        assert!(r.capacity_events > 0, "{what}: {r:#?}");
        assert!(
            r.separations > 0 && r.splits > 0 && r.reconstruction_ops > 0,
            "{what}: it cut and reconstructed before the room ran out: {r:#?}"
        );
        assert!(
            first.tick > 0 && first.tick + 100 < TICKS,
            "{what}: the room ran out mid-run (tick {}), with ticks after it",
            first.tick
        );
        assert_eq!(r.ticks, TICKS, "{what}: the loop kept ticking");
        assert_eq!(
            n,
            Counts::NONE,
            "{what}: in {TICKS} ticks that ran out of room"
        );
        cut = cut.max(r.separations);
    }
    // The same run with the default room: no event, and further cutting,
    // so the events above came from the room and stopped the cutting.
    let (n, r, first) = cut_cube_32(2.0, 2.0);
    assert_eq!((r.capacity_events, first), (0, None), "{r:#?}");
    assert!(r.separations > cut, "{} vs {cut}", r.separations);
    assert_eq!(n, Counts::NONE, "in {TICKS} ticks with room enough");
}

/// Where the reserved room itself is what runs out: the model's new
/// vertices are taken until there is none left, and the next one is
/// refused, with nothing allocated and nothing changed.
#[test]
fn new_vertices_past_the_reserved_room_are_refused_without_allocating() {
    use grm::layout;
    use grm::model::{Full, Model, State};
    let mut scene = config::load(Path::new("configs/scenes/cube-32.ron")).unwrap();
    scene.capacity.vertices = 1.05;
    let l = layout::build(&scene.grid, &scene.build_options());
    let mut m = Model::new(&l, &scene.materials, scene.params).unwrap();
    let mut s = State::new(&m);
    let room = m.vertex_capacity() - m.vertex_count();
    assert!(room > 0, "the scene reserves some room");
    let mut made = 0;
    let mut refused = None;
    let n = counts(|| {
        for _ in 0..room + 10 {
            match m.add_vertex(&mut s, [1, 2, 3], [0.0; 3], [0.0; 3]) {
                Ok(_) => made += 1,
                Err(full) => {
                    refused = Some(full);
                    break;
                }
            }
        }
    });
    assert_eq!((made, refused), (room, Some(Full::Vertices)));
    assert_eq!(m.vertex_count(), m.vertex_capacity());
    assert_eq!(
        m.add_vertex(&mut s, [1, 2, 3], [0.0; 3], [0.0; 3]),
        Err(Full::Vertices)
    );
    assert_eq!(m.vertex_count(), m.vertex_capacity(), "nothing changed");
    assert_eq!(n, Counts::NONE, "in {room} new vertices and a refused one");
}
