//! Issue 17, virtual coupling (`tool.coupling`, src/rt/coupling.rs), on
//! the virtual clock, in-process: a stub device — a mass on a spring that
//! a hand pushes with a constant force — sends its pose each tick and is
//! integrated at the loop's 1 kHz under the force it gets back, pressing
//! the library's stiffest tissue (vessel wall, 0.5 MPa) for 10 s.
//!
//! What it caught: without a coupling the tool is the device's pose, and
//! a tool that comes back inside the tissue after a park kicks (about
//! ten times the steady force); a coupling too stiff for the rate without
//! the passivity observer pumps energy into the device.

use std::path::Path;

use grm::config;
use grm::rt::{
    ClockKind, Controls, CouplingTotals, Outlet, Pose, Scheduling, Sim, SimOptions, TickOut,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// A 16 mm cube of vessel wall on its held bottom face, a 3 mm ball, the
/// tool's top speed raised so that an unstable device's poses are still
/// taken (the test is of the coupling, not of the jump filter).
fn scene(coupling: &str) -> config::Scene {
    let src = format!(
        "Scene(
            volume: (voxel_size: 0.001, dims: (16, 16, 16),
                     shapes: [Add(Box(min: (0, 0, 0), max: (16, 16, 16)))]),
            material: (material: \"vessel_wall\"),
            anchors: [HalfSpace(point: (0, 0, 0), normal: (0, 0, 1))],
            tool: (shape: Sphere(radius: 3){coupling}),
            realtime: (max_tool_speed: 100.0),
        )"
    );
    config::parse(&src, Path::new("coupling-cube-16.ron"), None).unwrap()
}

fn coupled(k: f64, b: f64, passivity: bool) -> String {
    format!(
        ", coupling: (stiffness: {k}, damping: {b}, max_force: {MAX_FORCE}, \
         max_stiffness: 1e6, passivity: {passivity})"
    )
}

const MAX_FORCE: f64 = 40.0;
const RATE: f64 = 1000.0;
/// The device: 0.1 kg on a 1 N/m spring whose rest puts the ball on the
/// tissue's top (z = 16 mm), lightly damped, pushed down with 4 mN (free,
/// it would settle 4 mm lower: in the tissue, which holds it at about
/// 2.5 mm; the model's contact reaction is millinewtons).
const MASS: f64 = 0.1;
const SPRING: f64 = 1.0;
const DAMPING: f64 = 0.01;
const PUSH: f64 = 0.004;
const REST_Z: f64 = 0.019;

/// Its energy can never pass what the push puts in: from rest, a passive
/// world holds `½ m v² + ½ k x² ≤ F x`, so `x ≤ 2F/k` and the energy
/// `≤ 2F²/k` (32 µJ).
const BOUND_J: f64 = 2.0 * PUSH * PUSH / SPRING;

/// The stub device as the loop's outlet: its pose in before each tick,
/// the force it gets out after, one 1 ms step of its own in between.
struct Device {
    z: f64,
    v: f64,
    seq: u64,
    max_force: f64,
    max_energy: f64,
    energy: f64,
}

impl Device {
    fn new() -> Self {
        Device {
            z: REST_Z,
            v: 0.0,
            seq: 0,
            max_force: 0.0,
            max_energy: 0.0,
            energy: 0.0,
        }
    }
}

impl Outlet for Device {
    fn poll(&mut self, controls: &Controls) {
        self.seq += 1;
        let pose = Isometry3::from_parts(
            Translation3::new(0.008, 0.008, self.z as f32),
            UnitQuaternion::identity(),
        );
        controls.pose(Pose::at(self.seq, &pose));
    }

    fn publish(&mut self, out: &TickOut<'_>) {
        let f = out.feedback.force;
        let m = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.max_force = self.max_force.max(m);
        let dt = 1.0 / RATE;
        let x = self.z - REST_Z;
        let a = (-PUSH + f[2] - SPRING * x - DAMPING * self.v) / MASS;
        self.v += a * dt;
        self.z += self.v * dt;
        let x = self.z - REST_Z;
        self.energy = 0.5 * MASS * self.v * self.v + 0.5 * SPRING * x * x;
        self.max_energy = self.max_energy.max(self.energy);
    }
}

/// Ticks `seconds` of the device pressing the tissue with `coupling`.
fn press(coupling: &str, seconds: f64) -> (Device, Sim) {
    let scene = scene(coupling);
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, _controls) = Sim::new(&scene, opts).unwrap();
    let mut device = Device::new();
    for _ in 0..(seconds * RATE) as u64 {
        sim.tick_with(&mut device).unwrap();
        if !device.energy.is_finite() || device.energy > 1e3 {
            break;
        }
    }
    (device, sim)
}

