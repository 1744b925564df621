//! Place recognition on a real log, frame to frame: every frame's descriptor queries the
//! descriptors of the frames more than [`MIN_TRAVEL_BACK`] metres of travel before it (what a
//! mapper could recognise as an old place), and a retrieved frame is a hit when its reference
//! position lies within [`MATCH_DISTANCE`] of the query's. Only queries with at least one such
//! frame in their database count (the revisits). Reports AR@1, AR@5 and AR@25, the same at
//! random (the expected share of hits of k frames drawn without replacement from the
//! database, the floor a descriptor has to beat) and the share of queries that face more
//! than 90° away from every matching frame (which one 180° scan cannot match).
//!
//! A frame may be described by its scan alone or fused with the scans of the last metres
//! ([`Fusion`]), placed by the odometry or by scan odometry ([`Placement`]).
//!
//! Two retrievals are measured ([`Retrieval`]): a descriptor ranked by L2 distance (what the
//! mapper's flat index does) and the votes of ORB features over every database frame
//! ([`VoteIndex`], what the mapper's `feature_votes` does over its locations), optionally
//! with the best voted frames re-ranked by how many of their feature matches one rigid
//! motion explains ([`ScanMatcher::consensus_support`], the geometric check of MapClosures'
//! candidates).

use prism_topomap::config::GridConfig;
use prism_topomap::matching::ScanMatcher;
use prism_topomap::matching::features::Features;
use prism_topomap::place::{PlaceRecognizer, VoteIndex};
use prism_topomap::{Frame, LocalGrid, PointCloud, Pose2, RangeData};
use serde::Serialize;
use std::borrow::Cow;

/// Frames at least this far back along the travelled path form a query's database, metres.
pub const MIN_TRAVEL_BACK: f64 = 10.0;
/// A retrieved frame within this distance of the query is a hit, metres.
pub const MATCH_DISTANCE: f64 = 5.0;
/// The recalls reported, at these numbers of retrieved frames.
const RANKS: [usize; 3] = [1, 5, 25];

/// The figures of one recognizer on one log.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LogPlaceRecognition {
    /// Queries with at least one matching frame in their database.
    pub queries: usize,
    /// Average recall at 1, 5 and 25.
    pub recall: [f64; 3],
    /// The same for a random choice of frames from the database.
    pub random_recall: [f64; 3],
    /// Share of queries turned more than 90° from every matching frame.
    pub facing_away: f64,
    /// Each query's outcome, in frame order (not pooled).
    #[serde(skip)]
    pub outcomes: Vec<QueryOutcome>,
}

/// What one query retrieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryOutcome {
    /// The query's frame: its index among the log's frames.
    pub frame: usize,
    /// Its reference pose.
    pub reference: Pose2,
    /// Rank (0: first) of the first matching frame among the retrieved 25; `None` beyond.
    pub first_hit: Option<usize>,
    /// Matching frames in the database.
    pub positives: usize,
    /// Distance to the nearest matching frame, metres.
    pub nearest_positive: f64,
    /// Turned more than 90° from every matching frame.
    pub facing_away: bool,
}

impl LogPlaceRecognition {
    /// Adds `other`'s queries to these figures (means weighted by the queries; the
    /// per-query outcomes are left as they are).
    pub fn pool(&mut self, other: &LogPlaceRecognition) {
        let total = (self.queries + other.queries).max(1) as f64;
        let (a, b) = (self.queries as f64 / total, other.queries as f64 / total);
        for k in 0..RANKS.len() {
            self.recall[k] = a * self.recall[k] + b * other.recall[k];
            self.random_recall[k] = a * self.random_recall[k] + b * other.random_recall[k];
        }
        self.facing_away = a * self.facing_away + b * other.facing_away;
        self.queries += other.queries;
    }
}

/// How the database frames are ranked for a query.
pub enum Retrieval<'a> {
    /// By the L2 distance of a descriptor, nearest first.
    Descriptor(&'a dyn PlaceRecognizer),
    /// By the votes of the ORB features of the frame's grid (built with `grid`, features by
    /// `matcher`): a stored feature within `max_distance` bits of a query's gets its vote.
    Votes {
        /// The grid a frame's returns are cast into.
        grid: &'a GridConfig,
        /// The feature detector.
        matcher: &'a ScanMatcher,
        /// Hamming distance of a vote, bits.
        max_distance: u32,
        /// The best voted frames re-ranked by their geometric support
        /// ([`ScanMatcher::consensus_support`]), 0: by the votes alone.
        verified: usize,
    },
}

