//! Weight files: SafeTensors, with the model's shape and the training that made it in the
//! header's `__metadata__` (key `prism`, JSON), so that a file is enough to rebuild its network
//! and to reproduce it.

use crate::model::{ModelConfig, MssPlace};
use crate::train::TrainConfig;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use prism_sim::sensors::SensorConfig;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// The metadata key of [`Provenance`].
const METADATA_KEY: &str = "prism";

/// What a weight file says of itself.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provenance {
    /// The network's shape and inputs.
    pub model: ModelConfig,
    /// The training parameters.
    pub train: TrainConfig,
    /// The command line that trained it.
    pub command: String,
    /// Names of the worlds trained on.
    pub train_worlds: Vec<String>,
    /// Names of the validation worlds.
    pub validation_worlds: Vec<String>,
    /// The simulated sensors of the training frames (which range sensor, its field of view).
    pub sensors: SensorConfig,
}

/// Why a weight file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The bytes are not a SafeTensors file with our metadata.
    #[error("not a prism-place-net weight file: {0}")]
    Format(String),
    /// The tensors do not fit the network the metadata describes.
    #[error("the weights do not fit the network: {0}")]
    Mismatch(String),
}

/// The SafeTensors bytes of `model` with `provenance` in the header.
pub fn to_bytes(model: &MssPlace, provenance: &Provenance) -> Result<Vec<u8>, WeightsError> {
    let json =
        serde_json::to_string(provenance).map_err(|e| WeightsError::Format(e.to_string()))?;
    let mut store = SafetensorsStore::from_bytes(None).metadata(METADATA_KEY, json);
    model
        .save_into(&mut store)
        .map_err(|e| WeightsError::Format(e.to_string()))?;
    store
        .get_bytes()
        .map_err(|e| WeightsError::Format(e.to_string()))
}

/// Writes `model` to `path` atomically (a temporary file beside it, synced, then renamed), so
/// that an interrupted save never leaves a truncated weight file.
pub fn save(path: &Path, model: &MssPlace, provenance: &Provenance) -> Result<(), WeightsError> {
    let bytes = to_bytes(model, provenance)?;
    let io = |source| WeightsError::Io {
        path: path.display().to_string(),
        source,
    };
    let temporary = path.with_extension("safetensors.tmp");
    let mut file = std::fs::File::create(&temporary).map_err(io)?;
    file.write_all(&bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&temporary, path).map_err(io)
}

/// The [`Provenance`] in the header of SafeTensors `bytes`.
pub fn provenance(bytes: &[u8]) -> Result<Provenance, WeightsError> {
    let format = |what: &str| WeightsError::Format(what.to_string());
    let length: [u8; 8] = bytes
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| format("shorter than a SafeTensors header"))?;
    let length =
        usize::try_from(u64::from_le_bytes(length)).map_err(|_| format("header length"))?;
    let header = bytes
        .get(8..8usize.saturating_add(length))
        .ok_or_else(|| format("truncated header"))?;
    let header: serde_json::Value =
        serde_json::from_slice(header).map_err(|e| WeightsError::Format(e.to_string()))?;
    let text = header
        .get("__metadata__")
        .and_then(|m| m.get(METADATA_KEY))
        .and_then(|v| v.as_str())
        .ok_or_else(|| format("no `prism` metadata"))?;
    serde_json::from_str(text).map_err(|e| WeightsError::Format(e.to_string()))
}

/// The network stored in SafeTensors `bytes`, on the plain CPU device, ready for inference.
pub fn from_bytes(bytes: &[u8]) -> Result<(MssPlace, Provenance), WeightsError> {
    let provenance = provenance(bytes)?;
    let mut model = MssPlace::new(&provenance.model, &Device::flex());
    let mut store = SafetensorsStore::from_bytes(Some(bytes.to_vec()));
    let result = model
        .load_from(&mut store)
        .map_err(|e| WeightsError::Mismatch(e.to_string()))?;
    if !result.errors.is_empty() || !result.missing.is_empty() {
        return Err(WeightsError::Mismatch(format!(
            "{} errors, {} missing tensors",
            result.errors.len(),
            result.missing.len()
        )));
    }
    Ok((model, provenance))
}

/// The network stored in the file at `path`.
pub fn load(path: &Path) -> Result<(MssPlace, Provenance), WeightsError> {
    let bytes = std::fs::read(path).map_err(|source| WeightsError::Io {
        path: path.display().to_string(),
        source,
    })?;
    from_bytes(&bytes)
}
