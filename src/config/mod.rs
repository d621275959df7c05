//! Scene files (RON): what they may say ([`raw`]), how it is checked
//! (`resolve`), and the valid [`Scene`] that comes out.
//!
//! Every key, with its default, is documented in `docs/config.md`. An
//! unknown key, a missing key, a wrong type or a value out of range is a
//! [`ConfigError`] that names the file, `line:column` and key path.

mod check;
mod error;
mod handover;
mod hash;
mod keyframes;
pub mod locate;
pub mod mesh;
pub mod raw;
mod resolve;
pub mod rotation;
mod scan;
pub mod trajectory;

use std::path::{Path, PathBuf};

pub use error::{ConfigError, Location};
pub use resolve::material::{DEFAULT_MATERIAL, LIBRARY, LIBRARY_NAME, MAX_MATERIALS, library};

use crate::layout::{Anchor, BuildOptions, Capacity};
use crate::model::Material;
use crate::volume::VoxelGrid;

/// The scene `grm` uses when none is given: an organ-like body built with
/// added and subtracted shapes (`configs/scenes/organ.ron`).
pub const DEFAULT_SCENE: &str = include_str!("../../configs/scenes/organ.ron");
/// How the embedded default scene is named in messages.
pub const DEFAULT_SCENE_NAME: &str = "<embedded organ.ron>";

/// The scene of the embedded real-time demo (`grm run` with no scene): a
/// slab of tissue (`configs/scenes/block.ron`).
pub const DEMO_SCENE: &str = include_str!("../../configs/scenes/block.ron");
/// How the demo scene is named in messages.
pub const DEMO_SCENE_NAME: &str = "<embedded block.ron>";
/// The demo's tool: a scalpel pressing in and cutting a flap
/// (`configs/trajectories/demo-block.ron`).
pub const DEMO_TRAJECTORY: &str = include_str!("../../configs/trajectories/demo-block.ron");
/// How the demo trajectory is named in messages.
pub const DEMO_TRAJECTORY_NAME: &str = "<embedded demo-block.ron>";

/// A checked scene: nothing in it can be invalid.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Scene name (the file's stem unless the file names it).
    pub name: String,
    /// The file the scene came from, as named.
    pub file: PathBuf,
    /// The tissue volume.
    pub grid: VoxelGrid,
    /// Materials: index 0 is the scene's, index `i + 1` region `i`'s,
    /// then the named `materials` in name order.
    pub materials: Vec<Material>,
    /// How each of `materials` is called in reports: `material`,
    /// `regions[i]`, or its name in `materials`.
    pub material_names: Vec<String>,
    /// What `volume.components` found, kept and dropped (`None` without
    /// that key).
    pub components: Option<crate::volume::ComponentReport>,
    /// Vertices inside any anchor are fixed (voxel coordinates).
    pub anchors: Vec<Anchor>,
    /// Deepest element level.
    pub max_level: u8,
    /// Room reserved for topology change.
    pub capacity: Capacity,
    /// Step parameters of the elastic model.
    pub params: crate::model::Params,
    /// Tool 0's shape, metres (`tool.shape`, or `tools[0].shape`).
    pub tool: crate::model::ToolShape,
    /// What tool 0 does at the start (`mode`; default `Push`).
    pub tool_mode: crate::cut::ToolMode,
    /// The frame tool 0's tracker's poses arrive in (`device_frame`).
    /// Tool 0's coupling is `realtime.coupling`.
    pub device_frame: crate::ipc::DeviceFrame,
    /// The tools with ids 1, 2, … (`tools[1..]`; empty with one tool).
    pub more_tools: Vec<SceneTool>,
    /// Cutting and reconstruction tunables.
    pub cut: crate::cut::CutParams,
    /// The real-time loop's tunables and the virtual clock's costs.
    pub realtime: crate::rt::RtParams,
}

/// A tool of the scene's `tools` list after the first: what the loop runs
/// it with, and the frame its tracker's poses arrive in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneTool {
    pub spec: crate::rt::ToolSpec,
    pub device_frame: crate::ipc::DeviceFrame,
}

impl Scene {
    /// The scene's tool upright over the grid's centre, its lowest point
    /// half its radius below the highest tissue there: the press
    /// `grm bench` and the instruction-count example step under.
    pub fn pressing_tool(&self) -> crate::model::Tool {
        use crate::model::{Tool, ToolShape};
        let [nx, ny, nz] = self.grid.dims();
        let (cx, cy) = (nx / 2, ny / 2);
        let top = (0..nz as i64)
            .rev()
            .find(|&z| self.grid.occupied([cx as i64, cy as i64, z]))
            .map_or(nz as f64, |z| z as f64 + 1.0);
        let h = self.grid.voxel_size();
        let r = self.tool.radius() as f64;
        let half = match self.tool {
            ToolShape::Sphere { .. } => 0.0,
            ToolShape::Capsule { half_length, .. } => half_length as f64,
        };
        Tool::at(
            self.tool,
            [cx as f64 * h, cy as f64 * h, top * h + half + r * 0.5].map(|x| x as f32),
        )
    }

