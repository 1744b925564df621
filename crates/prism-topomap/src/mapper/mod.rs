//! The online mapper: one call of [`Mapper::update`] per sensor frame (Sec. IV-A).
//!
//! State: the current location `v_cur` and the robot pose in it, `location_from_base`.
//! Every frame the pose is advanced by the odometry increment, the frame's grid is built and,
//! every `localization_period` seconds, the frame is localized in the map: in the update
//! itself, or (`topomap.localization_thread`) in a worker thread that runs beside the
//! matching of stages 1 and 2 and is collected where a stage first reads it. Then the paper's four
//! stages run in order, each in its own file:
//!
//! 1. `stay.rs`: still inside `v_cur` with enough overlap: keep it (the pose is periodically
//!    corrected by scan matching against `v_cur`);
//! 2. `along_edge.rs`: closer to a neighbour of `v_cur`: match along the edge, with the edge as
//!    the initial guess, and move there;
//! 3. `switch.rs`: a localized location that passes the gates (`gates.rs`): switch to it and
//!    link it (a loop closure when it is far along the graph);
//! 4. `new_location.rs`: otherwise, when `v_cur` was left, a new location at the robot pose,
//!    linked to the previous one and to the consistently localized ones.
//!
//! `odometry.rs` advances the pose between frames (`drift.rs` models its error), `localizing.rs` schedules localization
//! (`localization.rs` runs it) and `location_features.rs` caches per-location features.
//!
//! There is no global optimisation and no global pose: drift never accumulates across the map.

mod along_edge;
pub mod drift;
pub mod gates;
pub mod localization;
mod localizing;
mod location_features;
mod new_location;
mod odometry;
mod recent_scans;
mod stage_times;
mod stay;
mod switch;
mod tracked;

use crate::clock::Clock;
use crate::config::Config;
use crate::frame::Frame;
use crate::graph::{Location, LocationId, TopoMap};
use crate::grid::{LocalGrid, PackedGrid};
use crate::map_file::MapContents;
use crate::matching::{Alignment, Jump, MATCH_COVARIANCE_FLOOR, Prealigned, ScanMatcher};
use crate::place::{FlatIndex, PlaceRecognizer, VoteIndex};
use crate::pose::Pose2;
use crate::uncertainty::{Covariance, UncertainPose, within_chi_square_99};
use gates::{LoopEvidence, LoopMatch, PendingClosure, Rejection, RobotState, Verdict};
use localization::{
    Localization, LocalizationJob, LocalizationOutcome, LocalizedCandidate, Snapshot,
};
use location_features::FeatureCache;
use recent_scans::RecentScans;
pub use stage_times::StageSeconds;
use std::sync::Arc;
use std::time::Instant;
use thiserror::Error;
use tracked::Arrival;

/// A frame the mapper could not use (it changes nothing).
#[derive(Debug, Error, PartialEq)]
pub enum FrameError {
    /// Odometry with NaN or infinity.
    #[error("frame {0}: non-finite odometry")]
    NonFinite(u64),
}

/// What the mapper may change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Build the map (from scratch or continuing a loaded one).
    Mapping,
    /// The map is frozen: only track the robot in it.
    Localization,
}

/// A structural event of one update.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// The robot was placed in the map (first location or global relocalization).
    Initialized(LocationId),
    /// A new location was added, linked to these locations.
    NewLocation {
        /// The new location.
        location: LocationId,
        /// Locations it was linked to.
        linked: Vec<LocationId>,
    },
    /// The robot moved to a neighbour, verified by scan matching along the edge.
    MovedAlongEdge {
        /// Previous location.
        from: LocationId,
        /// New location.
        to: LocationId,
    },
    /// The robot switched to a localized location far along the graph and linked it.
    LoopClosure {
        /// Previous location.
        from: LocationId,
        /// Location it closed the loop with.
        to: LocationId,
    },
    /// The robot switched to a localized location close along the graph.
    Relocalized {
        /// Previous location.
        from: LocationId,
        /// New location.
        to: LocationId,
    },
}

