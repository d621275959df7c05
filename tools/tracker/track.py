#!/usr/bin/env python3
"""grm's tool tracker in Python: a device's servo loop. At its own rate it
reads a device, sends its pose to a running `grm run --ipc` loop over
iceoryx2 shared memory, and applies the feedback force the loop sends
back to the device; the same shape as the C++ template
(tools/device/device.cpp). Two devices: a replay of a scripted trajectory
(a RON keyframe file, as `grm track --trajectory` reads; forces only
printed), or, without `--trajectory`, the stub `SpringMassDevice` (a
handle on a spring a simulated user pushes down, as in the C++ one).

    python tools/tracker/track.py --ipc-prefix NAME [--trajectory FILE]
        [--ipc-file-prefix P] [--voxel-size 0.001] [--rate 1000]
        [--seconds S] [--time-scale 1] [--origin 0.016,0.016,0.038]

The message layouts are docs/ipc.md's; they match grm's by type name,
size and alignment (checked at start-up).
"""

import argparse
import ctypes
import math
import re
import signal
import sys
import time

import iceoryx2 as iox2


class Pose(ctypes.Structure):
    """grm_Pose: 56 bytes, align 8 (docs/ipc.md)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("timestamp_ns", ctypes.c_uint64),
        ("position", ctypes.c_float * 3),
        ("orientation", ctypes.c_float * 4),
        ("mode", ctypes.c_uint8),
        ("buttons", ctypes.c_uint8),
        ("tool_id", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 9),
    ]

    @staticmethod
    def type_name() -> str:
        """The name grm's services match on."""
        return "grm_Pose"


class Feedback(ctypes.Structure):
    """grm_Feedback: 88 bytes, align 8 (docs/ipc.md)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("time_ns", ctypes.c_uint64),
        ("force", ctypes.c_double * 3),
        ("torque", ctypes.c_double * 3),
        ("contacts", ctypes.c_uint32),
        ("tool", ctypes.c_uint8),
        ("tool_id", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
        ("pose_seq", ctypes.c_uint64),
        ("pose_timestamp_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        """The name grm's services match on."""
        return "grm_Feedback"


MODES = {"Push": 2, "Blade": 3, "Grasp": 4}
# Subscriber buffers of grm's services (grm::ipc::{INPUT,FEEDBACK}_BUFFER):
# a client must open them with the same settings.
INPUT_BUFFER = 64
FEEDBACK_BUFFER = 256

NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def load_trajectory(path, voxel_size):
    """Keyframes `(t, position, orientation)` in metres, and the mode, from
    a trajectory file of docs/config.md (comments, `units`, `mode` and
    keyframes; the tool shape is the loop's business)."""
    text = re.sub(r"//[^\n]*", "", open(path, encoding="utf-8").read())
    scale = 1.0 if re.search(r"units\s*:\s*Metres", text) else voxel_size
    mode = re.search(r"mode\s*:\s*(Push|Blade|Grasp)", text)
    frames = []
    pat = (
        r"\(\s*t\s*:\s*(" + NUM + r")\s*,\s*position\s*:\s*\(\s*(" + NUM + r")\s*,\s*("
        + NUM + r")\s*,\s*(" + NUM + r")\s*\)(?:\s*,\s*orientation\s*:\s*\(\s*(" + NUM
        + r")\s*,\s*(" + NUM + r")\s*,\s*(" + NUM + r")\s*,\s*(" + NUM + r")\s*\))?\s*,?\s*\)"
    )
    for m in re.finditer(pat, text):
        t = float(m.group(1))
        p = [float(m.group(k)) * scale for k in (2, 3, 4)]
        q = [float(m.group(k)) for k in (5, 6, 7, 8)] if m.group(5) else [1.0, 0.0, 0.0, 0.0]
        n = math.sqrt(sum(x * x for x in q))
        frames.append((t, p, [x / n for x in q]))
    if not frames:
        sys.exit(f"track.py: {path}: no keyframes found")
    return frames, MODES[mode.group(1)] if mode else MODES["Push"]


