//! Why a revisit was not reused, and where each false edge came from (`eval-log --diagnose`).
//!
//! A revisit frame `f` (within 1 m of a frame at least 10 m of path before, as in
//! [`crate::metrics`]) is *reused* when its current location was created at least 10 m of
//! path before it. For every revisit frame that is not, the *right* old locations are those
//! created at least 10 m of path before `f` whose creation pose lies within `max_edge_length`
//! of `f`'s reference pose (the robot could be inside them), and a match of one is *correct*
//! when it is within 1 m and 10° of the reference relative pose `ref[c]⁻¹ · ref[f]`. The frame
//! then falls in the first category that holds:
//!
//! - `no_old_location_near`: no right old location exists;
//! - `no_localization`: no localization result was held at the frame;
//! - `a_not_retrieved`: no right old location among the candidates (place recognition's
//!   `top_k` and the graph's nearby locations);
//! - `b_no_pose`: retrieved, but scan matching found no pose for any of them
//!   (`b_no_pose_facing_away` when the robot is turned more than 90° from each of their
//!   creation headings);
//! - `b_wrong_pose`: matched, but no match is correct;
//! - `c_refused_<gate>`: a correct match refused by a gate of stage 3 (`path`, `drift`,
//!   `overlap`, `loop_thresholds`, `awaiting_confirmation`, `second_opinion`);
//! - `d_current_kept`: a correct match that stage 3 passed over for the current (newer)
//!   location, or did not reach because it took another one first.

use crate::metrics::{FrameRecord, REVISIT_PATH, is_revisit, travelled_path};
use prism_topomap::graph::{LocationId, TopoMap};
use prism_topomap::mapper::gates::Rejection;
use prism_topomap::mapper::{CandidateDecision, EdgeOrigin, Outcome};
use prism_topomap::{Mapper, Pose2};
use serde::Serialize;
use std::collections::BTreeMap;

const CORRECT_DISTANCE: f64 = 1.0;
const CORRECT_ANGLE_DEGREES: f64 = 10.0;
/// A robot turned more than this from a location's creation heading faces away from what a
/// 180° scan saw there, radians.
const FACING_AWAY: f64 = std::f64::consts::FRAC_PI_2;

/// What the mapper tried at one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameTrace {
    /// Candidates of the localization held at the frame (retrieved and graph-nearby).
    pub retrieved: Option<Vec<LocationId>>,
    /// Their matches (location, pose carried to this frame).
    pub matched: Vec<(LocationId, Pose2)>,
    /// Stage 3's decisions.
    pub decisions: Vec<CandidateDecision>,
}

impl FrameTrace {
    /// What the mapper holds after its update of a frame with odometry `odom_from_base`.
    pub fn of(mapper: &Mapper, odom_from_base: Pose2) -> Self {
        let decisions = mapper.decisions().to_vec();
        let localization = mapper.frame_localization();
        let mut retrieved = localization.map(|l| l.retrieved.clone());
        let mut matched: Vec<(LocationId, Pose2)> = localization
            .map(|l| {
                l.matched
                    .iter()
                    .map(|c| (c.location, l.location_from_base(c, odom_from_base)))
                    .collect()
            })
            .unwrap_or_default();
        // A switch drops the localization it used; its decisions still hold the candidates.
        if !decisions.is_empty() {
            let ids = retrieved.get_or_insert_with(Vec::new);
            for decision in &decisions {
                ids.push(decision.candidate.location);
                matched.push((decision.candidate.location, decision.location_from_base));
            }
        }
        Self {
            retrieved,
            matched,
            decisions,
        }
    }
}

/// A false edge and what made it.
#[derive(Clone, Debug, Serialize)]
pub struct FalseEdge {
    /// The two locations.
    pub u: LocationId,
    /// Second location.
    pub v: LocationId,
    /// The stage that added it (`Odometry`, `Localized`, `Shortcut`, `LoopClosure`).
    pub kind: String,
    /// Frame that added it.
    pub frame: u64,
    /// Translation error, metres.
    pub error_m: f64,
    /// Heading error, degrees.
    pub error_deg: f64,
    /// The edge's own standard deviations (its covariance's largest translation one, metres,
    /// and its heading one, degrees): an error of a few of them is the uncertainty model's
    /// honest tail, one of many an overconfident match.
    pub sigma_m: f64,
    /// Heading standard deviation of the edge, degrees.
    pub sigma_deg: f64,
    /// The match it was taken from, when stage 3 took it: score, strict agreement,
    /// inliers, ambiguity.
    pub scores: Option<[f64; 4]>,
}