/// The outcome of one update.
#[derive(Clone, Debug)]
pub struct UpdateReport {
    /// 0-based index of the frame.
    pub frame_index: u64,
    /// Current location after the update (`None` while not yet localized).
    pub location: Option<LocationId>,
    /// Robot pose in it.
    pub location_from_base: Pose2,
    /// Structural events.
    pub events: Vec<Event>,
    /// Time spent on the update without localization (neither a localization run in the
    /// update nor the wait for one from the worker thread), seconds.
    pub update_seconds: f64,
    /// Run time of the localization applied at this frame, if one was, seconds.
    pub localization_seconds: Option<f64>,
    /// Time from the request of that localization to its result being applied, seconds:
    /// with the worker thread, from the previous frame's update to this one's.
    pub localization_latency_seconds: Option<f64>,
    /// Where `update_seconds` went, step by step ([`StageSeconds`]).
    pub stage_seconds: StageSeconds,
}

/// What stage 3 made of one localized candidate (for diagnostics: which gate refused a
/// correct match).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateDecision {
    /// The localized candidate as matched.
    pub candidate: LocalizedCandidate,
    /// Its pose carried to this frame (or the pose taken, for a switch).
    pub location_from_base: Pose2,
    /// What became of it.
    pub outcome: Outcome,
}

/// The fate of a localized candidate in stage 3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Refused by the graph or drift gate ([`gates::judge`]).
    Rejected(Rejection),
    /// The frame does not overlap the location enough to enter it.
    DoesNotFit,
    /// Consistent, but the current location is kept (not left, and nearer).
    CurrentKept,
    /// A loop candidate below the loop-closure thresholds.
    BelowLoopThresholds,
    /// A loop candidate kept for a later, independent confirmation.
    AwaitingConfirmation,
    /// Consistent, but neither a second opinion nor strict agreement backs it.
    NoSecondOpinion,
    /// The robot switched to it.
    Taken,
}

/// Counters over a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapperStats {
    /// Frames given to `update`.
    pub frames: u64,
    /// Frames skipped as unusable.
    pub skipped_frames: u64,
    /// Localizations run.
    pub localizations: u64,
    /// Localizations with at least one verified match.
    pub successful_localizations: u64,
    /// Loop closures.
    pub loop_closures: u64,
    /// Existing edges updated by a later match ([`TopoMap::refine_edge`]).
    pub edges_refined: u64,
    /// Loop closures whose cycle's heading error was shared among the path's edges
    /// ([`TopoMap::share_cycle_heading_error`]).
    pub cycle_heading_updates: u64,
    /// Moves along edges.
    pub edge_moves: u64,
    /// Pose corrections against the current location.
    pub pose_corrections: u64,
}

#[derive(Clone, Copy, Debug)]
struct Tracking {
    current: LocationId,
    location_from_base: Pose2,
}

/// Frames in a row without relocalization before a mapping run on a loaded map starts a new
/// component (which a later loop closure links), and before a lost robot is searched for
/// without the prior of where it got lost.
const RELOCALIZATION_ATTEMPTS: u32 = 10;
/// Later frames that try to confirm a loop candidate before it is dropped.
const LOOP_CONFIRMATION_ATTEMPTS: u32 = 3;
/// Moving to an older neighbour needs it to be this much nearer than the current origin, m.
const OLDER_NEIGHBOUR_MARGIN: f64 = 0.25;
/// Moving to a newer neighbour needs it to be this much nearer, metres.
const NEWER_NEIGHBOUR_MARGIN: f64 = 1.0;
/// Longest path whose heading a loop closure corrects, metres: any the graph holds.
const CYCLE_SEARCH_LIMIT: f64 = 1.0e5;
/// How far along the graph nearby locations are looked for, metres.
const NEARBY_SEARCH_PATH: f64 = 100.0;
/// A consistently localized older location is taken even when its origin is this much
/// farther than the current one's, metres. Of two copies of a place the older one is the
/// map's; a 180° laser that comes back the other way sees an old location well only near
/// the far end of its grid, so the margin must reach well into the grid. A larger margin
/// reuses more revisits at the price of a few more false or skewed edges.
const OLDER_PREFERENCE: f64 = 3.0;
/// Frames during which the location just left can only be re-entered by a handover.
const NO_RETURN_FRAMES: u64 = 10;
/// A second opinion agrees with a localized pose within these, metres and radians.
const SECOND_OPINION_DISTANCE: f64 = 0.3;
const SECOND_OPINION_ANGLE: f64 = 0.05;
/// Entering a location needs this much more coverage than staying in it.
const ENTER_COVERAGE_MARGIN: f64 = 0.02;
/// Neighbours tried per frame when moving along edges.
const EDGE_MOVES_PER_FRAME: usize = 2;

