//! Virtual coupling (`tool.coupling`; docs/realtime.md "Virtual
//! coupling"): the simulated tool is a proxy tied to the device's pose by
//! a spring-damper, as in Colgate's virtual coupling. The device gets the
//! coupling's force, clamped to its limits, through a passivity observer
//! and controller (Hannaford and Ryu) that takes out the energy the
//! sampled loop would add. After a park the proxy comes back from where
//! it last touched nothing and ramps in.
//!
//! Everything here is a fixed set of numbers: a tick allocates nothing.

use super::sim::Sim;
use crate::model::Feedback;

/// The coupling's tunables, SI units (the `tool.coupling` key).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingParams {
    /// Spring between the device and the proxy, N/m (default: `400`).
    pub stiffness: f64,
    /// Damper between them, N·s/m (default: `1`).
    pub damping: f64,
    /// Largest force the device may be given, N (default: `8`).
    pub max_force: f64,
    /// Stiffest spring the device can render, N/m: the coupling's
    /// stiffness is held to it (default: `2000`).
    pub max_stiffness: f64,
    /// Largest damping the passivity controller may add, N·s/m: the
    /// device's own limit (default: `2`).
    pub max_damping: f64,
    /// The passivity observer and controller on (default: `true`).
    pub passivity: bool,
    /// Ticks between a force leaving the loop and the device holding it,
    /// beyond the one it is held for: the device's round trip in
    /// periods, less one (default: `0`, a device that holds each force
    /// from the tick it answers to the next, as an in-process outlet or
    /// a device reading feedback as soon as it is published). The
    /// observer pairs the device's motion with the force it moved
    /// under; up to [`LATENCY_CAPACITY`]` - 1`.
    pub latency_ticks: u32,
    /// How long a tool coming back after a park takes to ramp in from
    /// where it last touched nothing to the device's pose, s (default:
    /// `0.2`; 0: no ramp).
    pub ramp_s: f64,
}

impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            stiffness: 400.0,
            damping: 1.0,
            max_force: 8.0,
            max_stiffness: 2000.0,
            max_damping: 2.0,
            passivity: true,
            latency_ticks: 0,
            ramp_s: 0.2,
        }
    }
}

/// Forces the passivity observer remembers: the longest latency it can
/// pair a motion with is one less.
pub const LATENCY_CAPACITY: usize = 8;

/// What the passivity controller did over a run (the report's `coupling`
/// key).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct CouplingTotals {
    /// Ticks whose force the passivity controller damped.
    pub damped_ticks: u64,
    /// Energy its damping was set to take out, J (the observed deficits).
    pub removed_j: f64,
    /// Ticks whose force was clamped to `max_force`.
    pub clamped_ticks: u64,
    /// Ramps started (tools back after a park).
    pub ramps: u64,
}

