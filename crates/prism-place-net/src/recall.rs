//! Average recall by Table III's protocol (Sec. V-A) on a rendered dataset: every frame queries
//! the other frames of its own world, the frames of its own spot excluded; a query succeeds at
//! k when one of its k nearest descriptors (L2) lies within 5 m. Recalls are averaged over the
//! worlds, as the paper averages over its test scenes.

use crate::dataset::PlaceDataset;
use serde::Serialize;

/// A retrieved frame this near the query is a match, metres.
pub const MATCH_DISTANCE: f64 = 5.0;

/// Average recall at 1 and at 5.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Recall {
    /// AR@1.
    pub ar1: f64,
    /// AR@5.
    pub ar5: f64,
    /// Queries.
    pub queries: usize,
}

fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The recall of `descriptors` (one per frame of `data`, in order).
pub fn recall(data: &PlaceDataset, descriptors: &[Vec<f32>]) -> Recall {
    let mut per_world = Vec::new();
    let mut queries = 0;
    for world in 0..data.worlds.len() {
        let frames: Vec<usize> = (0..data.len())
            .filter(|&i| data.samples[i].world == world)
            .collect();
        if frames.len() < 2 {
            continue;
        }
        let (mut hits1, mut hits5) = (0usize, 0usize);
        for &query in &frames {
            let own = &data.samples[query];
            let mut ranked: Vec<(f32, usize)> = frames
                .iter()
                .filter(|&&other| data.samples[other].spot != own.spot)
                .map(|&other| {
                    (
                        squared_distance(&descriptors[query], &descriptors[other]),
                        other,
                    )
                })
                .collect();
            let top = ranked.len().min(5);
            if top == 0 {
                continue;
            }
            ranked.select_nth_unstable_by(top - 1, |a, b| a.0.total_cmp(&b.0));
            ranked[..top].sort_by(|a, b| a.0.total_cmp(&b.0));
            let near = |&(_, other): &(f32, usize)| {
                let p = data.samples[other].position;
                (p[0] - own.position[0]).hypot(p[1] - own.position[1]) <= MATCH_DISTANCE
            };
            hits1 += usize::from(near(&ranked[0]));
            hits5 += usize::from(ranked[..top].iter().any(near));
        }
        let n = frames.len() as f64;
        per_world.push((hits1 as f64 / n, hits5 as f64 / n));
        queries += frames.len();
    }
    let worlds = per_world.len().max(1) as f64;
    Recall {
        ar1: per_world.iter().map(|r| r.0).sum::<f64>() / worlds,
        ar5: per_world.iter().map(|r| r.1).sum::<f64>() / worlds,
        queries,
    }
}
