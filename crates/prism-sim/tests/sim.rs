//! Simulator checks: ray-cast geometry, range limits, tours, odometry noise, determinism.

use prism_sim::sensors::RangeSensor;
use prism_sim::tour::ROBOT_CLEARANCE;
use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_sim::world::{Material, World};
use prism_sim::{SimConfig, Simulation, Tour, distance};
use prism_topomap::odometry_noise::NoiseLevel as Noise;
use prism_topomap::{Frame, Pose2, RangeData};

/// A 10 m × 6 m room at 0.05 m cells with one-cell walls: inner faces at x = 0.05, 9.95 and
/// y = 0.05, 5.95.
fn box_room() -> World {
    World::empty_room(200, 120, 0.05).unwrap()
}

fn quiet_config(sensor: RangeSensor) -> SimConfig {
    let mut config = SimConfig::default();
    config.sensors.range_sensor = sensor;
    config.sensors.depth_cameras.depth_noise_std = 0.0;
    config.sensors.lidar.range_noise_std = 0.0;
    config.sensors.laser.range_noise_std = 0.0;
    config
}

fn frames_at(world: &World, poses: Vec<Pose2>, config: SimConfig) -> Vec<Frame> {
    let tour = Tour {
        poses,
        waypoints: Vec::new(),
    };
    Simulation::new(world, &tour, config).collect()
}

