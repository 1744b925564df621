//! `prism-topomap`: online topological mapping from laser logs and simulated robots.

use prism_cli::{
    benchmarks, convert, diagnosis, eval_matrix, export, foxglove, metrics, picture, plan_picture,
    run_log, sim_run, train_place,
};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper, Mode};
use run_log::{OdometrySource, median, peak_rss_mb};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "prism-topomap",
    version,
    about = "Online topological mapping (PRISM-TopoMap): a graph of locations with local grids, place recognition and scan-matched edges, no global coordinates."
)]
struct Cli {
    /// Configuration file (TOML, see `dump-config`); defaults are used when absent.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// More log output (-v info, -vv debug, -vvv trace); `RUST_LOG` overrides it.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Noise {
    Zero,
    Medium,
    Large,
}

impl From<Noise> for NoiseLevel {
    fn from(noise: Noise) -> Self {
        match noise {
            Noise::Zero => NoiseLevel::Zero,
            Noise::Medium => NoiseLevel::Medium,
            Noise::Large => NoiseLevel::Large,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Kind {
    /// From the file name: "corrected" in it means a corrected log.
    Auto,
    /// FLASER poses are a corrected reference: odometry is synthesized with noise.
    Corrected,
    /// FLASER poses are raw odometry.
    Raw,
}

#[derive(clap::Args, Clone)]
struct LogArgs {
    /// CARMEN log (`.clf`, `.log` or gzipped), a run folder written by `sim`, or a ROS bag:
    /// ROS 1 `.bag`, ROS 2 `.mcap`, or a ROS 2 bag folder (`metadata.yaml`). Run folders and
    /// bags carry their own odometry: --kind, --noise and --seed do not apply to them.
    log: PathBuf,
    /// What the log's FLASER poses are.
    #[arg(long, value_enum, default_value = "auto")]
    kind: Kind,
    /// Odometry noise synthesized for corrected logs (the paper's levels).
    #[arg(long, value_enum, default_value = "large")]
    noise: Noise,
    /// Seed of the odometry noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    bag: BagArgs,
}

/// How to read a ROS bag (topics and frames); detected where left out.
#[derive(clap::Args, Clone)]
struct BagArgs {
    /// The scan topic (sensor_msgs/LaserScan or PointCloud2); detected when the bag
    /// has one.
    #[arg(long, help_heading = "ROS bags")]
    scan_topic: Option<String>,
    /// The odometry topic (nav_msgs/Odometry), or `/tf` for odometry from transforms;
    /// detected when the bag has one Odometry topic, else /tf is used.
    #[arg(long, help_heading = "ROS bags")]
    odom_topic: Option<String>,
    /// The robot's base frame (default: the odometry's child frame, else base_link,
    /// base_footprint or base); the sensor's mounting comes from /tf_static.
    #[arg(long, help_heading = "ROS bags")]
    base_frame: Option<String>,
    /// A topic with reference poses (nav_msgs/Odometry or geometry_msgs/PoseStamped,
    /// e.g. from a motion-capture system or an offline SLAM), for `eval-log` and the figures.
    #[arg(long, help_heading = "ROS bags")]
    reference_topic: Option<String>,
    /// A camera topic (sensor_msgs/Image or CompressedImage, PNG or JPEG) whose latest
    /// image within 0.5 s of each scan goes with its frame, for place recognition with
    /// images; repeat it for several cameras.
    #[arg(long = "image-topic", help_heading = "ROS bags")]
    image_topics: Vec<String>,
}

impl BagArgs {
    fn options(&self) -> prism_io::BagOptions {
        prism_io::BagOptions {
            scan_topic: self.scan_topic.clone(),
            odom_topic: self.odom_topic.clone(),
            base_frame: self.base_frame.clone(),
            reference_topic: self.reference_topic.clone(),
            image_topics: self.image_topics.clone(),
        }
    }
}

impl LogArgs {
    fn load(&self, clock: &prism_topomap::clock::ClockConfig) -> Result<run_log::LoadedLog> {
        run_log::load_input(&self.log, self.source(), &self.bag.options(), clock)
    }

    fn source(&self) -> OdometrySource {
        let kind = match self.kind {
            Kind::Auto => LogKind::from_path(&self.log),
            Kind::Corrected => LogKind::Corrected,
            Kind::Raw => LogKind::Raw,
        };
        OdometrySource {
            kind,
            noise: self.noise.into(),
            seed: self.seed,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run the mapper on a log and print its quality and speed figures.
    EvalLog {
        #[command(flatten)]
        log: LogArgs,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Add a "diagnosis": why each revisit frame that did not reuse an old location did
        /// not (not retrieved, no or wrong pose, refused by which gate, current kept), and
        /// the stage and scores of each false edge.
        #[arg(long)]
        diagnose: bool,
    },
    /// Build a map from a log: writes the map file, graph.json, frames.csv and map.png.
    Map {
        #[command(flatten)]
        log: LogArgs,
        /// Output folder (created if missing).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Continue this map instead of starting from scratch.
        #[arg(long)]
        map: Option<PathBuf>,
        /// Also write the run for Foxglove (MCAP with foxglove.SceneUpdate of the graph,
        /// FrameTransform, Grid and LaserScan).
        #[arg(long)]
        mcap_out: Option<PathBuf>,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Localize a log in a saved map (the map is not changed).
    Localize {
        /// Map file written by `map`.
        #[arg(long)]
        map: PathBuf,
        #[command(flatten)]
        log: LogArgs,
        /// Write frames.csv (the location and pose of every frame) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the run for Foxglove (as for `map`).
        #[arg(long)]
        mcap_out: Option<PathBuf>,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Write a log, run folder or bag as a ROS 2 bag in MCAP (/scan or /points, /odom, /tf,
    /// /tf_static, and /ground_truth when the input has reference poses), for ROS tools and
    /// Foxglove. A corrected log's odometry is synthesized with --noise and --seed, as `map`
    /// would see it.
    Convert {
        #[command(flatten)]
        log: LogArgs,
        /// Output file (.mcap).
        out: PathBuf,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Summarise a map file, or a ROS bag: its topics, transforms and what `map` would take
    /// from it (the bag options of `map` apply).
    Info {
        /// Map file, or a bag (.bag, .mcap, ROS 2 bag folder).
        map: PathBuf,
        #[command(flatten)]
        bag: BagArgs,
    },
    /// Print the configuration in use (defaults, or --config merged over them) as TOML.
    DumpConfig,
    /// Simulate a robot touring a building and write the run folder (KITTI-style: times.txt,
    /// odometry.txt, poses.txt, velodyne/*.bin, plus world.png and sim.toml) that `map` and
    /// `localize` read.
    Sim {
        #[command(flatten)]
        world: WorldArgs,
        /// Output run folder (created if missing).
        #[arg(long, default_value = "run")]
        out: PathBuf,
        /// Drive through these waypoints (one `x y` per line, metres) instead of exploring.
        #[arg(long)]
        waypoints: Option<PathBuf>,
        /// Keep one point per voxel of this size (metres) in the written clouds; 0 keeps all
        /// (a depth-camera frame is about 0.6 MB unthinned).
        #[arg(long, default_value_t = 0.1)]
        voxel: f64,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Evaluate mapping quality on simulated worlds (the paper's Table V: N_comp, coverage,
    /// SPL, inconsistent edges) and its cost (Table VI), over worlds × noise levels × seeds in
    /// parallel. Prints Markdown tables; writes OUT/results.json, OUT/table_v.md,
    /// OUT/table_vi.md and one picture per run.
    Eval {
        /// Worlds, comma-separated (procedural[:SEED], house_expo:ID, PNG plans as
        /// PLAN.png@WIDTHxHEIGHT in metres, ROS map_server maps (.yaml), HouseExpo .json).
        /// Default: procedural:0,1,2 and the built-in house_expo:0000,1451.
        #[arg(long, value_delimiter = ',')]
        worlds: Vec<String>,
        /// Noise levels, comma-separated.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "zero,medium,large"
        )]
        noise: Vec<Noise>,
        /// Seeds, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        seeds: Vec<u64>,
        /// Pairs of trajectory points for SPL per run.
        #[arg(long, default_value_t = 1000)]
        pairs: usize,
        /// Runs at once (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Output folder.
        #[arg(long, default_value = "eval")]
        out: PathBuf,
        /// Also run the place-recognition, scan-matching and scaling benchmarks and write
        /// OUT/REPORT.md with the four tables beside the paper's published rows.
        #[arg(long)]
        report: bool,
    },
    /// Benchmarks: `sim` (simulator speed), `place` (Table III), `place-logs` (place
    /// recognition on real logs), `matching` (Table IV, with ICP baselines and pair export),
    /// `scaling` (update time and memory over 100–1000 m) and `soak` (a long laser run).
    Bench {
        /// What to measure.
        #[arg(value_enum)]
        target: BenchTarget,
        #[command(flatten)]
        world: WorldArgs,
        /// Frames to time (`sim`) or to run (`soak`).
        #[arg(long, default_value_t = 600)]
        frames: usize,
        /// Worlds for `place` and `matching`, comma-separated (default: as for `eval`).
        #[arg(long, value_delimiter = ',')]
        worlds: Vec<String>,
        /// `matching`: also write the pairs (grids as PNG and pairs.csv) into this folder.
        #[arg(long)]
        export: Option<PathBuf>,
        /// `place-logs`: the CARMEN logs (default: every log in ../shared/data/carmen, or the
        /// repository's Intel excerpt where that folder is absent).
        #[arg(long, value_delimiter = ',')]
        logs: Vec<PathBuf>,
        /// `place-logs`: describe each frame fused with the scans of this many metres of
        /// travel before it (0: the frame's own scan, as the mapper does).
        #[arg(long, default_value_t = 0.0)]
        fusion_path: f64,
        /// `place-logs`: place the fused scans by the log's odometry alone instead of by scan
        /// odometry (each scan matched against the previous one along the odometry step);
        /// only with `--fusion-path` above 0.
        #[arg(long)]
        fusion_by_odometry: bool,
        /// `place-logs`: also write each query's outcome (frame, reference pose, rank of the
        /// first matching frame with 0 the first, matching frames, nearest one's distance,
        /// facing away) to this CSV file, for `scripts/place_overlap.py`.
        #[arg(long)]
        queries_csv: Option<PathBuf>,
        /// `scaling`: where to draw the plot.
        #[arg(long, default_value = "scaling.png")]
        plot: PathBuf,
        /// `place`: also evaluate the networks of these weight files (from `train-place`),
        /// comma-separated, each with the range sensor it was trained on.
        #[arg(long, value_delimiter = ',')]
        weights: Vec<PathBuf>,
    },
    /// Train the learned place recognition (MSSPlace-G or a Table III ablation) from scratch on
    /// simulated buildings, with the validation recall after every epoch; writes a SafeTensors
    /// weight file for the mapper's `place_recognition.weights` (with `model = "mssplace_g"` or
    /// `"mssplace_laser"`).
    TrainPlace(train_place::TrainPlaceArgs),
    /// Run the main job on built-in defaults: generate a procedural building (seed 7), drive
    /// an exploration tour with large odometry noise, map it and write demo/ (map.png shows
    /// the graph over the true floor plan). Needs no file outside the repository.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "demo")]
        out: PathBuf,
        /// Seed of the procedural building.
        #[arg(long, default_value_t = DEMO_SEED)]
        seed: u64,
    },
}

/// The demo's building.
const DEMO_SEED: u64 = 7;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BenchTarget {
    /// The simulator: frames per second for the configured range sensor.
    Sim,
    /// Place recognition (Table III): AR@1 / AR@5 on a 1 m grid of poses, 4 yaws.
    Place,
    /// Place recognition on real logs, frame to frame: each frame queries the frames more
    /// than 10 m of travel back; a hit lies within 5 m (AR@1/5/25 beside chance), by the
    /// configured descriptor and by ORB feature votes.
    PlaceLogs,
    /// Scan matching (Table IV): ORB, the along-edge matcher and two ICP baselines on pairs
    /// sampled as during mapping.
    Matching,
    /// Update time and memory at 100, 300 and 1000 m on a large procedural building.
    Scaling,
    /// A long run (`--frames`, e.g. 100000) with a planar laser on the same building: map
    /// size, update time and peak RSS at every tenth of it.
    Soak,
}

#[derive(clap::Args, Clone)]
struct WorldArgs {
    /// The building: `procedural[:SEED]`, a built-in HouseExpo plan (`house_expo:0000`,
    /// `house_expo:1451`), a PNG floor plan (dark = wall; `PLAN.png@WxH` or --size), a ROS
    /// map_server map (`map.yaml` with its PGM or PNG) or a HouseExpo .json.
    #[arg(default_value = "procedural:0")]
    world: String,
    /// Metric size of a PNG plan, WIDTHxHEIGHT in metres (known for the plans in
    /// data/floorplans).
    #[arg(long, value_parser = sim_run::parse_size)]
    size: Option<[f64; 2]>,
    /// Simulation parameters (TOML; see the defaults with `sim --dump-config`).
    #[arg(long)]
    sim_config: Option<PathBuf>,
    /// Print the simulation parameters in use as TOML and exit.
    #[arg(long)]
    dump_config: bool,
    /// Range sensor: depth_cameras (four 90° depth cameras, the paper's), lidar or laser.
    #[arg(long)]
    sensor: Option<prism_sim::sensors::RangeSensor>,
    /// Odometry noise (the paper's levels).
    #[arg(long, value_enum)]
    noise: Option<Noise>,
    /// Seed of the odometry and range noise (and of the clutter of loaded plans).
    #[arg(long)]
    seed: Option<u64>,
}

impl WorldArgs {
    fn sim_config(&self) -> Result<prism_sim::SimConfig> {
        let mut config = match &self.sim_config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                prism_sim::SimConfig::from_toml(&text)
                    .with_context(|| format!("parsing {}", path.display()))?
            }
            None => prism_sim::SimConfig::default(),
        };
        if let Some(sensor) = self.sensor {
            config.sensors.range_sensor = sensor;
        }
        if let Some(noise) = self.noise {
            config.noise = noise.into();
        }
        if let Some(seed) = self.seed {
            config.seed = seed;
        }
        Ok(config)
    }
}

/// Lets a closed stdout (`prism-topomap … | head`) end the program quietly, as it does for
/// other Unix tools, instead of a panic in `println!`.
#[cfg(unix)]
fn restore_default_sigpipe() {
    // SAFETY: setting the default disposition of SIGPIPE at start-up, before any thread
    // exists, has no memory-safety requirements.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_default_sigpipe() {}

fn main() {
    restore_default_sigpipe();
    prism_place_net::register();
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    if let Err(error) = run(cli) {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}

fn load_config(path: Option<&Path>) -> Result<Config> {
    let Some(path) = path else {
        return Ok(Config::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading config {}", path.display()))?;
    let config =
        Config::from_toml(&text).with_context(|| format!("parsing config {}", path.display()))?;
    if let Err(error) = prism_topomap::place::try_recognizer(&config) {
        bail!("config {}: {error}", path.display());
    }
    Ok(config)
}

fn run(cli: Cli) -> Result<()> {
    let config = load_config(cli.config.as_deref())?;
    match cli.command {
        Command::DumpConfig => {
            print!("{}", config.to_toml());
            Ok(())
        }
        Command::EvalLog {
            log,
            json,
            diagnose,
        } => eval_log(config, &log, json, diagnose),
        Command::Map {
            log,
            out,
            map,
            mcap_out,
            quiet,
        } => map_log(
            config,
            &log,
            &out,
            map.as_deref(),
            mcap_out.as_deref(),
            quiet,
        ),
        Command::Localize {
            map,
            log,
            out,
            mcap_out,
            quiet,
        } => localize(
            config,
            &map,
            &log,
            out.as_deref(),
            mcap_out.as_deref(),
            quiet,
        ),
        Command::Info { map, bag } if prism_io::bag::is_bag(&map) => {
            println!("{}", prism_io::bag::summarize(&map, &bag.options())?);
            Ok(())
        }
        Command::Info { map, .. } => info(&map),
        Command::Convert { log, out, quiet } => {
            let loaded = log.load(&config.clock)?;
            let written = convert::convert(&loaded, &out, !quiet)?;
            println!("wrote {written} frames to {} (ROS 2 MCAP)", out.display());
            Ok(())
        }
        Command::Sim {
            world,
            out,
            waypoints,
            voxel,
            quiet,
        } => simulate(&world, &out, waypoints.as_deref(), voxel, quiet),
        Command::Bench {
            target,
            world,
            frames,
            worlds,
            export,
            logs,
            fusion_path,
            fusion_by_odometry,
            queries_csv,
            plot,
            weights,
        } => {
            let worlds = if worlds.is_empty() {
                eval_matrix::default_worlds()
            } else {
                worlds
            };
            match target {
                BenchTarget::Sim => bench_sim(&world, frames),
                BenchTarget::Place => {
                    println!("{}", benchmarks::place_table(&config, &worlds, &weights)?.0);
                    Ok(())
                }
                BenchTarget::PlaceLogs => {
                    anyhow::ensure!(
                        fusion_path.is_finite() && fusion_path >= 0.0,
                        "--fusion-path must be a finite number of metres, 0 or more (got {fusion_path})"
                    );
                    let logs = if logs.is_empty() {
                        benchmarks::default_logs()?
                    } else {
                        logs
                    };
                    println!(
                        "{}",
                        benchmarks::place_logs_table(
                            &config,
                            &logs,
                            fusion_path,
                            fusion_by_odometry,
                            queries_csv.as_deref()
                        )?
                    );
                    Ok(())
                }
                BenchTarget::Matching => {
                    println!(
                        "{}",
                        benchmarks::matching_table(&config, &worlds, export.as_deref())?.0
                    );
                    Ok(())
                }
                BenchTarget::Soak => {
                    println!("{}", prism_cli::soak::soak_table(&config, frames)?);
                    Ok(())
                }
                BenchTarget::Scaling => {
                    println!("{}", benchmarks::scaling_table(&config, &plot)?);
                    println!("plot: {}", plot.display());
                    Ok(())
                }
            }
        }
        Command::Demo { out, seed } => demo(config, &out, seed),
        Command::TrainPlace(args) => {
            let args_after_program = std::env::args().skip(1);
            let command = std::iter::once("prism-topomap".to_string())
                .chain(args_after_program)
                .collect::<Vec<_>>()
                .join(" ");
            train_place::run(&args, &config, command)
        }
        Command::Eval {
            worlds,
            noise,
            seeds,
            pairs,
            jobs,
            out,
            report,
        } => evaluate(config, worlds, &noise, &seeds, pairs, jobs, &out, report),
    }
}

/// The map file name inside an output folder.
const MAP_FILE: &str = "map.prism";

/// Saves the map every `topomap.autosave_period` seconds of log time while `map` runs.
struct Autosave<'a> {
    path: &'a Path,
    period: f64,
    last: f64,
}

impl<'a> Autosave<'a> {
    fn new(path: &'a Path, period: f64) -> Self {
        Autosave {
            path,
            period,
            last: f64::NEG_INFINITY,
        }
    }

    /// Saves when the period has passed. A failed autosave (a full disk) keeps the previous
    /// file and the run goes on; the final save reports its error.
    fn after(&mut self, mapper: &Mapper, stamp: f64) {
        if self.period <= 0.0 || stamp - self.last < self.period || mapper.map().is_empty() {
            return;
        }
        self.last = stamp;
        if let Err(error) = prism_topomap::map_file::save(self.path, &mapper.map_contents()) {
            tracing::warn!("autosave failed, the previous map is kept: {error}");
        }
    }
}

fn map_log(
    config: Config,
    args: &LogArgs,
    out: &Path,
    continue_from: Option<&Path>,
    mcap_out: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let loaded = args.load(&config.clock)?;
    let mut foxglove = mcap_out.map(foxglove::FoxgloveWriter::create).transpose()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut mapper = match continue_from {
        Some(path) => {
            let contents = prism_topomap::map_file::load(path)?;
            Mapper::from_contents(config, contents, Mode::Mapping).map_err(anyhow::Error::msg)?
        }
        None => Mapper::new(config),
    };
    let map_path = out.join(MAP_FILE);
    let mut autosave = Autosave::new(&map_path, mapper.config().topomap.autosave_period);
    let record = run_log::run(
        &mut mapper,
        loaded.frames(),
        loaded.len(),
        !quiet,
        |mapper, frame| {
            if let Some(writer) = foxglove.as_mut() {
                writer.frame(mapper, frame)?;
            }
            autosave.after(mapper, frame.stamp);
            Ok(())
        },
    )?;
    prism_topomap::map_file::save(&map_path, &mapper.map_contents())?;
    if let (Some(writer), Some(path)) = (foxglove, mcap_out) {
        writer.finish(&mapper)?;
        println!("wrote {} (open it in Foxglove)", path.display());
    }
    export::write_graph_json(mapper.map(), &out.join("graph.json"))?;
    export::write_frames_csv(&record.frames, &out.join("frames.csv"))?;
    match sim_run::read_world(&args.log) {
        Some(world) => plan_picture::draw_over_plan(mapper.map(), &world, &out.join("map.png"))?,
        None => picture::draw_map(mapper.map(), loaded.in_memory(), &out.join("map.png"))?,
    }
    let size = std::fs::metadata(&map_path).map(|m| m.len()).unwrap_or(0);
    println!(
        "{} locations, {} edges, {} component(s), {} loop closures; map {} ({:.1} kB, {:.1} kB per location)",
        mapper.map().len(),
        mapper.map().edge_count(),
        mapper.map().components(),
        mapper.stats().loop_closures,
        map_path.display(),
        size as f64 / 1e3,
        size as f64 / 1e3 / mapper.map().len().max(1) as f64
    );
    println!("wrote {}/graph.json, frames.csv, map.png", out.display());
    if let Some(reference) = record.reference() {
        let figures = metrics::log_metrics(mapper.map(), &record.frames, &reference);
        println!("{}", serde_json::to_string(&figures)?);
    }
    Ok(())
}

fn localize(
    config: Config,
    map_path: &Path,
    args: &LogArgs,
    out: Option<&Path>,
    mcap_out: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let contents = prism_topomap::map_file::load(map_path)?;
    let loaded = args.load(&config.clock)?;
    let mut mapper =
        Mapper::from_contents(config, contents, Mode::Localization).map_err(anyhow::Error::msg)?;
    let mut foxglove = mcap_out.map(foxglove::FoxgloveWriter::create).transpose()?;
    let record = run_log::run(
        &mut mapper,
        loaded.frames(),
        loaded.len(),
        !quiet,
        |mapper, frame| match foxglove.as_mut() {
            Some(writer) => writer.frame(mapper, frame),
            None => Ok(()),
        },
    )?;
    if let (Some(writer), Some(path)) = (foxglove, mcap_out) {
        writer.finish(&mapper)?;
        println!("wrote {} (open it in Foxglove)", path.display());
    }
    let localized = record
        .frames
        .iter()
        .filter(|f| f.location.is_some())
        .count();
    let first = record.frames.iter().position(|f| f.location.is_some());
    println!(
        "localized {localized}/{} frames (first at frame {}); median update {:.2} ms, median localization {:.2} ms",
        record.frames.len(),
        first.map_or("none".to_string(), |f| f.to_string()),
        median(&record.update_seconds) * 1e3,
        median(&record.localization_seconds) * 1e3
    );
    let accuracy = record.reference().and_then(|reference| {
        metrics::localization_accuracy(mapper.map(), &record.frames, &reference)
    });
    if let Some(accuracy) = accuracy {
        println!(
            "within 1 m of the reference: {:.3} of the frames (median error {:.2} m over the {} placed)",
            accuracy.within_1m, accuracy.median_error_m, accuracy.placed
        );
    }
    if let Some(out) = out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        export::write_frames_csv(&record.frames, &out.join("frames.csv"))?;
        println!("wrote {}/frames.csv", out.display());
    }
    Ok(())
}

fn info(path: &Path) -> Result<()> {
    let contents = prism_topomap::map_file::load(path)?;
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let (recognizer, dimension, geometry) = (
        contents.recognizer.clone(),
        contents.descriptor_dimension,
        contents.grid_geometry,
    );
    let map = contents
        .into_map()
        .map_err(|reason| anyhow::anyhow!("{}: {reason}", path.display()))?;
    println!(
        "map file    {} (format version {})",
        path.display(),
        prism_topomap::map_file::FORMAT_VERSION
    );
    println!(
        "size        {:.1} kB ({:.1} kB per location)",
        size as f64 / 1e3,
        size as f64 / 1e3 / map.len().max(1) as f64
    );
    println!("locations   {}", map.len());
    println!("edges       {}", map.edge_count());
    println!("components  {}", map.components());
    println!("descriptor  {recognizer}, {dimension} values");
    println!(
        "grids       {} × {} cells at {} m",
        geometry.size, geometry.size, geometry.resolution
    );
    Ok(())
}

fn simulate(
    args: &WorldArgs,
    out: &Path,
    waypoints: Option<&Path>,
    voxel: f64,
    quiet: bool,
) -> Result<()> {
    let config = args.sim_config()?;
    if args.dump_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    let world = sim_run::load_world(&args.world, args.size, &config)?;
    let tour = match waypoints {
        Some(path) => prism_sim::Tour::through(&world, &sim_run::read_waypoints(path)?)?,
        None => prism_sim::Tour::explore(&world)?,
    };
    println!(
        "{}: {:.0} m² free, {} rooms, {} clutter boxes; tour {:.0} m, {} frames ({:?}, {:?} odometry noise, seed {})",
        world.name(),
        world.free_area(),
        world.rooms().len(),
        world.clutter().len(),
        tour.length(),
        tour.poses.len(),
        config.sensors.range_sensor,
        config.noise,
        config.seed
    );
    let started = std::time::Instant::now();
    let frames = sim_run::write_run(&world, &tour, &config, out, voxel, !quiet)?;
    println!(
        "wrote {frames} frames to {} in {:.1} s; map it with `prism-topomap map {}`",
        out.display(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    config: Config,
    worlds: Vec<String>,
    noise: &[Noise],
    seeds: &[u64],
    pairs: usize,
    jobs: Option<usize>,
    out: &Path,
    with_report: bool,
) -> Result<()> {
    let worlds = if worlds.is_empty() {
        eval_matrix::default_worlds()
    } else {
        worlds
    };
    let noises: Vec<NoiseLevel> = noise.iter().map(|&n| n.into()).collect();
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = std::time::Instant::now();
    let results = eval_matrix::run_matrix(&config, &worlds, &noises, seeds, pairs, jobs, out)?;
    let table_v = eval_matrix::quality_table(&results);
    let table_vi = eval_matrix::performance_table(&results, peak_rss_mb());
    println!("## Mapping quality (Table V)\n\n{table_v}\n## Performance (Table VI)\n\n{table_vi}");
    for (name, text) in [("table_v.md", &table_v), ("table_vi.md", &table_vi)] {
        let path = out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    println!(
        "{} runs in {:.0} s; wrote {}/results.json, table_v.md, table_vi.md and one picture per run",
        results.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if !with_report {
        return Ok(());
    }
    let (place, _) = benchmarks::place_table(&config, &worlds, &[])?;
    let (matching, _) = benchmarks::matching_table(&config, &worlds, Some(&out.join("pairs")))?;
    let scaling = benchmarks::scaling_table(&config, &out.join("scaling.png"))?;
    let provenance = format!(
        "Made by `prism-topomap eval --report` (release build) on {} cores, {} runs (worlds: {}; noise: {}; seeds: {:?}), in {:.0} s.",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        results.len(),
        worlds.join(", "),
        noises
            .iter()
            .map(|&n| eval_matrix::noise_name(n))
            .collect::<Vec<_>>()
            .join(", "),
        seeds,
        started.elapsed().as_secs_f64()
    );
    let text = prism_cli::report::report(&prism_cli::report::OurTables {
        mapping: &table_v,
        matching: &matching,
        place: &place,
        performance: &table_vi,
        scaling: &scaling,
        provenance: &provenance,
    });
    let path = out.join("REPORT.md");
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

fn bench_sim(args: &WorldArgs, frames: usize) -> Result<()> {
    let config = args.sim_config()?;
    let world = sim_run::load_world(&args.world, args.size, &config)?;
    let tour = prism_sim::Tour::explore(&world)?;
    let mut seconds = Vec::with_capacity(frames);
    let mut simulation = prism_sim::Simulation::new(&world, &tour, config.clone()).take(frames);
    let mut points = 0usize;
    loop {
        let started = std::time::Instant::now();
        let Some(frame) = simulation.next() else {
            break;
        };
        seconds.push(started.elapsed().as_secs_f64());
        if let prism_topomap::RangeData::Cloud(cloud) = &frame.range {
            points += cloud.points.len();
        }
    }
    let median_ms = median(&seconds) * 1e3;
    println!(
        "bench sim: {} ({:?}, RGB {}), {} frames, median {:.2} ms per frame = {:.0} frames/s on one core, {:.0} points per frame",
        world.name(),
        config.sensors.range_sensor,
        if config.sensors.rgb.enabled {
            "on"
        } else {
            "off"
        },
        seconds.len(),
        median_ms,
        1e3 / median_ms.max(1e-9),
        points as f64 / seconds.len().max(1) as f64
    );
    Ok(())
}

fn demo(config: Config, out: &Path, seed: u64) -> Result<()> {
    let started = std::time::Instant::now();
    let sim_config = prism_sim::SimConfig::default();
    let world = prism_sim::world::procedural::generate(
        &prism_sim::world::procedural::ProceduralConfig::new(seed),
    );
    let tour = prism_sim::Tour::explore(&world)?;
    println!(
        "demo: procedural building {} ({:.0} m² free, {} rooms), exploration tour of {:.0} m ({} frames at 15 Hz), four depth cameras, large odometry noise",
        world.name(),
        world.free_area(),
        world.rooms().len(),
        tour.length(),
        tour.poses.len()
    );
    let mut mapper = Mapper::new(config);
    let frames = prism_sim::Simulation::new(&world, &tour, sim_config);
    let record = run_log::run(&mut mapper, frames, tour.poses.len(), true, |_, _| Ok(()))?;
    let wall = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let map_path = out.join(MAP_FILE);
    prism_topomap::map_file::save(&map_path, &mapper.map_contents())?;
    export::write_graph_json(mapper.map(), &out.join("graph.json"))?;
    export::write_frames_csv(&record.frames, &out.join("frames.csv"))?;
    plan_picture::draw_over_plan(mapper.map(), &world, &out.join("map.png"))?;
    println!(
        "{} locations, {} edges, {} component(s), {} loop closures",
        mapper.map().len(),
        mapper.map().edge_count(),
        mapper.map().components(),
        mapper.stats().loop_closures
    );
    println!(
        "{:.0} frames/s (simulation and mapping, {:.1} s in all); median map update {:.2} ms, median localization {:.1} ms",
        record.frames.len() as f64 / wall.max(1e-9),
        wall,
        median(&record.update_seconds) * 1e3,
        median(&record.localization_seconds) * 1e3
    );
    if let Some(reference) = record.reference() {
        let figures = metrics::log_metrics(mapper.map(), &record.frames, &reference);
        println!(
            "false edges {}, localized fraction {:.3}, revisit reuse {:.3}",
            figures.false_edges, figures.localized_fraction, figures.revisit_reuse
        );
    }
    println!(
        "wrote {}/map.png (the graph over the true floor plan), map.prism, graph.json, frames.csv",
        out.display()
    );
    Ok(())
}

/// Each step of the update ([`prism_topomap::mapper::StageSeconds`]) over the run, in ms:
/// its median, its p99 and its mean over the slowest 1 % of the updates.
fn stage_ms(record: &run_log::RunRecord) -> serde_json::Value {
    let figures =
        prism_cli::stage_report::stage_figures(&record.update_seconds, &record.stage_seconds);
    let steps: serde_json::Map<String, serde_json::Value> = figures
        .into_iter()
        .map(|(name, f)| (name.to_string(), serde_json::json!(f)))
        .collect();
    serde_json::Value::Object(steps)
}

fn eval_log(config: Config, args: &LogArgs, json: bool, diagnose: bool) -> Result<()> {
    let loaded = args.load(&config.clock)?;
    if !loaded.has_reference() {
        bail!(
            "{} has no reference poses: eval-log needs a corrected log, a run folder with poses.txt, or a bag with --reference-topic",
            args.log.display()
        );
    }
    let mut mapper = Mapper::new(config);
    let started = std::time::Instant::now();
    let mut traces = Vec::new();
    let record = run_log::run(
        &mut mapper,
        loaded.frames(),
        loaded.len(),
        !json,
        |mapper, frame| {
            traces.push(diagnosis::FrameTrace::of(mapper, frame.odom_from_base));
            Ok(())
        },
    )?;
    let Some(reference) = record.reference() else {
        bail!(
            "{} has no reference poses (a raw log): eval-log needs a corrected log or a run folder",
            args.log.display()
        );
    };
    let wall = started.elapsed().as_secs_f64();
    let figures = metrics::log_metrics(mapper.map(), &record.frames, &reference);
    let diagnosis = diagnosis::diagnose(
        mapper.map(),
        mapper.edge_origins(),
        &record.frames,
        &traces,
        &reference,
        mapper.config().topomap.max_edge_length,
    );
    for edge in &diagnosis.false_edges {
        tracing::info!(
            "false edge {}-{} ({}, frame {}): {:.2} m, {:.1}° (its own σ {:.2} m, {:.1}°)",
            edge.u,
            edge.v,
            edge.kind,
            edge.frame,
            edge.error_m,
            edge.error_deg,
            edge.sigma_m,
            edge.sigma_deg
        );
    }
    let stats = mapper.stats();
    let output = serde_json::json!({
        "log": args.log.display().to_string(),
        "noise": format!("{:?}", args.noise).to_lowercase(),
        "seed": args.seed,
        "frames": figures.frames,
        "locations": figures.locations,
        "edges": figures.edges,
        "components": figures.components,
        "false_edges": figures.false_edges,
        "worst_edge_error_m": figures.worst_edge_error_m,
        "worst_edge_heading_deg": figures.worst_edge_heading_deg,
        "edges_over_6_deg": figures.edges_over_6_deg,
        "localized_fraction": figures.localized_fraction,
        "revisit_reuse": figures.revisit_reuse,
        "revisits": figures.revisits,
        "edge_nees_median": figures.edge_nees_median,
        "edges_within_chi_square_99": figures.edges_within_chi_square_99,
        "loop_closures": stats.loop_closures,
        "edges_refined": stats.edges_refined,
        "cycle_heading_updates": stats.cycle_heading_updates,
        "edge_moves": stats.edge_moves,
        "pose_corrections": stats.pose_corrections,
        "localizations": stats.localizations,
        "successful_localizations": stats.successful_localizations,
        "update_ms_median": median(&record.update_seconds) * 1e3,
        "localization_ms_median": median(&record.localization_seconds) * 1e3,
        "localization_latency_ms_median": median(&record.localization_latency_seconds) * 1e3,
        "frame_ms_median": median(&record.frame_seconds) * 1e3,
        "frame_ms_p99": prism_eval::run::percentile(
            &record.frame_seconds.iter().map(|s| s * 1e3).collect::<Vec<_>>(),
            0.99,
        ),
        "update_ms_p99": prism_eval::run::percentile(
            &record.update_seconds.iter().map(|s| s * 1e3).collect::<Vec<_>>(),
            0.99,
        ),
        "frames_per_second": figures.frames as f64 / wall.max(1e-9),
        "peak_rss_mb": peak_rss_mb(),
        "feature_cache_mb": mapper.cache_bytes() as f64 / 1e6,
        "stage_ms": stage_ms(&record),
    });
    let mut output = output;
    if diagnose {
        output["diagnosis"] = serde_json::to_value(&diagnosis)?;
    }
    if json {
        println!("{output}");
    } else {
        println!("{}", serde_json::to_string_pretty(&output)?);
    }
    Ok(())
}
