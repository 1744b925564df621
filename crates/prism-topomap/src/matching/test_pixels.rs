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