/// The online topological mapper.
pub struct Mapper {
    config: Config,
    mode: Mode,
    map: TopoMap,
    index: FlatIndex,
    /// The ORB features of every location, for retrieval by votes.
    votes: VoteIndex,
    recognizer: Box<dyn PlaceRecognizer>,
    global_matcher: ScanMatcher,
    edge_matcher: ScanMatcher,
    cache: FeatureCache,
    tracking: Option<Tracking>,
    previous_odometry: Option<Pose2>,
    /// The mapper's time: the stamps where usable, the motion where not.
    clock: Clock,
    odometer: f64,
    frame_index: u64,
    last_localization_stamp: Option<f64>,
    last_correction_stamp: f64,
    /// How far (radians) the last match in the current location turned the tracked pose:
    /// a pose that consecutive matches disagree on is not linked by a shortcut edge.
    last_correction_turn: f64,
    last_localization: Option<Localization>,
    /// The localization running in the worker thread, collected where a stage of this frame
    /// first needs it.
    localization_in_flight: Option<localizing::InFlight>,
    /// The worker thread of the threaded localization ([`localizing::localization_pool`]),
    /// started with the first threaded localization.
    localization_pool: Option<rayon::ThreadPool>,
    /// The stay test's match of this frame's scan that found no pose
    /// ([`stay::FailedStayMatch`]): the odometry link of a new location made at this frame
    /// would repeat it.
    failed_stay_match: Option<stay::FailedStayMatch>,
    /// What collecting this frame's threaded localization took, for the report.
    collected: Option<localizing::Collected>,
    /// The frame (`frame_index` after it) at which the latest localization was applied.
    localization_arrived_at: Option<u64>,
    pending_closures: Vec<PendingClosure>,
    /// The first location made in this run (the loaded map's locations come before it).
    first_of_run: LocationId,
    failed_relocalizations: u32,
    stats: MapperStats,
    edge_origins: Vec<EdgeOrigin>,
    left_location: Option<(LocationId, u64)>,
    previous_scan: Option<Arc<LocalGrid>>,
    /// This frame's scan odometry, put off because the previous frame was matched: it runs
    /// only if no match fixes the pose at this frame ([`Self::run_deferred_scan_odometry`]).
    deferred_scan_odometry: Option<odometry::DeferredIncrement>,
    recent_scans: RecentScans,
    /// Stage 3's decisions at the latest frame.
    decisions: Vec<CandidateDecision>,
    /// The localization that a move at the latest frame used up (for diagnostics).
    consumed_localization: Option<Localization>,
    /// Seconds that this frame's relocalization of an untracked robot ran in the update
    /// ([`Self::run_localization`]), reported as localization time rather than update time.
    relocalized_here: Option<f64>,
    /// Seconds that this frame's localization job ran in the update (without the thread).
    localized_in_update: Option<f64>,
    /// This frame's steps' times so far ([`stage_times`]).
    stage_seconds: StageSeconds,
    /// What the robot saw over the last metres, placed at the tracked pose once stage 1 has
    /// fixed it ([`Self::seen_lately`]): the overlap tests of stages 1–3 read it where the
    /// frame's scan alone falls short ([`Self::coverage`]).
    seen_lately: Option<Arc<recent_scans::SeenLately>>,
    /// Where a robot that got lost (localization only) was last tracked, and when.
    lost_at: Option<RobotState>,
    /// The last match that fixed the robot pose in a location.
    last_match: LastMatch,
    /// The last frame whose pose a match fixed, kept so that a new location can be created
    /// there rather than at a drifted pose ([`VerifiedFrame`]).
    last_verified: Option<VerifiedFrame>,
}

