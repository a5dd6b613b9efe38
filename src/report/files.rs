//! Run directories, atomic writes, the git revision and `manifest.json`.

use serde::{Deserialize, Serialize};
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

/// File name of the manifest inside a run directory.
pub const MANIFEST_FILE: &str = "manifest.json";

/// Write `bytes` to `path` atomically: write a temporary file in the same
/// directory, fsync it, rename it over `path`, then fsync the directory
/// (best effort). Readers see the old file or the new one, never a torn one.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "atomic_write: no file name"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp.{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
        return result;
    }
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// What a command writes to an output path (docs/RUNS.md, "The output rule").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// A directory of files (a run, an evaluation, CartPole curves).
    Dir,
    /// One file (a `simulate --trace`).
    File,
}

/// Why an output cannot be written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputError {
    /// The output rule refuses it (bad input, exit code 2): it exists and
    /// `--force` was not given, or it is not ours to replace.
    Refused(String),
    /// The file system failed (exit code 1); the message names the operation and the path.
    Io(String),
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OutputError::Refused(s) | OutputError::Io(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for OutputError {}

impl From<OutputError> for io::Error {
    fn from(e: OutputError) -> io::Error {
        match e {
            OutputError::Refused(s) => io::Error::new(io::ErrorKind::AlreadyExists, s),
            OutputError::Io(s) => io::Error::other(s),
        }
    }
}

/// `cannot <op> <path>: <error>`: an I/O error that names its operation and path.
pub fn io_message(op: &str, path: &Path, e: &io::Error) -> String {
    format!("cannot {op} {}: {e}", path.display())
}

fn io_err(op: &str, path: &Path, e: io::Error) -> OutputError {
    OutputError::Io(io_message(op, path, &e))
}

/// Checks the output rule for `path` without touching the disk, so a command
/// can refuse before any work:
///
/// - missing (or, for [`Output::Dir`], an empty directory): allowed;
/// - [`Output::Dir`], non-empty: refused without `force`; with `force` allowed
///   only if it holds a `manifest.json` (a previous run), so a typo cannot
///   delete other data;
/// - [`Output::File`], an existing file: refused without `force`; a directory
///   is always refused.
pub fn check_output(path: &Path, kind: Output, force: bool) -> Result<(), OutputError> {
    let meta = match fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_err("inspect", path, e)),
    };
    let p = path.display();
    match kind {
        Output::File => {
            if meta.is_dir() {
                return Err(OutputError::Refused(format!(
                    "{p} is a directory; give a file name"
                )));
            }
            if !force {
                return Err(OutputError::Refused(format!(
                    "{p} exists; pass --force to replace it"
                )));
            }
            Ok(())
        }
        Output::Dir => {
            if !meta.is_dir() {
                return Err(OutputError::Refused(format!(
                    "{p} exists and is not a directory"
                )));
            }
            let non_empty = fs::read_dir(path)
                .map_err(|e| io_err("list", path, e))?
                .next()
                .is_some();
            if !non_empty {
                return Ok(());
            }
            if !force {
                return Err(OutputError::Refused(format!(
                    "output directory {p} exists and is not empty; pass --force to replace it \
                     (a training run can also be continued with `train --resume {p}`)"
                )));
            }
            if !path.join(MANIFEST_FILE).is_file() {
                return Err(OutputError::Refused(format!(
                    "{p} is not empty and holds no {MANIFEST_FILE}, so it is not a run \
                     directory; refusing to clear it even with --force"
                )));
            }
            Ok(())
        }
    }
}

/// Makes room for an output after [`check_output`]: creates the missing parent
/// directories; a [`Output::Dir`] is cleared (when `force` allowed it) and
/// created; a [`Output::File`] is left for its writer, which replaces it.
/// Every command that writes goes through this (docs/RUNS.md).
pub fn prepare_output(path: &Path, kind: Output, force: bool) -> Result<(), OutputError> {
    check_output(path, kind, force)?;
    match kind {
        Output::File => match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => {
                fs::create_dir_all(d).map_err(|e| io_err("create directory", d, e))
            }
            _ => Ok(()),
        },
        Output::Dir => {
            if path.is_dir() && force {
                fs::remove_dir_all(path).map_err(|e| io_err("clear", path, e))?;
            }
            fs::create_dir_all(path).map_err(|e| io_err("create directory", path, e))
        }
    }
}

