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
    /// A header field is damaged: the message names it (`dim[0]`,
    /// `scl_slope`, `pixdim[2]`, ...), or the file is shorter than the
    /// header says.
    BadHeader(String),
}

impl fmt::Display for LabelVolumeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LabelVolumeError::Unreadable(s)
            | LabelVolumeError::BadDims(s)
            | LabelVolumeError::BadHeader(s) => f.write_str(s),
        }
    }
}

/// Reads and checks the header of the label volume at `path`.
pub fn read_label_header(path: &Path) -> Result<LabelHeader, LabelVolumeError> {
    let h = NiftiHeader::from_file(path)
        .map_err(|e| LabelVolumeError::Unreadable(format!("cannot read NIfTI-1 header: {e}")))?;
    check_header(&h)
}

/// The header fields the reader trusts, each checked by name: the nifti
/// reader reads `dim` as unsigned (a negative size becomes a huge one) and
/// passes NaN scaling through to every voxel.
fn check_fields(h: &NiftiHeader) -> Result<(), LabelVolumeError> {
    let bad = |field: String, v: String, why: &str| {
        Err(LabelVolumeError::BadHeader(format!(
            "damaged header: field {field} is {v}; {why}"
        )))
    };
    // The reader takes the byte order from `dim[0]` (swapped when it is
    // above 7); the standard's test is `sizeof_hdr` = 348. When the two
    // disagree, `dim[0]` is wrong in either order.
    if h.sizeof_hdr != 348 {
        if h.sizeof_hdr.swap_bytes() == 348 {
            return bad(
                "dim[0]".into(),
                (h.dim[0].swap_bytes() as i16).to_string(),
                "the number of dimensions must be in 1..=7",
            );
        }
        return bad(
            "sizeof_hdr".into(),
            h.sizeof_hdr.to_string(),
            "a NIfTI-1 header says 348",
        );
    }
    // On disk `dim` is signed 16-bit.
    let dim = h.dim.map(|d| d as i16);
    if !(1..=7).contains(&dim[0]) {
        return bad(
            "dim[0]".into(),
            dim[0].to_string(),
            "the number of dimensions must be in 1..=7",
        );
    }
    for (i, &d) in dim.iter().enumerate().take(dim[0] as usize + 1).skip(1) {
        if d <= 0 {
            return bad(
                format!("dim[{i}]"),
                d.to_string(),
                "a size must be positive",
            );
        }
    }
    if h.data_type().is_err() {
        return bad(
            "datatype".into(),
            h.datatype.to_string(),
            "not a NIfTI-1 type code; use an integer or float type",
        );
    }
    for i in 1..=3 {
        let p = h.pixdim[i];
        if !(p.is_finite() && p > 0.0) {
            return bad(
                format!("pixdim[{i}]"),
                p.to_string(),
                "a voxel edge must be positive and finite",
            );
        }
    }
    if !h.scl_slope.is_finite() {
        return bad(
            "scl_slope".into(),
            h.scl_slope.to_string(),
            "the scaling slope must be finite (0 means no scaling)",
        );
    }
    if h.scl_slope != 0.0 && !h.scl_inter.is_finite() {
        return bad(
            "scl_inter".into(),
            h.scl_inter.to_string(),
            "the scaling intercept must be finite",
        );
    }
    if !(h.vox_offset.is_finite() && h.vox_offset >= 0.0) {
        return bad(
            "vox_offset".into(),
            h.vox_offset.to_string(),
            "the data offset must be a non-negative number of bytes",
        );
    }
    Ok(())
}

