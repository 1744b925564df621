//! The mapper end to end on a real laser log with large odometry noise: the map is connected,
//! nearly every frame is localized, it saves and reloads, and a second run localizes in it.

mod common;

use prism_cli::metrics::{localization_accuracy, log_metrics};
use prism_cli::run_log;
use prism_topomap::config::PlaceRecognitionModel;
use prism_topomap::map_file;
use prism_topomap::{Config, Mapper, Mode};
use std::path::Path;

/// What a mapping run of a log must reach.
struct Expected {
    config: Config,
    seed: u64,
    revisit_reuse: f64,
    loop_closure: bool,
}

#[test]
fn intel_excerpt_large_noise_maps_saves_and_relocalizes() {
    let expected = Expected {
        config: Config::default(),
        seed: 0,
        revisit_reuse: 0.8,
        loop_closure: true,
    };
    maps_saves_and_relocalizes(&common::intel_excerpt(), &expected);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn intel_lab_large_noise_maps_saves_and_relocalizes() {
    let expected = Expected {
        config: Config::default(),
        seed: 1,
        revisit_reuse: 0.8,
        loop_closure: true,
    };
    let log = common::carmen_log("intel-corrected.log.gz");
    maps_saves_and_relocalizes(&log, &expected);
}

/// Retrieval by ORB feature votes alone (no descriptor): the same run, and the reloaded map
/// indexes its locations' features for the relocalization.
#[test]
fn intel_excerpt_with_feature_votes_alone_maps_saves_and_relocalizes() {
    let mut config = Config::default();
    config.place_recognition.top_k = 0;
    config.place_recognition.feature_votes = 5;
    let expected = Expected {
        config,
        seed: 0,
        revisit_reuse: 0.8,
        loop_closure: true,
    };
    maps_saves_and_relocalizes(&common::intel_excerpt(), &expected);
}

/// The shipped laser network as the place recognizer (`model = "mssplace_laser"`): the same
/// run, and the reloaded map keeps describing frames with it.
#[test]
fn intel_excerpt_with_the_learned_laser_recognizer_maps_saves_and_relocalizes() {
    prism_place_net::register();
    let mut config = Config::default();
    config.place_recognition.model = PlaceRecognitionModel::MssplaceLaser;
    let recognizer = prism_topomap::place::try_recognizer(&config).unwrap();
    assert_eq!(recognizer.name(), "mssplace-laser");
    let expected = Expected {
        config,
        seed: 0,
        revisit_reuse: 0.8,
        loop_closure: true,
    };
    maps_saves_and_relocalizes(&common::intel_excerpt(), &expected);
}

fn maps_saves_and_relocalizes(log: &Path, expected: &Expected) {
    let config = &expected.config;
    let source = common::large_noise(expected.seed);
    let loaded = run_log::load(log, source, &config.clock).unwrap();
    let mut mapper = Mapper::new(config.clone());
    let record = run_log::run(&mut mapper, loaded.frames(), loaded.len(), false, |_, _| {
        Ok(())
    })
    .unwrap();
    let reference = record.reference().unwrap();
    let figures = log_metrics(mapper.map(), &record.frames, &reference);
    eprintln!("{figures:?}");
    assert_eq!(figures.components, 1);
    assert_eq!(figures.false_edges, 0, "{figures:?}");
    assert!(figures.localized_fraction >= 0.95, "{figures:?}");
    // The robot is back in its old locations when it revisits a place, also when it passes
    // them the other way (a third of Intel's revisits, with a 180° laser).
    assert!(
        figures.revisit_reuse >= expected.revisit_reuse,
        "{figures:?}"
    );
    assert!(
        !expected.loop_closure || mapper.stats().loop_closures > 0,
        "no loop closed on a log full of loops"
    );

    let name = log.file_name().unwrap().to_string_lossy();
    let dir = std::env::temp_dir().join(format!("prism-e2e-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("map.prism");
    map_file::save(&path, &mapper.map_contents()).unwrap();
    let per_location = std::fs::metadata(&path).unwrap().len() as f64 / mapper.map().len() as f64;
    assert!(
        per_location <= 20_000.0,
        "{per_location} bytes per location"
    );
    let contents = map_file::load(&path).unwrap();
    let mut localizer =
        Mapper::from_contents(config.clone(), contents, Mode::Localization).unwrap();
    assert!(
        localizer.map().locations() == mapper.map().locations(),
        "locations changed on reload"
    );
    let sorted = |mut edges: Vec<prism_topomap::graph::Edge>| {
        edges.sort_by_key(|e| (e.u, e.v));
        edges
    };
    assert!(
        sorted(localizer.map().edges()) == sorted(mapper.map().edges()),
        "edges changed on reload"
    );

    // Localization only: the second half of the log, with other noise, in the frozen map.
    let second = common::large_noise(7);
    let loaded = run_log::load(log, second, &config.clock).unwrap();
    let half = loaded.len() / 2;
    let rest = loaded.frames().skip(half);
    let record = run_log::run(&mut localizer, rest, loaded.len() - half, false, |_, _| {
        Ok(())
    })
    .unwrap();
    assert_eq!(
        localizer.map().len(),
        mapper.map().len(),
        "localization must not change the map"
    );
    assert_eq!(localizer.map().edge_count(), mapper.map().edge_count());
    let first = record
        .frames
        .iter()
        .position(|f| f.location.is_some())
        .expect("relocalized");
    // A frame at which the robot is lost (and relocalizing) has no location: a miss.
    let share = localization_accuracy(
        localizer.map(),
        &record.frames[first..],
        &reference[half + first..],
    )
    .expect("the map's locations keep their reference poses")
    .within_1m;
    eprintln!("relocalized at frame {first}; {share:.3} of the following frames within 1 m");
    assert!(first < 20, "relocalization took {first} frames");
    assert!(share >= 0.9, "{share}");
}

/// A robot that no location places yet is relocalized globally inside the update: the frame
/// reports that time as its localization's, not as the update's.
#[test]
fn a_relocalization_in_the_update_is_reported_as_localization_time() {
    let config = Config::default();
    let source = common::large_noise(0);
    let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
    let frames = loaded.in_memory();
    let mut mapper = Mapper::new(config.clone());
    for frame in &frames[..100] {
        mapper.update(frame).unwrap();
    }
    let mut localizer =
        Mapper::from_contents(config, mapper.map_contents(), Mode::Localization).unwrap();
    // The first frame of a localizer is not tracked: it is placed by global relocalization.
    let report = localizer.update(&frames[50]).unwrap();
    let seconds = report
        .localization_seconds
        .expect("the relocalization is reported");
    assert!(seconds > 0.0 && report.update_seconds >= 0.0, "{report:?}");
}

/// The steps of every update add up to no more than its reported time (the waits for the
/// localization are taken out of both), in both localization modes, and the stages that ran
/// show time.
#[test]
fn the_update_steps_add_up_to_the_update_time() {
    let source = common::large_noise(0);
    for localization_thread in [true, false] {
        let mut config = Config::default();
        config.topomap.localization_thread = localization_thread;
        let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
        let mut mapper = Mapper::new(config);
        let (mut stay, mut new_location) = (0.0, 0.0);
        for frame in &loaded.in_memory()[..100] {
            let report = mapper.update(frame).unwrap();
            let steps = report.stage_seconds;
            assert!(steps.steps().iter().all(|(_, s)| *s >= 0.0), "{steps:?}");
            assert!(
                steps.total() <= report.update_seconds + 1e-9,
                "steps {} s > update {} s (thread {localization_thread})",
                steps.total(),
                report.update_seconds
            );
            stay += steps.stay;
            new_location += steps.new_location;
        }
        assert!(stay > 0.0 && new_location > 0.0, "{stay} {new_location}");
    }
}
