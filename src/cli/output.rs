//! What a command writes, kept safe from the ways a run ends badly:
//!
//! - [`OutFile`]: a file written at the end of a run (a report, stats),
//!   checked writable before the run starts, and written whole — into a
//!   temporary file beside it, then renamed over it — so a kill leaves
//!   the old file or the new one, never half of one.
//! - `say!`: a line to stdout that never panics. A closed
//!   pipe (`grm run | head -1`) or a full disk (`> /dev/full`) stops
//!   stdout, not the command; [`stdout_error`] says afterwards what went
//!   wrong. Commands write their files before their summaries.
//! - [`stop_on_signals`]: SIGINT and SIGTERM (what `timeout`, CI runners
//!   and systemd send) set a flag the loop stops on; a second one, a
//!   second or more later, ends the process at once.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::Context;

/// A file to be written at the end of a run.
pub struct OutFile {
    path: PathBuf,
    what: &'static str,
    target: Target,
}

enum Target {
    /// A regular file (or a new one): written to `tmp`, renamed over it.
    Renamed { tmp: PathBuf, file: Option<File> },
    /// Something else that exists (a device, a pipe): written in place.
    Direct(File),
}

impl OutFile {
    /// Checks now that `path` can be written, by creating the temporary
    /// file it will be written through (beside it, so the rename stays on
    /// one file system). `what` names it in errors ("the report").
    pub fn prepare(path: &Path, what: &'static str) -> anyhow::Result<OutFile> {
        let named = || format!("cannot write {what} {}", path.display());
        let meta = std::fs::metadata(path).ok();
        if meta.as_ref().is_some_and(|m| m.is_dir()) {
            anyhow::bail!("{}: it is a directory", named());
        }
        let target = match meta {
            Some(m) if !m.is_file() => Target::Direct(
                OpenOptions::new()
                    .write(true)
                    .open(path)
                    .with_context(named)?,
            ),
            _ => {
                let name = path
                    .file_name()
                    .with_context(|| format!("{}: no file name", named()))?;
                let mut tmp_name = std::ffi::OsString::from(".");
                tmp_name.push(name);
                tmp_name.push(format!(".{}.tmp", std::process::id()));
                let tmp = path.with_file_name(tmp_name);
                let file = File::create(&tmp).with_context(named)?;
                Target::Renamed {
                    tmp,
                    file: Some(file),
                }
            }
        };
        Ok(OutFile {
            path: path.to_path_buf(),
            what,
            target,
        })
    }

    /// The path it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `bytes` as the whole file.
    pub fn write(mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let named = || format!("cannot write {} {}", self.what, self.path.display());
        match &mut self.target {
            Target::Direct(f) => f.write_all(bytes).with_context(named)?,
            Target::Renamed { tmp, file } => {
                let mut f = file.take().expect("written once");
                f.write_all(bytes).with_context(named)?;
                f.sync_all().with_context(named)?;
                drop(f);
                std::fs::rename(&*tmp, &self.path).with_context(named)?;
                // Renamed: nothing left to remove.
                tmp.clear();
            }
        }
        Ok(())
    }
}

impl Drop for OutFile {
    fn drop(&mut self) {
        if let Target::Renamed { tmp, .. } = &self.target
            && !tmp.as_os_str().is_empty()
        {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Checks that a file written during the run (a recording) can be
/// created at `path`, leaving no file behind that was not there.
pub fn check_creatable(path: &Path, what: &'static str) -> anyhow::Result<()> {
    let named = || format!("cannot write {what} {}", path.display());
    if path.is_dir() {
        anyhow::bail!("{}: it is a directory", named());
    }
    let existed = path.exists();
    OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .with_context(named)?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// The first error writing to stdout, if any. Held across the check and
/// the write, so one failure stops every later line (a parking_lot lock:
/// no poisoning to unwrap; never taken on the loop's thread).
static STDOUT_ERROR: parking_lot::Mutex<Option<io::ErrorKind>> = parking_lot::Mutex::new(None);

/// Writes one line to stdout; after the first failure, nothing more.
pub fn line(args: std::fmt::Arguments<'_>) {
    let mut failed = STDOUT_ERROR.lock();
    if failed.is_some() {
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|_| out.write_all(b"\n")) {
        *failed = Some(e.kind());
    }
}

/// Flushes stdout and returns the first error met writing to it.
pub fn stdout_error() -> Option<io::ErrorKind> {
    let mut failed = STDOUT_ERROR.lock();
    if failed.is_none()
        && let Err(e) = io::stdout().lock().flush()
    {
        *failed = Some(e.kind());
    }
    *failed
}

/// `println!` that never panics: see [`line`].
macro_rules! say {
    () => {
        $crate::cli::output::line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::cli::output::line(format_args!($($arg)*))
    };
}

/// Set by the first SIGINT or SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);
/// When the first one came (`CLOCK_MONOTONIC`, ns; 0: none yet).
static FIRST_NS: AtomicU64 = AtomicU64::new(0);
/// A signal this soon after the first is the same request delivered again
/// (`timeout` signals its child and then the child's whole process
/// group), not a second Ctrl-C.
const REPEAT_NS: u64 = 1_000_000_000;

/// A flag that SIGINT and SIGTERM set. A second signal of either kind at
/// least a second after the first ends the process at once (exit status
/// 130 or 143); one sooner is taken as the first delivered again.
/// Installed once; later calls return the same flag.
pub fn stop_on_signals() -> anyhow::Result<&'static AtomicBool> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    static INSTALLED: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    if INSTALLED.get().is_some() {
        return Ok(&STOP);
    }
    for sig in [SIGINT, SIGTERM] {
        let handler = move || {
            let now = grm::rt::monotonic_ns().max(1);
            match FIRST_NS.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
                Ok(_) => STOP.store(true, Ordering::SeqCst),
                Err(first) if now.saturating_sub(first) >= REPEAT_NS => {
                    signal_hook::low_level::exit(128 + sig)
                }
                Err(_) => {}
            }
        };
        // SAFETY: the handler only reads the clock, uses atomics and, on a
        // later signal, `_exit`s: all async-signal-safe.
        unsafe { signal_hook::low_level::register(sig, handler) }
            .context("cannot install the signal handlers")?;
    }
    let _ = INSTALLED.set(());
    Ok(&STOP)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prepared_file_keeps_the_old_content_until_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.json");
        std::fs::write(&p, "old").unwrap();
        let out = OutFile::prepare(&p, "the report").unwrap();
        // During the run: the old file is whole, the temporary beside it.
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        out.write(b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_file_never_written_leaves_the_old_one_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.json");
        std::fs::write(&p, "old").unwrap();
        drop(OutFile::prepare(&p, "the report").unwrap());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn unwritable_places_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = OutFile::prepare(dir.path(), "the report").err().unwrap();
        assert!(format!("{e:#}").contains("is a directory"), "{e:#}");
        let e = OutFile::prepare(&dir.path().join("x/y.json"), "the stats")
            .err()
            .unwrap();
        assert!(
            format!("{e:#}").starts_with("cannot write the stats"),
            "{e:#}"
        );
        assert!(check_creatable(&dir.path().join("x/y.rec"), "the recording").is_err());
        check_creatable(&dir.path().join("y.rec"), "the recording").unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