fn check_header(h: &NiftiHeader) -> Result<LabelHeader, LabelVolumeError> {
    check_fields(h)?;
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
            return Err(LabelVolumeError::BadHeader(format!(
                "field datatype is {} ({other:?}), not a label or scan type; use an integer or \
                 float type",
                h.datatype
            )));
        }
    };
    if h.bitpix != bits {
        return Err(LabelVolumeError::BadHeader(format!(
            "damaged header: field bitpix is {} but voxel type {ty:?} has {bits} bits",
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

/// How the voxel values of a scan (after `scl_slope`/`scl_inter`) become
/// tissue. Each rule writes a cell code ([`super::EMPTY`] or `1 +
/// material`) into the grid; voxels it does not select stay as they are.
#[derive(Debug, Clone, PartialEq)]
pub enum ScanRule {
    /// Every non-zero (and not NaN) value is tissue of material 0.
    NonZero,
    /// Whole values `label` become tissue with cell code `code`.
    Labels(Vec<(i64, u8)>),
    /// Values `v` with `min <= v <= max` become tissue with cell code
    /// `code`.
    Window { min: f64, max: f64, code: u8 },
}

/// What [`read_scan`] found.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScanCounts {
    /// Voxels made tissue.
    pub marked: usize,
    /// For [`ScanRule::Labels`]: voxels of each label, in the rule's order.
    pub per_label: Vec<usize>,
    /// Smallest and largest value seen after scaling (NaN left out).
    pub range: Option<(f64, f64)>,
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
    let rule = match labels {
        None => ScanRule::NonZero,
        Some(ls) => ScanRule::Labels(ls.iter().map(|&l| (l, 1)).collect()),
    };
    Ok(read_scan(path, &rule, grid)?.marked)
}

/// Reads the scan at `path` into `grid` (whose dims must match the
/// header's) by `rule`. Values are scaled as NIfTI-1 says: `v =
/// scl_slope · stored + scl_inter`, or the stored value when `scl_slope`
/// is 0.
pub fn read_scan(
    path: &Path,
    rule: &ScanRule,
    grid: &mut VoxelGrid,
) -> Result<ScanCounts, LabelVolumeError> {
    // The header first: a damaged one is named before any data is read,
    // and an uncompressed file shorter than it says is caught here.
    let h = NiftiHeader::from_file(path)
        .map_err(|e| LabelVolumeError::Unreadable(format!("cannot read NIfTI-1 header: {e}")))?;
    let header = check_header(&h)?;
    let voxels: u64 = header.dims.iter().map(|&d| d as u64).product();
    let need = (h.vox_offset as u64).max(352) + voxels * (h.bitpix as u64 / 8);
    let short = |got: Option<u64>| {
        let got = got.map_or(String::new(), |g| format!(" (it has {g} bytes)"));
        LabelVolumeError::BadHeader(format!(
            "the file is shorter than its header says: dim {:?} of {}-bit voxels from \
             vox_offset {} need {need} bytes{got}",
            header.dims, h.bitpix, h.vox_offset
        ))
    };
    // Only a plain `.nii` holds its data in the same file, uncompressed
    // (a `.hdr` has it in the `.img` beside it).
    let nii = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("nii"));
    if nii
        && let Ok(m) = std::fs::metadata(path)
        && m.len() < need
    {
        return Err(short(Some(m.len())));
    }
    let obj: InMemNiftiObject = ReaderOptions::new().read_file(path).map_err(|e| match e {
        nifti::NiftiError::Io(ref io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            short(None)
        }
        nifti::NiftiError::IncompatibleLength(..) => short(None),
        e => LabelVolumeError::Unreadable(format!("cannot read NIfTI-1 volume: {e}")),
    })?;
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
    let mut counts = ScanCounts::default();
    let mut labels: Vec<(i64, u8, usize)> = match rule {
        ScanRule::Labels(ls) => ls.iter().map(|&(l, c)| (l, c, 0)).collect(),
        _ => Vec::new(),
    };
    // Look-ups by value, the rule's order kept in `labels`.
    let mut sorted: Vec<(i64, usize)> = labels.iter().enumerate().map(|(i, l)| (l.0, i)).collect();
    sorted.sort_unstable();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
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
                if !v.is_nan() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
                let code = match rule {
                    ScanRule::NonZero => (v != 0.0 && !v.is_nan()).then_some(1),
                    ScanRule::Window { min, max, code } => {
                        (v >= *min && v <= *max).then_some(*code)
                    }
                    ScanRule::Labels(_) => {
                        let whole = v.fract() == 0.0 && v.abs() < 9.0e18;
                        whole
                            .then(|| sorted.binary_search_by_key(&(v as i64), |e| e.0))
                            .and_then(Result::ok)
                            .map(|at| {
                                let l = &mut labels[sorted[at].1];
                                l.2 += 1;
                                l.1
                            })
                    }
                };
                if let Some(code) = code {
                    grid.set([i, j, k], code);
                    counts.marked += 1;
                }
            }
        }
    }
    counts.per_label = labels.iter().map(|l| l.2).collect();
    counts.range = (lo <= hi).then_some((lo, hi));
    Ok(counts)
}
