//! Dataset readers and writers for prism-topomap. One file per format.
#![deny(missing_docs)]

pub mod bag;
pub mod carmen;
pub mod kitti;

pub use bag::{BagError, BagOptions, BagRun};
pub use carmen::{CarmenError, CarmenLog, CarmenScan, LogKind};
pub use kitti::{KittiError, KittiRun, KittiWriter};
