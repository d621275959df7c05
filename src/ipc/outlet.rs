//! The [`Ports`] as the loop's [`crate::rt::Outlet`], inside every tick:
//!
//! - **In**, on the loop's own thread: before the tick takes its inputs,
//!   what arrived on the pose and control services goes into the loop's
//!   channels, poses mapped from their tool's device frame to the grid's.
//!   Receiving allocates nothing.
//! - **Out**: the tick hands its feedback (one sample per tool, in id
//!   order, each with its `tool_id`), the previous tick's complete
//!   record, every few ticks a snapshot (into one of the buffers reserved
//!   at start-up) and, when a topology pass ends, its records to the
//!   publisher thread over the bounded channel. A full channel, no free
//!   buffer, or a sample that cannot be loaned drops the sample and
//!   counts it. Then it unparks the publisher thread, once per tick.

use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

use iceoryx2::prelude::*;

use super::publisher::Out;
use super::{DeviceFrame, IpcOptions, Ports, msg};
use crate::cut::ToolMode;
use crate::rt::stats::TickRecord;
use crate::rt::{Command, Controls, MakeOutlet, Outlet, OutletCounts, OutletError, TickOut};

/// The ports of `opts` as the loop's outlet, made on the loop's thread
/// when [`crate::rt::run`] starts (`RunOptions::outlet`); an error is a
/// [`super::PortsError`] in [`OutletError::Make`].
pub fn outlet(opts: IpcOptions) -> MakeOutlet {
    outlet_in_frame(opts, DeviceFrame::default())
}

/// The same, with tool 0's trackers' poses in `frame` (the scene's
/// `tool.device_frame`) and the feedback sent back in it.
pub fn outlet_in_frame(opts: IpcOptions, frame: DeviceFrame) -> MakeOutlet {
    outlet_in_frames(opts, &[frame])
}

/// The same with a frame per tool id (`config::Scene::device_frames`);
/// tools past the list's end, and past `rt::TOOL_CAPACITY`, take the
/// grid's.
pub fn outlet_in_frames(opts: IpcOptions, frames: &[DeviceFrame]) -> MakeOutlet {
    let mut each = [DeviceFrame::default(); crate::rt::TOOL_CAPACITY];
    for (e, f) in each.iter_mut().zip(frames) {
        *e = *f;
    }
    Box::new(move |sim| {
        let mut ports = Ports::new(&opts, &sim.tissue.model, &sim.tissue.topology)
            .map_err(|e| OutletError::Make(Box::new(e)))?;
        ports.frames = each;
        // Every service served; topologies only when passes run.
        let topology = if opts.topology_chunk > 0 {
            "topology,"
        } else {
            ""
        };
        eprintln!(
            "ipc: services {}/{{stats,feedback,snapshot,{topology}events,pose,control}}",
            opts.prefix
        );
        Ok(Box::new(ports))
    })
}

/// The command a pose's `mode` asks of its tool `tool`.
fn mode_command(tool: u8, mode: u8) -> Option<Command> {
    let m = match mode {
        msg::MODE_OFF => None,
        msg::MODE_PUSH => Some(ToolMode::Push),
        msg::MODE_BLADE => Some(ToolMode::Blade),
        msg::MODE_GRASP => Some(ToolMode::Grasp),
        _ => return None,
    };
    Some(Command::tool_mode(tool, m))
}

impl Outlet for Ports {
    fn unknown_commands(&self) -> u64 {
        self.counts.unknown_commands
    }

    /// An error is a [`super::FinishError`] in [`OutletError::Finish`].
    fn finish(&mut self, last: Option<&TickRecord>) -> Result<Option<OutletCounts>, OutletError> {
        match Ports::finish(self, last) {
            Ok(c) => Ok(Some(c)),
            Err(e) => Err(OutletError::Finish(Box::new(e))),
        }
    }

