//! Two bits per cell: a 360×360 grid takes 32 400 bytes instead of 129 600.

use super::{Cell, GridGeometry, LocalGrid};
use serde::{Deserialize, Serialize};

const CELLS_PER_BYTE: usize = 4;

/// A [`LocalGrid`] packed at 2 bits per cell, the form in which locations keep their grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackedGrid {
    geometry: GridGeometry,
    bytes: Vec<u8>,
}

impl PackedGrid {
    /// Packs a grid.
    pub fn pack(grid: &LocalGrid) -> Self {
        let mut bytes = vec![0u8; grid.cells().len().div_ceil(CELLS_PER_BYTE)];
        for (index, cell) in grid.cells().iter().enumerate() {
            bytes[index / CELLS_PER_BYTE] |= (*cell as u8) << (2 * (index % CELLS_PER_BYTE));
        }
        Self {
            geometry: grid.geometry(),
            bytes,
        }
    }

    /// Unpacks into a full grid.
    pub fn unpack(&self) -> LocalGrid {
        let mut grid = LocalGrid::unknown(self.geometry);
        let size = self.geometry.size;
        for index in 0..size * size {
            let code =
                (self.bytes[index / CELLS_PER_BYTE] >> (2 * (index % CELLS_PER_BYTE))) & 0b11;
            grid.set(index / size, index % size, Cell::from_code(code));
        }
        grid
    }

    /// The geometry of the packed grid.
    pub fn geometry(&self) -> GridGeometry {
        self.geometry
    }

    /// True when the byte count fits the geometry (a check for grids read from files).
    pub fn is_consistent(&self) -> bool {
        self.geometry.size > 0
            && self.geometry.resolution.is_finite()
            && self.geometry.resolution > 0.0
            && self.bytes.len()
                == (self.geometry.size * self.geometry.size).div_ceil(CELLS_PER_BYTE)
    }

    /// Bytes used by the cells.
    pub fn byte_len(&self) -> usize {
        self.bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
