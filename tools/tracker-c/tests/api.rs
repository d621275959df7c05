//! The C API from Rust, against the services in this process (no loop):
//! a pose sent arrives on `<prefix>/pose` as the loop's `grm_Pose`, field
//! for field; feedback published on `<prefix>/feedback` is what
//! `latest`/`wait` give; before any, `latest` says there is none and
//! `wait` times out; a wait is ended by the loop's feedback event; null
//! pointers and a bad file prefix are refused
//! with a message. Each test
//! on its own iceoryx2 file prefix.

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

use grm::ipc::{IpcOptions, msg, services};
use grm_tracker::*;

/// An open tracker on `prefix` (file prefix `grmc_<prefix>_`).
fn open(prefix: &str) -> *mut GrmTracker {
    let (p, fp) = names(prefix);
    let mut t = null_mut();
    // SAFETY: NUL-terminated strings and room for the pointer.
    let code = unsafe { grm_tracker_open(p.as_ptr(), fp.as_ptr(), &mut t) };
    assert_eq!(code, GRM_TRACKER_OK, "{}", last_error());
    t
}

fn names(prefix: &str) -> (CString, CString) {
    let fp = format!("grmc_{prefix}_");
    (CString::new(prefix).unwrap(), CString::new(fp).unwrap())
}

/// The loop's side: a node on the same file prefix.
fn loop_node(prefix: &str) -> iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service> {
    let opts = IpcOptions {
        prefix: prefix.into(),
        file_prefix: Some(format!("grmc_{prefix}_")),
        snapshot_every: 0,
        topology_chunk: 0,
    };
    grm::ipc::node(&opts, "test-loop").unwrap()
}

