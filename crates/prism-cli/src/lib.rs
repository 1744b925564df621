//! The pieces of the `prism-topomap` command-line tool, as a library so that tests and other
//! tools can run a log end to end: loading and running ([`run_log`]), simulated runs
//! ([`sim_run`]), the figures of a run ([`metrics`]) and why they are what they are
//! ([`diagnosis`]), open exports ([`export`], [`convert`], [`foxglove`]) and pictures
//! ([`picture`], [`plan_picture`]).
#![deny(missing_docs)]

pub mod benchmarks;
pub mod convert;
pub mod diagnosis;
pub mod eval_matrix;
pub mod export;
pub mod foxglove;
pub mod metrics;
pub mod picture;
pub mod plan_picture;
pub mod plot;
pub mod report;
pub mod run_log;
pub mod sim_run;
pub mod soak;
pub mod stage_report;
pub mod train_place;