def pose_at(frames, t):
    """Linear positions, normalised linear orientations (shorter arc)."""
    if t <= frames[0][0]:
        return frames[0][1], frames[0][2]
    for (t0, p0, q0), (t1, p1, q1) in zip(frames, frames[1:]):
        if t < t1:
            s = (t - t0) / (t1 - t0)
            if sum(a * b for a, b in zip(q0, q1)) < 0:
                q1 = [-x for x in q1]
            p = [a + (b - a) * s for a, b in zip(p0, p1)]
            q = [a + (b - a) * s for a, b in zip(q0, q1)]
            n = math.sqrt(sum(x * x for x in q))
            return p, [x / n for x in q]
    return frames[-1][1], frames[-1][2]


class Device:
    """What a device driver gives the servo loop."""

    def read(self, t):
        """The handle's pose at `t` (s since the loop started): a position
        (m) and a w-first unit quaternion, in the grid's frame."""
        raise NotImplementedError

    def apply(self, force):
        """Applies `force` (N, grid frame) to the handle until the next read."""


class ReplayDevice(Device):
    """A scripted trajectory, replayed at `time_scale`; it feels nothing."""

    def __init__(self, frames, time_scale):
        self.frames, self.time_scale = frames, time_scale

    def read(self, t):
        return pose_at(self.frames, t * self.time_scale)


class SpringMassDevice(Device):
    """The stub of tools/device/device.cpp: a handle of `mass` kg on a
    spring of `stiffness` N/m to its rest point `origin` (m, grid frame),
    damped by `damping` N·s/m, that a user pushes along -z with a force
    ramping to `push` N over `ramp` s; the tissue's reaction pushes back."""

    mass, stiffness, damping, push, ramp = 0.05, 100.0, 3.0, 1.0, 0.5

    def __init__(self, origin):
        self.origin = origin
        self.t = 0.0
        self.x, self.v, self.applied = [0.0] * 3, [0.0] * 3, [0.0] * 3

    def read(self, t):
        # Semi-implicit Euler in steps of at most 0.1 ms.
        while self.t < t:
            dt = min(1e-4, t - self.t)
            user = -self.push * min(1.0, self.t / self.ramp)
            for i in range(3):
                f = -self.stiffness * self.x[i] - self.damping * self.v[i] + self.applied[i]
                if i == 2:
                    f += user
                self.v[i] += dt / self.mass * f
                self.x[i] += dt * self.v[i]
            self.t += dt
        return [o + x for o, x in zip(self.origin, self.x)], [1.0, 0.0, 0.0, 0.0]

    def apply(self, force):
        self.applied = list(force)


def open_service(node, prefix, stream, payload, buffer):
    """A grm service, opened with grm's settings."""
    return (
        node.service_builder(iox2.ServiceName.new(f"{prefix}/{stream}"))
        .publish_subscribe(payload)
        .enable_safe_overflow(True)
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .open_or_create()
    )


def open_events(node, prefix):
    """A listener on the loop's event service (`<prefix>/events`: feedback
    published is id 1, a snapshot id 2), or None if this binding has no
    events (then the loop sleeps between poses instead)."""
    try:
        service = node.service_builder(iox2.ServiceName.new(f"{prefix}/events")).event().open_or_create()
        return service.listener_builder().create()
    except AttributeError:
        return None


