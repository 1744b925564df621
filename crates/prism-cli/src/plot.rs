//! A minimal line plot as PNG (axes, one polyline per series, each scaled to its own maximum
//! so that series of different units share the picture; no text rendering: the caller's
//! Markdown table carries the numbers).

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use std::path::Path;

const WIDTH: u32 = 640;
const HEIGHT: u32 = 400;
const MARGIN: i64 = 40;
const COLOURS: [[u8; 3]; 4] = [[220, 40, 40], [40, 90, 220], [30, 150, 60], [200, 140, 20]];

/// Draws `series` (name, points) against a shared x axis into `path`.
pub fn line_plot(path: &Path, _x_label: &str, series: &[(&str, Vec<(f64, f64)>)]) -> Result<()> {
    let mut image = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
    let x_max = series
        .iter()
        .flat_map(|(_, points)| points.iter().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1e-9);
    let (w, h) = (i64::from(WIDTH), i64::from(HEIGHT));
    let put = |image: &mut RgbImage, u: i64, v: i64, colour: [u8; 3]| {
        if (0..w).contains(&u) && (0..h).contains(&v) {
            image.put_pixel(u as u32, v as u32, Rgb(colour));
        }
    };
    for u in MARGIN..w - MARGIN {
        put(&mut image, u, h - MARGIN, [0, 0, 0]);
    }
    for v in MARGIN..h - MARGIN {
        put(&mut image, MARGIN, v, [0, 0, 0]);
    }
    for (k, (_, points)) in series.iter().enumerate() {
        let y_max = points.iter().map(|p| p.1).fold(0.0f64, f64::max).max(1e-9);
        let colour = COLOURS[k % COLOURS.len()];
        let to_pixel = |p: (f64, f64)| {
            (
                MARGIN + ((p.0 / x_max) * (w - 2 * MARGIN) as f64) as i64,
                h - MARGIN - ((p.1 / y_max) * (h - 2 * MARGIN) as f64) as i64,
            )
        };
        for pair in points.windows(2) {
            let (a, b) = (to_pixel(pair[0]), to_pixel(pair[1]));
            let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
            for s in 0..=steps {
                let (u, v) = (a.0 + (b.0 - a.0) * s / steps, a.1 + (b.1 - a.1) * s / steps);
                for d in -1..=1 {
                    put(&mut image, u, v + d, colour);
                }
            }
        }
        for p in points {
            let (u, v) = to_pixel(*p);
            for du in -3..=3 {
                for dv in -3..=3 {
                    put(&mut image, u + du, v + dv, colour);
                }
            }
        }
    }
    image
        .save(path)
        .with_context(|| format!("writing {}", path.display()))
}
