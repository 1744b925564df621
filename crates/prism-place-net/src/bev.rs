//! The input of the range branch: a bird's-eye-view (BEV) raster of one frame's range data.
//!
//! MSSPlace-G voxelises the cloud for a sparse 3D CNN (Sec. IV-B). No sparse convolution exists
//! in the Rust ecosystem, so the cloud branch here is a dense 2D CNN over a robot-centred BEV
//! raster with three channels per `cell` × `cell` square:
//! - **occupied**: 1 where a return lies between the floor and ceiling bands (the mapper's own
//!   [`LocalGrid`] rule, so 2D scans and 3D clouds give the same walls);
//! - **free**: 1 where first-hit ray casting crossed the cell;
//! - **height**: the highest band point of the cell, `(z − floor) / (ceiling − floor)` in
//!   [0, 1]; always 0 for a 2D scan, so a laser-only model simply never sees it.
//!
//! Row `r`, column `c` of the raster is grid cell `(r, c)` of the [`LocalGrid`] convention:
//! rows along x (forward), columns along y (left), the robot at the centre.

use prism_topomap::config::GridConfig;
use prism_topomap::{Cell, LocalGrid, RangeData};

/// Channels of the raster: occupied, free, height.
pub const BEV_CHANNELS: usize = 3;

/// Geometry of the BEV raster.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BevGeometry {
    /// Cells per side.
    pub size: usize,
    /// Metres per cell.
    pub cell: f64,
}

impl Default for BevGeometry {
    /// 64 cells of 0.5 m: 32 m square, a little more than the grid's 15 m range each way.
    fn default() -> Self {
        Self {
            size: 64,
            cell: 0.5,
        }
    }
}

impl BevGeometry {
    /// Values of one raster, channel-major (`[channel][row][col]`).
    pub fn len(&self) -> usize {
        BEV_CHANNELS * self.size * self.size
    }

    /// Whether the raster has no cells.
    pub fn is_empty(&self) -> bool {
        self.size == 0
    }

    /// The grid parameters whose [`LocalGrid`] has exactly this raster's cells.
    fn grid_config(&self, band: &GridConfig) -> GridConfig {
        GridConfig {
            resolution: self.cell,
            radius: 0.5 * self.size as f64 * self.cell,
            ..band.clone()
        }
    }
}

/// The BEV raster of `range` (channel-major, `geometry.len()` values); `band` gives the floor
/// and ceiling heights and the maximum range, as for the mapper's grid.
pub fn rasterize(range: &RangeData, geometry: BevGeometry, band: &GridConfig) -> Vec<f32> {
    let config = geometry.grid_config(band);
    let grid = LocalGrid::from_range(range, &config);
    let cells = geometry.size * geometry.size;
    let mut raster = vec![0.0f32; geometry.len()];
    for (index, cell) in grid.cells().iter().enumerate().take(cells) {
        match cell {
            Cell::Occupied => raster[index] = 1.0,
            Cell::Free => raster[cells + index] = 1.0,
            Cell::Unknown => {}
        }
    }
    if let RangeData::Cloud(cloud) = range {
        let span = (band.ceiling_height - band.floor_height).max(f64::EPSILON);
        let heights = &mut raster[2 * cells..];
        for point in &cloud.points {
            let [x, y, z] = point.map(f64::from);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                continue;
            }
            if z <= band.floor_height || z >= band.ceiling_height {
                continue;
            }
            if x.hypot(y) > band.max_range {
                continue;
            }
            if let Some((row, col)) = grid.geometry().cell_of([x, y]) {
                let height = ((z - band.floor_height) / span) as f32;
                let slot = &mut heights[row * geometry.size + col];
                *slot = slot.max(height);
            }
        }
    }
    raster
}

#[cfg(test)]
mod tests {
    use super::*;
    use prism_topomap::{LaserScan, PointCloud};

    fn wall_ahead() -> RangeData {
        RangeData::Scan(LaserScan {
            angle_min: -0.3,
            angle_increment: 0.01,
            ranges: vec![4.2; 61],
            range_max: 30.0,
            base_from_laser: Default::default(),
        })
    }

    #[test]
    fn a_scan_marks_walls_ahead_and_free_space_before_them() {
        let geometry = BevGeometry::default();
        let raster = rasterize(&wall_ahead(), geometry, &GridConfig::default());
        let size = geometry.size;
        let cells = size * size;
        // 4.2 m ahead: row 40 (4.0 to 4.5 m) at the centre column; 2 m ahead is free.
        assert_eq!(raster[40 * size + 32], 1.0);
        assert_eq!(raster[cells + 36 * size + 32], 1.0);
        // Behind the robot nothing was seen, and a scan has no heights.
        assert_eq!(raster[20 * size + 32] + raster[cells + 20 * size + 32], 0.0);
        assert!(raster[2 * cells..].iter().all(|h| *h == 0.0));
    }

    #[test]
    fn cloud_heights_are_scaled_into_the_band_and_nan_points_are_skipped() {
        let cloud = RangeData::Cloud(PointCloud {
            points: vec![[3.0, 0.1, 0.4], [3.0, 0.1, f32::NAN], [3.0, 0.1, 2.0]],
        });
        let geometry = BevGeometry::default();
        let band = GridConfig::default();
        let raster = rasterize(&cloud, geometry, &band);
        let cells = geometry.size * geometry.size;
        let expected =
            ((0.4 - band.floor_height) / (band.ceiling_height - band.floor_height)) as f32;
        let slot = 2 * cells + 38 * geometry.size + 32;
        assert!((raster[slot] - expected).abs() < 1e-6);
        assert!(raster.iter().all(|v| v.is_finite()));
    }
}
