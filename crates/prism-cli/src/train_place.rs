//! `prism-topomap train-place`: trains MSSPlace-G (or one of its Table III ablations) from
//! scratch on simulated buildings and writes a SafeTensors weight file.
//!
//! Buildings are split by seed: training on procedural seeds from [`TRAIN_SEED`], validation on
//! seeds from [`VALIDATION_SEED`]. Neither range meets the worlds `bench place` and `eval` test
//! on (procedural 0–2, the demo's 7, the built-in HouseExpo plans), so those stay held out.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use prism_place_net::dataset::PlaceDataset;
use prism_place_net::train::{EpochReport, TrainConfig, train};
use prism_place_net::weights::{Provenance, save};
use prism_place_net::{ModelConfig, MssPlace, Variant};
use prism_sim::SimConfig;
use prism_sim::sensors::{RangeSensor, SensorConfig};
use prism_sim::world::World;
use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_topomap::Config;
use prism_topomap::config::GridConfig;
use std::io::Write;
use std::path::PathBuf;

/// First procedural seed of the training buildings.
pub const TRAIN_SEED: u64 = 100;
/// First procedural seed of the validation buildings.
pub const VALIDATION_SEED: u64 = 200;

/// The command's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct TrainPlaceArgs {
    /// Network: `mssplace-g` (cameras fused by GeM + range branch, the paper's), `mssplace`
    /// (cameras summed), `image-only` or `range-only`.
    #[arg(long, default_value = "mssplace-g")]
    pub model: Variant,
    /// Range sensor of the training frames: `depth_cameras` (the paper's robot), `lidar`, or
    /// `laser` (a 2D scan: the model for laser robots and the CARMEN logs).
    #[arg(long, default_value = "depth_cameras")]
    pub sensor: RangeSensor,
    /// Field of view of the `laser`, degrees (180 for the common SICK-type lasers of the real
    /// logs, 360 for a rotating one).
    #[arg(long, default_value_t = 180.0)]
    pub laser_fov: f64,
    /// Training buildings (procedural seeds 100, 101, …).
    #[arg(long, default_value_t = 24)]
    pub train_worlds: u64,
    /// Validation buildings (procedural seeds 200, 201, …), for the recall after each epoch.
    #[arg(long, default_value_t = 2)]
    pub validation_worlds: u64,
    /// Passes over the training frames.
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    pub epochs: usize,
    /// Anchors a batch (each with one positive).
    #[arg(long, default_value_t = TrainConfig::default().places_per_batch)]
    pub batch: usize,
    /// Adam's initial learning rate (divided by 10 at 1/2 and at 5/6 of the epochs).
    #[arg(long, default_value_t = TrainConfig::default().learning_rate)]
    pub learning_rate: f64,
    /// Which triplets the loss averages: `all` (every triplet that violates the margin) or
    /// `hardest` (per anchor its farthest positive and nearest negative, the paper's).
    #[arg(long, default_value = "all")]
    pub mining: String,
    /// Spacing of the frames' spots in each building, metres (four yaws a spot).
    #[arg(long, default_value_t = 1.5)]
    pub spacing: f64,
    /// Seed of the initial weights, the batches and the range noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The weight file to write.
    #[arg(long, default_value = "place.safetensors")]
    pub out: PathBuf,
    /// Also append every epoch's figures to this file, one JSON object a line.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `count` procedural buildings from seed `first`.
fn buildings(first: u64, count: u64) -> Vec<World> {
    (first..first + count)
        .map(|seed| generate(&ProceduralConfig::new(seed)))
        .collect()
}

fn bar(len: usize, quiet: bool, template: &str) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The simulated sensors of the training frames.
fn sensors(args: &TrainPlaceArgs) -> SensorConfig {
    let mut sensors = SimConfig::default().sensors;
    sensors.range_sensor = args.sensor;
    sensors.laser.fov_deg = args.laser_fov;
    sensors.rgb.enabled = args.model.uses_images();
    sensors
}

