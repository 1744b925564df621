//! Figures of a mapping run on a log with reference poses, as the core issue defines them
//! (and as `shared/tools/check_log_run.py` recomputes them from the exported files):
//!
//! - `components`: connected components of the graph;
//! - `false_edges`: edges whose `u_from_v` differs from the reference relative pose of the two
//!   locations' creation frames by more than 1.0 m or 10°; beside them the worst heading
//!   error and the edges off by more than 6° (`edges_over_6_deg`), the tail that false
//!   edges come from, less subject to chance than the count over 10°;
//! - `localized_fraction`: frames whose estimate (reference pose of the current location's
//!   creation frame ∘ `location_from_base`) lies within 1.0 m of the frame's reference pose;
//! - `revisit_reuse`: of the frames within 1 m of an earlier frame at least 10 m of path
//!   before, the share whose current location was created at least 10 m of path before;
//! - `edge_nees_median` and `edges_within_chi_square_99`: how well the edges' covariances
//!   describe their errors. The normalised estimation error squared of an edge,
//!   `eᵀ Σ⁻¹ e` with `e` its error against the reference, follows a chi-square distribution
//!   of 3 degrees of freedom when `Σ` is right: median 2.37, and 99 % of the edges within
//!   11.34. Much larger figures mean overconfident covariances (the cycle test would refuse
//!   correct loops), much smaller ones loose covariances (it would admit wrong ones).

use prism_topomap::graph::TopoMap;
use prism_topomap::pose::{Pose2, wrap_angle};
use prism_topomap::uncertainty::CHI_SQUARE_3_99;
use serde::Serialize;

const FALSE_EDGE_DISTANCE: f64 = 1.0;
const FALSE_EDGE_ANGLE_DEGREES: f64 = 10.0;
const TAIL_EDGE_ANGLE_DEGREES: f64 = 6.0;
const LOCALIZED_DISTANCE: f64 = 1.0;
const REVISIT_DISTANCE: f64 = 1.0;
/// Travel after which a return to a place counts as a revisit, metres.
pub const REVISIT_PATH: f64 = 10.0;

/// One frame of a run as exported to `frames.csv`.
#[derive(Clone, Copy, Debug)]
pub struct FrameRecord {
    /// Stamp, seconds.
    pub stamp: f64,
    /// Current location after the update.
    pub location: Option<usize>,
    /// Robot pose in it.
    pub location_from_base: Pose2,
}

/// The quality figures of a run.
#[derive(Clone, Debug, Serialize)]
pub struct LogMetrics {
    /// Frames of the log.
    pub frames: usize,
    /// Locations in the map.
    pub locations: usize,
    /// Edges in the map.
    pub edges: usize,
    /// Connected components.
    pub components: usize,
    /// Edges off the reference by more than 1 m or 10°.
    pub false_edges: usize,
    /// Largest edge translation error, metres.
    pub worst_edge_error_m: f64,
    /// Largest edge heading error, degrees.
    pub worst_edge_heading_deg: f64,
    /// Edges off the reference by more than 6° of heading.
    pub edges_over_6_deg: usize,
    /// Share of frames localized within 1 m.
    pub localized_fraction: f64,
    /// Share of revisiting frames attached to an old location.
    pub revisit_reuse: f64,
    /// Number of revisiting frames.
    pub revisits: usize,
    /// Median normalised estimation error squared of the edges (module doc).
    pub edge_nees_median: f64,
    /// Share of edges whose NEES lies within the 99 % chi-square bound.
    pub edges_within_chi_square_99: f64,
}

/// The reference path travelled up to each frame, metres.
pub fn travelled_path(reference: &[Pose2]) -> Vec<f64> {
    let mut path = vec![0.0; reference.len()];
    for k in 1..reference.len() {
        path[k] = path[k - 1] + reference[k].distance_to(&reference[k - 1]);
    }
    path
}

/// True when frame `index` lies within 1 m of a frame at least 10 m of `path` before it.
pub fn is_revisit(path: &[f64], reference: &[Pose2], index: usize) -> bool {
    (0..index)
        .take_while(|k| path[index] - path[*k] >= REVISIT_PATH)
        .any(|k| reference[k].distance_to(&reference[index]) <= REVISIT_DISTANCE)
}

