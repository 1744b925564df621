//! A PNG of a map: the scans placed at their reference poses (grey), edges (blue lines) and
//! locations (red dots). Without reference poses, locations are drawn at their creation
//! odometry poses and the scans are left out (a drifting picture, labelled as such).

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use prism_topomap::graph::TopoMap;
use prism_topomap::{Frame, Pose2, RangeData};
use std::path::Path;

/// Metres per pixel when the map fits.
const METRES_PER_PIXEL: f64 = 0.05;
/// Longest image side, pixels.
const MAX_SIDE: f64 = 2400.0;
const MARGIN: f64 = 2.0;
const BACKGROUND: Rgb<u8> = Rgb([255, 255, 255]);
const SCAN: Rgb<u8> = Rgb([150, 150, 150]);
const EDGE: Rgb<u8> = Rgb([40, 90, 220]);
const LOCATION: Rgb<u8> = Rgb([220, 30, 30]);

/// Draws the map; `frames` give the scans when they have reference poses.
pub fn draw_map(map: &TopoMap, frames: &[Frame], path: &Path) -> Result<()> {
    let with_truth = map.locations().iter().all(|l| l.truth.is_some());
    let place = |id: usize| -> Option<Pose2> {
        let location = map.location(id)?;
        if with_truth {
            location.truth
        } else {
            Some(location.odom_from_location)
        }
    };
    let mut points: Vec<[f64; 2]> = Vec::new();
    if with_truth {
        for frame in frames.iter().step_by(2) {
            let (Some(world_from_base), RangeData::Scan(scan)) = (frame.truth, &frame.range) else {
                continue;
            };
            for (index, range) in scan.ranges.iter().enumerate() {
                let range = f64::from(*range);
                if !range.is_finite() || range <= 0.0 || range >= 15.0 {
                    continue;
                }
                let angle = scan.beam_angle(index);
                points.push(
                    world_from_base.transform_point([range * angle.cos(), range * angle.sin()]),
                );
            }
        }
    }
    let centres: Vec<[f64; 2]> = (0..map.len())
        .filter_map(place)
        .map(|p| [p.x, p.y])
        .collect();
    let all = points.iter().chain(&centres);
    let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in all {
        for k in 0..2 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    if !min[0].is_finite() {
        min = [0.0; 2];
        max = [1.0; 2];
    }
    let extent = (max[0] - min[0]).max(max[1] - min[1]) + 2.0 * MARGIN;
    let scale = (1.0 / METRES_PER_PIXEL).min(MAX_SIDE / extent);
    let width = (((max[0] - min[0]) + 2.0 * MARGIN) * scale).ceil().max(1.0) as u32;
    let height = (((max[1] - min[1]) + 2.0 * MARGIN) * scale).ceil().max(1.0) as u32;
    let mut image = RgbImage::from_pixel(width, height, BACKGROUND);
    // World x to the right, world y up.
    let to_pixel = |p: [f64; 2]| -> (i64, i64) {
        let u = ((p[0] - min[0] + MARGIN) * scale) as i64;
        let v = height as i64 - 1 - ((p[1] - min[1] + MARGIN) * scale) as i64;
        (u, v)
    };
    let put = |image: &mut RgbImage, (u, v): (i64, i64), colour: Rgb<u8>| {
        if u >= 0 && v >= 0 && (u as u32) < width && (v as u32) < height {
            image.put_pixel(u as u32, v as u32, colour);
        }
    };
    for p in &points {
        put(&mut image, to_pixel(*p), SCAN);
    }
    for edge in map.edges() {
        let (Some(a), Some(b)) = (place(edge.u), place(edge.v)) else {
            continue;
        };
        let (from, to) = (to_pixel([a.x, a.y]), to_pixel([b.x, b.y]));
        let steps = (to.0 - from.0).abs().max((to.1 - from.1).abs()).max(1);
        for k in 0..=steps {
            let u = from.0 + (to.0 - from.0) * k / steps;
            let v = from.1 + (to.1 - from.1) * k / steps;
            put(&mut image, (u, v), EDGE);
        }
    }
    for centre in &centres {
        let (u, v) = to_pixel(*centre);
        for du in -2..=2 {
            for dv in -2..=2 {
                put(&mut image, (u + du, v + dv), LOCATION);
            }
        }
    }
    image
        .save(path)
        .with_context(|| format!("writing {}", path.display()))
}
