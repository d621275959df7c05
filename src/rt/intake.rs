//! What a tick takes in before it plans: commands (pause, resume, reset,
//! a tool's mode, stop) and each tool's latest pose, kept unless it is
//! bad or a jump, and a tool parked when its poses stop coming.

use std::sync::atomic::Ordering::Relaxed;

use super::input::{Command, Pose};
use super::record::Event;
use super::sim::Sim;
use crate::cut::ToolMode;
use crate::model::Tool;

impl Sim {
    /// Takes the commands and the latest pose of each tool that arrived
    /// for the tick starting at `start`. False when a stop command has
    /// arrived.
    pub(super) fn take_inputs(&mut self, start: u64) -> bool {
        while let Some(c) = self.inputs.next_command() {
            self.send(Event::Command(self.tick, c));
            self.apply(c);
        }
        if self.stopped {
            return false;
        }
        let n = self.tools.len();
        self.latest = [None; crate::model::TOOL_CAPACITY];
        let unknown = self.inputs.latest_poses(&mut self.latest[..n]);
        if unknown > 0 {
            self.totals.poses += unknown as u64;
            self.totals.unknown_tool_poses += unknown as u64;
        }
        for i in 0..n {
            if let Some(p) = self.latest[i] {
                self.take_pose(i, p, start);
            }
            let timeout = self.params.pose_timeout_ns;
            let t = &mut self.tools[i];
            if t.pose.is_some() && !t.parked && timeout > 0 && start - t.pose_at > timeout {
                t.parked = true;
                self.totals.parked += 1;
                self.progress.parked.store(self.totals.parked, Relaxed);
            }
            if let (Some((device, _)), false) = (t.pose, t.parked) {
                self.couple(i, device);
            }
        }
        true
    }

    pub(super) fn apply(&mut self, c: Command) {
        self.totals.commands += 1;
        match c {
            Command::Pause => self.paused = true,
            Command::Resume => self.paused = false,
            Command::Reset => self.tissue.state.reset(),
            Command::Tool(m) => self.set_mode(0, m),
            Command::ToolOf(t, m) => self.set_mode(t as usize, m),
            Command::Stop => self.stopped = true,
        }
    }

    /// Tool `id`'s mode, unless the scene lacks the tool or a blade was
    /// asked of a tool without an edge: a blade cuts along a capsule's
    /// axis, a sphere would cut nothing, so the mode stays as it was.
    /// Refusals are counted.
    fn set_mode(&mut self, id: usize, m: Option<ToolMode>) {
        match self.tools.get_mut(id) {
            Some(t) if m != Some(ToolMode::Blade) || t.shape.has_edge() => t.mode = m,
            _ => self.totals.refused_commands += 1,
        }
    }

    /// A pose of tool `id` that arrived at the tick starting at `now`:
    /// kept unless it is not finite, not a unit rotation, or further from
    /// that tool's last one than the tool's top speed allows since then.
    pub(super) fn take_pose(&mut self, id: usize, p: Pose, now: u64) {
        self.totals.poses += 1;
        if !Pose::is_valid(&p.position, &p.orientation) {
            self.totals.rejected_poses += 1;
            self.progress
                .bad_poses
                .store(self.totals.rejected_poses, Relaxed);
            return;
        }
        let period = self.params.period_ns();
        let t = &mut self.tools[id];
        if let Some((last, _)) = t.pose
            && !t.parked
        {
            let d2: f32 = (0..3).map(|k| (p.position[k] - last[k]).powi(2)).sum();
            let dt = (now - t.pose_at).max(period) as f64 * 1e-9;
            let reach = self.params.max_tool_speed * dt * self.params.time_scale;
            if d2 as f64 > reach * reach {
                self.totals.too_fast_poses += 1;
                self.progress
                    .jumps
                    .store(self.totals.too_fast_poses, Relaxed);
                return;
            }
        }
        t.pose = Some((p.position, p.orientation));
        t.pose_at = now;
        if t.parked
            && let Some(c) = &mut t.coupling
        {
            c.unpark();
        }
        t.parked = false;
    }

    /// Tool `id` as it takes part in the tick: at the coupling's proxy
    /// when it has one (`coupling.rs`), else at the device's pose; `None`
    /// when it is parked, off, or has had no pose.
    pub(super) fn tool_of(&self, id: usize) -> Option<(Tool, ToolMode)> {
        let t = self.tools.get(id)?;
        if t.parked {
            return None;
        }
        let (mut position, orientation) = t.pose?;
        if let Some(p) = t.coupling.as_ref().and_then(|c| c.proxy()) {
            position = p.map(|x| x as f32);
        }
        Some((
            Tool {
                shape: t.shape,
                position,
                orientation,
            },
            t.mode?,
        ))
    }
}
