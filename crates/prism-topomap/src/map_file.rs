//! The map file: versioned, checksummed, compressed, saved atomically.
//!
//! Layout: the 8-byte magic `PRISMTM\0`, the format version (u32 LE), the CRC-32 of the
//! payload (u32 LE), the payload length (u64 LE), then the payload: a deflate stream of the
//! postcard encoding of [`MapContents`]. Saving writes a temporary file beside the target,
//! fsyncs it and renames it over the target, so a crash mid-save leaves the previous map
//! intact. Loading checks magic, version, length, checksum and the graph's consistency, and
//! says which check failed.

use crate::graph::{Edge, Location, TopoMap, default_edge_covariance};
use crate::grid::GridGeometry;
use crate::pose::Pose2;
use crate::uncertainty::UncertainPose;
use flate2::Compression;
use flate2::read::DeflateDecoder;
use flate2::write::DeflateEncoder;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// First bytes of every map file.
pub const MAGIC: [u8; 8] = *b"PRISMTM\0";
/// The format written by this version: 2 adds each edge's covariance. Version 1 files are
/// still read; their edges get [`crate::graph::default_edge_covariance`].
pub const FORMAT_VERSION: u32 = 2;
/// The oldest format this version reads.
pub const OLDEST_FORMAT_VERSION: u32 = 1;
const HEADER_LEN: usize = 8 + 4 + 4 + 8;
/// Refuse payloads larger than this (a corrupt length field must not allocate gigabytes).
const MAX_PAYLOAD: u64 = 4 << 30;

/// Errors saving or loading a map.
#[derive(Debug, Error)]
pub enum MapFileError {
    /// Reading or writing failed.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, not chained, so that it shows once).
        error: std::io::Error,
    },
    /// The file does not start with the map magic.
    #[error("{0}: not a prism-topomap map file")]
    NotAMap(PathBuf),
    /// Written by an incompatible version.
    #[error(
        "{path}: map format version {found}, this build reads versions {OLDEST_FORMAT_VERSION} to {FORMAT_VERSION}"
    )]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
    },
    /// Shorter than its header says.
    #[error("{0}: truncated map file")]
    Truncated(PathBuf),
    /// Checksum or decoding failed.
    #[error("{path}: corrupt map file ({reason})")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

/// Everything a map file holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MapContents {
    /// Name of the place recognizer that made the descriptors.
    pub recognizer: String,
    /// Length of the descriptors.
    pub descriptor_dimension: usize,
    /// Geometry of the grids.
    pub grid_geometry: GridGeometry,
    /// Locations in id order.
    pub locations: Vec<Location>,
    /// Edges, each once.
    pub edges: Vec<Edge>,
}

impl MapContents {
    /// The contents of a map.
    pub fn from_map(
        map: &TopoMap,
        recognizer: &str,
        descriptor_dimension: usize,
        grid_geometry: GridGeometry,
    ) -> Self {
        Self {
            recognizer: recognizer.to_string(),
            descriptor_dimension,
            grid_geometry,
            locations: map.locations().to_vec(),
            edges: map.edges(),
        }
    }

    /// The graph, after checking that it is consistent.
    pub fn into_map(self) -> Result<TopoMap, String> {
        let mut map = TopoMap::new();
        for (id, location) in self.locations.into_iter().enumerate() {
            if !location.grid.is_consistent() || location.grid.geometry() != self.grid_geometry {
                return Err(format!("location {id} has a malformed grid"));
            }
            if location.descriptor.len() != self.descriptor_dimension {
                return Err(format!(
                    "location {id} has a descriptor of the wrong length"
                ));
            }
            map.add_location(location);
        }
        for edge in self.edges {
            let u_from_v = UncertainPose::new(edge.u_from_v, edge.covariance);
            if !map.add_uncertain_edge(edge.u, edge.v, u_from_v) {
                return Err(format!("invalid edge {}-{}", edge.u, edge.v));
            }
        }
        Ok(map)
    }
}