#[test]
fn a_stub_device_pressing_stiff_tissue_through_the_coupling_stays_bounded() {
    let (d, _) = press(&coupled(400.0, 1.0, true), 10.0);
    eprintln!(
        "max energy {} J, max force {} N, z {}",
        d.max_energy, d.max_force, d.z
    );
    assert!(d.max_energy <= BOUND_J, "{} J", d.max_energy);
    // It pressed: it rests in the tissue, held up by it.
    assert!(d.z < REST_Z - 0.001, "{}", d.z);
    assert!(d.z > REST_Z - 2.0 * PUSH / SPRING, "{}", d.z);
    assert!(d.max_force > 0.5 * PUSH, "{} N", d.max_force);
}

#[test]
fn the_device_force_never_passes_max_force() {
    let (d, _) = press(
        ", coupling: (stiffness: 400, max_force: 0.002, passivity: false)",
        2.0,
    );
    assert!(d.max_force <= 0.002 * (1.0 + 1e-12), "{} N", d.max_force);
    assert!(d.max_force > 0.001, "{} N", d.max_force);
}

/// The stub device through the coupling alone against a stiff penalty
/// wall (50 kN/m below z = 0) standing in for tissue: the model's contact
/// gives millinewtons for millimetres (above), too soft for any coupling
/// to go unstable against, so the wall is what a stiff contact would be.
/// The device moves continuously (`substeps` steps of its own a tick)
/// under each force it gets, held for a tick, `delay` ticks after the
/// tick that computed it: its round trip is `delay + 1` periods. The
/// observer is told that delay (`latency_ticks`). Returns the device's
/// largest energy over `seconds`, as a share of what a passive world
/// allows.
fn against_a_wall(k: f64, passivity: bool, seconds: f64, substeps: u32, delay: usize) -> f64 {
    against_a_wall_with_totals(k, passivity, seconds, substeps, delay).0
}

/// [`against_a_wall`], with what the passivity controller did.
fn against_a_wall_with_totals(
    k: f64,
    passivity: bool,
    seconds: f64,
    substeps: u32,
    delay: usize,
) -> (f64, CouplingTotals) {
    use grm::model::Feedback;
    use grm::rt::{Coupling, CouplingParams};
    let mut c = Coupling::new(CouplingParams {
        stiffness: k,
        damping: 0.0,
        max_force: 1e3,
        max_stiffness: 1e9,
        max_damping: CouplingParams::default().max_damping,
        passivity,
        latency_ticks: delay as u32,
        ramp_s: 0.0,
    });
    let (push, spring, mass, rest) = (1.0, 50.0, 0.1, 0.005);
    let bound = 2.0 * push * push / spring;
    let dt = 1.0 / RATE;
    let (mut z, mut v, mut max_e) = (rest, 0.0f64, 0.0f64);
    let mut queue = std::collections::VecDeque::new();
    for _ in 0..(seconds * RATE) as u64 {
        let p = c.advance([0.0, 0.0, z], dt, 1.0);
        let pen = (-p[2]).max(0.0);
        let tissue = Feedback {
            force: [0.0, 0.0, 5e4 * pen],
            contacts: (pen > 0.0) as u32,
            ..Feedback::default()
        };
        let f_now = c.feel(&tissue, dt);
        queue.push_back(f_now);
        let f = if queue.len() > delay {
            queue.pop_front().unwrap()
        } else {
            [0.0; 3]
        };
        let h = dt / substeps as f64;
        for _ in 0..substeps {
            v += (-push + f[2] - spring * (z - rest)) / mass * h;
            z += v * h;
        }
        let e = 0.5 * mass * v * v + 0.5 * spring * (z - rest).powi(2);
        max_e = max_e.max(e);
        if e > 1e3 * bound {
            break;
        }
    }
    (max_e / bound, c.totals)
}

#[test]
fn a_stiff_wall_through_the_coupling_stays_bounded_from_soft_to_too_stiff_for_the_rate() {
    // A bare virtual wall of 20 kN/m or more sampled at 1 kHz on 0.1 kg
    // is past what the rate holds; through the massless proxy, solved
    // implicitly against the wall, a device that holds each force for
    // the tick after it stays within the bound with the passivity
    // observer on and off — stepped once a tick or continuously.
    for substeps in [1, 10] {
        for k in [400.0, 2e3, 2e4, 1e5] {
            for passivity in [false, true] {
                let e = against_a_wall(k, passivity, 10.0, substeps, 0);
                assert!(
                    e <= 1.0,
                    "k {k} N/m, {substeps} substeps, passivity {passivity}: {e} of the bound"
                );
            }
        }
    }
}

