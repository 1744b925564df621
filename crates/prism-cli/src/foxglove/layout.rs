//! A picture-only layout of a topological map: each component is laid out by composing edge
//! poses along a breadth-first tree from its first location, and the components are placed
//! side by side along x.

use prism_topomap::Pose2;
use prism_topomap::graph::TopoMap;
use std::collections::VecDeque;

/// Space between the laid-out components, metres.
const COMPONENT_GAP: f64 = 10.0;

/// `graph_from_location` for every location, in id order.
pub fn lay_out(map: &TopoMap) -> Vec<Pose2> {
    let mut poses: Vec<Option<Pose2>> = vec![None; map.len()];
    let mut next_x = 0.0;
    for root in 0..map.len() {
        if poses[root].is_some() {
            continue;
        }
        let component = breadth_first(map, root, &mut poses);
        let min_x = component
            .iter()
            .map(|&i| poses[i].unwrap().x)
            .fold(f64::INFINITY, f64::min);
        let max_x = component
            .iter()
            .map(|&i| poses[i].unwrap().x)
            .fold(f64::NEG_INFINITY, f64::max);
        let shift = Pose2::new(next_x - min_x, 0.0, 0.0);
        for &i in &component {
            poses[i] = poses[i].map(|p| shift * p);
        }
        next_x += max_x - min_x + COMPONENT_GAP;
    }
    poses.into_iter().map(|p| p.unwrap_or_default()).collect()
}

/// Places `root` at the identity and its component by composing edges; returns its members.
fn breadth_first(map: &TopoMap, root: usize, poses: &mut [Option<Pose2>]) -> Vec<usize> {
    poses[root] = Some(Pose2::IDENTITY);
    let mut members = vec![root];
    let mut queue = VecDeque::from([root]);
    while let Some(u) = queue.pop_front() {
        let graph_from_u = poses[u].expect("queued locations are placed");
        for &(v, u_from_v) in map.neighbours(u) {
            if poses[v].is_none() {
                poses[v] = Some(graph_from_u * u_from_v);
                members.push(v);
                queue.push_back(v);
            }
        }
    }
    members
}
