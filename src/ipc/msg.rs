//! The messages on grm's shared-memory services: `#[repr(C)]`, plain
//! numbers, matched across processes and languages by their `type_name`,
//! size and alignment. `docs/ipc.md` documents every field.

use iceoryx2::prelude::ZeroCopySend;

/// The stats service's record (`<prefix>/stats`) and the words of the
/// topology service's records (`<prefix>/topology`, [`super::topology`]),
/// defined where they are made and named here too, so that a client
/// (`tools/viz`) reads the wire from this module alone.
pub use super::topology::{ELEMENT_WORDS, FACE_OUTER, FACE_RELEASED, FACE_WORDS};
pub use crate::rt::stats::TickRecord;

/// Reaction on a tool, every tick (service `<prefix>/feedback`): one
/// sample per tool of the scene, in id order.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("grm_Feedback")]
pub struct Feedback {
    /// The loop's tick.
    pub tick: u64,
    /// The tick's scheduled start, ns from the run's start.
    pub time_ns: u64,
    /// Force on the tool, N, in the grid's frame.
    pub force: [f64; 3],
    /// Torque on the tool about its position, N·m.
    pub torque: [f64; 3],
    /// Vertices the tool pushed out this tick.
    pub contacts: u32,
    /// 1 when the tool took part in the tick.
    pub tool: u8,
    /// Which tool this is (its index in the scene's `tools`; 0 for the
    /// one `tool`).
    pub tool_id: u8,
    pub _pad: [u8; 2],
    /// The `seq` of the newest pose of this tool the loop had received
    /// when the tick took its inputs (0: none yet): the pose this feedback
    /// answers.
    pub pose_seq: u64,
    /// That pose's `timestamp_ns`, echoed: a tracker that puts its send
    /// time there reads its round trip off its own clock.
    pub pose_timestamp_ns: u64,
}

/// A tool pose from a tracker (service `<prefix>/pose`, in).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("grm_Pose")]
pub struct Pose {
    /// Increasing per tracker.
    pub seq: u64,
    /// The tracker's clock when the pose was taken, ns (its own epoch).
    pub timestamp_ns: u64,
    /// The tool's centre, m, in the grid's frame.
    pub position: [f32; 3],
    /// Unit quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
    /// [`MODE_KEEP`], [`MODE_OFF`], [`MODE_PUSH`], [`MODE_BLADE`] or
    /// [`MODE_GRASP`].
    pub mode: u8,
    /// Buttons pressed, one bit each (not used by the loop yet).
    pub buttons: u8,
    /// Which tool the pose moves (its index in the scene's `tools`; 0 for
    /// the one `tool`). A pose for an id the scene lacks is refused and
    /// counted (the report's `unknown_tool_poses`).
    pub tool_id: u8,
    pub _pad: [u8; 9],
}

/// Leave the tool's mode as it is.
pub const MODE_KEEP: u8 = 0;
/// Take the tool away.
pub const MODE_OFF: u8 = 1;
pub const MODE_PUSH: u8 = 2;
pub const MODE_BLADE: u8 = 3;
pub const MODE_GRASP: u8 = 4;

/// A command to the loop (service `<prefix>/control`, in).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("grm_Control")]
pub struct Control {
    /// Increasing per sender.
    pub seq: u64,
    /// 1 pause, 2 resume, 3 reset, 4 tool off, 5 push, 6 blade, 7 grasp,
    /// 8 stop (see [`Control::command`]).
    pub command: u32,
    pub _pad: u32,
}

impl Control {
    /// The loop's command for `command`, if it is one.
    pub fn command(&self) -> Option<crate::rt::Command> {
        use crate::cut::ToolMode;
        use crate::rt::Command;
        Some(match self.command {
            1 => Command::Pause,
            2 => Command::Resume,
            3 => Command::Reset,
            4 => Command::Tool(None),
            5 => Command::Tool(Some(ToolMode::Push)),
            6 => Command::Tool(Some(ToolMode::Blade)),
            7 => Command::Tool(Some(ToolMode::Grasp)),
            8 => Command::Stop,
            _ => return None,
        })
    }
}

/// The user header of a snapshot (service `<prefix>/snapshot`), whose
/// payload is `f32` vertex positions, `x y z` per vertex.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("grm_SnapshotHeader")]
pub struct SnapshotHeader {
    pub tick: u64,
    pub time_ns: u64,
    /// Vertices in the payload (it holds `3 × vertices` floats; some
    /// bindings report a slice's length in bytes, so it is carried here).
    pub vertices: u32,
    /// Elements of the model at the tick.
    pub elements: u32,
    /// The tool's centre, m, and orientation `[w, x, y, z]` (its local z
    /// is a capsule's axis).
    pub tool_position: [f32; 3],
    pub tool_orientation: [f32; 4],
    /// The tool's radius and a capsule's half length (0 for a sphere), m.
    pub tool_radius: f32,
    pub tool_half_length: f32,
    /// The tool's mode ([`MODE_PUSH`], [`MODE_BLADE`], [`MODE_GRASP`]), or
    /// [`MODE_OFF`] when no tool took part in the tick.
    pub tool_mode: u8,
    pub _pad: [u8; 3],
}

