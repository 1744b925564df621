//! Parameters, one struct per concern, each with defaults, loadable from TOML.
//!
//! Field names follow the authors' configuration
//! (`docs/reference-differences.md#configuration-names`) so that users of the original can
//! carry their settings across; `localization_frequency` is accepted as an alias of
//! `localization_period` (their name for what is a period, in seconds).

pub use crate::clock::ClockConfig;
pub use crate::config_check::ConfigError;
use crate::config_check::{check_keys, check_ranges};
use crate::grid::GridGeometry;
use serde::{Deserialize, Serialize};

/// Every parameter of the mapper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Local occupancy grids.
    pub grid: GridConfig,
    /// Place recognition and retrieval.
    pub place_recognition: PlaceRecognitionConfig,
    /// Global scan matching (ORB), used to verify localization candidates.
    pub scan_matching: MatcherConfig,
    /// Scan matching along an edge (corner features, odometry initial guess).
    pub scan_matching_along_edge: MatcherConfig,
    /// Graph maintenance.
    pub topomap: TopoMapConfig,
    /// Time where the frames' stamps are unusable.
    pub clock: ClockConfig,
}

/// Local grid parameters (Sec. IV-C).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Metres per cell.
    pub resolution: f64,
    /// Half-size of the square grid, metres.
    pub radius: f64,
    /// Returns farther than this from the robot are ignored, metres.
    pub max_range: f64,
    /// Cloud points at or below this height (robot frame) are floor, metres.
    pub floor_height: f64,
    /// Cloud points at or above this height are ceiling, metres.
    pub ceiling_height: f64,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            resolution: 0.1,
            radius: 18.0,
            max_range: 15.0,
            floor_height: -0.7,
            ceiling_height: 1.5,
        }
    }
}

impl GridConfig {
    /// The grid geometry these parameters describe.
    pub fn geometry(&self) -> GridGeometry {
        GridGeometry::new(self.resolution, self.radius)
    }
}

/// Which place descriptor to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceRecognitionModel {
    /// Scan Context-style polar height/occupancy descriptor (training-free).
    ScanContext,
    /// Histograms of pair distances and ranges of the returns (training-free).
    ShapeDistribution,
    /// The paper's MSSPlace-G, trained by `prism-topomap train-place`: camera images and the
    /// range data's bird's-eye view (`weights`, or the shipped depth-camera model).
    #[serde(rename = "mssplace_g", alias = "mssplace-g")]
    MssplaceG,
    /// The range branch of MSSPlace-G alone, trained on 2D laser scans (`weights`, or the
    /// shipped laser model): for robots with a planar laser and no cameras.
    #[serde(rename = "mssplace_laser", alias = "mssplace-laser")]
    MssplaceLaser,
}

/// Place recognition parameters (Sec. IV-B).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaceRecognitionConfig {
    /// Descriptor model: `scan_context`, `shape_distribution` (training-free), `mssplace_g`
    /// or `mssplace_laser` (learned, see `weights`).
    pub model: PlaceRecognitionModel,
    /// Number of nearest locations by the descriptor verified by scan matching (0 with
    /// `feature_votes` > 0: retrieval by votes alone).
    pub top_k: usize,
    /// Radial bins of the polar descriptor.
    pub num_rings: usize,
    /// Angular bins of the polar descriptor.
    pub num_sectors: usize,
    /// Outer radius of the polar descriptor, metres.
    pub max_radius: f64,
    /// Locations retrieved by the votes of the frame's ORB features over those of every
    /// location (`place::VoteIndex`, after MapClosures), besides the descriptor's `top_k`
    /// (0: none; `top_k + feature_votes` must be at least 1).
    pub feature_votes: usize,
    /// A stored ORB feature within this many bits of a frame's feature receives its vote.
    pub vote_distance: u32,
    /// Weight file of a learned `model` (SafeTensors from `train-place`); empty: the weights
    /// shipped with prism-topomap.
    pub weights: String,
}

