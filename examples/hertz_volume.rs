//! Where the volume change of a Hertz dent goes in the voxel model: the
//! validate case's block and ball (`grm validate --case hertz --model
//! voxel --mode implicit`), stepped to a fixed tick count, then per voxel
//! the corner Jacobians `J_c` (the volume ratio of the three edges at
//! each corner): their mean over the voxel (what the element's volume
//! term sees, to first order) and their spread about it (what it does not
//! see: non-affine, within-element volume change). Prints the sums
//! `Σ ½ λ h³ mean²` and `Σ ½ λ h³ spread²` near the contact and in all.
//!
//! `cargo run --release --example hertz_volume -- R NU TICKS [grm]`
//! (defaults 6 0.45 1500, the voxel model; `grm`: the GRM, whose voxels
//! of the lattice — every corner a vertex — are the ones summed).
//! `docs/model.md`, "Why Hertz does not feel ν", has its figures.

use std::collections::HashMap;

use grm::cut::CutParams;
use grm::layout::{Anchor, BuildOptions, deepest_level};
use grm::model::{Damping, Material, Mode, Params, ToolShape};
use grm::rt::{ClockKind, Pose, RtParams, Sim, SimOptions, SimScene};
use grm::volume::VoxelGrid;
use nalgebra::Isometry3;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let r_vox: u32 = a.get(1).map_or(6, |s| s.parse().unwrap());
    let nu: f64 = a.get(2).map_or(0.45, |s| s.parse().unwrap());
    let ticks: u64 = a.get(3).map_or(1500, |s| s.parse().unwrap());
    let voxel_model = a.get(4).is_none_or(|s| s != "grm");
    let e = 5000.0;
    let h = 1e-3;
    let (w, ht) = (5 * r_vox, (9 * r_vox).div_ceil(2));
    let r = r_vox as f64 * h;
    let d = r / 5.0;
    let (wm, hm) = (w as f64 * h, ht as f64 * h);
    let grid = VoxelGrid::full([w, w, ht], h);
    // Damping as validate's: 1.4 times the column's lowest mode.
    let omega = std::f64::consts::PI / (2.0 * hm) * (e / 1000.0f64).sqrt();
    let materials = [Material {
        youngs_modulus: e,
        poisson: nu,
        density: 1000.0,
        damping: Damping::from_rate(1.4 * omega),
        failure_stress: f64::MAX,
    }];
    let anchors = [Anchor::HalfSpace {
        point: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
    }];
    let mut layout = BuildOptions::plain(deepest_level([w, w, ht]));
    layout.densities = vec![1000.0];
    layout.anchors = anchors.to_vec();
    let scene = SimScene {
        name: "hertz-volume",
        grid: &grid,
        layout,
        materials: &materials,
        anchors: &anchors,
        params: Params {
            mode: Mode::Implicit {
                iterations: 10,
                rho: 0.0,
            },
            gravity: [0.0; 3],
            ..Params::default()
        },
        tool: ToolShape::Sphere { radius: r as f32 },
        tool_mode: grm::cut::ToolMode::Push,
        more_tools: Vec::new(),
        cut: CutParams {
            tearing: false,
            ..CutParams::default()
        },
        realtime: RtParams {
            rate_hz: 1000.0,
            fit: grm::rt::Fit::Off,
            ..RtParams::default()
        },
    };
    let opts = SimOptions {
        voxel_model,
        clock: ClockKind::Virtual,
        fixed_iterations: true,
        ..SimOptions::default()
    };
    let (mut sim, controls) = Sim::new(scene, opts)?;
    let ramp = 200u64;
    let mut force = 0.0;
    for t in 0..ticks {
        let depth = d * (t as f64 / ramp as f64).min(1.0);
        let p = Isometry3::translation(
            (wm / 2.0) as f32,
            (wm / 2.0) as f32,
            (hm + r - depth) as f32,
        );
        controls.pose(Pose::at(t, &p));
        force = sim.tick().unwrap().tool_force[2] as f64;
    }
    let model = &sim.tissue.model;
    let state = &sim.tissue.state;
    let mut at: HashMap<[i64; 3], usize> = HashMap::new();
    for i in 0..model.vertex_count() {
        let p = model
            .rest_position(i)
            .map(|x| (x as f64 / h).round() as i64);
        at.insert(p, i);
    }
    let pos = |i: usize| -> [f64; 3] {
        let q = state.position(model, i);
        [q[0] as f64, q[1] as f64, q[2] as f64]
    };
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let lam = if nu > 0.0 { lambda } else { e / 3.0 }; // a scale for ν 0
    let ac = (r * d).sqrt() / h; // contact radius, voxels
    let (mut mean_all, mut spread_all, mut mean_near, mut spread_near) = (0.0, 0.0, 0.0, 0.0);
    let mut dv_all = 0.0;
    for x in 0..w as i64 {
        for y in 0..w as i64 {
            for z in 0..ht as i64 {
                let c = |dx: i64, dy: i64, dz: i64| at.get(&[x + dx, y + dy, z + dz]).copied();
                let mut js = Vec::with_capacity(8);
                let mut ok = true;
                for k in 0..8 {
                    let (i, j, l) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
                    let (Some(o), Some(ex), Some(ey), Some(ez)) =
                        (c(i, j, l), c(1 - i, j, l), c(i, 1 - j, l), c(i, j, 1 - l))
                    else {
                        ok = false;
                        break;
                    };
                    let po = pos(o);
                    let sgn = [1 - 2 * i, 1 - 2 * j, 1 - 2 * l].map(|s| s as f64);
                    let ed = |v: usize, s: f64| -> [f64; 3] {
                        let p = pos(v);
                        [0, 1, 2].map(|k| (p[k] - po[k]) * s / h)
                    };
                    let (a1, a2, a3) = (ed(ex, sgn[0]), ed(ey, sgn[1]), ed(ez, sgn[2]));
                    let det = a1[0] * (a2[1] * a3[2] - a2[2] * a3[1])
                        - a1[1] * (a2[0] * a3[2] - a2[2] * a3[0])
                        + a1[2] * (a2[0] * a3[1] - a2[1] * a3[0]);
                    js.push(det - 1.0);
                }
                if !ok {
                    continue;
                }
                let m = js.iter().sum::<f64>() / 8.0;
                let s2 = js.iter().map(|j| (j - m) * (j - m)).sum::<f64>() / 8.0;
                let em = 0.5 * lam * h * h * h * m * m;
                let es = 0.5 * lam * h * h * h * s2;
                mean_all += em;
                spread_all += es;
                dv_all += m * h * h * h;
                let (cx, cy) = (
                    x as f64 + 0.5 - w as f64 / 2.0,
                    y as f64 + 0.5 - w as f64 / 2.0,
                );
                let near =
                    (cx * cx + cy * cy).sqrt() < 2.0 * ac && (ht as i64 - z) as f64 <= 2.0 * ac;
                if near {
                    mean_near += em;
                    spread_near += es;
                }
            }
        }
    }
    let work = 0.4 * force * d;
    println!(
        "R {r_vox} nu {nu} ticks {ticks} {}: force {:.4} mN, work 2/5 F d {:.4e} J",
        if voxel_model {
            "voxel"
        } else {
            "grm (voxels of the lattice only)"
        },
        force * 1e3,
        work
    );
    println!(
        "  ½ λ h³ (mean J − 1)²: all {mean_all:.4e} J, near {mean_near:.4e} J; ½ λ h³ spread²: all {spread_all:.4e} J, near {spread_near:.4e} J (λ {lam:.0} Pa{}); ΔV {:.4e} m³",
        if nu > 0.0 { "" } else { ", E/3 as a scale" },
        dv_all
    );
    Ok(())
}
