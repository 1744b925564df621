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
use super::recent_scans::SeenLately;
use crate::graph::{LocationId, TopoMap};
use crate::grid::{LocalGrid, PackedGrid};
use crate::matching::features::Features;
use crate::matching::{Alignment, Jump, PoseRegion, ScanMatcher};
use crate::place::FlatIndex;
use crate::pose::Pose2;
use crate::uncertainty::Covariance;
use std::sync::{Arc, OnceLock};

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
    /// Found from a pose predicted by the graph (by the along-edge matcher, or by global
    /// matching within the region the graph's error allows around it) rather than by place
    /// recognition.
    pub along_prediction: bool,
    /// Matched on what the robot saw over the last metres ([`SeenLately`]) rather than on the
    /// snapshot's scan alone. Such a match shares most of its scans with the next frames'
    /// and is no independent evidence of a loop.
    pub on_seen_lately: bool,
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
            on_seen_lately: false,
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

/// A location to verify: its grid and, when already computed, its features, with where to
/// search: a region for global matching, or a predicted pose for matching along it.
struct Candidate {
    location: LocationId,
    grid: Arc<CandidateGrid>,
    /// ORB features from the cache (global matching, and a nearby candidate's region match).
    orb: Option<Arc<Features>>,
    /// Corner features from the cache (a nearby candidate's match along its prediction).
    corners: Option<Arc<Features>>,
    search: Search,
}

/// A candidate's grid: the cache's unpacked grid, or the location's packed grid, unpacked at
/// its first use, so that a job run in the worker thread unpacks there.
enum CandidateGrid {
    Unpacked(Arc<LocalGrid>),
    Packed(PackedGrid, OnceLock<Arc<LocalGrid>>),
}

impl CandidateGrid {
    /// One grid a location, shared by its candidates (`grids` holds those taken so far): a
    /// grid the cache holds unpacked is taken from it, any other is unpacked by the job, off
    /// the update's thread. `None` for a location the map does not hold.
    fn shared(
        grids: &mut Vec<(LocationId, Arc<CandidateGrid>)>,
        cache: &mut FeatureCache,
        map: &TopoMap,
        location: LocationId,
    ) -> Option<Arc<CandidateGrid>> {
        if let Some((_, grid)) = grids.iter().find(|(id, _)| *id == location) {
            return Some(grid.clone());
        }
        let grid = match cache.unpacked(location) {
            Some(unpacked) => CandidateGrid::Unpacked(unpacked),
            None => CandidateGrid::Packed(map.location(location)?.grid.clone(), OnceLock::new()),
        };
        let grid = Arc::new(grid);
        grids.push((location, grid.clone()));
        Some(grid)
    }

    /// The unpacked grid.
    fn get(&self) -> &LocalGrid {
        match self {
            Self::Unpacked(grid) => grid,
            Self::Packed(packed, unpacked) => unpacked.get_or_init(|| Arc::new(packed.unpack())),
        }
    }
}

enum Search {
    Global(Option<PoseRegion>),
    /// Along the graph's prediction (the region's centre); globally within the region where
    /// that finds no pose.
    Along(PoseRegion),
}

