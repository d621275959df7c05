//! A run's tick times in HdrHistogram's interval log format, so the
//! histogram tools of any HdrHistogram implementation read a run
//! (`grm run --hdr-log FILE`, docs/realtime.md).
//!
//! Written off the loop, once the run is over, from the histogram the
//! loop filled ([`crate::rt::Sim::tick_histogram`]): one interval, the
//! whole run, tagged `ticks`, values in ns. The histogram is encoded
//! compressed (V2 with deflate), the encoding the format's readers expect.

use std::io;
use std::time::{Duration, SystemTime};

use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};

use super::stats::Histogram;

/// The interval's tag.
pub const TAG: &str = "ticks";

/// Why the log could not be written.
#[derive(Debug)]
pub enum HdrLogError {
    /// Writing the bytes failed.
    Io(io::Error),
    /// Encoding the histogram failed.
    Encode(String),
}

impl std::fmt::Display for HdrLogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io(e) => write!(f, "{e}"),
            Self::Encode(e) => write!(f, "encoding the histogram: {e}"),
        }
    }
}

impl std::error::Error for HdrLogError {}

/// Writes `hist` as one interval that started at `start` (wall time;
/// the log's StartTime and BaseTime) and lasted `length` on the run's
/// clock.
pub fn write(
    out: &mut impl io::Write,
    hist: &Histogram,
    scene: &str,
    start: SystemTime,
    length: Duration,
) -> Result<(), HdrLogError> {
    let mut serializer = V2DeflateSerializer::new();
    let mut log = IntervalLogWriterBuilder::new()
        .add_comment(&format!("grm run: tick times (ns) of scene {scene}"))
        .with_start_time(start)
        .with_base_time(start)
        .begin_log_with(&mut *out, &mut serializer)
        .map_err(HdrLogError::Io)?;
    let tag = Tag::new(TAG).expect("a tag without commas");
    log.write_histogram(hist.hdr(), Duration::ZERO, length, Some(tag))
        .map_err(|e| HdrLogError::Encode(format!("{e:?}")))?;
    Ok(())
}

/// The log as bytes (see [`write()`]).
pub fn to_bytes(
    hist: &Histogram,
    scene: &str,
    start: SystemTime,
    length: Duration,
) -> Result<Vec<u8>, HdrLogError> {
    let mut buf = Vec::new();
    write(&mut buf, hist, scene, start, length)?;
    Ok(buf)
}
