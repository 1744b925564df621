//! Stage 4 of Sec. IV-A: add a location at the robot pose, linked to the previous one and to
//! the consistently localized ones, or, when the pose was last fixed by a match a frame or
//! two ago, at that verified frame, linked by its matched pose (`VerifiedFrame`), unless that
//! frame made the current location.

use super::*;

/// A new location is created at the last verified frame when that is at most this many
/// frames old.
const MAX_FRAMES_BACK: u64 = 2;

impl Mapper {
    /// Stage 4: a new location at the robot pose, linked to the current one by the odometry
    /// pose and to every consistently localized location by its matched pose.
    pub(super) fn add_location(
        &mut self,
        snapshot: &Snapshot,
        frame: &Frame,
        frame_index: u64,
        events: &mut Vec<Event>,
    ) {
        if let Some(verified) = self.verified_origin(frame_index) {
            if self.is_current_origin(&verified) {
                self.restart_at_own_origin(verified, snapshot);
            } else {
                self.add_location_at_verified(verified, snapshot, frame_index, events);
            }
            return;
        }
        let consistent = self.consistent_at_new_location(snapshot);
        let previous = self.corrected_odometry_link(snapshot);
        let (grid, previous) = match previous {
            Some((tracking, covariance)) => {
                let (grid, tracking) = self.fused_origin(snapshot, tracking);
                (grid, Some((tracking, covariance)))
            }
            None => ((*snapshot.grid).clone(), None),
        };
        let location = Location {
            grid: PackedGrid::pack(&grid),
            descriptor: snapshot.descriptor.clone(),
            odom_from_location: snapshot.odom_from_base,
            odometer_at_creation: self.odometer,
            created_at_frame: frame_index,
            created_at_stamp: snapshot.stamp,
            truth: frame.truth,
        };
        let id = self.map.add_location(location);
        self.index_location(id, &snapshot.descriptor, &grid);
        let mut linked = Vec::new();
        if let Some((tracking, covariance)) = previous {
            let current_from_new = UncertainPose::new(tracking.location_from_base, covariance);
            self.link(tracking.current, id, current_from_new, EdgeKind::Odometry);
            linked.push(tracking.current);
        }
        for (location, location_from_base) in consistent {
            let new_from_location = location_from_base.inverse();
            if self.link(id, location, new_from_location, EdgeKind::Localized) {
                linked.push(location);
            }
        }
        tracing::debug!("frame {frame_index}: new location {id} linked to {linked:?}");
        if previous.is_none() {
            events.push(Event::Initialized(id));
        }
        events.push(Event::NewLocation {
            location: id,
            linked,
        });
        self.place_robot(id, Pose2::IDENTITY, snapshot.stamp, Arrival::NewLocation);
    }

    /// The localized locations that a new location at the robot pose links to: those that the
    /// graph finds consistent ([`gates::judge`]) and a second opinion confirms, with the pose
    /// of the second opinion.
    fn consistent_at_new_location(
        &mut self,
        snapshot: &Snapshot,
    ) -> Vec<(LocationId, UncertainPose)> {
        let (Some(tracking), Some(localization)) =
            (self.tracking, self.fresh_localization(snapshot.stamp))
        else {
            return Vec::new();
        };
        let robot = self.robot_state(snapshot, tracking);
        let consistent: Vec<(LocationId, UncertainPose, bool)> = localization
            .matched
            .iter()
            .map(|c| {
                let pose = self.carried_forward(localization, c, snapshot);
                (c.location, pose, c.along_prediction)
            })
            .filter(|(location, location_from_base, _)| {
                let topomap = &self.config.topomap;
                gates::judge(&self.map, &robot, *location, *location_from_base, topomap)
                    == Verdict::Consistent
            })
            .collect();
        consistent
            .into_iter()
            .filter_map(|(location, location_from_base, along_prediction)| {
                let base = location_from_base.pose;
                let pose = self.second_opinion(snapshot, location, base, along_prediction)?;
                Some((
                    location,
                    UncertainPose {
                        pose,
                        ..location_from_base
                    },
                ))
            })
            .collect()
    }

