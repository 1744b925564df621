//! The map file, the configuration and `Mapper::update` on random, truncated and mutated
//! input: a clear error or a logged skip, never a panic. The map file and configuration
//! mutations start from real files: a map of the Intel excerpt and the default configuration.
//!
//! `PROPTEST_CASES=N` sets the number of cases of each file property (default 1000; a quarter
//! of it for the frames);
//! `docs/results.md` gives the figure of a 10⁶-case run.

mod common;

use common::mutation::{mutate, mutation};
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::map_file;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Frame, LaserScan, Mapper, Mode, PointCloud, Pose2, RangeData};
use proptest::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

/// The map file of the first 80 frames of the Intel excerpt.
fn real_map_file() -> &'static Vec<u8> {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let source = OdometrySource {
            kind: LogKind::Corrected,
            noise: NoiseLevel::Large,
            seed: 0,
        };
        let config = Config::default();
        let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
        let mut mapper = Mapper::new(config);
        for frame in loaded.frames().take(80) {
            let _ = mapper.update(&frame);
        }
        assert!(mapper.map().len() > 2);
        map_file::encode(&mapper.map_contents()).unwrap()
    })
}

/// The map file of `real_map_file` with its encoded contents (before compression) mutated,
/// then compressed and checksummed again: what reaches the decoder and the graph's checks.
fn with_mutated_contents(mutations: &[common::mutation::Mutation]) -> Vec<u8> {
    use std::io::{Read, Write};
    let file = real_map_file();
    let (header, payload) = file.split_at(24);
    let mut encoded = Vec::new();
    flate2::read::DeflateDecoder::new(payload)
        .read_to_end(&mut encoded)
        .unwrap();
    let mutated = mutate(&encoded, mutations);
    let mut encoder = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::fast());
    encoder.write_all(&mutated).unwrap();
    let payload = encoder.finish().unwrap();
    let mut bytes = header[..12].to_vec();
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    bytes
}

/// A map that decodes is usable: a localizer starts from it and takes a frame.
fn use_map(bytes: &[u8]) {
    let Ok(contents) = map_file::from_bytes(bytes, Path::new("fuzzed.prism")) else {
        return;
    };
    if let Ok(mut localizer) =
        Mapper::from_contents(Config::default(), contents, Mode::Localization)
    {
        let frame = Frame {
            stamp: 0.0,
            odom_from_base: Pose2::IDENTITY,
            range: RangeData::Scan(common::corridor_scan(6.0)),
            images: Vec::new(),
            truth: None,
        };
        let _ = localizer.update(&frame);
    }
}

fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e7),
        1 => Just(1e300),
        1 => Just(0.0),
    ]
}

/// One frame: a corridor scan (sometimes damaged), a random scan or a random cloud, at a
/// stamp and odometry step that may go backwards, jump kilometres or be NaN.
fn frame_step() -> impl Strategy<Value = (f64, [f64; 3], RangeData)> {
    let damaged_corridor = (
        0.0..4.0f64,
        proptest::collection::vec((0usize..180, any_value()), 0..20),
    )
        .prop_map(|(ahead, damage)| {
            let mut scan = common::corridor_scan(6.0 - ahead);
            for (k, value) in damage {
                scan.ranges[k] = value as f32;
            }
            RangeData::Scan(scan)
        });
    let random_scan = (
        proptest::collection::vec(any_value(), 0..400),
        any_value(),
        any_value(),
        any_value(),
    )
        .prop_map(|(ranges, angle_min, increment, range_max)| {
            RangeData::Scan(LaserScan {
                angle_min,
                angle_increment: increment,
                ranges: ranges.into_iter().map(|r| r as f32).collect(),
                range_max: range_max as f32,
                base_from_laser: Pose2::IDENTITY,
            })
        });
    let random_cloud = proptest::collection::vec([any_value(), any_value(), any_value()], 0..300)
        .prop_map(|points| {
            RangeData::Cloud(PointCloud {
                points: points
                    .into_iter()
                    .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
                    .collect(),
            })
        });
    let step = prop_oneof![
        6 => [-0.3..0.5f64, -0.1..0.1f64, -0.3..0.3f64],
        1 => [any_value(), any_value(), any_value()],
        1 => Just([5000.0, -3000.0, 2.0]),
    ];
    let stamp_step = prop_oneof![6 => 0.0..1.0f64, 1 => any_value()];
    let range = prop_oneof![6 => damaged_corridor, 1 => random_scan, 1 => random_cloud];
    (stamp_step, step, range)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn mutated_map_files_are_refused_or_usable(
        mutations in proptest::collection::vec(mutation(256), 1..4)
    ) {
        use_map(&mutate(real_map_file(), &mutations));
    }

    #[test]
    fn maps_with_mutated_contents_and_a_valid_checksum_are_refused_or_usable(
        mutations in proptest::collection::vec(mutation(256), 1..4)
    ) {
        use_map(&with_mutated_contents(&mutations));
    }

    #[test]
    fn random_bytes_are_no_map(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        use_map(&bytes);
    }

    #[test]
    fn mutated_configurations_are_refused_or_valid(
        mutations in proptest::collection::vec(mutation(256), 1..4)
    ) {
        let text = Config::default().to_toml();
        let mutated = mutate(text.as_bytes(), &mutations);
        if let Ok(config) = Config::from_toml(&String::from_utf8_lossy(&mutated)) {
            let _ = Mapper::new(config);
        }
    }

}

proptest! {
    // Each case maps up to a dozen frames: a quarter of the cases of the file properties.
    #![proptest_config(ProptestConfig::with_cases(cases().div_ceil(4)))]

    #[test]
    fn random_frames_are_mapped_or_refused(
        steps in proptest::collection::vec(frame_step(), 1..12)
    ) {
        let mut mapper = Mapper::new(Config::default());
        let (mut stamp, mut odom_from_base) = (0.0, Pose2::IDENTITY);
        for (stamp_step, [dx, dy, dtheta], range) in steps {
            stamp += stamp_step;
            odom_from_base = odom_from_base * Pose2::new(dx, dy, dtheta);
            let frame = Frame { stamp, odom_from_base, range, images: Vec::new(), truth: None };
            if let Ok(report) = mapper.update(&frame) {
                prop_assert!(report.location_from_base.is_finite());
            }
        }
    }
}
