//! Stage 3 of Sec. IV-A: switch to a localized location; loop closure with its confirmation,
//! and the second opinion that every localized edge needs.

use super::*;

/// The widest heading error a sweep of the tracked pose's heading searches, radians
/// ([`Mapper::searched_over_heading`]).
const MAX_HEADING_SWEEP: f64 = std::f64::consts::FRAC_PI_4;

impl Mapper {
    /// Stage 3: switches to a localized location that passes the gates. A consistent one (close
    /// along the graph) is taken when the current location was left or the robot is nearer to
    /// its origin; a loop candidate is taken once a second localization confirms it, and the
    /// switch adds the closing edge.
    pub(super) fn switch_to_localized(
        &mut self,
        snapshot: &Snapshot,
        need_change: bool,
        events: &mut Vec<Event>,
    ) -> bool {
        let Some(tracking) = self.tracking else {
            return false;
        };
        if let Some((location, location_from_base)) = self.confirm_pending_loop(snapshot) {
            self.close_loop(tracking, location, location_from_base, events);
            return true;
        }
        let Some(localization) = self.fresh_localization(snapshot.stamp) else {
            return false;
        };
        let localization_stamp = localization.stamp;
        let candidates: Vec<_> = localization
            .matched
            .iter()
            .map(|c| (*c, self.carried_forward(localization, c, snapshot)))
            .collect();
        let robot = self.robot_state(snapshot, tracking);
        for (candidate, candidate_from_base) in candidates {
            if candidate.location == tracking.current {
                continue;
            }
            let take = self.stage_three_gates(
                snapshot,
                &robot,
                &candidate,
                candidate_from_base,
                need_change,
                localization_stamp,
            );
            let outcome = match take {
                Err(refused) => refused,
                Ok(Verdict::Loop) => {
                    self.record(&candidate, candidate_from_base.pose, Outcome::Taken);
                    self.close_loop(tracking, candidate.location, candidate_from_base, events);
                    return true;
                }
                Ok(_) => {
                    if self.switch_to_consistent(
                        snapshot,
                        &robot,
                        &candidate,
                        candidate_from_base,
                        events,
                    ) {
                        return true;
                    }
                    continue;
                }
            };
            self.record(&candidate, candidate_from_base.pose, outcome);
        }
        false
    }

    /// Switches to a consistent candidate that passed the gates, at the pose of its second
    /// opinion ([`Self::consistent_switch`]); false, and the candidate recorded as without
    /// one, when there is none.
    fn switch_to_consistent(
        &mut self,
        snapshot: &Snapshot,
        robot: &RobotState,
        candidate: &LocalizedCandidate,
        candidate_from_base: UncertainPose,
        events: &mut Vec<Event>,
    ) -> bool {
        let switch = self.consistent_switch(snapshot, robot, candidate, candidate_from_base);
        let Some(location_from_base) = switch else {
            self.record(
                candidate,
                candidate_from_base.pose,
                Outcome::NoSecondOpinion,
            );
            return false;
        };
        self.record(candidate, location_from_base.pose, Outcome::Taken);
        events.push(Event::Relocalized {
            from: robot.current,
            to: candidate.location,
        });
        let by_features = candidate.inliers > 0;
        self.switch_to(candidate.location, location_from_base, by_features);
        true
    }

    /// The gates of stage 3 for one localized candidate, in the order they apply: the graph
    /// and drift gates ([`gates::judge`]), the overlap needed to enter the location, then for
    /// a consistent candidate that the current location was left or is farther, and for a
    /// loop candidate the loop-closure acceptance and an independent confirmation.
    fn stage_three_gates(
        &mut self,
        snapshot: &Snapshot,
        robot: &RobotState,
        candidate: &LocalizedCandidate,
        candidate_from_base: UncertainPose,
        need_change: bool,
        localization_stamp: f64,
    ) -> Result<Verdict, Outcome> {
        let topomap = &self.config.topomap;
        let verdict = gates::judge(
            &self.map,
            robot,
            candidate.location,
            candidate_from_base,
            topomap,
        );
        let candidate_from_base = candidate_from_base.pose;
        self.log_candidate(robot, candidate, candidate_from_base, verdict);
        if let Verdict::Rejected(rejection) = verdict {
            return Err(Outcome::Rejected(rejection));
        }
        let fits = self
            .cache
            .grid(&self.map, candidate.location)
            .is_some_and(|grid| self.can_enter(&grid, &snapshot.grid, candidate_from_base));
        if !fits {
            return Err(Outcome::DoesNotFit);
        }
        if verdict == Verdict::Consistent {
            return if need_change || prefers_candidate(robot, candidate, candidate_from_base) {
                Ok(verdict)
            } else {
                Err(Outcome::CurrentKept)
            };
        }
        // A loop closure is verified by feature-based matching (Sec. IV-B): a pose from dense
        // refinement alone (no inliers) of a graph prediction stays wherever the drifted
        // prediction put it along a corridor.
        let evidence = self.loop_evidence(candidate);
        if evidence == LoopEvidence::None {
            return Err(Outcome::BelowLoopThresholds);
        }
        let found = LoopMatch {
            location: candidate.location,
            location_from_base: candidate_from_base,
            stamp: localization_stamp,
            evidence,
            along_prediction: candidate.along_prediction,
        };
        if !self.loop_confirmed(found, snapshot) {
            return Err(Outcome::AwaitingConfirmation);
        }
        Ok(verdict)
    }