impl Retrieval<'_> {
    /// A short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            Retrieval::Descriptor(recognizer) => recognizer.name(),
            Retrieval::Votes { verified: 0, .. } => "orb_votes",
            Retrieval::Votes { .. } => "orb_votes_verified",
        }
    }
}

/// What a frame is described by: its own scan, or its scan fused with the scans of the last
/// `path` metres of travel, placed in the frame by `placement`.
#[derive(Clone, Copy, Debug)]
pub struct Fusion<'a> {
    /// Travel whose scans are fused, metres (0: the frame's own scan).
    pub path: f64,
    /// How the earlier scans are placed.
    pub placement: Placement<'a>,
}

/// Where the scans fused into a frame's description are placed.
#[derive(Clone, Copy, Debug)]
pub enum Placement<'a> {
    /// By the log's (noisy) odometry.
    Odometry,
    /// By scan odometry: each frame's grid (built with `grid`) matched against the previous
    /// frame's along the odometry increment by `matcher` ([`scan_odometry`]), the match
    /// taken as it is (the mapper's scan odometry blends it with the odometry step).
    ScanOdometry {
        /// The grid a frame's returns are cast into.
        grid: &'a GridConfig,
        /// The matcher along the increment.
        matcher: &'a ScanMatcher,
    },
}

/// A log's frames with reference poses and what each is described by, built once and
/// measured with every [`Retrieval`] ([`evaluate_log`]).
pub struct LogQueries<'a> {
    /// Index among the log's frames of each frame kept.
    indices: Vec<usize>,
    frames: Vec<(&'a Frame, Pose2)>,
    inputs: Vec<Cow<'a, RangeData>>,
}

impl<'a> LogQueries<'a> {
    /// The frames of `frames` that have a reference pose (the others are skipped), each
    /// described as `fusion` says.
    pub fn new(frames: &'a [Frame], fusion: &Fusion) -> Self {
        let (indices, frames): (Vec<usize>, Vec<(&Frame, Pose2)>) = frames
            .iter()
            .enumerate()
            .filter_map(|(k, frame)| frame.truth.map(|truth| (k, (frame, truth))))
            .unzip();
        if fusion.path <= 0.0 {
            let inputs = frames
                .iter()
                .map(|(f, _)| Cow::Borrowed(&f.range))
                .collect();
            return Self {
                indices,
                frames,
                inputs,
            };
        }
        let odom_from_base: Vec<Pose2> = match fusion.placement {
            Placement::Odometry => frames.iter().map(|(f, _)| f.odom_from_base).collect(),
            Placement::ScanOdometry { grid, matcher } => {
                let ranges: Vec<&Frame> = frames.iter().map(|(f, _)| *f).collect();
                scan_odometry(&ranges, grid, matcher)
            }
        };
        let mut odometer = vec![0.0; frames.len()];
        for k in 1..frames.len() {
            odometer[k] = odometer[k - 1] + odom_from_base[k - 1].distance_to(&odom_from_base[k]);
        }
        let inputs = (0..frames.len())
            .map(|k| {
                let first = (0..=k)
                    .find(|j| odometer[k] - odometer[*j] <= fusion.path)
                    .unwrap_or(k);
                let recent: Vec<(&RangeData, Pose2)> = (first..=k)
                    .map(|j| (&frames[j].0.range, odom_from_base[j]))
                    .collect();
                Cow::Owned(fused_returns(&recent))
            })
            .collect();
        Self {
            indices,
            frames,
            inputs,
        }
    }
}

