//! Stage 2 of Sec. IV-A: move along an edge to a neighbour, verified by scan matching with
//! the edge as the initial guess.

use super::*;

impl Mapper {
    /// Stage 2: moves to the nearest neighbour that the robot is closer to than to the current
    /// location's origin (any neighbour within `max_edge_length` once the current location is
    /// left), if scan matching along the edge confirms the odometry-predicted pose.
    pub(super) fn move_along_edge(
        &mut self,
        snapshot: &Snapshot,
        need_change: bool,
        events: &mut Vec<Event>,
    ) -> bool {
        let Some(tracking) = self.tracking else {
            return false;
        };
        let location_from_base = tracking.location_from_base;
        let own_distance = location_from_base.translation_norm();
        let margin_for = |neighbour| neighbour_margin(neighbour, tracking.current);
        let candidates = self.neighbours_to_try(tracking, need_change);
        for (distance, neighbour, current_from_neighbour) in
            candidates.into_iter().take(EDGE_MOVES_PER_FRAME)
        {
            let guess = current_from_neighbour.inverse() * location_from_base;
            let Some(alignment) = self.match_tracked(&snapshot.grid, neighbour, guess) else {
                continue;
            };
            let handover = distance + margin_for(neighbour) < own_distance;
            if !handover && !self.may_enter_neighbour(snapshot, neighbour, &alignment) {
                continue;
            }
            self.left_location = Some((tracking.current, self.frame_index));
            tracing::debug!(
                "moved along edge {} → {neighbour} (score {:.2})",
                tracking.current,
                alignment.score
            );
            let turn = alignment.candidate_from_reference.angle_to(&guess);
            self.place_robot(
                neighbour,
                alignment.candidate_from_reference,
                snapshot.stamp,
                Arrival::AlongEdge {
                    turn,
                    covariance: alignment.uncertain_pose().covariance,
                    by_features: alignment.inliers > 0,
                },
            );
            self.stats.edge_moves += 1;
            events.push(Event::MovedAlongEdge {
                from: tracking.current,
                to: neighbour,
            });
            return true;
        }
        false
    }

    /// Whether the robot, matched at `alignment` in `neighbour` that is not nearer than its
    /// location (no handover), may move there: the scan must fit the neighbour's grid
    /// ([`Self::can_enter`]), and the neighbour must not be the location just left.
    /// Leaving a location for one just left is how a robot at the edge of both flips between
    /// them every frame, compounding small match errors: only a handover may go back.
    fn may_enter_neighbour(
        &mut self,
        snapshot: &Snapshot,
        neighbour: LocationId,
        alignment: &Alignment,
    ) -> bool {
        let just_left = self.left_location.is_some_and(|(left, frame)| {
            left == neighbour && self.frame_index - frame <= NO_RETURN_FRAMES
        });
        !just_left
            && self.cache.grid(&self.map, neighbour).is_some_and(|grid| {
                self.can_enter(&grid, &snapshot.grid, alignment.candidate_from_reference)
            })
    }
}

impl Mapper {
    /// The neighbours of the current location that the robot is nearer to than to its
    /// origin (by a margin, [`neighbour_margin`]), or within `max_edge_length` when the
    /// current location must be left; nearest first, with `current_from_neighbour`.
    fn neighbours_to_try(
        &self,
        tracking: Tracking,
        need_change: bool,
    ) -> Vec<(f64, LocationId, Pose2)> {
        let location_from_base = tracking.location_from_base;
        let own_distance = location_from_base.translation_norm();
        let mut candidates: Vec<(f64, LocationId, Pose2)> = self
            .map
            .neighbours(tracking.current)
            .iter()
            .map(|(neighbour, current_from_neighbour)| {
                let distance = current_from_neighbour.distance_to(&location_from_base);
                (distance, *neighbour, *current_from_neighbour)
            })
            .filter(|(distance, neighbour, _)| {
                *distance + neighbour_margin(*neighbour, tracking.current) < own_distance
                    || (need_change && *distance <= self.config.topomap.max_edge_length)
            })
            .collect();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        candidates
    }
}

/// How much nearer to a neighbour's origin than to the current one's the robot must be to
/// move there: hysteresis keeps the robot from flipping between two locations that lie close
/// together, and favours the older of two copies of a place.
fn neighbour_margin(neighbour: LocationId, current: LocationId) -> f64 {
    if neighbour < current {
        OLDER_NEIGHBOUR_MARGIN
    } else {
        NEWER_NEIGHBOUR_MARGIN
    }
}
