//! prism-place-net: the paper's learned place recognition, MSSPlace-G (Sec. IV-B), in Rust
//! with `burn` on its pure-Rust CPU backend.
//!
//! - [`bev`]: the range branch's input, a bird's-eye-view raster of a cloud or a 2D scan;
//! - [`gem`], [`encoder`], [`model`]: GeM pooling, the residual encoder, the network and its
//!   Table III ablations ([`Variant`]);
//! - [`dataset`], [`triplet`], [`train`], [`recall`]: frames rendered from simulated
//!   buildings, the batch-hard triplet loss, the training loop and Table III's recall;
//! - [`weights`], [`recognizer`]: SafeTensors weight files and a trained network as the
//!   mapper's [`prism_topomap::place::PlaceRecognizer`];
//! - [`shipped`]: the weights in the repository, and [`register`], which lets the mapper
//!   build learned recognizers from its configuration.
#![deny(missing_docs)]

pub mod bev;
pub mod dataset;
pub mod encoder;
pub mod gem;
pub mod model;
pub mod recall;
pub mod recognizer;
pub mod shipped;
pub mod train;
pub mod triplet;
pub mod weights;

pub use model::{ModelConfig, MssPlace, Variant};
pub use recognizer::LearnedRecognizer;
pub use shipped::register;
