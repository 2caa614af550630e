//! Deadline accounting of a periodic loop on absolute deadlines: lateness,
//! misses, skipped periods and stale inputs. Pure arithmetic on clock
//! readings, so that a test can drive it with a fake clock; the controller's
//! real-time loop runs exactly this code.

/// Counts of one loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeadlineCounts {
    /// Releases (cycles started).
    pub releases: u64,
    /// Cycles whose lateness plus execution exceeded the budget.
    pub misses: u64,
    /// Whole periods skipped after an overrun.
    pub skipped_periods: u64,
    /// Cycles without fresh input.
    pub stale: u64,
}

/// What [`DeadlineSchedule::stale`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Staleness {
    /// Go on without input this cycle.
    Tolerated,
    /// `lost_after` stale cycles in a row: the input source is lost.
    Lost(u32),
}

/// Where a loop wakes before a deadline: once to warm its caches (if it
/// does), then for the last sleep, after which it spins to the deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wakeups {
    /// Wake here to warm the caches; `None` without a warm-up.
    pub warm_up_at_ns: Option<u64>,
    /// Sleep to here, then spin to the deadline (no spin when equal).
    pub sleep_to_ns: u64,
}

impl Wakeups {
    /// The wake-ups before `deadline_ns` for a warm-up `warm_up_ns` ahead
    /// (0: none) and a final spin of `spin_margin_ns` (0: none). A warm-up
    /// shorter than the spin margin happens at the start of the spin.
    pub fn before(deadline_ns: u64, warm_up_ns: u64, spin_margin_ns: u64) -> Self {
        let sleep_to_ns = deadline_ns.saturating_sub(spin_margin_ns);
        Self {
            warm_up_at_ns: (warm_up_ns > 0)
                .then(|| deadline_ns.saturating_sub(warm_up_ns.max(spin_margin_ns))),
            sleep_to_ns,
        }
    }
}

/// The first deadline at or after `next_ns` on the grid `next_ns + k *
/// period_ns` that has not passed at `now_ns`: whole periods already missed
/// are skipped, not caught up in a burst.
pub fn next_deadline_after(next_ns: u64, now_ns: u64, period_ns: u64) -> u64 {
    if next_ns > now_ns {
        next_ns
    } else {
        now_ns + period_ns - (now_ns - next_ns) % period_ns
    }
}

/// Absolute-deadline schedule: deadlines at `start + k * period`; a cycle
/// released late still counts against its own deadline; deadlines that have
/// already passed when a cycle ends are skipped (and counted), never caught
/// up in a burst, so the schedule does not drift.
#[derive(Debug, Clone, Copy)]
pub struct DeadlineSchedule {
    period_ns: u64,
    budget_ns: u64,
    lost_after: u32,
    deadline_ns: u64,
    stale_in_row: u32,
    counts: DeadlineCounts,
}

impl DeadlineSchedule {
    /// First deadline at `first_deadline_ns`.
    pub fn new(first_deadline_ns: u64, period_ns: u64, budget_ns: u64, lost_after: u32) -> Self {
        Self {
            period_ns: period_ns.max(1),
            budget_ns,
            lost_after: lost_after.max(1),
            deadline_ns: first_deadline_ns,
            stale_in_row: 0,
            counts: DeadlineCounts::default(),
        }
    }

    /// The deadline the loop sleeps to next.
    pub fn deadline_ns(&self) -> u64 {
        self.deadline_ns
    }

    /// The counts so far.
    pub fn counts(&self) -> DeadlineCounts {
        self.counts
    }

    /// A cycle was released at `release_ns`; returns its lateness.
    pub fn released(&mut self, release_ns: u64) -> u64 {
        self.counts.releases += 1;
        release_ns.saturating_sub(self.deadline_ns)
    }

    /// This cycle had fresh input.
    pub fn fresh(&mut self) {
        self.stale_in_row = 0;
    }

