//! grm's C API for trackers and haptic devices: a device process opens a
//! running loop's services by their prefix, sends tool poses on
//! `<prefix>/pose` and reads the loop's feedback from `<prefix>/feedback`
//! (docs/ipc.md, "The C API"). The header is `include/grm_tracker.h`,
//! generated from this crate; `tools/device/device.cpp` is a servo loop
//! written on it.
//!
//! ```c
//! GrmTracker *t;
//! if (grm_tracker_open("lab1", NULL, &t) != GRM_TRACKER_OK) { puts(grm_tracker_last_error()); }
//! GrmPose p = {.seq = 1, .position = {0.016f, 0.016f, 0.03f}, .orientation = {1, 0, 0, 0},
//!              .mode = GRM_MODE_PUSH};
//! grm_tracker_send_pose(t, &p);
//! GrmFeedback f;
//! if (grm_tracker_wait_feedback(t, &f, 5000000000u) == GRM_TRACKER_OK) { /* f.force */ }
//! grm_tracker_close(t);
//! ```
//!
//! A tracker is used from one thread at a time (iceoryx2's ports are not
//! shared between threads); the last error is per thread. Waiting blocks
//! on a listener of the loop's event service `<prefix>/events`, which the
//! loop notifies after each feedback sample (`grm::ipc::FEEDBACK_EVENT`),
//! so a waiting device wakes when feedback is there, not at a polling
//! interval. Like `grm track`, a tracker nudges connections iceoryx2 does
//! not try again by itself (`grm::ipc::Nudge`).

mod error;
mod wire;

use std::ffi::{CStr, c_char};
use std::time::{Duration, Instant};

use grm::ipc::{IpcOptions, Nudge, msg, services};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::{publisher::Publisher, subscriber::Subscriber};
use iceoryx2::prelude::*;

pub use error::*;
pub use wire::*;

/// An open tracker: its node, the pose and feedback services and their
/// ports, and the newest feedback received. Opaque to C.
pub struct GrmTracker {
    // Ports first: fields drop in order, the node last.
    pose: Publisher<ipc::Service, msg::Pose, ()>,
    feedback: Subscriber<ipc::Service, msg::Feedback, ()>,
    events: Listener<ipc::Service>,
    _s_events: services::EventFactory,
    s_pose: services::Factory<msg::Pose>,
    s_feedback: services::Factory<msg::Feedback>,
    _node: Node<ipc::Service>,
    /// Per tool id, the newest feedback received.
    latest: [Option<GrmFeedback>; grm::rt::TOOL_CAPACITY],
    pose_nudge: Nudge,
    feedback_nudge: Nudge,
}

impl GrmTracker {
    fn open(prefix: &str, file_prefix: Option<&str>) -> Result<GrmTracker, String> {
        let opts = IpcOptions {
            prefix: prefix.to_string(),
            file_prefix: file_prefix.map(str::to_string),
            snapshot_every: 0,
            topology_chunk: 0,
        };
        let node = grm::ipc::node(&opts, "grm-tracker-c").map_err(|e| e.to_string())?;
        let s_pose = services::pose(&node, prefix).map_err(|e| e.to_string())?;
        let s_feedback = services::feedback(&node, prefix).map_err(|e| e.to_string())?;
        let pose = (s_pose.publisher_builder().create())
            .map_err(|e| format!("{prefix}/pose: publisher: {e:?}"))?;
        let feedback = (s_feedback.subscriber_builder().create())
            .map_err(|e| format!("{prefix}/feedback: subscriber: {e:?}"))?;
        let s_events = services::events(&node, prefix).map_err(|e| e.to_string())?;
        let events = (s_events.listener_builder().create())
            .map_err(|e| format!("{prefix}/events: listener: {e:?}"))?;
        Ok(GrmTracker {
            pose,
            feedback,
            events,
            _s_events: s_events,
            s_pose,
            s_feedback,
            _node: node,
            latest: [None; grm::rt::TOOL_CAPACITY],
            pose_nudge: Nudge::default(),
            feedback_nudge: Nudge::default(),
        })
    }

    fn send(&mut self, p: &GrmPose) -> i32 {
        match self.pose.send_copy(msg::Pose::from(p)) {
            Ok(n) => {
                let short = n < self.s_pose.dynamic_config().number_of_subscribers();
                if self.pose_nudge.check(short, Instant::now()) {
                    grm::ipc::nudge_publishers(&self.s_pose);
                }
                GRM_TRACKER_OK
            }
            Err(e) => fail(GRM_TRACKER_ERR_SEND, format!("sending a pose: {e:?}")),
        }
    }