/// Runs the protocol over the queries of `log` with `retrieval`.
pub fn evaluate_log(log: &LogQueries, retrieval: &Retrieval) -> LogPlaceRecognition {
    let frames = &log.frames;
    let mut ranker = Ranker::new(retrieval, &log.inputs, frames);
    let mut path = vec![0.0; frames.len()];
    for k in 1..frames.len() {
        path[k] = path[k - 1] + frames[k].1.distance_to(&frames[k - 1].1);
    }
    let mut hits = [0usize; 3];
    let mut random = [0.0f64; 3];
    let (mut queries, mut facing_away) = (0usize, 0usize);
    let mut outcomes = Vec::new();
    for query in 0..frames.len() {
        let pose = frames[query].1;
        let database = (0..query)
            .take_while(|k| path[query] - path[*k] > MIN_TRAVEL_BACK)
            .count();
        let near = |k: &usize| frames[*k].1.distance_to(&pose) <= MATCH_DISTANCE;
        let positives: Vec<usize> = (0..database).filter(near).collect();
        if positives.is_empty() {
            continue;
        }
        queries += 1;
        let turned_away = positives
            .iter()
            .all(|k| frames[*k].1.angle_to(&pose) > std::f64::consts::FRAC_PI_2);
        facing_away += usize::from(turned_away);
        let ranked = ranker.rank(query, database, RANKS[RANKS.len() - 1]);
        outcomes.push(QueryOutcome {
            frame: log.indices[query],
            reference: pose,
            first_hit: ranked.iter().position(near),
            positives: positives.len(),
            nearest_positive: positives
                .iter()
                .map(|k| frames[*k].1.distance_to(&pose))
                .fold(f64::INFINITY, f64::min),
            facing_away: turned_away,
        });
        for (slot, rank) in RANKS.iter().enumerate() {
            hits[slot] += usize::from(ranked.iter().take(*rank).any(near));
            random[slot] += chance_of_a_hit(database, positives.len(), *rank);
        }
    }
    let share = |count: f64| count / queries.max(1) as f64;
    LogPlaceRecognition {
        queries,
        recall: hits.map(|h| share(h as f64)),
        random_recall: random.map(share),
        facing_away: share(facing_away as f64),
        outcomes,
    }
}

/// The odometry poses of `frames` corrected by scan odometry: frame `k`'s grid is matched
/// against frame `k − 1`'s starting from the odometry increment
/// `u = (odom_from_base[k−1])⁻¹ odom_from_base[k]`, and the pose chains the matched increment,
/// `pose[k] = pose[k−1] · û`, or `u` itself where the match fails (a match farther from `u`
/// than the matcher's jump thresholds fails too). Unlike the mapper's scan odometry, `û` is
/// not blended with `u`: per step a match may be less precise in position than the odometry
/// but is far more precise in heading than a drifting one, and over the few metres that a
/// description fuses the heading error dominates.
pub fn scan_odometry(frames: &[&Frame], grid: &GridConfig, matcher: &ScanMatcher) -> Vec<Pose2> {
    let mut poses: Vec<Pose2> = Vec::with_capacity(frames.len());
    let mut previous: Option<(LocalGrid, Features)> = None;
    for (k, frame) in frames.iter().enumerate() {
        let current = LocalGrid::from_range(&frame.range, grid);
        let pose = match &previous {
            Some((previous_grid, previous_features)) => {
                let increment = frames[k - 1].odom_from_base.between(&frame.odom_from_base);
                let matched = matcher
                    .align_with_guess(&current, previous_grid, previous_features, increment)
                    .map_or(increment, |alignment| alignment.candidate_from_reference);
                poses[k - 1] * matched
            }
            None => frame.odom_from_base,
        };
        poses.push(pose);
        let features = matcher.features(&current);
        previous = Some((current, features));
    }
    poses
}

/// The returns of `recent` scans, each with its `odom_from_base` pose (the last is the current
/// frame), in the current frame, as a point cloud at height 0.
pub fn fused_returns(recent: &[(&RangeData, Pose2)]) -> RangeData {
    let mut cloud = PointCloud::default();
    let Some((_, odom_from_current)) = recent.last() else {
        return RangeData::Cloud(cloud);
    };
    for (range, odom_from_frame) in recent {
        let current_from_frame = odom_from_current.between(odom_from_frame);
        let RangeData::Scan(scan) = range else {
            continue;
        };
        for (index, range) in scan.ranges.iter().enumerate() {
            let range = f64::from(*range);
            if !(range.is_finite() && range > 0.0 && range < f64::from(scan.range_max)) {
                continue;
            }
            let angle = scan.beam_angle(index) + scan.base_from_laser.theta;
            let in_base = [
                scan.base_from_laser.x + range * angle.cos(),
                scan.base_from_laser.y + range * angle.sin(),
            ];
            let p = current_from_frame.transform_point(in_base);
            cloud.points.push([p[0] as f32, p[1] as f32, 0.0]);
        }
    }
    RangeData::Cloud(cloud)
}