    fn log_candidate(
        &self,
        robot: &RobotState,
        candidate: &LocalizedCandidate,
        candidate_from_base: Pose2,
        verdict: Verdict,
    ) {
        tracing::debug!(
            "frame {}: candidate {} at {candidate_from_base:?} (score {:.2}, strict {:.2}, {} inliers, ambiguity {:.2}, constraint {:.3}) from {}: {verdict:?}",
            self.frame_index - 1,
            candidate.location,
            candidate.score,
            candidate.strict_agreement,
            candidate.inliers,
            candidate.ambiguity,
            candidate.constraint,
            robot.current
        );
    }

    /// A switch to a consistent candidate: its pose from a second opinion, or its own when the
    /// other matcher fails but the match has strict wall agreement (the other matcher often
    /// fails on the little overlap of an opposite-direction revisit), fused with the short
    /// path's prediction that it agreed with ([`gates::fused_with_short_path`]). Only a
    /// second opinion, with a settled tracked pose, adds a shortcut edge. `None`: no switch.
    fn consistent_switch(
        &mut self,
        snapshot: &Snapshot,
        robot: &RobotState,
        candidate: &LocalizedCandidate,
        candidate_from_base: UncertainPose,
    ) -> Option<UncertainPose> {
        let second = self.second_opinion(
            snapshot,
            candidate.location,
            candidate_from_base.pose,
            candidate.along_prediction,
        );
        let strict = candidate.strict_agreement >= self.config.topomap.loop_strict_agreement;
        let (candidate_from_base, verified) = match second {
            Some(pose) => (
                UncertainPose {
                    pose,
                    ..candidate_from_base
                },
                true,
            ),
            None if strict => (candidate_from_base, false),
            None => return None,
        };
        let candidate_from_base = gates::fused_with_short_path(
            &self.map,
            robot,
            candidate.location,
            candidate_from_base,
            &self.config.topomap,
        );
        let tracked = self.tracked_pose()?;
        let current_from_candidate = tracked.compose(&candidate_from_base.inverse());
        // The edge holds the tracked pose too: one that the last match just turned by more
        // than the second opinion's tolerance, or whose heading is known less well than that
        // tolerance (seconds of dead reckoning), or that dense refinement alone fixed, is not
        // known well enough.
        let settled = self.last_correction_turn <= SECOND_OPINION_ANGLE
            && tracked.covariance.heading_std() <= SECOND_OPINION_ANGLE
            && self.last_match.by_features;
        let linked = verified
            && settled
            && self.mode == Mode::Mapping
            && self.link(
                robot.current,
                candidate.location,
                current_from_candidate,
                EdgeKind::Shortcut,
            );
        tracing::debug!(
            "switched {} → {} by localization (edge added: {linked})",
            robot.current,
            candidate.location
        );
        Some(candidate_from_base)
    }

    /// Keeps what stage 3 made of a candidate at this frame ([`Mapper::decisions`]).
    fn record(
        &mut self,
        candidate: &LocalizedCandidate,
        location_from_base: Pose2,
        outcome: Outcome,
    ) {
        tracing::trace!(
            "frame {}: candidate {}: {outcome:?}",
            self.frame_index - 1,
            candidate.location
        );
        self.decisions.push(CandidateDecision {
            candidate: *candidate,
            location_from_base,
            outcome,
        });
    }

