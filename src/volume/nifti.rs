//! NIfTI-1 label volumes (`.nii`, `.nii.gz`): the header is read and
//! checked first, so that a bad or huge file is an error before any voxel
//! data is read.

use std::fmt;
use std::path::Path;

use nifti::volume::RandomAccessNiftiVolume;
use nifti::{
    InMemNiftiObject, NiftiHeader, NiftiObject, NiftiType, NiftiVolume, ReaderOptions, Unit,
};

use super::{MAX_DIM, MAX_VOXELS, VoxelGrid};

/// What the header of a label volume says.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelHeader {
    /// Grid size in voxels.
    pub dims: [u32; 3],
    /// Voxel edge in metres, when the voxels are cubic and the units known.
    pub voxel_size: Option<f64>,
    /// Voxel edges in the file's units, as written.
    pub pixdim: [f64; 3],
}

/// Why a label volume cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum LabelVolumeError {
    /// The file is missing, unreadable, or not NIfTI-1.
    Unreadable(String),
    /// The header's dimensions are not a 3D grid within the limits.
    BadDims(String),
}

impl fmt::Display for LabelVolumeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LabelVolumeError::Unreadable(s) | LabelVolumeError::BadDims(s) => f.write_str(s),
        }
    }
}

/// Reads and checks the header of the label volume at `path`.
pub fn read_label_header(path: &Path) -> Result<LabelHeader, LabelVolumeError> {
    let h = NiftiHeader::from_file(path)
        .map_err(|e| LabelVolumeError::Unreadable(format!("cannot read NIfTI-1 header: {e}")))?;
    check_header(&h)
}

fn check_header(h: &NiftiHeader) -> Result<LabelHeader, LabelVolumeError> {
    let dim = h
        .dim()
        .map_err(|e| LabelVolumeError::BadDims(format!("invalid dimensions: {e}")))?;
    if dim.len() < 3 || dim[3..].iter().any(|&d| d != 1) {
        return Err(LabelVolumeError::BadDims(format!(
            "the volume must be 3D (extra dimensions of size 1 are allowed), its dim is {dim:?}"
        )));
    }
    let dims = [dim[0] as u32, dim[1] as u32, dim[2] as u32];
    let voxels: u64 = dims.iter().map(|&d| d as u64).product();
    if dims.iter().any(|&d| d > MAX_DIM) || voxels > MAX_VOXELS {
        return Err(LabelVolumeError::BadDims(format!(
            "the volume is {dims:?} voxels; at most {MAX_DIM} per axis and {MAX_VOXELS} in all"
        )));
    }
    // Scalar integer and float voxels only, with the bit count that type
    // has: the reader sizes its buffer from `bitpix`.
    let ty = h
        .data_type()
        .map_err(|e| LabelVolumeError::Unreadable(format!("unknown voxel type: {e}")))?;
    let bits = match ty {
        NiftiType::Uint8 | NiftiType::Int8 => 8,
        NiftiType::Uint16 | NiftiType::Int16 => 16,
        NiftiType::Uint32 | NiftiType::Int32 | NiftiType::Float32 => 32,
        NiftiType::Uint64 | NiftiType::Int64 | NiftiType::Float64 => 64,
        other => {
            return Err(LabelVolumeError::Unreadable(format!(
                "voxel type {other:?} is not a label type; use an integer or float type"
            )));
        }
    };
    if h.bitpix != bits {
        return Err(LabelVolumeError::Unreadable(format!(
            "bitpix is {} but voxel type {ty:?} has {bits} bits",
            h.bitpix
        )));
    }
    let pixdim = [h.pixdim[1] as f64, h.pixdim[2] as f64, h.pixdim[3] as f64];
    let scale = match h.xyzt_to_space() {
        Ok(Unit::Meter) => Some(1.0),
        Ok(Unit::Mm) => Some(1e-3),
        Ok(Unit::Micron) => Some(1e-6),
        _ => None,
    };
    let cubic = pixdim[0] > 0.0
        && pixdim
            .iter()
            .all(|&p| p.is_finite() && (p - pixdim[0]).abs() <= 1e-6 * pixdim[0]);
    let voxel_size = scale.filter(|_| cubic).map(|s| pixdim[0] * s);
    Ok(LabelHeader {
        dims,
        voxel_size,
        pixdim,
    })
}

/// Reads the label volume at `path` into `grid` (whose dims must match
/// the header's): voxels whose label is in `labels` (every non-zero label
/// when `None`) become tissue of material 0; others stay as they are.
/// Returns the number of voxels marked.
pub fn read_label_volume(
    path: &Path,
    labels: Option<&[i64]>,
    grid: &mut VoxelGrid,
) -> Result<usize, LabelVolumeError> {
    let obj: InMemNiftiObject = ReaderOptions::new()
        .read_file(path)
        .map_err(|e| LabelVolumeError::Unreadable(format!("cannot read NIfTI-1 volume: {e}")))?;
    let header = check_header(obj.header())?;
    if header.dims != grid.dims() {
        return Err(LabelVolumeError::BadDims(format!(
            "the volume is {:?} voxels, the grid {:?}",
            header.dims,
            grid.dims()
        )));
    }
    let vol = obj.volume();
    let rank = vol.dimensionality();
    let mut coords = vec![0u16; rank];
    let mut marked = 0usize;
    let [nx, ny, nz] = header.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                coords[0] = i as u16;
                coords[1] = j as u16;
                coords[2] = k as u16;
                let v = vol.get_f64(&coords).map_err(|e| {
                    LabelVolumeError::Unreadable(format!("cannot read voxel ({i}, {j}, {k}): {e}"))
                })?;
                let tissue = match labels {
                    None => v != 0.0 && !v.is_nan(),
                    Some(ls) => ls
                        .iter()
                        .any(|&l| l as f64 == v.round() && v.fract() == 0.0),
                };
                if tissue {
                    grid.set([i, j, k], 1);
                    marked += 1;
                }
            }
        }
    }
    Ok(marked)
}
