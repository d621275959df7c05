//! The records a C caller fills and reads: `grm_Pose` and `grm_Feedback`
//! of `docs/ipc.md`, field for field, asserted at compile time to have
//! the layouts of [`grm::ipc::msg`]'s.

use core::mem::{align_of, offset_of, size_of};

use grm::ipc::msg;

/// A tool pose (`grm_Pose`, 56 bytes): what a device sends each servo
/// period.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GrmPose {
    /// Increasing per tracker, from 1 (the loop does not order by it).
    pub seq: u64,
    /// The tracker's clock when the pose was taken, ns, its own epoch.
    pub timestamp_ns: u64,
    /// The tool's centre, m, in the grid's frame (origin at the grid's
    /// corner).
    pub position: [f32; 3],
    /// Unit quaternion, **w first**: `w, x, y, z` (Eigen's `coeffs()` is
    /// `x, y, z, w`). Squared norm within 1e-3 of 1, or it is rejected.
    pub orientation: [f32; 4],
    /// `GRM_MODE_KEEP`, `GRM_MODE_OFF`, `GRM_MODE_PUSH`, `GRM_MODE_BLADE`
    /// or `GRM_MODE_GRASP`.
    pub mode: u8,
    /// Buttons pressed, one bit each (not used by the loop yet).
    pub buttons: u8,
    /// Which tool the pose moves: its index in the scene's `tools` (0 for
    /// the one `tool`; the loop refuses and counts an id it lacks).
    pub tool_id: u8,
    pub _pad: [u8; 9],
}

/// The loop's reaction on the tool (`grm_Feedback`, 88 bytes), every
/// tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GrmFeedback {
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
    /// Which tool this is for: its index in the scene's `tools` (0 for the
    /// one `tool`). The loop sends one sample per tool each tick.
    pub tool_id: u8,
    pub _pad: [u8; 2],
    /// The `seq` of the newest pose the loop had received when the tick
    /// took its inputs (0: none yet): the pose this feedback answers.
    pub pose_seq: u64,
    /// That pose's `timestamp_ns`, echoed.
    pub pose_timestamp_ns: u64,
}

/// Leave the tool's mode as it is.
pub const GRM_MODE_KEEP: u8 = 0;
/// Take the tool away.
pub const GRM_MODE_OFF: u8 = 1;
/// Press the tissue.
pub const GRM_MODE_PUSH: u8 = 2;
/// Cut it (a capsule tool only).
pub const GRM_MODE_BLADE: u8 = 3;
/// Hold what it touches.
pub const GRM_MODE_GRASP: u8 = 4;

// The header's numbers are the loop's.
const _: () = assert!(
    GRM_MODE_KEEP == msg::MODE_KEEP
        && GRM_MODE_OFF == msg::MODE_OFF
        && GRM_MODE_PUSH == msg::MODE_PUSH
        && GRM_MODE_BLADE == msg::MODE_BLADE
        && GRM_MODE_GRASP == msg::MODE_GRASP
);

/// Asserts at compile time that `$c` and `$r` have one size, alignment
/// and offset for every field named.
macro_rules! same_layout {
    ($c:ty, $r:ty; $($f:ident),*) => {
        const _: () = {
            assert!(size_of::<$c>() == size_of::<$r>());
            assert!(align_of::<$c>() == align_of::<$r>());
            $(assert!(offset_of!($c, $f) == offset_of!($r, $f));)*
        };
    };
}

same_layout!(GrmPose, msg::Pose; seq, timestamp_ns, position, orientation, mode, buttons, tool_id, _pad);
same_layout!(GrmFeedback, msg::Feedback; tick, time_ns, force, torque, contacts, tool, tool_id, _pad, pose_seq, pose_timestamp_ns);
// The documented sizes (docs/ipc.md), which the header's users rely on.
const _: () = assert!(size_of::<GrmPose>() == 56 && size_of::<GrmFeedback>() == 88);

impl From<&GrmPose> for msg::Pose {
    fn from(p: &GrmPose) -> Self {
        msg::Pose {
            seq: p.seq,
            timestamp_ns: p.timestamp_ns,
            position: p.position,
            orientation: p.orientation,
            mode: p.mode,
            buttons: p.buttons,
            tool_id: p.tool_id,
            _pad: [0; 9],
        }
    }
}

impl From<&msg::Feedback> for GrmFeedback {
    fn from(f: &msg::Feedback) -> Self {
        GrmFeedback {
            tick: f.tick,
            time_ns: f.time_ns,
            force: f.force,
            torque: f.torque,
            contacts: f.contacts,
            tool: f.tool,
            tool_id: f.tool_id,
            _pad: [0; 2],
            pose_seq: f.pose_seq,
            pose_timestamp_ns: f.pose_timestamp_ns,
        }
    }
}

/// Tool ids a pose or a feedback may carry: `0..GRM_TRACKER_TOOL_CAPACITY`
/// (the loop's `rt::TOOL_CAPACITY`).
pub const GRM_TRACKER_TOOL_CAPACITY: u8 = 4;
const _: () = assert!(GRM_TRACKER_TOOL_CAPACITY as usize == grm::rt::TOOL_CAPACITY);
