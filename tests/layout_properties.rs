//! Property tests: random volumes — thin walls, single voxels, holes,
//! several components, several materials, odd and non-power-of-two grids,
//! every level cap — keep every layout invariant, and the LUT answers
//! agree with the element data.

use grm::layout::{self, BuildOptions, Layout};
use grm::volume::{EMPTY, Shape, VoxelGrid};
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Op {
    Add(Shape),
    Subtract(Shape),
    /// Tissue inside becomes material 1 or 2.
    Region(Shape, u8),
}

fn point(dims: [u32; 3]) -> impl Strategy<Value = [f64; 3]> {
    (
        0.0..dims[0] as f64,
        0.0..dims[1] as f64,
        0.0..dims[2] as f64,
    )
        .prop_map(|(x, y, z)| [x, y, z])
}

fn shape(dims: [u32; 3]) -> impl Strategy<Value = Shape> {
    let d = dims;
    prop_oneof![
        // A box, possibly a one-voxel-thin wall or a single voxel.
        (point(d), 0u32..3, 0.5f64..8.0, 0.5f64..8.0).prop_map(|(p, thin, a, b)| {
            let mut size = [a, b, a.max(b)];
            size[thin as usize] = 0.9;
            let min = p.map(|x| x.floor() + 0.05);
            Shape::Box {
                min,
                max: [0, 1, 2].map(|i| min[i] + size[i]),
            }
        }),
        point(d).prop_map(|p| {
            let c = p.map(|x| x.floor() + 0.5);
            Shape::Box {
                min: c.map(|x| x - 0.1),
                max: c.map(|x| x + 0.1),
            }
        }),
        (point(d), 0.4f64..9.0).prop_map(|(center, radius)| Shape::Sphere { center, radius }),
        (point(d), point(d), 0.4f64..4.0).prop_filter_map("distinct ends", |(a, b, radius)| {
            (a != b).then_some(Shape::Capsule { a, b, radius })
        }),
        (point(d), point(d), 0.4f64..4.0).prop_filter_map("distinct ends", |(a, b, radius)| {
            (a != b).then_some(Shape::Cylinder { a, b, radius })
        }),
    ]
}

fn volume() -> impl Strategy<Value = (VoxelGrid, u8)> {
    (1u32..=20, 1u32..=20, 1u32..=20, any::<bool>())
        .prop_flat_map(|(x, y, z, full)| {
            let dims = [x, y, z];
            let op = prop_oneof![
                3 => shape(dims).prop_map(Op::Add),
                2 => shape(dims).prop_map(Op::Subtract),
                1 => (shape(dims), 1u8..=2).prop_map(|(s, m)| Op::Region(s, m)),
            ];
            let deepest = grm::layout::deepest_level(dims);
            (
                Just(dims),
                Just(full),
                prop::collection::vec(op, 0..7),
                0..=deepest,
            )
        })
        .prop_map(|(dims, full, ops, max_level)| {
            let mut g = if full {
                VoxelGrid::full(dims, 1e-3)
            } else {
                VoxelGrid::new(dims, 1e-3)
            };
            for op in &ops {
                match op {
                    Op::Add(s) => g.paint(s, |_| 1),
                    Op::Subtract(s) => g.paint(s, |_| EMPTY),
                    Op::Region(s, m) => g.paint(s, |c| if c == EMPTY { EMPTY } else { m + 1 }),
                }
            }
            (g, max_level)
        })
}

fn options(max_level: u8) -> BuildOptions {
    BuildOptions {
        densities: vec![1000.0, 1100.0, 900.0],
        ..BuildOptions::plain(max_level)
    }
}

/// The LUT's answers agree with the element data: every voxel's element
/// holds it; the vertices at a point are consecutive, the first the
/// LUT's; the elements at a point are exactly those that list a vertex
/// there, each one vertex.
fn lut_agrees(l: &Layout, g: &VoxelGrid) -> Result<(), TestCaseError> {
    let [nx, ny, nz] = g.dims();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let p = [i, j, k];
                let tissue = g.occupied([i as i64, j as i64, k as i64]);
                let e = l.element_at(p);
                prop_assert_eq!(e.is_some(), tissue, "voxel {:?}", p);
                if let Some(e) = e {
                    prop_assert!(l.contains(e, p));
                }
            }
        }
    }
    let mut listing: Vec<Vec<u32>> = vec![Vec::new(); l.vertex_count()];
    for e in 0..l.element_count() as u32 {
        for &v in l.vertices(e) {
            listing[v as usize].push(e);
        }
    }
    for v in 0..l.vertex_count() as u32 {
        let p = l.position(v);
        let here = l.vertices_at(p);
        prop_assert!(here.contains(&v), "vertex {} at {:?}: {:?}", v, p, here);
        prop_assert_eq!(l.lut().vertex_at(p), Some(here.start));
        prop_assert!(!listing[v as usize].is_empty(), "vertex {} unused", v);
        if here.start != v {
            continue;
        }
        let mut expect: Vec<u32> = here.flat_map(|w| listing[w as usize].clone()).collect();
        let mut got = l.elements_at_vertex(p).as_slice().to_vec();
        got.sort_unstable();
        expect.sort_unstable();
        prop_assert_eq!(got, expect, "point {:?}", p);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn every_invariant_holds_on_random_volumes((grid, max_level) in volume()) {
        let opts = options(max_level);
        let l = layout::build(&grid, &opts);
        let inv = layout::validate(&l, &grid, &opts.densities);
        prop_assert!(inv.all(), "{:?} (dims {:?}, L {})", inv, grid.dims(), max_level);
        let held: u64 = (0..l.element_count() as u32).map(|e| l.element_voxels(e)).sum();
        prop_assert_eq!(held, grid.occupied_count() as u64);
        prop_assert!(l.element_count() <= grid.occupied_count());
        lut_agrees(&l, &grid)?;
    }

    #[test]
    fn the_voxel_model_is_one_element_per_voxel((grid, max_level) in volume()) {
        let opts = options(max_level);
        let v = layout::build_voxel_model(&grid, &opts);
        prop_assert_eq!(v.element_count(), grid.occupied_count());
        prop_assert!((0..v.element_count() as u32).all(|e| v.level(e) == 0 && v.vertices(e).len() == 8));
        prop_assert!(layout::validate(&v, &grid, &opts.densities).all());
    }
}