    /// This cycle had no fresh input.
    pub fn stale(&mut self) -> Staleness {
        self.counts.stale += 1;
        self.stale_in_row += 1;
        if self.stale_in_row >= self.lost_after {
            Staleness::Lost(self.stale_in_row)
        } else {
            Staleness::Tolerated
        }
    }

    /// Whether `lateness + execution` is over the budget (not counted).
    pub fn over_budget(&self, lateness_ns: u64, execution_ns: u64) -> bool {
        lateness_ns + execution_ns > self.budget_ns
    }

    /// The cycle ended at `now_ns`: counts a miss if it was over budget, and
    /// moves to the next deadline that has not passed, counting the periods
    /// skipped. Returns whether the cycle missed.
    pub fn finished(&mut self, lateness_ns: u64, execution_ns: u64, now_ns: u64) -> bool {
        let missed = self.over_budget(lateness_ns, execution_ns);
        if missed {
            self.counts.misses += 1;
        }
        let mut next = self.deadline_ns + self.period_ns;
        if now_ns > next {
            let skipped = (now_ns - next) / self.period_ns + 1;
            self.counts.skipped_periods += skipped;
            next += skipped * self.period_ns;
        }
        self.deadline_ns = next;
        missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::clock::Clock;
    use std::cell::Cell;

    const MS: u64 = 1_000_000;
    const US: u64 = 1_000;

    #[test]
    fn wakeups_put_the_warm_up_first_and_the_spin_last() {
        let d = 5 * MS;
        let w = |warm, spin| Wakeups::before(d, warm * US, spin * US);
        assert_eq!(
            w(0, 0),
            Wakeups {
                warm_up_at_ns: None,
                sleep_to_ns: d
            }
        );
        assert_eq!(
            w(0, 20),
            Wakeups {
                warm_up_at_ns: None,
                sleep_to_ns: d - 20 * US
            }
        );
        assert_eq!(
            w(50, 0),
            Wakeups {
                warm_up_at_ns: Some(d - 50 * US),
                sleep_to_ns: d
            }
        );
        assert_eq!(
            w(50, 20),
            Wakeups {
                warm_up_at_ns: Some(d - 50 * US),
                sleep_to_ns: d - 20 * US
            }
        );
        // A warm-up shorter than the spin runs when the spin starts.
        assert_eq!(
            w(10, 20),
            Wakeups {
                warm_up_at_ns: Some(d - 20 * US),
                sleep_to_ns: d - 20 * US
            }
        );
        // Near the clock's zero nothing wraps.
        assert_eq!(
            Wakeups::before(10 * US, 50 * US, 20 * US),
            Wakeups {
                warm_up_at_ns: Some(0),
                sleep_to_ns: 0
            }
        );
    }

    /// A clock that jumps: sleeping lands on the deadline plus the next
    /// scripted wake-up delay; each reading after a release adds the next
    /// scripted execution time once.
    struct FakeClock {
        now: Cell<u64>,
        wake_delays: Vec<u64>,
        executions: Vec<u64>,
        cycle: Cell<usize>,
    }

    impl Clock for FakeClock {
        fn now_ns(&self) -> u64 {
            self.now.get()
        }
        fn sleep_until_ns(&self, deadline_ns: u64) {
            let k = self.cycle.get();
            let delay = self.wake_delays.get(k).copied().unwrap_or(0);
            self.now.set(self.now.get().max(deadline_ns) + delay);
        }
    }

    impl FakeClock {
        fn execute(&self) {
            let k = self.cycle.get();
            self.now
                .set(self.now.get() + self.executions.get(k).copied().unwrap_or(0));
            self.cycle.set(k + 1);
        }
    }

    /// Runs `n` cycles of the loop's accounting under `clock`; `input(k)`
    /// says whether cycle k has fresh input. Returns the schedule and the
    /// deadlines slept to.
    fn drive(
        clock: &FakeClock,
        n: usize,
        input: impl Fn(usize) -> bool,
    ) -> (DeadlineSchedule, Vec<u64>, Option<usize>) {
        let mut s = DeadlineSchedule::new(clock.now_ns() + MS, MS, MS, 3);
        let mut deadlines = Vec::new();
        for k in 0..n {
            deadlines.push(s.deadline_ns());
            clock.sleep_until_ns(s.deadline_ns());
            let release = clock.now_ns();
            let lateness = s.released(release);
            if input(k) {
                s.fresh();
            } else if let Staleness::Lost(_) = s.stale() {
                return (s, deadlines, Some(k));
            }
            clock.execute();
            let now = clock.now_ns();
            s.finished(lateness, now - release, now);
        }
        (s, deadlines, None)
    }

    #[test]
    fn an_on_time_loop_counts_nothing_and_does_not_drift() {
        let clock = FakeClock {
            now: Cell::new(5 * MS),
            wake_delays: vec![20_000; 100],
            executions: vec![10_000; 100],
            cycle: Cell::new(0),
        };
        let (s, deadlines, lost) = drive(&clock, 100, |_| true);
        assert_eq!(lost, None);
        assert_eq!(
            s.counts(),
            DeadlineCounts {
                releases: 100,
                misses: 0,
                skipped_periods: 0,
                stale: 0
            }
        );
        for (k, d) in deadlines.iter().enumerate() {
            assert_eq!(*d, 6 * MS + k as u64 * MS, "deadline {k} drifted");
        }
    }

    #[test]
    fn late_wake_ups_and_long_executions_are_misses() {
        // Cycle 2 (deadline 3 ms) wakes 0.9 ms late and runs 0.2 ms: 1.1 ms
        // over a 1 ms budget, and it ends past the 4 ms deadline, which is
        // skipped. Cycle 5 (deadline 7 ms) wakes on time but runs 1.2 ms:
        // a miss, and the 8 ms deadline is skipped.
        let mut wake = vec![10_000; 10];
        let mut exec = vec![10_000; 10];
        wake[2] = 900_000;
        exec[2] = 200_000;
        exec[5] = 1_200_000;
        let clock = FakeClock {
            now: Cell::new(0),
            wake_delays: wake,
            executions: exec,
            cycle: Cell::new(0),
        };
        let (s, _, _) = drive(&clock, 10, |_| true);
        assert_eq!(s.counts().misses, 2);
        assert_eq!(s.counts().skipped_periods, 2);
    }

    #[test]
    fn a_long_stall_skips_whole_periods_instead_of_bursting() {
        let mut wake = vec![0; 10];
        wake[3] = 4_500_000;
        let clock = FakeClock {
            now: Cell::new(0),
            wake_delays: wake,
            executions: vec![0; 10],
            cycle: Cell::new(0),
        };
        let (s, deadlines, _) = drive(&clock, 6, |_| true);
        // Cycle 3's deadline is 4 ms; it wakes at 8.5 ms; the next deadline
        // not passed is 9 ms, so 5, 6, 7 and 8 ms are skipped.
        assert_eq!(deadlines[3], 4 * MS);
        assert_eq!(deadlines[4], 9 * MS);
        assert_eq!(s.counts().skipped_periods, 4);
        assert_eq!(s.counts().misses, 1);
        assert_eq!(deadlines[5], 10 * MS, "back on the grid");
    }

    #[test]
    fn stale_input_is_counted_and_lost_after_the_limit_in_a_row() {
        let clock = FakeClock {
            now: Cell::new(0),
            wake_delays: vec![0; 20],
            executions: vec![0; 20],
            cycle: Cell::new(0),
        };
        // Two stale cycles, a fresh one (resets the run), then stale for good.
        let (s, _, lost) = drive(&clock, 20, |k| !(k == 2 || k == 3 || k >= 6));
        assert_eq!(lost, Some(8), "lost at the third stale cycle in a row");
        assert_eq!(s.counts().stale, 5);
    }
}
