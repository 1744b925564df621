//! The scans of the last metres of travel, kept to complete a new location's grid.
//!
//! A 180° laser sees only the half-plane ahead: a location built from its creation scan alone
//! is blind behind its origin, and a robot that comes back the other way overlaps it little
//! (the authors' code builds a location from one 360° scan,
//! `docs/reference-differences.md#location-grids-from-several-scans`). The scans taken on the
//! way to the new origin saw the area behind it, from a pose the mapper knows well (its pose
//! in the current location). At creation they fill the cells the creation scan left unknown
//! (`LocalGrid::fill_unknown_from`); the creation scan's own cells are never changed.
//!
//! A scan `b` recorded in location `c` at `c_from_b` lands in the new location `n`, created at
//! `c_from_n`, at `n_from_b = c_from_n⁻¹ · c_from_b`; a scan recorded in a neighbour `e` of
//! `c` goes through the edge: `n_from_b = c_from_n⁻¹ · c_from_e · e_from_b`.

use super::*;
use std::collections::VecDeque;

/// A recent scan is kept when the robot moved at least this far since the last kept one, m.
const SPACING: f64 = 0.5;
/// ... or turned at least this much, radians.
const TURN_SPACING: f64 = 0.35;

/// One kept scan and where the mapper placed it.
struct RecentScan {
    grid: Arc<LocalGrid>,
    location: LocationId,
    location_from_base: Pose2,
    odometer: f64,
    heading: f64,
}

/// Scans of the last `fusion_path` metres, oldest first.
#[derive(Default)]
pub(super) struct RecentScans {
    scans: VecDeque<RecentScan>,
}

impl RecentScans {
    /// Keeps the frame's scan if the robot moved or turned enough since the last one kept,
    /// and forgets the scans older than `fusion_path` metres of travel.
    pub(super) fn record(
        &mut self,
        grid: &Arc<LocalGrid>,
        tracking: (LocationId, Pose2),
        odom_from_base: Pose2,
        odometer: f64,
        fusion_path: f64,
    ) {
        self.scans.retain(|s| odometer - s.odometer <= fusion_path);
        if fusion_path <= 0.0 {
            return;
        }
        let far_enough = self.scans.back().is_none_or(|last| {
            odometer - last.odometer >= SPACING
                || crate::pose::wrap_angle(odom_from_base.theta - last.heading).abs()
                    >= TURN_SPACING
        });
        if far_enough {
            self.scans.push_back(RecentScan {
                grid: grid.clone(),
                location: tracking.0,
                location_from_base: tracking.1,
                odometer,
                heading: odom_from_base.theta,
            });
        }
    }

    /// The creation scan of a new location, created at `current_from_new` in `current`,
    /// completed by the recent scans (newest first) that can be placed in it.
    pub(super) fn fuse_into(
        &self,
        grid: &LocalGrid,
        map: &TopoMap,
        current: LocationId,
        current_from_new: Pose2,
        max_distance: f64,
    ) -> LocalGrid {
        fused(
            grid,
            &self.placed(map, current, current_from_new, max_distance),
        )
    }

    /// The recent scans (newest first) that can be placed in a frame at `current_from_new` in
    /// `current`, each with its pose `new_from_scan`, within `max_distance` of that frame.
    pub(super) fn placed(
        &self,
        map: &TopoMap,
        current: LocationId,
        current_from_new: Pose2,
        max_distance: f64,
    ) -> Vec<(Arc<LocalGrid>, Pose2)> {
        let new_from_current = current_from_new.inverse();
        let mut placed = Vec::new();
        for scan in self.scans.iter().rev() {
            let current_from_location = if scan.location == current {
                Some(Pose2::IDENTITY)
            } else {
                map.edge(current, scan.location)
            };
            let Some(current_from_location) = current_from_location else {
                continue;
            };
            let new_from_scan = new_from_current * current_from_location * scan.location_from_base;
            if new_from_scan.translation_norm() <= max_distance {
                placed.push((scan.grid.clone(), new_from_scan));
            }
        }
        placed
    }

    /// Forgets every scan (after an odometry jump, when their poses are no longer known).
    pub(super) fn clear(&mut self) {
        self.scans.clear();
    }
}

/// `grid` with its unknown cells filled from the placed scans, in order.
fn fused(grid: &LocalGrid, placed: &[(Arc<LocalGrid>, Pose2)]) -> LocalGrid {
    let mut fused = grid.clone();
    for (scan, grid_from_scan) in placed {
        fused.fill_unknown_from(scan, *grid_from_scan);
    }
    fused
}

