//! Ray casting through the world raster.
//!
//! A sensor ray is split into its horizontal direction and its slope. The horizontal part is
//! traced once through the raster by exact grid traversal (Amanatides & Woo), recording the
//! distance to the first wall and the intervals spent over clutter footprints; every ray of a
//! camera column or LiDAR azimuth shares that trace. A ray of slope `s` (metres up per metre
//! across) from height `h₀` is at `z(d) = h₀ + s·d`; it hits the floor at `d = −h₀/s` (s < 0),
//! the ceiling at `(H − h₀)/s` (s > 0), a clutter box of height `b` over `[d_in, d_out]` when
//! `z(d_in) < b` (its side) or when it descends below `b` inside (its top), and otherwise the
//! wall.

use crate::world::{Material, WALL_HEIGHT, World};

/// The horizontal trace of one azimuth.
#[derive(Clone, Debug, Default)]
pub struct ColumnTrace {
    /// Horizontal distance to the first wall within the limit, metres.
    pub wall: Option<f64>,
    /// Clutter crossings before the wall: `(d_in, d_out, box index)`.
    pub clutter: Vec<(f64, f64, u16)>,
}

/// What a 3D ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    /// A wall.
    Wall,
    /// The floor.
    Floor,
    /// The ceiling.
    Ceiling,
    /// Clutter box `k`.
    Clutter(u16),
}

/// A 3D ray's first hit: horizontal distance, height and surface.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Horizontal distance from the sensor, metres.
    pub distance: f64,
    /// Height of the hit above the floor, metres.
    pub z: f64,
    /// The surface hit.
    pub surface: Surface,
}

/// Traces the azimuth `angle` (world frame) from `origin` up to horizontal distance `limit`.
pub fn trace_column(world: &World, origin: [f64; 2], angle: f64, limit: f64) -> ColumnTrace {
    let mut trace = ColumnTrace::default();
    let resolution = world.resolution();
    let (dx, dy) = (angle.cos(), angle.sin());
    let Some((col, row)) = world.cell_of(origin) else {
        trace.wall = Some(0.0);
        return trace;
    };
    let (mut col, mut row) = (col as isize, row as isize);
    let step_col: isize = if dx > 0.0 { 1 } else { -1 };
    let step_row: isize = if dy > 0.0 { 1 } else { -1 };
    let boundary = |cell: isize, step: isize| (cell + isize::from(step > 0)) as f64 * resolution;
    let along = |start: f64, bound: f64, d: f64| {
        if d.abs() < 1e-12 {
            f64::INFINITY
        } else {
            (bound - start) / d
        }
    };
    let mut next_col = along(origin[0], boundary(col, step_col), dx);
    let mut next_row = along(origin[1], boundary(row, step_row), dy);
    let delta_col = if dx.abs() < 1e-12 {
        f64::INFINITY
    } else {
        resolution / dx.abs()
    };
    let delta_row = if dy.abs() < 1e-12 {
        f64::INFINITY
    } else {
        resolution / dy.abs()
    };
    let mut entered = 0.0f64;
    loop {
        let exit = next_col.min(next_row);
        match world.material(col.max(0) as usize, row.max(0) as usize) {
            _ if col < 0 || row < 0 => {
                trace.wall = Some(entered);
                return trace;
            }
            Material::Wall => {
                trace.wall = Some(entered);
                return trace;
            }
            Material::Clutter(k) => match trace.clutter.last_mut() {
                Some(last) if last.2 == k && (last.1 - entered).abs() < 1e-9 => last.1 = exit,
                _ => trace.clutter.push((entered, exit, k)),
            },
            Material::Free => {}
        }
        if exit > limit {
            return trace;
        }
        entered = exit;
        if next_col < next_row {
            col += step_col;
            next_col += delta_col;
        } else {
            row += step_row;
            next_row += delta_row;
        }
    }
}

/// The first hit of the ray of slope `slope` from height `height` along `trace`, if within
/// horizontal distance `limit`.
pub fn first_hit(
    world: &World,
    trace: &ColumnTrace,
    height: f64,
    slope: f64,
    limit: f64,
) -> Option<Hit> {
    let z_at = |d: f64| height + slope * d;
    let mut best = Hit {
        distance: trace.wall.unwrap_or(f64::INFINITY),
        z: 0.0,
        surface: Surface::Wall,
    };
    if slope < 0.0 {
        let floor = -height / slope;
        if floor < best.distance {
            best = Hit {
                distance: floor,
                z: 0.0,
                surface: Surface::Floor,
            };
        }
    } else if slope > 0.0 {
        let ceiling = (WALL_HEIGHT - height) / slope;
        if ceiling < best.distance {
            best = Hit {
                distance: ceiling,
                z: WALL_HEIGHT,
                surface: Surface::Ceiling,
            };
        }
    }
    for &(d_in, d_out, k) in &trace.clutter {
        if d_in >= best.distance {
            break;
        }
        let top = world.clutter()[k as usize].height;
        if z_at(d_in) < top {
            best = Hit {
                distance: d_in,
                z: z_at(d_in),
                surface: Surface::Clutter(k),
            };
            break;
        }
        if slope < 0.0 {
            let d_top = (top - height) / slope;
            if d_top < d_out.min(best.distance) {
                best = Hit {
                    distance: d_top,
                    z: top,
                    surface: Surface::Clutter(k),
                };
                break;
            }
        }
    }
    if best.surface == Surface::Wall {
        best.z = z_at(best.distance);
    }
    (best.distance <= limit).then_some(best)
}
