use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_sim::{SimConfig, Simulation, Tour};
use std::time::Instant;
fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let t = Instant::now();
    let world = generate(&ProceduralConfig::new(seed));
    println!(
        "world {:?} area {:.0} rooms {} clutter {} in {:?}",
        world.dimensions(),
        world.free_area(),
        world.rooms().len(),
        world.clutter().len(),
        t.elapsed()
    );
    let t = Instant::now();
    let tour = Tour::explore(&world).unwrap();
    println!(
        "tour {} poses {:.0} m waypoints {} in {:?}",
        tour.poses.len(),
        tour.length(),
        tour.waypoints.len(),
        t.elapsed()
    );
    let sim = Simulation::new(&world, &tour, SimConfig::default());
    let t = Instant::now();
    let mut n = 0;
    let mut pts = 0;
    for f in sim.take(500) {
        n += 1;
        if let prism_topomap::RangeData::Cloud(c) = &f.range {
            pts += c.points.len();
        }
    }
    println!(
        "{n} frames {:.1} fps, {} pts/frame",
        n as f64 / t.elapsed().as_secs_f64(),
        pts / n
    );
    // picture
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
    img.save("/tmp/world.png").unwrap();
    let sim = Simulation::new(&world, &tour, SimConfig::default());
    let mut mapper = prism_topomap::Mapper::new(prism_topomap::Config::default());
    let t = Instant::now();
    let mut upd = vec![];
    for f in sim {
        let r = mapper.update(&f).unwrap();
        upd.push(r.update_seconds);
    }
    upd.sort_by(f64::total_cmp);
    println!(
        "mapped {} frames in {:?}: {} locations {} edges {} comps, loops {}, median upd {:.1} ms",
        tour.poses.len(),
        t.elapsed(),
        mapper.map().len(),
        mapper.map().edge_count(),
        mapper.map().components(),
        mapper.stats().loop_closures,
        upd[upd.len() / 2] * 1e3
    );
    let m = mapper.map();
    let mut bad = 0;
    for o in mapper.edge_origins() {
        let (Some(u), Some(v)) = (m.location(o.u), m.location(o.v)) else {
            continue;
        };
        let tr = u.truth.unwrap().between(&v.truth.unwrap());
        let st = m.edge(o.u, o.v).unwrap();
        if tr.distance_to(&st) > 1.0
            || prism_topomap::pose::wrap_angle(tr.theta - st.theta).abs() > 0.17
        {
            bad += 1;
            println!("bad edge {:?}", o.kind);
        }
    }
    println!("bad edges {bad}");
}
#[allow(dead_code)]
fn unused() {}
