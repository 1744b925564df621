//! prism-eval: the paper's evaluation (Sec. III and V) on simulated worlds.
//!
//! - [`mapping_quality`]: Table V, `N_comp`, coverage, SPL and inconsistent edges of a map
//!   against the simulator's ground truth;
//! - [`run`]: one mapping run (world × noise level × seed) end to end;
//! - [`place_recognition`] and [`place_recognition_logs`]: Table III on simulated worlds, and
//!   frame to frame on real logs.
#![deny(missing_docs)]

pub mod location_regions;
pub mod mapping_quality;
pub mod matching;
pub mod place_recognition;
pub mod place_recognition_logs;
pub mod run;

pub use mapping_quality::{MappingQuality, evaluate_map};
pub use run::{RunResult, RunSpec, run_mapping};
