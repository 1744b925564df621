//! Two bits per cell, over the window of known cells only: a 360×360 grid takes at most
//! 32 400 bytes instead of 129 600, and a 180° scan, which observes a fraction of its grid,
//! far less. Map files keep the whole grid at two bits a cell (the format of version 2), so
//! that the window is a matter of memory only.

use super::{Cell, GridGeometry, LocalGrid, Window};
use serde::{Deserialize, Serialize};

const CELLS_PER_BYTE: usize = 4;

/// A [`LocalGrid`] packed at 2 bits per cell, the form in which locations keep their grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "WholeGrid", into = "WholeGrid")]
pub struct PackedGrid {
    geometry: GridGeometry,
    /// The rectangle holding every known cell; every cell outside it is unknown.
    window: Window,
    /// Two bits a cell of `window`, row-major.
    bytes: Vec<u8>,
    /// False for a grid read from a file whose byte count does not fit its geometry.
    consistent: bool,
}

/// The stored form: every cell of the grid, two bits each, row-major.
#[derive(Serialize, Deserialize)]
struct WholeGrid {
    geometry: GridGeometry,
    bytes: Vec<u8>,
}

impl PackedGrid {
    /// Packs a grid.
    pub fn pack(grid: &LocalGrid) -> Self {
        let window = grid.known_window(0).unwrap_or(Window {
            rows: 0..0,
            cols: 0..0,
        });
        let size = grid.size();
        let cells = window.rows.clone().flat_map(|row| {
            let line = &grid.cells()[row * size..(row + 1) * size];
            line[window.cols.clone()].iter().copied()
        });
        Self {
            geometry: grid.geometry(),
            bytes: pack_cells(cells, window.rows.len() * window.cols.len()),
            window,
            consistent: true,
        }
    }

    /// Unpacks into a full grid.
    pub fn unpack(&self) -> LocalGrid {
        let mut grid = LocalGrid::unknown(self.geometry);
        let (width, size) = (self.window.cols.len(), self.geometry.size);
        for (k, row) in self.window.rows.clone().enumerate() {
            let line = &mut grid.cells[row * size..][self.window.cols.clone()];
            for (j, cell) in line.iter_mut().enumerate() {
                *cell = cell_at(&self.bytes, k * width + j);
            }
        }
        // The window is the packed grid's known window exactly (`pack`).
        let known = (!self.window.rows.is_empty() && !self.window.cols.is_empty())
            .then(|| self.window.clone());
        grid.extent = super::extent::Extent::with_known_window(known);
        grid
    }

    /// The geometry of the packed grid.
    pub fn geometry(&self) -> GridGeometry {
        self.geometry
    }

    /// True when the byte count fits the geometry (a check for grids read from files).
    pub fn is_consistent(&self) -> bool {
        self.consistent
            && self.geometry.size > 0
            && self.geometry.resolution.is_finite()
            && self.geometry.resolution > 0.0
    }

    /// Bytes used by the cells.
    pub fn byte_len(&self) -> usize {
        self.bytes.len()
    }
}

fn pack_cells(cells: impl Iterator<Item = Cell>, count: usize) -> Vec<u8> {
    let mut bytes = vec![0u8; count.div_ceil(CELLS_PER_BYTE)];
    for (index, cell) in cells.enumerate() {
        bytes[index / CELLS_PER_BYTE] |= (cell as u8) << (2 * (index % CELLS_PER_BYTE));
    }
    bytes
}

fn cell_at(bytes: &[u8], index: usize) -> Cell {
    Cell::from_code((bytes[index / CELLS_PER_BYTE] >> (2 * (index % CELLS_PER_BYTE))) & 0b11)
}

impl From<WholeGrid> for PackedGrid {
    fn from(whole: WholeGrid) -> Self {
        let geometry = whole.geometry;
        // A grid without cells, or whose bytes do not hold its cells, comes from a damaged
        // file: it is kept as inconsistent, and the map's checks refuse it.
        let cells = geometry.size.checked_mul(geometry.size).filter(|c| *c > 0);
        if cells.is_none_or(|cells| whole.bytes.len() != cells.div_ceil(CELLS_PER_BYTE)) {
            return PackedGrid {
                geometry,
                window: Window {
                    rows: 0..0,
                    cols: 0..0,
                },
                bytes: Vec::new(),
                consistent: false,
            };
        }
        let mut grid = LocalGrid::unknown(geometry);
        let size = geometry.size;
        for index in 0..size * size {
            grid.set(index / size, index % size, cell_at(&whole.bytes, index));
        }
        PackedGrid::pack(&grid)
    }
}

impl From<PackedGrid> for WholeGrid {
    fn from(packed: PackedGrid) -> Self {
        let grid = packed.unpack();
        WholeGrid {
            geometry: packed.geometry,
            bytes: pack_cells(grid.cells().iter().copied(), grid.cells().len()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stored_grid_without_cells_is_inconsistent() {
        let geometry = GridGeometry {
            resolution: 0.1,
            size: 0,
        };
        let whole = WholeGrid {
            geometry,
            bytes: Vec::new(),
        };
        assert!(!PackedGrid::from(whole).is_consistent());
    }

    #[test]
    fn pack_round_trip_and_size() {
        let geometry = GridGeometry::new(0.1, 18.0);
        let mut grid = LocalGrid::unknown(geometry);
        for k in 0..geometry.size {
            grid.set(k, k, Cell::Occupied);
            grid.set(k, geometry.size - 1 - k, Cell::Free);
        }
        let packed = PackedGrid::pack(&grid);
        assert_eq!(packed.unpack(), grid);
        assert!(packed.byte_len() <= 33_000, "{} bytes", packed.byte_len());
        assert!(packed.is_consistent());
    }

    #[test]
    fn only_the_known_window_is_kept_and_files_hold_the_whole_grid() {
        let geometry = GridGeometry::new(0.1, 18.0);
        let mut grid = LocalGrid::unknown(geometry);
        for row in 180..280 {
            for col in 100..150 {
                grid.set(
                    row,
                    col,
                    if col == 149 {
                        Cell::Occupied
                    } else {
                        Cell::Free
                    },
                );
            }
        }
        let packed = PackedGrid::pack(&grid);
        assert_eq!(packed.unpack(), grid);
        assert_eq!(packed.byte_len(), 100 * 50 / CELLS_PER_BYTE);
        let stored = postcard::to_allocvec(&packed).unwrap();
        let whole: WholeGrid = postcard::from_bytes(&stored).unwrap();
        assert_eq!(whole.bytes.len(), 360 * 360 / CELLS_PER_BYTE);
        let read: PackedGrid = postcard::from_bytes(&stored).unwrap();
        assert_eq!(read, packed);
        let empty = PackedGrid::pack(&LocalGrid::unknown(geometry));
        assert_eq!(empty.byte_len(), 0);
        assert_eq!(empty.unpack(), LocalGrid::unknown(geometry));
        let truncated = WholeGrid {
            geometry,
            bytes: vec![0; 10],
        };
        assert!(!PackedGrid::from(truncated).is_consistent());
    }
}
