//! Per-location data derived from the packed grid and kept in memory to save work: ORB and
//! corner features (computed on first use, kept for the most recently used locations, so
//! that memory does not grow with the map: ORB features take about 28 kB a location), and
//! unpacked grids of the few locations in use (a small most-recently-used set; unpacking is
//! cheap, keeping every grid unpacked is not: 130 kB each). Features are a function of the
//! grid alone, so one recomputed after its eviction is the one that was evicted, and one
//! computed in another thread is the one this thread would compute: a new location's corner
//! and ORB features are computed beside the update, in the localization's worker thread while
//! it waits for the next frame ([`FeatureCache::compute_beside`]), for the next frames' stay
//! tests, which match against the new location first (by corners, and by ORB where that
//! fails), and for the localizations that retrieve it.

use crate::graph::{LocationId, TopoMap};
use crate::grid::{LocalGrid, PackedGrid};
use crate::matching::ScanMatcher;
use crate::matching::features::Features;
use std::sync::{Arc, OnceLock};

/// Unpacked grids kept at once.
const UNPACKED_GRIDS: usize = 8;
/// Features computed beside the update that are kept until asked for, per kind: those of the
/// newest locations (the robot matches against a new location at the next frame, or has left
/// it).
const COMPUTED_BESIDE: usize = 4;
/// Locations whose features of one kind are kept at once: the current location's
/// neighbourhood and every candidate of many localizations.
const CACHED_FEATURES: usize = 256;

/// Features computed by whichever thread asks for them first.
type FeatureSlot = Arc<OnceLock<Arc<Features>>>;

/// Features and unpacked grids of locations.
#[derive(Default)]
pub struct FeatureCache {
    orb: RecentFeatures,
    corners: RecentFeatures,
    unpacked: Vec<(LocationId, Arc<LocalGrid>)>,
    /// Features being computed in another thread, by location and kind (ORB or not):
    /// whichever thread asks first computes them, the other waits for that result.
    beside: Vec<(LocationId, bool, FeatureSlot)>,
}

/// One kind of features of the [`CACHED_FEATURES`] most recently used locations.
#[derive(Default)]
struct RecentFeatures {
    by_location: Vec<Option<Arc<Features>>>,
    /// The cached locations, least recently used first.
    order: std::collections::VecDeque<LocationId>,
}

impl RecentFeatures {
    fn get(&mut self, location: LocationId) -> Option<Arc<Features>> {
        let features = self.by_location.get(location)?.clone()?;
        if let Some(position) = self.order.iter().position(|id| *id == location) {
            self.order.remove(position);
        }
        self.order.push_back(location);
        Some(features)
    }

    /// Keeps `features` unless the location has some already; evicts the least recently
    /// used location beyond [`CACHED_FEATURES`].
    fn insert(&mut self, location: LocationId, features: Arc<Features>) {
        if self.get(location).is_some() {
            return;
        }
        if self.by_location.len() <= location {
            self.by_location.resize(location + 1, None);
        }
        self.by_location[location] = Some(features);
        self.order.push_back(location);
        if self.order.len() > CACHED_FEATURES
            && let Some(evicted) = self.order.pop_front()
        {
            self.by_location[evicted] = None;
        }
    }

    fn bytes(&self) -> usize {
        let per_feature = std::mem::size_of::<[f64; 2]>() + 32;
        self.by_location
            .iter()
            .flatten()
            .map(|f| f.len() * per_feature)
            .sum()
    }
}

impl FeatureCache {
    /// The unpacked grid of a location.
    pub fn grid(&mut self, map: &TopoMap, location: LocationId) -> Option<Arc<LocalGrid>> {
        if let Some(grid) = self.unpacked(location) {
            return Some(grid);
        }
        let grid = Arc::new(map.location(location)?.grid.unpack());
        if self.unpacked.len() >= UNPACKED_GRIDS {
            self.unpacked.remove(0);
        }
        self.unpacked.push((location, grid.clone()));
        Some(grid)
    }