#[test]
fn a_device_three_periods_away_is_unstable_without_the_observer_and_held_with_it() {
    // Held two ticks longer (a round trip of three periods), the sampled
    // coupling puts energy into the device faster than anything takes it
    // out: without the observer it grows past a hundred times what a
    // passive world allows within 10 s; with it, the controller damps
    // what the observer sees the device gain and it stays within.
    for k in [400.0, 2e3] {
        let bare = against_a_wall(k, false, 10.0, 10, 2);
        let (held, totals) = against_a_wall_with_totals(k, true, 10.0, 10, 2);
        eprintln!(
            "k {k} N/m: {bare} of the bound without the observer, {held} with it \
             ({} ticks damped, {} J taken out)",
            totals.damped_ticks, totals.removed_j
        );
        assert!(bare > 100.0, "k {k} N/m without the observer: {bare}");
        assert!(held <= 1.0, "k {k} N/m with the observer: {held}");
        assert!(totals.damped_ticks > 0 && totals.removed_j > 0.0);
    }
}

/// A held device: approaches 3 mm into the tissue over 1 s, holds 1 s,
/// stops sending for 400 ms (parked after 250), then sends the same pose
/// again for 600 ms. Returns the steady force before the park, the
/// largest in the 600 ticks after it comes back, and the mean of the last
/// 100 of them (N), and the report's coupling totals.
fn back_after_a_park(coupling: &str) -> (f64, f64, f64, Option<CouplingTotals>) {
    struct Held {
        t: u64,
        force: f64,
    }
    impl Outlet for Held {
        fn poll(&mut self, controls: &Controls) {
            let t = self.t;
            if (2000..2400).contains(&t) {
                return;
            }
            let z = 0.0195 - 0.003 * (t as f64 / 1000.0).min(1.0);
            let pose = Isometry3::from_parts(
                Translation3::new(0.008, 0.008, z as f32),
                UnitQuaternion::identity(),
            );
            controls.pose(Pose::at(t + 1, &pose));
        }
        fn publish(&mut self, out: &TickOut<'_>) {
            self.force = out.feedback.force.iter().map(|x| x * x).sum::<f64>().sqrt();
        }
    }
    let scene = scene(coupling);
    let opts = SimOptions {
        clock: ClockKind::Virtual,
        ..SimOptions::default()
    };
    let (mut sim, _controls) = Sim::new(&scene, opts).unwrap();
    let mut held = Held { t: 0, force: 0.0 };
    let (mut steady, mut after, mut settled) = (0.0, 0.0f64, 0.0);
    for t in 0..3000 {
        held.t = t;
        sim.tick_with(&mut held).unwrap();
        if (1900..2000).contains(&t) {
            steady += held.force / 100.0;
        }
        if t >= 2400 {
            after = after.max(held.force);
        }
        if t >= 2900 {
            settled += held.force / 100.0;
        }
    }
    let totals = sim.report(Scheduling::default()).coupling;
    (steady, after, settled, totals)
}

#[test]
fn a_tool_back_inside_the_tissue_after_a_park_ramps_in_instead_of_kicking() {
    let (steady, kick, _, none) = back_after_a_park("");
    assert_eq!(none, None, "no coupling, no totals in the report");
    // The default coupling: a 0.2 s ramp.
    let (c_steady, c_after, c_settled, totals) = back_after_a_park(", coupling: ()");
    // The report says the tool came back once, by a ramp.
    assert_eq!(totals.map(|t| t.ramps), Some(1));
    eprintln!(
        "bare: {steady} N then a {kick} N peak; coupled: {c_steady} N, \
         then a {c_after} N peak, settling at {c_settled} N"
    );
    // Bare, the tool reappears 3 mm inside relaxed tissue and the first
    // tick pushes it all out at once (2.7x the steady force here).
    assert!(kick > 2.0 * steady, "{kick} N against {steady} N");
    // Coupled, the proxy comes back from where it last touched nothing
    // and the force rises to the steady one without passing it by more
    // than the steady force's own ripple...
    assert!(c_steady > 0.0);
    assert!(
        c_after <= 1.2 * c_steady,
        "{c_after} N against {c_steady} N"
    );
    // ...and it does come back in: the tool presses as before.
    assert!(
        (c_settled - c_steady).abs() <= 0.1 * c_steady,
        "{c_settled} N against {c_steady} N"
    );
}

#[test]
fn a_round_trip_longer_than_the_observer_remembers_is_an_error_naming_the_key() {
    let src = "Scene(
        volume: (voxel_size: 0.001, dims: (4, 4, 4), shapes: [Add(Box(min: (0, 0, 0), max: (4, 4, 4)))]),
        tool: (shape: Sphere(radius: 1), coupling: (latency_ticks: 8)),
    )";
    let e = config::parse(src, Path::new("late.ron"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("tool.coupling.latency_ticks"), "{e}");
    assert!(e.contains("at most 7"), "{e}");
    let ok = src.replace("latency_ticks: 8", "latency_ticks: 7");
    config::parse(&ok, Path::new("late.ron"), None).unwrap();
}
