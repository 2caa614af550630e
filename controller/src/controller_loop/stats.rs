//! What the loop counts and measures, and how often it says so: the
//! counters of the summary, the timing histograms of the whole run and of
//! the current log window, the ring of recent commands' stamps that gives
//! the round trip, the throttle of every log event, and the statistics
//! event itself (`controller timing` in the log, [`TimingWindow`] on the
//! `timing` service).
//!
//! Everything here is preallocated; recording a cycle allocates nothing.

use serde::Serialize;

use nncomp_core::rt::clock::{monotonic_ns, Clock};
use nncomp_core::rt::stats::{CycleHistograms, CycleTiming, Percentiles};
use nncomp_core::wire::{timing_flags, Checked, TimingPercentiles, TimingWindow, LAYOUT_VERSION};

use super::{ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;

/// Warnings about a rare event (a deadline miss, a plant on its own clock)
/// are logged at most this often, ns.
pub(super) const WARN_INTERVAL_NS: u64 = 1_000_000_000;

/// How many recent commands' stamps [`RoundTrips`] keeps: a state that
/// reports a command older than that gives no round trip.
pub(super) const ROUND_TRIP_RING: usize = 16;

/// What the controller counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ControllerCounters {
    /// Control cycles computed (commands published).
    pub cycles: u64,
    /// Joint states received.
    pub states_received: u64,
    /// Cycles without a new state (real time).
    pub states_stale: u64,
    /// States refused: wrong magic or layout version.
    pub states_rejected_version: u64,
    /// States refused: a `joint_count` other than the controller's
    /// (`JOINT_COUNT`).
    pub states_rejected_joint_count: u64,
    /// Cycles whose lateness plus execution exceeded the budget.
    pub deadline_misses: u64,
    /// Whole periods skipped after an overrun.
    pub skipped_periods: u64,
    /// Times the plant was declared lost.
    pub plant_lost_events: u64,
    /// Own commands the plant reported refused (`COMMAND_REJECTED`).
    pub commands_refused: u64,
    /// Cycles that a warm-up ran before (`controller.warm_up_us`).
    pub warm_ups: u64,
    /// States from another publisher than the paired plant's (ignored).
    pub states_foreign: u64,
    /// States not used: off the wall, too fast, or back in time (a
    /// disabled command, the safe torque, went out instead).
    pub states_rejected_implausible: u64,
    /// States used that carried `BRIDGE_ERROR` (a transient fault of the
    /// plant's bridge, answered with a safe-torque sample).
    pub plant_bridge_faults: u64,
    /// Lockstep: samples the plant ran on its own clock between two cycles
    /// (its `sequence` jumped, or the state was held or tripped). Not 0
    /// means the run was not deterministic: the plant ignores
    /// `NO_DEADLINE` (an older or a free-run plant) and its watchdog took
    /// the clock.
    pub plant_own_clock_samples: u64,
}

/// Recent commands' stamps, to measure the round trip when a state reports
/// one of them applied. Each command gives at most one round trip: the
/// first state that reports it (or a later command) applied.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RoundTrips {
    /// `(sequence, stamp_ns)` at `sequence % ROUND_TRIP_RING`.
    ring: [(u64, u64); ROUND_TRIP_RING],
    /// The newest command a round trip was measured to.
    seen: u64,
}

impl RoundTrips {
    /// Command `sequence` went out stamped `stamp_ns`.
    pub(super) fn remember(&mut self, sequence: u64, stamp_ns: u64) {
        self.ring[Self::slot(sequence)] = (sequence, stamp_ns);
    }

    /// A state read at `read_ns` reports command `applied` applied: the
    /// round trip, ns, if that command is still in the ring and newer than
    /// the last one measured.
    pub(super) fn measure(&mut self, applied: u64, read_ns: u64) -> Option<u64> {
        if applied <= self.seen {
            return None;
        }
        let stamp = self.stamp_of(applied)?;
        self.seen = applied;
        Some(read_ns.saturating_sub(stamp))
    }

    fn stamp_of(&self, sequence: u64) -> Option<u64> {
        let (s, t) = self.ring[Self::slot(sequence)];
        (s == sequence && sequence != 0).then_some(t)
    }

    fn slot(sequence: u64) -> usize {
        (sequence % ROUND_TRIP_RING as u64) as usize
    }
}

/// The timing histograms of the whole run and of the current log window:
/// every value goes into both; the window empties after each log event.
#[derive(Debug, Clone, Default)]
pub(super) struct Histograms {
    whole: CycleHistograms,
    window: CycleHistograms,
}

impl Histograms {
    /// Records into both with `f`. Allocation-free.
    pub(super) fn record(&mut self, f: impl Fn(&mut CycleHistograms)) {
        f(&mut self.whole);
        f(&mut self.window);
    }

    /// The whole run's.
    pub(super) fn whole(&self) -> &CycleHistograms {
        &self.whole
    }