/// The bytes of a map file for `contents` (header, CRC-32 and deflated payload).
pub fn encode(contents: &MapContents) -> Result<Vec<u8>, String> {
    let encoded = postcard::to_allocvec(contents).map_err(|e| format!("encoding failed: {e}"))?;
    let mut encoder = DeflateEncoder::new(Vec::new(), Compression::default());
    encoder
        .write_all(&encoded)
        .map_err(|e| format!("compression failed: {e}"))?;
    let payload = encoder
        .finish()
        .map_err(|e| format!("compression failed: {e}"))?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Encodes and writes `contents` to `path` atomically.
pub fn save(path: &Path, contents: &MapContents) -> Result<(), MapFileError> {
    let io_error = |error| MapFileError::Io {
        path: path.to_path_buf(),
        error,
    };
    let bytes = encode(contents).map_err(|reason| MapFileError::Corrupt {
        path: path.to_path_buf(),
        reason,
    })?;

    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "map".into());
    let temporary = path.with_file_name(format!(".{file_name}.tmp"));
    let write = || -> std::io::Result<()> {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(&bytes)?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)?;
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            // Persist the rename itself; not every platform can open a directory.
            if let Ok(directory) = std::fs::File::open(parent) {
                let _ = directory.sync_all();
            }
        }
        Ok(())
    };
    write().map_err(|source| {
        let _ = std::fs::remove_file(&temporary);
        io_error(source)
    })
}

