//! Worlds from ROS `map_server` maps: a YAML file naming an image (PGM or PNG) and how to read
//! it (<http://wiki.ros.org/map_server#YAML_format>, the same in ROS 2's `nav2_map_server`).
//!
//! ```yaml
//! image: office.pgm        # relative to the YAML file
//! resolution: 0.05         # metres per pixel
//! origin: [-12.2, -8.4, 0.0]
//! negate: 0
//! occupied_thresh: 0.65
//! free_thresh: 0.196
//! ```
//!
//! A pixel of value `v` has occupancy `p = (255 − v)/255` (`v/255` when `negate` is 1; `v/100`
//! in `mode: raw`, where values above 100 are unknown); it is a wall when
//! `p > occupied_thresh`, free when `p < free_thresh`, and unknown between. Unknown
//! cells (outside what the robot that made the map saw) are walls to the simulator, so that
//! the simulated robot stays in mapped space. The world keeps the map's resolution; its
//! coordinates start at the image's bottom-left corner (the YAML `origin` is reported, not
//! applied).

use super::{Room, World, WorldError};
use std::collections::HashMap;
use std::path::Path;

/// `occupied_thresh` and `free_thresh` when the YAML omits them (map_server's defaults).
const DEFAULT_THRESHOLDS: (f64, f64) = (0.65, 0.196);

/// What the YAML says of the image: its name and how to read it.
struct MapSettings {
    image: String,
    resolution: f64,
    negate: bool,
    raw: bool,
    free: f64,
}

impl MapSettings {
    /// Reads and checks the keys of a map_server YAML; `Err` says what is wrong.
    fn parse(fields: &HashMap<String, String>) -> Result<Self, String> {
        let number = |key: &str| -> Result<Option<f64>, String> {
            fields
                .get(key)
                .map(|v| {
                    v.parse::<f64>()
                        .map_err(|_| format!("{key}: {v:?} is not a number"))
                })
                .transpose()
        };
        let image = fields
            .get("image")
            .ok_or("no `image:` key (a ROS map_server YAML names its image)")?
            .clone();
        let resolution = number("resolution")?.ok_or("no `resolution:` key")?;
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(format!("resolution {resolution} must be positive"));
        }
        let raw = match fields.get("mode").map(String::as_str) {
            None | Some("trinary") | Some("scale") => false,
            Some("raw") => true,
            Some(other) => return Err(format!("mode {other:?} (trinary, scale or raw expected)")),
        };
        let occupied = number("occupied_thresh")?.unwrap_or(DEFAULT_THRESHOLDS.0);
        let free = number("free_thresh")?.unwrap_or(DEFAULT_THRESHOLDS.1);
        if !(0.0..=1.0).contains(&free) || !(0.0..=1.0).contains(&occupied) || free > occupied {
            return Err(format!(
                "thresholds free {free}, occupied {occupied}: need 0 ≤ free ≤ occupied ≤ 1"
            ));
        }
        Ok(MapSettings {
            image,
            resolution,
            negate: number("negate")?.unwrap_or(0.0) != 0.0,
            raw,
            free,
        })
    }
}

/// Loads the map described by the YAML file at `path`.
pub fn load(path: &Path) -> Result<World, WorldError> {
    let display = path.display().to_string();
    let invalid = |reason: String| WorldError::Invalid {
        path: display.clone(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
        path: display.clone(),
        source,
    })?;
    let fields = parse_fields(&text);
    let settings = MapSettings::parse(&fields).map_err(invalid)?;
    let image_path = path
        .parent()
        .unwrap_or(Path::new("."))
        .join(&settings.image);
    let bytes = std::fs::read(&image_path).map_err(|source| WorldError::Io {
        path: image_path.display().to_string(),
        source,
    })?;
    let pixels = image::load_from_memory(&bytes)
        .map_err(|error| WorldError::Invalid {
            path: display.clone(),
            reason: format!("{}: {error}", image_path.display()),
        })?
        .to_luma8();
    let (width, height) = (pixels.width() as usize, pixels.height() as usize);
    let walls = walls(&pixels, settings.negate, settings.raw, settings.free);
    if let Some(origin) = fields.get("origin") {
        tracing::info!(
            "{}: map origin {origin} (not applied: the world starts at the image corner)",
            path.display()
        );
    }
    let name = path
        .file_stem()
        .map_or_else(|| "map".to_string(), |s| s.to_string_lossy().into_owned());
    World::from_walls(
        name,
        settings.resolution,
        width,
        height,
        &walls,
        Vec::<Room>::new(),
        0,
    )
}

