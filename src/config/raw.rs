//! What a scene file says: plain serde types, one per RON struct, with the
//! defaults a user may leave out. Nothing here is validated; see
//! `resolve` for the step that turns a [`SceneFile`] into a
//! [`super::Scene`] that cannot be invalid.

use serde::Deserialize;

pub use crate::volume::Shape;

/// The whole scene file (`configs/scenes/*.ron`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Scene")]
pub struct SceneFile {
    /// Scene name; also the default IPC prefix (default: the file's stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Units of every coordinate and length in shapes, regions and anchors
    /// (default: `Voxels`).
    #[serde(default)]
    pub units: Units,
    /// The tissue volume.
    pub volume: VolumeFile,
    /// The tissue's material (default: see [`MaterialFile`]).
    #[serde(default)]
    pub material: MaterialFile,
    /// Parts of the volume made of another material, applied in order
    /// (default: none).
    #[serde(default)]
    pub regions: Vec<RegionFile>,
    /// Named materials, each a patch on `material`, for `volume.labels`
    /// to name (default: none).
    #[serde(default)]
    pub materials: std::collections::BTreeMap<String, MaterialFile>,
    /// Regions whose vertices are held fixed (default: none).
    #[serde(default)]
    pub anchors: Vec<AnchorFile>,
    /// Element layout options.
    #[serde(default)]
    pub layout: LayoutFile,
    /// Dynamics of the elastic model.
    #[serde(default)]
    pub model: ModelFile,
    /// The rigid tool: one tool, id 0 (default: a sphere of 4 voxels,
    /// pushing). Not with `tools`.
    #[serde(default)]
    pub tool: Option<ToolFile>,
    /// Several tools at once, ids 0, 1, … in order, at most
    /// `model::TOOL_CAPACITY` (default: none; `tool` gives the one).
    #[serde(default)]
    pub tools: Option<Vec<ToolFile>>,
    /// Cutting and reconstruction.
    #[serde(default)]
    pub cutting: CuttingFile,
    /// The real-time loop.
    #[serde(default)]
    pub realtime: RealtimeFile,
}

/// Units of coordinates in shapes, regions and anchors.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
pub enum Units {
    /// Voxel coordinates: voxel `(i, j, k)` spans `[i, i+1)` on each axis.
    #[default]
    Voxels,
    /// Metres from the grid's corner: divided by `voxel_size`.
    Metres,
}

/// The occupancy grid: shapes on a grid of given size, or a label volume,
/// or a label volume with shapes applied on top.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Volume")]
pub struct VolumeFile {
    /// Edge length of one (cubic) voxel in metres. Required unless
    /// `label_file` gives it.
    #[serde(default)]
    pub voxel_size: Option<f64>,
    /// Grid size in voxels `(nx, ny, nz)`. Required unless `label_file`
    /// gives it; if both, they must agree.
    #[serde(default)]
    pub dims: Option<[i64; 3]>,
    /// NIfTI-1 label volume (`.nii` or `.nii.gz`), relative to the scene
    /// file (default: none).
    #[serde(default)]
    pub label_file: Option<String>,
    /// Label values that count as tissue, or label values mapped to
    /// named materials (default: every non-zero label).
    #[serde(default)]
    pub labels: Option<LabelsFile>,
    /// A window of scaled intensities that counts as tissue, for scalar
    /// scans (default: none).
    #[serde(default)]
    pub threshold: Option<WindowFile>,
    /// Which face-connected pieces of tissue to keep (default: all).
    #[serde(default)]
    pub components: Option<ComponentsFile>,
    /// Shapes added to or subtracted from the volume, in order
    /// (default: none).
    #[serde(default)]
    pub shapes: Vec<ShapeOp>,
}

/// `labels`: a list of label values (`[1, 2]`), tissue of the scene's
/// material, or a map of label values to material names
/// (`{1: "liver", 2: "vessel"}`), in the order written.
#[derive(Debug, Clone, PartialEq)]
pub enum LabelsFile {
    Values(Vec<i64>),
    Materials(Vec<(i64, String)>),
}