/// Computes the figures; `reference[k]` is the reference pose of frame `k`.
pub fn log_metrics(map: &TopoMap, frames: &[FrameRecord], reference: &[Pose2]) -> LogMetrics {
    let creation = |id: usize| map.location(id).map(|l| l.created_at_frame as usize);
    let mut false_edges = 0;
    let mut worst = 0.0f64;
    let mut worst_heading = 0.0f64;
    let mut edges_over_6_deg = 0;
    let edges = map.edges();
    let mut nees = Vec::with_capacity(edges.len());
    for edge in &edges {
        let (Some(fu), Some(fv)) = (creation(edge.u), creation(edge.v)) else {
            continue;
        };
        let truth = reference[fu].between(&reference[fv]);
        let error = truth.distance_to(&edge.u_from_v);
        let angle = truth.angle_to(&edge.u_from_v);
        nees.push(edge.covariance.mahalanobis_squared([
            edge.u_from_v.x - truth.x,
            edge.u_from_v.y - truth.y,
            wrap_angle(edge.u_from_v.theta - truth.theta),
        ]));
        worst = worst.max(error);
        worst_heading = worst_heading.max(angle.to_degrees());
        edges_over_6_deg += usize::from(angle > TAIL_EDGE_ANGLE_DEGREES.to_radians());
        if error > FALSE_EDGE_DISTANCE || angle > FALSE_EDGE_ANGLE_DEGREES.to_radians() {
            false_edges += 1;
        }
    }
    let mut localized = 0;
    for (index, record) in frames.iter().enumerate() {
        let Some(created) = record.location.and_then(creation) else {
            continue;
        };
        let estimate = reference[created] * record.location_from_base;
        if estimate.distance_to(&reference[index]) <= LOCALIZED_DISTANCE {
            localized += 1;
        }
    }
    let path = travelled_path(reference);
    let (mut revisits, mut reused) = (0, 0);
    for (index, record) in frames.iter().enumerate() {
        if !is_revisit(&path, reference, index) {
            continue;
        }
        revisits += 1;
        if let Some(created) = record.location.and_then(creation)
            && path[index] - path[created] >= REVISIT_PATH
        {
            reused += 1;
        }
    }
    LogMetrics {
        frames: frames.len(),
        locations: map.len(),
        edges: edges.len(),
        components: map.components(),
        false_edges,
        worst_edge_error_m: worst,
        worst_edge_heading_deg: worst_heading,
        edges_over_6_deg,
        localized_fraction: localized as f64 / frames.len().max(1) as f64,
        revisit_reuse: reused as f64 / revisits.max(1) as f64,
        revisits,
        edge_nees_median: median(&mut nees),
        edges_within_chi_square_99: nees.iter().filter(|n| **n <= CHI_SQUARE_3_99).count() as f64
            / nees.len().max(1) as f64,
    }
}

/// How well a run placed the robot in a map made by another run (`localize`): each frame's
/// estimate is the reference pose that the current location recorded at its creation
/// (`Location::truth`, kept in the map file) composed with `location_from_base`, against
/// the frame's own reference pose. A frame placed nowhere counts as a miss.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LocalizationAccuracy {
    /// Frames of the run.
    pub frames: usize,
    /// Frames placed in a location that has a reference pose.
    pub placed: usize,
    /// Share of all frames placed within 1 m of their reference position.
    pub within_1m: f64,
    /// Median position error of the placed frames, metres (0 when none).
    pub median_error_m: f64,
}

/// [`LocalizationAccuracy`] of a run in `map`; `None` when no location of the map has a
/// reference pose (a map made from a log without one).
pub fn localization_accuracy(
    map: &TopoMap,
    frames: &[FrameRecord],
    reference: &[Pose2],
) -> Option<LocalizationAccuracy> {
    if map.locations().iter().all(|l| l.truth.is_none()) {
        return None;
    }
    let mut errors: Vec<f64> = frames
        .iter()
        .zip(reference)
        .filter_map(|(record, truth)| {
            let origin = map.location(record.location?)?.truth?;
            Some((origin * record.location_from_base).distance_to(truth))
        })
        .collect();
    let within = errors.iter().filter(|e| **e <= LOCALIZED_DISTANCE).count();
    Some(LocalizationAccuracy {
        frames: frames.len(),
        placed: errors.len(),
        within_1m: within as f64 / frames.len().max(1) as f64,
        median_error_m: median(&mut errors),
    })
}

