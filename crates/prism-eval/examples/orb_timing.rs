//! Where the ORB matcher's time goes, on the Table IV pairs of one world.
use prism_eval::matching::sample_pairs;
use prism_sim::config::SimConfig;
use prism_sim::tour::Tour;
use prism_topomap::config::Config;
use prism_topomap::matching::{ScanMatcher, consensus, correspondences, fitness, hypotheses, refine, rigid_fit};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args().nth(1).unwrap_or_else(|| "procedural:0".into());
    let sim = SimConfig::default();
    let world = prism_sim::world::spec::load(&spec, None, sim.max_clutter_per_room, sim.seed)?;
    let tour = Tour::explore(&world)?;
    let config = Config::default();
    let pairs = sample_pairs(&world, &tour, &sim, &config);
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let mut t = vec![Vec::new(); 7];
    for pair in pairs.iter().take(300) {
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let lf = matcher.features(&location);
        let s = Instant::now();
        let cf = matcher.features(&current);
        t[0].push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        let m = correspondences::orb_matches(&cf, &lf, 0.8, 2);
        let (ratio, near) = (m.ratio_tested, m.nearest);
        t[1].push(s.elapsed().as_secs_f64());
        t[2].push(0.0);
        let s = Instant::now();
        let mut seeds = consensus::consistent_sets(&near, 8);
        t[3].push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        seeds.push(rigid_fit::ransac_seed(&ratio, 2.5));
        let fit = hypotheses::best_fit(&seeds, &ratio, &config.scan_matching.outlier_thresholds, 5, &current, &location);
        t[4].push(s.elapsed().as_secs_f64());
        if let Some(f) = fit {
            let s = Instant::now();
            let r = refine::refine(&current, &location, f.candidate_from_reference);
            t[5].push(s.elapsed().as_secs_f64());
            let s = Instant::now();
            let _ = fitness::fitness(&current, &location, r);
            t[6].push(s.elapsed().as_secs_f64());
        }
    }
    for (name, mut v) in ["features", "ratio", "nearest", "consensus", "best_fit", "refine", "fitness"].into_iter().zip(t) {
        v.sort_by(f64::total_cmp);
        println!("{name}: median {:.3} ms (n {})", v.get(v.len() / 2).copied().unwrap_or(0.0) * 1e3, v.len());
    }
    Ok(())
}
