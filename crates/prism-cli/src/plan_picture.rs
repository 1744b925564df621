//! A PNG of a map over the true floor plan (the paper's Fig. 7): the plan in grey and white,
//! each location's true free region ([`region_of`]) tinted with its own colour (a cell seen by
//! several locations takes the nearest one's), edges as blue lines and locations as red dots.

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use prism_eval::location_regions::region_of;
use prism_sim::world::{Material, World};
use prism_topomap::Pose2;
use prism_topomap::graph::TopoMap;
use std::path::Path;

/// Image pixels per world cell.
const UPSCALE: u32 = 2;
/// Weight of a location's tint over the plan.
const TINT: f64 = 0.35;
const WALL: [u8; 3] = [30, 30, 30];
const CLUTTER: [u8; 3] = [170, 140, 110];
const OUTSIDE: [u8; 3] = [200, 200, 200];
const FREE: [u8; 3] = [255, 255, 255];
const EDGE: Rgb<u8> = Rgb([40, 90, 220]);
const LOCATION: Rgb<u8> = Rgb([220, 30, 30]);

/// A distinct colour per location (golden-angle hues).
fn location_colour(id: usize) -> [u8; 3] {
    let hue = (id as f64 * 137.508).rem_euclid(360.0) / 60.0;
    let x = 1.0 - (hue.rem_euclid(2.0) - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c: f64| (40.0 + 200.0 * c) as u8)
}

/// Draws `map` over `world`; locations need their true poses (`Location::truth`).
pub fn draw_over_plan(map: &TopoMap, world: &World, path: &Path) -> Result<()> {
    let (width, height) = world.dimensions();
    let mut base: Vec<[u8; 3]> = (0..width * height)
        .map(|i| {
            let (col, row) = (i % width, i / width);
            match world.material(col, row) {
                Material::Wall => WALL,
                Material::Clutter(_) => CLUTTER,
                Material::Free if world.is_free(col, row) => FREE,
                Material::Free => OUTSIDE,
            }
        })
        .collect();
    // Tint: each free world cell that some location sees as free takes the colour of the
    // nearest such location, so the picture shows the locations' regions as a partition.
    let mut nearest = vec![f64::INFINITY; width * height];
    let mut owner = vec![usize::MAX; width * height];
    for (id, location) in map.locations().iter().enumerate() {
        if let Some(world_from_location) = location.truth {
            claim_cells(
                world,
                world_from_location,
                location,
                id,
                &mut nearest,
                &mut owner,
            );
        }
    }
    for (pixel, id) in base.iter_mut().zip(&owner) {
        if *id != usize::MAX {
            let colour = location_colour(*id);
            *pixel = std::array::from_fn(|k| {
                (f64::from(FREE[k]) * (1.0 - TINT) + f64::from(colour[k]) * TINT) as u8
            });
        }
    }
    let mut image = RgbImage::new(width as u32 * UPSCALE, height as u32 * UPSCALE);
    for (i, colour) in base.iter().enumerate() {
        let (col, row) = ((i % width) as u32, (height - 1 - i / width) as u32);
        for du in 0..UPSCALE {
            for dv in 0..UPSCALE {
                image.put_pixel(col * UPSCALE + du, row * UPSCALE + dv, Rgb(*colour));
            }
        }
    }
    let scale = f64::from(UPSCALE) / world.resolution();
    let to_pixel = |pose: Pose2| -> (i64, i64) {
        (
            (pose.x * scale) as i64,
            (height as f64 * f64::from(UPSCALE) - pose.y * scale) as i64,
        )
    };
    let put = |image: &mut RgbImage, (u, v): (i64, i64), colour: Rgb<u8>| {
        if u >= 0 && v >= 0 && (u as u32) < image.width() && (v as u32) < image.height() {
            image.put_pixel(u as u32, v as u32, colour);
        }
    };
    for edge in map.edges() {
        let (Some(a), Some(b)) = (
            map.location(edge.u).and_then(|l| l.truth),
            map.location(edge.v).and_then(|l| l.truth),
        ) else {
            continue;
        };
        let (from, to) = (to_pixel(a), to_pixel(b));
        let steps = (to.0 - from.0).abs().max((to.1 - from.1).abs()).max(1);
        for k in 0..=steps {
            let u = from.0 + (to.0 - from.0) * k / steps;
            let v = from.1 + (to.1 - from.1) * k / steps;
            for d in 0..2 {
                put(&mut image, (u + d, v), EDGE);
            }
        }
    }
    for location in map.locations() {
        let Some(pose) = location.truth else {
            continue;
        };
        let (u, v) = to_pixel(pose);
        for du in -3..=3 {
            for dv in -3..=3 {
                if du * du + dv * dv <= 9 {
                    put(&mut image, (u + du, v + dv), LOCATION);
                }
            }
        }
    }
    image
        .save(path)
        .with_context(|| format!("writing {}", path.display()))
}

/// Claims for location `id` every cell of its true free region that is nearer to it than to
/// any location claimed before.
fn claim_cells(
    world: &World,
    world_from_location: Pose2,
    location: &prism_topomap::graph::Location,
    id: usize,
    nearest: &mut [f64],
    owner: &mut [usize],
) {
    let region = region_of(&location.grid.unpack(), world, world_from_location);
    let (width, _) = world.dimensions();
    for index in region.cells() {
        let point = world.centre_of(index % width, index / width);
        let distance = (point[0] - world_from_location.x).hypot(point[1] - world_from_location.y);
        if distance < nearest[index] {
            nearest[index] = distance;
            owner[index] = id;
        }
    }
}
