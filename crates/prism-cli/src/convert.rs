//! `convert`: a CARMEN log, a run folder or a bag written as a ROS 2 bag in MCAP, so that the
//! data opens in ROS tools (`ros2 bag`, rosbags, Foxglove).

use crate::run_log::{LoadedLog, frame_bar};
use anyhow::{Context, Result, bail};
use prism_io::bag::ros2_write::Ros2BagWriter;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Writes every frame of `loaded` to `out` (`.mcap`); the file appears only once complete.
/// Returns the number of frames written.
pub fn convert(loaded: &LoadedLog, out: &Path, progress: bool) -> Result<usize> {
    if out.extension().is_none_or(|e| e != "mcap") {
        bail!("{}: the output must be an .mcap file", out.display());
    }
    crate::export::create_parent(out)?;
    let partial = out.with_extension("mcap.partial");
    let file = File::create(&partial).with_context(|| format!("creating {}", partial.display()))?;
    let mut writer = Ros2BagWriter::new(BufWriter::new(file))?;
    let bar = frame_bar(loaded.len(), progress);
    let mut written = 0;
    for frame in loaded.frames() {
        writer
            .write(&frame)
            .with_context(|| format!("writing {}", partial.display()))?;
        written += 1;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let file = writer
        .finish()
        .with_context(|| format!("writing {}", partial.display()))?;
    file.into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("writing {}", partial.display()))?;
    std::fs::rename(&partial, out).with_context(|| format!("renaming to {}", out.display()))?;
    Ok(written)
}