    /// Matches a grid against a location starting from a predicted pose, with the along-edge
    /// matcher (corner features, spatial gating, jump thresholds).
    pub(super) fn match_along(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        guess: Pose2,
    ) -> Option<Alignment> {
        let jump = Jump::of(self.edge_matcher.config());
        self.match_within(grid, &Prealigned::new(grid, guess), location, jump)
    }

    /// [`Self::match_along`] for a guess from the tracked pose, which may be corrected as far
    /// as the dead reckoning since the last match can have drifted
    /// ([`Self::tracking_jump`]). A correction must fit better than the guess itself, by
    /// the fitness and without losing strict (one-cell) wall agreement: otherwise the guess is
    /// kept (with its own fitness), so that weak matches do not walk the pose away step by
    /// step; a kept guess that scores below `score_threshold` is no match. On real corridors
    /// neither measure alone resolves a couple of degrees of heading reliably: for scans a
    /// metre or two apart, each often fails to prefer the true heading over one turned by a
    /// couple of degrees. Asking both to improve keeps the corrections on which they agree.
    /// A dense-only fit is swept over the heading when the dead reckoning may have turned the
    /// pose beyond the corner gate ([`Self::searched_over_heading`]) and must be predicted by
    /// the tracked pose ([`Self::tracking_predicts`]).
    pub(super) fn match_tracked(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        guess: Pose2,
    ) -> Option<Alignment> {
        let jump = self.tracking_jump();
        let prealigned = Prealigned::new(grid, guess);
        let alignment = match self.match_within(grid, &prealigned, location, jump) {
            Some(alignment) => alignment,
            None => self.global_match_within(grid, location, guess, jump)?,
        };
        let alignment = self.searched_over_heading(grid, location, guess, jump, alignment);
        self.trace_basin(grid, location, &alignment);
        if !self.tracking_predicts(location, &alignment) {
            tracing::debug!(
                "frame {}: correction in {location} by {:?} refused: the tracked pose does not predict it",
                self.frame_index - 1,
                guess.between(&alignment.candidate_from_reference)
            );
            return None;
        }
        let location_grid = self.cache.grid(&self.map, location)?;
        let at_guess = prealigned.fitness(&location_grid);
        if at_guess.score < alignment.score
            && at_guess.strict_agreement <= alignment.strict_agreement
        {
            return Some(alignment);
        }
        // A kept guess is a match only if it fits well enough to be accepted itself.
        if at_guess.score < self.edge_matcher.config().score_threshold {
            return None;
        }
        Some(Alignment {
            candidate_from_reference: guess,
            score: at_guess.score,
            iou: at_guess.iou,
            strict_agreement: at_guess.strict_agreement,
            ..alignment
        })
    }

    /// At `-vvv`, the likelihood profile of the tracked pose's fit over the window around it
    /// ([`crate::matching::basin`]): how wide its basin is and whether a pose nearby explains
    /// the walls better (the offset, and the gain `Δℓ` in log-likelihood; `2Δℓ > χ²₃(0.99)`
    /// refutes the fit as the most likely pose of its neighbourhood). Diagnostic only: the
    /// fit is used as it is (`docs/experiments.md`, session 37, measures the profile as an
    /// acceptance test and as the fit's covariance).
    fn trace_basin(&mut self, grid: &LocalGrid, location: LocationId, alignment: &Alignment) {
        if !tracing::enabled!(tracing::Level::TRACE) {
            return;
        }
        let Some(location_grid) = self.cache.grid(&self.map, location) else {
            return;
        };
        let fit = alignment.candidate_from_reference;
        let Some(profile) = crate::matching::basin::basin_profile(grid, &location_grid, fit) else {
            return;
        };
        tracing::trace!(
            "frame {}: basin of the fit in {location} at {fit:?} ({} inliers): σ {:.3} m, {:.3} rad; best offset {:?} (+{:.1}){}",
            self.frame_index - 1,
            alignment.inliers,
            profile.covariance.position_std_max(),
            profile.covariance.heading_std(),
            profile.best_offset,
            profile.best_gain,
            if profile.best_on_edge {
                " on the window's edge"
            } else {
                ""
            }
        );
    }

