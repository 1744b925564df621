//! Place recognition (Sec. IV-B): a descriptor per frame, a flat L2 index over the locations'
//! descriptors, and `top_k` retrieval whose candidates are then verified by scan matching.
//!
//! [`ScanContext`] and [`ShapeDistribution`] are training-free and work on 2D scans and 3D
//! clouds alike. The paper's MSSPlace-G is a trained network and lives in `prism-place-net`
//! (burn), which registers its builder here ([`register_learned`]); [`recognizer`] picks the
//! configured one. A new descriptor is one new file here implementing [`PlaceRecognizer`].

mod index;
mod scan_context;
mod shape_distribution;
mod votes;

pub use index::{FlatIndex, Neighbour};
pub use scan_context::ScanContext;
pub use shape_distribution::ShapeDistribution;
pub use votes::{VoteIndex, hamming};

use crate::config::{Config, PlaceRecognitionModel};
use crate::frame::{CameraImage, RangeData};
use std::sync::OnceLock;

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

/// Builds the recognizers this crate cannot: the learned ones, whose networks live in
/// `prism-place-net`, which depends on this crate. A program registers it once at start-up
/// ([`register_learned`]).
pub type LearnedFactory = fn(&Config) -> Result<Box<dyn PlaceRecognizer>, String>;

static LEARNED: OnceLock<LearnedFactory> = OnceLock::new();

/// Registers the builder of the learned recognizers (the first registration wins).
pub fn register_learned(factory: LearnedFactory) {
    let _ = LEARNED.set(factory);
}

/// The configured recognizer, or why it cannot be built (a learned model with no builder
/// registered, or a weight file that cannot be read).
pub fn try_recognizer(config: &Config) -> Result<Box<dyn PlaceRecognizer>, String> {
    let place = &config.place_recognition;
    match place.model {
        PlaceRecognitionModel::ScanContext => Ok(Box::new(ScanContext::new(place))),
        PlaceRecognitionModel::ShapeDistribution => Ok(Box::new(ShapeDistribution::new(place))),
        PlaceRecognitionModel::MssplaceG | PlaceRecognitionModel::MssplaceLaser => {
            let factory = LEARNED.get().ok_or_else(|| {
                "learned place recognition needs prism-place-net: call \
                 prism_place_net::register() at start-up"
                    .to_string()
            })?;
            factory(config)
        }
    }
}

/// The configured recognizer. Programs check the configuration with [`try_recognizer`] when
/// they load it; should a learned one fail here all the same, Scan Context stands in and the
/// failure is logged as an error (the map file records which recognizer made it).
pub fn recognizer(config: &Config) -> Box<dyn PlaceRecognizer> {
    try_recognizer(config).unwrap_or_else(|error| {
        tracing::error!("place recognition: {error}; using Scan Context instead");
        Box::new(ScanContext::new(&config.place_recognition))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_learned_model_without_its_builder_is_an_error_and_scan_context_stands_in() {
        // This crate's tests never register prism-place-net.
        let config = Config::from_toml("[place_recognition]\nmodel = \"mssplace-g\"\n").unwrap();
        assert_eq!(
            config.place_recognition.model,
            PlaceRecognitionModel::MssplaceG
        );
        let error = try_recognizer(&config).err().unwrap();
        assert!(error.contains("prism-place-net"), "{error}");
        let scan_context = ScanContext::new(&config.place_recognition);
        assert_eq!(recognizer(&config).name(), scan_context.name());
    }
}
