//! Real time: releases on absolute deadlines of the loop's clock, one per
//! sample period ([`DeadlineSchedule`]), and runs the cycle on the newest
//! state that has arrived. A cycle without a new state is counted stale
//! and publishes nothing (the plant keeps its last command, and its
//! watchdog takes over if this goes on); after `lost_after` stale cycles in
//! a row the plant is lost ([`Silence::Stale`]).
//!
//! Before a deadline the loop can wake once to warm its caches
//! (`controller.warm_up_us`), then sleeps to it, or to a spin margin before
//! it and spins the rest ([`Wakeups`]). A deadline is missed when the
//! release's lateness plus the execution exceeds the budget; misses warn at
//! most once a second.

use std::sync::atomic::{AtomicBool, Ordering};

use nncomp_core::rt::clock::Clock;
use nncomp_core::rt::deadline::{DeadlineCounts, DeadlineSchedule, Staleness, Wakeups};
use nncomp_core::wire::JointState;

use super::supervision::Silence;
use super::{ControllerError, ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;

/// The counts of the whole run: those of the schedules before a plant's
/// return (`before`) plus the current schedule's (`current`); only the
/// stale cycles and skipped periods carry over.
pub(super) fn carried(before: DeadlineCounts, current: DeadlineCounts) -> DeadlineCounts {
    DeadlineCounts {
        stale: before.stale + current.stale,
        skipped_periods: before.skipped_periods + current.skipped_periods,
        ..DeadlineCounts::default()
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    pub(super) fn run_realtime(
        &mut self,
        stop: &AtomicBool,
        until: u64,
    ) -> Result<(), ControllerError> {
        if self.schedule.is_none() {
            // Wait (without a deadline) for the plant's first state, then
            // start the clock from there.
            let Some(first) = self.answer_or_lost(stop)? else {
                return Ok(());
            };
            self.start_schedule(first);
        }
        while self.counters.cycles < until && !stop.load(Ordering::Relaxed) {
            let Some(mut schedule) = self.schedule else {
                break;
            };
            let deadline = schedule.deadline_ns();
            self.sleep_until(deadline);
            let release = self.clock.now_ns();
            let lateness = schedule.released(release);
            if let Some(prev) = self.previous_release_ns {
                self.histograms
                    .record(|h| h.period.record_ns(release.saturating_sub(prev)));
            }
            self.previous_release_ns = Some(release);
            let state = match self.pending.take() {
                Some(s) => Some(s),
                None => self.newest_state()?,
            };
            let lost = match state {
                Some(state) => {
                    schedule.fresh();
                    self.cycle(&state, release, Some(lateness))?;
                    None
                }
                None => match schedule.stale() {
                    Staleness::Tolerated => None,
                    Staleness::Lost(n) => Some(n),
                },
            };
            let now = self.clock.now_ns();
            let execution = now.saturating_sub(release);
            if schedule.finished(lateness, execution, now) {
                self.note_miss(lateness, execution);
            }
            let total = carried(self.counted_before, schedule.counts());
            self.counters.states_stale = total.stale;
            self.counters.skipped_periods = total.skipped_periods;
            self.schedule = Some(schedule);
            if let Some(n) = lost {
                self.counters.plant_lost_events += 1;
                match self.plant_lost(Silence::Stale { cycles: n }, stop)? {
                    Some(state) => {
                        // Start the clock again from the plant's return; the
                        // counts of the old schedule carry over.
                        self.counted_before = total;
                        self.start_schedule(state);
                    }
                    None => return Ok(()),
                }
            }
        }
        Ok(())
    }

    /// Starts a deadline schedule now, with `first` as the first cycle's state.
    fn start_schedule(&mut self, first: JointState) {
        self.pending = Some(first);
        let s = &self.settings;
        self.schedule = Some(DeadlineSchedule::new(
            self.clock.now_ns(),
            s.period_ns,
            s.budget_ns,
            s.lost_after,
        ));
        self.previous_release_ns = None;
    }

    /// Waits for `deadline` ([`Wakeups`]): with a warm-up, first sleeps to
    /// its time and warms the caches; then sleeps to the deadline, or with a
    /// spin margin to `deadline - margin` and spins the rest (the wake-up
    /// itself costs tens of us on virtual machines).
    fn sleep_until(&mut self, deadline: u64) {
        let s = &self.settings;
        let wakeups = Wakeups::before(deadline, s.warm_up_ns, s.spin_margin_ns);
        if let Some(at) = wakeups.warm_up_at_ns {
            self.clock.sleep_until_ns(at);
            self.warm_up();
        }
        self.clock.sleep_until_ns(wakeups.sleep_to_ns);
        while self.clock.now_ns() < deadline {
            std::hint::spin_loop();
        }
    }

    /// Touches what the next cycle will touch, so that it finds it in the
    /// caches: after a 1 ms sleep the law alone runs 1.6-2x slower at the
    /// median and 4-7x at p99 than back to back (benches/jitter.rs). Runs
    /// the law on the last state in a scratch copy (no effect on the real
    /// law), against the desired values a sample later, and lets the ports
    /// touch their queues without taking or sending anything.
    /// Allocation-free.
    fn warm_up(&mut self) {
        self.ports.warm_up();
        if let Some(state) = self.last_used_state {
            self.scratch_law.clone_from(&self.law);
            let ahead = state.time_s + self.run.sample_period_s;
            let _ = std::hint::black_box(self.scratch_law.step(&state, ahead));
            self.counters.warm_ups += 1;
        }
    }

    /// Counts a deadline miss; warns at most once per second, saying how
    /// many misses the warning folds in.
    fn note_miss(&mut self, lateness_ns: u64, execution_ns: u64) {
        self.counters.deadline_misses += 1;
        self.misses_unreported += 1;
        let now = self.clock.now_ns();
        if self.miss_warning.due(now) {
            tracing::warn!(
                target: LOG_TARGET,
                misses = self.misses_unreported,
                total_misses = self.counters.deadline_misses,
                lateness_us = lateness_ns as f64 / 1e3,
                execution_us = execution_ns as f64 / 1e3,
                budget_us = self.settings.budget_ns as f64 / 1e3,
                "deadline missed (this warning folds in every miss since the last one)"
            );
            self.misses_unreported = 0;
            if !self.miss_hint_given {
                self.miss_hint_given = true;
                let fifo = nncomp_core::rt::process::runs_under_fifo();
                tracing::warn!(
                    target: LOG_TARGET,
                    sched_fifo = fifo,
                    "hint: deadline misses are expected on a machine shared with other work, {}: \
                     give the controller SCHED_FIFO and a CPU of its own \
                     (controller.realtime, deploy/PREPARING.md); this hint is logged once",
                    if fifo {
                        "even under SCHED_FIFO"
                    } else {
                        "above all under SCHED_OTHER, which this controller runs under"
                    }
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_cycles_and_skipped_periods_carry_over_a_plant_s_return() {
        let first = DeadlineCounts {
            releases: 900,
            misses: 4,
            skipped_periods: 3,
            stale: 50,
        };
        let after_first = carried(DeadlineCounts::default(), first);
        assert_eq!(
            after_first,
            DeadlineCounts {
                stale: 50,
                skipped_periods: 3,
                ..DeadlineCounts::default()
            },
            "releases and misses are counted elsewhere"
        );
        let second = DeadlineCounts {
            releases: 10,
            misses: 1,
            skipped_periods: 2,
            stale: 7,
        };
        let after_second = carried(after_first, second);
        assert_eq!((after_second.stale, after_second.skipped_periods), (57, 5));
        // A third return adds on top again.
        let third = carried(after_second, DeadlineCounts { stale: 1, ..second });
        assert_eq!((third.stale, third.skipped_periods), (58, 7));
    }
}
