//! The graph of locations (Sec. IV; how it differs from the authors' graph:
//! `docs/reference-differences.md#graph-and-edges`).
//!
//! A location keeps its grid (packed), its place descriptor and, for pictures and the
//! odometry drift gate only, the odometry pose at which it was created. An edge `(u, v)`
//! stores `u_from_v`, the pose of v's frame in u's frame; the reverse direction stores its
//! exact inverse. There are no global coordinates: a location's pose relative to another is
//! known only through a path of edges.
//!
//! Every edge carries the covariance of `u_from_v` (in u's frame; the reverse direction holds
//! its first-order inverse, [`crate::uncertainty`]), so a path's composition comes with its
//! accumulated uncertainty: the loop-closure gate tests a match against it.

use crate::grid::PackedGrid;
use crate::pose::Pose2;
use crate::uncertainty::{Covariance, UncertainPose, within_chi_square_99};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

/// Index of a location in its map (insertion order, never reused).
pub type LocationId = usize;

/// One location (node) of the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Location {
    /// The local occupancy grid, in the location's frame.
    pub grid: PackedGrid,
    /// The place descriptor of the frame that created the location.
    pub descriptor: Vec<f32>,
    /// Odometry pose of the robot when the location was created (`odom_from_location`).
    /// Used for pictures and the odometry drift gate; never as a global pose.
    pub odom_from_location: Pose2,
    /// Distance the robot had travelled by odometry when the location was created, metres.
    pub odometer_at_creation: f64,
    /// 0-based index of the input frame that created it.
    pub created_at_frame: u64,
    /// Stamp of that frame, seconds.
    pub created_at_stamp: f64,
    /// Reference pose of that frame (`world_from_location`) when the input had one; for
    /// pictures and evaluation only.
    pub truth: Option<Pose2>,
}

/// One undirected edge, as exported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// First location.
    pub u: LocationId,
    /// Second location.
    pub v: LocationId,
    /// Pose of v's frame in u's frame.
    pub u_from_v: Pose2,
    /// Covariance of `u_from_v`, in u's frame.
    pub covariance: Covariance,
}

/// Covariance of an edge whose uncertainty was not recorded (maps of format version 1): a
/// scan match's variance of (0.1 m, 1°) once, plus once per metre of edge length.
pub fn default_edge_covariance(u_from_v: &Pose2) -> Covariance {
    let scale = 1.0 + u_from_v.translation_norm();
    Covariance::isotropic(0.1, 1f64.to_radians()).scaled(scale)
}

/// A path through the graph.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphPath {
    /// Locations from start to goal.
    pub locations: Vec<LocationId>,
    /// Sum of the edges' translation lengths, metres.
    pub length: f64,
    /// Composition of the edges along the path: `start_from_goal`.
    pub start_from_goal: Pose2,
    /// Covariance of `start_from_goal`, the edges' covariances composed along the path.
    pub covariance: Covariance,
}

/// The topological map: locations and edges.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TopoMap {
    locations: Vec<Location>,
    adjacency: Vec<Vec<(LocationId, Pose2)>>,
    /// Covariance of each adjacency entry's `u_from_neighbour`, in the same order.
    covariances: Vec<Vec<Covariance>>,
}

impl TopoMap {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a location and returns its id.
    pub fn add_location(&mut self, location: Location) -> LocationId {
        self.locations.push(location);
        self.adjacency.push(Vec::new());
        self.covariances.push(Vec::new());
        self.locations.len() - 1
    }

    /// Adds the edge `(u, v)` with `u_from_v` and its inverse, with the
    /// [`default_edge_covariance`]. Returns false (and changes nothing) for a self-loop, an
    /// unknown id, a non-finite pose or an existing edge: the first edge between two
    /// locations is kept.
    pub fn add_edge(&mut self, u: LocationId, v: LocationId, u_from_v: Pose2) -> bool {
        let covariance = default_edge_covariance(&u_from_v);
        self.add_uncertain_edge(u, v, UncertainPose::new(u_from_v, covariance))
    }

