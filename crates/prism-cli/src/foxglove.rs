//! `--mcap-out`: a mapping or localization run as an MCAP file with Foxglove's well-known
//! schemas (JSON-encoded), so that a person can scrub through the run in Foxglove.
//!
//! Topics:
//! - `/graph` (`foxglove.SceneUpdate`): the locations (spheres, labelled) and edges (a line
//!   list) in the frame `graph`, republished when the graph changes (at most once a second of
//!   log time, and at the last frame);
//! - `/tf` (`foxglove.FrameTransform`): `graph → location` (the current location) and
//!   `location → base_link` (the tracked `location_from_base`) at every frame;
//! - `/location_grid` (`foxglove.Grid`): the current location's occupancy grid, cropped to its
//!   known cells (int8: −1 unknown, 0 free, 100 occupied, Foxglove's "map" colours), in the
//!   frame `location`, each time the robot enters a location;
//! - `/scan` (`foxglove.LaserScan`): each frame's scan in `base_link`.
//!
//! The map has no global coordinates. The picture's `graph` frame lays the locations out by
//! composing edge poses along a breadth-first tree from the first location of each component
//! (components side by side); it is for looking only.

mod layout;
mod schemas;

use anyhow::{Context, Result};
use base64::Engine;
use prism_io::bag::mcap_write::McapWriter;
use prism_topomap::graph::{LocationId, TopoMap};
use prism_topomap::{Cell, Frame, Mapper, Pose2, RangeData};
use serde_json::{Value, json};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The graph is republished at most this often while it changes, seconds of log time.
const GRAPH_PERIOD: f64 = 1.0;

/// Writes a run as Foxglove MCAP, one frame at a time.
pub struct FoxgloveWriter {
    writer: McapWriter<BufWriter<File>>,
    path: PathBuf,
    graph: u16,
    tf: u16,
    grid: u16,
    scan: u16,
    /// The graph's size at its last publication, and the stamp of it.
    published_graph: Option<((usize, usize), f64)>,
    shown_location: Option<LocationId>,
    last_stamp: f64,
    /// Messages written per topic: graph, tf, grid, scan.
    pub counts: [usize; 4],
}

impl FoxgloveWriter {
    /// Creates the file (written as `PATH.partial`, renamed by [`FoxgloveWriter::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        crate::export::create_parent(path)?;
        let partial = path.with_extension("mcap.partial");
        let file =
            File::create(&partial).with_context(|| format!("creating {}", partial.display()))?;
        let mut writer = McapWriter::new(BufWriter::new(file), "")?.compressed();
        let mut channel = |name: &str, schema: Value, topic: &str| {
            let id = writer.add_schema(name, "jsonschema", schema.to_string().as_bytes());
            writer.add_channel(id, topic, "json")
        };
        let graph = channel("foxglove.SceneUpdate", schemas::scene_update(), "/graph");
        let tf = channel("foxglove.FrameTransform", schemas::frame_transform(), "/tf");
        let grid = channel("foxglove.Grid", schemas::grid(), "/location_grid");
        let scan = channel("foxglove.LaserScan", schemas::laser_scan(), "/scan");
        Ok(FoxgloveWriter {
            writer,
            path: path.to_path_buf(),
            graph,
            tf,
            grid,
            scan,
            published_graph: None,
            shown_location: None,
            last_stamp: 0.0,
            counts: [0; 4],
        })
    }

    fn write(&mut self, channel: u16, stamp: f64, message: &Value) -> Result<()> {
        let index = [self.graph, self.tf, self.grid, self.scan]
            .iter()
            .position(|&c| c == channel)
            .expect("a channel of this writer");
        self.counts[index] += 1;
        self.writer
            .write(channel, nanoseconds(stamp), message.to_string().as_bytes())
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// Publishes the graph when it changed since its last publication and `GRAPH_PERIOD` has
    /// passed (or `now` is set); returns the layout.
    fn publish_graph(&mut self, map: &TopoMap, stamp: f64, now: bool) -> Result<Vec<Pose2>> {
        let size = (map.len(), map.edge_count());
        let due = match self.published_graph {
            None => true,
            Some((published, at)) => published != size && (stamp - at >= GRAPH_PERIOD || now),
        };
        let layout = layout::lay_out(map);
        if due && !map.is_empty() {
            self.write(self.graph, stamp, &scene(map, &layout, stamp))?;
            self.published_graph = Some((size, stamp));
        }
        Ok(layout)
    }

    /// Publishes a location's grid (the topic shows one grid: the latest).
    fn publish_grid(&mut self, map: &TopoMap, location: LocationId, stamp: f64) -> Result<()> {
        match grid(map, location, stamp) {
            Some(message) => self.write(self.grid, stamp, &message),
            None => Ok(()),
        }
    }

    /// Writes what the mapper shows after `frame`.
    pub fn frame(&mut self, mapper: &Mapper, frame: &Frame) -> Result<()> {
        let map = mapper.map();
        let stamp = frame.stamp;
        self.last_stamp = stamp;
        let layout = self.publish_graph(map, stamp, false)?;
        if let Some((location, location_from_base)) = mapper.current() {
            let graph_from_location = layout[location];
            self.write(
                self.tf,
                stamp,
                &transform(stamp, "graph", "location", graph_from_location),
            )?;
            self.write(
                self.tf,
                stamp,
                &transform(stamp, "location", "base_link", location_from_base),
            )?;
            if self.shown_location != Some(location) {
                self.shown_location = Some(location);
                self.publish_grid(map, location, stamp)?;
            }
        }
        if let RangeData::Scan(scan) = &frame.range {
            let end = scan.beam_angle(scan.ranges.len().saturating_sub(1));
            let ranges: Vec<Value> = scan
                .ranges
                .iter()
                .map(|&r| {
                    if r.is_finite() && r < scan.range_max {
                        json!(r)
                    } else {
                        json!(0.0)
                    }
                })
                .collect();
            let message = json!({
                "timestamp": time(stamp),
                "frame_id": "base_link",
                "pose": pose(scan.base_from_laser),
                "start_angle": scan.angle_min,
                "end_angle": end,
                "ranges": ranges,
                "intensities": [],
            });
            self.write(self.scan, stamp, &message)?;
        }
        Ok(())
    }

    /// Publishes the final graph, writes the summary and moves the file into place.
    pub fn finish(mut self, mapper: &Mapper) -> Result<()> {
        self.publish_graph(mapper.map(), self.last_stamp, true)?;
        let partial = self.path.with_extension("mcap.partial");
        let out = self.writer.finish()?;
        out.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.sync_all())
            .with_context(|| format!("writing {}", partial.display()))?;
        std::fs::rename(&partial, &self.path)
            .with_context(|| format!("renaming to {}", self.path.display()))
    }
}