/// Create the run directory `path` (and its parents): [`prepare_output`] with
/// [`Output::Dir`], as an `io::Error` (a refusal has kind `AlreadyExists`).
pub fn create_run_dir(path: &Path, force: bool) -> io::Result<()> {
    prepare_output(path, Output::Dir, force).map_err(io::Error::from)
}

/// Check that `path` is an existing run directory (holds `manifest.json`),
/// for `--resume`.
pub fn require_run_dir(path: &Path) -> io::Result<()> {
    if path.join(MANIFEST_FILE).is_file() {
        Ok(())
    } else {
        Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!(
                "{} is not a run directory (no {MANIFEST_FILE})",
                path.display()
            ),
        ))
    }
}

/// `git rev-parse HEAD` of the source tree this crate was built from (falling
/// back to the current directory), with `-dirty` appended when `git status
/// --porcelain` reports changes; `"unknown"` if git or the repository is
/// unavailable.
pub fn git_revision() -> String {
    for dir in [Path::new(env!("CARGO_MANIFEST_DIR")), Path::new(".")] {
        if let Some(rev) = git_in(dir, &["rev-parse", "HEAD"]) {
            let dirty = git_in(dir, &["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            return if dirty { format!("{rev}-dirty") } else { rev };
        }
    }
    "unknown".to_string()
}

fn git_in(dir: &Path, args: &[&str]) -> Option<String> {
    if !dir.is_dir() {
        return None;
    }
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Seconds since the Unix epoch, now.
pub fn unix_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Format Unix seconds as RFC 3339 UTC, e.g. `2024-03-01T12:00:00Z`.
pub fn rfc3339_utc(unix_secs: u64) -> String {
    let days = (unix_secs / 86_400) as i64;
    let rem = unix_secs % 86_400;
    // Civil-from-days (H. Hinnant), proleptic Gregorian.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// What produced a run: written once as `manifest.json` in the run directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The fully resolved configuration (defaults merged with files and flags).
    pub config: serde_json::Value,
    /// Master seed of the run.
    pub seed: u64,
    /// `CARGO_PKG_VERSION` of the binary.
    pub crate_version: String,
    /// [`git_revision`] at start.
    pub git_revision: String,
    /// Worker threads used.
    pub threads: usize,
    /// `std::env::args()` of the process.
    pub command_line: Vec<String>,
    /// Start time, RFC 3339 UTC.
    pub start_time: String,
    /// Start time, Unix seconds.
    pub start_unix: u64,
}

impl Manifest {
    /// A manifest for a run starting now; fills version, revision, command
    /// line and time.
    pub fn new(config: serde_json::Value, seed: u64, threads: usize) -> Self {
        let now = unix_now();
        Self {
            config,
            seed,
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: git_revision(),
            threads,
            command_line: std::env::args().collect(),
            start_time: rfc3339_utc(now),
            start_unix: now,
        }
    }

    /// Write `dir/manifest.json` atomically (pretty JSON, trailing newline).
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        let mut s = serde_json::to_string_pretty(self).map_err(io::Error::other)?;
        s.push('\n');
        atomic_write(&dir.join(MANIFEST_FILE), s.as_bytes())
    }

    /// Read `dir/manifest.json`.
    pub fn read(dir: &Path) -> io::Result<Self> {
        let s = fs::read_to_string(dir.join(MANIFEST_FILE))?;
        serde_json::from_str(&s).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_known_dates() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_709_294_400), "2024-03-01T12:00:00Z");
        assert_eq!(rfc3339_utc(4_102_444_799), "2099-12-31T23:59:59Z");
    }
}
