//! When the mapper localizes, with which candidates, and how long a result stays usable.

use super::recent_scans::SeenLately;
use super::*;
use crate::matching::PoseRegion;
use crate::matching::features::Features;

/// A localization running in the worker thread.
pub(super) struct InFlight {
    result: std::sync::mpsc::Receiver<LocalizationOutcome>,
    requested: Instant,
}

/// The worker thread of the threaded localization: a pool of one thread of its own, apart
/// from rayon's global pool. Nothing inside the job is data-parallel (the ORB pipeline and
/// the blurs are the crate's own, serial code), so the pool is one long-lived thread that
/// runs one job at a time. A job that panics drops its result (the handler keeps the thread).
pub(super) fn localization_pool() -> Option<rayon::ThreadPool> {
    let built = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|_| "localization".into())
        .panic_handler(|_| {})
        .build();
    match built {
        Ok(pool) => Some(pool),
        Err(error) => {
            tracing::warn!("no localization thread ({error}); localization runs in the update");
            None
        }
    }
}

/// What collecting a localization from the worker took.
pub(super) struct Collected {
    /// Seconds the localization ran in the worker.
    pub seconds: f64,
    /// Seconds from its request to its result being applied.
    pub latency: f64,
    /// Seconds the update waited for it.
    pub waited: f64,
}

impl Mapper {
    /// What the robot saw over the last metres, placed at the tracked pose
    /// ([`SeenLately`]); `None` without a tracked pose or recent scans that can be placed. A
    /// localization job takes it before stage 1 corrects the pose, at the dead-reckoned pose
    /// that the nearby locations' predictions are made from too.
    pub(super) fn seen_lately(&self, snapshot: &Snapshot) -> Option<Arc<SeenLately>> {
        let tracking = self.tracking?;
        let scans = self.recent_scans.placed(
            &self.map,
            tracking.current,
            tracking.location_from_base,
            self.config.topomap.max_edge_length,
        );
        SeenLately::new(snapshot.grid.clone(), scans).map(Arc::new)
    }

    /// Localizes `snapshot` now, in this thread (placing a robot that is not tracked); the
    /// frame's report counts its time as localization time.
    pub(super) fn run_localization(&mut self, snapshot: &Snapshot) {
        let outcome = self.localization_job(snapshot).run();
        self.relocalized_here = Some(outcome.seconds);
        self.apply_localization(outcome);
    }

    /// Starts the localization of `snapshot`: in the worker thread when
    /// `topomap.localization_thread` is set, collected later in the same frame
    /// ([`Self::collect_localization`]); otherwise here. Returns the seconds it ran here.
    pub(super) fn start_localization(&mut self, snapshot: &Snapshot) -> Option<f64> {
        let job = self.localization_job(snapshot);
        if self.config.topomap.localization_thread && self.localization_pool.is_none() {
            self.localization_pool = localization_pool();
        }
        let pool = self
            .localization_pool
            .as_ref()
            .filter(|_| self.config.topomap.localization_thread);
        let Some(pool) = pool else {
            let outcome = job.run();
            let seconds = outcome.seconds;
            self.apply_localization(outcome);
            return Some(seconds);
        };
        let (sender, result) = std::sync::mpsc::channel();
        pool.spawn(move || {
            // The receiver is gone only if the mapper was dropped meanwhile.
            let _ = sender.send(job.run());
        });
        self.localization_in_flight = Some(InFlight {
            result,
            requested: Instant::now(),
        });
        None
    }

    /// Waits for the localization started at this frame, if one is running, and applies it;
    /// what that took is kept for the frame's report. The stages call it where they first
    /// read the localization (the stay test's relocalization, stage 3, the update's end
    /// otherwise): the job's inputs were taken when it started, so its result is the
    /// one the update would have computed there, and joining at a fixed point of the update,
    /// whatever the threads' timing, keeps the results a function of the input alone.
    pub(super) fn collect_localization(&mut self) {
        let Some(in_flight) = self.localization_in_flight.take() else {
            return;
        };
        let wait_started = Instant::now();
        let Ok(outcome) = in_flight.result.recv() else {
            tracing::error!("the localization thread panicked; its result is dropped");
            return;
        };
        self.collected = Some(Collected {
            seconds: outcome.seconds,
            latency: in_flight.requested.elapsed().as_secs_f64(),
            waited: wait_started.elapsed().as_secs_f64(),
        });
        self.apply_localization(outcome);
    }