    /// The tracked pose for the odometry link to a new location at the robot, with its
    /// covariance: the link is only as good as the pose in the current location, so it is
    /// matched against that location once more. `None` when the robot is not tracked.
    fn corrected_odometry_link(&mut self, snapshot: &Snapshot) -> Option<(Tracking, Covariance)> {
        let tracking = self.tracking?;
        let covariance = self.tracked_covariance();
        let repeat = stay::FailedStayMatch {
            frame: self.frame_index,
            location: tracking.current,
            guess: tracking.location_from_base,
            jump: self.tracking_jump(),
        };
        // The stay test's match of this scan with the same inputs found no pose.
        let alignment = if self.failed_stay_match == Some(repeat) {
            None
        } else {
            self.match_tracked(
                &snapshot.grid,
                tracking.current,
                tracking.location_from_base,
            )
        };
        Some(match alignment {
            Some(alignment) => (
                Tracking {
                    location_from_base: alignment.candidate_from_reference,
                    ..tracking
                },
                alignment.uncertain_pose().covariance,
            ),
            None => (tracking, covariance),
        })
    }

    /// The new location's grid: the creation scan completed by the recent scans
    /// ([`RecentScans::fuse_into`]), and the odometry link's pose checked once more by
    /// matching that whole grid, which overlaps the current location more than the scan
    /// alone, against the current location ([`Self::match_tracked`]). A correction is
    /// fused again at the corrected pose.
    fn fused_origin(&mut self, snapshot: &Snapshot, tracking: Tracking) -> (LocalGrid, Tracking) {
        let max_distance = self.config.topomap.max_edge_length;
        let fuse = |mapper: &Self, current_from_new: Pose2| {
            mapper.recent_scans.fuse_into(
                &snapshot.grid,
                &mapper.map,
                tracking.current,
                current_from_new,
                max_distance,
            )
        };
        let grid = fuse(self, tracking.location_from_base);
        let corrected = self
            .match_tracked(&grid, tracking.current, tracking.location_from_base)
            .map(|alignment| alignment.candidate_from_reference)
            .filter(|pose| *pose != tracking.location_from_base);
        match corrected {
            Some(current_from_new) => {
                tracing::debug!(
                    "frame {}: odometry link corrected by the fused grid by {:?}",
                    self.frame_index - 1,
                    tracking.location_from_base.between(&current_from_new)
                );
                let tracking = Tracking {
                    location_from_base: current_from_new,
                    ..tracking
                };
                (fuse(self, current_from_new), tracking)
            }
            None => (grid, tracking),
        }
    }

    /// The last verified frame, if the robot is still in its location and it is at most
    /// [`MAX_FRAMES_BACK`] frames old ([`VerifiedFrame`]).
    fn verified_origin(&self, frame_index: u64) -> Option<VerifiedFrame> {
        let tracking = self.tracking?;
        self.last_verified.clone().filter(|v| {
            v.location == tracking.current
                && v.frame_index < frame_index
                && frame_index - v.frame_index <= MAX_FRAMES_BACK
        })
    }

    /// True when `verified` is the frame that made the current location (the robot left it
    /// at the next frame, before any match fixed the pose there again).
    fn is_current_origin(&self, verified: &VerifiedFrame) -> bool {
        verified.location_from_base == Pose2::IDENTITY
            && self
                .map
                .location(verified.location)
                .is_some_and(|l| l.created_at_frame == verified.frame_index)
    }

    /// Stage 4 when the last verified frame is the current location's own origin: a new
    /// location there would be a copy of the current one (the same scans at the same pose,
    /// linked by the identity), so the robot stays, its pose the dead reckoning since the
    /// origin, and the unverified clock restarts as it does for a new location at a verified
    /// frame ([`Arrival::NewAtVerifiedFrame`]). The next frame that no match fixes leaves it.
    fn restart_at_own_origin(&mut self, verified: VerifiedFrame, snapshot: &Snapshot) {
        let Some(tracking) = self.tracking else {
            return;
        };
        tracing::debug!(
            "frame {}: staying in {}: the last verified frame is its origin",
            self.frame_index - 1,
            tracking.current
        );
        self.place_robot(
            tracking.current,
            tracking.location_from_base,
            snapshot.stamp,
            Arrival::NewAtVerifiedFrame {
                odometer: verified.odometer,
                stamp: verified.snapshot.stamp,
            },
        );
    }

