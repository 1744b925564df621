//! The workspace of a plan: the largest 4-connected region of non-wall cells that does not
//! touch the raster border (the space outside the outer wall is not free space).

/// Marks the cells of the largest enclosed non-wall region.
pub(super) fn largest_enclosed_region(width: usize, height: usize, walls: &[bool]) -> Vec<bool> {
    let mut label = vec![u32::MAX; width * height];
    let mut best: Option<(u32, usize)> = None;
    let mut next_label = 0u32;
    let mut stack = Vec::new();
    for start in 0..width * height {
        if walls[start] || label[start] != u32::MAX {
            continue;
        }
        let current = next_label;
        next_label += 1;
        let (mut size, mut touches_border) = (0usize, false);
        label[start] = current;
        stack.push(start);
        while let Some(index) = stack.pop() {
            size += 1;
            let (col, row) = (index % width, index / width);
            if col == 0 || row == 0 || col + 1 == width || row + 1 == height {
                touches_border = true;
            }
            let mut visit = |neighbour: usize| {
                if !walls[neighbour] && label[neighbour] == u32::MAX {
                    label[neighbour] = current;
                    stack.push(neighbour);
                }
            };
            if col > 0 {
                visit(index - 1);
            }
            if col + 1 < width {
                visit(index + 1);
            }
            if row > 0 {
                visit(index - width);
            }
            if row + 1 < height {
                visit(index + width);
            }
        }
        if !touches_border && best.is_none_or(|(_, best_size)| size > best_size) {
            best = Some((current, size));
        }
    }
    match best {
        Some((chosen, _)) => label.iter().map(|&l| l == chosen).collect(),
        None => vec![false; width * height],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_largest_enclosed_room_and_not_the_outside() {
        // 8×5: a 3×3 room and a 2×3 room inside walls, outside free space around.
        let text = [
            "........", //
            ".#######", ".#...#.#", ".#...#.#", ".#######",
        ];
        let walls: Vec<bool> = text
            .iter()
            .flat_map(|line| line.chars().map(|c| c == '#'))
            .collect();
        let region = largest_enclosed_region(8, 5, &walls);
        assert_eq!(region.iter().filter(|&&r| r).count(), 6);
        assert!(region[2 * 8 + 2] && !region[2 * 8 + 6] && !region[0]);
    }
}
