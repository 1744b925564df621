//! A trained network as the mapper's [`PlaceRecognizer`]: one frame's BEV raster and camera
//! images through the network on the plain CPU device.

use crate::bev::rasterize;
use crate::dataset::image_values;
use crate::model::{BatchInput, ModelConfig, MssPlace};
use crate::weights::{Provenance, WeightsError, from_bytes};
use burn::tensor::Device;
use prism_topomap::config::GridConfig;
use prism_topomap::place::PlaceRecognizer;
use prism_topomap::{CameraImage, RangeData};

/// MSSPlace-G (or one of its ablations) describing frames for place recognition.
#[derive(Debug)]
pub struct LearnedRecognizer {
    model: MssPlace,
    config: ModelConfig,
    band: GridConfig,
    device: Device,
    name: &'static str,
}

impl LearnedRecognizer {
    /// A recognizer running `model`; `band` is the mapper's grid configuration, whose floor and
    /// ceiling heights and range the BEV raster follows.
    pub fn new(model: MssPlace, config: ModelConfig, band: GridConfig) -> Self {
        let name = config.variant.name();
        Self {
            model,
            config,
            band,
            device: Device::flex(),
            name,
        }
    }

    /// The same recognizer under another name (for logs and map files).
    pub fn with_name(self, name: &'static str) -> Self {
        Self { name, ..self }
    }

    /// A recognizer from SafeTensors bytes written by [`crate::weights::save`].
    pub fn from_weights(
        bytes: &[u8],
        band: GridConfig,
    ) -> Result<(Self, Provenance), WeightsError> {
        let (model, provenance) = from_bytes(bytes)?;
        Ok((Self::new(model, provenance.model.clone(), band), provenance))
    }

    /// The network's shape.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The fused descriptor of one frame's network input; zeros if the network gave a
    /// non-finite value.
    pub fn describe_input(&self, input: &BatchInput) -> Vec<f32> {
        let dimension = self.config.dimension();
        let fused = self.model.forward(&self.config, input, &self.device).fused;
        let values: Vec<f32> = fused.into_data().try_to_vec::<f32>().unwrap_or_default();
        if values.len() == dimension && values.iter().all(|v| v.is_finite()) {
            values
        } else {
            vec![0.0; dimension]
        }
    }

    /// The network input of one frame.
    pub fn input(&self, range: &RangeData, images: &[CameraImage]) -> BatchInput {
        let variant = self.config.variant;
        BatchInput {
            frames: 1,
            images: if variant.uses_images() {
                image_values(images, &self.config)
            } else {
                Vec::new()
            },
            bev: if variant.uses_range() {
                rasterize(range, self.config.bev, &self.band)
            } else {
                Vec::new()
            },
        }
    }
}

impl PlaceRecognizer for LearnedRecognizer {
    fn dimension(&self) -> usize {
        self.config.dimension()
    }

    fn describe(&self, range: &RangeData, images: &[CameraImage]) -> Vec<f32> {
        self.describe_input(&self.input(range, images))
    }

    fn name(&self) -> &'static str {
        self.name
    }
}