/// A frame whose pose in its location a match has just fixed. When the robot leaves a
/// location a frame or two later, the new location is created at this frame: its pose is
/// known, while the current one carries the dead reckoning since (seconds of it on a keyframe
/// log), which the odometry link would otherwise freeze.
#[derive(Clone)]
struct VerifiedFrame {
    snapshot: Snapshot,
    location: LocationId,
    location_from_base: Pose2,
    /// Covariance of `location_from_base` (the match's).
    covariance: Covariance,
    frame_index: u64,
    odometer: f64,
    truth: Option<Pose2>,
}

/// When the robot pose was last fixed by a match against a location (or by creating one).
#[derive(Clone, Copy, Debug)]
struct LastMatch {
    /// Frame index, as counted after its increment.
    frame: u64,
    stamp: f64,
    odometer: f64,
    /// Covariance of the pose that the match gave.
    covariance: Covariance,
    /// The pose came from matched features (or is a new location's origin), not from dense
    /// refinement alone, whose Gauss–Newton covariance describes its basin but not whether
    /// the guess started in the right one.
    by_features: bool,
}

impl Default for LastMatch {
    fn default() -> Self {
        Self {
            frame: u64::MAX,
            stamp: f64::NEG_INFINITY,
            odometer: f64::NEG_INFINITY,
            covariance: Covariance::ZERO,
            by_features: false,
        }
    }
}

/// Why an edge was added (for diagnostics and pictures).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeKind {
    /// A new location linked to the previous one by the odometry pose.
    Odometry,
    /// A new location linked to a consistently localized location.
    Localized,
    /// A switch to a localized location close along the graph.
    Shortcut,
    /// A loop closure.
    LoopClosure,
}

/// The provenance of one edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeOrigin {
    /// First location.
    pub u: LocationId,
    /// Second location.
    pub v: LocationId,
    /// Why it was added.
    pub kind: EdgeKind,
    /// Frame that added it.
    pub frame: u64,
}

impl Mapper {
    /// A mapper with an empty map.
    pub fn new(config: Config) -> Self {
        Self::with_map(config, TopoMap::new(), Mode::Mapping)
    }

    /// A mapper over a loaded map: `Mapping` continues it, `Localization` keeps it frozen.
    /// Either way the robot is first placed in the map by global localization.
    pub fn with_map(config: Config, map: TopoMap, mode: Mode) -> Self {
        let recognizer = crate::place::recognizer(&config);
        let first_of_run = map.len();
        let clock = Clock::new(config.clock.clone(), "mapper");
        let mut mapper = Self {
            global_matcher: ScanMatcher::new(config.scan_matching.clone()),
            edge_matcher: ScanMatcher::new(config.scan_matching_along_edge.clone()),
            config,
            mode,
            map: TopoMap::new(),
            index: FlatIndex::new(recognizer.dimension()),
            votes: VoteIndex::new(),
            recognizer,
            cache: FeatureCache::default(),
            tracking: None,
            previous_odometry: None,
            clock,
            odometer: 0.0,
            frame_index: 0,
            last_localization_stamp: None,
            last_correction_stamp: f64::NEG_INFINITY,
            last_correction_turn: 0.0,
            last_localization: None,
            localization_in_flight: None,
            localization_pool: None,
            failed_stay_match: None,
            collected: None,
            localization_arrived_at: None,
            pending_closures: Vec::new(),
            first_of_run,
            failed_relocalizations: 0,
            stats: MapperStats::default(),
            edge_origins: Vec::new(),
            left_location: None,
            previous_scan: None,
            deferred_scan_odometry: None,
            recent_scans: RecentScans::default(),
            decisions: Vec::new(),
            consumed_localization: None,
            relocalized_here: None,
            localized_in_update: None,
            stage_seconds: StageSeconds::default(),
            seen_lately: None,
            lost_at: None,
            last_match: LastMatch::default(),
            last_verified: None,
        };
        let votes = mapper.config.place_recognition.feature_votes > 0;
        for (id, location) in map.locations().iter().enumerate() {
            mapper.index.add(&location.descriptor);
            if votes {
                mapper.index_features(id, &location.grid.unpack());
            }
        }
        mapper.map = map;
        mapper
    }

