//! Training, saving and loading on a small real dataset: frames rendered in one simulated
//! building with a 2D laser, a narrow range-only network (CI-sized; the shipped one is wider).

use prism_place_net::dataset::PlaceDataset;
use prism_place_net::encoder::EncoderConfig;
use prism_place_net::recall::recall;
use prism_place_net::train::{EpochReport, TrainConfig, describe_all, train};
use prism_place_net::weights::{self, Provenance};
use prism_place_net::{LearnedRecognizer, ModelConfig, Variant};
use prism_sim::SimConfig;
use prism_sim::sensors::{RangeSensor, SensorConfig};
use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_topomap::config::GridConfig;
use prism_topomap::place::PlaceRecognizer;

fn small_model() -> ModelConfig {
    let mut config = ModelConfig::new(Variant::RangeOnly);
    config.bev.size = 32;
    config.bev.cell = 1.0;
    config.range_encoder = EncoderConfig {
        input_channels: config.range_encoder.input_channels,
        stem_stride: 1,
        stem_pool: false,
        widths: vec![8, 16, 32],
        descriptor: 32,
    };
    config
}

fn laser_sensors() -> SensorConfig {
    let mut sensors = SimConfig::default().sensors;
    sensors.range_sensor = RangeSensor::Laser;
    sensors.laser.fov_deg = 180.0;
    sensors
}

fn laser_frames(seed: u64, model: &ModelConfig) -> PlaceDataset {
    let world = generate(&ProceduralConfig::new(seed));
    let sensors = laser_sensors();
    PlaceDataset::render(
        &[world],
        &sensors,
        model,
        &GridConfig::default(),
        2.0,
        seed,
        |_, _| {},
    )
}

#[test]
fn training_lowers_the_loss_and_the_saved_weights_give_the_same_descriptors() {
    let model = small_model();
    let data = laser_frames(100, &model);
    let validation = laser_frames(200, &model);
    assert!(data.len() > 100, "only {} frames", data.len());
    let config = TrainConfig {
        epochs: 3,
        places_per_batch: 16,
        learning_rate: 3e-3,
        seed: 1,
        mining: prism_place_net::triplet::Mining::All,
    };
    let mut reports: Vec<EpochReport> = Vec::new();
    let trained = train(
        &model,
        &data,
        &validation,
        &config,
        |_| {},
        |r| reports.push(r.clone()),
    );
    assert_eq!(reports.len(), 3);
    assert!(
        reports[2].loss < reports[0].loss,
        "the loss did not fall: {:?}",
        reports.iter().map(|r| r.loss).collect::<Vec<_>>()
    );
    for report in &reports {
        assert!(report.loss.is_finite());
        assert!((0.0..=1.0).contains(&report.validation.ar1));
    }

    // Saved and loaded, the network describes frames exactly as before (weights, GeM
    // exponents and batch-norm running statistics all travel).
    let provenance = Provenance {
        model: model.clone(),
        train: config,
        command: "test".into(),
        train_worlds: data.worlds.clone(),
        validation_worlds: validation.worlds.clone(),
        sensors: laser_sensors(),
    };
    let bytes = weights::to_bytes(&trained, &provenance).unwrap();
    let read = weights::provenance(&bytes).unwrap();
    assert_eq!(
        serde_json::to_string(&read).unwrap(),
        serde_json::to_string(&provenance).unwrap()
    );
    let (recognizer, _) = LearnedRecognizer::from_weights(&bytes, GridConfig::default()).unwrap();
    let device = burn::tensor::Device::flex();
    let before = describe_all(&trained, &model, &validation, &device);
    let world = generate(&ProceduralConfig::new(200));
    let sensors = laser_sensors();
    let poses = prism_sim::spots::grid_poses(&world, 2.0);
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(201);
    let range = sensors.measure(&world, poses[0], &mut rng);
    let fresh = trained_descriptor(&trained, &model, &range);
    let loaded = recognizer.describe(&range, &[]);
    assert_eq!(loaded.len(), model.dimension());
    for (a, b) in fresh.iter().zip(&loaded) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    let norm: f32 = loaded.iter().map(|v| v * v).sum::<f32>().sqrt();
    assert!((norm - 1.0).abs() < 1e-4, "descriptor norm {norm}");
    // The network returned is the epoch with the best validation recall.
    let recall = recall(&validation, &before);
    let best = reports.iter().map(|r| r.validation.ar1).fold(0.0, f64::max);
    assert!((recall.ar1 - best).abs() < 1e-9, "{} vs {best}", recall.ar1);
}

fn trained_descriptor(
    model: &prism_place_net::MssPlace,
    config: &ModelConfig,
    range: &prism_topomap::RangeData,
) -> Vec<f32> {
    let recognizer = LearnedRecognizer::new(model.clone(), config.clone(), GridConfig::default());
    recognizer.describe(range, &[])
}

#[test]
fn a_damaged_weight_file_is_an_error_not_a_panic() {
    assert!(weights::from_bytes(&[]).is_err());
    assert!(weights::from_bytes(&[255; 16]).is_err());
    let mut truncated = 1000u64.to_le_bytes().to_vec();
    truncated.extend_from_slice(b"{\"__metadata__\":");
    assert!(weights::from_bytes(&truncated).is_err());
}
