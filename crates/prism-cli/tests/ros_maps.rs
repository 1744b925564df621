//! A ROS `map_server` map (YAML + PGM) is a world for `sim` and `eval`: here the built-in
//! HouseExpo plan 0000 written as map_server writes a map (254 free, 0 occupied, 205 unknown,
//! top row first), then loaded, toured and mapped.

use prism_cli::sim_run::load_world;
use prism_sim::SimConfig;
use prism_sim::world::{Material, World};
use prism_topomap::Config;
use prism_topomap::odometry_noise::NoiseLevel;
use std::path::{Path, PathBuf};

fn write_map_server_map(world: &World, dir: &Path) -> PathBuf {
    let (width, height) = world.dimensions();
    let mut image = image::GrayImage::new(width as u32, height as u32);
    for row in 0..height {
        for col in 0..width {
            let value = match world.material(col, row) {
                Material::Wall => 0,
                _ if world.is_free(col, row) => 254,
                _ => 205,
            };
            image.put_pixel(col as u32, (height - 1 - row) as u32, image::Luma([value]));
        }
    }
    image.save(dir.join("house.pgm")).unwrap();
    let yaml = format!(
        "image: house.pgm\nmode: trinary\nresolution: {}\norigin: [-3.2, -4.0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        world.resolution()
    );
    std::fs::write(dir.join("house.yaml"), yaml).unwrap();
    dir.join("house.yaml")
}

#[test]
fn a_map_server_map_runs_through_sim_and_eval() {
    let dir = std::env::temp_dir().join(format!("prism-ros-maps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = SimConfig {
        max_clutter_per_room: 0,
        ..SimConfig::default()
    };
    let original = load_world("house_expo:0000", None, &config).unwrap();
    let yaml = write_map_server_map(&original, &dir);
    let world = load_world(yaml.to_str().unwrap(), None, &config).unwrap();
    assert_eq!(world.dimensions(), original.dimensions());
    assert!((world.free_area() - original.free_area()).abs() < 1e-6);

    let results = prism_cli::eval_matrix::run_matrix(
        &Config::default(),
        &[yaml.display().to_string()],
        &[NoiseLevel::Large],
        &[0],
        200,
        1,
        &dir.join("eval"),
    )
    .unwrap();
    let quality = &results[0].quality;
    eprintln!("{quality:?}");
    assert_eq!(quality.n_comp, 1);
    assert!(quality.coverage > 0.8, "{quality:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