#[test]
fn depth_of_a_wall_facing_the_camera_is_the_analytic_distance() {
    let world = box_room();
    let pose = Pose2::new(3.0, 2.5, 0.0);
    let frame = frames_at(&world, vec![pose], quiet_config(RangeSensor::DepthCameras)).remove(0);
    let RangeData::Cloud(cloud) = frame.range else {
        panic!("a cloud")
    };
    // The front camera sees the wall x = 9.95 head on: every pixel on it has depth 6.95.
    let on_far_wall: Vec<_> = cloud
        .points
        .iter()
        .filter(|p| p[0] > 6.0 && p[1].abs() < 2.0 && p[2].abs() < 0.8)
        .collect();
    assert!(on_far_wall.len() > 300, "{}", on_far_wall.len());
    for p in on_far_wall {
        assert!((p[0] - 6.95).abs() < 1e-4, "{p:?}");
    }
    // The back camera sees x = 0.05 at 2.95 m; the left one y = 5.95 at 3.45 m.
    assert!(cloud.points.iter().any(|p| (p[0] + 2.95).abs() < 1e-4));
    assert!(cloud.points.iter().any(|p| (p[1] - 3.45).abs() < 1e-4));

    // The laser, rotated: beam k at −π + k° with heading 90° looks along world −x at k = 90.
    let turned = Pose2::new(3.0, 2.5, std::f64::consts::FRAC_PI_2);
    let frame = frames_at(&world, vec![turned], quiet_config(RangeSensor::Laser)).remove(0);
    let RangeData::Scan(scan) = frame.range else {
        panic!("a scan")
    };
    assert!((scan.beam_angle(270) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    // At heading 90°, beam angle +90° looks along world −x: 2.95 m to the wall x = 0.05.
    assert!(
        (f64::from(scan.ranges[270]) - 2.95).abs() < 1e-4,
        "{}",
        scan.ranges[270]
    );
    assert!(
        (f64::from(scan.ranges[180]) - 3.45).abs() < 1e-4,
        "{}",
        scan.ranges[180]
    );
}

fn procedural(seed: u64) -> (World, Tour) {
    let world = generate(&ProceduralConfig::new(seed));
    let tour = Tour::explore(&world).expect("a tour");
    (world, tour)
}

#[test]
fn clouds_stay_within_range_and_inside_the_walls() {
    let (world, tour) = procedural(1);
    for sensor in [
        RangeSensor::DepthCameras,
        RangeSensor::Lidar,
        RangeSensor::Laser,
    ] {
        let config = SimConfig {
            sensors: quiet_config(sensor).sensors,
            ..SimConfig::default()
        };
        let cameras = config.sensors.depth_cameras.clone();
        let lidar_max = config.sensors.lidar.max_range;
        let poses: Vec<Pose2> = tour.poses.iter().step_by(97).copied().collect();
        for (frame, truth) in frames_at(&world, poses.clone(), config).iter().zip(&poses) {
            let points: Vec<[f64; 3]> = match &frame.range {
                RangeData::Cloud(cloud) => cloud.points.iter().map(|p| p.map(f64::from)).collect(),
                RangeData::Scan(scan) => (0..scan.ranges.len())
                    .filter(|&k| scan.ranges[k].is_finite())
                    .map(|k| {
                        let (r, a) = (f64::from(scan.ranges[k]), scan.beam_angle(k));
                        [r * a.cos(), r * a.sin(), 0.0]
                    })
                    .collect(),
            };
            assert!(!points.is_empty());
            for p in points {
                let horizontal = p[0].hypot(p[1]);
                match sensor {
                    RangeSensor::DepthCameras => {
                        let depth = cameras
                            .yaws_deg
                            .iter()
                            .map(|y| p[0] * y.to_radians().cos() + p[1] * y.to_radians().sin())
                            .fold(f64::NEG_INFINITY, f64::max);
                        assert!(depth <= cameras.max_depth + 1e-6, "depth {depth}");
                    }
                    RangeSensor::Lidar => {
                        assert!((horizontal.powi(2) + p[2].powi(2)).sqrt() <= lidar_max + 1e-6)
                    }
                    RangeSensor::Laser => assert!(horizontal <= 20.0 + 1e-6),
                }
                // A point backed off 0.06 m towards the robot is in the workspace.
                let back = (horizontal - 0.06).max(0.0) / horizontal.max(1e-9);
                let world_point = truth.transform_point([p[0] * back, p[1] * back]);
                let (col, row) = world.cell_of(world_point).expect("inside the raster");
                let inside = world.is_free(col, row)
                    || matches!(world.material(col, row), Material::Clutter(_));
                assert!(
                    inside,
                    "{sensor:?} point {p:?} at {world_point:?} is outside the walls"
                );
            }
        }
    }
}

#[test]
fn a_tour_visits_every_room_and_never_enters_an_obstacle() {
    for seed in 0..3 {
        let (world, tour) = procedural(seed);
        let clearance = distance::clearance(&world);
        for pair in tour.poses.windows(2) {
            let middle = [0.5 * (pair[0].x + pair[1].x), 0.5 * (pair[0].y + pair[1].y)];
            for point in [[pair[0].x, pair[0].y], middle] {
                let (col, row) = world.cell_of(point).expect("inside the raster");
                assert!(
                    world.is_free(col, row),
                    "seed {seed}: {point:?} is not free"
                );
                let c = clearance[world.index(col, row)];
                assert!(
                    c >= ROBOT_CLEARANCE - 0.06,
                    "seed {seed}: clearance {c} at {point:?}"
                );
            }
        }
        for room in world.rooms() {
            assert!(
                tour.poses.iter().any(|p| room.area.contains([p.x, p.y])),
                "seed {seed}: {} never visited",
                room.name
            );
        }
        let length = tour.length();
        // Paper-sized buildings (100–700 m²) get tours of 100–300 m.
        assert!((100.0..=300.0).contains(&length), "seed {seed}: {length} m");
    }
}

/// Odometry error at the end of a tour relative to the true motion, metres.
fn final_drift(world: &World, tour: &Tour, noise: Noise, seed: u64) -> f64 {
    let mut config = quiet_config(RangeSensor::Laser);
    config.sensors.laser.beams = 8;
    config.sensors.rgb.enabled = false;
    config.noise = noise;
    config.seed = seed;
    let frames: Vec<Frame> = Simulation::new(world, tour, config).collect();
    let (first, last) = (&frames[0], &frames[frames.len() - 1]);
    let truth = first.truth.unwrap().between(&last.truth.unwrap());
    let odometry = first.odom_from_base.between(&last.odom_from_base);
    truth.distance_to(&odometry)
}

#[test]
fn odometry_drift_grows_with_the_noise_level_and_zero_noise_is_exact() {
    let (world, tour) = procedural(0);
    assert!(final_drift(&world, &tour, Noise::Zero, 0) < 1e-6);
    let mean = |noise| {
        (0..6)
            .map(|s| final_drift(&world, &tour, noise, s))
            .sum::<f64>()
            / 6.0
    };
    let (medium, large) = (mean(Noise::Medium), mean(Noise::Large));
    assert!(
        medium > 0.05 && large > 1.5 * medium,
        "medium {medium} m, large {large} m"
    );
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let (world, tour) = procedural(2);
    let short = Tour {
        poses: tour.poses[..40].to_vec(),
        waypoints: Vec::new(),
    };
    let run = |seed: u64| -> Vec<Frame> {
        let config = SimConfig {
            seed,
            ..SimConfig::default()
        };
        Simulation::new(&world, &short, config).collect()
    };
    let (a, b, c) = (run(5), run(5), run(6));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.odom_from_base, y.odom_from_base);
        let (RangeData::Cloud(cx), RangeData::Cloud(cy)) = (&x.range, &y.range) else {
            panic!()
        };
        assert_eq!(cx.points, cy.points);
        assert_eq!(x.images[0].rgb, y.images[0].rgb);
    }
    assert!(
        a.iter()
            .zip(&c)
            .any(|(x, z)| x.odom_from_base != z.odom_from_base)
    );
    let again = generate(&ProceduralConfig::new(2));
    assert_eq!(again.free_raster(), world.free_raster());
    assert_eq!(Tour::explore(&again).unwrap().poses, tour.poses);
}