    /// The match of the tracked pose swept over its heading when the dead reckoning may have
    /// turned it beyond the corner matcher's reach. The corners are gated around the guess
    /// (`jump_angle_threshold`), so once the heading's standard deviation `σ_θ` since the last
    /// match ([`Self::tracking_spread`]) exceeds that gate, a guess turned by the error finds
    /// no feature pairs and the dense refinement settles in the nearest local optimum of the
    /// wall fit. The along-edge match is then started again from guesses turned by multiples
    /// `k·δ` of the gate (`δ`) out to `3σ_θ` (at most [`MAX_HEADING_SWEEP`]); a start whose
    /// match has feature pairs, lands within the tracking jump's distance and `δ + 3σ_θ` of
    /// the guess, and fits better than the match found, wins.
    fn searched_over_heading(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        guess: Pose2,
        jump: Jump,
        alignment: Alignment,
    ) -> Alignment {
        let gate = Jump::of(self.edge_matcher.config());
        let step = gate.angle;
        let heading_std = self.tracking_spread().heading;
        if alignment.inliers > 0 || !(heading_std > step && step > 0.0) {
            return alignment;
        }
        let reach = (3.0 * heading_std).min(MAX_HEADING_SWEEP);
        let admitted = Jump {
            distance: jump.distance,
            angle: step + reach,
        };
        let steps = (reach / step).floor() as i32;
        let mut best = alignment;
        for k in (-steps..=steps).filter(|&k| k != 0) {
            let turned = guess * Pose2::new(0.0, 0.0, k as f64 * step);
            let prealigned = Prealigned::new(grid, turned);
            let Some(found) = self.match_within(grid, &prealigned, location, gate) else {
                continue;
            };
            if found.inliers > 0
                && found.score > best.score
                && admitted.admits(guess, found.candidate_from_reference)
            {
                best = found;
            }
        }
        best
    }

    /// Global (ORB, rotation-invariant) matching of a grid against a location within `jump`
    /// of `guess`, tried when matching along the guess failed and the dead reckoning since
    /// the last match may have turned the pose beyond the corner matcher's reach (`jump`
    /// wider than the configured thresholds), as scan odometry does after a pause.
    fn global_match_within(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        guess: Pose2,
        jump: Jump,
    ) -> Option<Alignment> {
        if jump.angle <= Jump::of(self.edge_matcher.config()).angle {
            return None;
        }
        let region = crate::matching::PoseRegion {
            center: guess,
            radius: jump.distance,
        };
        let alignment = self.match_globally(grid, location, Some(region))?;
        jump.admits(guess, alignment.candidate_from_reference)
            .then_some(alignment)
    }

    /// Global (ORB) matching of a grid against a location, within `region` when one is
    /// given, with the location's cached features.
    fn match_globally(
        &mut self,
        grid: &LocalGrid,
        location: LocationId,
        region: Option<crate::matching::PoseRegion>,
    ) -> Option<Alignment> {
        let location_grid = self.cache.grid(&self.map, location)?;
        let features = self.cache.orb(&self.map, location, &self.global_matcher);
        let grid_features = self.global_matcher.shared_features(grid);
        self.global_matcher
            .align_features_in(grid, &grid_features, &location_grid, &features, region)
            .ok()
    }

    fn match_within(
        &mut self,
        grid: &LocalGrid,
        prealigned: &Prealigned,
        location: LocationId,
        jump: Jump,
    ) -> Option<Alignment> {
        let location_grid = self.cache.grid(&self.map, location)?;
        let features = self.cache.corners(&self.map, location, &self.edge_matcher);
        self.edge_matcher
            .align_prealigned(grid, prealigned, &location_grid, &features, jump)
            .ok()
    }

    /// A second, independent match of a localized pose before it becomes an edge, by the
    /// other matcher: the corner matcher started from an ORB pose, or global ORB matching for
    /// a pose found along a graph prediction (which a wrong prediction could have misled). It
    /// must land within [`SECOND_OPINION_DISTANCE`] and [`SECOND_OPINION_ANGLE`]. Returns the
    /// pose of the along-edge match, the more precise of the two.
    pub(super) fn second_opinion(
        &mut self,
        snapshot: &Snapshot,
        location: LocationId,
        location_from_base: Pose2,
        along_prediction: bool,
    ) -> Option<Pose2> {
        let other = if along_prediction {
            self.match_globally(&snapshot.grid, location, None)?
                .candidate_from_reference
        } else {
            self.match_along(&snapshot.grid, location, location_from_base)?
                .candidate_from_reference
        };
        let agreement = Jump {
            distance: SECOND_OPINION_DISTANCE,
            angle: SECOND_OPINION_ANGLE,
        };
        agreement
            .admits(location_from_base, other)
            .then_some(if along_prediction {
                location_from_base
            } else {
                other
            })
    }

