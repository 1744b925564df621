//! A map on disk survives the run that writes it: a `map` run killed (SIGKILL) at any moment
//! while autosaving leaves a map file that loads, and a save that cannot be written (a full
//! disk, a folder that cannot take files) is a clear error that keeps the previous map.

mod common;

use prism_topomap::map_file;
use prism_topomap::{Config, Frame, Mapper, Pose2, RangeData};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("prism-crash-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_run_killed_while_autosaving_leaves_a_map_that_loads() {
    let dir = scratch("kill");
    let config = dir.join("autosave.toml");
    // An autosave at nearly every frame: a kill lands in or between saves.
    std::fs::write(&config, "[topomap]\nautosave_period = 0.2\n").unwrap();
    let out = dir.join("out");
    let map = out.join("map.prism");
    let (mut killed_running, mut loaded) = (0, 0);
    // Kill moments spread over the run, from early (no save yet) to late.
    for k in 0..8u64 {
        let _ = std::fs::remove_dir_all(&out);
        let mut child = Command::new(env!("CARGO_BIN_EXE_prism-topomap"))
            .arg("map")
            .arg(common::intel_excerpt())
            .args(["--quiet", "--config"])
            .arg(&config)
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let delay = Duration::from_millis(300 + (k * 2_654_435_761) % 5_500);
        let started = Instant::now();
        while started.elapsed() < delay && child.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_millis(5));
        }
        if child.try_wait().unwrap().is_none() {
            killed_running += 1;
        }
        child.kill().unwrap(); // SIGKILL on Unix
        child.wait().unwrap();
        if map.exists() {
            let contents = map_file::load(&map)
                .unwrap_or_else(|e| panic!("kill after {delay:?}: the map does not load: {e}"));
            assert!(!contents.locations.is_empty());
            loaded += 1;
        }
    }
    eprintln!("{killed_running} of 8 runs killed while running, {loaded} left a map that loads");
    assert!(killed_running >= 4, "the runs ended before the kills");
    assert!(loaded >= 2, "no kill came after an autosave");
}

/// A small map of a corridor.
fn corridor_map(frames: usize) -> map_file::MapContents {
    let mut mapper = Mapper::new(Config::default());
    for k in 0..frames {
        let ahead = k as f64 * 0.4;
        let frame = Frame {
            stamp: k as f64,
            odom_from_base: Pose2::new(ahead, 0.0, 0.0),
            range: RangeData::Scan(common::corridor_scan(12.0 - ahead)),
            images: Vec::new(),
            truth: None,
        };
        mapper.update(&frame).unwrap();
    }
    mapper.map_contents()
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_a_clear_error_and_keeps_the_previous_map() {
    let dir = scratch("full");
    let path = dir.join("map.prism");
    let before = corridor_map(3);
    map_file::save(&path, &before).unwrap();
    let saved = std::fs::read(&path).unwrap();
    // The save writes `.map.prism.tmp` first: make it the device that is always full.
    let temporary = dir.join(".map.prism.tmp");
    std::os::unix::fs::symlink("/dev/full", &temporary).unwrap();
    let error = map_file::save(&path, &corridor_map(12))
        .unwrap_err()
        .to_string();
    assert!(error.contains("map.prism"), "{error}");
    assert!(error.to_lowercase().contains("space"), "{error}");
    assert_eq!(
        std::fs::read(&path).unwrap(),
        saved,
        "the previous map changed"
    );
    assert!(map_file::load(&path).is_ok());
    assert!(!temporary.exists(), "the temporary file is left behind");
}

#[test]
fn a_folder_that_takes_no_files_is_a_clear_error() {
    // /proc takes no new files, whoever runs the test (also root, who ignores permissions).
    let path = Path::new("/proc/prism-topomap-test/map.prism");
    let error = map_file::save(path, &corridor_map(3))
        .unwrap_err()
        .to_string();
    assert!(error.contains("/proc/prism-topomap-test"), "{error}");
    let output = Command::new(env!("CARGO_BIN_EXE_prism-topomap"))
        .arg("map")
        .arg(common::intel_excerpt())
        .args(["--quiet", "--out", "/proc/prism-topomap-test"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("/proc/prism-topomap-test"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
