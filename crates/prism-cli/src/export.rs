//! Open exports of a run: `graph.json` and `frames.csv` (formats of the core issue), readable
//! by any tool, e.g. `shared/tools/check_log_run.py`.

use crate::metrics::FrameRecord;
use anyhow::{Context, Result};
use prism_topomap::graph::TopoMap;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

#[derive(Serialize)]
struct GraphJson {
    locations: Vec<LocationJson>,
    edges: Vec<EdgeJson>,
}

#[derive(Serialize)]
struct LocationJson {
    id: usize,
    created_at_frame: u64,
    created_at_stamp: f64,
}

#[derive(Serialize)]
struct EdgeJson {
    u: usize,
    v: usize,
    u_from_v: [f64; 3],
    /// Row-major 3×3 covariance of `u_from_v` over `(x, y, θ)`, in u's frame.
    covariance: [[f64; 3]; 3],
}

/// Creates the folder `path` is to be written in, if missing.
pub fn create_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display())),
        _ => Ok(()),
    }
}

/// Writes `graph.json`.
pub fn write_graph_json(map: &TopoMap, path: &Path) -> Result<()> {
    let graph = GraphJson {
        locations: map
            .locations()
            .iter()
            .enumerate()
            .map(|(id, l)| LocationJson {
                id,
                created_at_frame: l.created_at_frame,
                created_at_stamp: l.created_at_stamp,
            })
            .collect(),
        edges: map
            .edges()
            .into_iter()
            .map(|e| EdgeJson {
                u: e.u,
                v: e.v,
                u_from_v: e.u_from_v.to_array(),
                covariance: e.covariance.0,
            })
            .collect(),
    };
    let text = serde_json::to_string(&graph)?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Writes `frames.csv`: `frame,stamp,location,x,y,theta`, one row per input frame; a frame
/// not yet localized has an empty location and pose.
pub fn write_frames_csv(frames: &[FrameRecord], path: &Path) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "frame,stamp,location,x,y,theta")?;
    for (index, record) in frames.iter().enumerate() {
        match record.location {
            Some(location) => {
                let p = record.location_from_base;
                writeln!(
                    out,
                    "{index},{:.6},{location},{:.6},{:.6},{:.6}",
                    record.stamp, p.x, p.y, p.theta
                )?;
            }
            None => writeln!(out, "{index},{:.6},,,,", record.stamp)?,
        }
    }
    out.flush()?;
    Ok(())
}
