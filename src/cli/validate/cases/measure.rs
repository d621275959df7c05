//! The measurements: a sag (the column, the cantilever), the lateral
//! strain of a compressed block, the force of a pressed ball.

use super::*;

pub(super) fn sim_timestep(sim: &Sim) -> f64 {
    model(sim).params().timestep
}

/// A body under gravity: the sag of the face at lattice coordinate
/// `end` on `axis` (its mean downward displacement).
pub(super) fn sag(
    setup: &Setup,
    sc: &Scene,
    e: f64,
    voxel: bool,
    axis: usize,
    end: i64,
    progress: &dyn Fn(u64),
) -> anyhow::Result<Measured> {
    let (mut sim, controls) = build(setup, sc, e, voxel)?;
    let face = vertices(&sim, |p| p[axis] == end);
    let schedule = Schedule {
        window: setup.ticks(settle::WINDOW_S),
        ramp: 0,
        cap: setup.ticks(setup.cap_s()),
        floor: 0.0,
        pose: &|_| None,
        measure: &|sim, _| -mean_u(sim, &face, 2),
        progress,
    };
    let rest = settle::to_rest(&mut sim, &controls, &schedule);
    Ok(Measured {
        rest,
        sim,
        geometry: serde_json::Value::Null,
        tool: None,
    })
}

/// A block on an anchored base, compressed by [`POISSON_STRAIN`] under a
/// plate (a ball of [`PLATE_RADIUS_M`]): ν = −lateral / axial strain,
/// both measured away from the base and the plate — the lateral strain
/// across the block at half height, the axial one between a quarter and
/// three quarters of it, on the side faces.
pub(super) fn poisson(
    setup: &Setup,
    e: f64,
    voxel: bool,
    progress: &dyn Fn(u64),
) -> anyhow::Result<Measured> {
    let (w, ht) = if setup.quick { (6i64, 12i64) } else { (12, 24) };
    let (wm, hm) = (w as f64 * VOXEL_M, ht as f64 * VOXEL_M);
    let sc = Scene {
        dims: [w as u32, w as u32, ht as u32],
        anchor: base(2),
        gravity: 0.0,
        damping: DAMPING_PER_OMEGA * a::column_omega(setup.held(e), setup.density, hm),
        tool: ToolShape::Sphere {
            radius: PLATE_RADIUS_M as f32,
        },
    };
    let (mut sim, controls) = build(setup, &sc, e, voxel)?;
    let side = |p: [i64; 3]| p[0] == 0 || p[0] == w || p[1] == 0 || p[1] == w;
    let (z1, zm, z2) = (ht / 4, ht / 2, 3 * ht / 4);
    let lo = vertices(&sim, |p| p[2] == z1 && side(p));
    let hi = vertices(&sim, |p| p[2] == z2 && side(p));
    let faces: [Vec<usize>; 4] = [
        vertices(&sim, |p| p[2] == zm && p[0] == 0),
        vertices(&sim, |p| p[2] == zm && p[0] == w),
        vertices(&sim, |p| p[2] == zm && p[1] == 0),
        vertices(&sim, |p| p[2] == zm && p[1] == w),
    ];
    let ramp = setup.ticks(RAMP_S);
    let depth = POISSON_STRAIN * hm;
    let centre = wm / 2.0;
    let pose = move |tick: u64| {
        let d = depth * (tick as f64 / ramp as f64).min(1.0);
        let z = hm + PLATE_RADIUS_M - d;
        Some(Isometry3::translation(
            centre as f32,
            centre as f32,
            z as f32,
        ))
    };
    let measure = |sim: &Sim, _: &_| {
        let axial = (mean_u(sim, &hi, 2) - mean_u(sim, &lo, 2)) / ((z2 - z1) as f64 * VOXEL_M);
        let lateral = ((mean_u(sim, &faces[1], 0) - mean_u(sim, &faces[0], 0))
            + (mean_u(sim, &faces[3], 1) - mean_u(sim, &faces[2], 1)))
            / (2.0 * wm);
        if axial.abs() < 1e-9 {
            0.0
        } else {
            -lateral / axial
        }
    };
    let schedule = Schedule {
        window: setup.ticks(settle::WINDOW_S),
        ramp,
        cap: setup.ticks(setup.cap_s()),
        floor: 1.0,
        pose: &pose,
        measure: &measure,
        progress,
    };
    let rest = settle::to_rest(&mut sim, &controls, &schedule);
    let geometry = json!({
        "width_m": wm, "height_m": hm, "strain": POISSON_STRAIN,
        "plate_radius_m": PLATE_RADIUS_M,
    });
    let tool = pose(rest.ticks).map(|p| grm::model::Tool::posed(sc.tool, &p));
    Ok(Measured {
        rest,
        sim,
        geometry,
        tool,
    })
}

/// A ball of radius R pressed d = R/5 into the top of a block anchored at
/// its base, no gravity: the tool force (the feedback) at rest; with R
/// and d. The block is 5 R across and 4.5 R deep (the contact radius
/// `√(R d)` is R/√5: 11.2 and 10.1 contact radii).
pub(super) fn hertz(
    setup: &Setup,
    e: f64,
    voxel: bool,
    progress: &dyn Fn(u64),
) -> anyhow::Result<(Measured, f64, f64)> {
    // Full: R 8 mm (`--radius`), d 1.6 mm, contact radius 3.6 mm (3.6
    // voxels); the block 40 × 40 × 36 voxels.
    let (w, ht, r_vox) = if setup.quick {
        (16u32, 12u32, 4.0)
    } else {
        let r = setup.hertz_radius_voxels;
        (5 * r, (9 * r).div_ceil(2), r as f64)
    };
    let r = r_vox * VOXEL_M;
    let d = r / 5.0;
    let (wm, hm) = (w as f64 * VOXEL_M, ht as f64 * VOXEL_M);
    let sc = Scene {
        dims: [w, w, ht],
        anchor: base(2),
        gravity: 0.0,
        damping: DAMPING_PER_OMEGA * a::column_omega(setup.held(e), setup.density, hm),
        tool: ToolShape::Sphere { radius: r as f32 },
    };
    let (mut sim, controls) = build(setup, &sc, e, voxel)?;
    let ramp = setup.ticks(RAMP_S);
    let pose = move |tick: u64| {
        let depth = d * (tick as f64 / ramp as f64).min(1.0);
        Some(Isometry3::translation(
            (wm / 2.0) as f32,
            (wm / 2.0) as f32,
            (hm + r - depth) as f32,
        ))
    };
    let schedule = Schedule {
        window: setup.ticks(settle::WINDOW_S),
        ramp,
        cap: setup.ticks(setup.cap_s()),
        floor: 0.0,
        pose: &pose,
        measure: &|_, record| record.tool_force[2] as f64,
        progress,
    };
    let rest = settle::to_rest(&mut sim, &controls, &schedule);
    let a_c = a::hertz_contact_radius(r, d);
    let geometry = json!({
        "R_m": r, "d_m": d, "contact_radius_m": a_c,
        "width_m": wm, "depth_m": hm,
        "width_over_contact_radius": wm / a_c, "depth_over_contact_radius": hm / a_c,
    });
    Ok((
        Measured {
            rest,
            sim,
            geometry,
            tool: pose(rest.ticks).map(|p| grm::model::Tool::posed(sc.tool, &p)),
        },
        r,
        d,
    ))
}
