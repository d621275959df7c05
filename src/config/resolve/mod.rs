//! From what a scene file says ([`SceneFile`]) to what is valid
//! ([`Scene`]): every value checked, shapes converted to voxel
//! coordinates, and the volume rasterised. One file per section; the
//! ranges each checks against are named there, or in `crate::bounds`
//! when the command line or a recording shares them.

mod cutting;
mod device;
mod grid;
mod layout;
pub(super) mod material;
mod model;
mod realtime;
pub(super) mod shapes;

use super::check::{Ctx, P};
use super::error::ConfigError;
use super::mesh::Solid;
use super::raw::ToolFile;
use super::raw::{SceneFile, ShapeOp, Units};
use super::trajectory::ToolModeFile;
use super::{Scene, SceneTool};
use crate::cut::ToolMode;
use crate::volume::{EMPTY, VoxelGrid};
use material::{MAX_MATERIALS, material, patch};
use shapes::{anchor, scaled_shape};

/// Checks a parsed scene file and builds its volume.
pub(super) fn resolve(ctx: &Ctx, f: SceneFile) -> Result<Scene, ConfigError> {
    let root = P::default();
    let name = match f.name {
        Some(n) if n.trim().is_empty() => {
            return Err(ctx.invalid(&root.k("name"), "the name must not be empty"));
        }
        Some(n) => n,
        None => ctx
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into()),
    };
    let vol = root.k("volume");
    let (dims, voxel_size, label) = grid::grid_shape(ctx, &vol, &f.volume)?;
    // Voxel coordinates = metres / voxel size.
    let scale = match f.units {
        Units::Voxels => 1.0,
        Units::Metres => 1.0 / voxel_size,
    };

    let base = material(ctx, &root.k("material"), &f.material, voxel_size)?;
    if f.regions.len() + 1 > MAX_MATERIALS {
        return Err(ctx.invalid(
            &root.k("regions"),
            format!(
                "at most {} regions, got {}",
                MAX_MATERIALS - 1,
                f.regions.len()
            ),
        ));
    }
    let mut materials = vec![base];
    let mut region_shapes = Vec::with_capacity(f.regions.len());
    for (i, r) in f.regions.iter().enumerate() {
        let p = root.k("regions").i(i);
        region_shapes.push(scaled_shape(ctx, &p.k("shape"), &r.shape, scale)?);
        materials.push(patch(
            ctx,
            &p.k("material"),
            &base,
            &r.material,
            voxel_size,
        )?);
    }

    let mut material_names = super::scan::region_names(materials.len());
    super::scan::named_materials(
        ctx,
        &root.k("materials"),
        &base,
        voxel_size,
        &f.materials,
        &mut materials,
        &mut material_names,
    )?;
    let rule = super::scan::rule(ctx, &vol, &f.volume, label.is_some(), &material_names)?;
    let components = super::scan::component_rule(ctx, &vol.k("components"), &f.volume)?;

    let mut shapes = Vec::with_capacity(f.volume.shapes.len());
    for (i, op) in f.volume.shapes.iter().enumerate() {
        let p = vol.k("shapes").i(i);
        let (add, s) = match op {
            ShapeOp::Add(s) => (true, s),
            ShapeOp::Subtract(s) => (false, s),
            ShapeOp::Mesh { .. } => {
                shapes.push(super::mesh::resolve(ctx, &p, op, voxel_size, scale)?);
                continue;
            }
        };
        shapes.push((add, Solid::Shape(scaled_shape(ctx, &p, s, scale)?)));
    }
    if label.is_none() && shapes.is_empty() {
        return Err(ctx.invalid(
            &vol,
            "the volume needs `shapes`, a `label_file`, or both; it has neither",
        ));
    }

    let mut anchors = Vec::with_capacity(f.anchors.len());
    for (i, a) in f.anchors.iter().enumerate() {
        anchors.push(anchor(ctx, &root.k("anchors").i(i), a, scale)?);
    }

    let (max_level, capacity) = layout::layout(ctx, &root.k("layout"), &f.layout, dims)?;

    // Rasterise: label volume first, then shapes in order, the components
    // filter, then regions.
    let mut grid = VoxelGrid::new(dims, voxel_size);
    if let Some(path) = &label {
        super::scan::read(
            ctx,
            &vol,
            path,
            &rule,
            &f.volume,
            &material_names,
            &mut grid,
        )?;
    }
    for (add, s) in &shapes {
        s.paint(&mut grid, if *add { 1 } else { EMPTY });
    }
    // Pieces are found on the whole volume; regions only recolour tissue.
    let components = components.map(|r| grid.filter_components(r));
    super::scan::check_pieces(ctx, &vol.k("components"), components.as_ref())?;
    for (i, s) in region_shapes.iter().enumerate() {
        let code = (i + 2) as u8;
        grid.paint(s, |c| if c == EMPTY { EMPTY } else { code });
    }
    if grid.occupied_count() == 0 {
        return Err(ctx.invalid(
            &vol,
            "the volume has no tissue voxel: no voxel centre lies in the added shapes \
             (or the label file has none of the given labels)",
        ));
    }

    let params = model::model_params(ctx, &root.k("model"), &f.model)?;
    let default_tool = [ToolFile::default()];
    let (files, list): (&[ToolFile], bool) = match (&f.tool, &f.tools) {
        (Some(_), Some(_)) => {
            return Err(ctx.invalid(
                &root.k("tools"),
                "give one of `tool` (one tool, id 0) and `tools` (a list, ids 0, 1, …), \
                 not both",
            ));
        }
        (Some(t), None) => (std::slice::from_ref(t), false),
        (None, Some(ts)) => (ts.as_slice(), true),
        (None, None) => (&default_tool, false),
    };
    if files.is_empty() {
        return Err(ctx.invalid(
            &root.k("tools"),
            "`tools` lists no tool: give at least one, or use `tool`",
        ));
    }
    if files.len() > crate::model::TOOL_CAPACITY {
        return Err(ctx.invalid(
            &root.k("tools"),
            format!(
                "`tools` lists {} tools; the loop has room for {} (model::TOOL_CAPACITY)",
                files.len(),
                crate::model::TOOL_CAPACITY
            ),
        ));
    }
    let mut tools = Vec::with_capacity(files.len());
    for (i, t) in files.iter().enumerate() {
        let p = if list {
            root.k("tools").i(i)
        } else {
            root.k("tool")
        };
        tools.push(tool(ctx, &p, t, voxel_size, scale)?);
    }
    let (first, more) = tools.split_first().expect("at least one tool");
    let cut = cutting::cut_params(ctx, &root.k("cutting"), &f.cutting)?;
    let mut realtime = realtime::rt_params(ctx, &root.k("realtime"), &f.realtime, params.timestep)?;
    realtime.coupling = first.spec.coupling;

    Ok(Scene {
        name,
        file: ctx.file.to_path_buf(),
        grid,
        materials,
        material_names,
        components,
        anchors,
        max_level,
        capacity,
        params,
        tool: first.spec.shape,
        tool_mode: first.spec.mode,
        device_frame: first.device_frame,
        more_tools: more.to_vec(),
        cut,
        realtime,
    })
}

/// One entry of `tools` (or the one `tool`) at `p`.
fn tool(
    ctx: &Ctx,
    p: &P,
    t: &ToolFile,
    voxel_size: f64,
    scale: f64,
) -> Result<SceneTool, ConfigError> {
    let shape = model::tool_shape(ctx, &p.k("shape"), t, voxel_size, scale)?;
    let device_frame = device::device_frame(ctx, &p.k("device_frame"), t.device_frame.as_ref())?;
    let coupling = device::coupling(ctx, &p.k("coupling"), t.coupling.as_ref())?;
    let mode = match t.mode {
        None | Some(ToolModeFile::Push) => ToolMode::Push,
        Some(ToolModeFile::Grasp) => ToolMode::Grasp,
        Some(ToolModeFile::Blade) if shape.has_edge() => ToolMode::Blade,
        Some(ToolModeFile::Blade) => {
            return Err(ctx.invalid(
                &p.k("mode"),
                "a `Blade` cuts along a capsule's axis: give this tool \
                 `shape: Capsule(radius: …, half_length: …)`, or another mode",
            ));
        }
    };
    Ok(SceneTool {
        spec: crate::rt::ToolSpec {
            shape,
            mode,
            coupling,
        },
        device_frame,
    })
}
