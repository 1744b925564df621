//! The readers on random, truncated and mutated bytes: a log or run folder that is not one
//! gives a clear error or the part that is readable, never a panic. Mutations start from a
//! real log (the Intel excerpt of the fixtures), gzipped and as text.
//!
//! `PROPTEST_CASES=N` sets the number of cases of each property (default 1000);
//! `docs/results.md` gives the figure of a 10⁶-case run.

mod common;

use common::mutation::{mutate, mutation};
use prism_io::bag::inspect_bytes;
use prism_io::{CarmenLog, KittiRun, LogKind};
use prism_topomap::clock::ClockConfig;
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use proptest::prelude::*;
use std::io::Read;
use std::path::Path;
use std::sync::OnceLock;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

/// The gzipped excerpt, and its first 40 scans as text.
fn excerpt() -> &'static (Vec<u8>, Vec<u8>) {
    static BYTES: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    BYTES.get_or_init(|| {
        let gzipped = std::fs::read(common::intel_excerpt()).unwrap();
        let mut text = String::new();
        flate2::read::GzDecoder::new(&gzipped[..])
            .read_to_string(&mut text)
            .unwrap();
        let mut scans = 0;
        let head: Vec<&str> = text
            .lines()
            .take_while(|line| {
                scans += usize::from(line.starts_with("FLASER"));
                scans <= 40
            })
            .collect();
        (gzipped, (head.join("\n") + "\n").into_bytes())
    })
}

/// Reads a log from bytes and turns it into frames, as `map` does.
fn read_log(bytes: &[u8]) {
    let name = Path::new("fuzzed-corrected.log");
    if let Ok(log) = CarmenLog::from_bytes(bytes, name) {
        assert!(!log.scans.is_empty(), "a log without scans is an error");
        let frames = log.frames(
            LogKind::Corrected,
            &mut OdometryNoiser::new(NoiseLevel::Large, 0),
            &ClockConfig::default(),
        );
        assert!(frames.iter().all(|f| f.stamp.is_finite()));
    }
}

fn word() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-1e308".to_string()),
        Just("180".to_string()),
        Just("3".to_string()),
        Just("0".to_string()),
        any::<f32>().prop_map(|v| v.to_string()),
        any::<i64>().prop_map(|v| v.to_string()),
        "[a-z]{1,8}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn random_bytes_are_no_log(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        read_log(&bytes);
    }

    #[test]
    fn random_lines_of_log_words_never_panic(
        lines in proptest::collection::vec(
            (
                prop::sample::select(vec!["FLASER", "PARAM", "ODOM", "#", ""]),
                proptest::collection::vec(word(), 0..200),
            ),
            0..12,
        )
    ) {
        let text: String = lines
            .iter()
            .map(|(kind, words)| format!("{kind} {}\n", words.join(" ")))
            .collect();
        read_log(text.as_bytes());
    }

    #[test]
    fn mutated_gzipped_log_reads_up_to_the_damage(
        mutations in proptest::collection::vec(mutation(4096), 1..4)
    ) {
        read_log(&mutate(&excerpt().0, &mutations));
    }

    #[test]
    fn mutated_log_text_reads_up_to_the_damage(
        mutations in proptest::collection::vec(mutation(4096), 1..6)
    ) {
        read_log(&mutate(&excerpt().1, &mutations));
    }
}

/// A run folder with random contents in its text files and its one cloud.
#[derive(Clone, Debug)]
struct RunFolder {
    times: String,
    poses: Option<String>,
    odometry: Option<String>,
    cloud: Vec<u8>,
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| v.to_string()),
        (-100.0..100.0f64).prop_map(|v| format!("{v:.3}")),
        Just("nan".to_string()),
        Just(String::new()),
        "[a-z ]{1,4}",
    ]
}

/// Up to five lines of up to `fields + 1` numbers (or not quite numbers).
fn lines_of(fields: usize) -> impl Strategy<Value = String> {
    proptest::collection::vec(proptest::collection::vec(number(), 0..=fields + 1), 0..6)
        .prop_map(|lines| lines.iter().map(|l| l.join(" ") + "\n").collect())
}

fn run_folder() -> impl Strategy<Value = RunFolder> {
    (
        lines_of(1),
        proptest::option::of(lines_of(12)),
        proptest::option::of(lines_of(12)),
        proptest::collection::vec(any::<u8>(), 0..256),
    )
        .prop_map(|(times, poses, odometry, cloud)| RunFolder {
            times,
            poses,
            odometry,
            cloud,
        })
}

proptest! {
    // Each case writes a folder: a tenth of the cases of the in-memory properties.
    #![proptest_config(ProptestConfig::with_cases(cases().div_ceil(10)))]

    #[test]
    fn random_run_folders_never_panic(folder in run_folder()) {
        let root = std::env::temp_dir().join(format!("prism-fuzz-run-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("velodyne")).unwrap();
        std::fs::write(root.join("times.txt"), &folder.times).unwrap();
        if let Some(poses) = &folder.poses {
            std::fs::write(root.join("poses.txt"), poses).unwrap();
        }
        if let Some(odometry) = &folder.odometry {
            std::fs::write(root.join("odometry.txt"), odometry).unwrap();
        }
        std::fs::write(root.join("velodyne/000000.bin"), &folder.cloud).unwrap();
        if let Ok(run) = KittiRun::open(&root) {
            for frame in run.frames() {
                prop_assert!(frame.stamp.is_finite());
            }
        }
    }
}

/// The fixture bags' bytes: ROS 1 (lz4 chunks), MCAP (stored chunks), MCAP (zstd chunks).
fn bags() -> &'static [Vec<u8>; 3] {
    static BYTES: OnceLock<[Vec<u8>; 3]> = OnceLock::new();
    BYTES.get_or_init(|| {
        [
            "intel-excerpt.bag",
            "intel-excerpt-ros2/intel-excerpt-ros2.mcap",
            "intel-excerpt-mcap-py.mcap",
        ]
        .map(|name| std::fs::read(common::fixture(name)).unwrap())
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn random_bytes_are_no_bag(
        ros1 in any::<bool>(),
        bytes in proptest::collection::vec(any::<u8>(), 0..4096),
    ) {
        let magic: &[u8] = if ros1 { b"#ROSBAG V2.0\n" } else { b"\x89MCAP0\r\n" };
        let _ = inspect_bytes(&[magic, &bytes].concat());
        let _ = inspect_bytes(&bytes);
    }

    #[test]
    fn mutated_bags_read_up_to_the_damage(
        which in 0usize..3,
        mutations in proptest::collection::vec(mutation(4096), 1..4),
    ) {
        let original = &bags()[which];
        let bytes = mutate(original, &mutations);
        if let Ok(summary) = inspect_bytes(&bytes) {
            prop_assert!(summary.decoded <= summary.messages);
        }
    }

    #[test]
    fn a_bag_cut_anywhere_keeps_the_messages_before_the_cut(which in 0usize..3, at in any::<usize>()) {
        let original = &bags()[which];
        let whole = inspect_bytes(original).unwrap();
        prop_assert!(whole.damage.is_none(), "{:?}", whole.damage);
        let cut = at % original.len();
        if let Ok(part) = inspect_bytes(&original[..cut]) {
            prop_assert!(part.messages <= whole.messages);
            prop_assert!(part.damage.is_some() || part.messages == whole.messages);
        }
    }
}
