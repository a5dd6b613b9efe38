//! Redraws `results/cartpole/learning_curve.svg` (and its PNG) from the
//! committed `results/cartpole/curves.csv`, without training:
//! `cargo run --release --example cartpole_plot [-- DIR]`.

use std::path::PathBuf;
use uavmec::algo::cartpole_ppo::{redraw_cartpole_curves, CartPoleConfig};

fn main() {
    let dir = std::env::args().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("results/cartpole"),
        PathBuf::from,
    );
    let target = CartPoleConfig::default().target_return;
    if let Err(e) = redraw_cartpole_curves(&dir, target) {
        eprintln!("{}: {e}", dir.display());
        std::process::exit(1);
    }
}