    /// Takes every waiting sample, keeping each tool's newest; whether
    /// one of `tool` came.
    fn drain(&mut self, tool: usize) -> Result<bool, i32> {
        let (mut got, mut any) = (false, false);
        loop {
            match self.feedback.receive() {
                Ok(Some(s)) => {
                    let id = s.tool_id as usize;
                    if let Some(slot) = self.latest.get_mut(id) {
                        *slot = Some(GrmFeedback::from(&*s));
                    }
                    got |= id == tool;
                    any = true;
                }
                Ok(None) => break,
                Err(e) => {
                    return Err(fail(
                        GRM_TRACKER_ERR_RECEIVE,
                        format!("receiving feedback: {e:?}"),
                    ));
                }
            }
        }
        let silent = !any && self.s_feedback.dynamic_config().number_of_publishers() > 0;
        if self.feedback_nudge.check(silent, Instant::now()) {
            grm::ipc::nudge_subscribers(&self.s_feedback);
        }
        Ok(got)
    }
}

/// Opens the loop's services under `prefix` (as `grm run --ipc-prefix`
/// names them), with iceoryx2's file prefix `file_prefix` (NULL: the
/// default, `iox2_`), and stores the tracker in `*out`. The loop need not
/// be running yet. Returns `GRM_TRACKER_OK`, `GRM_TRACKER_ERR_ARGUMENT`
/// or `GRM_TRACKER_ERR_OPEN`.
///
/// # Safety
///
/// `prefix` is a NUL-terminated string, `file_prefix` one or NULL, and
/// `out` points to writable room for a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_open(
    prefix: *const c_char,
    file_prefix: *const c_char,
    out: *mut *mut GrmTracker,
) -> i32 {
    guard(|| {
        if prefix.is_null() || out.is_null() {
            return fail(GRM_TRACKER_ERR_ARGUMENT, "grm_tracker_open: a null pointer");
        }
        // SAFETY: the caller gives NUL-terminated strings (checked non-null).
        let text = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_str();
        let Ok(prefix) = text(prefix) else {
            return fail(GRM_TRACKER_ERR_ARGUMENT, "the prefix is not UTF-8");
        };
        let file_prefix = match file_prefix.is_null() {
            true => None,
            false => match text(file_prefix) {
                Ok(s) => Some(s),
                Err(_) => return fail(GRM_TRACKER_ERR_ARGUMENT, "the file prefix is not UTF-8"),
            },
        };
        match GrmTracker::open(prefix, file_prefix) {
            Ok(t) => {
                // SAFETY: `out` is non-null and writable, by the contract.
                unsafe { *out = Box::into_raw(Box::new(t)) };
                GRM_TRACKER_OK
            }
            Err(e) => fail(GRM_TRACKER_ERR_OPEN, e),
        }
    })
}

/// Sends `pose` to the loop (which takes the newest each tick). Returns
/// `GRM_TRACKER_OK`, `GRM_TRACKER_ERR_ARGUMENT` or `GRM_TRACKER_ERR_SEND`.
/// Never waits.
///
/// # Safety
///
/// `tracker` is one `grm_tracker_open` gave and not yet closed; `pose`
/// points to a `GrmPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_send_pose(
    tracker: *mut GrmTracker,
    pose: *const GrmPose,
) -> i32 {
    guard(|| {
        // SAFETY: valid or null, by the contract.
        let (Some(t), Some(p)) = (unsafe { tracker.as_mut() }, unsafe { pose.as_ref() }) else {
            return fail(
                GRM_TRACKER_ERR_ARGUMENT,
                "grm_tracker_send_pose: a null pointer",
            );
        };
        t.send(p)
    })
}

/// Tool 0's newest feedback received so far into `*out` (its `tick`
/// says how old it is): `grm_tracker_latest_feedback_of` for tool 0, the
/// one tool of a scene with `tool`. Returns `GRM_TRACKER_OK`,
/// `GRM_TRACKER_NO_FEEDBACK` (none yet; `*out` untouched),
/// `GRM_TRACKER_ERR_ARGUMENT` or `GRM_TRACKER_ERR_RECEIVE`. Never waits.
///
/// # Safety
///
/// `tracker` is open; `out` points to writable room for a `GrmFeedback`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_latest_feedback(
    tracker: *mut GrmTracker,
    out: *mut GrmFeedback,
) -> i32 {
    // SAFETY: the caller's contract is this one's.
    unsafe { grm_tracker_latest_feedback_of(tracker, 0, out) }
}

