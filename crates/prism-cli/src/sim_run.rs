//! Simulated runs for the CLI: loading a world from its spec, writing a run folder (`sim`)
//! and the self-contained demo.

use crate::run_log::frame_bar;
use anyhow::{Context, Result, bail};
use prism_io::KittiWriter;
use prism_sim::world::{Material, World, floorplan};
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::RangeData;
use std::path::Path;

/// A world from its spec (see [`prism_sim::world::spec::load`]); loaded plans get the
/// configuration's clutter.
pub fn load_world(spec: &str, size: Option<[f64; 2]>, config: &SimConfig) -> Result<World> {
    Ok(prism_sim::world::spec::load(
        spec,
        size,
        config.max_clutter_per_room,
        config.seed,
    )?)
}

/// Parses `WIDTHxHEIGHT` in metres.
pub fn parse_size(text: &str) -> Result<[f64; 2], String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{text:?}: expected WIDTHxHEIGHT, e.g. 40x18"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .map_err(|_| format!("{v:?} is not a number"))
    };
    Ok([parse(w)?, parse(h)?])
}

/// Reads a waypoint file: one `x y` (or `x,y`) per line in metres; `#` starts a comment.
pub fn read_waypoints(path: &Path) -> Result<Vec<[f64; 2]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut points = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let values: Vec<f64> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|v| !v.is_empty())
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}:{}: not numbers", path.display(), k + 1))?;
        if values.len() != 2 || !values.iter().all(|v| v.is_finite()) {
            bail!(
                "{}:{}: expected two finite numbers `x y`",
                path.display(),
                k + 1
            );
        }
        points.push([values[0], values[1]]);
    }
    Ok(points)
}

/// Writes the world's plan as `world.png` (white free, black walls, brown clutter, grey
/// outside; 1 pixel per cell, top row = largest y) and `world.json` (name, resolution, size).
pub fn write_world(world: &World, out: &Path) -> Result<()> {
    let (width, height) = world.dimensions();
    let mut image = image::RgbImage::new(width as u32, height as u32);
    for row in 0..height {
        for col in 0..width {
            let colour = match world.material(col, row) {
                Material::Wall => [0, 0, 0],
                Material::Clutter(_) => [170, 140, 110],
                Material::Free if world.is_free(col, row) => [255, 255, 255],
                Material::Free => [200, 200, 200],
            };
            image.put_pixel(col as u32, (height - 1 - row) as u32, image::Rgb(colour));
        }
    }
    let path = out.join("world.png");
    image
        .save(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    let meta = serde_json::json!({
        "name": world.name(),
        "resolution": world.resolution(),
        "size_m": world.extent(),
        "free_area_m2": world.free_area(),
        "rooms": world.rooms().len(),
        "clutter_boxes": world.clutter().len(),
    });
    let path = out.join("world.json");
    std::fs::write(&path, serde_json::to_string_pretty(&meta)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// Simulates `tour` in `world` and writes the run folder, clouds thinned to one point per
/// `voxel`-metre voxel (0 keeps every point); returns the number of frames.
pub fn write_run(
    world: &World,
    tour: &Tour,
    config: &SimConfig,
    out: &Path,
    voxel: f64,
    progress: bool,
) -> Result<usize> {
    let mut writer = KittiWriter::create(out)?;
    let bar = frame_bar(tour.poses.len(), progress);
    for mut frame in Simulation::new(world, tour, config.clone()) {
        if let RangeData::Cloud(cloud) = &frame.range {
            frame.range = RangeData::Cloud(cloud.voxel_downsample(voxel));
        }
        writer.write(&frame)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let frames = writer.finish()?;
    write_world(world, out)?;
    let path = out.join("sim.toml");
    std::fs::write(&path, config.to_toml())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(frames)
}

/// The plan of a run folder (`world.png` + `world.json` written by [`write_run`]), for
/// pictures over the true plan; `None` when the folder has none or it cannot be read.
pub fn read_world(folder: &Path) -> Option<World> {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("world.json")).ok()?).ok()?;
    let resolution = meta.get("resolution")?.as_f64()?;
    let size = meta.get("size_m")?.as_array()?;
    let size = [size.first()?.as_f64()?, size.get(1)?.as_f64()?];
    floorplan::load_png(&folder.join("world.png"), size, resolution)
        .map_err(|error| tracing::warn!("{error}; no picture over the plan"))
        .ok()
}