/// One localization, with everything it reads taken at the snapshot's frame, so that it can
/// run in another thread while the map changes ([`LocalizationJob::run`]): the locations
/// that place recognition retrieved (`top_k`, plus `also`: those near where a lost robot was
/// last placed), each verified by global (ORB) matching within `region_of(location)` where
/// that gives a region (the drift region of a location of this run:
/// [`super::gates::drift_region`]), then the locations that the graph predicts near the
/// robot (`nearby`, with their predicted poses and the region the graph's error allows
/// around them), verified by the along-edge matcher on the snapshot's grid or, where that
/// finds no pose, on what the robot saw over the last metres (a location passed the other
/// way: [`SeenLately`]), and, where neither does, by global matching with consensus seeds
/// within the region ([`TopoMapConfig::nearby_consensus_seeds`]).
pub struct LocalizationJob {
    snapshot: Snapshot,
    retrieved: Vec<LocationId>,
    candidates: Vec<Candidate>,
    global_matcher: ScanMatcher,
    edge_matcher: ScanMatcher,
    /// The global matcher with consensus seeds, for the nearby locations that matching along
    /// their predictions does not place; `None`: not tried.
    seeded_matcher: Option<ScanMatcher>,
    /// The snapshot's ORB features: given when computed before the job (for retrieval by
    /// votes), else computed at the first global match.
    snapshot_features: OnceLock<Arc<Features>>,
    /// What the robot saw over the last metres ([`SeenLately`]), matched along the predicted
    /// pose of a nearby location where the snapshot's grid alone finds no pose.
    seen_lately: Option<Arc<SeenLately>>,
}

/// A finished [`LocalizationJob`]: the localization, the location features it computed (for
/// the cache), and its run time.
pub struct LocalizationOutcome {
    /// The result.
    pub localization: Localization,
    /// Features computed by the job: location, ORB (true) or corners (false), features.
    pub computed: Vec<(LocationId, bool, Arc<Features>)>,
    /// Time the job ran, seconds.
    pub seconds: f64,
}

/// The locations that place recognition retrieves for `snapshot` (its `top_k` nearest
/// descriptors), then those of `also` that it did not, each at most once and held by `map`.
fn retrieve(
    snapshot: &Snapshot,
    map: &TopoMap,
    index: &FlatIndex,
    top_k: usize,
    also: &[LocationId],
) -> Vec<LocationId> {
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
    retrieved
}

impl LocalizationJob {
    /// Prepares the localization of `snapshot` (see [`LocalizationJob`]).
    #[allow(clippy::too_many_arguments)]
    pub fn prepare(
        snapshot: &Snapshot,
        map: &TopoMap,
        index: &FlatIndex,
        matchers: (&ScanMatcher, &ScanMatcher),
        cache: &mut FeatureCache,
        top_k: usize,
        also: &[LocationId],
        region_of: &dyn Fn(LocationId) -> Option<PoseRegion>,
        nearby: &[(LocationId, PoseRegion)],
    ) -> Self {
        let retrieved = retrieve(snapshot, map, index, top_k, also);
        let mut grids: Vec<(LocationId, Arc<CandidateGrid>)> = Vec::new();
        let mut grid_of = |cache: &mut FeatureCache, location| {
            CandidateGrid::shared(&mut grids, cache, map, location)
        };
        let mut candidates = Vec::new();
        for &location in &retrieved {
            if let Some(grid) = grid_of(cache, location) {
                candidates.push(Candidate {
                    location,
                    grid,
                    orb: cache.available(location, true),
                    corners: None,
                    search: Search::Global(region_of(location)),
                });
            }
        }
        for &(location, region) in nearby {
            if let Some(grid) = grid_of(cache, location) {
                candidates.push(Candidate {
                    location,
                    grid,
                    orb: cache.available(location, true),
                    corners: cache.available(location, false),
                    search: Search::Along(region),
                });
            }
        }
        Self {
            snapshot: snapshot.clone(),
            retrieved,
            candidates,
            global_matcher: matchers.0.clone(),
            edge_matcher: matchers.1.clone(),
            seeded_matcher: None,
            snapshot_features: OnceLock::new(),
            seen_lately: None,
        }
    }

    /// The job with the snapshot's ORB features already computed.
    pub fn with_snapshot_features(mut self, features: Option<Arc<Features>>) -> Self {
        self.snapshot_features = features.map(OnceLock::from).unwrap_or_default();
        self
    }

    /// The snapshot's ORB features, computed once a job.
    fn snapshot_features(&self) -> &Features {
        self.snapshot_features
            .get_or_init(|| self.global_matcher.shared_features(&self.snapshot.grid))
    }

