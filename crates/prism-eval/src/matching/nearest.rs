//! Nearest-point queries over a grid's occupied cells, by bucketing the points in square
//! buckets of [`BUCKET`] metres and scanning the buckets that the search radius touches.

use std::collections::HashMap;

/// Bucket side, metres.
const BUCKET: f64 = 0.5;

/// Points bucketed for radius-limited nearest-neighbour search.
pub struct NearestPoints {
    buckets: HashMap<(i64, i64), Vec<[f64; 2]>>,
}

impl NearestPoints {
    /// Buckets `points`.
    pub fn new(points: &[[f64; 2]]) -> Self {
        let mut buckets: HashMap<(i64, i64), Vec<[f64; 2]>> = HashMap::new();
        for p in points {
            buckets.entry(key(*p)).or_default().push(*p);
        }
        Self { buckets }
    }

    /// The nearest point within `radius` of `query`.
    pub fn nearest(&self, query: [f64; 2], radius: f64) -> Option<[f64; 2]> {
        let reach = (radius / BUCKET).ceil() as i64;
        let (bx, by) = key(query);
        let mut best: Option<([f64; 2], f64)> = None;
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                let Some(points) = self.buckets.get(&(bx + dx, by + dy)) else {
                    continue;
                };
                for p in points {
                    let d = (p[0] - query[0]).hypot(p[1] - query[1]);
                    if d <= radius && best.is_none_or(|(_, b)| d < b) {
                        best = Some((*p, d));
                    }
                }
            }
        }
        best.map(|(p, _)| p)
    }
}

impl NearestPoints {
    /// Every point within `radius` of `query`.
    pub fn within(&self, query: [f64; 2], radius: f64) -> Vec<[f64; 2]> {
        let reach = (radius / BUCKET).ceil() as i64;
        let (bx, by) = key(query);
        let mut found = Vec::new();
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                if let Some(points) = self.buckets.get(&(bx + dx, by + dy)) {
                    found.extend(
                        points
                            .iter()
                            .filter(|p| (p[0] - query[0]).hypot(p[1] - query[1]) <= radius),
                    );
                }
            }
        }
        found
    }
}

fn key(p: [f64; 2]) -> (i64, i64) {
    (
        (p[0] / BUCKET).floor() as i64,
        (p[1] / BUCKET).floor() as i64,
    )
}
