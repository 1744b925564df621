//! Dataset readers for prism-topomap. One file per format.
#![deny(missing_docs)]

pub mod carmen;

pub use carmen::{CarmenError, CarmenLog, CarmenScan, LogKind};
