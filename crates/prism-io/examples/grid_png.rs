use prism_io::{CarmenLog, LogKind};
use prism_topomap::config::Config;
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::{Cell, LocalGrid};

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let index: usize = std::env::args().nth(2).unwrap().parse().unwrap();
    let log = CarmenLog::read(std::path::Path::new(&path)).unwrap();
    let frames = log.frames(
        LogKind::Corrected,
        &mut OdometryNoiser::new(NoiseLevel::Zero, 0),
    );
    let config = Config::default();
    let grid = LocalGrid::from_range(&frames[index].range, &config.grid);
    let size = grid.size() as u32;
    let img = image::GrayImage::from_fn(size, size, |x, y| {
        image::Luma([match grid.get(y as usize, x as usize) {
            Cell::Unknown => 128,
            Cell::Free => 255,
            Cell::Occupied => 0,
        }])
    });
    img.save(format!("/tmp/grid_{index}.png")).unwrap();
    let walls = prism_topomap::matching::wall_image::wall_image(&grid);
    let img = image::GrayImage::from_raw(size, size, walls.as_slice().to_vec()).unwrap();
    img.save(format!("/tmp/walls_{index}.png")).unwrap();
}
