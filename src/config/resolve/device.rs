//! The `tool.device_frame` key: where a tracker's device coordinates sit
//! in the grid (`ipc::DeviceFrame`; docs/config.md, docs/ipc.md "Frames");
//! and `tool.coupling`, the device's virtual coupling to the tool
//! (`rt::CouplingParams`; docs/realtime.md "Virtual coupling").

use super::super::check::{Ctx, P};
use super::super::error::ConfigError;
use super::super::raw::{CouplingFile, DeviceFrameFile};
use super::super::rotation::axis_angle;
use crate::bounds::Reals;
use crate::ipc::DeviceFrame;
use crate::rt::{CouplingParams, LATENCY_CAPACITY};

/// Grid metres per device unit: any positive factor a device would need.
const SCALE: Reals = Reals::above(0.0, 1e6);
/// Coupling stiffness and the device's stiffest spring, N/m.
const STIFFNESS: Reals = Reals::above(0.0, 1e8);
/// Coupling damping, N·s/m.
const DAMPING: Reals = Reals::closed(0.0, 1e5);
/// The device's largest force, N.
const FORCE: Reals = Reals::above(0.0, 1e5);
/// The ramp after a park, s.
const RAMP: Reals = Reals::closed(0.0, 60.0);

pub(super) fn coupling(
    ctx: &Ctx,
    p: &P,
    f: Option<&CouplingFile>,
) -> Result<Option<CouplingParams>, ConfigError> {
    let Some(f) = f else {
        return Ok(None);
    };
    let d = CouplingParams::default();
    let get = |key: &str, v: Option<f64>, default: f64, range: Reals, what: &str| match v {
        Some(v) => ctx.range(&p.k(key), v, range, what),
        None => Ok(default),
    };
    Ok(Some(CouplingParams {
        stiffness: get(
            "stiffness",
            f.stiffness,
            d.stiffness,
            STIFFNESS,
            "a stiffness (N/m)",
        )?,
        damping: get(
            "damping",
            f.damping,
            d.damping,
            DAMPING,
            "a damping (N·s/m)",
        )?,
        max_force: get("max_force", f.max_force, d.max_force, FORCE, "a force (N)")?,
        max_stiffness: get(
            "max_stiffness",
            f.max_stiffness,
            d.max_stiffness,
            STIFFNESS,
            "a stiffness (N/m)",
        )?,
        max_damping: get(
            "max_damping",
            f.max_damping,
            d.max_damping,
            DAMPING,
            "a damping (N·s/m)",
        )?,
        passivity: f.passivity.unwrap_or(d.passivity),
        latency_ticks: match f.latency_ticks {
            Some(n) if n as usize >= LATENCY_CAPACITY => {
                return Err(ctx.invalid(
                    &p.k("latency_ticks"),
                    format!(
                        "the observer pairs motions with forces at most {} ticks late, got {n}",
                        LATENCY_CAPACITY - 1
                    ),
                ));
            }
            Some(n) => n,
            None => d.latency_ticks,
        },
        ramp_s: get("ramp_s", f.ramp_s, d.ramp_s, RAMP, "a time (s)")?,
    }))
}

pub(super) fn device_frame(
    ctx: &Ctx,
    p: &P,
    f: Option<&DeviceFrameFile>,
) -> Result<DeviceFrame, ConfigError> {
    let Some(f) = f else {
        return Ok(DeviceFrame::default());
    };
    let scale = match f.scale {
        Some(s) => ctx.range(&p.k("scale"), s, SCALE, "the device frame's scale")?,
        None => 1.0,
    };
    let q = match (f.rotation, &f.axis_angle) {
        (Some(_), Some(_)) => {
            return Err(ctx.invalid(
                &p.k("axis_angle"),
                "give one of `rotation` and `axis_angle`",
            ));
        }
        (Some(q), None) => {
            let len = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !(len.is_finite() && len > 1e-9) {
                return Err(ctx.invalid(
                    &p.k("rotation"),
                    "the rotation must be a non-zero quaternion (w, x, y, z)",
                ));
            }
            q.map(|x| x / len)
        }
        (None, Some(r)) => {
            let q = axis_angle(ctx, &p.k("axis_angle"), r)?;
            [q.w, q.i, q.j, q.k]
        }
        (None, None) => [1.0, 0.0, 0.0, 0.0],
    };
    let offset = ctx.point(&p.k("offset"), f.offset.unwrap_or_default())?;
    Ok(DeviceFrame {
        scale: scale as f32,
        rotation: q.map(|x| x as f32),
        offset: offset.map(|x| x as f32),
    })
}