/// The wall raster of a map image (row 0 at the bottom): every pixel not free, `p ≥ free`. In
/// `raw` mode a pixel is its occupancy in percent (above 100: unknown).
fn walls(pixels: &image::GrayImage, negate: bool, raw: bool, free: f64) -> Vec<bool> {
    let (width, height) = (pixels.width() as usize, pixels.height() as usize);
    let mut walls = vec![true; width * height];
    for (x, y, pixel) in pixels.enumerate_pixels() {
        let value = f64::from(pixel.0[0]);
        let occupancy = match (raw, negate) {
            (true, _) if value > 100.0 => 1.0,
            (true, _) => value / 100.0,
            (false, true) => value / 255.0,
            (false, false) => 1.0 - value / 255.0,
        };
        // Image rows run top-down, world rows bottom-up.
        let row = height - 1 - y as usize;
        walls[row * width + x as usize] = occupancy >= free;
    }
    walls
}

/// `key: value` lines of a flat YAML map; comments and quotes removed.
fn parse_fields(text: &str) -> HashMap<String, String> {
    text.lines()
        .filter_map(|line| {
            // A comment starts at `#` at the line's start or after a space.
            let line = match line.find(" #") {
                Some(at) => &line[..at],
                None if line.trim_start().starts_with('#') => "",
                None => line,
            }
            .trim();
            let (key, value) = line.split_once(':')?;
            let value = value.trim().trim_matches(|c| c == '"' || c == '\'');
            Some((key.trim().to_string(), value.to_string()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 × 30 px map: a room of free pixels inside a wall ring, unknown beyond.
    fn write_map(dir: &Path, negate: bool) -> std::path::PathBuf {
        let mut image = image::GrayImage::from_pixel(40, 30, image::Luma([205]));
        for y in 5..25 {
            for x in 5..35 {
                let border = x == 5 || y == 5 || x == 34 || y == 24;
                let value: u8 = if border { 0 } else { 254 };
                image.put_pixel(
                    x,
                    y,
                    image::Luma([if negate { 255 - value } else { value }]),
                );
            }
        }
        image.save(dir.join("room.pgm")).unwrap();
        let yaml = format!(
            "image: room.pgm\nresolution: 0.1\norigin: [-2.0, -1.5, 0.0]\nnegate: {}\noccupied_thresh: 0.65\nfree_thresh: 0.196  # default\n",
            u8::from(negate)
        );
        std::fs::write(dir.join("room.yaml"), yaml).unwrap();
        dir.join("room.yaml")
    }

    #[test]
    fn a_map_server_map_becomes_a_world() {
        let dir = std::env::temp_dir().join(format!("prism-ros-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for negate in [false, true] {
            let world = load(&write_map(&dir, negate)).unwrap();
            assert_eq!(world.dimensions(), (40, 30));
            assert_eq!(world.resolution(), 0.1);
            // The room's inside (28 × 18 pixels) is the free space.
            assert!(
                (world.free_area() - 28.0 * 18.0 * 0.01).abs() < 1e-9,
                "{}",
                world.free_area()
            );
            assert!(world.is_free_point([2.0, 1.5]));
        }
        // mode: raw reads percentages (0 free, 100 wall, 255 unknown); `#` inside the image's
        // name is no comment.
        let mut image = image::GrayImage::from_pixel(20, 20, image::Luma([255]));
        for y in 2..18 {
            for x in 2..18 {
                let border = x == 2 || y == 2 || x == 17 || y == 17;
                image.put_pixel(x, y, image::Luma([if border { 100 } else { 0 }]));
            }
        }
        image.save(dir.join("raw#1.pgm")).unwrap();
        std::fs::write(
            dir.join("raw.yaml"),
            "# a raw map\nimage: raw#1.pgm\nmode: raw # percentages\nresolution: 0.1\n",
        )
        .unwrap();
        let world = load(&dir.join("raw.yaml")).unwrap();
        assert!(
            (world.free_area() - 14.0 * 14.0 * 0.01).abs() < 1e-9,
            "{}",
            world.free_area()
        );
        std::fs::write(dir.join("bad.yaml"), "resolution: 0.1\n").unwrap();
        let error = load(&dir.join("bad.yaml")).unwrap_err().to_string();
        assert!(error.contains("image"), "{error}");
    }
}