impl Default for PlaceRecognitionConfig {
    fn default() -> Self {
        Self {
            model: PlaceRecognitionModel::ScanContext,
            top_k: 5,
            num_rings: 20,
            num_sectors: 60,
            max_radius: 15.0,
            feature_votes: 0,
            vote_distance: 40,
            weights: String::new(),
        }
    }
}

/// Feature detector of a scan matcher.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DetectorType {
    /// Oriented FAST + rotated BRIEF: rotation invariant, for matching without a guess.
    #[serde(rename = "ORB")]
    Orb,
    /// Harris corners with unsteered BRIEF and spatially gated matching, for matching with an
    /// initial guess (the reference's `HarrisWithDistance`).
    #[serde(rename = "HarrisWithDistance")]
    HarrisWithDistance,
}

/// Scan matcher parameters (Sec. IV-C, Algorithm 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatcherConfig {
    /// Feature detector.
    pub detector_type: DetectorType,
    /// A match is accepted when its fitness is at least this.
    pub score_threshold: f64,
    /// Algorithm 1's decreasing residual thresholds, metres.
    pub outlier_thresholds: Vec<f64>,
    /// Fewest inliers for a valid match.
    pub min_matches: usize,
    /// Lowe's ratio test: best distance < ratio · second best.
    pub ratio_test: f32,
    /// Most features per image.
    pub max_features: usize,
    /// Spatial gate of guided matching: a correspondence moves at most this far from the
    /// initial guess, metres (along-edge matcher only).
    pub search_radius: f64,
    /// An along-edge correction that moves the robot farther than this from the odometry
    /// prediction is rejected, metres.
    pub jump_threshold: f64,
    /// An along-edge correction that turns the robot more than this from the odometry
    /// prediction is rejected, radians.
    pub jump_angle_threshold: f64,
    /// ORB only: consensus sets of plain nearest-neighbour matches tried as extra seeds of
    /// Algorithm 1 besides the ratio-tested RANSAC seed (0: ratio-tested matches only). They
    /// find grids seen from far apart or turned by a large angle, whose correct matches the
    /// ratio test drops (they raise the Table IV recall), but on real logs they also find
    /// corridor-shifted poses that pass the loop-closure gates and become false edges, so
    /// the mapper does not use them by default.
    pub consensus_seeds: usize,
}

impl Default for MatcherConfig {
    fn default() -> Self {
        Self {
            detector_type: DetectorType::Orb,
            score_threshold: 0.6,
            outlier_thresholds: vec![2.5, 1.0, 0.5, 0.25, 0.25],
            min_matches: 5,
            ratio_test: 0.8,
            max_features: 500,
            search_radius: 1.5,
            jump_threshold: 0.5,
            jump_angle_threshold: 0.1,
            consensus_seeds: 0,
        }
    }
}

impl MatcherConfig {
    /// The along-edge matcher's defaults.
    pub fn along_edge() -> Self {
        Self {
            detector_type: DetectorType::HarrisWithDistance,
            score_threshold: 0.5,
            max_features: 400,
            ..Self::default()
        }
    }
}