/// Ranks a query's database (the frames before `database`) by a [`Retrieval`].
enum Ranker<'a> {
    Descriptor(Vec<Vec<f32>>),
    Votes {
        features: Vec<Features>,
        index: VoteIndex,
        indexed: usize,
        max_distance: u32,
        matcher: &'a ScanMatcher,
        verified: usize,
    },
}

impl<'a> Ranker<'a> {
    fn new(
        retrieval: &Retrieval<'a>,
        inputs: &[Cow<RangeData>],
        frames: &[(&Frame, Pose2)],
    ) -> Self {
        match retrieval {
            Retrieval::Descriptor(recognizer) => Ranker::Descriptor(
                inputs
                    .iter()
                    .zip(frames)
                    .map(|(input, (frame, _))| recognizer.describe(input, &frame.images))
                    .collect(),
            ),
            Retrieval::Votes {
                grid,
                matcher,
                max_distance,
                verified,
            } => Ranker::Votes {
                features: inputs
                    .iter()
                    .map(|input| matcher.features(&LocalGrid::from_range(input, grid)))
                    .collect(),
                index: VoteIndex::new(),
                indexed: 0,
                max_distance: *max_distance,
                matcher,
                verified: *verified,
            },
        }
    }

    /// The `count` best frames of `0..database` for frame `query`, best first. The
    /// database of a later query holds that of an earlier one, so the vote index only grows.
    fn rank(&mut self, query: usize, database: usize, count: usize) -> Vec<usize> {
        match self {
            Ranker::Descriptor(descriptors) => {
                let mut ranked: Vec<(f32, usize)> = (0..database)
                    .map(|k| (squared_distance(&descriptors[query], &descriptors[k]), k))
                    .collect();
                ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
                ranked.into_iter().take(count).map(|(_, k)| k).collect()
            }
            Ranker::Votes {
                features,
                index,
                indexed,
                max_distance,
                matcher,
                verified,
            } => {
                while *indexed < database {
                    index.add(*indexed as u32, &features[*indexed].descriptors);
                    *indexed += 1;
                }
                let query_features = &features[query];
                let mut ranked: Vec<usize> = index
                    .vote(&query_features.descriptors, *max_distance, |k| {
                        (k as usize) < database
                    })
                    .into_iter()
                    .take(count.max(*verified))
                    .map(|(k, _)| k as usize)
                    .collect();
                // A stable sort: equal support keeps the order of the votes.
                let checked = ranked.len().min(*verified);
                ranked[..checked].sort_by_cached_key(|k| {
                    std::cmp::Reverse(matcher.consensus_support(query_features, &features[*k]))
                });
                ranked.truncate(count);
                ranked
            }
        }
    }
}

fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The probability that `drawn` frames taken at random from `total`, of which `positives`
/// match, include a match: `1 − C(total − positives, drawn) / C(total, drawn)`.
fn chance_of_a_hit(total: usize, positives: usize, drawn: usize) -> f64 {
    let drawn = drawn.min(total);
    let mut miss = 1.0;
    for i in 0..drawn {
        let left = (total - i) as f64;
        miss *= (left - positives as f64).max(0.0) / left;
    }
    1.0 - miss
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chance_follows_the_hypergeometric_law() {
        assert_eq!(chance_of_a_hit(10, 0, 5), 0.0);
        assert_eq!(chance_of_a_hit(10, 10, 1), 1.0);
        assert!((chance_of_a_hit(10, 1, 1) - 0.1).abs() < 1e-12);
        // One of 10 in 5 draws: 1 − (9·8·7·6·5)/(10·9·8·7·6) = 0.5.
        assert!((chance_of_a_hit(10, 1, 5) - 0.5).abs() < 1e-12);
        assert_eq!(chance_of_a_hit(3, 1, 25), 1.0);
    }
}
