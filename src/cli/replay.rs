//! `uavmec replay`: traces → one self-contained HTML page that plays them side by side.

use super::CliError;
use std::path::PathBuf;
use uavmec::report::files::atomic_write;
use uavmec::report::replay::{parse_trace, render_page};

/// Arguments of `uavmec replay`.
#[derive(clap::Args)]
pub struct Args {
    /// One or more JSON-lines traces (`simulate --trace`, `eval --trace`), shown side by
    /// side on the same episode index and slot.
    #[arg(required = true, value_name = "TRACE")]
    pub traces: Vec<PathBuf>,
    /// The HTML page to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Names of the views, comma-separated, one per trace (default: the file names).
    #[arg(long, value_delimiter = ',')]
    pub labels: Vec<String>,
    /// Overwrite an existing --out file.
    #[arg(long)]
    pub force: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    if !args.labels.is_empty() && args.labels.len() != args.traces.len() {
        return Err(CliError::usage(format!(
            "--labels names {} views for {} traces; give one label per trace",
            args.labels.len(),
            args.traces.len()
        )));
    }
    super::prepare_output(Some(&args.out), args.force)?;
    let mut traces = Vec::with_capacity(args.traces.len());
    for (i, p) in args.traces.iter().enumerate() {
        let text = std::fs::read_to_string(p)
            .map_err(|e| CliError::usage(format!("{}: {e}", p.display())))?;
        let label = match args.labels.get(i) {
            Some(l) => l.clone(),
            None => p
                .file_name()
                .map_or_else(|| p.display().to_string(), |f| f.to_string_lossy().into()),
        };
        let t = parse_trace(&text, &label)
            .map_err(|e| CliError::usage(format!("{}: {e}", p.display())))?;
        traces.push(t);
    }
    let page = render_page(&traces);
    atomic_write(&args.out, page.as_bytes())
        .map_err(|e| CliError::failure(format!("{}: {e}", args.out.display())))?;
    let eps: Vec<String> = traces
        .iter()
        .map(|t| t.episodes.len().to_string())
        .collect();
    println!(
        "wrote {} ({:.2} MB; {} episodes per trace)",
        args.out.display(),
        page.len() as f64 / 1e6,
        eps.join(" / ")
    );
    Ok(())
}