/// Reads and checks a map file.
pub fn load(path: &Path) -> Result<MapContents, MapFileError> {
    let bytes = std::fs::read(path).map_err(|error| MapFileError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    from_bytes(&bytes, path)
}

/// Checks and decodes the bytes of a map file; `path` names it in errors.
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<MapContents, MapFileError> {
    decode(bytes).map_err(|failure| match failure {
        DecodeFailure::NotAMap => MapFileError::NotAMap(path.to_path_buf()),
        DecodeFailure::Version(found) => MapFileError::UnsupportedVersion {
            path: path.to_path_buf(),
            found,
        },
        DecodeFailure::Truncated => MapFileError::Truncated(path.to_path_buf()),
        DecodeFailure::Corrupt(reason) => MapFileError::Corrupt {
            path: path.to_path_buf(),
            reason,
        },
    })
}

/// [`MapContents`] as format version 1 wrote it: edges without covariance.
#[derive(Deserialize)]
struct MapContentsV1 {
    recognizer: String,
    descriptor_dimension: usize,
    grid_geometry: GridGeometry,
    locations: Vec<Location>,
    edges: Vec<EdgeV1>,
}

#[derive(Deserialize)]
struct EdgeV1 {
    u: usize,
    v: usize,
    u_from_v: Pose2,
}

impl From<MapContentsV1> for MapContents {
    fn from(old: MapContentsV1) -> Self {
        Self {
            recognizer: old.recognizer,
            descriptor_dimension: old.descriptor_dimension,
            grid_geometry: old.grid_geometry,
            locations: old.locations,
            edges: old
                .edges
                .into_iter()
                .map(|e| Edge {
                    u: e.u,
                    v: e.v,
                    u_from_v: e.u_from_v,
                    covariance: default_edge_covariance(&e.u_from_v),
                })
                .collect(),
        }
    }
}

enum DecodeFailure {
    NotAMap,
    Version(u32),
    Truncated,
    Corrupt(String),
}

fn decode(bytes: &[u8]) -> Result<MapContents, DecodeFailure> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(DecodeFailure::NotAMap);
    }
    if bytes.len() < HEADER_LEN {
        return Err(DecodeFailure::Truncated);
    }
    let word =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let version = word(8);
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(DecodeFailure::Version(version));
    }
    let checksum = word(12);
    let mut length = [0u8; 8];
    length.copy_from_slice(&bytes[16..24]);
    let length = u64::from_le_bytes(length);
    if length > MAX_PAYLOAD {
        return Err(DecodeFailure::Corrupt(format!(
            "payload length {length} is implausible"
        )));
    }
    let payload = &bytes[HEADER_LEN..];
    if (payload.len() as u64) < length {
        return Err(DecodeFailure::Truncated);
    }
    let payload = &payload[..length as usize];
    if crc32fast::hash(payload) != checksum {
        return Err(DecodeFailure::Corrupt("checksum mismatch".into()));
    }
    let mut encoded = Vec::new();
    DeflateDecoder::new(payload)
        .read_to_end(&mut encoded)
        .map_err(|e| DecodeFailure::Corrupt(format!("decompression failed: {e}")))?;
    let decoded = if version == 1 {
        postcard::from_bytes::<MapContentsV1>(&encoded).map(MapContents::from)
    } else {
        postcard::from_bytes(&encoded)
    };
    decoded.map_err(|e| DecodeFailure::Corrupt(format!("decoding failed: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Cell, LocalGrid, PackedGrid};
    use crate::pose::Pose2;

    fn sample() -> MapContents {
        let geometry = GridGeometry::new(0.1, 18.0);
        let mut map = TopoMap::new();
        for k in 0..3 {
            let mut grid = LocalGrid::unknown(geometry);
            for col in 100..260 {
                grid.set(150 + k, col, Cell::Occupied);
                grid.set(170, col, Cell::Free);
            }
            map.add_location(Location {
                grid: PackedGrid::pack(&grid),
                descriptor: vec![k as f32; 8],
                odom_from_location: Pose2::new(k as f64, 0.0, 0.0),
                odometer_at_creation: k as f64,
                created_at_frame: k as u64,
                created_at_stamp: k as f64,
                truth: None,
            });
        }
        map.add_edge(0, 1, Pose2::new(1.0, 0.0, 0.1));
        map.add_edge(1, 2, Pose2::new(1.0, 0.5, -0.1));
        MapContents::from_map(&map, "scan_context", 8, geometry)
    }

    fn temporary(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("prism-map-file-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("map.prism")
    }

    #[test]
    fn round_trip_and_size_per_location() {
        let path = temporary("round-trip");
        let contents = sample();
        save(&path, &contents).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size < 3 * 20_000, "{size} bytes for 3 locations");
        let loaded = load(&path).unwrap();
        let map = loaded.into_map().unwrap();
        assert_eq!(map, contents.into_map().unwrap());
    }

    #[test]
    fn corrupt_files_give_clear_errors_and_saving_is_atomic() {
        let path = temporary("corrupt");
        save(&path, &sample()).unwrap();
        let good = std::fs::read(&path).unwrap();

        std::fs::write(&path, b"hello").unwrap();
        assert!(matches!(load(&path), Err(MapFileError::NotAMap(_))));

        std::fs::write(&path, &good[..good.len() / 2]).unwrap();
        assert!(matches!(load(&path), Err(MapFileError::Truncated(_))));

        let mut flipped = good.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0xff;
        std::fs::write(&path, &flipped).unwrap();
        let error = load(&path).unwrap_err().to_string();
        assert!(error.contains("checksum"), "{error}");

        let mut future = good.clone();
        future[8] = 99;
        std::fs::write(&path, &future).unwrap();
        assert!(matches!(
            load(&path),
            Err(MapFileError::UnsupportedVersion { found: 99, .. })
        ));

        // A save into a missing folder fails and leaves no partial file behind.
        let missing = path.with_file_name("no-such-dir").join("map.prism");
        assert!(save(&missing, &sample()).is_err());
        std::fs::write(&path, &good).unwrap();
        assert!(load(&path).is_ok());
    }

    #[test]
    fn version_one_files_load_with_default_edge_covariances() {
        #[derive(Serialize)]
        struct OldEdge {
            u: usize,
            v: usize,
            u_from_v: Pose2,
        }
        #[derive(Serialize)]
        struct OldContents {
            recognizer: String,
            descriptor_dimension: usize,
            grid_geometry: GridGeometry,
            locations: Vec<Location>,
            edges: Vec<OldEdge>,
        }
        let contents = sample();
        let old = OldContents {
            recognizer: contents.recognizer.clone(),
            descriptor_dimension: contents.descriptor_dimension,
            grid_geometry: contents.grid_geometry,
            locations: contents.locations.clone(),
            edges: contents
                .edges
                .iter()
                .map(|e| OldEdge {
                    u: e.u,
                    v: e.v,
                    u_from_v: e.u_from_v,
                })
                .collect(),
        };
        let mut encoder = DeflateEncoder::new(Vec::new(), Compression::default());
        encoder
            .write_all(&postcard::to_allocvec(&old).unwrap())
            .unwrap();
        let payload = encoder.finish().unwrap();
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&1u32.to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&payload);
        let path = temporary("version-one");
        std::fs::write(&path, &bytes).unwrap();
        let loaded = load(&path).unwrap();
        assert_eq!(loaded.edges, contents.edges);
        assert_eq!(loaded.into_map().unwrap(), contents.into_map().unwrap());
    }
}