/// The training and validation frames, rendered with a progress bar.
fn datasets(
    args: &TrainPlaceArgs,
    model: &ModelConfig,
    sensors: &SensorConfig,
    grid: &GridConfig,
) -> (PlaceDataset, PlaceDataset) {
    let started = std::time::Instant::now();
    let render = |worlds: &[World], seed: u64, what: &str| {
        let template = format!(
            "{{spinner}} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {what} buildings"
        );
        let bar = bar(worlds.len(), args.quiet, &template);
        let data = PlaceDataset::render(
            worlds,
            sensors,
            model,
            grid,
            args.spacing,
            seed,
            |done, _| bar.set_position(done as u64),
        );
        bar.finish_and_clear();
        data
    };
    let train_data = render(
        &buildings(TRAIN_SEED, args.train_worlds),
        args.seed,
        "training",
    );
    let validation_worlds = buildings(VALIDATION_SEED, args.validation_worlds);
    let validation_data = render(&validation_worlds, args.seed.wrapping_add(1), "validation");
    eprintln!(
        "train-place: {} training frames in {} buildings, {} validation frames in {}, rendered in {:.0} s",
        train_data.len(),
        train_data.worlds.len(),
        validation_data.len(),
        validation_data.worlds.len(),
        started.elapsed().as_secs_f64()
    );
    (train_data, validation_data)
}

/// One epoch's line on the terminal.
fn epoch_line(report: &EpochReport) -> String {
    format!(
        "epoch {:>2}: loss {:.4}, lr {:.0e}, validation AR@1 {:.3} AR@5 {:.3}, {:.0} s",
        report.epoch,
        report.loss,
        report.learning_rate,
        report.validation.ar1,
        report.validation.ar5,
        report.seconds
    )
}

/// Trains with a progress bar over the batches, a line per epoch, and the epochs appended to
/// `log` as JSON lines.
fn train_with_progress(
    args: &TrainPlaceArgs,
    model: &ModelConfig,
    data: &(PlaceDataset, PlaceDataset),
    train_config: &TrainConfig,
    mut log: Option<std::fs::File>,
) -> MssPlace {
    let template = "{spinner} [{elapsed_precise}] epoch {msg} {bar:30} {pos}/{len} batches";
    let steps = bar(0, args.quiet, template);
    let mut log_error = None;
    let trained = train(
        model,
        &data.0,
        &data.1,
        train_config,
        |step| {
            steps.set_length(step.batches as u64);
            steps.set_position(step.batch as u64);
            let epochs = train_config.epochs;
            steps.set_message(format!("{}/{epochs} loss {:.3}", step.epoch, step.loss));
        },
        |report: &EpochReport| {
            steps.suspend(|| eprintln!("{}", epoch_line(report)));
            if let Some(file) = log.as_mut()
                && let Err(error) = serde_json::to_writer(&mut *file, report)
                    .map_err(std::io::Error::from)
                    .and_then(|()| writeln!(file))
            {
                log_error.get_or_insert(error);
            }
        },
    );
    steps.finish_and_clear();
    if let Some(error) = log_error {
        eprintln!("warning: the epoch log could not be written: {error}");
    }
    trained
}

/// Runs the command.
pub fn run(args: &TrainPlaceArgs, config: &Config, command: String) -> Result<()> {
    if args.train_worlds == 0 || args.validation_worlds == 0 {
        bail!("--train-worlds and --validation-worlds must be at least 1");
    }
    if !(args.spacing.is_finite() && args.spacing > 0.0) {
        bail!("--spacing must be a positive number of metres");
    }
    if !(args.laser_fov.is_finite() && args.laser_fov > 0.0 && args.laser_fov <= 360.0) {
        bail!("--laser-fov must be within (0, 360] degrees");
    }
    let log = match &args.log {
        Some(path) => Some(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        ),
        None => None,
    };
    let model = ModelConfig::new(args.model);
    let sensors = sensors(args);
    let data = datasets(args, &model, &sensors, &config.grid);
    let train_config = TrainConfig {
        epochs: args.epochs,
        places_per_batch: args.batch,
        learning_rate: args.learning_rate,
        seed: args.seed,
        mining: serde_json::from_value(serde_json::Value::String(args.mining.clone()))
            .map_err(|_| anyhow::anyhow!("--mining must be `hardest` or `all`"))?,
    };
    let trained = train_with_progress(args, &model, &data, &train_config, log);
    let (train_data, validation_data) = data;
    let provenance = Provenance {
        model,
        train: train_config,
        command,
        train_worlds: train_data.worlds,
        validation_worlds: validation_data.worlds,
        sensors,
    };
    save(&args.out, &trained, &provenance)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("train-place: wrote {}", args.out.display());
    Ok(())
}