fn last_error() -> String {
    // SAFETY: a NUL-terminated string owned by the library.
    unsafe { CStr::from_ptr(grm_tracker_last_error()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn before_any_feedback_latest_has_none_and_wait_times_out() {
    let t = open("none");
    let mut f = GrmFeedback::default();
    // SAFETY: an open tracker and room for the feedback, here and below.
    assert_eq!(
        unsafe { grm_tracker_latest_feedback(t, &mut f) },
        GRM_TRACKER_NO_FEEDBACK
    );
    assert_eq!(
        unsafe { grm_tracker_wait_feedback(t, &mut f, 2_000_000) },
        GRM_TRACKER_TIMEOUT
    );
    assert_eq!(f, GrmFeedback::default(), "untouched");
    unsafe { grm_tracker_close(t) };
}

#[test]
fn a_pose_arrives_as_the_loops_pose_and_feedback_comes_back() {
    let node = loop_node("both");
    let s_pose = services::pose(&node, "both").unwrap();
    let s_feedback = services::feedback(&node, "both").unwrap();
    let poses = s_pose.subscriber_builder().create().unwrap();
    let feedback = s_feedback.publisher_builder().create().unwrap();
    let t = open("both");
    let pose = GrmPose {
        seq: 7,
        timestamp_ns: 123,
        position: [0.016, 0.016, 0.03],
        orientation: [1.0, 0.0, 0.0, 0.0],
        mode: GRM_MODE_PUSH,
        buttons: 2,
        ..GrmPose::default()
    };
    // SAFETY: an open tracker and valid records, here and below.
    assert_eq!(unsafe { grm_tracker_send_pose(t, &pose) }, GRM_TRACKER_OK);
    let got = poses.receive().unwrap().expect("the pose arrived");
    assert_eq!(
        *got,
        msg::Pose {
            seq: 7,
            timestamp_ns: 123,
            position: [0.016, 0.016, 0.03],
            orientation: [1.0, 0.0, 0.0, 0.0],
            mode: msg::MODE_PUSH,
            buttons: 2,
            tool_id: 0,
            _pad: [0; 9],
        }
    );
    for tick in [1, 2] {
        let sample = msg::Feedback {
            tick,
            time_ns: tick * 1_000_000,
            force: [0.0, 0.0, 0.25 * tick as f64],
            contacts: 3,
            tool: 1,
            ..msg::Feedback::default()
        };
        feedback.send_copy(sample).unwrap();
        // A second tool's sample each tick, after tool 0's (id order).
        feedback
            .send_copy(msg::Feedback {
                force: [0.1, 0.0, 0.0],
                contacts: 9,
                tool_id: 1,
                ..sample
            })
            .unwrap();
    }
    let mut f = GrmFeedback::default();
    assert_eq!(
        unsafe { grm_tracker_wait_feedback(t, &mut f, 1_000_000_000) },
        GRM_TRACKER_OK
    );
    // The newest of what had come.
    assert_eq!(
        (f.tick, f.force, f.contacts, f.tool),
        (2, [0.0, 0.0, 0.5], 3, 1)
    );
    let mut again = GrmFeedback::default();
    assert_eq!(
        unsafe { grm_tracker_latest_feedback(t, &mut again) },
        GRM_TRACKER_OK
    );
    assert_eq!(again, f, "latest keeps the newest");
    assert_eq!(
        unsafe { grm_tracker_wait_feedback(t, &mut again, 1_000_000) },
        GRM_TRACKER_TIMEOUT,
        "nothing newer came"
    );
    // Today's calls are tool 0's; the `_of` calls ask for a tool id.
    let mut other = GrmFeedback::default();
    assert_eq!(
        unsafe { grm_tracker_latest_feedback_of(t, 1, &mut other) },
        GRM_TRACKER_OK
    );
    assert_eq!(
        (other.tick, other.force, other.contacts, other.tool_id),
        (2, [0.1, 0.0, 0.0], 9, 1)
    );
    assert_eq!(f.tool_id, 0);
    assert_eq!(
        unsafe { grm_tracker_latest_feedback_of(t, 2, &mut other) },
        GRM_TRACKER_NO_FEEDBACK,
        "no tool 2 in the samples"
    );
    assert_eq!(
        unsafe { grm_tracker_wait_feedback_of(t, 1, &mut other, 1_000_000) },
        GRM_TRACKER_TIMEOUT
    );
    assert_eq!(
        unsafe { grm_tracker_latest_feedback_of(t, GRM_TRACKER_TOOL_CAPACITY, &mut other) },
        GRM_TRACKER_ERR_ARGUMENT
    );
    unsafe { grm_tracker_close(t) };
}

#[test]
fn null_pointers_are_refused_with_a_message() {
    let (p, _) = names("nulls");
    let mut t = null_mut();
    // SAFETY: the null pointers are what is tested; the rest are valid.
    unsafe {
        assert_eq!(
            grm_tracker_open(null(), null(), &mut t),
            GRM_TRACKER_ERR_ARGUMENT
        );
        assert!(last_error().contains("null pointer"), "{}", last_error());
        assert_eq!(
            grm_tracker_open(p.as_ptr(), null(), null_mut()),
            GRM_TRACKER_ERR_ARGUMENT
        );
        assert_eq!(
            grm_tracker_send_pose(null_mut(), &GrmPose::default()),
            GRM_TRACKER_ERR_ARGUMENT
        );
        let mut f = GrmFeedback::default();
        assert_eq!(
            grm_tracker_latest_feedback(null_mut(), &mut f),
            GRM_TRACKER_ERR_ARGUMENT
        );
        assert_eq!(
            grm_tracker_wait_feedback(null_mut(), &mut f, 0),
            GRM_TRACKER_ERR_ARGUMENT
        );
        grm_tracker_close(null_mut());
    }
}

#[test]
fn a_bad_file_prefix_is_an_open_error_with_a_message() {
    // A file prefix is a file name: no slash.
    let (p, bad) = (CString::new("bad").unwrap(), CString::new("a/b").unwrap());
    let mut t = null_mut();
    // SAFETY: valid strings and room for the pointer.
    let code = unsafe { grm_tracker_open(p.as_ptr(), bad.as_ptr(), &mut t) };
    assert_eq!(code, GRM_TRACKER_ERR_OPEN, "{}", last_error());
    assert!(!last_error().is_empty());
    assert!(t.is_null());
}

/// The loop's publisher side in a thread of its own (ports are not
/// `Send`): after 100 ms, one feedback sample of `tick`, then the
/// feedback event.
fn publish_later(prefix: &'static str, tick: u64) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let node = loop_node(prefix);
        let feedback = services::feedback(&node, prefix).unwrap();
        let feedback = feedback.publisher_builder().create().unwrap();
        let events = services::events(&node, prefix).unwrap();
        let notifier = events.notifier_builder().create().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(100));
        let sample = msg::Feedback {
            tick,
            ..msg::Feedback::default()
        };
        feedback.send_copy(sample).unwrap();
        let id = iceoryx2::prelude::EventId::new(grm::ipc::FEEDBACK_EVENT);
        notifier.notify_with_custom_event_id(id).unwrap();
        // Kept until the waiter has looked.
        std::thread::sleep(std::time::Duration::from_millis(400));
    })
}

#[test]
fn a_wait_is_woken_by_the_feedback_event() {
    let t = open("woken");
    let loop_side = publish_later("woken", 9);
    let mut f = GrmFeedback::default();
    // A minute's timeout: the event ends the wait, not the clock.
    // SAFETY: an open tracker and room for the feedback.
    let code = unsafe { grm_tracker_wait_feedback(t, &mut f, 60_000_000_000) };
    assert_eq!(code, GRM_TRACKER_OK, "{}", last_error());
    assert_eq!(f.tick, 9);
    loop_side.join().unwrap();
    unsafe { grm_tracker_close(t) };
}
