//! `prism-topomap eval --report`: the four tables of the paper in one Markdown file, our rows
//! beside the published ones. The published rows come from other data (Habitat on
//! Matterport3D scenes, a V100/RTX 2060), so they are marked as such: they anchor the scale,
//! they are not a same-run comparison.

/// Published rows of Table V: (method, noise, N_comp, coverage, SPL).
const PUBLISHED_V: [(&str, &str, f64, f64, f64); 5] = [
    ("PRISM-TopoMap", "zero", 1.0, 0.90, 0.85),
    ("PRISM-TopoMap", "medium", 1.0, 0.92, 0.87),
    ("PRISM-TopoMap", "large", 1.0, 0.93, 0.92),
    ("RTAB-Map", "zero", 1.0, 0.79, 0.86),
    ("RTAB-Map", "large", 1.6, 0.68, 0.61),
];

/// Published rows of Table IV: (method, precision, recall@0.5, recall@0.25, runtime ms).
const PUBLISHED_IV: [(&str, f64, f64, f64, f64); 5] = [
    ("RANSAC + ICP", 0.84, 0.75, 0.53, 360.0),
    ("6× ICP", 0.78, 0.09, 0.05, 580.0),
    ("GeoTransformer", 0.22, 0.85, 0.67, 280.0),
    ("Feature2D-SIFT", 1.00, 0.85, 0.56, 75.0),
    ("Feature2D-ORB", 1.00, 0.97, 0.69, 12.0),
];

/// Published rows of Table III: (method, AR@1, AR@5).
const PUBLISHED_III: [(&str, f64, f64); 5] = [
    ("GeM (RGB)", 90.09, 98.50),
    ("MinkLoc3Dv2 (cloud)", 93.16, 97.79),
    ("MinkLoc++", 93.96, 98.18),
    ("MSSPlace", 95.21, 98.69),
    ("MSSPlace-G", 95.26, 99.14),
];

/// Published rows of Table VI: (method, RAM GB, update s, loop closure s, map MB).
const PUBLISHED_VI: [(&str, f64, f64, f64, f64); 3] = [
    ("PRISM-TopoMap", 0.15, 0.11, 0.11, 0.4),
    ("ORB-SLAM3", 0.60, 0.13, 0.25, 237.0),
    ("Hydra", 2.2, 0.9, 2.0, 195.0),
];

/// Our tables, already formatted.
pub struct OurTables<'a> {
    /// Table V (per run and mean per noise level).
    pub mapping: &'a str,
    /// Table IV.
    pub matching: &'a str,
    /// Table III.
    pub place: &'a str,
    /// Table VI (per run).
    pub performance: &'a str,
    /// Growth with trajectory length.
    pub scaling: &'a str,
    /// How the report was made (command, machine, time).
    pub provenance: &'a str,
}

/// The report's Markdown.
pub fn report(ours: &OurTables) -> String {
    let mut text = String::from("# prism-topomap: the paper's tables on our worlds\n\n");
    text += ours.provenance;
    text += "\n\nRows marked *published, other data* are the paper's own numbers (Habitat on Matterport3D scenes, other hardware). They are printed for scale; they are **not** a same-run comparison.\n\n";
    text += "## Table V: mapping quality\n\nOurs:\n\n";
    text += ours.mapping;
    text += "\n| method (published, other data) | noise | N_comp | coverage | SPL |\n|---|---|---|---|---|\n";
    for (method, noise, n, c, s) in PUBLISHED_V {
        text += &format!("| {method} | {noise} | {n:.1} | {c:.2} | {s:.2} |\n");
    }
    text += "\n## Table IV: scan matching\n\nOurs:\n\n";
    text += ours.matching;
    text += "\n| method (published, other data: 8,025 Habitat pairs, mean IoU 0.25) | precision | recall@IoU>0.5 | recall@IoU>0.25 | ms |\n|---|---|---|---|---|\n";
    for (method, p, r5, r25, ms) in PUBLISHED_IV {
        text += &format!("| {method} | {p:.2} | {r5:.2} | {r25:.2} | {ms:.0} |\n");
    }
    text += "\n## Table III: place recognition\n\nOurs (Scan Context, training-free; a match is a retrieved frame within 5 m):\n\n";
    text += ours.place;
    text += "\n| method (published, other data: Habitat test scenes) | AR@1 % | AR@5 % |\n|---|---|---|\n";
    for (method, a1, a5) in PUBLISHED_III {
        text += &format!("| {method} | {a1:.2} | {a5:.2} |\n");
    }
    text += "\n## Table VI: performance\n\nOurs:\n\n";
    text += ours.performance;
    text += "\nGrowth with trajectory length (a large procedural building, the tour driven there and back; plot `scaling.png`):\n\n";
    text += ours.scaling;
    text += "\n| method (published, other data: i5-9500F + RTX 2060) | RAM GB | map update s | loop closure s | map size MB |\n|---|---|---|---|---|\n";
    for (method, ram, update, closure, size) in PUBLISHED_VI {
        text += &format!("| {method} | {ram:.2} | {update:.2} | {closure:.2} | {size:.1} |\n");
    }
    text
}
