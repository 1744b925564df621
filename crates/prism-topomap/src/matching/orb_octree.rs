//! ORB-SLAM's keypoint distribution (`DistributeOctTree`, Mur-Artal et al.), as kornia-imgproc
//! 0.2 runs it inside its ORB detector: the octave's FAST candidates are split by a quadtree
//! until there are as many leaves as wanted keypoints, and each leaf keeps its strongest
//! candidate. Kept bit for bit, so that [`super::orb`] returns kornia's keypoints
//! (checked in `orb::tests`).

use std::ops::Range;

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

/// A candidate as the tree moves it: its column, its row and its index among the
/// candidates, packed in one word (column above row above index), so that partitioning a
/// node reads only its own keys.
#[derive(Clone, Copy, Debug, Default)]
struct Key(u64);

/// Bits of a [`Key`] that hold the candidate's index, and each of its two coordinates.
const INDEX_BITS: u32 = 24;
const COORDINATE_BITS: u32 = 20;

impl Key {
    /// The key of candidate `index`, `None` if a coordinate or the index does not fit.
    fn of(index: usize, candidate: &Candidate) -> Option<Key> {
        let fits = |value: usize, bits: u32| value < (1 << bits);
        (fits(index, INDEX_BITS)
            && fits(candidate.row, COORDINATE_BITS)
            && fits(candidate.col, COORDINATE_BITS))
        .then(|| {
            let (col, row) = (candidate.col as u64, candidate.row as u64);
            Key(col << (INDEX_BITS + COORDINATE_BITS) | row << INDEX_BITS | index as u64)
        })
    }

    /// The candidate's `(x, y)`: column and row.
    fn xy(self) -> (i32, i32) {
        let mask = (1 << COORDINATE_BITS) - 1;
        let col = self.0 >> (INDEX_BITS + COORDINATE_BITS);
        let row = (self.0 >> INDEX_BITS) & mask;
        (col as i32, row as i32)
    }

    /// The candidate's index.
    fn index(self) -> usize {
        (self.0 & ((1 << INDEX_BITS) - 1)) as usize
    }
}

/// A node of the quadtree: its corners (x = column, y = row) and the candidates inside, as
/// a range of the tree's key list (a node's keys in the order the candidates were given, so
/// the tree needs one list for all its nodes rather than one per node).
#[derive(Clone, Debug)]
struct Node {
    upper_left: (i32, i32),
    upper_right: (i32, i32),
    bottom_left: (i32, i32),
    bottom_right: (i32, i32),
    keys: Range<usize>,
}

impl Node {
    /// A node that holds one candidate or none is not split again.
    fn expandable(&self) -> bool {
        self.keys.len() > 1
    }

    /// The four quadrants (upper left, upper right, lower left, lower right), split at
    /// `ceil(width / 2)` and `ceil(height / 2)`; a candidate on the middle line goes right
    /// (or down). Their keys are appended to `keys`, each quadrant's in this node's order.
    fn divide(&self, keys: &mut Vec<Key>) -> [Node; 4] {
        let half_x = ((self.upper_right.0 - self.upper_left.0) as f32 / 2.0).ceil() as i32;
        let half_y = ((self.bottom_left.1 - self.upper_left.1) as f32 / 2.0).ceil() as i32;
        let mid_x = self.upper_left.0 + half_x;
        let mid_y = self.upper_left.1 + half_y;
        let quadrant = |key: Key| {
            let (x, y) = key.xy();
            usize::from(x >= mid_x) + 2 * usize::from(y >= mid_y)
        };
        let ranges = append_quadrants(keys, self.keys.clone(), quadrant);
        let [
            upper_left_keys,
            upper_right_keys,
            bottom_left_keys,
            bottom_right_keys,
        ] = ranges;
        let node = |upper_left, upper_right, bottom_left, bottom_right, keys| Node {
            upper_left,
            upper_right,
            bottom_left,
            bottom_right,
            keys,
        };
        [
            node(
                self.upper_left,
                (mid_x, self.upper_left.1),
                (self.upper_left.0, mid_y),
                (mid_x, mid_y),
                upper_left_keys,
            ),
            node(
                (mid_x, self.upper_left.1),
                self.upper_right,
                (mid_x, mid_y),
                (self.upper_right.0, mid_y),
                upper_right_keys,
            ),
            node(
                (self.upper_left.0, mid_y),
                (mid_x, mid_y),
                self.bottom_left,
                (mid_x, self.bottom_left.1),
                bottom_left_keys,
            ),
            node(
                (mid_x, mid_y),
                (self.upper_right.0, mid_y),
                (mid_x, self.bottom_left.1),
                self.bottom_right,
                bottom_right_keys,
            ),
        ]
    }
}

