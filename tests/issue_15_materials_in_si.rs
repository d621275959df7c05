//! Issue 15: materials in physical units. What these tests caught or
//! hold: the SI keys reproduce the old per-element run to the bit (the
//! energy rule's `k = E h / 6`, the face tear force `σ_f h²`, and the
//! damping rate `4π ζ f_ref`), the old keys are refused with their
//! replacement and conversion, a library name that does not exist lists
//! the library, and per-key overrides patch a library entry.

use std::path::Path;

#[path = "common/scalpel.rs"]
mod scalpel;

use grm::config::{self, ConfigError, Scene};
use grm::model::Kernel;

/// `configs/scenes/cube-32.ron` as it was before materials in SI units,
/// its material given in SI instead: 500 N/m at 1 mm is 3 MPa; 5 1/s is
/// ζ = 0.1 at 5 / (0.4π) Hz; 1 N over a 1 mm face is 1 MPa.
const CUBE_32_SI: &str = r#"Scene(
    volume: (
        voxel_size: 0.001,
        dims: (32, 32, 32),
        shapes: [Add(Box(min: (0, 0, 0), max: (32, 32, 32)))],
    ),
    material: (youngs_modulus_pa: 3e6, poisson: 0.0, density_kg_m3: 1000.0,
               damping_ratio: 0.1, damping_ref_hz: 3.9788735772973833,
               failure_stress_pa: 1e6),
    anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
)
"#;

/// The cube-32 scalpel run's (faces, splits, operations, elements, hash)
/// per kernel with `material: (stiffness: 500.0, damping: 5.0, density:
/// 1000.0, separation_threshold: 1.0)`, as `tests/golden_state_hash.rs`
/// pinned them before materials in SI units, then re-pinned with it when
/// made batches began to reuse every vacated lane (a cheaper tick on the
/// virtual clock once the cut has made elements; the arithmetic is the
/// same). Before that the figures were portable (538, 399, 1424, 8707,
/// `c0c208eb629f5d24`) and AVX2/AVX-512 (542, 377, 1477, 8748,
/// `e3a3df862227ba43`), which the old keys gave to the bit. Re-pinned
/// again when the blade's sweep began to examine only the voxels near it
/// (issue 16: the same faces found, but a sweeping tick is cheaper on the
/// virtual clock, which charges `blade_ns` per voxel examined); before:
/// portable (553, 398, 1461, 8749, `f3963b969f1c3f98`), AVX2/AVX-512 (556,
/// 368, 1486, 8783, `25297fb56f5147a3`).
fn old_keys_golden(k: Kernel) -> (u64, u64, u64, usize, &'static str) {
    match k {
        Kernel::Portable => (590, 399, 1660, 8884, "7e3b957a375a85d1"),
        Kernel::Avx2Fma | Kernel::Avx512Vl => (621, 401, 1735, 8964, "673127dc1c9baf02"),
    }
}

fn parse(src: &str) -> Result<Scene, ConfigError> {
    config::parse(src, Path::new("scene.ron"), None)
}

#[test]
fn three_megapascals_at_one_millimetre_replays_the_old_500_n_per_m_run_to_the_bit() {
    let scene = parse(CUBE_32_SI).unwrap();
    for (k, r) in scalpel::on_every_kernel(&scene) {
        assert_eq!(
            (
                r.separations,
                r.splits,
                r.reconstruction_ops,
                r.elements_end,
                r.state_hash.as_str()
            ),
            old_keys_golden(k),
            "kernel {}",
            k.name()
        );
    }
}

fn refused(material: &str) -> String {
    let src = CUBE_32_SI.replace(
        "material: (youngs_modulus_pa: 3e6,",
        &format!("material: ({material}, youngs_modulus_pa: 3e6,"),
    );
    let e = parse(&src).expect_err("an old key is refused");
    let at = e.location().expect("located");
    assert_eq!(at.line, 7, "{e}");
    e.to_string()
}