    /// The job with the nearby locations that matching along their predictions does not
    /// place matched globally with `seeds` consensus seeds within their regions (0: not).
    pub fn with_nearby_seeds(mut self, seeds: usize) -> Self {
        self.seeded_matcher = (seeds > 0).then(|| {
            let mut config = self.global_matcher.config().clone();
            config.consensus_seeds = seeds;
            ScanMatcher::new(config)
        });
        self
    }

    /// The job with what the robot saw over the last metres, for the nearby locations.
    pub(crate) fn with_seen_lately(mut self, seen: Option<Arc<SeenLately>>) -> Self {
        self.seen_lately = seen;
        self
    }

    /// Verifies the retrieved locations by global matching, then the nearby ones that global
    /// matching did not confirm by matching along their predicted poses; the matches, best
    /// score first.
    pub fn run(mut self) -> LocalizationOutcome {
        let started = std::time::Instant::now();
        let mut computed = Vec::new();
        let mut retrieved = std::mem::take(&mut self.retrieved);
        let mut matched = self.match_globally(&mut computed);
        matched.sort_by(|a, b| b.score.total_cmp(&a.score));
        self.match_along_predictions(&mut matched, &mut retrieved, &mut computed);
        matched.sort_by(|a, b| b.score.total_cmp(&a.score));
        LocalizationOutcome {
            localization: Localization {
                stamp: self.snapshot.stamp,
                odom_from_snapshot: self.snapshot.odom_from_base,
                retrieved,
                matched,
            },
            computed,
            seconds: started.elapsed().as_secs_f64(),
        }
    }

    /// The global (ORB) matches of the snapshot against the candidates searched in their
    /// drift region (or everywhere).
    fn match_globally(
        &self,
        computed: &mut Vec<(LocationId, bool, Arc<Features>)>,
    ) -> Vec<LocalizedCandidate> {
        let grid = &self.snapshot.grid;
        let mut matched = Vec::new();
        for candidate in &self.candidates {
            let Search::Global(region) = candidate.search else {
                continue;
            };
            let features = candidate.features_or_compute(&self.global_matcher, true, computed);
            match self.global_matcher.align_features_in(
                grid,
                self.snapshot_features(),
                candidate.grid.get(),
                &features,
                region,
            ) {
                Ok(alignment) => matched.push(LocalizedCandidate::of(
                    candidate.location,
                    &alignment,
                    false,
                )),
                Err(failure) => {
                    tracing::trace!("candidate {} rejected: {failure:?}", candidate.location)
                }
            }
        }
        matched
    }

    /// The matches along the graph's predictions of the nearby candidates that global
    /// matching did not place, added to `matched` (and to `retrieved`): of the snapshot, or of
    /// what the robot saw lately where the snapshot alone finds no pose. The along-edge
    /// matcher cannot slide far from a predicted pose, so corridor aliasing cannot enter
    /// through these.
    fn match_along_predictions(
        &self,
        matched: &mut Vec<LocalizedCandidate>,
        retrieved: &mut Vec<LocationId>,
        computed: &mut Vec<(LocationId, bool, Arc<Features>)>,
    ) {
        let grid = &self.snapshot.grid;
        let jump = Jump::of(self.edge_matcher.config());
        for candidate in &self.candidates {
            let Search::Along(region) = candidate.search else {
                continue;
            };
            let predicted = region.center;
            if matched.iter().any(|c| c.location == candidate.location) {
                continue;
            }
            retrieved.push(candidate.location);
            let features = candidate.features_or_compute(&self.edge_matcher, false, computed);
            let align = |grid: &LocalGrid| {
                self.edge_matcher
                    .align_with_guess_within(grid, candidate.grid.get(), &features, predicted, jump)
                    .inspect_err(|failure| {
                        tracing::trace!(
                            "candidate {} not placed along its prediction: {failure:?}",
                            candidate.location
                        )
                    })
                    .ok()
            };
            let alignment = align(grid)
                .map(|alignment| (alignment, false))
                .or_else(|| {
                    let seen = self.seen_lately.as_ref()?;
                    align(seen.grid()).map(|alignment| (alignment, true))
                })
                .or_else(|| {
                    let alignment = self.match_within_region(candidate, region, computed)?;
                    Some((alignment, false))
                });
            if let Some((alignment, on_seen_lately)) = alignment {
                matched.push(LocalizedCandidate {
                    on_seen_lately,
                    ..LocalizedCandidate::of(candidate.location, &alignment, true)
                });
            }
        }
    }

