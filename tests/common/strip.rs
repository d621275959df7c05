//! The two-tool strip: 32 × 8 × 4 mm of fat (1 mm voxels) held at
//! x ≤ 2 mm, without gravity and without tearing (only the blade
//! separates); tool 0 a ball of 3 mm grasping, tool 1 a capsule blade
//! (radius 0.3 mm, 16 mm long). Shared by `tests/two_tools.rs` and the
//! two-tool case of `tests/step_allocates_nothing.rs`.

#![allow(dead_code)] // each test crate uses its own part

use std::path::Path;

use grm::config;

pub const SCENE: &str = "Scene(
    volume: (voxel_size: 0.001, dims: (32, 8, 4),
             shapes: [Add(Box(min: (0, 0, 0), max: (32, 8, 4)))]),
    material: (material: \"fat\"),
    anchors: [Box(min: (0, 0, 0), max: (2, 8, 4))],
    model: (gravity: (0, 0, 0)),
    cutting: (tearing: false),
    tools: [
        (shape: Sphere(radius: 3), mode: Grasp),
        (shape: Capsule(radius: 0.3, half_length: 8), mode: Blade),
    ],
)";

pub fn scene() -> config::Scene {
    config::parse(SCENE, Path::new("two-tools-strip.ron"), None).unwrap()
}