/// The newest feedback received so far for the tool `tool_id` (its index
/// in the scene's `tools`) into `*out`. Returns as
/// `grm_tracker_latest_feedback`; `GRM_TRACKER_ERR_ARGUMENT` also for an
/// id at or past the loop's capacity (`GRM_TRACKER_TOOL_CAPACITY`). Never
/// waits.
///
/// # Safety
///
/// As for `grm_tracker_latest_feedback`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_latest_feedback_of(
    tracker: *mut GrmTracker,
    tool_id: u8,
    out: *mut GrmFeedback,
) -> i32 {
    guard(|| {
        // SAFETY: valid or null, by the contract.
        let (Some(t), Some(out)) = (unsafe { tracker.as_mut() }, unsafe { out.as_mut() }) else {
            return fail(
                GRM_TRACKER_ERR_ARGUMENT,
                "grm_tracker_latest_feedback: a null pointer",
            );
        };
        let id = tool_id as usize;
        if id >= grm::rt::TOOL_CAPACITY {
            return fail(GRM_TRACKER_ERR_ARGUMENT, format!("no tool id {tool_id}"));
        }
        if let Err(code) = t.drain(id) {
            return code;
        }
        match t.latest[id] {
            Some(f) => {
                *out = f;
                GRM_TRACKER_OK
            }
            None => GRM_TRACKER_NO_FEEDBACK,
        }
    })
}

/// Waits up to `timeout_ns` for tool 0's feedback newer than any
/// received before the call, and puts the newest in `*out`:
/// `grm_tracker_wait_feedback_of` for tool 0. Returns `GRM_TRACKER_OK`,
/// `GRM_TRACKER_TIMEOUT` (`*out` untouched), `GRM_TRACKER_ERR_ARGUMENT`
/// or `GRM_TRACKER_ERR_RECEIVE`. Between looks it blocks on the loop's
/// feedback event (`<prefix>/events`) for at most the time left.
///
/// # Safety
///
/// As for `grm_tracker_latest_feedback`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_wait_feedback(
    tracker: *mut GrmTracker,
    out: *mut GrmFeedback,
    timeout_ns: u64,
) -> i32 {
    // SAFETY: the caller's contract is this one's.
    unsafe { grm_tracker_wait_feedback_of(tracker, 0, out, timeout_ns) }
}

/// `grm_tracker_wait_feedback` for the tool `tool_id`: waits for its
/// feedback newer than any of its received before the call. Returns as
/// `grm_tracker_wait_feedback`; `GRM_TRACKER_ERR_ARGUMENT` also for an id
/// at or past `GRM_TRACKER_TOOL_CAPACITY`.
///
/// # Safety
///
/// As for `grm_tracker_latest_feedback`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_wait_feedback_of(
    tracker: *mut GrmTracker,
    tool_id: u8,
    out: *mut GrmFeedback,
    timeout_ns: u64,
) -> i32 {
    guard(|| {
        // SAFETY: valid or null, by the contract.
        let (Some(t), Some(out)) = (unsafe { tracker.as_mut() }, unsafe { out.as_mut() }) else {
            return fail(
                GRM_TRACKER_ERR_ARGUMENT,
                "grm_tracker_wait_feedback: a null pointer",
            );
        };
        let id = tool_id as usize;
        if id >= grm::rt::TOOL_CAPACITY {
            return fail(GRM_TRACKER_ERR_ARGUMENT, format!("no tool id {tool_id}"));
        }
        let end = Instant::now() + Duration::from_nanos(timeout_ns);
        loop {
            match t.drain(id) {
                Err(code) => return code,
                Ok(true) => {
                    *out = t.latest[id].unwrap_or_default();
                    return GRM_TRACKER_OK;
                }
                Ok(false) => {
                    let left = end.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return GRM_TRACKER_TIMEOUT;
                    }
                    // Woken by any event (or by the time left running
                    // out); the subscriber says whether feedback came.
                    // A signal that interrupts the wait only ends this look.
                    match t.events.timed_wait(|_| {}, left) {
                        Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                        Err(e) => {
                            return fail(
                                GRM_TRACKER_ERR_RECEIVE,
                                format!("waiting for the feedback event: {e:?}"),
                            );
                        }
                    }
                }
            }
        }
    })
}

/// Closes `tracker` (NULL is ignored): its ports and node go.
///
/// # Safety
///
/// `tracker` is one `grm_tracker_open` gave, or NULL; it is not used
/// again.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn grm_tracker_close(tracker: *mut GrmTracker) {
    if !tracker.is_null() {
        // SAFETY: made by `Box::into_raw` in `grm_tracker_open`, closed once.
        drop(unsafe { Box::from_raw(tracker) });
    }
}
