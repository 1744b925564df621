//! The path follower: along a polyline, turn towards the next vertex in steps of at most
//! [`STEP_TURN`], then move straight in steps of at most [`STEP_LENGTH`]; every step is one
//! pose. The last step of a turn or a straight is the remainder, so the robot follows the
//! polyline exactly.

use super::{STEP_LENGTH, STEP_TURN};
use prism_topomap::Pose2;
use prism_topomap::pose::wrap_angle;

/// The poses of driving `points` in order, starting at the first facing the second.
pub(super) fn follow(points: &[[f64; 2]]) -> Vec<Pose2> {
    let Some(&first) = points.first() else {
        return Vec::new();
    };
    let initial_heading = points
        .iter()
        .find(|p| (p[0] - first[0]).hypot(p[1] - first[1]) > 1e-6)
        .map_or(0.0, |p| (p[1] - first[1]).atan2(p[0] - first[0]));
    let mut pose = Pose2::new(first[0], first[1], initial_heading);
    let mut poses = vec![pose];
    for target in &points[1..] {
        let (dx, dy) = (target[0] - pose.x, target[1] - pose.y);
        let distance = dx.hypot(dy);
        if distance < 1e-6 {
            continue;
        }
        let bearing = dy.atan2(dx);
        loop {
            let error = wrap_angle(bearing - pose.theta);
            if error.abs() < 1e-9 {
                break;
            }
            pose = Pose2::new(
                pose.x,
                pose.y,
                pose.theta + error.clamp(-STEP_TURN, STEP_TURN),
            );
            poses.push(pose);
        }
        let steps = (distance / STEP_LENGTH).ceil() as usize;
        for k in 1..=steps {
            let along = (k as f64 * STEP_LENGTH).min(distance);
            pose = Pose2::new(
                target[0] - dx + along * bearing.cos(),
                target[1] - dy + along * bearing.sin(),
                bearing,
            );
            poses.push(pose);
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_never_exceed_the_limits_and_reach_each_vertex() {
        let poses = follow(&[[0.0, 0.0], [1.05, 0.0], [1.05, -2.0]]);
        for pair in poses.windows(2) {
            let step = pair[0].between(&pair[1]);
            assert!(step.translation_norm() <= STEP_LENGTH + 1e-9);
            assert!(step.theta.abs() <= STEP_TURN + 1e-9);
        }
        let last = poses.last().unwrap();
        assert!((last.x - 1.05).abs() < 1e-9 && (last.y + 2.0).abs() < 1e-9);
        // 11 steps, 18 turns of 5° (90°), 20 steps.
        assert_eq!(poses.len(), 1 + 11 + 18 + 20);
    }
}
