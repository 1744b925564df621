//! End-to-end training of an MSSPlace-G network (Sec. IV-B): batch-hard triplet loss on each
//! branch's descriptor and on the fused one,
//!
//! `L = L_fused + α L_img + β L_cloud`, α = β = 0.5,
//!
//! where `L_img` counts only the positives whose camera views overlap
//! ([`PlaceDataset::image_pairs`]), and so does `L_fused` of an image-only model.
//! Adam, the learning rate divided by 10 at half and at five sixths of the epochs (the paper's
//! epochs 30 and 50 of 60). A batch is `places_per_batch` random anchors, each with one random
//! positive, so that every anchor has a positive and the other anchors supply negatives.

use crate::dataset::PlaceDataset;
use crate::model::{ModelConfig, MssPlace};
use crate::recall::{Recall, recall};
use crate::triplet::{Mining, triplet_loss};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::{IndexedRandom, SliceRandom};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Weight of each branch's own loss beside the fused descriptor's (α = β).
const BRANCH_WEIGHT: f32 = 0.5;

/// Training parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Passes over the training anchors.
    pub epochs: usize,
    /// Anchors a batch (each brings one positive: twice as many frames).
    pub places_per_batch: usize,
    /// Adam's initial learning rate.
    pub learning_rate: f64,
    /// Seed of the weights' initialisation and of the batches.
    pub seed: u64,
    /// Which triplets the loss averages.
    #[serde(default)]
    pub mining: Mining,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 16,
            places_per_batch: 16,
            learning_rate: 1e-3,
            seed: 0,
            mining: Mining::All,
        }
    }
}

/// What one epoch did.
#[derive(Clone, Debug, Serialize)]
pub struct EpochReport {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training loss of its batches.
    pub loss: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Recall on the validation worlds after it.
    pub validation: Recall,
    /// Wall time of the epoch, seconds.
    pub seconds: f64,
}

/// Progress of training, for a progress bar.
#[derive(Clone, Copy, Debug)]
pub struct Step {
    /// Batches done in this epoch.
    pub batch: usize,
    /// Batches an epoch.
    pub batches: usize,
    /// Epoch number, from 1.
    pub epoch: usize,
    /// This batch's loss.
    pub loss: f64,
}

/// The learning rate of epoch `epoch` (from 0) of `epochs`.
fn learning_rate(config: &TrainConfig, epoch: usize) -> f64 {
    let mut rate = config.learning_rate;
    if 2 * epoch >= config.epochs {
        rate *= 0.1;
    }
    if 6 * epoch >= 5 * config.epochs {
        rate *= 0.1;
    }
    rate
}

/// The loss of one batch of frames `indices`.
fn batch_loss(
    model: &MssPlace,
    config: &ModelConfig,
    data: &PlaceDataset,
    indices: &[usize],
    mining: Mining,
    device: &Device,
) -> Tensor<1> {
    let pairs = data.pairs(indices);
    // The image branch learns only from positives its cameras can match.
    let image_pairs = data.image_pairs(indices, &pairs);
    let descriptors = model.forward(config, &data.batch(indices), device);
    let fused_pairs = if descriptors.range.is_some() {
        &pairs
    } else {
        &image_pairs
    };
    let mut loss = triplet_loss(descriptors.fused, fused_pairs, mining, device);
    // With one branch the fused descriptor is that branch's: no second term.
    if let (Some(image), Some(range)) = (descriptors.image, descriptors.range) {
        let image_term = triplet_loss(image, &image_pairs, mining, device);
        let range_term = triplet_loss(range, &pairs, mining, device);
        loss = loss + (image_term + range_term).mul_scalar(BRANCH_WEIGHT);
    }
    loss
}

/// The fused descriptors of every frame of `data` by `model` (in batches, without gradients).
pub fn describe_all(
    model: &MssPlace,
    config: &ModelConfig,
    data: &PlaceDataset,
    device: &Device,
) -> Vec<Vec<f32>> {
    let indices: Vec<usize> = (0..data.len()).collect();
    let mut descriptors = Vec::with_capacity(data.len());
    for chunk in indices.chunks(64) {
        let fused = model.forward(config, &data.batch(chunk), device).fused;
        let values: Vec<f32> = fused.into_data().try_to_vec::<f32>().unwrap_or_default();
        let dimension = config.dimension().max(1);
        descriptors.extend(values.chunks(dimension).map(<[f32]>::to_vec));
    }
    descriptors
}

/// Trains a fresh `model_config` network on `train`, reporting recall on `validation` after
/// every epoch; returns the network of the epoch with the best validation AR@1, ready for
/// inference on the plain CPU device.
pub fn train(
    model_config: &ModelConfig,
    train: &PlaceDataset,
    validation: &PlaceDataset,
    config: &TrainConfig,
    mut on_step: impl FnMut(Step),
    mut on_epoch: impl FnMut(&EpochReport),
) -> MssPlace {
    let device = Device::flex().autodiff();
    device.seed(config.seed);
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut model = MssPlace::new(model_config, &device);
    let mut optimizer = AdamConfig::new().init();
    let positives = train.positives();
    let mut anchors: Vec<usize> = (0..train.len())
        .filter(|&i| !positives[i].is_empty())
        .collect();
    let per_batch = config.places_per_batch.max(2);
    let batches = anchors.len() / per_batch;
    // The network of the epoch with the best validation AR@1 (the validation buildings are
    // never tested on).
    let mut best: Option<(f64, MssPlace)> = None;
    for epoch in 0..config.epochs {
        let started = Instant::now();
        let rate = learning_rate(config, epoch);
        anchors.shuffle(&mut rng);
        let mut total = 0.0;
        for (batch, chunk) in anchors.chunks_exact(per_batch).enumerate() {
            let mut indices = chunk.to_vec();
            for &anchor in chunk {
                if let Some(&positive) = positives[anchor].choose(&mut rng) {
                    indices.push(positive);
                }
            }
            let loss = batch_loss(
                &model,
                model_config,
                train,
                &indices,
                config.mining,
                &device,
            );
            let value = f64::from(loss.clone().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optimizer.step(rate, model, grads);
            total += value;
            on_step(Step {
                batch: batch + 1,
                batches,
                epoch: epoch + 1,
                loss: value,
            });
        }
        let inference = model.valid();
        let descriptors = describe_all(&inference, model_config, validation, &Device::flex());
        let report = EpochReport {
            epoch: epoch + 1,
            loss: total / batches.max(1) as f64,
            learning_rate: rate,
            validation: recall(validation, &descriptors),
            seconds: started.elapsed().as_secs_f64(),
        };
        on_epoch(&report);
        if best
            .as_ref()
            .is_none_or(|(ar1, _)| report.validation.ar1 > *ar1)
        {
            best = Some((report.validation.ar1, inference));
        }
    }
    best.map_or_else(|| model.valid(), |(_, network)| network)
}