    /// Adds a new location's descriptor to the place index and, when retrieval by votes is
    /// on, its features to the vote index ([`Self::index_features`]); with the localization
    /// thread, that thread computes its corner and ORB features for the next frames' matches
    /// ([`FeatureCache::compute_beside`]).
    fn index_location(&mut self, id: LocationId, descriptor: &[f32], grid: &LocalGrid) {
        self.index.add(descriptor);
        if self.config.place_recognition.feature_votes > 0 {
            self.index_features(id, grid);
        }
        let pool = self.localization_pool.as_ref();
        if let (Some(pool), Some(location)) = (pool, self.map.location(id)) {
            let packed = location.grid.clone();
            let matchers = [(&self.edge_matcher, false), (&self.global_matcher, true)];
            self.cache.compute_beside(id, packed, &matchers, pool);
        }
    }

    /// Adds the ORB features of a location's grid to the vote index, and to the feature cache
    /// for the location's global matches.
    fn index_features(&mut self, id: LocationId, grid: &LocalGrid) {
        let features = Arc::new(self.global_matcher.features(grid));
        self.votes.add(id as u32, &features.descriptors);
        self.cache.insert(id, true, features);
    }

    /// The map built so far.
    pub fn map(&self) -> &TopoMap {
        &self.map
    }