def main():
    """The servo loop: read the device, send its pose, apply the feedback."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trajectory", help="replay this; without it, the spring stub device")
    ap.add_argument("--ipc-prefix", required=True)
    ap.add_argument("--ipc-file-prefix")
    ap.add_argument("--voxel-size", type=float, default=0.001)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float)
    ap.add_argument("--time-scale", type=float, default=1.0)
    ap.add_argument("--tool-id", type=int, default=0,
                    help="the tool this device moves and feels (its index in the scene's tools)")
    ap.add_argument("--origin", default="0.016,0.016,0.038",
                    help="the spring device's rest point, m (above cube-32's top)")
    a = ap.parse_args()
    assert ctypes.sizeof(Pose) == 56 and ctypes.alignment(Pose) == 8
    assert ctypes.sizeof(Feedback) == 88 and ctypes.alignment(Feedback) == 8
    if a.trajectory:
        frames, mode = load_trajectory(a.trajectory, a.voxel_size)
        device = ReplayDevice(frames, a.time_scale)
        seconds = a.seconds if a.seconds is not None else frames[-1][0] / a.time_scale + 0.5
        what = f"{len(frames)} keyframes"
    else:
        device, mode = SpringMassDevice([float(x) for x in a.origin.split(",")]), MODES["Push"]
        seconds = a.seconds if a.seconds is not None else 3.0
        what = "the spring device"

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    config = iox2.config.global_config()
    if a.ipc_file_prefix:
        config.global_cfg.prefix = iox2.FileName.new(a.ipc_file_prefix)
    node = (
        iox2.NodeBuilder.new()
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    pose_pub = open_service(node, a.ipc_prefix, "pose", Pose, INPUT_BUFFER).publisher_builder().create()
    feedback_sub = (
        open_service(node, a.ipc_prefix, "feedback", Feedback, FEEDBACK_BUFFER)
        .subscriber_builder()
        .create()
    )
    print(f"track.py: {a.ipc_prefix}/pose at {a.rate:g} Hz for {seconds:.1f} s "
          f"({what})", file=sys.stderr)
    period = 1.0 / a.rate
    t0 = time.monotonic()
    seq = 0
    nxt = t0
    events = open_events(node, a.ipc_prefix)
    totals = {"received": 0, "contact": 0, "max_force": 0.0, "last_print": t0}

    def drain(now):
        """Takes every waiting feedback sample and applies it to the device."""
        while True:
            s = feedback_sub.receive()
            if s is None:
                return
            f = s.payload().contents
            if f.tool_id != a.tool_id:
                continue  # another tool's sample (one per tool each tick)
            totals["received"] += 1
            m = math.sqrt(sum(x * x for x in f.force))
            totals["contact"] += f.contacts > 0
            totals["max_force"] = max(totals["max_force"], m)
            device.apply(f.force)
            if now - totals["last_print"] >= 1.0:
                totals["last_print"] = now
                print(f"tick {f.tick} force ({f.force[0]:+.4f}, {f.force[1]:+.4f}, "
                      f"{f.force[2]:+.4f}) N, |F| {m:.4f} N, {f.contacts} contacts", flush=True)

    # Ctrl-C or SIGTERM ends it early, with its summary.
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    while time.monotonic() - t0 < seconds and not stop:
        now = time.monotonic()
        p, q = device.read(now - t0)
        seq += 1
        sample = pose_pub.loan_uninit()
        sample = sample.write_payload(Pose(
            seq=seq,
            timestamp_ns=int((now - t0) * 1e9),
            position=(ctypes.c_float * 3)(*p),
            orientation=(ctypes.c_float * 4)(*q),
            mode=mode,
            tool_id=a.tool_id,
        ))
        sample.send()
        drain(now)
        nxt += period
        # Until the next pose is due, wait on the loop's events and read
        # feedback as it comes (a sleep when there are no events).
        while True:
            delay = nxt - time.monotonic()
            if delay <= 0:
                nxt = max(nxt, time.monotonic() - period)
                break
            if events is None:
                time.sleep(delay)
            else:
                try:
                    events.timed_wait(iox2.Duration.from_micros(max(1, int(delay * 1e6))))
                except iox2.ListenerWaitError:
                    pass  # a signal (Ctrl-C, SIGTERM) ended the wait: `stop` says
                if stop:
                    break
                drain(time.monotonic())
    print(f"track.py: {seq} poses sent; {totals['received']} feedback samples, "
          f"{totals['contact']} in contact, largest |F| {totals['max_force']:.4f} N", flush=True)


if __name__ == "__main__":
    main()
