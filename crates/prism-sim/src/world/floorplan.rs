//! Worlds from PNG floor plans (the format of `data/floorplans`): dark pixels (< 128) are
//! walls, the plan's metric size is given per axis (x and y scales may differ).
//!
//! The plan is resampled to square cells of `resolution` metres by max pooling: a cell is wall
//! when any dark pixel overlaps it, so that thin walls stay closed after resampling.

use super::{Room, World, WorldError};
use std::path::Path;

/// Pixels darker than this are walls.
const WALL_LEVEL: u8 = 128;

/// Metric sizes `[x, y]` of the plans in `data/floorplans`, by file stem.
pub fn known_size(stem: &str) -> Option<[f64; 2]> {
    match stem {
        "hospital_section" => Some([40.0, 18.0]),
        "uoa_robotics_lab" => Some([6.27, 15.7]),
        "autolab" => Some([20.0, 20.0]),
        _ => None,
    }
}

/// Loads a PNG plan of metric size `size` (`[x, y]` metres) at `resolution` m per cell.
pub fn load_png(path: &Path, size: [f64; 2], resolution: f64) -> Result<World, WorldError> {
    let display = path.display().to_string();
    let invalid = |reason: String| WorldError::Invalid {
        path: display.clone(),
        reason,
    };
    if !(size[0] > 0.0 && size[1] > 0.0 && resolution > 0.0) {
        return Err(invalid(format!(
            "size {size:?} m and resolution {resolution} m must be positive"
        )));
    }
    let bytes = std::fs::read(path).map_err(|source| WorldError::Io {
        path: display.clone(),
        source,
    })?;
    let image = image::load_from_memory(&bytes)
        .map_err(|error| invalid(error.to_string()))?
        .to_luma8();
    let (pixels_x, pixels_y) = (image.width() as usize, image.height() as usize);
    let width = (size[0] / resolution).ceil() as usize;
    let height = (size[1] / resolution).ceil() as usize;
    let (pixel_x, pixel_y) = (size[0] / pixels_x as f64, size[1] / pixels_y as f64);
    let mut walls = vec![false; width * height];
    for py in 0..pixels_y {
        for px in 0..pixels_x {
            if image.get_pixel(px as u32, py as u32).0[0] >= WALL_LEVEL {
                continue;
            }
            // Pixel rows run top-down; world rows bottom-up.
            let (x0, x1) = (px as f64 * pixel_x, (px + 1) as f64 * pixel_x);
            let (y0, y1) = (
                size[1] - (py + 1) as f64 * pixel_y,
                size[1] - py as f64 * pixel_y,
            );
            let cells = |a: f64, b: f64, limit: usize| {
                let first = (a / resolution).floor().max(0.0) as usize;
                let last = (((b / resolution).ceil() as usize).saturating_sub(1)).min(limit - 1);
                first..=last.max(first)
            };
            for row in cells(y0, y1, height) {
                for col in cells(x0, x1, width) {
                    walls[row * width + col] = true;
                }
            }
        }
    }
    let name = path
        .file_stem()
        .map_or_else(|| "plan".to_string(), |s| s.to_string_lossy().into_owned());
    World::from_walls(
        name,
        resolution,
        width,
        height,
        &walls,
        Vec::<Room>::new(),
        0,
    )
}
