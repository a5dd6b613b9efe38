//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<(), CliError>`.

pub mod alloc;
pub mod bench;
pub mod cartpole;
pub mod claims;
pub mod config;
pub mod eval;
pub mod replay;
pub mod reproduce;
pub mod simulate;
pub mod train;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use uavmec::env::config::MemoryError;
use uavmec::env::trace::Tracer;
use uavmec::report::files::OutputError;

/// An error to print and exit with: code 2 for bad input (config, arguments,
/// an output the rule refuses, a config too big for the machine), 1 for
/// failures while running (docs/RUNS.md, "Exit codes").
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub code: u8,
}

impl CliError {
    /// Bad input from the user (exit code 2).
    pub fn usage(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 2,
        }
    }
    /// A failure while running (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 1,
        }
    }
    /// An I/O failure naming its operation and path (exit code 1).
    pub fn io(op: &str, path: &std::path::Path, e: &std::io::Error) -> Self {
        Self::failure(uavmec::report::files::io_message(op, path, e))
    }
}

impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        match e {
            OutputError::Refused(s) => CliError::usage(s),
            OutputError::Io(s) => CliError::failure(s),
        }
    }
}

impl From<MemoryError> for CliError {
    fn from(e: MemoryError) -> Self {
        CliError::usage(e.to_string())
    }
}

/// Before any work: the output rule for a file (`report::files::prepare_output`):
/// an existing one is refused unless `--force`; missing parents are created.
pub fn prepare_output(path: Option<&Path>, force: bool) -> Result<(), CliError> {
    match path {
        Some(p) => {
            uavmec::report::files::prepare_output(p, uavmec::report::files::Output::File, force)
                .map_err(CliError::from)
        }
        None => Ok(()),
    }
}

/// Creates the `--trace` file (after [`prepare_output`]).
pub fn open_trace(path: Option<&Path>) -> Result<Option<BufWriter<File>>, CliError> {
    path.map(|p| {
        File::create(p)
            .map(BufWriter::new)
            .map_err(|e| CliError::io("create", p, &e))
    })
    .transpose()
}

/// The `--trace` tracer, if any, as the episode loops take it.
pub fn as_dyn(t: &mut Option<Tracer<BufWriter<File>>>) -> Option<&mut Tracer<dyn Write>> {
    t.as_mut().map(|t| t as &mut Tracer<dyn Write>)
}

/// Flushes a trace; names the file on an I/O error.
pub fn finish_trace(
    tracer: Option<Tracer<BufWriter<File>>>,
    path: Option<&Path>,
) -> Result<(), CliError> {
    match (tracer, path) {
        (Some(t), Some(p)) => t
            .finish()
            .map(|_| ())
            .map_err(|e| CliError::io("write", p, &e)),
        _ => Ok(()),
    }
}
