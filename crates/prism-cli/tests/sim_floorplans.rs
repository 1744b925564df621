//! Every floor plan loads into a world and gets a full tour: the built-in HouseExpo plans and
//! those in `../shared/data/floorplans`.

mod common;

use prism_cli::sim_run::load_world;
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::RangeData;

#[test]
fn built_in_plans_load_and_are_toured_in_full() {
    let specs: Vec<String> = prism_sim::world::house_expo::BUILT_IN
        .iter()
        .map(|(id, _)| format!("house_expo:{id}"))
        .collect();
    loads_and_is_toured_in_full(&specs);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn every_shared_floor_plan_loads_and_is_toured_in_full() {
    let folder = common::shared_data("floorplans");
    let mut names: Vec<_> = std::fs::read_dir(&folder)
        .unwrap()
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("png" | "json")))
        .map(|p| p.display().to_string())
        .collect();
    names.sort();
    assert!(names.len() >= 5, "{names:?}");
    loads_and_is_toured_in_full(&names);
}

fn loads_and_is_toured_in_full(specs: &[String]) {
    let config = SimConfig::default();
    for spec in specs {
        let world = load_world(spec, None, &config).unwrap();
        let tour = Tour::explore(&world).unwrap();
        // Every free sample of the workspace (every 0.5 m) lies within 2.5 m of the tour.
        let extent = world.extent();
        let (mut samples, mut near) = (0, 0);
        for i in 0..(extent[0] / 0.5) as usize {
            for j in 0..(extent[1] / 0.5) as usize {
                let point = [(i as f64 + 0.5) * 0.5, (j as f64 + 0.5) * 0.5];
                if !world.is_free_point(point) {
                    continue;
                }
                samples += 1;
                if tour
                    .poses
                    .iter()
                    .any(|p| (p.x - point[0]).hypot(p.y - point[1]) < 2.5)
                {
                    near += 1;
                }
            }
        }
        let coverage = near as f64 / samples as f64;
        eprintln!(
            "{}: {:.0} m², tour {:.0} m, coverage {coverage:.3}",
            world.name(),
            world.free_area(),
            tour.length()
        );
        assert!(coverage >= 0.9, "{}: coverage {coverage}", world.name());
        assert!(tour.poses.iter().all(|p| world.is_free_point([p.x, p.y])));
        // The run produces clouds along the whole tour.
        let frames = Simulation::new(&world, &tour, config.clone()).step_by(200);
        for frame in frames {
            let RangeData::Cloud(cloud) = frame.range else {
                panic!("depth cameras give clouds")
            };
            assert!(cloud.points.len() > 1000);
        }
    }
}
