//! PRISM-TopoMap: online topological mapping with place recognition and scan matching
//! (Muravyev et al., IEEE RA-L 2025).
//!
//! The robot keeps a graph of locations; each location holds a local occupancy grid and a
//! place descriptor, each edge the relative pose `u_from_v` of two locations. There are no
//! global coordinates, so odometry drift never accumulates across the map.
#![deny(missing_docs)]

pub mod clock;
pub mod config;
pub mod config_check;
pub mod frame;
pub mod graph;
pub mod grid;
pub mod heading_cycle;
pub mod map_file;
pub mod mapper;
pub mod matching;
pub mod odometry_noise;
pub mod place;
pub mod pose;
pub mod uncertainty;

pub use config::Config;
pub use frame::{CameraImage, Frame, LaserScan, PointCloud, RangeData};
pub use grid::{Cell, LocalGrid, PackedGrid};
pub use mapper::{Mapper, Mode};
pub use pose::Pose2;

/// The README's code blocks, compiled and run as doctests.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
