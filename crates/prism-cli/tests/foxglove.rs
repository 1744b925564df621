//! `--mcap-out`: the Intel excerpt's run written for Foxglove reads back with the well-known
//! schemas, one message per frame where there should be, and valid JSON throughout.

mod common;

use base64::Engine;
use prism_cli::foxglove::FoxgloveWriter;
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_io::bag::{BagEvent, EventStream};
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper};
use std::collections::BTreeMap;

#[test]
fn a_run_written_for_foxglove_reads_back_with_its_schemas() {
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let loaded = run_log::load(&common::intel_excerpt(), source, &Config::default().clock).unwrap();
    let dir = std::env::temp_dir().join(format!("prism-foxglove-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut writer = FoxgloveWriter::create(&path).unwrap();
    let mut mapper = Mapper::new(Config::default());
    let record = run_log::run(&mut mapper, loaded.frames(), 0, false, |mapper, frame| {
        writer.frame(mapper, frame)
    })
    .unwrap();
    let counts = writer.counts;
    writer.finish(&mapper).unwrap();
    assert!(!dir.join("run.mcap.partial").exists());

    let mut topics: BTreeMap<u32, (String, String)> = BTreeMap::new();
    let mut messages: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut stream = EventStream::open(&path).unwrap();
    while let Some(event) = stream.next_event() {
        match event {
            BagEvent::Connection(id, connection) => {
                assert_eq!(connection.encoding, "json");
                topics.insert(id, (connection.topic, connection.type_name));
            }
            BagEvent::Message {
                connection, data, ..
            } => {
                let (topic, _) = &topics[&connection];
                let value: serde_json::Value = serde_json::from_slice(&data).unwrap();
                messages.entry(topic.clone()).or_default().push(value);
            }
        }
    }
    assert!(stream.truncated.is_none(), "{:?}", stream.truncated);
    let schemas: BTreeMap<&str, &str> = topics
        .values()
        .map(|(topic, schema)| (topic.as_str(), schema.as_str()))
        .collect();
    assert_eq!(schemas["/graph"], "foxglove.SceneUpdate");
    assert_eq!(schemas["/tf"], "foxglove.FrameTransform");
    assert_eq!(schemas["/location_grid"], "foxglove.Grid");
    assert_eq!(schemas["/scan"], "foxglove.LaserScan");

    let frames = record.frames.len();
    let localized = record
        .frames
        .iter()
        .filter(|f| f.location.is_some())
        .count();
    assert_eq!(messages["/scan"].len(), frames);
    assert_eq!(messages["/tf"].len(), 2 * localized);
    assert_eq!(
        counts,
        [0, 1, 2, 3].map(|i| messages[["/graph", "/tf", "/location_grid", "/scan"][i]].len())
    );
    // One grid each time the robot entered a location: at least one per location.
    assert!(messages["/location_grid"].len() >= mapper.map().len());
    let last_graph = messages["/graph"].last().unwrap();
    let entity = &last_graph["entities"][0];
    assert_eq!(
        entity["spheres"].as_array().unwrap().len(),
        mapper.map().len()
    );
    assert_eq!(
        entity["lines"][0]["points"].as_array().unwrap().len(),
        2 * mapper.map().edge_count()
    );
    for grid in &messages["/location_grid"] {
        let data = base64::engine::general_purpose::STANDARD
            .decode(grid["data"].as_str().unwrap())
            .unwrap();
        let columns = grid["column_count"].as_u64().unwrap() as usize;
        assert!(columns > 0 && data.len() % columns == 0);
        assert!(data.iter().all(|&v| matches!(v as i8, -1 | 0 | 100)));
    }
}
