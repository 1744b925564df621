//! Binary masks of a grid window as rows of 64-bit words, for the fitness's counts: a square
//! dilation is a few shifts and ORs per word, and a count of cells where several masks agree
//! is a popcount of their AND, 64 cells at a time.

use crate::grid::{Cell, LocalGrid, Window};

/// A `width × height` binary mask, row-major, each row `words` 64-bit words; the bits past
/// `width` in a row's last word are always 0.
#[derive(Clone, Debug, PartialEq)]
pub struct BitRows {
    width: usize,
    height: usize,
    words: usize,
    bits: Vec<u64>,
}

impl BitRows {
    /// The cells of a row-major `width`-wide window that satisfy `keep`.
    pub fn of(cells: &[Cell], width: usize, keep: impl Fn(Cell) -> bool) -> Self {
        let height = cells.len().checked_div(width).unwrap_or(0);
        let words = width.div_ceil(64);
        let mut bits = vec![0u64; words * height];
        for (row, line) in cells.chunks_exact(width.max(1)).take(height).enumerate() {
            for (col, cell) in line.iter().enumerate() {
                if keep(*cell) {
                    bits[row * words + col / 64] |= 1 << (col % 64);
                }
            }
        }
        Self {
            width,
            height,
            words,
            bits,
        }
    }

    /// An empty `width × height` mask.
    pub fn zeros(width: usize, height: usize) -> Self {
        let words = width.div_ceil(64);
        Self {
            width,
            height,
            words,
            bits: vec![0u64; words * height],
        }
    }

    /// Every row's words, row after row, to set bits in (bits past the width must stay 0).
    pub fn words_mut(&mut self) -> &mut [u64] {
        &mut self.bits
    }

    /// The words of row `row`.
    pub fn row(&self, row: usize) -> &[u64] {
        &self.bits[row * self.words..(row + 1) * self.words]
    }

    /// Every row's words, row after row.
    pub fn words(&self) -> &[u64] {
        &self.bits
    }

    /// Words in a row.
    pub fn words_per_row(&self) -> usize {
        self.words
    }

    /// The binary dilation by a `(2·radius + 1)²` square (cells outside the mask count as
    /// unset): each row ORed with itself shifted by up to `radius` columns either way, then
    /// each row the OR of the rows within `radius`.
    pub fn dilated(&self, radius: usize) -> Self {
        let words = self.words;
        let mut across = vec![0u64; self.bits.len()];
        for row in 0..self.height {
            let out = &mut across[row * words..(row + 1) * words];
            let line = self.row(row);
            out.copy_from_slice(line);
            for shift in 1..=radius {
                or_shifted_up(out, line, shift);
                or_shifted_down(out, line, shift);
            }
        }
        self.clear_past_width(&mut across);
        let mut bits = vec![0u64; self.bits.len()];
        for row in 0..self.height {
            let from = row.saturating_sub(radius);
            let to = (row + radius + 1).min(self.height);
            let out = &mut bits[row * words..(row + 1) * words];
            for other in from..to {
                for (o, w) in out
                    .iter_mut()
                    .zip(&across[other * words..(other + 1) * words])
                {
                    *o |= w;
                }
            }
        }
        Self { bits, ..*self }
    }

    fn clear_past_width(&self, bits: &mut [u64]) {
        let used = self.width % 64;
        if used == 0 || self.words == 0 {
            return;
        }
        let mask = (1u64 << used) - 1;
        for line in bits.chunks_exact_mut(self.words) {
            if let Some(last) = line.last_mut() {
                *last &= mask;
            }
        }
    }

    /// Cells set in every mask of `all` and unset in every mask of `none` (all of one size).
    pub fn count(all: &[&BitRows], none: &[&BitRows]) -> usize {
        let Some(first) = all.first() else {
            return 0;
        };
        (0..first.bits.len())
            .map(|k| {
                let set = all.iter().fold(u64::MAX, |acc, m| acc & m.bits[k]);
                let unset = none.iter().fold(0, |acc, m| acc | m.bits[k]);
                (set & !unset).count_ones() as usize
            })
            .sum()
    }

    /// Cells set in either mask.
    pub fn count_either(a: &BitRows, b: &BitRows) -> usize {
        a.bits
            .iter()
            .zip(&b.bits)
            .map(|(x, y)| (x | y).count_ones() as usize)
            .sum()
    }
}

/// The wall, free and known masks of a window of a grid.
pub struct LabelMasks {
    /// Occupied cells.
    pub walls: BitRows,
    /// Free cells.
    pub free: BitRows,
    /// Free or occupied cells.
    pub known: BitRows,
}

impl LabelMasks {
    /// The masks of `window` (within the grid), in one pass over its cells without a branch:
    /// a label's code has bit 0 for free and bit 1 for occupied.
    pub fn of(grid: &LocalGrid, window: &Window) -> Self {
        let (width, height) = (window.cols.len(), window.rows.len());
        let words = width.div_ceil(64);
        let (mut walls, mut free) = (BitRows::zeros(width, height), BitRows::zeros(width, height));
        let size = grid.size();
        for (k, row) in window.rows.clone().enumerate() {
            let line = &grid.cells()[row * size..][window.cols.clone()];
            for (word, chunk) in line.chunks(64).enumerate() {
                let (mut wall_bits, mut free_bits) = (0u64, 0u64);
                for (bit, cell) in chunk.iter().enumerate() {
                    let code = *cell as u64;
                    free_bits |= (code & 1) << bit;
                    wall_bits |= (code >> 1) << bit;
                }
                walls.bits[k * words + word] = wall_bits;
                free.bits[k * words + word] = free_bits;
            }
        }
        Self::of_walls_and_free(walls, free)
    }

