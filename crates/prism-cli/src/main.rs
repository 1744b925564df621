//! `prism-topomap`: online topological mapping from laser logs and simulated robots.

use prism_cli::{export, metrics, picture, run_log};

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
    /// More log output (-v info, -vv debug).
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
    /// CARMEN log (`.clf`, `.log` or gzipped).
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
}

impl LogArgs {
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
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Summarise a map file.
    Info {
        /// Map file.
        map: PathBuf,
    },
    /// Print the configuration in use (defaults, or --config merged over them) as TOML.
    DumpConfig,
    /// Run the main job on built-in defaults: map the Intel lab log from ../shared/data with
    /// large odometry noise and write demo/.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "demo")]
        out: PathBuf,
    },
}

fn main() {
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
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
    Config::from_toml(&text).with_context(|| format!("parsing config {}", path.display()))
}

fn run(cli: Cli) -> Result<()> {
    let config = load_config(cli.config.as_deref())?;
    match cli.command {
        Command::DumpConfig => {
            print!("{}", config.to_toml());
            Ok(())
        }
        Command::EvalLog { log, json } => eval_log(config, &log, json),
        Command::Map {
            log,
            out,
            map,
            quiet,
        } => map_log(config, &log, &out, map.as_deref(), quiet),
        Command::Localize {
            map,
            log,
            out,
            quiet,
        } => localize(config, &map, &log, out.as_deref(), quiet),
        Command::Info { map } => info(&map),
        Command::Demo { out } => demo(config, &out),
    }
}

/// The map file name inside an output folder.
const MAP_FILE: &str = "map.prism";

fn map_log(
    config: Config,
    args: &LogArgs,
    out: &Path,
    continue_from: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let loaded = run_log::load(&args.log, args.source())?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut mapper = match continue_from {
        Some(path) => {
            let contents = prism_topomap::map_file::load(path)?;
            Mapper::from_contents(config, contents, Mode::Mapping).map_err(anyhow::Error::msg)?
        }
        None => Mapper::new(config),
    };
    let map_path = out.join(MAP_FILE);
    let autosave_period = mapper.config().topomap.autosave_period;
    let mut last_save = f64::NEG_INFINITY;
    let record = run_log::run(&mut mapper, &loaded.frames, !quiet, |mapper, frame| {
        if autosave_period > 0.0
            && frame.stamp - last_save >= autosave_period
            && !mapper.map().is_empty()
        {
            last_save = frame.stamp;
            prism_topomap::map_file::save(&map_path, &mapper.map_contents())?;
        }
        Ok(())
    })?;
    prism_topomap::map_file::save(&map_path, &mapper.map_contents())?;
    export::write_graph_json(mapper.map(), &out.join("graph.json"))?;
    export::write_frames_csv(&record.frames, &out.join("frames.csv"))?;
    picture::draw_map(mapper.map(), &loaded.frames, &out.join("map.png"))?;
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
    if let Some(reference) = &loaded.reference {
        let figures = metrics::log_metrics(mapper.map(), &record.frames, reference);
        println!("{}", serde_json::to_string(&figures)?);
    }
    Ok(())
}

fn localize(
    config: Config,
    map_path: &Path,
    args: &LogArgs,
    out: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let contents = prism_topomap::map_file::load(map_path)?;
    let mut mapper =
        Mapper::from_contents(config, contents, Mode::Localization).map_err(anyhow::Error::msg)?;
    let loaded = run_log::load(&args.log, args.source())?;
    let record = run_log::run(&mut mapper, &loaded.frames, !quiet, |_, _| Ok(()))?;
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

fn demo(config: Config, out: &Path) -> Result<()> {
    let log = PathBuf::from("../shared/data/carmen/intel-corrected.log.gz");
    if !log.exists() {
        bail!(
            "the demo maps {} and it is not there; run `prism-topomap map <your CARMEN log>` instead",
            log.display()
        );
    }
    println!(
        "demo: mapping {} with large odometry noise (seed 0)",
        log.display()
    );
    let args = LogArgs {
        log,
        kind: Kind::Auto,
        noise: Noise::Large,
        seed: 0,
    };
    map_log(config, &args, out, None, false)
}

fn eval_log(config: Config, args: &LogArgs, json: bool) -> Result<()> {
    let source = args.source();
    let loaded = run_log::load(&args.log, source)?;
    let Some(reference) = loaded.reference.clone() else {
        bail!(
            "{} has no reference poses (a raw log): eval-log needs a corrected log",
            args.log.display()
        );
    };
    let mut mapper = Mapper::new(config);
    let started = std::time::Instant::now();
    let record = run_log::run(&mut mapper, &loaded.frames, !json, |_, _| Ok(()))?;
    let wall = started.elapsed().as_secs_f64();
    let figures = metrics::log_metrics(mapper.map(), &record.frames, &reference);
    for origin in mapper.edge_origins() {
        let (Some(u), Some(v)) = (
            mapper.map().location(origin.u),
            mapper.map().location(origin.v),
        ) else {
            continue;
        };
        let truth =
            reference[u.created_at_frame as usize].between(&reference[v.created_at_frame as usize]);
        let Some(stored) = mapper.map().edge(origin.u, origin.v) else {
            continue;
        };
        let error = truth.distance_to(&stored);
        let angle = prism_topomap::pose::wrap_angle(truth.theta - stored.theta)
            .abs()
            .to_degrees();
        if error > 1.0 || angle > 10.0 {
            tracing::info!(
                "false edge {}-{} ({:?}, frame {}): {error:.2} m, {angle:.1}°",
                origin.u,
                origin.v,
                origin.kind,
                origin.frame
            );
        }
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
        "localized_fraction": figures.localized_fraction,
        "revisit_reuse": figures.revisit_reuse,
        "revisits": figures.revisits,
        "loop_closures": stats.loop_closures,
        "edge_moves": stats.edge_moves,
        "pose_corrections": stats.pose_corrections,
        "localizations": stats.localizations,
        "successful_localizations": stats.successful_localizations,
        "update_ms_median": median(&record.update_seconds) * 1e3,
        "localization_ms_median": median(&record.localization_seconds) * 1e3,
        "frames_per_second": figures.frames as f64 / wall.max(1e-9),
        "peak_rss_mb": peak_rss_mb(),
    });
    if json {
        println!("{output}");
    } else {
        println!("{}", serde_json::to_string_pretty(&output)?);
    }
    Ok(())
}