/// What the robot saw over the last `fusion_path` metres, in the frame of the robot now: the
/// frame's grid and the recent scans placed at the tracked pose, fused into one grid only
/// when a test asks for it ([`SeenLately::grid`]).
///
/// A 180° laser on a robot that comes back the other way sees now what the old location's
/// grid does not hold, but it saw the old location's side on the way here: the fused grid
/// overlaps a location passed in the opposite direction where the scan alone does not.
pub(crate) struct SeenLately {
    frame: Arc<LocalGrid>,
    scans: Vec<(Arc<LocalGrid>, Pose2)>,
    fused: std::sync::OnceLock<LocalGrid>,
}

impl SeenLately {
    /// The frame's grid with the placed recent scans; `None` without any.
    pub(super) fn new(frame: Arc<LocalGrid>, scans: Vec<(Arc<LocalGrid>, Pose2)>) -> Option<Self> {
        (!scans.is_empty()).then(|| Self {
            frame,
            scans,
            fused: std::sync::OnceLock::new(),
        })
    }

    /// True when `grid` is the frame's grid that this completes.
    pub(super) fn completes(&self, grid: &LocalGrid) -> bool {
        std::ptr::eq(grid, &*self.frame)
    }

    /// The frame's grid completed by the recent scans (fused at the first call).
    pub(crate) fn grid(&self) -> &LocalGrid {
        self.fused.get_or_init(|| fused(&self.frame, &self.scans))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GridConfig;
    use crate::frame::{LaserScan, RangeData};
    use std::f64::consts::{FRAC_PI_2, PI};

    /// The grid of a 180° scan taken at `pose` in a corridor 2 m wide, closed at x = ±20 m.
    fn corridor_scan(pose: Pose2) -> LocalGrid {
        let ranges = (0..181)
            .map(|k| {
                let angle = pose.theta + (k as f64 - 90.0).to_radians();
                let (s, c) = angle.sin_cos();
                let to_side = if s.abs() > 1e-9 {
                    (s.signum() - pose.y) / s
                } else {
                    f64::INFINITY
                };
                let to_end = if c.abs() > 1e-9 {
                    (20.0 * c.signum() - pose.x) / c
                } else {
                    f64::INFINITY
                };
                to_side.min(to_end).min(30.0) as f32
            })
            .collect();
        let scan = RangeData::Scan(LaserScan {
            angle_min: -FRAC_PI_2,
            angle_increment: PI / 180.0,
            ranges,
            range_max: 40.0,
            base_from_laser: Pose2::IDENTITY,
        });
        LocalGrid::from_range(&scan, &GridConfig::default())
    }

    #[test]
    fn what_was_seen_on_the_way_back_covers_a_location_passed_the_other_way() {
        // A location made at the origin facing +x; the robot comes back facing −x, with
        // scans every metre from x = 7 m, and is now at x = 2 m.
        let location = corridor_scan(Pose2::IDENTITY);
        let mut recent = RecentScans::default();
        for k in 0..5 {
            let pose = Pose2::new(7.0 - k as f64, 0.0, PI);
            recent.record(
                &Arc::new(corridor_scan(pose)),
                (0, pose),
                pose,
                k as f64,
                5.0,
            );
        }
        let now = Pose2::new(2.0, 0.0, PI);
        let frame = Arc::new(corridor_scan(now));
        let scans = recent.placed(&TopoMap::new(), 0, now, 5.5);
        assert_eq!(scans.len(), 5);
        assert_eq!(recent.placed(&TopoMap::new(), 0, now, 4.5).len(), 4);
        let seen = SeenLately::new(frame.clone(), scans).expect("recent scans were placed");

        let scan_alone = location.coverage_of(&frame, now);
        let lately = location.coverage_of(seen.grid(), now);
        assert!(
            lately > scan_alone + 0.1,
            "scan alone {scan_alone:.2}, with the recent scans {lately:.2}"
        );
        assert!(seen.grid().known_cells() > frame.known_cells());
        // Only the frame's own grid, not a copy of it, is completed.
        assert!(seen.completes(&frame) && !seen.completes(&(*frame).clone()));
        // Nothing to add without recent scans; scans of another location without an edge
        // to the current one cannot be placed.
        assert!(SeenLately::new(frame.clone(), Vec::new()).is_none());
        assert!(recent.placed(&TopoMap::new(), 1, now, 5.0).is_empty());
    }
}
