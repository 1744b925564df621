//! The weights shipped in the repository, and the builder that lets the mapper run them
//! (`place_recognition.model = "mssplace_g"` or `"mssplace_laser"`).
//!
//! Both files were written by `prism-topomap train-place`; the command, seed and training
//! buildings of each are in its header ([`crate::weights::provenance`]) and in
//! `docs/results.md`.

use crate::recognizer::LearnedRecognizer;
use prism_topomap::Config;
use prism_topomap::config::PlaceRecognitionModel;
use prism_topomap::place::PlaceRecognizer;

/// MSSPlace-G for the paper's robot: front and back cameras and the merged depth-camera cloud.
pub const MSSPLACE_G: &[u8] = include_bytes!("../weights/mssplace-g.safetensors");
/// The range branch alone, trained on 2D laser scans.
pub const MSSPLACE_LASER: &[u8] = include_bytes!("../weights/mssplace-laser.safetensors");

/// Lets [`prism_topomap::place::recognizer`] build the learned recognizers; call once at
/// start-up.
pub fn register() {
    prism_topomap::place::register_learned(build);
}

/// The learned recognizer `config` asks for: its `weights` file, or the shipped one.
pub fn build(config: &Config) -> Result<Box<dyn PlaceRecognizer>, String> {
    let place = &config.place_recognition;
    let (name, shipped) = match place.model {
        PlaceRecognitionModel::MssplaceG => ("mssplace-g", MSSPLACE_G),
        PlaceRecognitionModel::MssplaceLaser => ("mssplace-laser", MSSPLACE_LASER),
        other => return Err(format!("{other:?} is not a learned model")),
    };
    let read;
    let bytes: &[u8] = if place.weights.is_empty() {
        shipped
    } else {
        read = std::fs::read(&place.weights)
            .map_err(|e| format!("place_recognition.weights {:?}: {e}", place.weights))?;
        &read
    };
    let (recognizer, _) = LearnedRecognizer::from_weights(bytes, config.grid.clone())
        .map_err(|e| format!("place_recognition.weights {:?}: {e}", place.weights))?;
    Ok(Box::new(recognizer.with_name(name)))
}
