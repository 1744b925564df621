//! Poses over time from a bag: a timed trajectory interpolated at each scan's stamp, and the
//! static transform tree (`/tf_static`) that gives the sensors' mounting.

use super::messages::Transform3;
use prism_topomap::Pose2;
use prism_topomap::pose::wrap_angle;
use std::collections::HashMap;

/// Samples `(stamp_ns, pose)` of one moving frame, sorted by time.
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    samples: Vec<(i64, Pose2)>,
}

impl Trajectory {
    /// A trajectory from samples in any order; non-finite poses are dropped.
    pub fn new(mut samples: Vec<(i64, Pose2)>) -> Self {
        samples.retain(|(_, pose)| pose.is_finite());
        samples.sort_by_key(|&(stamp, _)| stamp);
        Trajectory { samples }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The pose at `stamp_ns`: the sample itself at a sample's stamp, linear interpolation of
    /// the translation and of the wrapped heading difference between two samples, and the end
    /// sample up to `tolerance_ns` beyond either end. `None` further out.
    pub fn at(&self, stamp_ns: i64, tolerance_ns: i64) -> Option<Pose2> {
        let after = self.samples.partition_point(|&(t, _)| t < stamp_ns);
        let next = self.samples.get(after);
        if let Some(&(t, pose)) = next
            && t == stamp_ns
        {
            return Some(pose);
        }
        let previous = after.checked_sub(1).map(|i| self.samples[i]);
        match (previous, next) {
            (Some((t0, a)), Some(&(t1, b))) => {
                // In i128: stamps are whatever the bag says, and their differences may not fit.
                let s = (i128::from(stamp_ns) - i128::from(t0)) as f64
                    / (i128::from(t1) - i128::from(t0)) as f64;
                Some(Pose2::new(
                    a.x + s * (b.x - a.x),
                    a.y + s * (b.y - a.y),
                    a.theta + s * wrap_angle(b.theta - a.theta),
                ))
            }
            (Some((t0, a)), None) if stamp_ns.saturating_sub(t0) <= tolerance_ns => Some(a),
            (None, Some(&(t1, b))) if t1.saturating_sub(stamp_ns) <= tolerance_ns => Some(b),
            _ => None,
        }
    }
}

/// The static transforms: for each child frame, its parent and `parent_from_child`.
#[derive(Clone, Debug, Default)]
pub struct StaticTree {
    parents: HashMap<String, (String, Transform3)>,
}

impl StaticTree {
    /// Adds (or replaces) the transform of `child` in `parent`.
    pub fn insert(&mut self, parent: &str, child: &str, parent_from_child: Transform3) {
        if parent != child && parent_from_child.is_finite() {
            self.parents
                .insert(child.to_string(), (parent.to_string(), parent_from_child));
        }
    }

    /// `root_from_frame`, walking up the tree from `frame` to `root`; `None` when `root` is
    /// not above `frame`.
    pub fn resolve(&self, root: &str, frame: &str) -> Option<Transform3> {
        let mut transform = Transform3::default();
        let mut current = frame.to_string();
        for _ in 0..=self.parents.len() {
            if current == root {
                return Some(transform);
            }
            let (parent, parent_from_current) = self.parents.get(&current)?;
            transform = parent_from_current.compose(&transform);
            current = parent.clone();
        }
        None
    }

    /// Every `parent → child` edge, for error messages.
    pub fn edges(&self) -> Vec<String> {
        let mut edges: Vec<String> = self
            .parents
            .iter()
            .map(|(child, (parent, _))| format!("{parent} → {child}"))
            .collect();
        edges.sort();
        edges
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_exact_at_samples_and_wraps_headings() {
        let trajectory = Trajectory::new(vec![
            (2_000, Pose2::new(2.0, 0.0, -3.0)),
            (1_000, Pose2::new(0.0, 0.0, 3.0)),
        ]);
        assert_eq!(trajectory.at(1_000, 0), Some(Pose2::new(0.0, 0.0, 3.0)));
        let middle = trajectory.at(1_500, 0).unwrap();
        assert!((middle.x - 1.0).abs() < 1e-12);
        // From 3 rad to −3 rad the short way is through π.
        assert!(middle.theta.abs() > 3.1, "{}", middle.theta);
        assert_eq!(trajectory.at(2_050, 100), Some(Pose2::new(2.0, 0.0, -3.0)));
        assert_eq!(trajectory.at(2_200, 100), None);
        assert_eq!(trajectory.at(0, 100), None);
    }

    #[test]
    fn static_transforms_compose_up_the_tree() {
        let mut tree = StaticTree::default();
        tree.insert(
            "base_link",
            "mount",
            Transform3::from_pose2(Pose2::new(1.0, 0.0, 0.5)),
        );
        tree.insert(
            "mount",
            "laser",
            Transform3::from_pose2(Pose2::new(0.2, 0.0, 0.0)),
        );
        let base_from_laser = tree.resolve("base_link", "laser").unwrap().to_pose2();
        let expected = Pose2::new(1.0, 0.0, 0.5) * Pose2::new(0.2, 0.0, 0.0);
        assert!(base_from_laser.distance_to(&expected) < 1e-12);
        assert!(tree.resolve("base_link", "camera").is_none());
        assert_eq!(tree.resolve("laser", "laser"), Some(Transform3::default()));
    }
}
