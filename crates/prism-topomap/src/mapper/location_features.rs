//! Per-location data derived from the packed grid and kept in memory to save work: ORB and
//! corner features (computed once per location, on first use), and unpacked grids of the few
//! locations in use (a small most-recently-used set; unpacking is cheap, keeping every grid
//! unpacked is not: 130 kB each).

use crate::graph::{LocationId, TopoMap};
use crate::grid::LocalGrid;
use crate::matching::ScanMatcher;
use crate::matching::features::Features;
use std::sync::Arc;

/// Unpacked grids kept at once.
const UNPACKED_GRIDS: usize = 8;

/// Features and unpacked grids of locations.
#[derive(Default)]
pub struct FeatureCache {
    orb: Vec<Option<Arc<Features>>>,
    corners: Vec<Option<Arc<Features>>>,
    unpacked: Vec<(LocationId, Arc<LocalGrid>)>,
}

impl FeatureCache {
    /// The unpacked grid of a location.
    pub fn grid(&mut self, map: &TopoMap, location: LocationId) -> Option<Arc<LocalGrid>> {
        if let Some(position) = self.unpacked.iter().position(|(id, _)| *id == location) {
            let entry = self.unpacked.remove(position);
            let grid = entry.1.clone();
            self.unpacked.push(entry);
            return Some(grid);
        }
        let grid = Arc::new(map.location(location)?.grid.unpack());
        if self.unpacked.len() >= UNPACKED_GRIDS {
            self.unpacked.remove(0);
        }
        self.unpacked.push((location, grid.clone()));
        Some(grid)
    }

    /// ORB features of a location's grid.
    pub fn orb(
        &mut self,
        map: &TopoMap,
        location: LocationId,
        matcher: &ScanMatcher,
    ) -> Arc<Features> {
        self.features(map, location, matcher, true)
    }

    /// Corner features of a location's grid.
    pub fn corners(
        &mut self,
        map: &TopoMap,
        location: LocationId,
        matcher: &ScanMatcher,
    ) -> Arc<Features> {
        self.features(map, location, matcher, false)
    }

    fn features(
        &mut self,
        map: &TopoMap,
        location: LocationId,
        matcher: &ScanMatcher,
        orb: bool,
    ) -> Arc<Features> {
        let cached = if orb { &self.orb } else { &self.corners };
        if let Some(Some(features)) = cached.get(location) {
            return features.clone();
        }
        let features = match self.grid(map, location) {
            Some(grid) => Arc::new(matcher.features(&grid)),
            None => Arc::new(Features::default()),
        };
        self.insert(location, orb, features.clone());
        features
    }

    /// The cached ORB (`orb`) or corner features of a location, without computing them.
    pub fn cached(&self, location: LocationId, orb: bool) -> Option<Arc<Features>> {
        let cached = if orb { &self.orb } else { &self.corners };
        cached.get(location).cloned().flatten()
    }

    /// Keeps features computed elsewhere (a localization job); those already cached stay.
    pub fn insert(&mut self, location: LocationId, orb: bool, features: Arc<Features>) {
        let slot = if orb {
            &mut self.orb
        } else {
            &mut self.corners
        };
        if slot.len() <= location {
            slot.resize(location + 1, None);
        }
        slot[location].get_or_insert(features);
    }

    /// Bytes held by cached features (for memory reports).
    pub fn feature_bytes(&self) -> usize {
        let per_feature = std::mem::size_of::<[f64; 2]>() + 32;
        self.orb
            .iter()
            .chain(&self.corners)
            .flatten()
            .map(|f| f.len() * per_feature)
            .sum()
    }
}
