//! What a training run writes to disk: run directories and manifests
//! ([`files`]), metric tables ([`csv`]), seed statistics ([`stats`]) and
//! figures as self-written SVG ([`svg`]) with PNG copies ([`raster`],
//! [`png`], [`font`]), and the replay page of traces ([`replay`]). Plain numbers; knows no learner.
//! The layout of a run directory is described in `docs/RUNS.md`.

pub mod csv;
pub mod files;
pub mod font;
pub mod png;
pub mod raster;
pub mod replay;
pub mod stats;
pub mod svg;
