//! prism-sim: the substitute for the paper's Habitat setup (Sec. V).
//!
//! A building floor plan (a PNG plan, a HouseExpo polygon, or a seeded procedural building)
//! becomes a 3D [`World`]: walls extruded to 2.5 m between a floor and a ceiling, furniture-sized
//! clutter boxes, and a per-wall appearance. A [`Tour`] drives a robot through every room with
//! Habitat's discrete steps (0.1 m forward or 5° turns at 15 Hz), and [`Simulation`] yields the
//! [`prism_topomap::Frame`]s the robot would have received: a merged depth-camera cloud, a 3D
//! LiDAR cloud or a 2D laser scan, front and back RGB images, and odometry with the paper's
//! noise model. The true pose of every frame and the free space of the workspace are kept
//! aside as [`GroundTruth`] for evaluation; the mapper never reads them.
#![deny(missing_docs)]

pub mod config;
pub mod distance;
pub mod sensors;
pub mod simulation;
pub mod spots;
pub mod tour;
pub mod trace;
pub mod world;

pub use config::SimConfig;
pub use simulation::{GroundTruth, Simulation};
pub use tour::Tour;
pub use world::{World, WorldError};
