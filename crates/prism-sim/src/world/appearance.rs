//! Surface colours: a seeded tint per 1 m block of wall with a vertical stripe texture, a
//! checkered floor and a plain ceiling, so that camera images carry place information.

/// An 8-bit RGB colour.
pub type Rgb = [u8; 3];

/// Side of the blocks that share one wall tint, metres.
const TINT_BLOCK: f64 = 1.0;

/// A 64-bit mix (SplitMix64 finaliser), deterministic across platforms.
pub(crate) fn mix(mut value: u64) -> u64 {
    value = value.wrapping_add(0x9e37_79b9_7f4a_7c15);
    value = (value ^ (value >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    value = (value ^ (value >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    value ^ (value >> 31)
}

pub(super) fn wall_colour(seed: u64, point: [f64; 2], z: f64) -> Rgb {
    let bx = (point[0] / TINT_BLOCK).floor() as i64 as u64;
    let by = (point[1] / TINT_BLOCK).floor() as i64 as u64;
    let hash = mix(seed ^ mix(bx.wrapping_mul(0x1000_0000_01b3) ^ by));
    let base = [
        90 + (hash & 0x7f) as u8,
        90 + ((hash >> 8) & 0x7f) as u8,
        90 + ((hash >> 16) & 0x7f) as u8,
    ];
    // Stripes: a band every 0.25 m along the wall and a darker skirting board.
    let along = point[0] + point[1];
    let stripe = ((along / 0.25).floor() as i64).rem_euclid(2) == 0 && (hash >> 24) & 1 == 1;
    let factor = if z < 0.1 {
        0.5
    } else if stripe {
        0.8
    } else {
        1.0
    };
    base.map(|channel| (f64::from(channel) * factor) as u8)
}

pub(super) fn floor_colour(point: [f64; 2], ceiling: bool) -> Rgb {
    if ceiling {
        return [225, 225, 220];
    }
    let checker = ((point[0] / 0.5).floor() as i64 + (point[1] / 0.5).floor() as i64) % 2 == 0;
    if checker {
        [120, 100, 80]
    } else {
        [140, 120, 95]
    }
}
