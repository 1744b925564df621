//! Place recognition by voting binary features over the map, after MapClosures (Gupta et al.,
//! ICRA 2024): every stored place keeps the ORB descriptors of its grid; a query's
//! descriptors look up their near neighbours among all of them, and each place is scored by
//! the query features that found a neighbour in it.
//!
//! The lookup is multi-index hashing (Norouzi et al., CVPR 2012): a 256-bit descriptor is cut
//! into [`CHUNKS`] 16-bit substrings, each indexing a table. Two descriptors within Hamming
//! distance `d < CHUNKS` share at least one substring exactly (pigeonhole), so every such
//! neighbour is found; farther ones are found when a substring happens to survive, with
//! probability `1 − (1 − (1 − d/256)^16)^16`. Candidates are then checked by their full
//! distance against `max_distance`.
//!
//! A query feature that finds neighbours in `n` places gives each of them `1/n` of a vote
//! (an inverse document frequency): a corner that every corridor has counts for little, and
//! a substring that hundreds of stored features share is not looked up at all.

use crate::matching::features::BinaryDescriptor;
use std::collections::HashMap;

/// Substrings a descriptor is cut into, one hash table each.
const CHUNKS: usize = 16;
/// A substring shared by more stored descriptors than this is skipped: it says nothing about
/// place. A fixed cap rather than one that grows with the index: the measurement on the
/// densest shared log is in docs/experiments.md.
const MAX_BUCKET: usize = 256;

/// The feature-vote index over stored places.
#[derive(Clone, Debug, Default)]
pub struct VoteIndex {
    descriptors: Vec<BinaryDescriptor>,
    places: Vec<u32>,
    tables: Vec<HashMap<u16, Vec<u32>>>,
}

impl VoteIndex {
    /// An empty index.
    pub fn new() -> Self {
        Self {
            descriptors: Vec::new(),
            places: Vec::new(),
            tables: vec![HashMap::new(); CHUNKS],
        }
    }

    /// Number of stored descriptors.
    pub fn len(&self) -> usize {
        self.descriptors.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.descriptors.is_empty()
    }

    /// Stores the descriptors of `place`.
    pub fn add(&mut self, place: u32, descriptors: &[BinaryDescriptor]) {
        for descriptor in descriptors {
            let id = self.descriptors.len() as u32;
            self.descriptors.push(*descriptor);
            self.places.push(place);
            for (chunk, table) in self.tables.iter_mut().enumerate() {
                table
                    .entry(substring(descriptor, chunk))
                    .or_default()
                    .push(id);
            }
        }
    }

    /// The places among those `allowed` scored by the votes of `query`'s descriptors
    /// (neighbours within `max_distance` bits), best first.
    pub fn vote(
        &self,
        query: &[BinaryDescriptor],
        max_distance: u32,
        allowed: impl Fn(u32) -> bool,
    ) -> Vec<(u32, f64)> {
        let mut scores: HashMap<u32, f64> = HashMap::new();
        let mut candidates: Vec<u32> = Vec::new();
        let mut found: Vec<u32> = Vec::new();
        for descriptor in query {
            candidates.clear();
            for (chunk, table) in self.tables.iter().enumerate() {
                if let Some(bucket) = table.get(&substring(descriptor, chunk))
                    && bucket.len() <= MAX_BUCKET
                {
                    candidates.extend_from_slice(bucket);
                }
            }
            // A stored descriptor sharing several substrings with the query is checked once.
            candidates.sort_unstable();
            candidates.dedup();
            found.clear();
            found.extend(candidates.iter().filter_map(|&id| {
                let place = self.places[id as usize];
                (allowed(place)
                    && hamming(descriptor, &self.descriptors[id as usize]) <= max_distance)
                    .then_some(place)
            }));
            found.sort_unstable();
            found.dedup();
            let weight = 1.0 / found.len().max(1) as f64;
            for place in &found {
                *scores.entry(*place).or_default() += weight;
            }
        }
        let mut ranked: Vec<(u32, f64)> = scores.into_iter().collect();
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        ranked
    }
}

fn substring(descriptor: &BinaryDescriptor, chunk: usize) -> u16 {
    u16::from_le_bytes([descriptor[2 * chunk], descriptor[2 * chunk + 1]])
}

/// Bits in which two descriptors differ.
pub fn hamming(a: &BinaryDescriptor, b: &BinaryDescriptor) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn descriptor(seed: u64) -> BinaryDescriptor {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        std::array::from_fn(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state as u8
        })
    }

    #[test]
    fn finds_every_neighbour_closer_than_the_chunk_count() {
        let mut index = VoteIndex::new();
        let stored: Vec<BinaryDescriptor> = (0..200).map(descriptor).collect();
        index.add(0, &stored[..100]);
        index.add(1, &stored[100..]);
        // Flip 15 bits, one in each of 15 chunks: one chunk stays intact.
        let mut query = stored[150];
        for chunk in 0..15 {
            query[2 * chunk] ^= 1;
        }
        let ranked = index.vote(&[query], 20, |_| true);
        assert_eq!(ranked, vec![(1, 1.0)]);
        assert!(index.vote(&[query], 20, |place| place != 1).is_empty());
        assert!(index.vote(&[query], 10, |_| true).is_empty());
    }

    #[test]
    fn a_feature_every_place_has_is_not_looked_up() {
        let mut index = VoteIndex::new();
        for place in 0..=MAX_BUCKET as u32 {
            index.add(place, &[descriptor(7)]);
        }
        index.add(999, &[descriptor(8)]);
        assert!(index.vote(&[descriptor(7)], 0, |_| true).is_empty());
        assert_eq!(index.vote(&[descriptor(8)], 0, |_| true), vec![(999, 1.0)]);
    }

    #[test]
    fn a_feature_found_in_several_places_splits_its_vote() {
        let mut index = VoteIndex::new();
        index.add(3, &[descriptor(1), descriptor(2)]);
        index.add(4, &[descriptor(1)]);
        let ranked = index.vote(&[descriptor(1), descriptor(2)], 0, |_| true);
        assert_eq!(ranked, vec![(3, 1.5), (4, 0.5)]);
        assert_eq!(index.len(), 3);
    }
}
