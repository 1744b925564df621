//! Exploration tours (issue: Habitat's path follower): waypoints covering every room, paths
//! on the clearance-inflated free grid, smoothed, driven in discrete steps of at most
//! [`STEP_LENGTH`] forward or [`STEP_TURN`] of rotation, one frame per step at [`STEP_RATE`].

mod coverage;
mod follower;
mod planner;

use crate::distance;
use crate::world::World;
use prism_topomap::Pose2;
use thiserror::Error;

/// The robot's radius plus a safety margin: paths keep at least this far from obstacles, m.
pub const ROBOT_CLEARANCE: f32 = 0.3;
/// Longest forward step, metres.
pub const STEP_LENGTH: f64 = 0.1;
/// Largest turn per step, radians (5°).
pub const STEP_TURN: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Steps per second.
pub const STEP_RATE: f64 = 15.0;

/// Why a tour could not be planned.
#[derive(Debug, Error)]
pub enum TourError {
    /// A waypoint is not in reachable free space.
    #[error("waypoint ({0:.2}, {1:.2}) is not reachable with {ROBOT_CLEARANCE} m clearance")]
    Unreachable(f64, f64),
    /// The world has no free space wide enough for the robot.
    #[error("no free space with {ROBOT_CLEARANCE} m clearance for the robot")]
    NoRoom,
}

/// A driven trajectory: the true pose at every step.
#[derive(Clone, Debug)]
pub struct Tour {
    /// `world_from_base` at every step, in order.
    pub poses: Vec<Pose2>,
    /// The waypoints visited, in order.
    pub waypoints: Vec<[f64; 2]>,
}

impl Tour {
    /// An automatic exploration tour from the most open point of the world: every known room's
    /// most open point and enough coverage waypoints that every free cell is seen within the
    /// view radius (1.75–3.5 m), visited greedily in order of geodesic distance, then back to the
    /// start.
    pub fn explore(world: &World) -> Result<Self, TourError> {
        let clearance = distance::clearance(world);
        let start = distance::most_open_cell(&clearance);
        if clearance[start] < ROBOT_CLEARANCE {
            return Err(TourError::NoRoom);
        }
        let reachable = distance::reachable(world, &clearance, ROBOT_CLEARANCE, start);
        let targets = coverage::waypoints(world, &clearance, &reachable);
        let planner = planner::Planner::new(world, &clearance, &reachable);
        let (width, _) = world.dimensions();
        let start_point = world.centre_of(start % width, start / width);
        let path = planner.greedy_tour(start_point, targets);
        Ok(Self::drive(&path.points, path.visited))
    }

    /// A tour through the given waypoints in order, from the first.
    pub fn through(world: &World, waypoints: &[[f64; 2]]) -> Result<Self, TourError> {
        let clearance = distance::clearance(world);
        let Some(&first) = waypoints.first() else {
            return Ok(Self {
                poses: Vec::new(),
                waypoints: Vec::new(),
            });
        };
        let start = world
            .cell_of(first)
            .map(|(c, r)| world.index(c, r))
            .ok_or(TourError::Unreachable(first[0], first[1]))?;
        let reachable = distance::reachable(world, &clearance, ROBOT_CLEARANCE, start);
        let planner = planner::Planner::new(world, &clearance, &reachable);
        let mut points = vec![first];
        for pair in waypoints.windows(2) {
            let leg = planner
                .path(pair[0], pair[1])
                .ok_or(TourError::Unreachable(pair[1][0], pair[1][1]))?;
            points.extend(leg.into_iter().skip(1));
        }
        Ok(Self::drive(&points, waypoints.to_vec()))
    }

    fn drive(points: &[[f64; 2]], waypoints: Vec<[f64; 2]>) -> Self {
        Self {
            poses: follower::follow(points),
            waypoints,
        }
    }

    /// Length of the driven path, metres.
    pub fn length(&self) -> f64 {
        self.poses
            .windows(2)
            .map(|pair| pair[0].distance_to(&pair[1]))
            .sum()
    }

    /// Stamp of step `k`, seconds.
    pub fn stamp(step: usize) -> f64 {
        step as f64 / STEP_RATE
    }
}
