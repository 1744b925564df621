//! The online mapper: one call of [`Mapper::update`] per sensor frame (Sec. IV-A).
//!
//! State: the current location `v_cur` and the robot pose in it, `location_from_base`.
//! Every frame the pose is advanced by the odometry increment, the frame's grid is built and,
//! every `localization_period` seconds, the frame is localized in the map. Then the paper's four
//! stages run in order, each a function below:
//!
//! 1. [`Mapper::stay_in_current`]: still inside `v_cur` with enough overlap: keep it (the pose
//!    is periodically corrected by scan matching against `v_cur`);
//! 2. [`Mapper::move_along_edge`]: closer to a neighbour of `v_cur`: match along the edge, with
//!    the edge as the initial guess, and move there;
//! 3. [`Mapper::switch_to_localized`]: a localized location that passes the gates: switch to it
//!    and link it (a loop closure when it is far along the graph);
//! 4. [`Mapper::add_location`]: otherwise, when `v_cur` was left, a new location at the robot
//!    pose, linked to the previous one and to the consistently localized ones.
//!
//! There is no global optimisation and no global pose: drift never accumulates across the map.

pub mod gates;
pub mod localization;
mod location_features;

use crate::config::Config;
use crate::frame::Frame;
use crate::graph::{Location, LocationId, TopoMap};
use crate::grid::{LocalGrid, PackedGrid};
use crate::map_file::MapContents;
use crate::matching::{Alignment, ScanMatcher};
use crate::place::{FlatIndex, PlaceRecognizer, ScanContext};
use crate::pose::Pose2;
use gates::{PendingClosure, RobotState, Verdict};
use localization::{Localization, Snapshot};
use location_features::FeatureCache;
use std::sync::Arc;
use std::time::Instant;
use thiserror::Error;

/// A frame the mapper could not use (it changes nothing).
#[derive(Debug, Error, PartialEq)]
pub enum FrameError {
    /// Odometry or stamp with NaN or infinity.
    #[error("frame {0}: non-finite odometry or stamp")]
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
    /// Time spent on the update without localization, seconds.
    pub update_seconds: f64,
    /// Time spent on localization in this update, if one ran, seconds.
    pub localization_seconds: Option<f64>,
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
/// component (which a later loop closure links).
const RELOCALIZATION_ATTEMPTS: u32 = 10;
/// Later frames that try to confirm a loop candidate before it is dropped.
const LOOP_CONFIRMATION_ATTEMPTS: u32 = 3;
/// Moving to an older neighbour needs it to be this much nearer than the current origin, m.
const OLDER_NEIGHBOUR_MARGIN: f64 = 0.25;
/// Moving to a newer neighbour needs it to be this much nearer, metres.
const NEWER_NEIGHBOUR_MARGIN: f64 = 1.0;
/// How far along the graph nearby locations are looked for, metres.
const NEARBY_SEARCH_PATH: f64 = 100.0;
/// A consistently localized older location is taken even when it is this much farther.
const OLDER_PREFERENCE: f64 = 1.5;
/// Frames during which the location just left can only be re-entered by a handover.
const NO_RETURN_FRAMES: u64 = 10;
/// A second opinion agrees with a localized pose within these, metres and radians.
const SECOND_OPINION_DISTANCE: f64 = 0.3;
const SECOND_OPINION_ANGLE: f64 = 0.05;
/// Entering a location needs this much more IoU than staying in it.
const ENTER_IOU_MARGIN: f64 = 0.02;
/// Neighbours tried per frame when moving along edges.
const EDGE_MOVES_PER_FRAME: usize = 2;

/// The online topological mapper.
pub struct Mapper {
    config: Config,
    mode: Mode,
    map: TopoMap,
    index: FlatIndex,
    recognizer: Box<dyn PlaceRecognizer>,
    global_matcher: ScanMatcher,
    edge_matcher: ScanMatcher,
    cache: FeatureCache,
    tracking: Option<Tracking>,
    previous_odometry: Option<Pose2>,
    previous_stamp: Option<f64>,
    odometer: f64,
    frame_index: u64,
    last_localization_stamp: Option<f64>,
    last_correction_stamp: f64,
    last_localization: Option<Localization>,
    pending_closures: Vec<PendingClosure>,
    failed_relocalizations: u32,
    stats: MapperStats,
    edge_origins: Vec<EdgeOrigin>,
    left_location: Option<(LocationId, u64)>,
    previous_scan: Option<Arc<LocalGrid>>,
    /// Frame index (as counted after its increment) and stamp of the last match against a
    /// location.
    last_match: (u64, f64),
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
        let recognizer: Box<dyn PlaceRecognizer> =
            Box::new(ScanContext::new(&config.place_recognition));
        let mut index = FlatIndex::new(recognizer.dimension());
        for location in map.locations() {
            index.add(&location.descriptor);
        }
        Self {
            global_matcher: ScanMatcher::new(config.scan_matching.clone()),
            edge_matcher: ScanMatcher::new(config.scan_matching_along_edge.clone()),
            config,
            mode,
            map,
            index,
            recognizer,
            cache: FeatureCache::default(),
            tracking: None,
            previous_odometry: None,
            previous_stamp: None,
            odometer: 0.0,
            frame_index: 0,
            last_localization_stamp: None,
            last_correction_stamp: f64::NEG_INFINITY,
            last_localization: None,
            pending_closures: Vec::new(),
            failed_relocalizations: 0,
            stats: MapperStats::default(),
            edge_origins: Vec::new(),
            left_location: None,
            previous_scan: None,
            last_match: (u64::MAX, f64::NEG_INFINITY),
        }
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
        let recognizer = ScanContext::new(&config.place_recognition);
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