    /// The localization of `snapshot` as a job that reads nothing of the mapper while it runs
    /// ([`LocalizationJob`]).
    pub(super) fn localization_job(&mut self, snapshot: &Snapshot) -> LocalizationJob {
        self.last_localization_stamp = Some(snapshot.stamp);
        // A loop closure is searched where odometry allows the robot to be; the locations of
        // a loaded map have another run's odometry, so they are searched everywhere.
        let (map, topomap, first_of_run) = (&self.map, &self.config.topomap, self.first_of_run);
        let region_of = |id: LocationId| {
            let location = map.location(id).filter(|_| id >= first_of_run)?;
            Some(gates::drift_region(
                location,
                snapshot.odom_from_base,
                snapshot.odometer,
                snapshot.stamp,
                topomap,
            ))
        };
        // A lost robot is most likely still near where it was last placed.
        let near_last_place: Vec<LocationId> = match (self.tracking, self.lost_at) {
            (None, Some(last)) => map
                .reachable(last.current, NEARBY_SEARCH_PATH)
                .into_iter()
                .take(topomap.nearby_candidates)
                .map(|r| r.location)
                .collect(),
            _ => Vec::new(),
        };
        let nearby = self.nearby_by_graph();
        let (voted, snapshot_features) = self.retrieved_by_votes(snapshot);
        let also: Vec<LocationId> = near_last_place.into_iter().chain(voted).collect();
        LocalizationJob::prepare(
            snapshot,
            &self.map,
            &self.index,
            (&self.global_matcher, &self.edge_matcher),
            &mut self.cache,
            self.config.place_recognition.top_k,
            &also,
            &region_of,
            &nearby,
        )
        .with_snapshot_features(snapshot_features)
        .with_seen_lately(self.seen_lately(snapshot))
        .with_nearby_seeds(self.config.topomap.nearby_consensus_seeds)
    }

    /// The `feature_votes` locations that the snapshot's ORB features vote for
    /// ([`crate::place::VoteIndex`]), and those features (the job's global matches reuse them).
    fn retrieved_by_votes(&self, snapshot: &Snapshot) -> (Vec<LocationId>, Option<Arc<Features>>) {
        let config = &self.config.place_recognition;
        if config.feature_votes == 0 || self.votes.is_empty() {
            return (Vec::new(), None);
        }
        let features = self.global_matcher.shared_features(&snapshot.grid);
        let voted = self
            .votes
            .vote(&features.descriptors, config.vote_distance, |_| true)
            .into_iter()
            .take(config.feature_votes)
            .map(|(location, _)| location as LocationId)
            .collect();
        (voted, Some(features))
    }

    /// Takes a finished localization as the latest one.
    pub(super) fn apply_localization(&mut self, outcome: LocalizationOutcome) {
        for (location, orb, features) in outcome.computed {
            self.cache.insert(location, orb, features);
        }
        let localization = outcome.localization;
        tracing::debug!(
            "frame {}: retrieved {:?}, matched {:?}",
            self.frame_index.saturating_sub(1),
            localization.retrieved,
            localization
                .matched
                .iter()
                .map(|c| c.location)
                .collect::<Vec<_>>()
        );
        self.stats.localizations += 1;
        if !localization.matched.is_empty() {
            self.stats.successful_localizations += 1;
        }
        self.last_localization = Some(localization);
        self.localization_arrived_at = Some(self.frame_index);
    }

    /// Locations that the graph's own estimate places near the robot but that are not the
    /// current location or its neighbours (stage 2 handles those): candidates that place
    /// recognition may miss, each with its predicted pose and the region that the path's
    /// error allows around it. The search radius grows with the path length, as path
    /// estimates accumulate edge errors.
    pub(super) fn nearby_by_graph(&self) -> Vec<(LocationId, PoseRegion)> {
        let topomap = &self.config.topomap;
        let Some(tracking) = self.tracking.filter(|_| topomap.nearby_candidates > 0) else {
            return Vec::new();
        };
        let neighbours = self.map.neighbours(tracking.current);
        let mut nearby: Vec<(f64, LocationId, PoseRegion)> = self
            .map
            .reachable(tracking.current, NEARBY_SEARCH_PATH)
            .into_iter()
            .filter(|r| {
                r.location != tracking.current && neighbours.iter().all(|(n, _)| *n != r.location)
            })
            .filter_map(|r| {
                let location_from_base =
                    r.start_from_location.inverse() * tracking.location_from_base;
                let distance = location_from_base.translation_norm();
                let radius = topomap.max_edge_length * 0.6
                    + topomap.path_agreement_per_metre * r.path_length;
                // The graph's path error, as the gates allow it.
                let region = PoseRegion {
                    center: location_from_base,
                    radius: gates::path_tolerance(topomap, r.path_length),
                };
                (distance <= radius).then_some((distance, r.location, region))
            })
            .collect();
        nearby.sort_by(|a, b| a.0.total_cmp(&b.0));
        nearby
            .into_iter()
            .take(topomap.nearby_candidates)
            .map(|(_, location, region)| (location, region))
            .collect()
    }

    pub(super) fn localization_due(&self, stamp: f64) -> bool {
        !self.map.is_empty()
            && self.tracking.is_some()
            && self
                .last_localization_stamp
                .is_none_or(|last| stamp - last >= self.config.topomap.localization_period)
    }

    /// The last localization if it is at most `localization_max_age` old. A localization
    /// taken before the current location changed is still usable: its poses are carried
    /// forward by odometry.
    pub(super) fn fresh_localization(&self, stamp: f64) -> Option<&Localization> {
        self.last_localization
            .as_ref()
            .filter(|l| stamp - l.stamp <= self.config.topomap.localization_max_age)
    }
}
