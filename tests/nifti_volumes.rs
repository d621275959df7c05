//! Label volumes from NIfTI-1 files (`.nii` and `.nii.gz`), written here
//! byte by byte so the test depends on the format, not on a writer.

use std::io::Write;
use std::path::{Path, PathBuf};

use grm::config::{self, ConfigError};
use grm::layout::{self, BuildOptions};

/// A NIfTI-1 single-file image of u8 labels, `label(x, y, z)`.
fn nifti_bytes(
    dims: [u16; 3],
    pixdim_mm: [f32; 3],
    label: impl Fn(u16, u16, u16) -> u8,
) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [
        3,
        dims[0] as i16,
        dims[1] as i16,
        dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dim.iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes()); // datatype: unsigned char
    h[72..74].copy_from_slice(&8i16.to_le_bytes()); // bitpix
    let pixdim = [
        1.0f32,
        pixdim_mm[0],
        pixdim_mm[1],
        pixdim_mm[2],
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    for (i, p) in pixdim.iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    h[112..116].copy_from_slice(&1f32.to_le_bytes()); // scl_slope
    h[123] = 2; // xyzt_units: millimetres
    h[344..348].copy_from_slice(b"n+1\0");
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                h.push(label(x, y, z));
            }
        }
    }
    h
}

/// Labels of a 12×10×8 volume: 1 everywhere but a 4×4×4 block of 2 and a
/// 2-voxel border of 0.
fn labels(x: u16, y: u16, z: u16) -> u8 {
    let inner = (2..10).contains(&x) && (2..8).contains(&y) && (2..6).contains(&z);
    let core = (4..8).contains(&x) && (3..7).contains(&y) && (2..6).contains(&z);
    if core {
        2
    } else if inner {
        1
    } else {
        0
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    if name.ends_with(".gz") {
        let f = std::fs::File::create(&path).unwrap();
        let mut gz = flate2::write::GzEncoder::new(f, flate2::Compression::default());
        gz.write_all(bytes).unwrap();
        gz.finish().unwrap();
    } else {
        std::fs::write(&path, bytes).unwrap();
    }
    path
}

fn scene(dir: &Path, volume: &str) -> Result<config::Scene, ConfigError> {
    let src = format!("Scene(volume: ({volume}))");
    config::parse(&src, &dir.join("scene.ron"), Some(dir))
}

#[test]
fn labels_select_tissue_and_pixdim_gives_the_voxel_size() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = nifti_bytes([12, 10, 8], [0.5; 3], labels);
    for name in ["vol.nii", "vol.nii.gz"] {
        write(dir.path(), name, &bytes);
        let all = scene(dir.path(), &format!("label_file: \"{name}\"")).unwrap();
        assert_eq!(all.grid.dims(), [12, 10, 8]);
        assert_eq!(all.grid.voxel_size(), 0.0005);
        assert_eq!(all.grid.occupied_count(), 8 * 6 * 4);
        let core = scene(dir.path(), &format!("label_file: \"{name}\", labels: [2]")).unwrap();
        assert_eq!(core.grid.occupied_count(), 4 * 4 * 4);
        assert!(core.grid.occupied([4, 3, 2]) && !core.grid.occupied([3, 3, 2]));
        let opts = BuildOptions::from_scene(&all);
        let l = layout::build(&all.grid, &opts);
        assert!(layout::validate(&l, &all.grid, &opts.densities).all());
    }
}

#[test]
fn shapes_apply_on_top_of_the_label_volume() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "vol.nii",
        &nifti_bytes([12, 10, 8], [1.0; 3], labels),
    );
    let s = scene(
        dir.path(),
        "label_file: \"vol.nii\", shapes: [Subtract(Box(min: (0, 0, 0), max: (6, 10, 8)))]",
    )
    .unwrap();
    assert_eq!(s.grid.occupied_count(), 4 * 6 * 4);
}

#[test]
fn anisotropic_voxels_need_an_explicit_voxel_size() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "vol.nii",
        &nifti_bytes([12, 10, 8], [1.0, 1.0, 2.5], labels),
    );
    let e = scene(dir.path(), "label_file: \"vol.nii\"").unwrap_err();
    assert!(e.to_string().contains("give `voxel_size`"), "{e}");
    assert_eq!(e.path(), "volume.label_file");
    let s = scene(dir.path(), "label_file: \"vol.nii\", voxel_size: 0.001").unwrap();
    assert_eq!(s.grid.voxel_size(), 0.001);
}

#[test]
fn dims_must_match_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "vol.nii",
        &nifti_bytes([12, 10, 8], [1.0; 3], labels),
    );
    let e = scene(dir.path(), "label_file: \"vol.nii\", dims: (12, 10, 9)").unwrap_err();
    assert_eq!(e.path(), "volume.dims");
    assert!(e.to_string().contains("[12, 10, 8]"), "{e}");
}

#[test]
fn damaged_files_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let good = nifti_bytes([12, 10, 8], [1.0; 3], labels);
    let mut cases: Vec<(&str, Vec<u8>)> = vec![
        ("truncated data", good[..good.len() - 100].to_vec()),
        ("truncated header", good[..200].to_vec()),
        ("empty", Vec::new()),
        ("not nifti", b"hello world".repeat(40)),
    ];
    let mut huge = good.clone();
    huge[42..44].copy_from_slice(&30000i16.to_le_bytes());
    huge[44..46].copy_from_slice(&30000i16.to_le_bytes());
    cases.push(("huge dims", huge));
    let mut bad_type = good.clone();
    bad_type[70..72].copy_from_slice(&999i16.to_le_bytes());
    cases.push(("bad datatype", bad_type));
    let mut four_d = good.clone();
    four_d[40..42].copy_from_slice(&4i16.to_le_bytes());
    four_d[48..50].copy_from_slice(&3i16.to_le_bytes());
    cases.push(("4D", four_d));
    let mut complex = good.clone();
    complex[70..72].copy_from_slice(&32i16.to_le_bytes()); // complex64
    complex[72..74].copy_from_slice(&64i16.to_le_bytes());
    cases.push(("complex voxels", complex));
    let mut bitpix = good.clone();
    bitpix[72..74].copy_from_slice(&255i16.to_le_bytes());
    cases.push(("bitpix disagrees with the type", bitpix));
    let mut tiny = good.clone();
    for i in 1..4 {
        tiny[76 + 4 * i..80 + 4 * i].copy_from_slice(&1e-5f32.to_le_bytes());
    }
    cases.push(("voxel size out of range", tiny));
    for (what, bytes) in cases {
        write(dir.path(), "bad.nii", &bytes);
        let e = scene(dir.path(), "label_file: \"bad.nii\"").expect_err(what);
        assert_eq!(e.path(), "volume.label_file", "{what}: {e}");
        assert!(e.to_string().contains("bad.nii"), "{what}: {e}");
    }
}