    /// Global matching of the snapshot against a nearby candidate with consensus seeds,
    /// within `region` around the graph's prediction ([`Self::with_nearby_seeds`]): the
    /// ratio test keeps too few of the few walls that a turning 180° scan shares with an old
    /// location, and a prediction along an unclosed loop may be farther off than the
    /// along-edge matcher reaches. A pose refined out of the region is refused.
    fn match_within_region(
        &self,
        candidate: &Candidate,
        region: PoseRegion,
        computed: &mut Vec<(LocationId, bool, Arc<Features>)>,
    ) -> Option<Alignment> {
        let matcher = self.seeded_matcher.as_ref()?;
        let features = candidate.features_or_compute(&self.global_matcher, true, computed);
        let alignment = matcher
            .align_features_in(
                &self.snapshot.grid,
                self.snapshot_features(),
                candidate.grid.get(),
                &features,
                Some(region),
            )
            .inspect_err(|failure| {
                tracing::trace!(
                    "candidate {} not placed within {:.1} m of its prediction: {failure:?}",
                    candidate.location,
                    region.radius
                )
            })
            .ok()?;
        region
            .contains(&alignment.candidate_from_reference)
            .then_some(alignment)
    }
}

impl Candidate {
    /// The candidate's ORB (`orb`) or corner features by `matcher`: from the cache, from this
    /// job, or computed (and recorded in `computed`).
    fn features_or_compute(
        &self,
        matcher: &ScanMatcher,
        orb: bool,
        computed: &mut Vec<(LocationId, bool, Arc<Features>)>,
    ) -> Arc<Features> {
        let cached = if orb { &self.orb } else { &self.corners };
        let known = cached.as_ref().or_else(|| {
            computed
                .iter()
                .find(|(location, kind, _)| *location == self.location && *kind == orb)
                .map(|(_, _, features)| features)
        });
        if let Some(features) = known {
            return features.clone();
        }
        let features = Arc::new(matcher.features(self.grid.get()));
        computed.push((self.location, orb, features.clone()));
        features
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::frame::{LaserScan, RangeData};
    use crate::graph::Location;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// An irregular room (walls as segments, metres): corners and recesses that features fix.
    const WALLS: [[f64; 4]; 10] = [
        [-4.0, -3.0, 5.0, -3.0],
        [5.0, -3.0, 5.0, 1.0],
        [5.0, 1.0, 3.5, 1.0],
        [3.5, 1.0, 3.5, 3.0],
        [3.5, 3.0, -1.0, 3.0],
        [-1.0, 3.0, -1.0, 2.0],
        [-1.0, 2.0, -4.0, 2.0],
        [-4.0, 2.0, -4.0, -3.0],
        [1.0, -1.0, 1.8, -1.0],
        [1.8, -1.0, 1.8, -0.3],
    ];

    /// The grid of a 180° scan at `pose` (world frame) in the room.
    fn scan_grid(pose: Pose2) -> LocalGrid {
        let ranges = (0..361)
            .map(|k| {
                let angle = pose.theta + (k as f64 * 0.5 - 90.0).to_radians();
                let (dy, dx) = angle.sin_cos();
                WALLS
                    .iter()
                    .filter_map(|[x1, y1, x2, y2]| {
                        // Ray p + t·d against segment a + s·(b − a).
                        let (ex, ey) = (x2 - x1, y2 - y1);
                        let det = dx * (-ey) - dy * (-ex);
                        if det.abs() < 1e-12 {
                            return None;
                        }
                        let (wx, wy) = (x1 - pose.x, y1 - pose.y);
                        let t = (wx * (-ey) - wy * (-ex)) / det;
                        let s = (dx * wy - dy * wx) / det;
                        (t > 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
                    })
                    .fold(30.0, f64::min) as f32
            })
            .collect();
        let scan = RangeData::Scan(LaserScan {
            angle_min: -FRAC_PI_2,
            angle_increment: PI / 360.0,
            ranges,
            range_max: 40.0,
            base_from_laser: Pose2::IDENTITY,
        });
        LocalGrid::from_range(&scan, &Config::default().grid)
    }

    /// The nearby candidates' matches of a snapshot at `robot` against a location made at
    /// `origin`, predicted at `predicted` (the location's frame) within `radius`, with `seeds`
    /// consensus seeds for the region match.
    fn nearby_matches(
        origin: Pose2,
        robot: Pose2,
        predicted: Pose2,
        radius: f64,
        seeds: usize,
    ) -> Vec<LocalizedCandidate> {
        let config = Config::default();
        let location_grid = scan_grid(origin);
        let mut map = TopoMap::new();
        map.add_location(Location {
            grid: PackedGrid::pack(&location_grid),
            descriptor: Vec::new(),
            odom_from_location: origin,
            odometer_at_creation: 0.0,
            created_at_frame: 0,
            created_at_stamp: 0.0,
            truth: None,
        });
        let snapshot = Snapshot {
            stamp: 1.0,
            odom_from_base: robot,
            odometer: 0.0,
            grid: Arc::new(scan_grid(robot)),
            descriptor: Vec::new(),
        };
        let matchers = (
            ScanMatcher::new(config.scan_matching.clone()),
            ScanMatcher::new(config.scan_matching_along_edge.clone()),
        );
        let region = PoseRegion {
            center: predicted,
            radius,
        };
        LocalizationJob::prepare(
            &snapshot,
            &map,
            &FlatIndex::new(1),
            (&matchers.0, &matchers.1),
            &mut FeatureCache::default(),
            0,
            &[],
            &|_| None,
            &[(0, region)],
        )
        .with_nearby_seeds(seeds)
        .run()
        .localization
        .matched
    }

    #[test]
    fn a_nearby_location_predicted_metres_off_is_placed_within_its_region() {
        let origin = Pose2::new(-2.0, -1.0, 0.2);
        let robot = Pose2::new(2.5, 0.5, 1.9);
        let truth = origin.inverse() * robot;
        // The graph's prediction is 1.4 m and 0.1 rad off: beyond the along-edge matcher's
        // reach, inside the region that the path's error allows.
        let predicted = truth * Pose2::new(1.0, -1.0, 0.1);
        let placed = nearby_matches(origin, robot, predicted, 2.5, 8);
        let found = placed
            .first()
            .expect("the region match places the location");
        assert!(found.along_prediction);
        assert!(
            found.location_from_snapshot.distance_to(&truth) < 0.3
                && found.location_from_snapshot.angle_to(&truth) < 0.05,
            "placed at {:?}, truth {truth:?}",
            found.location_from_snapshot
        );
        // Without the region match, nothing places it.
        assert!(nearby_matches(origin, robot, predicted, 2.5, 0).is_empty());
        // A region that holds no pose the walls fit places nothing either.
        let elsewhere = truth * Pose2::new(4.0, 3.0, 0.1);
        let outside = nearby_matches(origin, robot, elsewhere, 1.0, 8);
        assert!(
            outside.is_empty(),
            "placed at {:?}",
            outside
                .iter()
                .map(|c| c.location_from_snapshot)
                .collect::<Vec<_>>()
        );
    }
}