/// The breakdown of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Diagnosis {
    /// Revisit frames.
    pub revisits: usize,
    /// Revisit frames not reused.
    pub not_reused: usize,
    /// Not reused frames per category (module doc).
    pub categories: BTreeMap<String, usize>,
    /// Revisit frames (reused or not) with a right old location among the candidates, over
    /// those with a localization and a right old location.
    pub retrieved_share: f64,
    /// Every false edge.
    pub false_edges: Vec<FalseEdge>,
}

/// Classifies the run's unreused revisit frames and its false edges.
pub fn diagnose(
    map: &TopoMap,
    origins: &[EdgeOrigin],
    frames: &[FrameRecord],
    traces: &[FrameTrace],
    reference: &[Pose2],
    max_edge_length: f64,
) -> Diagnosis {
    let creation = |id: LocationId| map.location(id).map(|l| l.created_at_frame as usize);
    let path = travelled_path(reference);
    let mut diagnosis = Diagnosis::default();
    let (mut with_candidates, mut retrieved_right) = (0usize, 0usize);
    for (index, record) in frames.iter().enumerate() {
        if !is_revisit(&path, reference, index) {
            continue;
        }
        diagnosis.revisits += 1;
        let right: Vec<LocationId> = (0..map.len())
            .filter(|&id| {
                creation(id).is_some_and(|c| {
                    path[index] - path[c] >= REVISIT_PATH
                        && reference[c].distance_to(&reference[index]) <= max_edge_length
                })
            })
            .collect();
        let trace = traces.get(index).cloned().unwrap_or_default();
        if let Some(retrieved) = &trace.retrieved
            && !right.is_empty()
        {
            with_candidates += 1;
            retrieved_right += usize::from(retrieved.iter().any(|id| right.contains(id)));
        }
        let reused = record
            .location
            .and_then(creation)
            .is_some_and(|c| path[index] - path[c] >= REVISIT_PATH);
        if reused {
            continue;
        }
        diagnosis.not_reused += 1;
        let correct = |id: LocationId, pose: &Pose2| {
            creation(id).is_some_and(|c| {
                let truth = reference[c].between(&reference[index]);
                truth.distance_to(pose) <= CORRECT_DISTANCE
                    && truth.angle_to(pose) <= CORRECT_ANGLE_DEGREES.to_radians()
            })
        };
        let heading_to =
            |id: LocationId| creation(id).map(|c| reference[c].angle_to(&reference[index]));
        let category = categorize(&right, &trace, correct, heading_to);
        tracing::debug!(
            "revisit frame {index} not reused: {category} (right old locations {right:?}, candidates {:?})",
            trace.retrieved.as_deref().unwrap_or_default()
        );
        *diagnosis.categories.entry(category).or_default() += 1;
    }
    diagnosis.retrieved_share = retrieved_right as f64 / with_candidates.max(1) as f64;
    diagnosis.false_edges = false_edges(map, origins, traces, reference);
    diagnosis
}

fn categorize(
    right: &[LocationId],
    trace: &FrameTrace,
    correct: impl Fn(LocationId, &Pose2) -> bool,
    heading_to: impl Fn(LocationId) -> Option<f64>,
) -> String {
    let Some(retrieved) = &trace.retrieved else {
        return if right.is_empty() {
            "no_old_location_near".into()
        } else {
            "no_localization".into()
        };
    };
    if right.is_empty() {
        return "no_old_location_near".into();
    }
    if !retrieved.iter().any(|id| right.contains(id)) {
        return "a_not_retrieved".into();
    }
    let matched: Vec<&(LocationId, Pose2)> = trace
        .matched
        .iter()
        .filter(|(id, _)| right.contains(id))
        .collect();
    if matched.is_empty() {
        let facing_away = retrieved
            .iter()
            .filter(|id| right.contains(id))
            .all(|id| heading_to(*id).is_some_and(|angle| angle > FACING_AWAY));
        return if facing_away {
            "b_no_pose_facing_away".into()
        } else {
            "b_no_pose".into()
        };
    }
    if !matched.iter().any(|(id, pose)| correct(*id, pose)) {
        return "b_wrong_pose".into();
    }
    let decided = trace.decisions.iter().find(|d| {
        right.contains(&d.candidate.location)
            && correct(d.candidate.location, &d.location_from_base)
    });
    match decided.map(|d| d.outcome) {
        Some(Outcome::Rejected(Rejection::PathDisagrees { .. })) => "c_refused_path",
        Some(Outcome::Rejected(_)) => "c_refused_drift",
        Some(Outcome::DoesNotFit) => "c_refused_overlap",
        Some(Outcome::BelowLoopThresholds) => "c_refused_loop_thresholds",
        Some(Outcome::AwaitingConfirmation) => "c_refused_awaiting_confirmation",
        Some(Outcome::NoSecondOpinion) => "c_refused_second_opinion",
        Some(Outcome::CurrentKept) | None => "d_current_kept",
        Some(Outcome::Taken) => "taken_then_left",
    }
    .into()
}

