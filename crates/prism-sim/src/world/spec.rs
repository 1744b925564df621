//! Worlds named by a spec string: `procedural[:SEED]`, a built-in HouseExpo plan
//! (`house_expo:ID`), a PNG plan (`PLAN.png`, or `PLAN.png@WxH` with its metric size), a ROS
//! `map_server` map (`.yaml`) or a HouseExpo `.json`.

use super::procedural::{ProceduralConfig, generate};
use super::{World, WorldError, floorplan, house_expo};
use std::path::Path;

/// Cell size of worlds loaded from plans, metres.
pub const PLAN_RESOLUTION: f64 = 0.05;

/// The world of `spec`: `procedural[:SEED]`, a built-in HouseExpo plan (`house_expo:ID`,
/// [`house_expo::BUILT_IN`]), a PNG plan (metric `size` in metres, or known for
/// the plans of `data/floorplans`), or a HouseExpo `.json`. Loaded plans get seeded clutter,
/// up to `max_clutter_per_room` boxes per room (0: none).
pub fn load(
    spec: &str,
    size: Option<[f64; 2]>,
    max_clutter_per_room: usize,
    clutter_seed: u64,
) -> Result<World, WorldError> {
    let invalid = |reason: String| WorldError::Invalid {
        path: spec.to_string(),
        reason,
    };
    if let Some(rest) = spec.strip_prefix("procedural") {
        let seed = match rest.strip_prefix(':') {
            Some(seed) => seed
                .parse()
                .map_err(|_| invalid(format!("{seed:?} is not a seed (procedural:SEED)")))?,
            None if rest.is_empty() => 0,
            None => return Err(invalid(unknown())),
        };
        return Ok(generate(&ProceduralConfig::new(seed)));
    }
    let mut world = match spec.strip_prefix("house_expo:") {
        Some(id) => house_expo::load_built_in(id, PLAN_RESOLUTION)?,
        None => {
            let (path, spec_size) = split_size(spec).map_err(invalid)?;
            load_plan(Path::new(path), size.or(spec_size))?
        }
    };
    if max_clutter_per_room > 0 {
        world.add_clutter(max_clutter_per_room, clutter_seed);
    }
    Ok(world)
}

/// `PLAN.png@WxH` → (`PLAN.png`, its size in metres); other specs are returned as they are.
fn split_size(spec: &str) -> Result<(&str, Option<[f64; 2]>), String> {
    let Some((path, size)) = spec.rsplit_once('@') else {
        return Ok((spec, None));
    };
    let (w, h) = size
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{size:?}: expected PLAN.png@WIDTHxHEIGHT in metres"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((path, Some([w, h]))),
        _ => Err(format!("{size:?}: expected positive metres, e.g. 40x18")),
    }
}

/// A PNG plan (metric `size` in metres, or known), a ROS map (`.yaml`) or a HouseExpo `.json`.
fn load_plan(path: &Path, size: Option<[f64; 2]>) -> Result<World, WorldError> {
    let invalid = |reason: String| WorldError::Invalid {
        path: path.display().to_string(),
        reason,
    };
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match extension.to_ascii_lowercase().as_str() {
        "png" => {
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let Some(size) = size.or_else(|| floorplan::known_size(stem)) else {
                return Err(invalid(
                    "give the plan's metric size (--size WIDTHxHEIGHT, metres)".into(),
                ));
            };
            floorplan::load_png(path, size, PLAN_RESOLUTION)
        }
        "json" => house_expo::load_json(path, PLAN_RESOLUTION),
        "yaml" | "yml" => super::ros_map::load(path),
        _ => Err(invalid(unknown())),
    }
}

fn unknown() -> String {
    "unknown world: expected procedural[:SEED], house_expo:ID, a .png plan (PLAN.png@WxH), a ROS map_server .yaml or a HouseExpo .json"
        .into()
}