impl<'de> Deserialize<'de> for LabelsFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = LabelsFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a list of label values `[1, 2]` or a map of label values to material \
                     names `{1: \"liver\", 2: \"vessel\"}`",
                )
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Self::Value, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<i64>()? {
                    v.push(x);
                }
                Ok(LabelsFile::Values(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Self::Value, A::Error> {
                let mut v = Vec::new();
                while let Some(e) = a.next_entry::<i64, String>()? {
                    v.push(e);
                }
                Ok(LabelsFile::Materials(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// An intensity window, in the scan's scaled values: `min <= v <= max`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Threshold")]
pub struct WindowFile {
    /// Lowest value that is tissue (default: no lower bound).
    #[serde(default)]
    pub min: Option<f64>,
    /// Highest value that is tissue (default: no upper bound).
    #[serde(default)]
    pub max: Option<f64>,
    /// A material of `materials` for the tissue (default: the scene's
    /// `material`).
    #[serde(default)]
    pub material: Option<String>,
}

/// Pieces of tissue to keep, joined through faces.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Components")]
pub struct ComponentsFile {
    /// Keep only the N largest pieces (default: all).
    #[serde(default)]
    pub keep_largest: Option<i64>,
    /// Drop pieces of fewer voxels (default: none dropped).
    #[serde(default)]
    pub min_voxels: Option<i64>,
}

/// One step of the volume's construction.
#[derive(Debug, Clone, Deserialize)]
pub enum ShapeOp {
    /// Mark the voxels whose centre lies in the shape as tissue.
    Add(Shape),
    /// Clear the voxels whose centre lies in the shape.
    Subtract(Shape),
    /// Mark the voxels inside a closed triangle mesh as tissue (or clear
    /// them, with `subtract`); see `super::mesh`.
    Mesh {
        /// An STL (binary or ASCII) or OBJ file, relative to the scene
        /// file.
        file: String,
        /// Units of the file's coordinates (default: `Millimetres`).
        #[serde(default)]
        units: super::mesh::MeshUnits,
        /// Scale factor on the file's coordinates (default: `1.0`).
        #[serde(default = "super::mesh::one")]
        scale: f64,
        /// Rotation about the file's origin, after scaling (default: none).
        #[serde(default)]
        rotation: Option<super::rotation::AxisAngleFile>,
        /// Where the file's origin goes, in the scene's `units` (default:
        /// `(0, 0, 0)`).
        #[serde(default)]
        offset: [f64; 3],
        /// Clear the voxels inside instead (default: `false`).
        #[serde(default)]
        subtract: bool,
    },
}

/// A material as a scene writes it, in SI units: an entry of the
/// material library (`configs/materials.ron`) named by `material`, or the
/// material it patches, with any of its keys overridden. `docs/config.md`
/// gives each key's default.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Material")]
pub struct MaterialFile {
    /// An entry of the material library to start from.
    pub material: Option<String>,
    /// Young's modulus, Pa.
    pub youngs_modulus_pa: Option<f64>,
    /// Poisson's ratio.
    pub poisson: Option<f64>,
    /// Mass density, kg/m³.
    pub density_kg_m3: Option<f64>,
    /// Damping ratio of critical at `damping_ref_hz`.
    pub damping_ratio: Option<f64>,
    /// The damping ratio's reference frequency, Hz.
    pub damping_ref_hz: Option<f64>,
    /// Tensile failure stress of a face connection, Pa.
    pub failure_stress_pa: Option<f64>,
    /// Gone (per-vertex stiffness, N/m): refused, naming its replacement.
    pub stiffness: Option<f64>,
    /// Gone (a velocity damping rate, 1/s): refused, likewise.
    pub damping: Option<f64>,
    /// Gone (kg/m³ without its unit in the name): refused, likewise.
    pub density: Option<f64>,
    /// Gone (a per-face tear force, N): refused, likewise.
    pub separation_threshold: Option<f64>,
}

/// The material library (`configs/materials.ron`): named tissues, each
/// with every key and where its values come from.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Materials")]
pub struct LibraryFile {
    pub materials: std::collections::BTreeMap<String, LibraryEntry>,
}

/// One tissue of the material library: every key required.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Material")]
pub struct LibraryEntry {
    pub youngs_modulus_pa: f64,
    pub poisson: f64,
    pub density_kg_m3: f64,
    pub damping_ratio: f64,
    pub damping_ref_hz: f64,
    pub failure_stress_pa: f64,
    /// Where the values come from: paper, table, and what is assumed.
    pub source: String,
}

/// Tissue inside `shape` is made of `material`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Region")]
pub struct RegionFile {
    pub shape: Shape,
    #[serde(default)]
    pub material: MaterialFile,
}

/// Vertices inside an anchor are held fixed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum AnchorFile {
    /// Axis-aligned box, `min <= p <= max` (boundary included).
    Box { min: [f64; 3], max: [f64; 3] },
    /// Every point `p` with `(p - point) · normal <= 0`.
    HalfSpace { point: [f64; 3], normal: [f64; 3] },
}

/// Layout options.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Layout")]
pub struct LayoutFile {
    /// Deepest element level (default: the deepest the grid allows,
    /// `floor(log2(max(dims)))`).
    pub max_level: Option<i64>,
    /// Room reserved for topology change.
    pub capacity: CapacityFile,
}

/// Capacity reserved at start-up, as multiples of the initial counts.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Capacity")]
pub struct CapacityFile {
    /// Elements reserved, × the initial element count (default: `2.0`).
    pub elements: f64,
    /// Vertices reserved, × the initial vertex count (default: `2.0`).
    pub vertices: f64,
}

impl Default for CapacityFile {
    fn default() -> Self {
        Self {
            elements: 2.0,
            vertices: 2.0,
        }
    }
}

/// Dynamics of the elastic model.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Model")]
pub struct ModelFile {
    /// Stiffness mode (default: `Bounded(alpha: 1.0)`).
    pub mode: ModeFile,
    /// Gravity, m/s² (default: `(0, 0, -9.81)`).
    pub gravity: [f64; 3],
    /// Time step of one model step, s (default: `0.001`).
    pub timestep: f64,
    /// Rotation-extraction iterations per element per step (default: `2`).
    pub rotation_iterations: i64,
    /// Overrides every material's Poisson ratio in the implicit mode
    /// (default: none, each material's own).
    pub poisson: Option<f64>,
}

impl Default for ModelFile {
    fn default() -> Self {
        let p = crate::model::Params::default();
        Self {
            mode: ModeFile::Bounded { alpha: 1.0 },
            gravity: p.gravity,
            timestep: p.timestep,
            rotation_iterations: p.rotation_iterations as i64,
            poisson: p.poisson,
        }
    }
}

/// Stiffness mode.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ModeFile {
    /// The plain force model (stable below the critical time step).
    Force,
    /// Element stiffness capped at `alpha` of the one-step stiffness.
    Bounded { alpha: f64 },
    /// Implicit Euler by `iterations` Chebyshev-accelerated Jacobi
    /// sweeps for the spectral radius `rho`.
    Implicit { iterations: i64, rho: f64 },
}

/// Cutting and reconstruction.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Cutting")]
pub struct CuttingFile {
    /// Reconstruction operations allowed per tick (default: `64`).
    pub budget_ops: i64,
    /// Reconstruction time allowed per tick, µs (default: none).
    pub budget_us: Option<f64>,
    /// Ticks over which every level-0 element is screened for tearing
    /// (default: `4`).
    pub tear_sweep: i64,
    /// Whether connections tear (default: `true`).
    pub tearing: bool,
}

impl Default for CuttingFile {
    fn default() -> Self {
        let p = crate::cut::CutParams::default();
        Self {
            budget_ops: p.budget.ops as i64,
            budget_us: None,
            tear_sweep: p.tear_sweep as i64,
            tearing: p.tearing,
        }
    }
}

/// The real-time loop (`grm run`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Realtime")]
pub struct RealtimeFile {
    /// Ticks per second (default: `1 / model.timestep`).
    pub rate_hz: Option<f64>,
    /// Simulated seconds per second (default: `1`).
    pub time_scale: f64,
    /// Budget as a share of the period (default: `0.8`).
    pub budget_share: f64,
    /// Share of the budget substeps leave to reconstruction (default:
    /// `0.25`).
    pub reconstruction_share: f64,
    /// Fewest model steps per tick (default: `1`).
    pub min_substeps: i64,
    /// Most model steps per tick (default: `min_substeps`).
    pub max_substeps: Option<i64>,
    /// Fastest tool motion between poses, m/s (default: `2`).
    pub max_tool_speed: f64,
    /// No pose for this long parks the tool, ms (default: `250`; 0: never).
    pub pose_timeout_ms: f64,
    /// Faces released per tick whatever the budget (default: `16`).
    pub min_faces: i64,
    /// Reconstruction operations per tick whatever the budget (default:
    /// `0`).
    pub min_operations: i64,
    /// Spun part of the wait, µs (default: `50`).
    pub spin_us: f64,
    /// Threads a step runs on (default: the CPUs the process may use).
    pub threads: Option<i64>,
    /// What the loop does about the machine at start-up: `Off`, `Report`
    /// (default) or `Resolution`.
    pub fit: crate::rt::Fit,
    /// The virtual clock's cost table, ns per unit (defaults in
    /// `docs/config.md`).
    pub costs: crate::rt::Costs,
}

impl Default for RealtimeFile {
    fn default() -> Self {
        let p = crate::rt::RtParams::default();
        Self {
            rate_hz: None,
            time_scale: p.time_scale,
            budget_share: p.budget_share,
            reconstruction_share: p.reconstruction_share,
            min_substeps: p.min_substeps as i64,
            max_substeps: None,
            max_tool_speed: p.max_tool_speed,
            pose_timeout_ms: p.pose_timeout_ns as f64 / 1e6,
            min_faces: p.min_faces as i64,
            min_operations: p.min_operations as i64,
            spin_us: p.spin_ns as f64 / 1e3,
            threads: None,
            fit: crate::rt::Fit::default(),
            costs: crate::rt::Costs::default(),
        }
    }
}

/// The rigid tool.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Tool")]
pub struct ToolFile {
    /// Its shape, in the scene's `units` (default: a sphere of radius
    /// 4 voxels).
    pub shape: Option<ToolShapeFile>,
    /// The frame a tracker's poses arrive in (default: the grid's).
    pub device_frame: Option<DeviceFrameFile>,
    /// The device's virtual coupling to the tool (default: none).
    pub coupling: Option<CouplingFile>,
    /// What the tool does at the start: `Push`, `Blade` (a capsule only)
    /// or `Grasp` (default: `Push`; a trajectory's mode overrides tool
    /// 0's).
    pub mode: Option<super::trajectory::ToolModeFile>,
}

/// The device tied to a proxy tool by a spring-damper, SI units; every
/// field defaults to `rt::CouplingParams::default()`'s.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "Coupling")]
pub struct CouplingFile {
    /// N/m (default: `400`).
    pub stiffness: Option<f64>,
    /// N·s/m (default: `1`).
    pub damping: Option<f64>,
    /// N (default: `8`).
    pub max_force: Option<f64>,
    /// N/m (default: `2000`).
    pub max_stiffness: Option<f64>,
    /// N·s/m (default: `2`).
    pub max_damping: Option<f64>,
    /// The passivity observer and controller (default: `true`).
    pub passivity: Option<bool>,
    /// The device's round trip beyond one period, ticks (default: `0`).
    pub latency_ticks: Option<u32>,
    /// s (default: `0.2`).
    pub ramp_s: Option<f64>,
}

/// A tracker's device frame in the grid: `p_grid = offset + rotation ·
/// (scale · p_device)`; feedback goes back rotated.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default, rename = "DeviceFrame")]
pub struct DeviceFrameFile {
    /// Grid metres per device unit, a plain factor (default: `1.0`).
    pub scale: Option<f64>,
    /// The device's axes in the grid's, a quaternion `(w, x, y, z)`,
    /// normalised on loading (default: `(1, 0, 0, 0)`).
    pub rotation: Option<[f64; 4]>,
    /// The same as a turn about an axis (instead of `rotation`).
    pub axis_angle: Option<super::rotation::AxisAngleFile>,
    /// The device's origin in the grid, m (default: `(0, 0, 0)`).
    pub offset: Option<[f64; 3]>,
}

/// Shape of the rigid tool.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ToolShapeFile {
    /// Ball.
    Sphere { radius: f64 },
    /// Segment along the tool's local z axis, `2 · half_length` long,
    /// swept by a ball.
    Capsule { radius: f64, half_length: f64 },
}