/// The median of `values` (0 when empty); infinite values sort last.
fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(|a, b| a.total_cmp(b));
    values[values.len() / 2]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use prism_topomap::graph::Location;
    use prism_topomap::grid::{GridGeometry, LocalGrid, PackedGrid};

    /// An empty location made at `frame`, for tests that need the graph only.
    pub(crate) fn location_at(frame: u64) -> Location {
        Location {
            grid: PackedGrid::pack(&LocalGrid::unknown(GridGeometry::new(0.1, 1.0))),
            descriptor: vec![0.0; 4],
            odom_from_location: Pose2::IDENTITY,
            odometer_at_creation: 0.0,
            created_at_frame: frame,
            created_at_stamp: frame as f64,
            truth: None,
        }
    }

    #[test]
    fn edges_are_judged_by_translation_and_heading() {
        // Frames 0, 1, 2, 3 on a straight line, 2 m apart; one location per frame.
        let reference: Vec<Pose2> = (0..4)
            .map(|k| Pose2::new(2.0 * k as f64, 0.0, 0.0))
            .collect();
        let mut map = TopoMap::new();
        let ids: Vec<_> = (0..4).map(|k| map.add_location(location_at(k))).collect();
        let exact = Pose2::new(2.0, 0.0, 0.0);
        map.add_edge(ids[0], ids[1], exact);
        map.add_edge(ids[1], ids[2], Pose2::new(2.0, 0.0, 7f64.to_radians()));
        map.add_edge(ids[2], ids[3], Pose2::new(2.0, 0.0, -12f64.to_radians()));
        map.add_edge(ids[0], ids[3], Pose2::new(7.5, 0.0, 0.0));
        let frames: Vec<FrameRecord> = (0..4)
            .map(|k| FrameRecord {
                stamp: k as f64,
                location: Some(k),
                location_from_base: Pose2::IDENTITY,
            })
            .collect();
        let figures = log_metrics(&map, &frames, &reference);
        assert_eq!(figures.components, 1);
        // 12° off and 1.5 m off are false; 7° is only in the tail.
        assert_eq!(figures.false_edges, 2);
        assert_eq!(figures.edges_over_6_deg, 2);
        assert!((figures.worst_edge_heading_deg - 12.0).abs() < 1e-9);
        assert!((figures.worst_edge_error_m - 1.5).abs() < 1e-9);
        assert_eq!(figures.localized_fraction, 1.0);
    }

    #[test]
    fn localization_is_judged_by_the_locations_reference_poses() {
        let mut map = TopoMap::new();
        assert!(localization_accuracy(&map, &[], &[]).is_none());
        let id = map.add_location(Location {
            truth: Some(Pose2::new(10.0, 0.0, std::f64::consts::FRAC_PI_2)),
            ..location_at(0)
        });
        let frame = |location, y: f64| FrameRecord {
            stamp: 0.0,
            location,
            location_from_base: Pose2::new(0.0, y, 0.0),
        };
        // In the location turned by 90°, 2 m along its y axis lies 2 m behind it in x.
        // Errors 0, 0.5 and 1.5 m, and a frame placed nowhere.
        let frames = [
            frame(Some(id), 2.0),
            frame(Some(id), 2.5),
            frame(Some(id), 3.5),
            frame(None, 0.0),
        ];
        let reference = [Pose2::new(8.0, 0.0, 0.0); 4];
        let accuracy = localization_accuracy(&map, &frames, &reference).unwrap();
        assert_eq!((accuracy.frames, accuracy.placed), (4, 3));
        assert_eq!(accuracy.within_1m, 0.5);
        assert!((accuracy.median_error_m - 0.5).abs() < 1e-9);
    }
}
