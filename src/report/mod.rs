//! What a training run writes to disk: run directories and manifests
//! ([`files`]), metric tables ([`csv`]), seed statistics ([`stats`]) and
//! figures as SVG written here ([`svg`], styled by [`style`]) with PNG copies
//! drawn by `resvg` ([`raster`]), the replay page of traces ([`replay`]), and
//! per-seed score files with the claims checker ([`claims`]).
//! Plain numbers; knows no learner.
//! The layout of a run directory is described in `docs/RUNS.md`.

pub mod claims;
pub mod csv;
pub mod files;
pub mod raster;
pub mod replay;
pub mod stats;
pub mod style;
pub mod svg;
