//! Worlds from HouseExpo JSON (`verts`: one closed polygon in metres bounding the free space;
//! `room_category`: axis-aligned room boxes). Everything outside the polygon is wall.

use super::{Rect, Room, World, WorldError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Wall margin around the polygon's bounding box, metres.
const BORDER: f64 = 0.5;

#[derive(Deserialize)]
struct HouseExpo {
    verts: Vec<[f64; 2]>,
    #[serde(default)]
    room_category: BTreeMap<String, Vec<[f64; 4]>>,
    #[serde(default)]
    id: Option<serde_json::Value>,
}

/// The HouseExpo plans that ship with the crate (`worlds/`, MIT licence, see its README),
/// named `house_expo:ID` in world specs.
pub const BUILT_IN: [(&str, &str); 2] = [
    ("0000", include_str!("../../worlds/house_expo_0000.json")),
    ("1451", include_str!("../../worlds/house_expo_1451.json")),
];

/// Loads a HouseExpo file at `resolution` m per cell.
pub fn load_json(path: &Path, resolution: f64) -> Result<World, WorldError> {
    let display = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
        path: display.clone(),
        source,
    })?;
    let name = path
        .file_stem()
        .map_or_else(|| "house".to_string(), |s| s.to_string_lossy().into_owned());
    from_json(&text, &display, name, resolution)
}

/// Loads the built-in plan `id` ([`BUILT_IN`]) at `resolution` m per cell.
pub fn load_built_in(id: &str, resolution: f64) -> Result<World, WorldError> {
    let name = format!("house_expo:{id}");
    let Some((_, text)) = BUILT_IN.iter().find(|(known, _)| *known == id) else {
        let known: Vec<_> = BUILT_IN.iter().map(|(id, _)| *id).collect();
        return Err(WorldError::Invalid {
            path: name,
            reason: format!("no built-in HouseExpo plan {id:?} (built in: {known:?})"),
        });
    };
    from_json(text, &name, format!("house_expo_{id}"), resolution)
}

/// The world `name` from the text of a HouseExpo file; `display` names the source in errors.
fn from_json(
    text: &str,
    display: &str,
    name: String,
    resolution: f64,
) -> Result<World, WorldError> {
    let invalid = |reason: String| WorldError::Invalid {
        path: display.to_string(),
        reason,
    };
    let house: HouseExpo = serde_json::from_str(text).map_err(|e| invalid(e.to_string()))?;
    if house.verts.len() < 3 || house.verts.iter().flatten().any(|v| !v.is_finite()) {
        return Err(invalid("`verts` needs at least 3 finite vertices".into()));
    }
    if resolution.is_nan() || resolution <= 0.0 {
        return Err(invalid(format!("resolution {resolution} must be positive")));
    }
    let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in &house.verts {
        for k in 0..2 {
            min[k] = min[k].min(v[k]);
            max[k] = max[k].max(v[k]);
        }
    }
    // World frame: the bounding box's corner, less the border, is the origin.
    let offset = [min[0] - BORDER, min[1] - BORDER];
    let polygon: Vec<[f64; 2]> = house
        .verts
        .iter()
        .map(|v| [v[0] - offset[0], v[1] - offset[1]])
        .collect();
    let width = ((max[0] - min[0] + 2.0 * BORDER) / resolution).ceil() as usize;
    let height = ((max[1] - min[1] + 2.0 * BORDER) / resolution).ceil() as usize;
    if width * height > 50_000_000 {
        return Err(invalid(format!("plan too large: {width} × {height} cells")));
    }
    let mut walls = vec![true; width * height];
    for row in 0..height {
        let y = (row as f64 + 0.5) * resolution;
        for col in 0..width {
            let x = (col as f64 + 0.5) * resolution;
            walls[row * width + col] = !inside(&polygon, [x, y]);
        }
    }
    let mut rooms = Vec::new();
    for (category, boxes) in &house.room_category {
        for b in boxes {
            rooms.push(Room {
                name: category.clone(),
                area: Rect::new(
                    [b[0] - offset[0], b[1] - offset[1]],
                    [b[2] - offset[0], b[3] - offset[1]],
                ),
            });
        }
    }
    let _ = house.id;
    World::from_walls(name, resolution, width, height, &walls, rooms, 1)
}

/// Even-odd point-in-polygon test.
fn inside(polygon: &[[f64; 2]], point: [f64; 2]) -> bool {
    let mut inside = false;
    let mut previous = polygon[polygon.len() - 1];
    for &current in polygon {
        if (current[1] > point[1]) != (previous[1] > point[1]) {
            let x = previous[0]
                + (point[1] - previous[1]) / (current[1] - previous[1])
                    * (current[0] - previous[0]);
            if point[0] < x {
                inside = !inside;
            }
        }
        previous = current;
    }
    inside
}
