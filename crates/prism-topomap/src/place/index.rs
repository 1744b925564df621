//! Exact nearest-neighbour search over location descriptors by squared L2 distance, the
//! equivalent of the reference's faiss `IndexFlatL2`. Row `k` is the `k`-th added location.

/// One search result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Row of the index (the location id).
    pub row: usize,
    /// Squared L2 distance to the query.
    pub distance: f32,
}

/// A flat (brute-force) L2 index.
#[derive(Clone, Debug, Default)]
pub struct FlatIndex {
    dimension: usize,
    data: Vec<f32>,
}

impl FlatIndex {
    /// An empty index for descriptors of `dimension` values.
    pub fn new(dimension: usize) -> Self {
        Self {
            dimension,
            data: Vec::new(),
        }
    }

    /// Number of descriptors stored.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.dimension).unwrap_or(0)
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Appends a descriptor; a descriptor of the wrong length or with non-finite values is
    /// stored as all-infinite so that it never matches, keeping rows aligned with locations.
    pub fn add(&mut self, descriptor: &[f32]) {
        if descriptor.len() == self.dimension && descriptor.iter().all(|v| v.is_finite()) {
            self.data.extend_from_slice(descriptor);
        } else {
            self.data
                .extend(std::iter::repeat_n(f32::INFINITY, self.dimension));
        }
    }

    /// The `k` nearest rows, nearest first.
    pub fn search(&self, query: &[f32], k: usize) -> Vec<Neighbour> {
        if query.len() != self.dimension || self.dimension == 0 {
            return Vec::new();
        }
        let mut all: Vec<Neighbour> = self
            .data
            .chunks_exact(self.dimension)
            .enumerate()
            .map(|(row, stored)| Neighbour {
                row,
                distance: stored
                    .iter()
                    .zip(query)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum(),
            })
            .filter(|n| n.distance.is_finite())
            .collect();
        all.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        all.truncate(k);
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_nearest_first() {
        let mut index = FlatIndex::new(2);
        index.add(&[0.0, 0.0]);
        index.add(&[5.0, 5.0]);
        index.add(&[1.0, 0.0]);
        index.add(&[f32::NAN, 0.0]);
        let found = index.search(&[0.9, 0.1], 5);
        assert_eq!(
            found.iter().map(|n| n.row).collect::<Vec<_>>(),
            vec![2, 0, 1]
        );
        assert_eq!(index.len(), 4);
        assert!(index.search(&[1.0], 3).is_empty());
    }
}