    /// The configuration in use.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> &MapperStats {
        &self.stats
    }

    /// Current location and the robot pose in it.
    pub fn current(&self) -> Option<(LocationId, Pose2)> {
        self.tracking.map(|t| (t.current, t.location_from_base))
    }

    /// A mapper over a map read from a file; fails when the file was made with another
    /// descriptor or grid geometry than `config` gives.
    pub fn from_contents(
        config: Config,
        contents: MapContents,
        mode: Mode,
    ) -> Result<Self, String> {
        let recognizer = crate::place::recognizer(&config);
        if contents.recognizer != recognizer.name()
            || contents.descriptor_dimension != recognizer.dimension()
        {
            return Err(format!(
                "the map's descriptors ({}, {} values) differ from the configured ones ({}, {} values)",
                contents.recognizer,
                contents.descriptor_dimension,
                recognizer.name(),
                recognizer.dimension()
            ));
        }
        if contents.grid_geometry != config.grid.geometry() {
            return Err(format!(
                "the map's grids ({:?}) differ from the configured ones ({:?})",
                contents.grid_geometry,
                config.grid.geometry()
            ));
        }
        let map = contents.into_map()?;
        Ok(Self::with_map(config, map, mode))
    }

    /// What a map file stores of this mapper.
    pub fn map_contents(&self) -> MapContents {
        MapContents::from_map(
            &self.map,
            self.recognizer.name(),
            self.recognizer.dimension(),
            self.config.grid.geometry(),
        )
    }

    /// The latest localization result, if one is held (for display and diagnostics).
    pub fn last_localization(&self) -> Option<&Localization> {
        self.last_localization.as_ref()
    }

    /// The localization the latest frame saw: the one held, or the one that a move to
    /// another location (which drops it) used up at that frame.
    pub fn frame_localization(&self) -> Option<&Localization> {
        self.last_localization
            .as_ref()
            .or(self.consumed_localization.as_ref())
    }

    /// The mode the mapper runs in.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why each edge added in this session was added.
    pub fn edge_origins(&self) -> &[EdgeOrigin] {
        &self.edge_origins
    }

    /// What stage 3 made of each localized candidate at the latest frame, in the order they
    /// were tried (those after a taken one were not tried).
    pub fn decisions(&self) -> &[CandidateDecision] {
        &self.decisions
    }

    /// Bytes of derived per-location data held in memory (features).
    pub fn cache_bytes(&self) -> usize {
        self.cache.feature_bytes()
    }

    /// Processes one frame.
    pub fn update(&mut self, frame: &Frame) -> Result<UpdateReport, FrameError> {
        let started = Instant::now();
        let frame_index = self.frame_index;
        self.frame_index += 1;
        self.stats.frames += 1;
        if !frame.odom_from_base.is_finite() {
            self.stats.skipped_frames += 1;
            return Err(FrameError::NonFinite(frame_index));
        }
        let previous_time = self.clock.now();
        let odometry_step = self.previous_odometry.map_or(Pose2::IDENTITY, |previous| {
            previous.between(&frame.odom_from_base)
        });
        let stamp = self.clock.tick(frame.stamp, odometry_step);
        let elapsed = previous_time.map_or(0.0, |previous| stamp - previous);
        let before = self.tracking.map(|t| t.location_from_base);
        let increment = self.dead_reckon(frame.odom_from_base, frame_index);

        self.deferred_scan_odometry = None;
        self.decisions.clear();
        self.consumed_localization = None;
        self.relocalized_here = None;
        self.localized_in_update = None;
        self.stage_seconds = StageSeconds::default();
        self.seen_lately = None;
        let (grid, snapshot) = self.timed(
            |s| &mut s.grid,
            |mapper| mapper.frame_snapshot(frame, stamp),
        );
        if let (Some(before), Some(increment)) = (before, increment) {
            self.timed(
                |s| &mut s.scan_odometry,
                |mapper| mapper.refine_increment(&grid, before, increment, stamp, elapsed),
            );
        }
        if self.config.topomap.scan_odometry && grid.known_cells() > 0 {
            self.previous_scan = Some(grid.clone());
        }
        let mut events = Vec::new();
        match snapshot {
            None => tracing::debug!("frame {frame_index}: empty scan, odometry only"),
            Some(snapshot) => {
                if self.localization_due(stamp) {
                    self.timed(
                        |s| &mut s.localization_request,
                        |mapper| {
                            mapper.localized_in_update = mapper.start_localization(&snapshot);
                        },
                    );
                }
                self.maintain_graph(&snapshot, frame, frame_index, &mut events);
                self.remember_frame(snapshot, frame, frame_index);
                self.prepare_scan_odometry();
            }
        }
        let localized_here = self.localized_in_update.or(self.relocalized_here);
        Ok(self.report(frame_index, started, localized_here, events))
    }

    /// The frame's grid and, when it observed anything, its snapshot (with the place
    /// descriptor).
    fn frame_snapshot(&self, frame: &Frame, stamp: f64) -> (Arc<LocalGrid>, Option<Snapshot>) {
        let grid = Arc::new(LocalGrid::from_range(&frame.range, &self.config.grid));
        let snapshot = (grid.known_cells() > 0).then(|| Snapshot {
            stamp,
            odom_from_base: frame.odom_from_base,
            odometer: self.odometer,
            descriptor: self.recognizer.describe(&frame.range, &frame.images),
            grid: grid.clone(),
        });
        (grid, snapshot)
    }

    /// The frame's report: where the robot is, what happened, and the update's time without
    /// the localization (run here, `localized_here` seconds, or waited for in its thread).
    /// A localization still in its thread (no stage read it) is applied at this frame too.
    fn report(
        &mut self,
        frame_index: u64,
        started: Instant,
        localized_here: Option<f64>,
        events: Vec<Event>,
    ) -> UpdateReport {
        self.collect_localization();
        let collected = self.collected.take();
        let (localization_seconds, localization_latency_seconds) =
            match (localized_here, &collected) {
                (Some(seconds), _) => (Some(seconds), Some(seconds)),
                (None, Some(c)) => (Some(c.seconds), Some(c.latency)),
                (None, None) => (None, None),
            };
        let total = started.elapsed().as_secs_f64();
        UpdateReport {
            frame_index,
            location: self.tracking.map(|t| t.current),
            location_from_base: self
                .tracking
                .map_or(Pose2::IDENTITY, |t| t.location_from_base),
            events,
            update_seconds: total
                - localized_here.unwrap_or(0.0)
                - collected.map_or(0.0, |c| c.waited),
            localization_seconds,
            localization_latency_seconds,
            stage_seconds: self.stage_seconds,
        }
    }

    /// Keeps the frame for later stages: among the recent scans that complete a new
    /// location's grid, and as the last verified frame when a match fixed its pose.
    fn remember_frame(&mut self, snapshot: Snapshot, frame: &Frame, frame_index: u64) {
        let Some(tracking) = self.tracking else {
            return;
        };
        self.recent_scans.record(
            &snapshot.grid,
            (tracking.current, tracking.location_from_base),
            frame.odom_from_base,
            self.odometer,
            self.config.topomap.fusion_path,
        );
        if self.last_match.frame == self.frame_index {
            self.last_verified = Some(VerifiedFrame {
                snapshot,
                location: tracking.current,
                location_from_base: tracking.location_from_base,
                covariance: self.last_match.covariance,
                frame_index,
                odometer: self.odometer,
                truth: frame.truth,
            });
        }
    }

    /// The four stages of Sec. IV-A, in order.
    fn maintain_graph(
        &mut self,
        snapshot: &Snapshot,
        frame: &Frame,
        frame_index: u64,
        events: &mut Vec<Event>,
    ) {
        let Some(tracking) = self.tracking else {
            self.timed(
                |s| &mut s.new_location,
                |mapper| mapper.initialize(snapshot, frame, frame_index, events),
            );
            return;
        };
        let need_change = !self.timed(
            |s| &mut s.stay,
            |mapper| mapper.stay_in_current(snapshot, tracking),
        );
        // Stage 2 does not read the localization: a threaded one runs on beside its matching.
        let moved = self.timed(
            |s| &mut s.along_edge,
            |mapper| mapper.move_along_edge(snapshot, need_change, events),
        );
        if moved {
            return;
        }
        let switched = self.timed(
            |s| &mut s.switch,
            |mapper| {
                mapper.collect_localization();
                mapper.switch_to_localized(snapshot, need_change, events)
            },
        );
        if switched || !need_change {
            return;
        }
        self.timed(
            |s| &mut s.new_location,
            |mapper| match mapper.mode {
                Mode::Mapping => mapper.add_location(snapshot, frame, frame_index, events),
                Mode::Localization => mapper.dead_reckon_or_get_lost(snapshot, frame_index),
            },
        );
    }

    /// Places the robot: the first location of an empty map, or global localization in a
    /// loaded one (every frame until it succeeds).
    fn initialize(
        &mut self,
        snapshot: &Snapshot,
        frame: &Frame,
        frame_index: u64,
        events: &mut Vec<Event>,
    ) {
        if self.map.is_empty() {
            if self.mode == Mode::Mapping {
                self.add_location(snapshot, frame, frame_index, events);
            }
            return;
        }
        if self
            .last_localization
            .as_ref()
            .is_none_or(|l| l.stamp != snapshot.stamp)
        {
            self.run_localization(snapshot);
        }
        let best = self.confirmed_relocalization(snapshot);
        if let Some((location, location_from_base)) = best {
            tracing::info!("frame {frame_index}: relocalized in location {location}");
            self.place_robot(
                location,
                location_from_base.pose,
                snapshot.stamp,
                Arrival::Localized {
                    covariance: location_from_base.covariance,
                    by_features: true,
                },
            );
            events.push(Event::Initialized(location));
            return;
        }
        self.failed_relocalizations += 1;
        if self.mode == Mode::Mapping && self.failed_relocalizations >= RELOCALIZATION_ATTEMPTS {
            tracing::warn!(
                "frame {frame_index}: not relocalized in the loaded map; starting a new component"
            );
            self.add_location(snapshot, frame, frame_index, events);
        }
    }

    /// The localized location that places the robot in a loaded map, if any. Placing it there
    /// closes a loop against the whole map: it needs the loop-closure acceptance (a strict
    /// match) and a second localization that confirms it ([`Self::loop_confirmed`]). Real
    /// buildings have rooms that match each other turned by a large angle; from the first
    /// acceptable match alone, the robot can be placed metres off and then track the wrong
    /// place.
    fn confirmed_relocalization(
        &mut self,
        snapshot: &Snapshot,
    ) -> Option<(LocationId, UncertainPose)> {
        let localization = self.last_localization.as_ref()?;
        let stamp = localization.stamp;
        let acceptable: Vec<(LocationId, UncertainPose)> = localization
            .matched
            .iter()
            .filter(|c| self.loop_evidence(c) == LoopEvidence::Strict)
            .map(|c| (c.location, self.carried_forward(localization, c, snapshot)))
            .filter(|(location, pose)| self.lost_robot_allows(snapshot, *location, *pose))
            .collect();
        acceptable
            .into_iter()
            .find(|(location, location_from_base)| {
                let found = LoopMatch {
                    location: *location,
                    location_from_base: location_from_base.pose,
                    stamp,
                    evidence: LoopEvidence::Strict,
                    along_prediction: false,
                };
                self.loop_confirmed(found, snapshot)
            })
    }

    /// Localization only, outside every location: dead reckoning, until no match has fixed
    /// the pose for `max_unverified_time` and the dead reckoning since may have moved it
    /// beyond what matching along it recovers ([`Self::beyond_tracking_reach`]). Then the
    /// tracked pose is only as good as odometry after a pause or a stretch the map does not
    /// cover, and every gate that judges a match against it would judge by a wrong pose: the
    /// robot is lost and is placed again by global relocalization, as at the start
    /// ([`Self::initialize`]). The reach, not the time alone, decides, so that a log whose
    /// clock comes from the motion (seconds a frame) keeps a robot that missed one match.
    fn dead_reckon_or_get_lost(&mut self, snapshot: &Snapshot, frame_index: u64) {
        let unverified = snapshot.stamp - self.last_match.stamp;
        if unverified <= self.config.topomap.max_unverified_time || !self.beyond_tracking_reach() {
            tracing::debug!("frame {frame_index}: outside every location, dead reckoning");
            return;
        }
        tracing::info!(
            "frame {frame_index}: lost (no match for {unverified:.1} s); relocalizing globally"
        );
        self.lose_track();
    }

    /// A localized candidate's pose carried forward by odometry to `snapshot`, with the
    /// match's covariance and the dead reckoning's since the localization.
    fn carried_forward(
        &self,
        localization: &Localization,
        candidate: &LocalizedCandidate,
        snapshot: &Snapshot,
    ) -> UncertainPose {
        let since = drift::Drift {
            travelled: localization
                .odom_from_snapshot
                .distance_to(&snapshot.odom_from_base),
            elapsed: snapshot.stamp - localization.stamp,
        };
        UncertainPose::new(
            localization.location_from_base(candidate, snapshot.odom_from_base),
            candidate
                .covariance
                .plus(&drift::covariance(since, &self.config.topomap)),
        )
    }

    fn robot_state(&self, snapshot: &Snapshot, tracking: Tracking) -> RobotState {
        RobotState {
            current: tracking.current,
            location_from_base: tracking.location_from_base,
            tracked_covariance: self.tracked_covariance(),
            odom_from_base: snapshot.odom_from_base,
            odometer: self.odometer,
            stamp: snapshot.stamp,
        }
    }
}
