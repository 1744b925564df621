use prism_io::{CarmenLog, LogKind};
use prism_topomap::config::Config;
use prism_topomap::matching::{ScanMatcher, correspondences, rigid_fit};
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::LocalGrid;

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let log = CarmenLog::read(std::path::Path::new(&path)).unwrap();
    let frames = log.frames(LogKind::Corrected, &mut OdometryNoiser::new(NoiseLevel::Zero, 0));
    let config = Config::default();
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let mut ok = 0; let mut n = 0;
    for i in (0..frames.len()).step_by(97) {
        let Some(j) = (i + 1..frames.len().min(i + 60)).find(|j| { let d = frames[i].truth.unwrap().distance_to(&frames[*j].truth.unwrap()); d >= 1.0 && d <= 3.0 }) else { continue };
        let a = LocalGrid::from_range(&frames[j].range, &config.grid);
        let b = LocalGrid::from_range(&frames[i].range, &config.grid);
        let t = std::time::Instant::now();
        let fa = matcher.features(&a);
        let fb = matcher.features(&b);
        let ms = t.elapsed().as_secs_f64() * 500.0;
        let pairs = correspondences::ratio_matches(&fa, &fb, config.scan_matching.ratio_test);
        let truth = frames[i].truth.unwrap().between(&frames[j].truth.unwrap());
        let true_inliers = pairs.iter().filter(|p| { let q = truth.transform_point(p.in_reference); (q[0]-p.in_candidate[0]).hypot(q[1]-p.in_candidate[1]) < 0.3 }).count();
        let fit = rigid_fit::align(&pairs, &config.scan_matching.outlier_thresholds, 5);
        n += 1; if fit.is_some() { ok += 1; }
        println!("{i}-{j}: walls {} feats {} {} ({ms:.1} ms each) pairs {} true {} fit {:?}", a.count(prism_topomap::Cell::Occupied), fa.len(), fb.len(), pairs.len(), true_inliers, fit.map(|f| f.inliers.len()));
    }
    println!("{ok}/{n}");
}
