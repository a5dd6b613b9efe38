//! Rasterise SVG figures written by uavmec to PNG beside them:
//! `cargo run --release --example svg_to_png -- FILE.svg...`
//! (new figures get their PNG when written; this redraws older ones).

use std::process::ExitCode;

fn main() -> ExitCode {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        eprintln!("usage: svg_to_png FILE.svg...");
        return ExitCode::from(2);
    }
    let mut failed = false;
    for f in &files {
        let path = std::path::Path::new(f);
        let result = std::fs::read_to_string(path)
            .map_err(|e| e.to_string())
            .and_then(|svg| uavmec::report::raster::svg_to_png(&svg))
            .and_then(|png| {
                uavmec::report::files::atomic_write(&path.with_extension("png"), &png)
                    .map_err(|e| e.to_string())
            });
        if let Err(e) = result {
            eprintln!("{f}: {e}");
            failed = true;
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
