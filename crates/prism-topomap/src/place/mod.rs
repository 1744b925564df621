//! Place recognition (Sec. IV-B): a descriptor per frame, a flat L2 index over the locations'
//! descriptors, and `top_k` retrieval whose candidates are then verified by scan matching.
//!
//! The paper's MSSPlace-G needs trained networks; [`ScanContext`] and [`ShapeDistribution`]
//! are training-free and work on 2D scans and 3D clouds alike ([`recognizer`] picks the
//! configured one). A new descriptor is one new file here
//! implementing [`PlaceRecognizer`].

mod index;
mod scan_context;
mod shape_distribution;
mod votes;

pub use index::{FlatIndex, Neighbour};
pub use scan_context::ScanContext;
pub use shape_distribution::ShapeDistribution;
pub use votes::{VoteIndex, hamming};

use crate::config::{PlaceRecognitionConfig, PlaceRecognitionModel};
use crate::frame::{CameraImage, RangeData};

/// Turns a frame's range data (and camera images, when there are any) into a fixed-length
/// descriptor; places that look alike get descriptors close in L2.
pub trait PlaceRecognizer: Send + Sync {
    /// Length of the descriptors.
    fn dimension(&self) -> usize;
    /// The descriptor of one frame.
    fn describe(&self, range: &RangeData, images: &[CameraImage]) -> Vec<f32>;
    /// A short name for logs and map files.
    fn name(&self) -> &'static str;
}

/// The configured recognizer.
pub fn recognizer(config: &PlaceRecognitionConfig) -> Box<dyn PlaceRecognizer> {
    match config.model {
        PlaceRecognitionModel::ScanContext => Box::new(ScanContext::new(config)),
        PlaceRecognitionModel::ShapeDistribution => Box::new(ShapeDistribution::new(config)),
    }
}
