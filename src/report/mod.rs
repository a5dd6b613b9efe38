//! What a training run writes to disk: run directories and manifests
//! ([`files`]), metric tables ([`csv`]), seed statistics ([`stats`]) and
//! figures as SVG written here ([`svg`], styled by [`style`]) with PNG copies
//! drawn by `resvg` ([`raster`]), and the replay page of traces ([`replay`]).
//! Plain numbers; knows no learner.
//! The layout of a run directory is described in `docs/RUNS.md`.

pub mod csv;
pub mod files;
pub mod raster;
pub mod replay;
pub mod stats;
pub mod style;
pub mod svg;