    /// The unpacked grid of a location when it is kept unpacked (without unpacking it).
    pub fn unpacked(&mut self, location: LocationId) -> Option<Arc<LocalGrid>> {
        let position = self.unpacked.iter().position(|(id, _)| *id == location)?;
        let entry = self.unpacked.remove(position);
        let grid = entry.1.clone();
        self.unpacked.push(entry);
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
        if let Some(features) = self.cached(location, orb) {
            return features;
        }
        let beside = self.take_beside(location, orb);
        let mut compute = || match self.grid(map, location) {
            Some(grid) => Arc::new(matcher.features(&grid)),
            None => Arc::new(Features::default()),
        };
        let features = match beside {
            Some(slot) => slot.get_or_init(compute).clone(),
            None => compute(),
        };
        self.insert(location, orb, features.clone());
        features
    }

    /// Starts computing the features of `location`'s grid (`grid`, its packed grid as the
    /// map holds it) with `pool`'s thread, by each of `matchers` (ORB when `true`), in turn;
    /// [`Self::orb`], [`Self::corners`] and [`Self::available`] take them from there.
    pub fn compute_beside(
        &mut self,
        location: LocationId,
        grid: PackedGrid,
        matchers: &[(&ScanMatcher, bool)],
        pool: &rayon::ThreadPool,
    ) {
        let mut jobs = Vec::new();
        for (matcher, orb) in matchers {
            let waiting = self
                .beside
                .iter()
                .filter(|(_, kind, _)| kind == orb)
                .count();
            if waiting >= COMPUTED_BESIDE
                && let Some(oldest) = self.beside.iter().position(|(_, kind, _)| kind == orb)
            {
                self.beside.remove(oldest);
            }
            let slot = Arc::new(OnceLock::new());
            self.beside.push((location, *orb, slot.clone()));
            jobs.push(((*matcher).clone(), slot));
        }
        pool.spawn(move || {
            // The update may have needed them before this thread was free.
            if jobs.iter().all(|(_, slot)| slot.get().is_some()) {
                return;
            }
            let grid = grid.unpack();
            for (matcher, slot) in jobs {
                slot.get_or_init(|| Arc::new(matcher.features(&grid)));
            }
        });
    }

    /// The slot of `location`'s features of a kind computed beside the update, if any.
    fn take_beside(&mut self, location: LocationId, orb: bool) -> Option<FeatureSlot> {
        let position = self
            .beside
            .iter()
            .position(|(id, kind, _)| *id == location && *kind == orb)?;
        Some(self.beside.remove(position).2)
    }

    /// The features of a kind of a location when they are at hand, cached or computed
    /// beside the update already (without computing them).
    pub fn available(&mut self, location: LocationId, orb: bool) -> Option<Arc<Features>> {
        if let Some(features) = self.cached(location, orb) {
            return Some(features);
        }
        let position = self
            .beside
            .iter()
            .position(|(id, kind, slot)| *id == location && *kind == orb && slot.get().is_some())?;
        let (_, _, slot) = self.beside.remove(position);
        let features = slot.get()?.clone();
        self.insert(location, orb, features.clone());
        Some(features)
    }

    fn kind(&mut self, orb: bool) -> &mut RecentFeatures {
        if orb {
            &mut self.orb
        } else {
            &mut self.corners
        }
    }

    /// The cached ORB (`orb`) or corner features of a location, without computing them.
    pub fn cached(&mut self, location: LocationId, orb: bool) -> Option<Arc<Features>> {
        self.kind(orb).get(location)
    }

    /// Keeps features computed elsewhere (a localization job); those already cached stay.
    pub fn insert(&mut self, location: LocationId, orb: bool, features: Arc<Features>) {
        self.kind(orb).insert(location, features);
    }

    /// Bytes held by cached features (for memory reports).
    pub fn feature_bytes(&self) -> usize {
        self.orb.bytes() + self.corners.bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, GridConfig};
    use crate::frame::{LaserScan, RangeData};
    use crate::graph::Location;
    use crate::pose::Pose2;