impl SnapshotHeader {
    /// The header's tool fields for `tool`.
    pub fn with_tool(mut self, tool: Option<&(crate::model::Tool, crate::cut::ToolMode)>) -> Self {
        use crate::cut::ToolMode;
        use crate::model::ToolShape;
        match tool {
            Some((t, m)) => {
                self.tool_position = t.position;
                self.tool_orientation = t.orientation;
                (self.tool_radius, self.tool_half_length) = match t.shape {
                    ToolShape::Sphere { radius } => (radius, 0.0),
                    ToolShape::Capsule {
                        radius,
                        half_length,
                    } => (radius, half_length),
                };
                self.tool_mode = match m {
                    ToolMode::Push => MODE_PUSH,
                    ToolMode::Blade => MODE_BLADE,
                    ToolMode::Grasp => MODE_GRASP,
                };
            }
            None => {
                self.tool_orientation = [1.0, 0.0, 0.0, 0.0];
                self.tool_mode = MODE_OFF;
            }
        }
        self
    }
}

/// The user header of a topology (service `<prefix>/topology`), whose
/// payload is `u32` words: `element_words` words of element records, then
/// `faces` face records of 6 words ([`super::topology`] gives both
/// formats). Published when a pass over a changed topology ends; the
/// service keeps the latest for a subscriber that joins late.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("grm_TopologyHeader")]
pub struct TopologyHeader {
    /// 1 for the first topology of a run, then one more per topology.
    pub version: u64,
    /// The tick the pass began (what it gathered is from this tick on).
    pub start_tick: u64,
    /// The tick it ended and was published.
    pub tick: u64,
    /// Element records.
    pub elements: u32,
    /// Words of the element section (the face section follows it).
    pub element_words: u32,
    /// Face records.
    pub faces: u32,
    /// Released faces not drawn: their corners are not vertices until
    /// reconstruction refines the element they are in.
    pub hidden_faces: u32,
    /// Records left out for want of room (0 unless the tissue was cut far
    /// beyond its start).
    pub overflow: u32,
    /// Model vertices at the end of the pass (every vertex a record names
    /// is below it).
    pub vertices: u32,
    /// Edge of a voxel, m.
    pub voxel_size: f32,
    /// The layout's deepest level.
    pub max_level: u32,
    /// Voxels along x, y, z.
    pub dims: [u32; 3],
    /// Elements per level, 0 to 7.
    pub per_level: [u32; 8],
    pub _pad: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::stats::TickRecord;
    use core::mem::{align_of, size_of};

    #[test]
    fn layouts_are_the_documented_ones() {
        // docs/ipc.md gives these sizes, alignments and names; another
        // language's client is written from them.
        let name = |n: &str| n.to_string();
        // SAFETY: `type_name` only reads the derive's constant.
        unsafe {
            assert_eq!(name(TickRecord::type_name()), "grm_TickRecord");
            assert_eq!(name(Feedback::type_name()), "grm_Feedback");
            assert_eq!(name(Pose::type_name()), "grm_Pose");
            assert_eq!(name(Control::type_name()), "grm_Control");
            assert_eq!(name(SnapshotHeader::type_name()), "grm_SnapshotHeader");
            assert_eq!(name(TopologyHeader::type_name()), "grm_TopologyHeader");
        }
        assert_eq!(
            (size_of::<TickRecord>(), align_of::<TickRecord>()),
            (168, 8)
        );
        assert_eq!((size_of::<Feedback>(), align_of::<Feedback>()), (88, 8));
        assert_eq!((size_of::<Pose>(), align_of::<Pose>()), (56, 8));
        assert_eq!((size_of::<Control>(), align_of::<Control>()), (16, 8));
        assert_eq!(
            (size_of::<SnapshotHeader>(), align_of::<SnapshotHeader>()),
            (64, 8)
        );
        assert_eq!(core::mem::offset_of!(SnapshotHeader, tool_mode), 60);
        assert_eq!(
            (size_of::<TopologyHeader>(), align_of::<TopologyHeader>()),
            (104, 8)
        );
        assert_eq!(core::mem::offset_of!(TopologyHeader, dims), 56);
        assert_eq!(core::mem::offset_of!(TopologyHeader, per_level), 68);
        assert_eq!(core::mem::offset_of!(Pose, mode), 44);
        assert_eq!(core::mem::offset_of!(Pose, tool_id), 46);
        assert_eq!(core::mem::offset_of!(Feedback, tool_id), 69);
        assert_eq!(core::mem::offset_of!(Feedback, contacts), 64);
        assert_eq!(core::mem::offset_of!(Feedback, pose_seq), 72);
        assert_eq!(core::mem::offset_of!(Feedback, pose_timestamp_ns), 80);
        assert_eq!(core::mem::offset_of!(TickRecord, miss), 156);
    }
}
