//! Draws the tuning curves of docs/TUNING.md with `report::svg`.
//! `cargo run --release --example tuning_plots` reads
//! `results/tuning/plots.json` — `[{"name", "title", "series": [{"label", "runs": [dir, …]}],
//! "metrics"?: [column, …]}]` — and writes `results/tuning/<name>.svg` (and
//! `<name>_<column>.svg` for every further metric): per series the mean over its runs of
//! the 20-episode trailing mean of the column (default `processed_pct`; band: ± one std
//! across runs). With names as arguments (`… tuning_plots -- session7_gain`) it draws only
//! those figures. A figure one of whose runs is not in `results/tuning/runs` is left as it
//! is (session 6's MADDPG "defaults" series read `results/full`, rerun with new defaults
//! later and not committed).

use std::path::Path;
use uavmec::report::csv::CsvTable;
use uavmec::report::stats::{mean_std_across, moving_average};
use uavmec::report::svg::{line_chart, Chart, Series};

/// Axis label of a `metrics.csv` column.
fn axis(column: &str) -> String {
    match column {
        "processed_pct" => "processed tasks, % (20-episode mean)".into(),
        "collisions" => "collisions per episode (20-episode mean)".into(),
        c => format!("{c} (20-episode mean)"),
    }
}

/// Values a column can take (the band and axis stay inside).
fn bounds(column: &str) -> (f64, f64) {
    match column {
        "processed_pct" => (0.0, 100.0),
        "collisions" => (0.0, f64::INFINITY),
        _ => (f64::NEG_INFINITY, f64::INFINITY),
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/tuning");
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("plots.json")).unwrap()).unwrap();
    let only: Vec<String> = std::env::args().skip(1).collect();
    for fig in spec.as_array().unwrap() {
        let name = fig["name"].as_str().unwrap();
        if !only.is_empty() && !only.iter().any(|n| n == name) {
            continue;
        }
        let metrics: Vec<&str> = fig["metrics"]
            .as_array()
            .map(|m| m.iter().map(|c| c.as_str().unwrap()).collect())
            .unwrap_or_else(|| vec!["processed_pct"]);
        let runs = |s: &serde_json::Value| -> Vec<std::path::PathBuf> {
            s["runs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| {
                    root.join("runs")
                        .join(r.as_str().unwrap())
                        .join("metrics.csv")
                })
                .collect()
        };
        let missing: Vec<_> = fig["series"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(runs)
            .filter(|p| !p.exists())
            .collect();
        if !missing.is_empty() {
            // Drawing without them would silently drop or change series.
            eprintln!("{name}: not redrawn, missing {missing:?}");
            continue;
        }
        for (k, column) in metrics.iter().enumerate() {
            let mut chart = Chart::new(fig["title"].as_str().unwrap(), "episode", axis(column))
                .with_bounds(bounds(column).0, bounds(column).1)
                .with_caption(
                    "lines: mean over runs of the 20-episode trailing mean; band: ± 1 sd across runs \
                     (n in the legend; none for n=1), clipped to the axis range",
                );
            for s in fig["series"].as_array().unwrap() {
                let mut curves = Vec::new();
                for p in runs(s) {
                    let t = CsvTable::read(&p).unwrap();
                    curves.push(moving_average(&t.column_f64(column).unwrap(), 20));
                }
                let (mean, std) = mean_std_across(&curves);
                let x = (0..mean.len()).map(|i| i as f64).collect();
                let label = format!("{} (n={})", s["label"].as_str().unwrap(), curves.len());
                let mut series = Series::new(label, x, mean);
                if curves.len() > 1 {
                    series = series.with_spread(&std);
                }
                chart = chart.with_series(series);
            }
            let file = if k == 0 {
                format!("{name}.svg")
            } else {
                format!("{name}_{column}.svg")
            };
            line_chart(&root.join(file), &chart).unwrap();
        }
    }
}