/// The coupling's state between ticks, in the grid's frame (m, N).
#[derive(Debug, Clone, Copy, Default)]
pub struct Coupling {
    pub params: CouplingParams,
    /// Where the proxy is (`None` before the first pose).
    proxy: Option<[f64; 3]>,
    /// The proxy and the device a tick ago.
    proxy_before: [f64; 3],
    device: [f64; 3],
    device_before: [f64; 3],
    /// The point the proxy is drawn to this tick and a tick ago: the
    /// device, or on the ramp between `ramp_from` and the device.
    anchor: [f64; 3],
    anchor_before: [f64; 3],
    /// The tissue's reaction on the proxy the last two ticks, and the
    /// proxy where it felt the older one.
    reaction: [f64; 3],
    reaction_before: [f64; 3],
    felt_at: [f64; 3],
    /// The tissue's stiffness against the proxy, estimated from the
    /// reactions' change (N/m).
    tissue_stiffness: f64,
    /// The last proxy position that touched nothing.
    free: Option<[f64; 3]>,
    /// A ramp in progress: where from, and ticks into it.
    ramp_from: Option<[f64; 3]>,
    ramp_ticks: u64,
    /// Back from a park: the device's last pose is from before it, so
    /// its velocity starts at zero.
    fresh: bool,
    /// Energy into the virtual side through the device's port, J (the
    /// passivity observer).
    pub energy: f64,
    /// The forces given the last ticks, by tick modulo the capacity,
    /// and the ticks given.
    given: [[f64; 3]; LATENCY_CAPACITY],
    /// The energy each of them was damped to take out, J, and the sum of
    /// it over the forces given but not yet observed.
    damped: [f64; LATENCY_CAPACITY],
    pending: f64,
    ticks: u64,
    pub totals: CouplingTotals,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Coupling {
    pub fn new(params: CouplingParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// Where the proxy is, once a pose has placed it.
    pub fn proxy(&self) -> Option<[f64; 3]> {
        self.proxy
    }

    /// Forgets the proxy: the next pose places it at the device (a
    /// replay, whose recorded tool is already the proxy).
    pub fn forget(&mut self) {
        self.proxy = None;
    }

    /// The coupling spring the device can render, N/m.
    fn stiffness(&self) -> f64 {
        self.params.stiffness.min(self.params.max_stiffness)
    }

    /// A tool back from a park: the proxy starts where it last touched
    /// nothing (when it has) and ramps in to the device.
    pub fn unpark(&mut self) {
        if let (Some(free), true) = (self.free, self.params.ramp_s > 0.0) {
            self.proxy = Some(free);
            self.proxy_before = free;
            self.felt_at = free;
            self.reaction = [0.0; 3];
            self.reaction_before = [0.0; 3];
            // The ramp starts at rest where the proxy is: a spring and a
            // damper measured against where the device was before the
            // park would kick on the first tick back.
            self.anchor = free;
            self.anchor_before = free;
            self.ramp_from = Some(free);
            self.ramp_ticks = 0;
            self.fresh = true;
            self.totals.ramps += 1;
        } else {
            self.proxy = None;
        }
    }

    /// Moves the proxy for a tick whose device is at `device`, `dt`
    /// seconds after the last (the tick's period), and returns it.
    ///
    /// The proxy is massless: its step solves the coupling's balance
    /// `k (a − p) + b (ȧ − ṗ) + F = 0` implicitly in the spring and the
    /// damper, with the tissue's reaction `F` from the last tick and its
    /// stiffness estimated from how that reaction changed. The step is at
    /// most `max_step` (the tool's top speed over a tick).
    pub fn advance(&mut self, device: [f64; 3], dt: f64, max_step: f64) -> [f64; 3] {
        let Some(p) = self.proxy else {
            self.proxy = Some(device);
            self.proxy_before = device;
            self.device = device;
            self.device_before = device;
            self.anchor = device;
            self.anchor_before = device;
            self.felt_at = device;
            return device;
        };
        self.device_before = if self.fresh { device } else { self.device };
        self.fresh = false;
        self.device = device;
        self.anchor_before = self.anchor;
        self.anchor = match self.ramp_from {
            Some(from) => {
                self.ramp_ticks += 1;
                let s = (self.ramp_ticks as f64 * dt / self.params.ramp_s).min(1.0);
                if s >= 1.0 {
                    self.ramp_from = None;
                }
                // Smooth at both ends: the force starts and ends its rise
                // without a step in its rate.
                let s = s * s * (3.0 - 2.0 * s);
                [0, 1, 2].map(|i| from[i] + s * (device[i] - from[i]))
            }
            None => device,
        };
        self.estimate_tissue(p);
        let (k, b) = (self.stiffness(), self.params.damping);
        let e = sub(self.anchor, p);
        let va = sub(self.anchor, self.anchor_before);
        let denom = k + b / dt + self.tissue_stiffness;
        let mut step = [0, 1, 2].map(|i| (k * e[i] + b * va[i] / dt + self.reaction[i]) / denom);
        let len = dot(step, step).sqrt();
        if len > max_step {
            step = step.map(|x| x * max_step / len);
        }
        self.proxy_before = p;
        let p = [0, 1, 2].map(|i| p[i] + step[i]);
        self.proxy = Some(p);
        p
    }

    /// The tissue's stiffness from the last two reactions and where the
    /// proxy felt them: a secant (kept when the proxy hardly moved), held
    /// at the stiffest seen lately.
    fn estimate_tissue(&mut self, p: [f64; 3]) {
        let dp = sub(p, self.felt_at);
        let d2 = dot(dp, dp);
        if d2 > 1e-14 {
            let df = sub(self.reaction, self.reaction_before);
            let k = (-dot(df, dp) / d2).clamp(0.0, 1e7);
            // The stiffest seen lately, forgotten slowly: a secant that
            // lags a contact's onset would let the proxy overshoot into
            // it and bounce.
            self.tissue_stiffness = k.max(self.tissue_stiffness * 0.99);
            self.felt_at = p;
            self.reaction_before = self.reaction;
        }
    }

    /// Takes the tissue's reaction on the proxy this tick, and returns
    /// the force the device gets: the coupling's, clamped, passed through
    /// the passivity controller. `dt` as in [`Coupling::advance`].
    pub fn feel(&mut self, tissue: &Feedback, dt: f64) -> [f64; 3] {
        self.reaction = tissue.force;
        let Some(p) = self.proxy else {
            return [0.0; 3];
        };
        if tissue.contacts == 0 {
            self.free = Some(p);
        }
        let (k, b) = (self.stiffness(), self.params.damping);
        let vp = sub(p, self.proxy_before).map(|x| x / dt);
        let va = sub(self.anchor, self.anchor_before).map(|x| x / dt);
        let mut f = [0, 1, 2].map(|i| k * (p[i] - self.anchor[i]) + b * (vp[i] - va[i]));
        self.clamp(&mut f);
        let vd = sub(self.device, self.device_before).map(|x| x / dt);
        if self.params.passivity {
            // The observer: the energy the device has put into the virtual
            // side. The device moved from its last pose to this one under
            // a force given `latency_ticks + 1` ticks ago (held from
            // then), so that is the pair whose work counts — pairing the
            // motion with the force just computed would miss what holding
            // a force over a tick adds.
            let lag = self.params.latency_ticks as u64 + 1;
            if self.ticks >= lag {
                let i = ((self.ticks - lag) % LATENCY_CAPACITY as u64) as usize;
                self.energy -= dot(self.given[i], vd) * dt;
                self.pending -= self.damped[i];
            }
            // The controller: while the observed energy, with what the
            // forces already on their way were damped to take out, is
            // below zero, a damper on the device's motion that takes the
            // rest out over the tick the force is held.
            let v2 = dot(vd, vd);
            let deficit = self.energy + self.pending;
            let mut damped = 0.0;
            if deficit < 0.0 && v2 > 0.0 {
                // No more than the device can render: a damper on a
                // motion already a tick or more old, held for a tick,
                // stiffer than that would feed the oscillation it damps.
                let alpha = (-deficit / (dt * v2)).min(self.params.max_damping);
                f = [0, 1, 2].map(|i| f[i] - alpha * vd[i]);
                self.clamp(&mut f);
                damped = alpha * v2 * dt;
                self.totals.damped_ticks += 1;
                self.totals.removed_j += damped;
            }
            let i = (self.ticks % LATENCY_CAPACITY as u64) as usize;
            self.damped[i] = damped;
            self.pending += damped;
        }
        self.given[(self.ticks % LATENCY_CAPACITY as u64) as usize] = f;
        self.ticks += 1;
        f
    }

    fn clamp(&mut self, f: &mut [f64; 3]) {
        let m = dot(*f, *f).sqrt();
        if m > self.params.max_force {
            *f = f.map(|x| x * self.params.max_force / m);
            self.totals.clamped_ticks += 1;
        }
    }
}

impl Sim {
    /// Tool `id`'s position this tick: the proxy's when the scene couples
    /// its device to one, else the device's own.
    pub(super) fn couple(&mut self, id: usize, device: [f32; 3]) -> [f32; 3] {
        let dt = self.params.period_ns() as f64 * 1e-9;
        let max_step = self.params.max_tool_speed * dt * self.params.time_scale;
        match &mut self.tools[id].coupling {
            Some(c) => c
                .advance(device.map(f64::from), dt, max_step)
                .map(|x| x as f32),
            None => device,
        }
    }

    /// The feedback tool `id`'s device gets for a tick whose tissue pushed
    /// the tool with `tissue`: the coupling's force when the scene has
    /// one. A tick without the tool gives none.
    pub(super) fn device_feedback(&mut self, id: usize, tissue: Feedback, tool: bool) -> Feedback {
        let dt = self.params.period_ns() as f64 * 1e-9;
        match &mut self.tools[id].coupling {
            Some(c) if tool => Feedback {
                force: c.feel(&tissue, dt),
                ..tissue
            },
            Some(_) => Feedback::default(),
            None => tissue,
        }
    }
}
