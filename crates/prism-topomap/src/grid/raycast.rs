//! Building a grid from one measurement (Sec. IV-C), with fixes of the authors' code
//! (`docs/reference-differences.md#ray-casting`): a circular `max_range`, **first-hit** ray
//! casting (a ray stops at the first obstacle cell it meets) and no free space for rays
//! without a return.

use super::{Cell, GridGeometry, LocalGrid};
use crate::config::GridConfig;
use crate::frame::{LaserScan, PointCloud, RangeData};

/// Ray-marching step as a fraction of the resolution; half a cell never skips a cell corner
/// by more than a sliver.
const RAY_STEP_CELLS: f64 = 0.5;
/// Consecutive laser returns closer than this are joined by a wall segment, metres. A 2D
/// scan samples a wall every `range·Δangle` (17 cm at 10 m for 1° beams); joining the samples
/// gives the continuous walls that a dense 3D cloud gives, which the feature detectors need.
/// Doorways and depth jumps are wider, so they stay open.
const WALL_JOIN_DISTANCE: f64 = 0.5;

impl LocalGrid {
    /// Builds the grid of one frame's range data.
    pub fn from_range(range: &RangeData, config: &GridConfig) -> Self {
        match range {
            RangeData::Scan(scan) => Self::from_scan(scan, config),
            RangeData::Cloud(cloud) => Self::from_cloud(cloud, config),
        }
    }

    /// Builds the grid of a 2D scan: every return within `max_range` is an obstacle, and the
    /// cells on the beam from the sensor to it are free up to the first obstacle.
    pub fn from_scan(scan: &LaserScan, config: &GridConfig) -> Self {
        let geometry = config.geometry();
        let mut grid = LocalGrid::unknown(geometry);
        let origin = [scan.base_from_laser.x, scan.base_from_laser.y];
        let mut hits: Vec<[f64; 2]> = Vec::with_capacity(scan.ranges.len());
        let mut previous_beam: Option<(usize, [f64; 2])> = None;
        for (index, range) in scan.ranges.iter().enumerate() {
            let range = f64::from(*range);
            if !range.is_finite() || range <= 0.0 || range >= f64::from(scan.range_max) {
                continue;
            }
            if range > config.max_range {
                continue;
            }
            let angle = scan.beam_angle(index) + scan.base_from_laser.theta;
            let hit = [
                origin[0] + range * angle.cos(),
                origin[1] + range * angle.sin(),
            ];
            let Some((row, col)) = geometry.cell_of(hit) else {
                continue;
            };
            grid.set(row, col, Cell::Occupied);
            if let Some((previous_index, previous)) = previous_beam {
                let gap = (hit[0] - previous[0]).hypot(hit[1] - previous[1]);
                if previous_index + 1 == index && gap <= WALL_JOIN_DISTANCE {
                    mark_segment(&mut grid, previous, hit);
                }
            }
            previous_beam = Some((index, hit));
            hits.push(hit);
        }
        for hit in hits {
            cast_free_ray(&mut grid, origin, hit);
        }
        grid
    }

    /// Builds the grid of a 3D cloud: points with `floor_height < z < ceiling_height` are
    /// obstacles, points below the floor band are observed floor; rays from the robot to every
    /// observed cell mark free space up to the first obstacle. Points above the ceiling and
    /// points with a non-finite coordinate are ignored.
    pub fn from_cloud(cloud: &PointCloud, config: &GridConfig) -> Self {
        let geometry = config.geometry();
        let mut grid = LocalGrid::unknown(geometry);
        let size = geometry.size;
        let mut is_target = vec![false; size * size];
        let mut targets = Vec::new();
        let max_range_squared = config.max_range * config.max_range;
        for point in &cloud.points {
            let [x, y, z] = point.map(f64::from);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                continue;
            }
            if x * x + y * y > max_range_squared || z >= config.ceiling_height {
                continue;
            }
            let Some((row, col)) = geometry.cell_of([x, y]) else {
                continue;
            };
            if z > config.floor_height {
                grid.set(row, col, Cell::Occupied);
            }
            if !is_target[row * size + col] {
                is_target[row * size + col] = true;
                targets.push((row, col));
            }
        }
        for (row, col) in targets {
            let target = geometry.centre_of(row, col);
            cast_free_ray(&mut grid, [0.0, 0.0], target);
            if grid.get(row, col) == Cell::Unknown {
                grid.set(row, col, Cell::Free);
            }
        }
        grid
    }
}