    /// The masks with these walls and free cells (of one size); known is either.
    pub fn of_walls_and_free(walls: BitRows, free: BitRows) -> Self {
        let known = BitRows {
            bits: walls
                .bits
                .iter()
                .zip(&free.bits)
                .map(|(w, f)| w | f)
                .collect(),
            ..walls
        };
        Self { walls, free, known }
    }
}

/// `out |= line` moved `shift` columns towards higher columns (bit `c` to `c + shift`).
fn or_shifted_up(out: &mut [u64], line: &[u64], shift: usize) {
    let (word_shift, bit_shift) = (shift / 64, shift % 64);
    for k in (word_shift..out.len()).rev() {
        let source = k - word_shift;
        let mut value = line[source] << bit_shift;
        if bit_shift > 0 && source > 0 {
            value |= line[source - 1] >> (64 - bit_shift);
        }
        out[k] |= value;
    }
}

/// `out |= line` moved `shift` columns towards lower columns (bit `c` to `c − shift`).
fn or_shifted_down(out: &mut [u64], line: &[u64], shift: usize) {
    let (word_shift, bit_shift) = (shift / 64, shift % 64);
    for k in 0..out.len().saturating_sub(word_shift) {
        let source = k + word_shift;
        let mut value = line[source] >> bit_shift;
        if bit_shift > 0 && source + 1 < line.len() {
            value |= line[source + 1] << (64 - bit_shift);
        }
        out[k] |= value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cells(mask: &[bool]) -> Vec<Cell> {
        mask.iter()
            .map(|set| if *set { Cell::Occupied } else { Cell::Free })
            .collect()
    }

    proptest! {
        /// Widths across word boundaries: the dilation sets exactly the cells with a set
        /// cell in their window.
        #[test]
        fn dilation_sets_the_cells_with_a_set_cell_in_their_window(
            width in 1usize..140,
            height in 1usize..8,
            radius in 0usize..5,
            set in proptest::collection::vec((0usize..140, 0usize..8), 0..12),
        ) {
            let mut mask = vec![false; width * height];
            for (col, row) in set {
                if col < width && row < height {
                    mask[row * width + col] = true;
                }
            }
            let dilated = BitRows::of(&cells(&mask), width, |c| c == Cell::Occupied).dilated(radius);
            let expected: Vec<bool> = (0..width * height)
                .map(|k| {
                    let (row, col) = (k / width, k % width);
                    (row.saturating_sub(radius)..=(row + radius).min(height - 1)).any(|r| {
                        (col.saturating_sub(radius)..=(col + radius).min(width - 1))
                            .any(|c| mask[r * width + c])
                    })
                })
                .collect();
            let expected = BitRows::of(&cells(&expected), width, |c| c == Cell::Occupied);
            prop_assert_eq!(dilated, expected);
        }
    }

    proptest! {
        /// The one-pass masks are the masks of the cut window, label by label.
        #[test]
        fn label_masks_are_the_masks_of_the_cut_window(
            cells in proptest::collection::vec((0usize..150, 0usize..150, 0u8..3), 0..40),
            rows in (0usize..150, 0usize..150),
            cols in (0usize..150, 0usize..150),
        ) {
            let mut grid = LocalGrid::unknown(crate::grid::GridGeometry::new(0.1, 7.5));
            for (row, col, code) in cells {
                grid.set(row, col, Cell::from_code(code));
            }
            let window = Window {
                rows: rows.0.min(rows.1)..rows.0.max(rows.1),
                cols: cols.0.min(cols.1)..cols.0.max(cols.1),
            };
            let cut: Vec<Cell> = window
                .rows
                .clone()
                .flat_map(|row| window.cols.clone().map(move |col| (row, col)))
                .map(|(row, col)| grid.get(row, col))
                .collect();
            let width = window.cols.len();
            let masks = LabelMasks::of(&grid, &window);
            if width > 0 {
                prop_assert_eq!(masks.walls, BitRows::of(&cut, width, |c| c == Cell::Occupied));
                prop_assert_eq!(masks.free, BitRows::of(&cut, width, |c| c == Cell::Free));
                prop_assert_eq!(masks.known, BitRows::of(&cut, width, Cell::is_known));
            }
        }
    }

    #[test]
    fn counts_cells_where_the_masks_agree() {
        let a = BitRows::of(&cells(&[true, true, false, true]), 2, |c| {
            c == Cell::Occupied
        });
        let b = BitRows::of(&cells(&[true, false, false, true]), 2, |c| {
            c == Cell::Occupied
        });
        assert_eq!(BitRows::count(&[&a, &b], &[]), 2);
        assert_eq!(BitRows::count(&[&a], &[&b]), 1);
        assert_eq!(BitRows::count_either(&a, &b), 3);
    }
}