/// Appends the keys at positions `source` of `keys` to `keys` again, grouped by
/// `group_of(key)` (below `groups.len()`), each group in the keys' order, and sets `groups[g]`
/// to the positions of group `g`: a stable partition into the tree's one key list.
fn append_grouped(
    keys: &mut Vec<Key>,
    source: Range<usize>,
    group_of: impl Fn(Key) -> usize,
    groups: &mut [Range<usize>],
) {
    // Each group's size first (in `end`), then its place after the groups before it.
    groups.fill(0..0);
    for k in source.clone() {
        groups[group_of(keys[k])].end += 1;
    }
    let mut start = keys.len();
    for group in groups.iter_mut() {
        let size = group.end;
        *group = start..start;
        start += size;
    }
    keys.resize(start, Key::default());
    for k in source {
        let key = keys[k];
        let group = &mut groups[group_of(key)];
        keys[group.end] = key;
        group.end += 1;
    }
}

/// [`append_grouped`] into four groups (`quadrant(key) < 4`). With fewer than 2¹⁶ keys the
/// four counts and then the four next positions are packed in one `u64` (16 bits each): a
/// key's count or position is then a shift of a register, not an entry in memory that the
/// key before it has just written.
fn append_quadrants(
    keys: &mut Vec<Key>,
    source: Range<usize>,
    quadrant: impl Fn(Key) -> usize,
) -> [Range<usize>; 4] {
    let mut ranges: [Range<usize>; 4] = Default::default();
    if source.len() >= 1 << 16 {
        append_grouped(keys, source, quadrant, &mut ranges);
        return ranges;
    }
    let lane = |q: usize| 16 * q as u32;
    let field = |packed: u64, q: usize| ((packed >> lane(q)) & 0xFFFF) as usize;
    let counts = keys[source.clone()]
        .iter()
        .fold(0u64, |counts, key| counts + (1u64 << lane(quadrant(*key))));
    let first = keys.len();
    let mut start = first;
    for (q, range) in ranges.iter_mut().enumerate() {
        *range = start..start + field(counts, q);
        start = range.end;
    }
    keys.resize(start, Key::default());
    // Each quadrant's next position, relative to `first` (so that it fits its 16 bits).
    let mut next = ranges.iter().enumerate().fold(0u64, |next, (q, range)| {
        next | ((range.start - first) as u64) << lane(q)
    });
    for k in source {
        let key = keys[k];
        let q = quadrant(key);
        keys[first + field(next, q)] = key;
        next += 1u64 << lane(q);
    }
    ranges
}

/// Splits every node of `to_split` (indices into `nodes`, in that order) and replaces it by
/// its non-empty children, appended at the end after the split nodes are swap-removed
/// (highest index first). With `limit`, stops splitting once the nodes would number at
/// least `limit`. Returns the indices of the new children that can be split again.
fn split(
    nodes: &mut Vec<Node>,
    keys: &mut Vec<Key>,
    to_split: &[usize],
    limit: Option<usize>,
) -> Vec<usize> {
    let mut children = Vec::new();
    let mut expandable = Vec::new();
    let mut split = Vec::new();
    for &index in to_split {
        for child in nodes[index].divide(keys) {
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
    // The first nodes: `initial` columns of the rectangle, their keys in candidate order.
    let bin = |key: Key| (((key.xy().0 as f32 - min_x as f32) / step_x) as usize).min(initial - 1);
    let Some(mut keys) = candidates
        .iter()
        .enumerate()
        .map(|(index, candidate)| Key::of(index, candidate))
        .collect::<Option<Vec<Key>>>()
    else {
        // Too many candidates, or an image too large for a key: the strongest ones.
        let mut strongest = candidates.to_vec();
        strongest.sort_by(|a, b| b.response.total_cmp(&a.response));
        strongest.truncate(wanted);
        return strongest;
    };
    // Every round of splits appends about all the keys again, and the rounds number about
    // `log₄ wanted`: room for them at once rather than reallocations as the list grows.
    let rounds = (wanted.max(1).ilog2() / 2 + 2) as usize;
    keys.reserve(rounds * candidates.len());
    let mut columns = vec![0..0; initial];
    append_grouped(&mut keys, 0..candidates.len(), bin, &mut columns);
    let mut nodes: Vec<Node> = columns
        .into_iter()
        .enumerate()
        .map(|(i, keys)| Node {
            upper_left: (min_x + (step_x * i as f32) as i32, min_y),
            upper_right: (min_x + (step_x * (i + 1) as f32) as i32, min_y),
            bottom_left: (min_x + (step_x * i as f32) as i32, max_y),
            bottom_right: (min_x + (step_x * (i + 1) as f32) as i32, max_y),
            keys,
        })
        .collect();
    nodes.retain(|node| !node.keys.is_empty());

    while nodes.len() < wanted {
        let before = nodes.len();
        let splittable: Vec<usize> = (0..nodes.len())
            .filter(|i| nodes[*i].expandable())
            .collect();
        if splittable.is_empty() {
            break;
        }
        let mut last_made = split(&mut nodes, &mut keys, &splittable, None);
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
                last_made = split(&mut nodes, &mut keys, &by_size, Some(wanted));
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
            let keys = &keys[node.keys.clone()];
            let best = keys[1..].iter().fold(keys[0].index(), |best, key| {
                if candidates[key.index()].response > candidates[best].response {
                    key.index()
                } else {
                    best
                }
            });
            candidates[best]
        })
        .collect()
}