/// Marks occupied every cell on the segment from `a` to `b` (metric, grid frame).
fn mark_segment(grid: &mut LocalGrid, a: [f64; 2], b: [f64; 2]) {
    let geometry = grid.geometry();
    let length = (b[0] - a[0]).hypot(b[1] - a[1]);
    let steps = (length / (RAY_STEP_CELLS * geometry.resolution)).ceil() as usize;
    for k in 1..steps {
        let along = k as f64 / steps as f64;
        let point = [a[0] + along * (b[0] - a[0]), a[1] + along * (b[1] - a[1])];
        if let Some((row, col)) = geometry.cell_of(point) {
            grid.set(row, col, Cell::Occupied);
        }
    }
}

/// Steps of a ray whose cells [`cast_free_ray`] computes at a time.
const RAY_BLOCK: usize = 64;

/// Marks free every cell from `origin` towards `target` (metric, grid frame), stopping at the
/// first occupied cell or at the target's cell, whichever comes first.
///
/// Step `k` lies at `origin + (k·step / length)·(target − origin)`. The steps' cell
/// coordinates are computed a block at a time, in a loop without branches whose divisions the
/// compiler vectorises, then visited in order; each value is computed as it would be one step
/// at a time.
fn cast_free_ray(grid: &mut LocalGrid, origin: [f64; 2], target: [f64; 2]) {
    let geometry: GridGeometry = grid.geometry();
    let length = (target[0] - origin[0]).hypot(target[1] - origin[1]);
    let step = RAY_STEP_CELLS * geometry.resolution;
    let steps = (length / step).floor() as usize;
    let Some(target_cell) = geometry.cell_of(target) else {
        return;
    };
    let length = length.max(f64::EPSILON);
    let mut coordinates = [[0.0f64; 2]; RAY_BLOCK];
    for first in (0..steps).step_by(RAY_BLOCK) {
        let block = &mut coordinates[..RAY_BLOCK.min(steps - first)];
        for (k, slot) in (first..).zip(block.iter_mut()) {
            let along = k as f64 * step / length;
            *slot = geometry.cell_coordinates([
                origin[0] + along * (target[0] - origin[0]),
                origin[1] + along * (target[1] - origin[1]),
            ]);
        }
        for [row, col] in block.iter() {
            let Some((row, col)) = geometry.cell_at(*row, *col) else {
                continue;
            };
            if (row, col) == target_cell {
                return;
            }
            match grid.get(row, col) {
                Cell::Occupied => return,
                Cell::Unknown => grid.set(row, col, Cell::Free),
                Cell::Free => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose2;
    use proptest::prelude::*;

    /// [`cast_free_ray`] one step at a time, as the module doc states it.
    fn cast_free_ray_stepwise(grid: &mut LocalGrid, origin: [f64; 2], target: [f64; 2]) {
        let geometry = grid.geometry();
        let length = (target[0] - origin[0]).hypot(target[1] - origin[1]);
        let step = RAY_STEP_CELLS * geometry.resolution;
        let steps = (length / step).floor() as usize;
        let Some(target_cell) = geometry.cell_of(target) else {
            return;
        };
        for k in 0..steps {
            let along = k as f64 * step / length.max(f64::EPSILON);
            let point = [
                origin[0] + along * (target[0] - origin[0]),
                origin[1] + along * (target[1] - origin[1]),
            ];
            let Some((row, col)) = geometry.cell_of(point) else {
                continue;
            };
            if (row, col) == target_cell {
                return;
            }
            match grid.get(row, col) {
                Cell::Occupied => return,
                Cell::Unknown => grid.set(row, col, Cell::Free),
                Cell::Free => {}
            }
        }
    }

    proptest! {
        /// Rays of any length and direction, from inside or outside the grid, some crossing a
        /// wall: the same cells as one step at a time.
        #[test]
        fn rays_mark_the_cells_of_one_step_at_a_time(
            origin in proptest::array::uniform2(-4.0..4.0f64),
            target in proptest::array::uniform2(-30.0..30.0f64),
            wall in -20.0..20.0f64,
        ) {
            let mut grid = LocalGrid::unknown(GridConfig::default().geometry());
            for k in 0..400 {
                let y = -20.0 + 0.1 * f64::from(k);
                if let Some((row, col)) = grid.geometry().cell_of([wall, y]) {
                    grid.set(row, col, Cell::Occupied);
                }
            }
            let mut stepwise = grid.clone();
            cast_free_ray(&mut grid, origin, target);
            cast_free_ray_stepwise(&mut stepwise, origin, target);
            prop_assert!(grid == stepwise);
        }
    }

    fn wall_scan(distance: f32) -> LaserScan {
        // 181 beams over 180°, a straight wall `distance` metres ahead.
        let angle_increment = std::f64::consts::PI / 180.0;
        let angle_min = -std::f64::consts::FRAC_PI_2;
        let ranges = (0..181)
            .map(|k| {
                let angle = angle_min + k as f64 * angle_increment;
                if angle.cos() > 0.2 {
                    distance / angle.cos() as f32
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        LaserScan {
            angle_min,
            angle_increment,
            ranges,
            range_max: 80.0,
            base_from_laser: Pose2::IDENTITY,
        }
    }

    #[test]
    fn scan_marks_wall_and_free_space_before_it() {
        let config = GridConfig::default();
        let grid = LocalGrid::from_scan(&wall_scan(3.0), &config);
        assert_eq!(grid.at_point([3.02, 0.0]), Cell::Occupied);
        assert_eq!(grid.at_point([1.5, 0.5]), Cell::Free);
        assert_eq!(
            grid.at_point([4.0, 0.0]),
            Cell::Unknown,
            "nothing behind the wall"
        );
        assert_eq!(
            grid.at_point([-2.0, 0.0]),
            Cell::Unknown,
            "no return: nothing marked"
        );
    }

    #[test]
    fn scan_ignores_returns_beyond_max_range_and_nan() {
        let config = GridConfig {
            max_range: 2.0,
            ..GridConfig::default()
        };
        let mut scan = wall_scan(3.0);
        scan.ranges[90] = f32::NAN;
        let grid = LocalGrid::from_scan(&scan, &config);
        assert_eq!(grid.count(Cell::Occupied), 0);
        assert_eq!(grid.count(Cell::Free), 0);
    }

    #[test]
    fn cloud_keeps_the_obstacle_band_only() {
        let config = GridConfig::default();
        let mut cloud = PointCloud::default();
        for k in -20..=20 {
            let y = k as f32 * 0.05;
            cloud.points.push([4.0, y, 0.0]); // wall
            cloud
                .points
                .push([2.0, y, config.floor_height as f32 - 0.2]); // floor
            cloud
                .points
                .push([-3.0, y, config.ceiling_height as f32 + 0.5]); // ceiling
        }
        cloud.points.push([f32::NAN, 0.0, 0.0]);
        let grid = LocalGrid::from_cloud(&cloud, &config);
        assert_eq!(grid.at_point([4.0, 0.0]), Cell::Occupied);
        assert_eq!(grid.at_point([2.0, 0.0]), Cell::Free);
        assert_eq!(grid.at_point([3.0, 0.0]), Cell::Free);
        assert_eq!(grid.at_point([-3.0, 0.0]), Cell::Unknown);
    }
}
