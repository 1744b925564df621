//! Mutations of a file's bytes for the property tests: cut at a point, bytes overwritten or
//! flipped, a span removed or repeated.

use proptest::prelude::*;

/// One change to a file.
#[derive(Clone, Debug)]
pub enum Mutation {
    Cut(usize),
    Overwrite(usize, Vec<u8>),
    Flip(usize, u8),
    Remove(usize, usize),
    Repeat(usize, usize),
}

/// A mutation whose removed or repeated spans are shorter than `span` bytes.
pub fn mutation(span: usize) -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Cut),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(at, bytes)| Mutation::Overwrite(at, bytes)),
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Mutation::Flip(at, mask)),
        (any::<usize>(), 1..span).prop_map(|(at, n)| Mutation::Remove(at, n)),
        (any::<usize>(), 1..span).prop_map(|(at, n)| Mutation::Repeat(at, n)),
    ]
}

/// `bytes` with `mutations` applied in turn (positions wrap around the current length).
pub fn mutate(bytes: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for mutation in mutations {
        let len = out.len();
        if len == 0 {
            break;
        }
        match mutation {
            Mutation::Cut(at) => out.truncate(at % len),
            Mutation::Overwrite(at, new) => {
                for (k, byte) in new.iter().enumerate() {
                    out[(at % len + k) % len] = *byte;
                }
            }
            Mutation::Flip(at, mask) => out[at % len] ^= mask,
            Mutation::Remove(at, n) => {
                let start = at % len;
                out.drain(start..(start + n).min(len));
            }
            Mutation::Repeat(at, n) => {
                let start = at % len;
                let span = out[start..(start + n).min(len)].to_vec();
                out.splice(start..start, span);
            }
        }
    }
    out
}