    /// [`Self::add_edge`] with the covariance of `u_from_v`; a non-finite covariance is
    /// refused too.
    pub fn add_uncertain_edge(
        &mut self,
        u: LocationId,
        v: LocationId,
        u_from_v: UncertainPose,
    ) -> bool {
        if u == v
            || u >= self.len()
            || v >= self.len()
            || !u_from_v.pose.is_finite()
            || !u_from_v.covariance.is_finite()
            || self.edge(u, v).is_some()
        {
            return false;
        }
        let v_from_u = u_from_v.inverse();
        self.adjacency[u].push((v, u_from_v.pose));
        self.covariances[u].push(u_from_v.covariance);
        self.adjacency[v].push((u, v_from_u.pose));
        self.covariances[v].push(v_from_u.covariance);
        true
    }

    /// Updates the existing edge `(u, v)` by an independent measurement of `u_from_v` (a
    /// later match that placed the robot in both locations): the Kalman update
    /// [`UncertainPose::fused_with`], applied only when the measurement passes the 99 %
    /// chi-square test against the edge under both covariances, and knows the heading better
    /// than the edge does (the heading is what an odometry link after a pause gets wrong, and
    /// later matches of the same edge share the tracked pose, so that an equal one would
    /// count the same evidence twice). Returns the updated edge, `None` when nothing changed.
    pub fn refine_edge(
        &mut self,
        u: LocationId,
        v: LocationId,
        measurement: UncertainPose,
    ) -> Option<UncertainPose> {
        let edge = self.uncertain_edge(u, v)?;
        let informative = measurement.covariance.0[2][2] < edge.covariance.0[2][2];
        if !informative || !within_chi_square_99(edge.disagreement(&measurement)) {
            return None;
        }
        let fused = edge.fused_with(&measurement)?;
        self.set_edge(u, v, fused);
        Some(fused)
    }

    /// Shares the heading error of the cycle that a new edge `(u, v)`, measured as `u_from_v`,
    /// is about to close among the edges of the shortest path between them (up to
    /// `max_length` metres): [`crate::heading_cycle::share_heading_error`]. Returns the
    /// heading innovation, `None` when nothing changed (no path, or a path that the
    /// measurement contradicts).
    pub fn share_cycle_heading_error(
        &mut self,
        u: LocationId,
        v: LocationId,
        u_from_v: &UncertainPose,
        max_length: f64,
    ) -> Option<f64> {
        let path = self.shortest_path(u, v, max_length)?;
        let pairs: Vec<(LocationId, LocationId)> = path
            .locations
            .windows(2)
            .map(|pair| (pair[0], pair[1]))
            .collect();
        let mut edges: Vec<UncertainPose> = pairs
            .iter()
            .map(|&(a, b)| self.uncertain_edge(a, b))
            .collect::<Option<_>>()?;
        let innovation = crate::heading_cycle::share_heading_error(&mut edges, u_from_v)?;
        for (&(a, b), edge) in pairs.iter().zip(&edges) {
            self.set_edge(a, b, *edge);
        }
        Some(innovation)
    }

    /// Replaces the existing edge `(u, v)` by `u_from_v`, and `(v, u)` by its inverse.
    fn set_edge(&mut self, u: LocationId, v: LocationId, u_from_v: UncertainPose) {
        for (from, to, pose) in [(u, v, u_from_v), (v, u, u_from_v.inverse())] {
            if let Some(index) = self.adjacency[from].iter().position(|(w, _)| *w == to) {
                self.adjacency[from][index].1 = pose.pose;
                self.covariances[from][index] = pose.covariance;
            }
        }
    }

    /// `u_from_v` with its covariance when the edge exists.
    pub fn uncertain_edge(&self, u: LocationId, v: LocationId) -> Option<UncertainPose> {
        let index = self.adjacency.get(u)?.iter().position(|(w, _)| *w == v)?;
        Some(UncertainPose::new(
            self.adjacency[u][index].1,
            self.covariances[u][index],
        ))
    }

    /// Number of locations.
    pub fn len(&self) -> usize {
        self.locations.len()
    }

    /// True when the map has no location.
    pub fn is_empty(&self) -> bool {
        self.locations.is_empty()
    }

    /// A location by id.
    pub fn location(&self, id: LocationId) -> Option<&Location> {
        self.locations.get(id)
    }

    /// All locations in id order.
    pub fn locations(&self) -> &[Location] {
        &self.locations
    }

    /// `u_from_v` when the edge exists.
    pub fn edge(&self, u: LocationId, v: LocationId) -> Option<Pose2> {
        self.adjacency
            .get(u)?
            .iter()
            .find(|(w, _)| *w == v)
            .map(|(_, pose)| *pose)
    }

