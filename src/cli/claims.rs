//! `uavmec claims`: recomputes every number of a claims file (docs/claims.json)
//! from the committed `scores.csv` files and says which do not hold.

use super::CliError;
use std::path::PathBuf;
use uavmec::report::claims::{check_claims, ClaimsFile};

/// Arguments of `uavmec claims`.
#[derive(clap::Args)]
pub struct Args {
    /// The claims file.
    #[arg(long, default_value = "docs/claims.json")]
    pub file: PathBuf,
    /// Repository root its paths (`root`, each claim's `doc`) are relative to.
    #[arg(long, default_value = ".")]
    pub repo: PathBuf,
}

/// Prints one line per claim; exit 1 if any does not hold, 2 for an unreadable file.
pub fn run(a: Args) -> Result<(), CliError> {
    let text = std::fs::read_to_string(&a.file).map_err(|e| CliError::io("read", &a.file, &e))?;
    let file: ClaimsFile = serde_json::from_str(&text)
        .map_err(|e| CliError::usage(format!("{}: {e}", a.file.display())))?;
    let checks = check_claims(&a.repo, &file);
    let mut held = 0;
    for c in &checks {
        let got = match &c.computed {
            Ok(v) => v.clone(),
            Err(e) => format!("error: {e}"),
        };
        held += usize::from(c.ok);
        println!(
            "{} fig{} {} / {} / {}: written {}, computed {got} ({})",
            if c.ok { "ok  " } else { "FAIL" },
            c.claim.figure,
            c.claim.series,
            c.claim.metric,
            c.claim.statistic,
            c.claim.value,
            c.claim.doc
        );
    }
    println!("{held} of {} claims hold", checks.len());
    if held == checks.len() {
        Ok(())
    } else {
        Err(CliError::failure(format!(
            "{} claim(s) of {} do not hold",
            checks.len() - held,
            a.file.display()
        )))
    }
}
