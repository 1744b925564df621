//! Reproducible pseudo-random numbers for the tests' images (xorshift64).

/// `count` pseudo-random `u64`s from `seed`.
pub fn random_words(seed: u64, count: usize) -> impl Iterator<Item = u64> {
    let mut state = seed | 1;
    (0..count).map(move |_| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    })
}

/// `count` pseudo-random intensities from `seed`, about one in `one_in` lit and the rest dark
/// (wall images are mostly dark).
pub fn sparse_pixels(seed: u64, count: usize, one_in: u64) -> Vec<u8> {
    random_words(seed, count)
        .map(|word| {
            if word % one_in == 0 {
                (word >> 8) as u8
            } else {
                0
            }
        })
        .collect()
}