    /// Neighbours of `u` with `u_from_neighbour`.
    pub fn neighbours(&self, u: LocationId) -> &[(LocationId, Pose2)] {
        self.adjacency.get(u).map_or(&[], Vec::as_slice)
    }

    /// Every edge once, with `u < v`.
    pub fn edges(&self) -> Vec<Edge> {
        let mut edges = Vec::new();
        for (u, (list, covariances)) in self.adjacency.iter().zip(&self.covariances).enumerate() {
            for ((v, u_from_v), covariance) in list.iter().zip(covariances) {
                if u < *v {
                    edges.push(Edge {
                        u,
                        v: *v,
                        u_from_v: *u_from_v,
                        covariance: *covariance,
                    });
                }
            }
        }
        edges
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.adjacency.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// Number of connected components (0 for an empty map).
    pub fn components(&self) -> usize {
        let mut seen = vec![false; self.len()];
        let mut components = 0;
        for start in 0..self.len() {
            if seen[start] {
                continue;
            }
            components += 1;
            let mut queue = VecDeque::from([start]);
            seen[start] = true;
            while let Some(u) = queue.pop_front() {
                for (v, _) in &self.adjacency[u] {
                    if !seen[*v] {
                        seen[*v] = true;
                        queue.push_back(*v);
                    }
                }
            }
        }
        components
    }

    /// Dijkstra shortest path by edge translation length; stops early at the goal and gives
    /// up beyond `max_length` metres.
    pub fn shortest_path(
        &self,
        start: LocationId,
        goal: LocationId,
        max_length: f64,
    ) -> Option<GraphPath> {
        if start >= self.len() || goal >= self.len() {
            return None;
        }
        let mut distance = vec![f64::INFINITY; self.len()];
        let mut previous: Vec<Option<LocationId>> = vec![None; self.len()];
        let mut heap = BinaryHeap::new();
        distance[start] = 0.0;
        heap.push(Visit {
            distance: 0.0,
            location: start,
        });
        while let Some(Visit {
            distance: d,
            location: u,
        }) = heap.pop()
        {
            if u == goal {
                break;
            }
            if d > distance[u] || d > max_length {
                continue;
            }
            for (v, u_from_v) in &self.adjacency[u] {
                let candidate = d + u_from_v.translation_norm();
                if candidate < distance[*v] {
                    distance[*v] = candidate;
                    previous[*v] = Some(u);
                    heap.push(Visit {
                        distance: candidate,
                        location: *v,
                    });
                }
            }
        }
        if !distance[goal].is_finite() || distance[goal] > max_length {
            return None;
        }
        let mut locations = vec![goal];
        while let Some(before) = previous[*locations.last()?] {
            locations.push(before);
        }
        locations.reverse();
        let mut start_from_goal = UncertainPose::exact(Pose2::IDENTITY);
        for pair in locations.windows(2) {
            start_from_goal = start_from_goal.compose(&self.uncertain_edge(pair[0], pair[1])?);
        }
        Some(GraphPath {
            locations,
            length: distance[goal],
            start_from_goal: start_from_goal.pose,
            covariance: start_from_goal.covariance,
        })
    }
}

/// A location reached from a start location by a shortest path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reached {
    /// The location.
    pub location: LocationId,
    /// Composition of the edges along the shortest path: `start_from_location`.
    pub start_from_location: Pose2,
    /// Length of that path, metres.
    pub path_length: f64,
}

impl TopoMap {
    /// Every location within `max_length` metres of `start` along the graph, with its pose
    /// composed along the shortest-path tree (Dijkstra), nearest first.
    pub fn reachable(&self, start: LocationId, max_length: f64) -> Vec<Reached> {
        if start >= self.len() {
            return Vec::new();
        }
        let mut best = vec![f64::INFINITY; self.len()];
        let mut pose = vec![Pose2::IDENTITY; self.len()];
        let mut done = vec![false; self.len()];
        let mut heap = BinaryHeap::new();
        let mut out = Vec::new();
        best[start] = 0.0;
        heap.push(Visit {
            distance: 0.0,
            location: start,
        });
        while let Some(Visit {
            distance,
            location: u,
        }) = heap.pop()
        {
            if done[u] || distance > max_length {
                continue;
            }
            done[u] = true;
            out.push(Reached {
                location: u,
                start_from_location: pose[u],
                path_length: distance,
            });
            for (v, u_from_v) in &self.adjacency[u] {
                let candidate = distance + u_from_v.translation_norm();
                if candidate < best[*v] {
                    best[*v] = candidate;
                    pose[*v] = pose[u] * *u_from_v;
                    heap.push(Visit {
                        distance: candidate,
                        location: *v,
                    });
                }
            }
        }
        out
    }
}