    /// Links the current location with a confirmed loop candidate and moves there.
    pub(super) fn close_loop(
        &mut self,
        tracking: Tracking,
        location: LocationId,
        location_from_base: UncertainPose,
        events: &mut Vec<Event>,
    ) {
        let current_from_base =
            UncertainPose::new(tracking.location_from_base, self.tracked_covariance());
        let current_from_location = current_from_base.compose(&location_from_base.inverse());
        if self.mode == Mode::Mapping {
            self.link(
                tracking.current,
                location,
                current_from_location,
                EdgeKind::LoopClosure,
            );
        }
        tracing::info!("loop closed between {} and {location}", tracking.current);
        self.stats.loop_closures += 1;
        events.push(Event::LoopClosure {
            from: tracking.current,
            to: location,
        });
        // The loop-closure acceptance requires feature inliers.
        self.switch_to(location, location_from_base, true);
    }

    /// Puts the robot in a localized location at a matched pose, `by_features` or by dense
    /// refinement alone ([`LastMatch::by_features`]).
    pub(super) fn switch_to(
        &mut self,
        location: LocationId,
        location_from_base: UncertainPose,
        by_features: bool,
    ) {
        let stamp = self.clock.now().unwrap_or(f64::NEG_INFINITY);
        self.place_robot(
            location,
            location_from_base.pose,
            stamp,
            Arrival::Localized {
                covariance: location_from_base.covariance,
                by_features,
            },
        );
    }

