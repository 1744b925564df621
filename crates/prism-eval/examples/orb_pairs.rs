//! Per-pair diagnostics of the ORB matcher on the Table IV pairs of one world (CSV on stdout).
use prism_eval::matching::sample_pairs;
use prism_sim::config::SimConfig;
use prism_sim::tour::Tour;
use prism_topomap::config::Config;
use prism_topomap::matching::{ScanMatcher, correspondences, rigid_fit};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args().nth(1).unwrap_or_else(|| "procedural:0".into());
    let sim = SimConfig::default();
    let world = prism_sim::world::spec::load(&spec, None, sim.max_clutter_per_room, sim.seed)?;
    let tour = Tour::explore(&world)?;
    let config = Config::default();
    let pairs = sample_pairs(&world, &tour, &sim, &config);
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    println!("ncons,tcons,t_ratio,nn,t_nn,k,iou,dist,dtheta,nloc,ncur,nratio,ninl_seed,result,err_m,err_deg,score,strict,inliers");
    for (k, pair) in pairs.iter().enumerate() {
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let lf = matcher.features(&location);
        let cf = matcher.features(&current);
        let m = correspondences::orb_matches(&cf, &lf, config.scan_matching.ratio_test, 2);
        let ratio = m.ratio_tested;
        let truth_inl = |c: &[correspondences::Correspondence]| c.iter().filter(|p| {
            let m = pair.truth.transform_point(p.in_reference);
            (m[0]-p.in_candidate[0]).hypot(m[1]-p.in_candidate[1]) < 0.5 }).count();
        let t_ratio = truth_inl(&ratio);
        let all = correspondences::orb_matches(&cf, &lf, 1.01, 0).ratio_tested;
        let t_nn = truth_inl(&all);
        let near = m.nearest;
        let sets = prism_topomap::matching::consensus::consistent_sets(&near, 8);
        let ncons = sets.len();
        if std::env::var("PAIR").ok().and_then(|v| v.parse::<usize>().ok()) == Some(k) {
            let walls: Vec<[f64; 2]> = current.wall_points();
            let ws = |p| prism_topomap::matching::hypotheses::wall_support(&walls, &location, p);
            eprintln!("truth support {}", ws(pair.truth));
            let mut seeds = sets.clone();
            seeds.push(rigid_fit::ransac_seed(&ratio, 2.5));
            for s in &seeds {
                if let Some(p) = rigid_fit::fit(s) {
                    eprintln!("seed {}/{} err {:.2} m {:.1} deg support {}", truth_inl(s), s.len(), p.distance_to(&pair.truth), (p.theta - pair.truth.theta).to_degrees(), ws(p));
                    let mut put = ratio.clone();
                    for q in s { if !put.contains(q) { put.push(*q); } }
                    if let Some(f) = rigid_fit::align_from(s, &put, &config.scan_matching.outlier_thresholds, 5) {
                        let p = f.candidate_from_reference;
                        let r = prism_topomap::matching::refine::refine(&current, &location, p);
                        let fit = prism_topomap::matching::fitness::fitness(&current, &location, r);
                        eprintln!("   alg1 err {:.2} inl {} refined err {:.2} score {:.3}", p.distance_to(&pair.truth), f.inliers.len(), r.distance_to(&pair.truth), fit.score);
                    }
                }
            }
        }
        let tcons = sets.iter().map(|s| format!("{}/{}", truth_inl(s), s.len())).collect::<Vec<_>>().join(" ");
        // best true anchor: consistent set of true inliers
        // orientation residuals of true NN inliers
        if std::env::var("ANG").is_ok() && pair.iou > 0.5 {
            for (i, (p, d)) in cf.points.iter().zip(&cf.descriptors).enumerate() {
                let (mut best, mut bj) = (u32::MAX, 0);
                for (j, e) in lf.descriptors.iter().enumerate() {
                    let h: u32 = d.iter().zip(e).map(|(a, b)| (a ^ b).count_ones()).sum();
                    if h < best { best = h; bj = j; }
                }
                let m = pair.truth.transform_point(*p);
                let q = lf.points[bj];
                if (m[0]-q[0]).hypot(m[1]-q[1]) < 0.5 {
                    let r = prism_topomap::pose::wrap_angle(lf.angles[bj] - cf.angles[i] - pair.truth.theta);
                    eprintln!("ANG {k} {:.1} {} {} {:.1}", r.to_degrees(), cf.octaves[i], lf.octaves[bj], p[0].hypot(p[1]));
                }
            }
        }
        let seed = rigid_fit::align(&ratio, &config.scan_matching.outlier_thresholds, config.scan_matching.min_matches)
            .map_or(0, |f| f.inliers.len());
        let ft = prism_topomap::matching::fitness::fitness(&current, &location, pair.truth);
        let fr = prism_topomap::matching::fitness::fitness(&current, &location, prism_topomap::matching::refine::refine(&current, &location, pair.truth));
        eprintln!("TRUTH {k} {:.3} {:.3} {:.3} {:.3} {:.3}", pair.iou, ft.score, ft.strict_agreement, fr.score, fr.strict_agreement);
        let t0 = std::time::Instant::now();
        let res = matcher.align_features(&current, &cf, &location, &lf);
        eprintln!("TIME {:.3}", t0.elapsed().as_secs_f64() * 1e3);
        let (kind, err_m, err_deg, score, strict, inl) = match res {
            Ok(a) => {
                let e = a.candidate_from_reference;
                let dth = prism_topomap::pose::wrap_angle(e.theta - pair.truth.theta).to_degrees();
                ("ok".to_string(), e.distance_to(&pair.truth), dth, a.score, a.strict_agreement, a.inliers)
            }
            Err(f) => (format!("{f:?}").replace(',', ";"), f64::NAN, f64::NAN, 0.0, 0.0, 0),
        };
        println!(
            "{ncons},{tcons},{t_ratio},{},{t_nn},{k},{:.3},{:.2},{:.1},{},{},{},{},{kind},{err_m:.3},{err_deg:.2},{score:.3},{strict:.3},{inl}",
            all.len(),
            pair.iou,
            pair.truth.distance_to(&prism_topomap::pose::Pose2::IDENTITY),
            pair.truth.theta.to_degrees(),
            lf.len(),
            cf.len(),
            ratio.len(),
            seed
        );
    }
    Ok(())
}