    /// How many tools the scene has (ids `0..tool_count()`).
    pub fn tool_count(&self) -> usize {
        1 + self.more_tools.len()
    }

    /// The device frame of every tool, by id.
    pub fn device_frames(&self) -> Vec<crate::ipc::DeviceFrame> {
        std::iter::once(self.device_frame)
            .chain(self.more_tools.iter().map(|t| t.device_frame))
            .collect()
    }

    /// The options the scene's layout is built with.
    pub fn build_options(&self) -> BuildOptions {
        BuildOptions {
            max_level: self.max_level,
            densities: self.materials.iter().map(|m| m.density).collect(),
            anchors: self.anchors.clone(),
            capacity: self.capacity,
        }
    }
}

/// Reads and checks the scene file at `path`. Relative paths inside it
/// (a `label_file`) are taken from the scene file's directory.
pub fn load(path: &Path) -> Result<Scene, ConfigError> {
    let src = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&src, path, path.parent())
}

/// The embedded default scene.
pub fn default_scene() -> Scene {
    parse(DEFAULT_SCENE, Path::new(DEFAULT_SCENE_NAME), None)
        .expect("the embedded default scene is valid (checked by a test)")
}

/// The embedded demo's scene and trajectory.
pub fn demo() -> (Scene, trajectory::Trajectory) {
    let mut scene = parse(DEMO_SCENE, Path::new(DEMO_SCENE_NAME), None)
        .expect("the embedded demo scene is valid (checked by a test)");
    // Also the default prefix of its shared-memory services.
    scene.name = "demo-block".into();
    let traj = trajectory::parse(
        DEMO_TRAJECTORY,
        Path::new(DEMO_TRAJECTORY_NAME),
        scene.grid.voxel_size(),
    )
    .expect("the embedded demo trajectory is valid (checked by a test)");
    (scene, traj)
}

/// Parses and checks scene text. `file` names it in errors and gives the
/// default scene name; `dir` is where relative paths are resolved.
pub fn parse(src: &str, file: &Path, dir: Option<&Path>) -> Result<Scene, ConfigError> {
    let raw: raw::SceneFile = parse_ron(src, file, "scene")?;
    resolve::resolve(&check::Ctx { src, file, dir }, raw)
}

/// Parses RON text into `T`, with errors located in it; `what` names the
/// kind of file in messages.
fn parse_ron<T: serde::de::DeserializeOwned>(
    src: &str,
    file: &Path,
    what: &str,
) -> Result<T, ConfigError> {
    let opts =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let at = |span: ron::error::Span| {
        let (line, col) = settle(src, span.start.line, span.start.col);
        Location {
            file: file.to_path_buf(),
            line,
            col,
        }
    };
    let mut de =
        ron::Deserializer::from_str_with_options(src, &opts).map_err(|e| ConfigError::Parse {
            at: at(e.span),
            path: String::new(),
            message: e.code.to_string(),
        })?;
    let value: T = match serde_path_to_error::deserialize(&mut de) {
        Ok(v) => v,
        Err(e) => {
            let path = key_path(e.path());
            let code = e.into_inner();
            let spanned = de.span_error(code);
            return Err(ConfigError::Parse {
                at: at(spanned.span),
                path,
                message: spanned.code.to_string(),
            });
        }
    };
    de.end().map_err(|code| {
        let spanned = de.span_error(code);
        ConfigError::Parse {
            at: at(spanned.span),
            path: String::new(),
            message: format!("{} after the {what}", spanned.code),
        }
    })?;
    Ok(value)
}

/// Moves a position forward over white space, so that an error reported
/// just before a value points at the value.
fn settle(src: &str, line: usize, col: usize) -> (usize, usize) {
    let start: usize = src
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    let rest = src.get(start..).unwrap_or("");
    let line_len = rest.find('\n').unwrap_or(rest.len());
    let offset = start
        + rest[..line_len]
            .char_indices()
            .nth(col.saturating_sub(1))
            .map_or(line_len, |(i, _)| i);
    let (mut l, mut c) = (line, col);
    for ch in src.get(offset..).unwrap_or("").chars() {
        match ch {
            '\n' => {
                l += 1;
                c = 1;
            }
            ch if ch.is_whitespace() => c += 1,
            _ => return (l, c),
        }
    }
    (line, col)
}

/// serde_path_to_error's path in our notation (enum variants are left out:
/// the text shows them).
fn key_path(p: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let segs: Vec<locate::Seg> = p
        .iter()
        .filter_map(|s| match s {
            Segment::Map { key } => Some(locate::Seg::Key(key.clone())),
            Segment::Seq { index } => Some(locate::Seg::Index(*index)),
            Segment::Enum { .. } | Segment::Unknown => None,
        })
        .collect();
    locate::display(&segs)
}
