//! Localization (Sec. IV-B): the descriptor of a frame snapshot is looked up in the index, and
//! each of the `top_k` retrieved locations is verified by global (ORB) scan matching, which
//! also gives the robot's pose in it.
//!
//! The localizer works on an immutable [`Snapshot`] of one frame (the authors' code shares a
//! grid that is being rewritten, `docs/reference-differences.md#localization-snapshots`). A
//! result carries the snapshot's odometry pose, so it stays usable after the robot has moved
//! on: `location_from_base_now = location_from_snapshot ·
//! (odom_from_snapshot⁻¹ · odom_from_base_now)`.

use super::location_features::FeatureCache;
use crate::graph::{LocationId, TopoMap};
use crate::grid::LocalGrid;
use crate::matching::{Alignment, PoseRegion, ScanMatcher};
use crate::place::FlatIndex;
use crate::pose::Pose2;
use crate::uncertainty::Covariance;
use std::sync::Arc;

/// What the localizer sees of one frame.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Stamp of the frame, seconds.
    pub stamp: f64,
    /// Odometry pose at the frame.
    pub odom_from_base: Pose2,
    /// Odometer at the frame, metres.
    pub odometer: f64,
    /// The frame's grid.
    pub grid: Arc<LocalGrid>,
    /// The frame's place descriptor.
    pub descriptor: Vec<f32>,
}

/// A retrieved location confirmed by scan matching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalizedCandidate {
    /// The location.
    pub location: LocationId,
    /// The robot at the snapshot, in the location's frame.
    pub location_from_snapshot: Pose2,
    /// Fitness of the match.
    pub score: f64,
    /// Inliers of the match.
    pub inliers: usize,
    /// Share of walls within one cell of the location's walls.
    pub strict_agreement: f64,
    /// How nearly a distinctly different pose fits as well (`Alignment::ambiguity`).
    pub ambiguity: f64,
    /// How evenly the walls constrain the translation (`Alignment::constraint`).
    pub constraint: f64,
    /// Covariance of `location_from_snapshot` (`Alignment::uncertain_pose`).
    pub covariance: Covariance,
    /// Found by matching along a pose predicted by the graph (the along-edge matcher) rather
    /// than by place recognition and global (ORB) matching.
    pub along_prediction: bool,
}

impl LocalizedCandidate {
    /// The candidate that `alignment` (of the snapshot's grid against `location`) gives.
    pub fn of(location: LocationId, alignment: &Alignment, along_prediction: bool) -> Self {
        Self {
            location,
            location_from_snapshot: alignment.candidate_from_reference,
            score: alignment.score,
            inliers: alignment.inliers,
            strict_agreement: alignment.strict_agreement,
            ambiguity: alignment.ambiguity,
            constraint: alignment.constraint,
            covariance: alignment.uncertain_pose().covariance,
            along_prediction,
        }
    }
}

/// The result of one localization.
#[derive(Clone, Debug)]
pub struct Localization {
    /// Stamp of the snapshot.
    pub stamp: f64,
    /// Odometry pose at the snapshot.
    pub odom_from_snapshot: Pose2,
    /// Locations returned by the index, nearest first.
    pub retrieved: Vec<LocationId>,
    /// Retrieved locations that scan matching confirmed, best score first.
    pub matched: Vec<LocalizedCandidate>,
}

impl Localization {
    /// `location_from_base` now for a candidate, given the current odometry pose.
    pub fn location_from_base(
        &self,
        candidate: &LocalizedCandidate,
        odom_from_base: Pose2,
    ) -> Pose2 {
        candidate.location_from_snapshot * self.odom_from_snapshot.between(&odom_from_base)
    }
}

/// Retrieves `top_k` locations for the snapshot and verifies each by global scan matching,
/// searched within `region_of(location)` where that gives a region (the drift region of a
/// location of this run: [`super::gates::drift_region`]); the locations of `also` are
/// verified the same way (those near where a lost robot was last placed).
#[allow(clippy::too_many_arguments)]
pub fn localize(
    snapshot: &Snapshot,
    map: &TopoMap,
    index: &FlatIndex,
    matcher: &ScanMatcher,
    cache: &mut FeatureCache,
    top_k: usize,
    also: &[LocationId],
    region_of: &dyn Fn(LocationId) -> Option<PoseRegion>,
) -> Localization {
    let mut retrieved: Vec<LocationId> = index
        .search(&snapshot.descriptor, top_k)
        .into_iter()
        .map(|n| n.row)
        .filter(|row| *row < map.len())
        .collect();
    for location in also {
        if !retrieved.contains(location) && *location < map.len() {
            retrieved.push(*location);
        }
    }
    let mut matched = Vec::new();
    if !retrieved.is_empty() {
        let snapshot_features = matcher.features(&snapshot.grid);
        for location in &retrieved {
            let Some(grid) = cache.grid(map, *location) else {
                continue;
            };
            let features = cache.orb(map, *location, matcher);
            match matcher.align_features_in(
                &snapshot.grid,
                &snapshot_features,
                &grid,
                &features,
                region_of(*location),
            ) {
                Ok(alignment) => matched.push(LocalizedCandidate::of(*location, &alignment, false)),
                Err(failure) => tracing::trace!("candidate {location} rejected: {failure:?}"),
            }
        }
    }
    matched.sort_by(|a, b| b.score.total_cmp(&a.score));
    Localization {
        stamp: snapshot.stamp,
        odom_from_snapshot: snapshot.odom_from_base,
        retrieved,
        matched,
    }
}
