//! The self-contained demo and simulated run folders, end to end through the binary.

use prism_sim::world::procedural::{ProceduralConfig, generate};
use std::process::Command;

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_prism-topomap"))
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("prism-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

#[test]
fn the_demo_needs_no_data_and_maps_one_component() {
    let out = temp_dir("demo");
    let output = binary()
        .current_dir(std::env::temp_dir())
        .args(["demo", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    eprintln!("{stdout}");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains(" 1 component(s)"), "{stdout}");
    assert!(stdout.contains("false edges 0,"), "{stdout}");
    assert!(out.join("map.png").is_file() && out.join("map.prism").is_file());
    std::fs::remove_dir_all(&out).ok();
}

/// Runs the binary with `args`; asserts success and returns its standard output.
fn run_ok(args: &[&std::ffi::OsStr]) -> String {
    let output = binary().args(args).output().unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn a_simulated_run_folder_maps_and_localizes() {
    let run = temp_dir("run");
    let waypoints = run.with_extension("txt");
    // From the first room of procedural building 4 to its last one and back, with a laser.
    let world = generate(&ProceduralConfig::new(4));
    let rooms = world.rooms();
    let (a, b) = (rooms[0].area.centre(), rooms[rooms.len() - 1].area.centre());
    let text = format!(
        "# x y\n{} {}\n{} {}\n{} {}\n",
        a[0], a[1], b[0], b[1], a[0], a[1]
    );
    std::fs::write(&waypoints, text).unwrap();
    let os = |s: &'static str| std::ffi::OsStr::new(s);
    let sim = |waypoints: &std::path::Path| {
        [
            os("sim"),
            os("procedural:4"),
            os("--sensor"),
            os("laser"),
            os("--quiet"),
        ]
        .into_iter()
        .chain([
            os("--waypoints"),
            waypoints.as_os_str(),
            os("--out"),
            run.as_os_str(),
        ])
        .map(std::ffi::OsStr::to_os_string)
        .collect::<Vec<_>>()
    };
    let args = sim(&waypoints);
    run_ok(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
    for file in [
        "times.txt",
        "odometry.txt",
        "poses.txt",
        "world.png",
        "sim.toml",
    ] {
        assert!(run.join(file).is_file(), "{file}");
    }
    let out = run.with_extension("map");
    let stdout = run_ok(&[
        os("map"),
        run.as_os_str(),
        os("--quiet"),
        os("--out"),
        out.as_os_str(),
    ]);
    assert!(stdout.contains("1 component(s)"), "{stdout}");
    let map = out.join("map.prism");
    let stdout = run_ok(&[
        os("localize"),
        os("--quiet"),
        os("--map"),
        map.as_os_str(),
        run.as_os_str(),
    ]);
    assert!(stdout.starts_with("localized "), "{stdout}");
    // A bad waypoint (inside a wall) is a clear error, not a panic.
    std::fs::write(&waypoints, "0.0 0.0\n5 5\n").unwrap();
    let output = binary().args(sim(&waypoints)).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("not reachable"),
        "{stderr}"
    );
    for path in [&run, &out] {
        std::fs::remove_dir_all(path).ok();
    }
    std::fs::remove_file(&waypoints).ok();
}

#[test]
fn eval_measures_a_simulated_world_and_writes_its_tables() {
    let out = temp_dir("eval");
    let stdout = run_ok(&[
        std::ffi::OsStr::new("eval"),
        std::ffi::OsStr::new("--worlds"),
        std::ffi::OsStr::new("procedural:1"),
        std::ffi::OsStr::new("--noise"),
        std::ffi::OsStr::new("large"),
        std::ffi::OsStr::new("--pairs"),
        std::ffi::OsStr::new("200"),
        std::ffi::OsStr::new("--out"),
        out.as_os_str(),
    ]);
    assert!(stdout.contains("## Mapping quality (Table V)"), "{stdout}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let quality = &results[0]["quality"];
    assert_eq!(quality["n_comp"], 1, "{quality}");
    assert_eq!(quality["inconsistent_edges"], 0, "{quality}");
    assert!(quality["coverage"].as_f64().unwrap() >= 0.85, "{quality}");
    assert!(quality["spl"].as_f64().unwrap() >= 0.8, "{quality}");
    assert!(out.join("procedural-1-large-0.png").is_file());
    assert!(out.join("table_v.md").is_file() && out.join("table_vi.md").is_file());
    std::fs::remove_dir_all(&out).ok();
}