    /// Stage 4 at the last verified frame: the new location is that frame's scan (completed
    /// by the recent scans), linked to the current location by that frame's matched pose; the
    /// robot's pose in it is the dead reckoning since. Localized links, which hold the current
    /// frame's pose, are left to later matches.
    fn add_location_at_verified(
        &mut self,
        verified: VerifiedFrame,
        snapshot: &Snapshot,
        frame_index: u64,
        events: &mut Vec<Event>,
    ) {
        let Some(tracking) = self.tracking else {
            return;
        };
        let current_from_new = verified.location_from_base;
        let grid = self.recent_scans.fuse_into(
            &verified.snapshot.grid,
            &self.map,
            tracking.current,
            current_from_new,
            self.config.topomap.max_edge_length,
        );
        let origin = &verified.snapshot;
        let id = self.map.add_location(Location {
            grid: PackedGrid::pack(&grid),
            descriptor: origin.descriptor.clone(),
            odom_from_location: origin.odom_from_base,
            odometer_at_creation: verified.odometer,
            created_at_frame: verified.frame_index,
            created_at_stamp: origin.stamp,
            truth: verified.truth,
        });
        self.index_location(id, &origin.descriptor, &grid);
        let current_from_new_uncertain = UncertainPose::new(current_from_new, verified.covariance);
        self.link(
            tracking.current,
            id,
            current_from_new_uncertain,
            EdgeKind::Odometry,
        );
        tracing::debug!(
            "frame {frame_index}: new location {id} at frame {} linked to [{}]",
            verified.frame_index,
            tracking.current
        );
        events.push(Event::NewLocation {
            location: id,
            linked: vec![tracking.current],
        });
        self.place_robot(
            id,
            current_from_new.inverse() * tracking.location_from_base,
            snapshot.stamp,
            Arrival::NewAtVerifiedFrame {
                odometer: verified.odometer,
                stamp: verified.snapshot.stamp,
            },
        );
    }

    /// Adds the edge `(u, v)` measured as `u_from_v`: a loop closure that closes a cycle
    /// first shares its heading error along it, and a measurement of an edge that exists
    /// re-measures it instead. Returns whether a new edge was added.
    pub(super) fn link(
        &mut self,
        u: LocationId,
        v: LocationId,
        u_from_v: UncertainPose,
        kind: EdgeKind,
    ) -> bool {
        // The two grids' origins are each known only to a match's precision.
        let u_from_v = UncertainPose {
            covariance: u_from_v.covariance.plus(&MATCH_COVARIANCE_FLOOR),
            ..u_from_v
        };
        if kind == EdgeKind::LoopClosure && self.map.edge(u, v).is_none() {
            self.share_cycle_heading_error(u, v, &u_from_v);
        }
        let added = self.map.add_uncertain_edge(u, v, u_from_v);
        if added {
            tracing::debug!(
                "frame {}: edge {u}–{v} ({kind:?}), u_from_v {:?} (σ {:.2} m, {:.3} rad)",
                self.frame_index.saturating_sub(1),
                u_from_v.pose,
                u_from_v.covariance.position_std_max(),
                u_from_v.covariance.heading_std(),
            );
            self.edge_origins.push(EdgeOrigin {
                u,
                v,
                kind,
                frame: self.frame_index.saturating_sub(1),
            });
        } else {
            self.refine_edge(u, v, u_from_v, kind);
        }
        added
    }

    /// A match of an edge that exists already re-measures it: the edge is updated when the
    /// match knows it better and agrees with it ([`TopoMap::refine_edge`]). An odometry link
    /// made after a pause holds the dead reckoning's drift, which a later match of the robot
    /// in both locations can correct.
    fn refine_edge(
        &mut self,
        u: LocationId,
        v: LocationId,
        u_from_v: UncertainPose,
        kind: EdgeKind,
    ) {
        let before = self.map.uncertain_edge(u, v);
        if let (Some(before), Some(after)) = (before, self.map.refine_edge(u, v, u_from_v)) {
            self.stats.edges_refined += 1;
            tracing::debug!(
                "frame {}: edge {u}–{v} refined by a {kind:?} match: {:?} (σ {:.3} rad) → {:?} (σ {:.3} rad)",
                self.frame_index.saturating_sub(1),
                before.pose,
                before.covariance.heading_std(),
                after.pose,
                after.covariance.heading_std(),
            );
        }
    }

    /// A loop closure between two locations the graph connects already closes a cycle: the
    /// cycle's heading error goes to the path's edges by their heading uncertainty
    /// ([`TopoMap::share_cycle_heading_error`]), above all to a link that dead reckoning made
    /// through a turn or a pause.
    fn share_cycle_heading_error(
        &mut self,
        u: LocationId,
        v: LocationId,
        u_from_v: &UncertainPose,
    ) {
        if let Some(innovation) =
            self.map
                .share_cycle_heading_error(u, v, u_from_v, CYCLE_SEARCH_LIMIT)
        {
            self.stats.cycle_heading_updates += 1;
            tracing::debug!(
                "frame {}: loop closure {u}–{v} shared its cycle's heading error of {innovation:.4} rad",
                self.frame_index.saturating_sub(1),
            );
        }
    }
}