/// Graph maintenance parameters (Sec. IV-A).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TopoMapConfig {
    /// Leave the current location when the share of the current grid's observed cells that
    /// the location observed too drops below this (the reference's name; it compares IoU, which
    /// penalises a location grid larger than one scan, as the fused grids are: see
    /// `fusion_path`). Entering a location asks for 0.02 more.
    pub iou_threshold: f64,
    /// Leave the current location when farther than this from its origin, metres.
    pub max_edge_length: f64,
    /// The robot is inside a location while an observed cell of its grid lies within this
    /// distance of the robot, metres (0: the robot's own cell must be observed, as in the
    /// reference). A robot a few centimetres behind the origin of a 180° scan is still there.
    pub inside_margin: f64,
    /// Seconds between two localizations.
    #[serde(alias = "localization_frequency")]
    pub localization_period: f64,
    /// A localization result older than this is not used, seconds.
    pub localization_max_age: f64,
    /// Localize in a worker thread: a frame's localization starts where it would run in the
    /// update, runs while the stay test and stage 2 match the current location and its
    /// neighbours, and is collected where a stage first reads it. The thread also computes a
    /// new location's features, and the frame's own for the next frame's scan odometry, while
    /// it waits for the next frame. The results are bit for bit those of the localization in the update (`false`);
    /// the frame is shorter by the overlap (`docs/results.md`, "Localization in a worker
    /// thread").
    pub localization_thread: bool,
    /// Base of the loop-closure drift gate (`mapper::drift::drift_tolerance`), metres.
    pub drift_offset: f64,
    /// A localized edge must agree with the graph's own path estimate within this, metres,
    /// plus `path_agreement_per_metre` per metre of that path.
    pub path_agreement: f64,
    /// Growth of `path_agreement` with the path length.
    pub path_agreement_per_metre: f64,
    /// Angular tolerance of the path agreement gate, radians, plus
    /// `path_agreement_angle_per_metre` per metre of the path.
    pub path_agreement_angle: f64,
    /// Growth of `path_agreement_angle` with the path length, radians per metre: edge heading
    /// errors add up along a path like the position errors do.
    pub path_agreement_angle_per_metre: f64,
    /// Paths up to this long are checked by the `path_agreement` tolerances (a consistent
    /// link); longer ones (a loop) by the cycle test with their edges' covariances, metres.
    pub max_path_estimate_length: f64,
    /// A localization match proposes a loop closure on its own with a score of at least this
    /// (at least `scan_matching.score_threshold`; stricter than the along-edge matcher's,
    /// which suffices for links the graph confirms) and `loop_strict_agreement`. A feature
    /// match below either is weak evidence: its loop needs one confirmation more than
    /// `loop_confirmations`, each from a later frame's global match. Chosen, with
    /// `loop_strict_agreement`, by leaving one building out (`scripts/leave_one_out.sh`,
    /// `docs/results.md`).
    pub loop_score_threshold: f64,
    /// A localization match proposes a loop closure on its own, or confirms one, with at
    /// least this share of walls within one cell of the location's walls (and
    /// `loop_score_threshold`); a confirmation along the proposal's prediction needs feature
    /// inliers and `loop_score_threshold` instead.
    pub loop_strict_agreement: f64,
    /// A loop closure found by global (ORB) matching is refused when a distinctly different
    /// pose explains the walls nearly as well: the rival's wall support over the winner's
    /// (`Alignment::ambiguity`) must not exceed this. Corridors and equal rooms fit two ways.
    /// Only rivals inside the drift region count (the search is confined to it); 1.0 turns
    /// the gate off.
    pub loop_max_ambiguity: f64,
    /// Later frames whose own matches must agree with a loop candidate (carried forward by
    /// odometry) before it closes the loop: each is an independent scan, so an aliased place
    /// that fits one scan must keep fitting as the robot moves. A candidate proposed by a
    /// weak match (below `loop_score_threshold` or `loop_strict_agreement`) needs one more.
    pub loop_confirmations: u32,
    /// Locations that the graph's own path estimate places near the robot, verified at each
    /// localization besides the `top_k` retrieved ones (0: place recognition only).
    pub nearby_candidates: usize,
    /// A nearby candidate that matching along its predicted pose does not place is matched
    /// globally (ORB) with up to this many consensus seeds besides the ratio-tested one,
    /// within the region that the graph's path error allows around the prediction
    /// (`path_agreement + path_agreement_per_metre · path length`). At a corner a 180° scan
    /// and an old location share a few walls, too few for the ratio test, and a prediction
    /// along an unclosed loop is metres off, beyond the along-edge matcher's reach. 0: no
    /// such match.
    pub nearby_consensus_seeds: usize,
    /// Refine each odometry increment by matching the frame against the previous one.
    pub scan_odometry: bool,
    /// Heading noise of the wheel odometry, a random walk, radians per √second: the
    /// dead-reckoning model of every drift gate (`mapper::drift`): how far a loop closure may
    /// lie from odometry, how much a match or scan odometry may correct the tracked pose. The
    /// default is the paper's large noise; raise it for worse odometry.
    pub odometry_heading_std: f64,
    /// Speed noise of the wheel odometry, metres per second (`mapper::drift`).
    pub odometry_speed_std: f64,
    /// Seconds between two corrections of the pose in the current location by scan matching.
    pub pose_correction_period: f64,
    /// Skip a frame whose odometry moved farther than this since the previous one, metres.
    pub max_odometry_jump: f64,
    /// Seconds between two autosaves of the map (0 disables autosave).
    pub autosave_period: f64,
    /// Scans of the last this many metres of travel complete a new location's grid where its
    /// creation scan saw nothing (the area behind a 180° laser), metres (0: the creation scan
    /// alone, as in the reference).
    pub fusion_path: f64,
    /// Leave the current location when no match has fixed the pose in it for this long,
    /// seconds: a new location, whose own scan the robot still sees, stops the drift.
    pub max_unverified_time: f64,
}