    /// Confirms the newest loop candidate proposed at an earlier frame by a strict match
    /// ([`PendingClosure::confirmed_along_prediction`]) by matching the current frame's scan
    /// against it along its predicted pose (an independent scan). The match
    /// needs feature pairs and `loop_score_threshold`, not the proposal's strict wall
    /// agreement: a frame that the features place where the proposal predicts is the
    /// independent evidence, and on real grids (fused from scans at drifting poses) a correct
    /// match's strict agreement varies from frame to frame around the threshold.
    pub(super) fn confirm_pending_loop(
        &mut self,
        snapshot: &Snapshot,
    ) -> Option<(LocationId, UncertainPose)> {
        let frame = self.frame_index.saturating_sub(1);
        let index = self
            .pending_closures
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                p.frame < frame
                    && p.attempts < LOOP_CONFIRMATION_ATTEMPTS
                    && p.confirmed_along_prediction()
            })
            .max_by_key(|(_, p)| p.frame)
            .map(|(index, _)| index)?;
        let pending = &mut self.pending_closures[index];
        pending.attempts += 1;
        let (location, guess) = (
            pending.location,
            pending.location_from_base_at(snapshot.odom_from_base),
        );
        let alignment = self.match_along(&snapshot.grid, location, guess)?;
        let agrees =
            alignment.inliers > 0 && alignment.score >= self.config.topomap.loop_score_threshold;
        tracing::debug!(
            "frame {frame}: pending loop to {location} matched along its prediction at {:?} (score {:.2}, strict {:.2}, {} inliers): {}",
            alignment.candidate_from_reference,
            alignment.score,
            alignment.strict_agreement,
            alignment.inliers,
            if agrees { "agrees" } else { "no confirmation" }
        );
        if !agrees {
            return None;
        }
        let location_from_base = alignment.candidate_from_reference;
        let pending = &mut self.pending_closures[index];
        pending.confirm(
            location_from_base,
            snapshot.odom_from_base,
            snapshot.stamp,
            frame,
        );
        pending
            .closes()
            .then_some((location, alignment.uncertain_pose()))
    }

    /// The loop-closure evidence of a localization match ([`gates::loop_evidence`]), of its
    /// scan alone: a match on what the robot saw lately ([`LocalizedCandidate::on_seen_lately`])
    /// shares its scans with the next frames' matches, so it is none.
    pub(super) fn loop_evidence(&self, candidate: &LocalizedCandidate) -> LoopEvidence {
        if candidate.on_seen_lately {
            return LoopEvidence::None;
        }
        gates::loop_evidence(
            candidate.inliers,
            candidate.score,
            candidate.strict_agreement,
            candidate.ambiguity,
            &self.config.topomap,
        )
    }

    /// True when independent matches have confirmed the loop candidate as often as its
    /// evidence needs ([`LoopEvidence::confirmations_needed`]): each a match from another
    /// frame's localization, of the same location or one close along the graph to it, that
    /// agrees with the pending match carried forward by odometry and that the pending
    /// candidate accepts ([`PendingClosure::accepts`]), or for a strict proposal a match along
    /// that prediction ([`Self::confirm_pending_loop`]). Otherwise the match is remembered
    /// as a candidate for later, unless it is a weak one that agrees with a pending candidate
    /// already (a second candidate would start the count again).
    pub(super) fn loop_confirmed(&mut self, found: LoopMatch, snapshot: &Snapshot) -> bool {
        self.forget_stale_closures(snapshot.stamp);
        let frame = self.frame_index.saturating_sub(1);
        // Only another frame's scan is independent evidence: the same scan matched against
        // two neighbouring old locations agrees with itself, right or wrong (an aliased place
        // matches both the same way).
        let (map, max_path) = (&self.map, self.config.topomap.max_path_estimate_length);
        let agrees = |p: &PendingClosure| {
            p.stamp != found.stamp
                && p.confirmed_by(
                    map,
                    found.location,
                    found.location_from_base,
                    snapshot.odom_from_base,
                    max_path,
                )
        };
        // Each pending candidate is tested once: another location's agreement walks the graph.
        let agreeing: Vec<usize> = (0..self.pending_closures.len())
            .filter(|&i| agrees(&self.pending_closures[i]))
            .collect();
        let agreed = !agreeing.is_empty();
        let confirming = agreeing
            .into_iter()
            .find(|&i| self.pending_closures[i].accepts(&found))
            .map(|i| &mut self.pending_closures[i]);
        let confirmed = match confirming {
            Some(pending) => {
                pending.confirm(
                    pending.location_from_base_at(snapshot.odom_from_base),
                    snapshot.odom_from_base,
                    found.stamp,
                    frame,
                );
                tracing::debug!(
                    "frame {frame}: {:?} match of {} confirms the pending loop to {} ({} of {})",
                    found.evidence,
                    found.location,
                    pending.location,
                    pending.confirmations,
                    pending.needed
                );
                pending.closes()
            }
            None => false,
        };
        let proposes = found.evidence == LoopEvidence::Strict || !agreed;
        if proposes && !confirmed {
            self.remember_loop_candidate(found, snapshot.odom_from_base);
        }
        confirmed
    }

    /// Drops the pending loop candidates that no evidence has backed for
    /// `LOOP_CONFIRMATION_ATTEMPTS` frames and `localization_max_age` seconds: whichever is
    /// longer, since a log with a scan every few seconds would lose a candidate to the seconds
    /// before the next frame could confirm it.
    fn forget_stale_closures(&mut self, stamp: f64) {
        let frame = self.frame_index.saturating_sub(1);
        let max_age = self.config.topomap.localization_max_age;
        self.pending_closures.retain(|p| {
            frame.saturating_sub(p.frame) <= u64::from(LOOP_CONFIRMATION_ATTEMPTS)
                || stamp - p.stamp <= max_age
        });
    }

    /// Keeps a localization match as a loop candidate for later frames to confirm, once per
    /// localization and location.
    fn remember_loop_candidate(&mut self, found: LoopMatch, odom_from_base: Pose2) {
        let same = |p: &PendingClosure| p.stamp == found.stamp && p.location == found.location;
        if self.pending_closures.iter().any(same) {
            return;
        }
        let frame = self.frame_index.saturating_sub(1);
        tracing::debug!(
            "frame {frame}: {:?} match of {} proposes a loop closure",
            found.evidence,
            found.location
        );
        self.pending_closures.push(PendingClosure {
            location: found.location,
            location_from_base: found.location_from_base,
            odom_from_base,
            stamp: found.stamp,
            frame,
            attempts: 0,
            confirmations: 0,
            evidence: found.evidence,
            needed: found.evidence.confirmations_needed(&self.config.topomap),
        });
    }
}

/// True when a consistent candidate is preferred over the current location: the robot is
/// nearer to its origin. Of two copies of a place, the older one is the map's: it is
/// preferred unless it is much farther (see `OLDER_NEIGHBOUR_MARGIN` for the same rule along
/// edges).
fn prefers_candidate(
    robot: &RobotState,
    candidate: &LocalizedCandidate,
    candidate_from_base: Pose2,
) -> bool {
    let preference = if candidate.location < robot.current {
        -OLDER_PREFERENCE
    } else {
        0.0
    };
    candidate_from_base.translation_norm() + preference
        < robot.location_from_base.translation_norm()
}