#[derive(PartialEq)]
struct Visit {
    distance: f64,
    location: LocationId,
}

impl Eq for Visit {}

impl Ord for Visit {
    fn cmp(&self, other: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap and Dijkstra pops the nearest first.
        other
            .distance
            .total_cmp(&self.distance)
            .then(other.location.cmp(&self.location))
    }
}

impl PartialOrd for Visit {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{GridGeometry, LocalGrid};

    fn location() -> Location {
        Location {
            grid: PackedGrid::pack(&LocalGrid::unknown(GridGeometry::new(0.1, 1.0))),
            descriptor: vec![0.0; 4],
            odom_from_location: Pose2::IDENTITY,
            odometer_at_creation: 0.0,
            created_at_frame: 0,
            created_at_stamp: 0.0,
            truth: None,
        }
    }

    #[test]
    fn edges_are_stored_both_ways_and_paths_compose() {
        let mut map = TopoMap::new();
        let ids: Vec<_> = (0..4).map(|_| map.add_location(location())).collect();
        let a_from_b = Pose2::new(2.0, 0.0, 0.5);
        let b_from_c = Pose2::new(1.0, 1.0, -0.2);
        assert!(map.add_edge(ids[0], ids[1], a_from_b));
        assert!(map.add_edge(ids[1], ids[2], b_from_c));
        assert!(
            !map.add_edge(ids[1], ids[0], Pose2::IDENTITY),
            "first edge wins"
        );
        assert!(!map.add_edge(ids[2], ids[2], Pose2::IDENTITY));
        assert_eq!(map.edge(ids[1], ids[0]), Some(a_from_b.inverse()));
        assert_eq!(map.components(), 2);
        let path = map.shortest_path(ids[0], ids[2], 100.0).unwrap();
        assert_eq!(path.locations, vec![0, 1, 2]);
        let expected = a_from_b * b_from_c;
        assert!(path.start_from_goal.distance_to(&expected) < 1e-12);
        assert!((path.length - (2.0 + 2f64.sqrt())).abs() < 1e-12);
        assert!(map.shortest_path(ids[0], ids[3], 100.0).is_none());
        assert!(map.shortest_path(ids[0], ids[2], 1.0).is_none());
        assert_eq!(map.edges().len(), 2);
    }

    /// An odometry link that drifted in heading is pulled towards a sharper match of the same
    /// edge; a match that contradicts it, or one that knows the heading no better, changes
    /// nothing.
    #[test]
    fn a_sharper_consistent_match_refines_an_edge() {
        let mut map = TopoMap::new();
        let (a, b) = (map.add_location(location()), map.add_location(location()));
        let drifted =
            UncertainPose::new(Pose2::new(3.0, 0.0, 0.25), Covariance::isotropic(0.5, 0.2));
        assert!(map.add_uncertain_edge(a, b, drifted));
        let blunt = UncertainPose::new(Pose2::new(3.0, 0.0, 0.0), Covariance::isotropic(0.5, 0.3));
        assert!(map.refine_edge(a, b, blunt).is_none());
        let wrong =
            UncertainPose::new(Pose2::new(3.0, 0.0, 2.0), Covariance::isotropic(0.05, 0.01));
        assert!(map.refine_edge(a, b, wrong).is_none());
        assert_eq!(map.uncertain_edge(a, b), Some(drifted));

        let sharp =
            UncertainPose::new(Pose2::new(3.1, 0.1, 0.0), Covariance::isotropic(0.05, 0.01));
        let refined = map
            .refine_edge(a, b, sharp)
            .expect("consistent and sharper");
        assert!(refined.pose.theta.abs() < 0.01, "{refined:?}");
        assert!(refined.covariance.heading_std() < 0.011);
        let reverse = map.uncertain_edge(b, a).unwrap();
        assert!(reverse.pose.distance_to(&refined.pose.inverse()) < 1e-12);
        assert!(
            map.refine_edge(a, b, sharp).is_none(),
            "the same evidence counts once"
        );
    }
}
