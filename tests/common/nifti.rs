//! NIfTI-1 single-file images written byte by byte, so that the tests
//! depend on the format, not on a writer. Used by `tests/nifti_volumes.rs`
//! and `tests/scan_scene.rs` (and the shipped scan's generator there).

#![allow(dead_code)] // each test crate uses its own part

use std::io::Write;
use std::path::{Path, PathBuf};

/// Header fields a test may set; the rest are a valid 3D image.
#[derive(Clone, Copy)]
pub struct Header {
    pub dims: [u16; 3],
    /// Voxel edges, millimetres.
    pub pixdim_mm: [f32; 3],
    /// NIfTI-1 type code: 2 u8, 4 i16, 16 f32.
    pub datatype: i16,
    pub bitpix: i16,
    pub scl_slope: f32,
    pub scl_inter: f32,
}

impl Header {
    /// A u8 label volume of 1 mm voxels, unscaled.
    pub fn labels(dims: [u16; 3]) -> Self {
        Self {
            dims,
            pixdim_mm: [1.0; 3],
            datatype: 2,
            bitpix: 8,
            scl_slope: 1.0,
            scl_inter: 0.0,
        }
    }

    /// An i16 scan of 1 mm voxels, scaled by `slope` and `inter`.
    pub fn scan(dims: [u16; 3], slope: f32, inter: f32) -> Self {
        Self {
            datatype: 4,
            bitpix: 16,
            scl_slope: slope,
            scl_inter: inter,
            ..Self::labels(dims)
        }
    }
}

/// Byte offsets of header fields (NIfTI-1, little-endian).
pub const DIM: usize = 40;
pub const DATATYPE: usize = 70;
pub const PIXDIM: usize = 76;
pub const SCL_SLOPE: usize = 112;
pub const SCL_INTER: usize = 116;

/// The image: a 352-byte header and `data` (already in the type's
/// little-endian bytes, x fastest).
pub fn image(h: &Header, data: &[u8]) -> Vec<u8> {
    let mut b = vec![0u8; 352];
    b[0..4].copy_from_slice(&348i32.to_le_bytes());
    let [x, y, z] = h.dims.map(|d| d as i16);
    for (i, d) in [3, x, y, z, 1, 1, 1, 1].iter().enumerate() {
        b[DIM + 2 * i..DIM + 2 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    b[DATATYPE..DATATYPE + 2].copy_from_slice(&h.datatype.to_le_bytes());
    b[72..74].copy_from_slice(&h.bitpix.to_le_bytes());
    let p = h.pixdim_mm;
    for (i, v) in [1.0f32, p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0]
        .iter()
        .enumerate()
    {
        b[PIXDIM + 4 * i..PIXDIM + 4 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    b[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    b[SCL_SLOPE..SCL_SLOPE + 4].copy_from_slice(&h.scl_slope.to_le_bytes());
    b[SCL_INTER..SCL_INTER + 4].copy_from_slice(&h.scl_inter.to_le_bytes());
    b[123] = 2; // xyzt_units: millimetres
    b[344..348].copy_from_slice(b"n+1\0");
    b.extend_from_slice(data);
    b
}

/// u8 voxels `f(x, y, z)`, x fastest.
pub fn u8_data(dims: [u16; 3], f: impl Fn(u16, u16, u16) -> u8) -> Vec<u8> {
    let mut v = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    v
}

/// i16 voxels `f(x, y, z)`, x fastest, little-endian.
pub fn i16_data(dims: [u16; 3], f: impl Fn(u16, u16, u16) -> i16) -> Vec<u8> {
    let mut v = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.extend_from_slice(&f(x, y, z).to_le_bytes());
            }
        }
    }
    v
}

/// Writes `bytes` to `dir/name`, gzip-compressed when the name ends in
/// `.gz`.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    if name.ends_with(".gz") {
        let f = std::fs::File::create(&path).unwrap();
        let mut gz = flate2::write::GzEncoder::new(f, flate2::Compression::best());
        gz.write_all(bytes).unwrap();
        gz.finish().unwrap();
    } else {
        std::fs::write(&path, bytes).unwrap();
    }
    path
}
