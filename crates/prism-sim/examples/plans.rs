use prism_sim::Tour;
use prism_sim::world::{floorplan, house_expo};
use std::path::Path;
fn main() {
    for f in [
        "hospital_section.png",
        "uoa_robotics_lab.png",
        "autolab.png",
        "house_expo_0000.json",
        "house_expo_1451.json",
    ] {
        let p = Path::new("../shared/data/floorplans").join(f);
        let t = std::time::Instant::now();
        let mut world = if f.ends_with(".png") {
            floorplan::load_png(
                &p,
                floorplan::known_size(p.file_stem().unwrap().to_str().unwrap()).unwrap(),
                0.05,
            )
            .unwrap()
        } else {
            house_expo::load_json(&p, 0.05).unwrap()
        };
        world.add_clutter(2, 0);
        let tour = Tour::explore(&world).unwrap();
        println!(
            "{f}: {:?} free {:.0} m² rooms {} clutter {} tour {:.0} m {} poses, {:?}",
            world.dimensions(),
            world.free_area(),
            world.rooms().len(),
            world.clutter().len(),
            tour.length(),
            tour.poses.len(),
            t.elapsed()
        );
        let (w, h) = world.dimensions();
        let mut img = image::RgbImage::new(w as u32, h as u32);
        for r in 0..h {
            for c in 0..w {
                let col = match world.material(c, r) {
                    prism_sim::world::Material::Wall => [0, 0, 0],
                    prism_sim::world::Material::Clutter(_) => [200, 120, 0],
                    _ => {
                        if world.is_free(c, r) {
                            [255, 255, 255]
                        } else {
                            [128, 128, 128]
                        }
                    }
                };
                img.put_pixel(c as u32, (h - 1 - r) as u32, image::Rgb(col));
            }
        }
        for p in &tour.poses {
            if let Some((c, r)) = world.cell_of([p.x, p.y]) {
                img.put_pixel(c as u32, (h - 1 - r) as u32, image::Rgb([255, 0, 0]));
            }
        }
        img.save(format!("/tmp/{f}.png")).unwrap();
    }
}
