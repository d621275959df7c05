//! Recordings' errors are enums a caller can match (issue 14): a file
//! the writer cannot create is `RecordError::Create`; a recording cut
//! short is `ReadError::NoEnd` with its last line, or
//! `ReadError::EndsBefore` with the header key it lacks; a tick's
//! substeps past the range is `ReadError::OutOfBounds` at its line, with
//! the range; a tick out of order is `ReadError::OutOfOrder`.

use std::path::{Path, PathBuf};

use grm::cut::ToolMode;
use grm::model::ToolShape;
use grm::rt::Command;
use grm::rt::record::{self, Event, Header, ReadError, RecordError, TickInput};

fn header() -> Header {
    Header {
        scene: None,
        scene_hash: Some(0x1234),
        voxel_model: false,
        gravity: [0.0, 0.0, -9.81],
        shape: ToolShape::Sphere { radius: 0.004 },
        more_shapes: Vec::new(),
        clock: "virtual".into(),
        rate_hz: 1000.0,
        time_scale: 1.0,
        voxel_scale: 1.0,
    }
}

/// A recording of three ticks and a pause command: 9 header lines, then
/// `t 0`, `c 1 pause`, `t 1`, `t 2`, `end` (lines 10 to 14).
fn recorded(dir: &Path) -> PathBuf {
    let path = dir.join("run.rec");
    let rec = record::Recorder::start(&path, &header()).unwrap();
    let tick = |tick| {
        Event::Tick(TickInput {
            tick,
            substeps: 2,
            faces: 0,
            ops: 0,
            paused: false,
            tool: Some((ToolMode::Push, [0.0, 0.0, 0.01], [1.0, 0.0, 0.0, 0.0])),
            more_tools: [None; grm::rt::TOOL_CAPACITY - 1],
            iterations: None,
        })
    };
    for e in [
        tick(0),
        Event::Command(1, Command::Pause),
        tick(1),
        tick(2),
        Event::End {
            ticks: 3,
            state_hash: 0xabc,
            dropped: 0,
        },
    ] {
        rec.events.try_send(e).unwrap();
    }
    assert_eq!(rec.finish().unwrap(), 5);
    path
}

/// `path`'s lines, edited by `f`, written beside it as `name`.
fn edited(path: &Path, name: &str, f: impl Fn(&mut Vec<String>)) -> PathBuf {
    let mut lines: Vec<String> = std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    f(&mut lines);
    let out = path.with_file_name(name);
    std::fs::write(&out, lines.join("\n") + "\n").unwrap();
    out
}

#[test]
fn a_whole_recording_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let r = record::read(&recorded(dir.path())).unwrap();
    assert_eq!(r.header, header());
    assert_eq!(r.events.len(), 4);
    assert_eq!(r.end, (3, 0xabc, 0));
}

#[test]
fn a_recording_cut_short_says_its_last_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = recorded(dir.path());
    let cut = edited(&path, "cut.rec", |l| l.truncate(12));
    match record::read(&cut) {
        Err(ReadError::NoEnd { path, last_line }) => {
            assert_eq!((path, last_line), (cut.clone(), 12));
        }
        other => panic!("wanted NoEnd at line 12, got {other:?}"),
    }
    let header_only = edited(&path, "head.rec", |l| l.truncate(5));
    match record::read(&header_only) {
        Err(ReadError::EndsBefore { key, .. }) => assert_eq!(key, "tool"),
        other => panic!("wanted EndsBefore `tool`, got {other:?}"),
    }
}

#[test]
fn values_out_of_range_and_ticks_out_of_order_name_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = recorded(dir.path());
    let subst = edited(&path, "subst.rec", |l| {
        l[12] = l[12].replacen("t 2 2 ", "t 2 65 ", 1);
    });
    match record::read(&subst) {
        Err(ReadError::OutOfBounds { line, error, .. }) => {
            assert_eq!(line, 13);
            assert_eq!((error.range.as_str(), error.got.as_str()), ("1..=64", "65"));
        }
        other => panic!("wanted OutOfBounds at line 13, got {other:?}"),
    }
    let rate = edited(&path, "rate.rec", |l| l[7] = "rate_hz 0.0".into());
    assert!(
        matches!(
            record::read(&rate),
            Err(ReadError::OutOfBounds { line: 8, .. })
        ),
        "{:?}",
        record::read(&rate)
    );
    let order = edited(&path, "order.rec", |l| {
        l.swap(11, 12);
    });
    match record::read(&order) {
        Err(ReadError::OutOfOrder {
            line,
            command,
            tick,
            next,
            ..
        }) => assert_eq!((line, command, tick, next), (12, false, 2, 1)),
        other => panic!("wanted OutOfOrder at line 12, got {other:?}"),
    }
}

#[test]
fn a_recording_that_cannot_be_created_or_opened_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-dir").join("run.rec");
    match record::Recorder::start(&missing, &header()) {
        Err(RecordError::Create { path, source }) => {
            assert_eq!(path, missing);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        Err(e) => panic!("wanted Create, got {e:?}"),
        Ok(_) => panic!("created a file in a missing directory"),
    }
    assert!(matches!(
        record::read(&missing),
        Err(ReadError::Open { .. })
    ));
}
