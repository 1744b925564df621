//! Where each location's free space lies in the true world: its grid's free cells placed by
//! the location's true pose, intersected with the true free space (Sec. III: coverage,
//! containment and edge consistency all use these regions).

use prism_sim::world::World;
use prism_topomap::graph::TopoMap;
use prism_topomap::{Cell, Pose2};

/// A set of world cells, as a bitset over the world raster.
#[derive(Clone, Debug)]
pub struct Region {
    bits: Vec<u64>,
}

impl Region {
    fn new(cells: usize) -> Self {
        Self {
            bits: vec![0; cells.div_ceil(64)],
        }
    }

    fn insert(&mut self, index: usize) {
        self.bits[index / 64] |= 1 << (index % 64);
    }

    /// Whether the world cell `index` is in the region.
    pub fn contains(&self, index: usize) -> bool {
        self.bits
            .get(index / 64)
            .is_some_and(|word| word & (1 << (index % 64)) != 0)
    }

    /// Whether two regions share a cell.
    pub fn overlaps(&self, other: &Region) -> bool {
        self.bits.iter().zip(&other.bits).any(|(a, b)| a & b != 0)
    }

    /// Adds every cell of `other`.
    pub fn union_with(&mut self, other: &Region) {
        for (a, b) in self.bits.iter_mut().zip(&other.bits) {
            *a |= b;
        }
    }

    /// The cells' indices, ascending.
    pub fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.bits.iter().enumerate().flat_map(|(w, &word)| {
            (0..64)
                .filter(move |b| word & (1 << b) != 0)
                .map(move |b| w * 64 + b)
        })
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether the region has no cell.
    pub fn is_empty(&self) -> bool {
        self.bits.iter().all(|&w| w == 0)
    }
}

/// The true free region of every location (`None` for a location without a true pose).
pub fn location_regions(map: &TopoMap, world: &World) -> Vec<Option<Region>> {
    map.locations()
        .iter()
        .map(|location| {
            let world_from_location = location.truth?;
            Some(region_of(
                &location.grid.unpack(),
                world,
                world_from_location,
            ))
        })
        .collect()
}

/// The world cells that are truly free and that `grid` (placed at `world_from_location`)
/// marks free, by inverse mapping from the world raster.
pub fn region_of(
    grid: &prism_topomap::LocalGrid,
    world: &World,
    world_from_location: Pose2,
) -> Region {
    let (width, height) = world.dimensions();
    let mut region = Region::new(width * height);
    let location_from_world = world_from_location.inverse();
    let reach = grid.geometry().radius();
    let resolution = world.resolution();
    let span = |centre: f64, limit: usize| {
        let first = ((centre - reach) / resolution).floor().max(0.0) as usize;
        let last = (((centre + reach) / resolution).ceil().max(0.0) as usize).min(limit);
        first..last
    };
    for row in span(world_from_location.y, height) {
        for col in span(world_from_location.x, width) {
            if !world.is_free(col, row) {
                continue;
            }
            let point = location_from_world.transform_point(world.centre_of(col, row));
            if grid.at_point(point) == Cell::Free {
                region.insert(world.index(col, row));
            }
        }
    }
    region
}