    /// The mode the mapper runs in.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why each edge added in this session was added.
    pub fn edge_origins(&self) -> &[EdgeOrigin] {
        &self.edge_origins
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
        if !frame.odom_from_base.is_finite() || !frame.stamp.is_finite() {
            self.stats.skipped_frames += 1;
            return Err(FrameError::NonFinite(frame_index));
        }
        let stamp = self.monotonic_stamp(frame.stamp, frame_index);
        let before = self.tracking.map(|t| t.location_from_base);
        let increment = self.dead_reckon(frame.odom_from_base, frame_index);

        let grid = Arc::new(LocalGrid::from_range(&frame.range, &self.config.grid));
        if let (Some(before), Some(increment)) = (before, increment) {
            self.refine_increment(&grid, before, increment, stamp);
        }
        if self.config.topomap.scan_odometry && grid.known_cells() > 0 {
            self.previous_scan = Some(grid.clone());
        }
        let mut events = Vec::new();
        let mut localization_seconds = None;
        if grid.known_cells() == 0 {
            tracing::debug!("frame {frame_index}: empty scan, odometry only");
        } else {
            let snapshot = Snapshot {
                stamp,
                odom_from_base: frame.odom_from_base,
                descriptor: self.recognizer.describe(&frame.range, &[]),
                grid,
            };
            if self.localization_due(stamp) {
                let localization_started = Instant::now();
                self.run_localization(&snapshot);
                localization_seconds = Some(localization_started.elapsed().as_secs_f64());
            }
            self.maintain_graph(&snapshot, frame, frame_index, &mut events);
        }
        let total = started.elapsed().as_secs_f64();
        Ok(UpdateReport {
            frame_index,
            location: self.tracking.map(|t| t.current),
            location_from_base: self
                .tracking
                .map_or(Pose2::IDENTITY, |t| t.location_from_base),
            events,
            update_seconds: total - localization_seconds.unwrap_or(0.0),
            localization_seconds,
        })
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
            self.initialize(snapshot, frame, frame_index, events);
            return;
        };
        let need_change = !self.stay_in_current(snapshot, tracking);
        if self.move_along_edge(snapshot, need_change, events) {
            return;
        }
        if self.switch_to_localized(snapshot, need_change, events) {
            return;
        }
        if need_change {
            match self.mode {
                Mode::Mapping => self.add_location(snapshot, frame, frame_index, events),
                Mode::Localization => {
                    tracing::debug!("frame {frame_index}: outside every location, dead reckoning")
                }
            }
        }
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
        let best = self.last_localization.as_ref().and_then(|l| {
            l.matched
                .first()
                .map(|c| (c.location, l.location_from_base(c, snapshot.odom_from_base)))
        });
        if let Some((location, location_from_base)) = best {
            tracing::info!("frame {frame_index}: relocalized in location {location}");
            self.tracking = Some(Tracking {
                current: location,
                location_from_base,
            });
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

    /// Stage 1: true when the robot is still inside the current location (its origin's cell is
    /// observed, the IoU of the current grid with it is at least `iou_threshold`, and it is
    /// within `max_edge_length`). Periodically corrects the pose by matching against it.
    fn stay_in_current(&mut self, snapshot: &Snapshot, tracking: Tracking) -> bool {
        let Some(location_grid) = self.cache.grid(&self.map, tracking.current) else {
            return false;
        };
        if snapshot.stamp - self.last_correction_stamp >= self.config.topomap.pose_correction_period
        {
            self.last_correction_stamp = snapshot.stamp;
            if let Some(alignment) = self.match_along(
                &snapshot.grid,
                tracking.current,
                tracking.location_from_base,
            ) {
                self.stats.pose_corrections += 1;
                self.last_match = (
                    self.frame_index,
                    self.previous_stamp.unwrap_or(f64::NEG_INFINITY),
                );
                self.set_pose(alignment.candidate_from_reference);
            }
        }
        let location_from_base = self
            .tracking
            .map_or(tracking.location_from_base, |t| t.location_from_base);
        let stay = self.fits_location(&location_grid, &snapshot.grid, location_from_base);
        if !stay {
            tracing::debug!(
                "frame {}: leaving {} at {location_from_base:?}",
                self.frame_index - 1,
                tracking.current
            );
        }
        stay
    }

    /// The stay test of stage 1 for the robot at `location_from_base` in a location's grid:
    /// the robot's cell is observed in it, it is within `max_edge_length` of its origin and the
    /// IoU of the current grid with it reaches `iou_threshold`. Moves and switches use it too,
    /// so that the robot never enters a location it would leave at once.
    fn fits_location(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
    ) -> bool {
        self.overlaps(
            location_grid,
            grid,
            location_from_base,
            self.config.topomap.iou_threshold,
        )
    }

    /// The stay test with an IoU margin: entering a location asks for more overlap than
    /// staying in it, so that the robot does not flip between locations at the threshold.
    fn can_enter(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
    ) -> bool {
        let threshold = self.config.topomap.iou_threshold + ENTER_IOU_MARGIN;
        self.overlaps(location_grid, grid, location_from_base, threshold)
    }

    fn overlaps(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
        iou_threshold: f64,
    ) -> bool {
        location_grid.contains_point([location_from_base.x, location_from_base.y])
            && location_from_base.translation_norm() <= self.config.topomap.max_edge_length
            && location_grid.iou(grid, location_from_base) >= iou_threshold
    }

    /// Stage 2: moves to the nearest neighbour that the robot is closer to than to the current
    /// location's origin (any neighbour within `max_edge_length` once the current location is
    /// left), if scan matching along the edge confirms the odometry-predicted pose.
    fn move_along_edge(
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
        // Hysteresis keeps the robot from flipping between two locations that lie close
        // together, and favours the older of two copies of a place.
        let margin_for = |neighbour: LocationId| {
            if neighbour < tracking.current {
                OLDER_NEIGHBOUR_MARGIN
            } else {
                NEWER_NEIGHBOUR_MARGIN
            }
        };
        let mut candidates: Vec<(f64, LocationId, Pose2)> = self
            .map
            .neighbours(tracking.current)
            .iter()
            .map(|(neighbour, current_from_neighbour)| {
                let distance = current_from_neighbour.distance_to(&location_from_base);
                (distance, *neighbour, *current_from_neighbour)
            })
            .filter(|(distance, neighbour, _)| {
                *distance + margin_for(*neighbour) < own_distance
                    || (need_change && *distance <= self.config.topomap.max_edge_length)
            })
            .collect();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (distance, neighbour, current_from_neighbour) in
            candidates.into_iter().take(EDGE_MOVES_PER_FRAME)
        {
            let guess = current_from_neighbour.inverse() * location_from_base;
            let Some(alignment) = self.match_along(&snapshot.grid, neighbour, guess) else {
                continue;
            };
            let Some(grid) = self.cache.grid(&self.map, neighbour) else {
                continue;
            };
            let handover = distance + margin_for(neighbour) < own_distance;
            // Leaving a location for one just left is how a robot at the edge of both flips
            // between them every frame, compounding small match errors: only a handover may
            // go back.
            let just_left = self.left_location.is_some_and(|(left, frame)| {
                left == neighbour && self.frame_index - frame <= NO_RETURN_FRAMES
            });
            if !handover
                && (just_left
                    || !self.can_enter(&grid, &snapshot.grid, alignment.candidate_from_reference))
            {
                continue;
            }
            self.left_location = Some((tracking.current, self.frame_index));
            tracing::debug!(
                "moved along edge {} → {neighbour} (score {:.2})",
                tracking.current,
                alignment.score
            );
            self.tracking = Some(Tracking {
                current: neighbour,
                location_from_base: alignment.candidate_from_reference,
            });
            self.last_correction_stamp = snapshot.stamp;
            self.stats.edge_moves += 1;
            self.last_match = (
                self.frame_index,
                self.previous_stamp.unwrap_or(f64::NEG_INFINITY),
            );
            events.push(Event::MovedAlongEdge {
                from: tracking.current,
                to: neighbour,
            });
            return true;
        }
        false
    }

    /// Stage 3: switches to a localized location that passes the gates. A consistent one (close
    /// along the graph) is taken when the current location was left or the robot is nearer to
    /// its origin; a loop candidate is taken once a second localization confirms it, and the
    /// switch adds the closing edge.
    fn switch_to_localized(
        &mut self,
        snapshot: &Snapshot,
        need_change: bool,
        events: &mut Vec<Event>,
    ) -> bool {
        let Some(tracking) = self.tracking else {
            return false;
        };
        if let Some((location, location_from_base)) = self.confirm_pending_loop(snapshot) {
            self.close_loop(tracking, location, location_from_base, events);
            return true;
        }
        let Some(localization) = self.fresh_localization(snapshot.stamp) else {
            return false;
        };
        let localization_stamp = localization.stamp;
        let candidates: Vec<_> = localization
            .matched
            .iter()
            .map(|c| {
                (
                    *c,
                    localization.location_from_base(c, snapshot.odom_from_base),
                )
            })
            .collect();
        let robot = self.robot_state(snapshot, tracking);
        for (candidate, candidate_from_base) in candidates {
            if candidate.location == tracking.current {
                continue;
            }
            let verdict = gates::judge(
                &self.map,
                &robot,
                candidate.location,
                candidate_from_base,
                &self.config.topomap,
            );
            tracing::debug!(
                "frame {}: candidate {} (score {:.2}, strict {:.2}, {} inliers) from {}: {verdict:?}",
                self.frame_index - 1,
                candidate.location,
                candidate.score,
                candidate.strict_agreement,
                candidate.inliers,
                tracking.current
            );
            // Of two copies of a place, the older one is the map's: prefer it unless it is
            // much farther (see OLDER_NEIGHBOUR_MARGIN for the same rule along edges).
            let preference = if candidate.location < tracking.current {
                -OLDER_PREFERENCE
            } else {
                0.0
            };
            let nearer = candidate_from_base.translation_norm() + preference
                < tracking.location_from_base.translation_norm();
            let fits = self
                .cache
                .grid(&self.map, candidate.location)
                .is_some_and(|grid| self.can_enter(&grid, &snapshot.grid, candidate_from_base));
            let take = fits
                && match verdict {
                    Verdict::Rejected => false,
                    Verdict::Consistent => need_change || nearer,
                    Verdict::Loop => {
                        candidate.score >= self.config.topomap.loop_score_threshold
                            && candidate.strict_agreement
                                >= self.config.topomap.loop_strict_agreement
                            && self.loop_confirmed(
                                candidate.location,
                                candidate_from_base,
                                localization_stamp,
                                snapshot,
                            )
                    }
                };
            if !take {
                continue;
            }
            if verdict == Verdict::Loop {
                self.close_loop(tracking, candidate.location, candidate_from_base, events);
                return true;
            }
            let Some(candidate_from_base) = self.second_opinion(
                snapshot,
                candidate.location,
                candidate_from_base,
                candidate.along_prediction,
            ) else {
                continue;
            };
            let current_from_candidate =
                tracking.location_from_base * candidate_from_base.inverse();
            let linked = self.mode == Mode::Mapping
                && self.link(
                    tracking.current,
                    candidate.location,
                    current_from_candidate,
                    EdgeKind::Shortcut,
                );
            tracing::debug!(
                "switched {} → {} by localization (edge added: {linked})",
                tracking.current,
                candidate.location
            );
            events.push(Event::Relocalized {
                from: tracking.current,
                to: candidate.location,
            });
            self.switch_to(candidate.location, candidate_from_base);
            return true;
        }
        false
    }

    /// Matches a grid against a location starting from a predicted pose, with the along-edge
    /// matcher (corner features, spatial gating, jump thresholds).
    fn match_along(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        guess: Pose2,
    ) -> Option<Alignment> {
        let location_grid = self.cache.grid(&self.map, location)?;
        let features = self.cache.corners(&self.map, location, &self.edge_matcher);
        self.edge_matcher
            .align_with_guess(grid, &location_grid, &features, guess)
            .ok()
    }

    /// A second, independent match of a localized pose before it becomes an edge, by the
    /// other matcher: the corner matcher started from an ORB pose, or global ORB matching for
    /// a pose found along a graph prediction (which a wrong prediction could have misled). It
    /// must land within [`SECOND_OPINION_DISTANCE`] and [`SECOND_OPINION_ANGLE`]. Returns the
    /// pose of the along-edge match, the more precise of the two.
    fn second_opinion(
        &mut self,
        snapshot: &Snapshot,
        location: LocationId,
        location_from_base: Pose2,
        along_prediction: bool,
    ) -> Option<Pose2> {
        let other = if along_prediction {
            let grid = self.cache.grid(&self.map, location)?;
            let features = self.cache.orb(&self.map, location, &self.global_matcher);
            let snapshot_features = self.global_matcher.features(&snapshot.grid);
            self.global_matcher
                .align_features(&snapshot.grid, &snapshot_features, &grid, &features)
                .ok()?
                .candidate_from_reference
        } else {
            self.match_along(&snapshot.grid, location, location_from_base)?
                .candidate_from_reference
        };
        let turn = crate::pose::wrap_angle(other.theta - location_from_base.theta).abs();
        let agree = other.distance_to(&location_from_base) <= SECOND_OPINION_DISTANCE
            && turn <= SECOND_OPINION_ANGLE;
        agree.then_some(if along_prediction {
            location_from_base
        } else {
            other
        })
    }

    /// Links the current location with a confirmed loop candidate and moves there.
    fn close_loop(
        &mut self,
        tracking: Tracking,
        location: LocationId,
        location_from_base: Pose2,
        events: &mut Vec<Event>,
    ) {
        let current_from_location = tracking.location_from_base * location_from_base.inverse();
        if self.mode == Mode::Mapping {
            self.link(
                tracking.current,
                location,
                current_from_location,
                EdgeKind::LoopClosure,
            );
        }
        tracing::info!("loop closed between {} and {location}", tracking.current);
        self.stats.loop_closures += 1;
        events.push(Event::LoopClosure {
            from: tracking.current,
            to: location,
        });
        self.switch_to(location, location_from_base);
    }

    fn switch_to(&mut self, location: LocationId, location_from_base: Pose2) {
        self.last_match = (
            self.frame_index,
            self.previous_stamp.unwrap_or(f64::NEG_INFINITY),
        );
        self.tracking = Some(Tracking {
            current: location,
            location_from_base,
        });
        self.pending_closures.clear();
        self.last_localization = None;
    }

    /// Confirms the newest loop candidate proposed at an earlier frame by matching the current
    /// frame against it along its predicted pose (an independent scan and matcher).
    fn confirm_pending_loop(&mut self, snapshot: &Snapshot) -> Option<(LocationId, Pose2)> {
        let frame = self.frame_index.saturating_sub(1);
        let pending = self
            .pending_closures
            .iter_mut()
            .filter(|p| p.frame < frame && p.attempts < LOOP_CONFIRMATION_ATTEMPTS)
            .max_by_key(|p| p.frame)?;
        pending.attempts += 1;
        let (location, guess) = (
            pending.location,
            pending.location_from_base_at(snapshot.odom_from_base),
        );
        let alignment = self.match_along(&snapshot.grid, location, guess)?;
        (alignment.strict_agreement >= self.config.topomap.loop_strict_agreement)
            .then_some((location, alignment.candidate_from_reference))
    }

    /// Stage 4: a new location at the robot pose, linked to the current one by the odometry
    /// pose and to every consistently localized location by its matched pose.
    fn add_location(
        &mut self,
        snapshot: &Snapshot,
        frame: &Frame,
        frame_index: u64,
        events: &mut Vec<Event>,
    ) {
        let location = Location {
            grid: PackedGrid::pack(&snapshot.grid),
            descriptor: snapshot.descriptor.clone(),
            odom_from_location: snapshot.odom_from_base,
            odometer_at_creation: self.odometer,
            created_at_frame: frame_index,
            created_at_stamp: snapshot.stamp,
            truth: frame.truth,
        };
        let previous = self.tracking;
        let robot = previous.map(|tracking| self.robot_state(snapshot, tracking));
        let consistent: Vec<(LocationId, Pose2, bool)> =
            match (self.fresh_localization(snapshot.stamp), robot) {
                (Some(localization), Some(robot)) => localization
                    .matched
                    .iter()
                    .map(|c| {
                        (
                            c.location,
                            localization.location_from_base(c, snapshot.odom_from_base),
                            c.along_prediction,
                        )
                    })
                    .filter(|(location, location_from_base, _)| {
                        gates::judge(
                            &self.map,
                            &robot,
                            *location,
                            *location_from_base,
                            &self.config.topomap,
                        ) == Verdict::Consistent
                    })
                    .collect(),
                _ => Vec::new(),
            };
        let consistent: Vec<(LocationId, Pose2)> = consistent
            .into_iter()
            .filter_map(|(location, location_from_base, along_prediction)| {
                self.second_opinion(snapshot, location, location_from_base, along_prediction)
                    .map(|pose| (location, pose))
            })
            .collect();
        // The odometry link is only as good as the pose in the current location: correct it
        // against that location once more.
        let previous = previous.map(|tracking| {
            let corrected = self
                .match_along(
                    &snapshot.grid,
                    tracking.current,
                    tracking.location_from_base,
                )
                .map_or(tracking.location_from_base, |alignment| {
                    alignment.candidate_from_reference
                });
            Tracking {
                location_from_base: corrected,
                ..tracking
            }
        });
        let id = self.map.add_location(location);
        self.index.add(&snapshot.descriptor);
        let mut linked = Vec::new();
        if let Some(tracking) = previous {
            self.link(
                tracking.current,
                id,
                tracking.location_from_base,
                EdgeKind::Odometry,
            );
            linked.push(tracking.current);
        }
        for (location, location_from_base) in consistent {
            if self.link(
                id,
                location,
                location_from_base.inverse(),
                EdgeKind::Localized,
            ) {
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
        self.tracking = Some(Tracking {
            current: id,
            location_from_base: Pose2::IDENTITY,
        });
        self.last_correction_stamp = snapshot.stamp;
        self.last_localization = None;
    }

    /// True when an independent match confirms the loop candidate: a match from another
    /// localization, or of another location (the same one or one close along the graph to it)
    /// in the same localization. Otherwise the candidate is remembered for later.
    fn loop_confirmed(
        &mut self,
        location: LocationId,
        location_from_base: Pose2,
        localization_stamp: f64,
        snapshot: &Snapshot,
    ) -> bool {
        let max_age = self.config.topomap.localization_max_age;
        self.pending_closures
            .retain(|p| snapshot.stamp - p.stamp <= max_age);
        let independent =
            |p: &PendingClosure| p.stamp != localization_stamp || p.location != location;
        let confirmed = self.pending_closures.iter().any(|p| {
            independent(p)
                && p.confirmed_by(
                    &self.map,
                    location,
                    location_from_base,
                    snapshot.odom_from_base,
                    self.config.topomap.max_path_estimate_length,
                )
        });
        if !confirmed && !self.pending_closures.iter().any(|p| !independent(p)) {
            self.pending_closures.push(PendingClosure {
                location,
                location_from_base,
                odom_from_base: snapshot.odom_from_base,
                stamp: localization_stamp,
                frame: self.frame_index.saturating_sub(1),
                attempts: 0,
            });
        }
        confirmed
    }

    fn link(&mut self, u: LocationId, v: LocationId, u_from_v: Pose2, kind: EdgeKind) -> bool {
        let added = self.map.add_edge(u, v, u_from_v);
        if added {
            self.edge_origins.push(EdgeOrigin {
                u,
                v,
                kind,
                frame: self.frame_index.saturating_sub(1),
            });
        }
        added
    }

    fn run_localization(&mut self, snapshot: &Snapshot) {
        self.last_localization_stamp = Some(snapshot.stamp);
        let mut localization = localization::localize(
            snapshot,
            &self.map,
            &self.index,
            &self.global_matcher,
            &mut self.cache,
            self.config.place_recognition.top_k,
        );
        // Locations the graph places near the robot are verified along their predicted pose:
        // the along-edge matcher cannot slide far from it, so corridor aliasing cannot enter.
        for (location, predicted) in self.nearby_by_graph() {
            if localization.matched.iter().any(|c| c.location == location) {
                continue;
            }
            localization.retrieved.push(location);
            if let Some(alignment) = self.match_along(&snapshot.grid, location, predicted) {
                localization.matched.push(localization::LocalizedCandidate {
                    location,
                    location_from_snapshot: alignment.candidate_from_reference,
                    score: alignment.score,
                    inliers: alignment.inliers,
                    strict_agreement: alignment.strict_agreement,
                    along_prediction: true,
                });
            }
        }
        localization
            .matched
            .sort_by(|a, b| b.score.total_cmp(&a.score));
        self.stats.localizations += 1;
        if !localization.matched.is_empty() {
            self.stats.successful_localizations += 1;
        }
        self.last_localization = Some(localization);
    }

    /// Locations that the graph's own estimate places near the robot but that are not the
    /// current location or its neighbours (stage 2 handles those): candidates that place
    /// recognition may miss. The search radius grows with the path length, as path estimates
    /// accumulate edge errors.
    fn nearby_by_graph(&self) -> Vec<(LocationId, Pose2)> {
        let topomap = &self.config.topomap;
        let Some(tracking) = self.tracking.filter(|_| topomap.nearby_candidates > 0) else {
            return Vec::new();
        };
        let neighbours = self.map.neighbours(tracking.current);
        let mut nearby: Vec<(f64, LocationId, Pose2)> = self
            .map
            .reachable(tracking.current, NEARBY_SEARCH_PATH)
            .into_iter()
            .filter(|r| {
                r.location != tracking.current && neighbours.iter().all(|(n, _)| *n != r.location)
            })
            .filter_map(|r| {
                let location_from_base =
                    r.start_from_location.inverse() * tracking.location_from_base;
                let distance = location_from_base.translation_norm();
                let radius = topomap.max_edge_length * 0.6
                    + topomap.path_agreement_per_metre * r.path_length;
                (distance <= radius).then_some((distance, r.location, location_from_base))
            })
            .collect();
        nearby.sort_by(|a, b| a.0.total_cmp(&b.0));
        nearby
            .into_iter()
            .take(topomap.nearby_candidates)
            .map(|(_, location, location_from_base)| (location, location_from_base))
            .collect()
    }

    fn localization_due(&self, stamp: f64) -> bool {
        !self.map.is_empty()
            && self.tracking.is_some()
            && self
                .last_localization_stamp
                .is_none_or(|last| stamp - last >= self.config.topomap.localization_period)
    }

    /// The last localization if it is at most `localization_max_age` old. A localization
    /// taken before the current location changed is still usable: its poses are carried
    /// forward by odometry.
    fn fresh_localization(&self, stamp: f64) -> Option<&Localization> {
        self.last_localization
            .as_ref()
            .filter(|l| stamp - l.stamp <= self.config.topomap.localization_max_age)
    }

    fn robot_state(&self, snapshot: &Snapshot, tracking: Tracking) -> RobotState {
        RobotState {
            current: tracking.current,
            location_from_base: tracking.location_from_base,
            odom_from_base: snapshot.odom_from_base,
            odometer: self.odometer,
        }
    }

    fn set_pose(&mut self, location_from_base: Pose2) {
        if let Some(tracking) = &mut self.tracking {
            tracking.location_from_base = location_from_base;
        }
    }

    /// Advances `location_from_base` by the odometry increment `previous_from_current` and
    /// returns it; an increment longer than `max_odometry_jump` is not applied (scan matching
    /// recovers the pose).
    fn dead_reckon(&mut self, odom_from_base: Pose2, frame_index: u64) -> Option<Pose2> {
        let previous = self.previous_odometry.replace(odom_from_base)?;
        let increment = previous.between(&odom_from_base);
        if increment.translation_norm() > self.config.topomap.max_odometry_jump {
            tracing::warn!(
                "frame {frame_index}: odometry jumped {:.1} m; increment ignored",
                increment.translation_norm()
            );
            self.previous_scan = None;
            return None;
        }
        self.odometer += increment.translation_norm();
        if let Some(tracking) = &mut self.tracking {
            tracking.location_from_base = tracking.location_from_base * increment;
        }
        Some(increment)
    }

    /// Scan odometry (`scan_odometry`): the odometry increment is refined by matching the
    /// frame against the previous one along it. Consecutive scans overlap far more than a
    /// scan and a location do, so the heading drift of wheel odometry is caught every frame.
    /// It runs only when no match against a location has fixed the pose at the previous frame
    /// or within `pose_correction_period`, so that it costs nothing while those succeed.
    fn refine_increment(&mut self, grid: &LocalGrid, before: Pose2, increment: Pose2, stamp: f64) {
        let Some(previous_grid) = self.previous_scan.take() else {
            return;
        };
        let (matched_frame, matched_stamp) = self.last_match;
        if matched_frame.saturating_add(1) == self.frame_index
            || stamp - matched_stamp <= self.config.topomap.pose_correction_period
        {
            return;
        }
        let previous_features = self.edge_matcher.features(&previous_grid);
        let Ok(alignment) =
            self.edge_matcher
                .align_with_guess(grid, &previous_grid, &previous_features, increment)
        else {
            return;
        };
        if let Some(tracking) = &mut self.tracking
            && tracking.location_from_base == before * increment
        {
            tracking.location_from_base = before * alignment.candidate_from_reference;
        }
    }

    /// Stamps that go backwards are held at the latest stamp seen (with a warning), so that
    /// periods and ages stay meaningful on logs with coarse or non-monotonic time.
    fn monotonic_stamp(&mut self, stamp: f64, frame_index: u64) -> f64 {
        let stamp = match self.previous_stamp {
            Some(previous) if stamp < previous => {
                tracing::warn!(
                    "frame {frame_index}: time went backwards by {:.3} s; holding the clock",
                    previous - stamp
                );
                previous
            }
            _ => stamp,
        };
        self.previous_stamp = Some(stamp);
        stamp
    }
}