#[test]
fn each_old_key_is_refused_with_its_replacement_and_conversion() {
    let e = refused("stiffness: 500.0");
    assert!(e.contains("material.stiffness"), "{e}");
    assert!(e.contains("youngs_modulus_pa"), "{e}");
    assert!(
        e.contains("at this scene's 1 mm voxels 500 N/m was 3e6 Pa"),
        "{e}"
    );

    let e = refused("separation_threshold: 2.0");
    assert!(e.contains("failure_stress_pa"), "{e}");
    assert!(e.contains("2 N was 2e6 Pa"), "{e}");

    let e = refused("damping: 5.0");
    assert!(e.contains("damping_ratio"), "{e}");
    assert!(e.contains("damping_ref_hz"), "{e}");

    let e = refused("density: 1000.0");
    assert!(e.contains("density_kg_m3: 1000"), "{e}");
}

#[test]
fn a_library_name_that_does_not_exist_lists_the_names() {
    let src = CUBE_32_SI.replace("youngs_modulus_pa: 3e6,", "material: \"livr\",");
    let e = parse(&src).expect_err("no such material").to_string();
    assert!(e.contains("material.material"), "{e}");
    assert!(e.contains("\"livr\""), "{e}");
    for name in ["fat", "kidney", "liver", "muscle", "skin", "vessel_wall"] {
        assert!(e.contains(name), "{e}");
    }
}

fn library(name: &str) -> grm::model::Material {
    config::library()
        .unwrap()
        .into_iter()
        .find(|(n, _, _)| n == name)
        .unwrap()
        .1
}

#[test]
fn a_library_entry_with_overrides_keeps_every_key_it_does_not_override() {
    let src = r#"Scene(
    volume: (voxel_size: 0.002, dims: (8, 8, 8), shapes: [Add(Box(min: (0, 0, 0), max: (8, 8, 8)))]),
    material: (material: "kidney", youngs_modulus_pa: 7000.0),
    regions: [(shape: Box(min: (0, 0, 0), max: (4, 8, 8)), material: (damping_ratio: 0.3))],
    materials: { "wall": (material: "vessel_wall", failure_stress_pa: 1e6) },
)
"#;
    let s = parse(src).unwrap();
    let kidney = library("kidney");
    let scene = s.materials[0];
    assert_eq!(scene.youngs_modulus, 7000.0);
    assert_eq!(
        (
            scene.poisson,
            scene.density,
            scene.damping,
            scene.failure_stress
        ),
        (
            kidney.poisson,
            kidney.density,
            kidney.damping,
            kidney.failure_stress
        )
    );
    // A region without a library name patches the scene's material.
    let region = s.materials[1];
    assert_eq!(region.damping.ratio, 0.3);
    assert_eq!(region.youngs_modulus, 7000.0);
    // A named material starts from its own library entry.
    let wall = s.materials[2];
    let vessel = library("vessel_wall");
    assert_eq!(wall.failure_stress, 1e6);
    assert_eq!(wall.youngs_modulus, vessel.youngs_modulus);
}

#[test]
fn a_scene_that_names_no_material_is_liver() {
    let src = r#"Scene(volume: (voxel_size: 0.001, dims: (4, 4, 4), shapes: [Add(Box(min: (0, 0, 0), max: (4, 4, 4)))]))"#;
    assert_eq!(parse(src).unwrap().materials[0], library("liver"));
}

#[test]
fn an_override_out_of_range_is_refused_at_its_key() {
    let src = CUBE_32_SI.replace("poisson: 0.0", "poisson: 0.5");
    let e = parse(&src).expect_err("ν 0.5 is out of range").to_string();
    assert!(e.contains("material.poisson"), "{e}");
    assert!(e.contains("[0, 0.49]"), "{e}");
}

#[test]
fn the_library_has_six_tissues_each_with_its_source() {
    let lib = config::library().unwrap();
    let names: Vec<&str> = lib.iter().map(|(n, _, _)| n.as_str()).collect();
    assert_eq!(
        names,
        ["fat", "kidney", "liver", "muscle", "skin", "vessel_wall"]
    );
    for (name, m, source) in &lib {
        assert!(source.contains("E:"), "{name}: {source}");
        assert!(m.poisson <= 0.49 && m.youngs_modulus < 1e7, "{name}");
    }
}

#[test]
fn every_shipped_scene_and_the_demo_name_a_library_material() {
    let mut n = 0;
    for entry in std::fs::read_dir("configs/scenes").unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("material: \""),
            "{} names no library material",
            path.display()
        );
        config::load(&path).unwrap();
        n += 1;
    }
    assert!(n >= 9);
    assert!(config::DEMO_SCENE.contains("material: \""));
}