    /// The current window's.
    pub(super) fn window(&self) -> &CycleHistograms {
        &self.window
    }

    /// Starts a new window.
    pub(super) fn reset_window(&mut self) {
        self.window.reset();
    }
}

/// Lets an event through at most once per interval of wall time.
#[derive(Debug, Clone, Copy)]
pub(super) struct Throttle {
    interval_ns: u64,
    /// When the event was last let through.
    last_ns: Option<u64>,
}

impl Throttle {
    /// The first event goes through at once.
    pub(super) fn new(interval_ns: u64) -> Self {
        Self {
            interval_ns,
            last_ns: None,
        }
    }

    /// The first event goes through one interval after `now_ns`.
    pub(super) fn since(interval_ns: u64, now_ns: u64) -> Self {
        Self {
            interval_ns,
            last_ns: Some(now_ns),
        }
    }

    /// Whether an event at `now_ns` goes through (then the interval starts
    /// again from `now_ns`).
    pub(super) fn due(&mut self, now_ns: u64) -> bool {
        let due = self
            .last_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= self.interval_ns);
        if due {
            self.last_ns = Some(now_ns);
        }
        due
    }
}

/// The wire form of one `controller timing` event (service `timing`):
/// the percentiles `t`, the counters `c`, stamped `stamp_ns`, at the
/// plant's time `time_s`.
pub(super) fn timing_window(
    t: &CycleTiming,
    c: &ControllerCounters,
    whole_run: bool,
    time_s: f64,
    stamp_ns: u64,
) -> TimingWindow {
    let p = |q: &Percentiles| TimingPercentiles {
        p50_us: q.p50,
        p99_us: q.p99,
        p999_us: q.p999,
        max_us: q.max,
    };
    TimingWindow {
        magic: TimingWindow::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: if whole_run {
            timing_flags::WHOLE_RUN
        } else {
            0
        },
        cycles: c.cycles,
        stamp_ns,
        time_s,
        wake_lateness: p(&t.wake_lateness_us),
        execution: p(&t.execution_us),
        state_age: p(&t.state_age_us),
        round_trip: p(&t.round_trip_us),
        period: p(&t.period_us),
        deadline_misses: c.deadline_misses,
        skipped_periods: c.skipped_periods,
        states_stale: c.states_stale,
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// One structured event with the window's statistics (or, at the end,
    /// the whole run's), in the log and on the `timing` service; then a new
    /// window starts. The only logging the loop does on its own.
    pub(super) fn log_window(&mut self, whole_run: bool) {
        let h = if whole_run {
            self.histograms.whole()
        } else {
            self.histograms.window()
        };
        let t = h.summary();
        let c = &self.counters;
        tracing::info!(
            target: LOG_TARGET,
            scope = if whole_run { "run" } else { "window" },
            cycles = c.cycles,
            wake_lateness_p50_us = t.wake_lateness_us.p50,
            wake_lateness_p99_us = t.wake_lateness_us.p99,
            wake_lateness_p999_us = t.wake_lateness_us.p999,
            wake_lateness_max_us = t.wake_lateness_us.max,
            execution_p50_us = t.execution_us.p50,
            execution_p99_us = t.execution_us.p99,
            execution_p999_us = t.execution_us.p999,
            execution_max_us = t.execution_us.max,
            exec_receive_p99_us = t.execution_phases.receive_us.p99,
            exec_law_p99_us = t.execution_phases.law_us.p99,
            exec_publish_p99_us = t.execution_phases.publish_us.p99,
            state_age_p50_us = t.state_age_us.p50,
            round_trip_p50_us = t.round_trip_us.p50,
            round_trip_p99_us = t.round_trip_us.p99,
            period_p99_us = t.period_us.p99,
            period_max_us = t.period_us.max,
            deadline_misses = c.deadline_misses,
            skipped_periods = c.skipped_periods,
            states_stale = c.states_stale,
            "controller timing"
        );
        let timing = timing_window(
            &t,
            c,
            whole_run,
            self.last_used_time_s.unwrap_or(0.0),
            monotonic_ns(),
        );
        if let Err(e) = self.ports.publish_timing(&timing) {
            tracing::warn!(
                target: LOG_TARGET,
                error = %e,
                "could not publish the timing statistics"
            );
        }
        self.histograms.reset_window();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_round_trip_is_measured_once_per_command_and_only_forward() {
        let mut r = RoundTrips::default();
        r.remember(41, 1_000);
        r.remember(42, 2_000);
        // Nothing was sent with sequence 40.
        assert_eq!(r.measure(40, 9_000), None);
        assert_eq!(r.measure(42, 2_750), Some(750));
        // The same answer again, or an older command, gives nothing.
        assert_eq!(r.measure(42, 3_000), None);
        assert_eq!(r.measure(41, 3_000), None);
        r.remember(43, 4_000);
        assert_eq!(r.measure(43, 4_100), Some(100));
    }

    #[test]
    fn a_command_older_than_the_ring_gives_no_round_trip() {
        let mut r = RoundTrips::default();
        for k in 1..=ROUND_TRIP_RING as u64 + 1 {
            r.remember(k, 10 * k);
        }
        // Command 1 shares its slot with command 17, which replaced it.
        assert_eq!(r.measure(1, 1_000), None);
        assert_eq!(r.measure(2, 1_000), Some(980), "command 2 is still there");
        assert_eq!(
            r.measure(ROUND_TRIP_RING as u64 + 1, 1_000),
            Some(1_000 - 10 * (ROUND_TRIP_RING as u64 + 1))
        );
    }

    #[test]
    fn a_missed_answer_does_not_block_later_ones() {
        let mut r = RoundTrips::default();
        r.remember(5, 100);
        // The answer reports a command the ring never saw: not "seen".
        assert_eq!(r.measure(7, 500), None);
        r.remember(7, 300);
        assert_eq!(r.measure(7, 500), Some(200));
    }

    #[test]
    fn sequence_zero_means_no_command_and_clocks_never_wrap() {
        let mut r = RoundTrips::default();
        // The empty ring holds (0, 0): a state before any command applied.
        assert_eq!(r.measure(0, 5), None);
        r.remember(16, 900);
        assert_eq!(r.measure(16, 100), Some(0), "a read before the stamp");
    }

    #[test]
    fn both_histograms_record_and_only_the_window_is_reset() {
        let mut h = Histograms::default();
        for ns in [1_000, 2_000, 3_000] {
            h.record(|c| c.execution.record_ns(ns));
        }
        h.record(|c| c.round_trip.record_ns(50_000));
        assert_eq!(h.whole().execution.count(), 3);
        assert_eq!(h.window().execution.count(), 3);
        assert_eq!(h.window().round_trip.count(), 1);
        h.reset_window();
        assert_eq!(h.window().execution.count(), 0);
        assert_eq!(h.window().round_trip.count(), 0);
        assert_eq!(h.whole().execution.count(), 3, "the run keeps all");
        h.record(|c| c.execution.record_ns(4_000));
        assert_eq!(h.window().execution.count(), 1);
        assert_eq!(h.whole().execution.count(), 4);
        // The histograms keep 3 significant digits.
        let max_us = h.whole().summary().execution_us.max;
        assert!((max_us - 4.0).abs() < 0.01, "{max_us}");
    }

    #[test]
    fn a_throttle_lets_one_event_through_per_interval() {
        let mut t = Throttle::new(S);
        assert!(t.due(5 * S), "the first at once");
        assert!(!t.due(5 * S + S - 1));
        assert!(t.due(6 * S), "exactly one interval later");
        assert!(!t.due(6 * S + 1));
        // A clock reading before the last one (another clock's) waits.
        assert!(!t.due(S));
    }

    #[test]
    fn a_throttle_since_a_time_waits_one_interval_first() {
        let mut t = Throttle::since(S / 2, 10 * S);
        assert!(!t.due(10 * S));
        assert!(!t.due(10 * S + S / 2 - 1));
        assert!(t.due(10 * S + S / 2));
        assert!(!t.due(10 * S + S / 2 + 1));
    }

    #[test]
    fn the_timing_event_carries_each_percentile_and_counter_in_its_place() {
        let q = |base: f64| Percentiles {
            p50: base + 0.5,
            p99: base + 0.99,
            p999: base + 0.999,
            max: base + 1.0,
            count: 7,
        };
        let t = CycleTiming {
            wake_lateness_us: q(10.0),
            execution_us: q(20.0),
            state_age_us: q(30.0),
            round_trip_us: q(40.0),
            period_us: q(50.0),
            ..CycleTiming::default()
        };
        let c = ControllerCounters {
            cycles: 1000,
            deadline_misses: 3,
            skipped_periods: 2,
            states_stale: 5,
            states_received: 999,
            ..ControllerCounters::default()
        };
        let w = timing_window(&t, &c, false, 1.25, 77);
        assert_eq!(w.magic, TimingWindow::MAGIC);
        assert_eq!(w.layout_version, LAYOUT_VERSION);
        assert_eq!(w.flags, 0);
        assert_eq!((w.cycles, w.stamp_ns, w.time_s), (1000, 77, 1.25));
        let check = |p: &TimingPercentiles, base: f64| {
            assert_eq!(
                (p.p50_us, p.p99_us, p.p999_us, p.max_us),
                (base + 0.5, base + 0.99, base + 0.999, base + 1.0)
            );
        };
        check(&w.wake_lateness, 10.0);
        check(&w.execution, 20.0);
        check(&w.state_age, 30.0);
        check(&w.round_trip, 40.0);
        check(&w.period, 50.0);
        assert_eq!(
            (w.deadline_misses, w.skipped_periods, w.states_stale),
            (3, 2, 5)
        );
        let whole = timing_window(&t, &c, true, 1.25, 77);
        assert_eq!(whole.flags, timing_flags::WHOLE_RUN);
    }
}