impl Default for TopoMapConfig {
    fn default() -> Self {
        Self {
            iou_threshold: 0.45,
            max_edge_length: 5.0,
            inside_margin: 0.5,
            localization_period: 0.5,
            localization_max_age: 5.0,
            localization_thread: true,
            drift_offset: 2.0,
            path_agreement: 1.0,
            path_agreement_per_metre: 0.05,
            path_agreement_angle: 0.2,
            path_agreement_angle_per_metre: 0.01,
            max_path_estimate_length: 20.0,
            loop_score_threshold: 0.6,
            loop_strict_agreement: 0.91,
            loop_max_ambiguity: 0.85,
            loop_confirmations: 1,
            nearby_candidates: 5,
            nearby_consensus_seeds: 8,
            scan_odometry: true,
            odometry_heading_std: 0.025,
            odometry_speed_std: 0.0075,
            pose_correction_period: 1.0,
            max_odometry_jump: 5.0,
            autosave_period: 60.0,
            fusion_path: 5.0,
            max_unverified_time: 3.0,
        }
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            grid: GridConfig::default(),
            place_recognition: PlaceRecognitionConfig::default(),
            scan_matching: MatcherConfig::default(),
            scan_matching_along_edge: MatcherConfig::along_edge(),
            topomap: TopoMapConfig::default(),
            clock: ClockConfig::default(),
        }
    }
}

impl Config {
    /// Reads a configuration from TOML; missing fields take their defaults. An unknown key
    /// (named with the closest known one) or a value out of its range is refused
    /// ([`crate::config_check`]).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        check_keys(text)?;
        let config: Config =
            toml::from_str(text).map_err(|e| ConfigError::Syntax(e.to_string()))?;
        check_ranges(&config)?;
        Ok(config)
    }

    /// Writes the configuration as TOML.
    pub fn to_toml(&self) -> String {
        // Serialising plain structs of numbers, strings and vectors cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_round_trip_and_reference_names() {
        let config = Config::default();
        let text = config.to_toml();
        assert!(
            text.contains("iou_threshold")
                && text.contains("outlier_thresholds")
                && text.contains("top_k")
        );
        assert_eq!(Config::from_toml(&text).unwrap(), config);
        // A partial file keeps the other defaults; the reference's period name is accepted.
        let partial = Config::from_toml("[topomap]\nlocalization_frequency = 2.0\n").unwrap();
        assert_eq!(partial.topomap.localization_period, 2.0);
        assert_eq!(
            partial.scan_matching_along_edge.detector_type,
            DetectorType::HarrisWithDistance
        );
        assert!(Config::from_toml("[topomap]\nno_such_key = 1\n").is_err());
    }
}
