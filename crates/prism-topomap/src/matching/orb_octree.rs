//! ORB-SLAM's keypoint distribution (`DistributeOctTree`, Mur-Artal et al.), as kornia-imgproc
//! 0.2 runs it inside its ORB detector: the octave's FAST candidates are split by a quadtree
//! until there are as many leaves as wanted keypoints, and each leaf keeps its strongest
//! candidate. Kept bit for bit, so that [`super::orb`] returns kornia's keypoints
//! (checked in `orb::tests`).

/// A FAST candidate of one octave: pixel `(row, col)` and its FAST response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Pixel row.
    pub row: usize,
    /// Pixel column.
    pub col: usize,
    /// FAST score.
    pub response: f32,
}

/// A node of the quadtree: its corners (x = column, y = row) and the candidates inside.
#[derive(Clone, Debug)]
struct Node {
    upper_left: (i32, i32),
    upper_right: (i32, i32),
    bottom_left: (i32, i32),
    bottom_right: (i32, i32),
    keys: Vec<usize>,
}

impl Node {
    /// A node that holds one candidate or none is not split again.
    fn expandable(&self) -> bool {
        self.keys.len() > 1
    }

    /// The four quadrants (upper left, upper right, lower left, lower right), split at
    /// `ceil(width / 2)` and `ceil(height / 2)`; a candidate on the middle line goes right
    /// (or down).
    fn divide(&self, candidates: &[Candidate]) -> [Node; 4] {
        let half_x = ((self.upper_right.0 - self.upper_left.0) as f32 / 2.0).ceil() as i32;
        let half_y = ((self.bottom_left.1 - self.upper_left.1) as f32 / 2.0).ceil() as i32;
        let mid_x = self.upper_left.0 + half_x;
        let mid_y = self.upper_left.1 + half_y;
        let node = |upper_left, upper_right, bottom_left, bottom_right| Node {
            upper_left,
            upper_right,
            bottom_left,
            bottom_right,
            keys: Vec::new(),
        };
        let mut children = [
            node(
                self.upper_left,
                (mid_x, self.upper_left.1),
                (self.upper_left.0, mid_y),
                (mid_x, mid_y),
            ),
            node(
                (mid_x, self.upper_left.1),
                self.upper_right,
                (mid_x, mid_y),
                (self.upper_right.0, mid_y),
            ),
            node(
                (self.upper_left.0, mid_y),
                (mid_x, mid_y),
                self.bottom_left,
                (mid_x, self.bottom_left.1),
            ),
            node(
                (mid_x, mid_y),
                (self.upper_right.0, mid_y),
                (mid_x, self.bottom_left.1),
                self.bottom_right,
            ),
        ];
        for &key in &self.keys {
            let (x, y) = (candidates[key].col as i32, candidates[key].row as i32);
            let quadrant = usize::from(x >= mid_x) + 2 * usize::from(y >= mid_y);
            children[quadrant].keys.push(key);
        }
        children
    }
}

/// Splits every node of `to_split` (indices into `nodes`, in that order) and replaces it by
/// its non-empty children, appended at the end after the split nodes are swap-removed
/// (highest index first). With `limit`, stops splitting once the nodes would number at
/// least `limit`. Returns the indices of the new children that can be split again.
fn split(
    nodes: &mut Vec<Node>,
    to_split: &[usize],
    candidates: &[Candidate],
    limit: Option<usize>,
) -> Vec<usize> {
    let mut children = Vec::new();
    let mut expandable = Vec::new();
    let mut split = Vec::new();
    for &index in to_split {
        for child in nodes[index].divide(candidates) {
            if child.keys.is_empty() {
                continue;
            }
            if child.expandable() {
                expandable.push(children.len());
            }
            children.push(child);
        }
        split.push(index);
        if limit.is_some_and(|limit| nodes.len() - split.len() + children.len() >= limit) {
            break;
        }
    }
    split.sort_unstable_by(|a, b| b.cmp(a));
    for index in split {
        nodes.swap_remove(index);
    }
    let base = nodes.len();
    nodes.extend(children);
    expandable.into_iter().map(|offset| base + offset).collect()
}

/// At most about `wanted` candidates spread over the rectangle `[min_x, max_x] ×
/// [min_y, max_y]` (x = column, y = row): ORB-SLAM's quadtree (see the module doc).
///
/// Every round splits all splittable nodes. When a round leaves fewer than `wanted` nodes
/// but another full round would overshoot (each split adds up to three nodes), the nodes
/// made by the last round are split largest first until `wanted` is reached.
pub fn distribute(
    candidates: &[Candidate],
    (min_x, max_x): (i32, i32),
    (min_y, max_y): (i32, i32),
    wanted: usize,
) -> Vec<Candidate> {
    if candidates.is_empty() || wanted == 0 {
        return Vec::new();
    }
    let width = (max_x - min_x).max(1) as f32;
    let height = (max_y - min_y).max(1) as f32;
    let initial = ((width / height).round() as usize).max(1);
    let step_x = width / initial as f32;
    let mut nodes: Vec<Node> = (0..initial)
        .map(|i| Node {
            upper_left: (min_x + (step_x * i as f32) as i32, min_y),
            upper_right: (min_x + (step_x * (i + 1) as f32) as i32, min_y),
            bottom_left: (min_x + (step_x * i as f32) as i32, max_y),
            bottom_right: (min_x + (step_x * (i + 1) as f32) as i32, max_y),
            keys: Vec::new(),
        })
        .collect();
    for (key, candidate) in candidates.iter().enumerate() {
        let bin = ((candidate.col as f32 - min_x as f32) / step_x) as usize;
        nodes[bin.min(initial - 1)].keys.push(key);
    }
    nodes.retain(|node| !node.keys.is_empty());

    while nodes.len() < wanted {
        let before = nodes.len();
        let splittable: Vec<usize> = (0..nodes.len())
            .filter(|i| nodes[*i].expandable())
            .collect();
        if splittable.is_empty() {
            break;
        }
        let mut last_made = split(&mut nodes, &splittable, candidates, None);
        if nodes.len() >= wanted || nodes.len() == before {
            break;
        }
        if before + 3 * splittable.len() > wanted {
            loop {
                let round_before = nodes.len();
                if last_made.is_empty() {
                    break;
                }
                // Largest first; equal sizes in reverse order of creation (a stable ascending
                // sort, walked backwards).
                let mut by_size: Vec<usize> = last_made.clone();
                by_size.sort_by_key(|i| nodes[*i].keys.len());
                by_size.reverse();
                last_made = split(&mut nodes, &by_size, candidates, Some(wanted));
                if nodes.len() >= wanted || nodes.len() == round_before {
                    break;
                }
            }
            break;
        }
    }

    nodes
        .iter()
        .map(|node| {
            // The first of equally strong candidates.
            let best = node.keys[1..].iter().fold(node.keys[0], |best, &key| {
                if candidates[key].response > candidates[best].response {
                    key
                } else {
                    best
                }
            });
            candidates[best]
        })
        .collect()
}