    /// A map of one location: a 180° scan of a room 8 m × 6 m with a pillar.
    fn one_room() -> TopoMap {
        let ranges = (0..181i32)
            .map(|k| {
                let (s, c) = (k as f64 - 90.0).to_radians().sin_cos();
                let wall = (6.0 / c.abs().max(1e-9)).min(3.0 / s.abs().max(1e-9));
                let pillar = if (k - 60).abs() < 4 {
                    2.5
                } else {
                    f64::INFINITY
                };
                wall.min(pillar) as f32
            })
            .collect();
        let scan = RangeData::Scan(LaserScan {
            angle_min: -std::f64::consts::FRAC_PI_2,
            angle_increment: std::f64::consts::PI / 180.0,
            ranges,
            range_max: 30.0,
            base_from_laser: Pose2::IDENTITY,
        });
        let mut map = TopoMap::new();
        map.add_location(Location {
            grid: PackedGrid::pack(&LocalGrid::from_range(&scan, &GridConfig::default())),
            descriptor: Vec::new(),
            odom_from_location: Pose2::IDENTITY,
            odometer_at_creation: 0.0,
            created_at_frame: 0,
            created_at_stamp: 0.0,
            truth: None,
        });
        map
    }

    fn same(a: &Features, b: &Features) -> bool {
        a.points == b.points
            && a.descriptors == b.descriptors
            && a.angles == b.angles
            && a.octaves == b.octaves
    }

    #[test]
    fn features_computed_beside_the_update_are_those_computed_in_it() {
        let map = one_room();
        let config = Config::default();
        let corners = ScanMatcher::new(config.scan_matching_along_edge.clone());
        let orb = ScanMatcher::new(config.scan_matching.clone());
        let grid = map.location(0).unwrap().grid.unpack();
        let (corners_here, orb_here) = (corners.features(&grid), orb.features(&grid));
        assert!(!corners_here.is_empty() && !orb_here.is_empty());
        let pool = super::super::localizing::localization_pool().unwrap();
        let mut cache = FeatureCache::default();
        let packed = map.location(0).unwrap().grid.clone();
        cache.compute_beside(0, packed, &[(&corners, false), (&orb, true)], &pool);
        assert!(same(&cache.corners(&map, 0, &corners), &corners_here));
        let orb_beside = loop {
            match cache.available(0, true) {
                Some(features) => break features,
                None => std::thread::yield_now(),
            }
        };
        assert!(same(&orb_beside, &orb_here));
        assert!(cache.beside.is_empty());
        assert!(cache.cached(0, true).is_some() && cache.cached(0, false).is_some());
    }

    #[test]
    fn only_the_newest_locations_features_wait_beside() {
        let map = one_room();
        let corners = ScanMatcher::new(Config::default().scan_matching_along_edge);
        let pool = super::super::localizing::localization_pool().unwrap();
        let mut cache = FeatureCache::default();
        let packed = map.location(0).unwrap().grid.clone();
        for location in 0..COMPUTED_BESIDE + 3 {
            cache.compute_beside(location, packed.clone(), &[(&corners, false)], &pool);
        }
        let waiting: Vec<LocationId> = cache.beside.iter().map(|(id, _, _)| *id).collect();
        assert_eq!(waiting, (3..COMPUTED_BESIDE + 3).collect::<Vec<_>>());
    }

    #[test]
    fn the_least_recently_used_features_are_evicted() {
        let mut cache = RecentFeatures::default();
        let features = Arc::new(Features::default());
        for location in 0..CACHED_FEATURES {
            cache.insert(location, features.clone());
        }
        // Location 0 is used again, so 1 is now the least recently used.
        assert!(cache.get(0).is_some());
        cache.insert(CACHED_FEATURES, features.clone());
        assert!(cache.get(1).is_none());
        assert!(cache.get(0).is_some());
        assert!(cache.get(CACHED_FEATURES).is_some());
        assert_eq!(cache.order.len(), CACHED_FEATURES);
    }
}