    fn poll(&mut self, controls: &Controls) {
        loop {
            let s = match self.control.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    self.counts.receive_errors += 1;
                    break;
                }
            };
            match s.command() {
                Some(c) => {
                    if controls.command(c) {
                        self.counts.commands += 1;
                    } else {
                        self.counts.dropped += 1;
                    }
                }
                None => self.counts.unknown_commands += 1,
            }
        }
        let mut got_pose = false;
        loop {
            let p = match self.pose.receive() {
                Ok(Some(s)) => *s,
                Ok(None) => break,
                Err(_) => {
                    self.counts.receive_errors += 1;
                    break;
                }
            };
            self.counts.poses += 1;
            got_pose = true;
            // A pose for a tool id past the capacity goes on to the loop,
            // which refuses and counts it; it asks no mode and answers no
            // feedback.
            let id = p.tool_id as usize;
            if let Some(answers) = self.answers.get_mut(id) {
                *answers = (p.seq, p.timestamp_ns);
                // A mode change is a tool command; one the channel could
                // not take is tried again with the next pose.
                if p.mode != msg::MODE_KEEP
                    && p.mode != self.last_mode[id]
                    && mode_command(p.tool_id, p.mode).is_none_or(|c| controls.command(c))
                {
                    self.last_mode[id] = p.mode;
                }
            }
            let frame = self.frames.get(id).copied().unwrap_or_default();
            let (position, orientation) = frame.to_grid(p.position, p.orientation);
            controls.pose(crate::rt::Pose {
                tool: p.tool_id,
                seq: p.seq,
                position,
                orientation,
            });
        }
        // A tracker registered whose poses do not come: the publisher
        // thread nudges this thread's subscribers (allocation-free here).
        let silent = !got_pose && self.services.0.dynamic_config().number_of_publishers() > 0;
        if self.pose_nudge.check(silent, Instant::now()) {
            self.nudge_inputs.store(true, Relaxed);
        }
    }

    fn publish(&mut self, out: &TickOut<'_>) {
        if let Some(prev) = out.previous {
            let _ = self.hand(Out::Stats(*prev));
        }
        let r = out.record;
        // One sample per tool, in id order; tool 0's is what a single-tool
        // scene has always sent.
        for (i, f) in out.feedbacks.iter().enumerate() {
            let frame = self.frames[i];
            let answers = self.answers[i];
            let _ = self.hand(Out::Feedback(msg::Feedback {
                tick: r.tick,
                time_ns: r.start_ns,
                force: frame.to_device(f.force),
                torque: frame.to_device(f.torque),
                contacts: f.contacts,
                tool: out.tools.get(i).is_some_and(Option::is_some) as u8,
                tool_id: i as u8,
                _pad: [0; 2],
                pose_seq: answers.0,
                pose_timestamp_ns: answers.1,
            }));
        }
        if self.snapshot_every > 0 && r.tick.is_multiple_of(self.snapshot_every as u64) {
            self.snapshot(out);
        }
        self.topology_step(out);
        // One wake for all of the tick's hand-over (allocation-free; a
        // futex wake only when the publisher thread is parked).
        self.wake.unpark();
    }
}

impl Ports {
    /// The tick's snapshot, copied into a free buffer.
    fn snapshot(&mut self, out: &TickOut<'_>) {
        let (r, nv) = (out.record, out.model.vertex_count());
        let buf = self.spare.take().or_else(|| self.free.try_recv().ok());
        match buf {
            Some(mut buf) if buf.len() >= 6 * nv => {
                // Six straight copies; the publisher thread interleaves.
                let stride = buf.len() / 6;
                for c in 0..3 {
                    buf[c * stride..c * stride + nv].copy_from_slice(&out.model.rest[c][..nv]);
                    buf[(3 + c) * stride..(3 + c) * stride + nv]
                        .copy_from_slice(&out.state.u[c][..nv]);
                }
                let h = msg::SnapshotHeader {
                    tick: r.tick,
                    time_ns: r.start_ns,
                    vertices: nv as u32,
                    elements: r.elements,
                    ..Default::default()
                }
                .with_tool(out.tool.as_ref());
                // A buffer not handed over is kept for the next snapshot
                // (freeing it would shrink the pool, and free on the
                // loop's thread).
                if let Some(Out::Snapshot(_, buf)) = self.hand(Out::Snapshot(h, buf)) {
                    self.spare = Some(buf);
                }
            }
            // Too short cannot happen (buffers hold the model's vertex
            // capacity); kept, not freed here, if it did.
            Some(buf) => {
                self.spare = Some(buf);
                self.counts.dropped += 1;
            }
            None => self.counts.dropped += 1,
        }
    }

    /// A chunk of the topology pass, if one is under way or the tissue
    /// changed; the pass's records go to the publisher thread when it
    /// ends.
    fn topology_step(&mut self, out: &TickOut<'_>) {
        let Some(t) = &mut self.topology else {
            return;
        };
        if !t.scan.running() {
            if t.retry.swap(false, Relaxed) {
                t.scan.forget_last_pass();
            }
            if t.buf.is_none() {
                t.buf = t.free.try_recv().ok();
            }
            let Some(buf) = t.buf.as_mut() else {
                return;
            };
            if !t.scan.start_if_changed(out.topology) {
                return;
            }
            buf.clear();
            t.start_tick = out.record.tick;
        }
        let Some(buf) = t.buf.as_mut() else {
            return;
        };
        let c = t.chunk as usize;
        let (work, done) = t.scan.step(out.topology, buf, c.div_ceil(8), c);
        self.counts.topology_work += work as u64;
        let Some(p) = done else {
            return;
        };
        let buf = t.buf.take().expect("a pass has its buffer");
        let h = msg::TopologyHeader {
            // Numbered by the publisher thread as it publishes.
            version: 0,
            start_tick: t.start_tick,
            tick: out.record.tick,
            elements: p.elements,
            element_words: buf.elements().len() as u32,
            faces: p.faces,
            hidden_faces: p.hidden_faces,
            overflow: p.overflow,
            vertices: out.model.vertex_count() as u32,
            voxel_size: t.voxel_size,
            max_level: t.max_level,
            dims: t.dims,
            per_level: p.per_level,
            _pad: 0,
        };
        if let Some(Out::Topology(_, buf)) = self.hand(Out::Topology(h, buf)) {
            // Not handed over: keep the buffer and gather again.
            let t = self.topology.as_mut().expect("topology is on");
            t.buf = Some(buf);
            t.scan.forget_last_pass();
        }
    }
}