fn nanoseconds(stamp: f64) -> u64 {
    (stamp.max(0.0) * 1e9).round() as u64
}

fn time(stamp: f64) -> Value {
    let ns = nanoseconds(stamp);
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn pose(p: Pose2) -> Value {
    let (sin, cos) = (p.theta / 2.0).sin_cos();
    json!({
        "position": { "x": p.x, "y": p.y, "z": 0.0 },
        "orientation": { "x": 0.0, "y": 0.0, "z": sin, "w": cos },
    })
}

fn transform(stamp: f64, parent: &str, child: &str, parent_from_child: Pose2) -> Value {
    let (sin, cos) = (parent_from_child.theta / 2.0).sin_cos();
    json!({
        "timestamp": time(stamp),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": parent_from_child.x, "y": parent_from_child.y, "z": 0.0 },
        "rotation": { "x": 0.0, "y": 0.0, "z": sin, "w": cos },
    })
}

fn color(r: f64, g: f64, b: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": 1.0 })
}

/// The graph as one scene entity: a sphere and a label per location, a line list of edges.
fn scene(map: &TopoMap, layout: &[Pose2], stamp: f64) -> Value {
    let point = |p: &Pose2| json!({ "x": p.x, "y": p.y, "z": 0.0 });
    let spheres: Vec<Value> = layout
        .iter()
        .map(|p| {
            json!({
                "pose": pose(*p),
                "size": { "x": 0.4, "y": 0.4, "z": 0.4 },
                "color": color(0.86, 0.12, 0.12),
            })
        })
        .collect();
    let texts: Vec<Value> = layout
        .iter()
        .enumerate()
        .map(|(id, p)| {
            json!({
                "pose": pose(Pose2::new(p.x, p.y + 0.4, 0.0)),
                "billboard": true,
                "font_size": 12.0,
                "scale_invariant": true,
                "color": color(0.1, 0.1, 0.1),
                "text": id.to_string(),
            })
        })
        .collect();
    let points: Vec<Value> = map
        .edges()
        .iter()
        .flat_map(|e| [point(&layout[e.u]), point(&layout[e.v])])
        .collect();
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": time(stamp),
            "frame_id": "graph",
            "id": "topological-map",
            "lifetime": { "sec": 0, "nsec": 0 },
            "frame_locked": true,
            "metadata": [
                { "key": "locations", "value": map.len().to_string() },
                { "key": "edges", "value": map.edge_count().to_string() },
            ],
            "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "models": [],
            "spheres": spheres,
            "texts": texts,
            "lines": [{
                "type": 2,
                "pose": pose(Pose2::IDENTITY),
                "thickness": 2.0,
                "scale_invariant": true,
                "points": points,
                "color": color(0.16, 0.35, 0.86),
                "colors": [],
                "indices": [],
            }],
        }],
    })
}

/// A location's grid, cropped to its known cells: Foxglove's rows run along the grid's y (our
/// columns), its columns along x (our rows); the origin is the corner of the first cell.
/// `None` for a grid with no known cell.
fn grid(map: &TopoMap, location: LocationId, stamp: f64) -> Option<Value> {
    let grid = map.locations()[location].grid.unpack();
    let geometry = grid.geometry();
    let window = grid.bounding_window(0, Cell::is_known)?;
    let (columns, rows) = (window.rows.len(), window.cols.len());
    let mut data = Vec::with_capacity(columns * rows);
    for y_index in window.cols.clone() {
        for x_index in window.rows.clone() {
            data.push(match grid.get(x_index, y_index) {
                Cell::Unknown => (-1i8) as u8,
                Cell::Free => 0,
                Cell::Occupied => 100,
            });
        }
    }
    let [x, y] = geometry.centre_of(window.rows.start, window.cols.start);
    let half = geometry.resolution / 2.0;
    Some(json!({
        "timestamp": time(stamp),
        "frame_id": "location",
        "pose": pose(Pose2::new(x - half, y - half, 0.0)),
        "column_count": columns,
        "cell_size": { "x": geometry.resolution, "y": geometry.resolution },
        "row_stride": columns,
        "cell_stride": 1,
        "fields": [{ "name": "occupancy", "offset": 0, "type": 2 }],
        "data": base64::engine::general_purpose::STANDARD.encode(&data),
    }))
}