fn false_edges(
    map: &TopoMap,
    origins: &[EdgeOrigin],
    traces: &[FrameTrace],
    reference: &[Pose2],
) -> Vec<FalseEdge> {
    let mut found = Vec::new();
    for origin in origins {
        let (Some(u), Some(v), Some(edge)) = (
            map.location(origin.u),
            map.location(origin.v),
            map.uncertain_edge(origin.u, origin.v),
        ) else {
            continue;
        };
        let stored = edge.pose;
        let truth =
            reference[u.created_at_frame as usize].between(&reference[v.created_at_frame as usize]);
        let (error_m, error_deg) = (
            truth.distance_to(&stored),
            truth.angle_to(&stored).to_degrees(),
        );
        if error_m <= CORRECT_DISTANCE && error_deg <= CORRECT_ANGLE_DEGREES {
            continue;
        }
        let scores = traces.get(origin.frame as usize).and_then(|trace| {
            trace
                .decisions
                .iter()
                .find(|d| d.outcome == Outcome::Taken)
                .map(|d| {
                    let c = d.candidate;
                    [c.score, c.strict_agreement, c.inliers as f64, c.ambiguity]
                })
        });
        found.push(FalseEdge {
            u: origin.u,
            v: origin.v,
            kind: format!("{:?}", origin.kind),
            frame: origin.frame,
            error_m,
            error_deg,
            sigma_m: edge.covariance.position_std_max(),
            sigma_deg: edge.covariance.heading_std().to_degrees(),
            scores,
        });
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::tests::location_at;
    use prism_topomap::mapper::EdgeKind;
    use prism_topomap::uncertainty::{Covariance, UncertainPose};

    #[test]
    fn a_false_edge_reports_its_error_and_its_own_standard_deviations() {
        let mut map = TopoMap::new();
        let ids: Vec<_> = (0..3).map(|f| map.add_location(location_at(f))).collect();
        let reference = [
            Pose2::IDENTITY,
            Pose2::new(2.0, 0.0, 0.0),
            Pose2::new(4.0, 0.0, 0.0),
        ];
        // 0–1 is 12° off at a heading σ of 4°; 1–2 is right.
        let turned = UncertainPose::new(
            Pose2::new(2.0, 0.0, 12f64.to_radians()),
            Covariance::diagonal(0.1, 0.2, 4f64.to_radians()),
        );
        let right = UncertainPose::new(
            Pose2::new(2.0, 0.05, 0.0),
            Covariance::diagonal(0.1, 0.1, 0.02),
        );
        assert!(map.add_uncertain_edge(ids[0], ids[1], turned));
        assert!(map.add_uncertain_edge(ids[1], ids[2], right));
        let origin = |u, v| EdgeOrigin {
            u,
            v,
            kind: EdgeKind::Odometry,
            frame: v as u64,
        };
        let origins = [origin(ids[0], ids[1]), origin(ids[1], ids[2])];
        let found = false_edges(&map, &origins, &[], &reference);
        assert_eq!(found.len(), 1);
        let edge = &found[0];
        assert_eq!((edge.u, edge.v, edge.kind.as_str()), (0, 1, "Odometry"));
        assert!((edge.error_deg - 12.0).abs() < 1e-9 && edge.error_m < 1e-9);
        assert!((edge.sigma_deg - 4.0).abs() < 1e-9);
        assert!((edge.sigma_m - 0.2).abs() < 1e-9);
    }
}
