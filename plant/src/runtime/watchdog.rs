//! The watchdog and its hold stage, in wall time: docs/CONTRACT.md,
//! "Watchdog". Pure state and arithmetic on `CLOCK_MONOTONIC` ns handed in
//! by the caller, so that stalls and skipped periods are tested with plain
//! numbers.
//!
//! With `t_a` the time the last applied command was judged, `W` the
//! watchdog periods, `H` the hold periods and `T` the sample period:
//!
//! ```text
//! now - t_a <= W T              fed: the commands' torques
//! W T < now - t_a <= (W + H) T  expired, hold stage: the last applied torque (TORQUE_HELD)
//! (W + H) T < now - t_a         tripped: the safe torque (WATCHDOG_TRIPPED) until a command is applied
//! ```
//!
//! The hold stage is bounded in wall time, not in samples: a stall that
//! skips periods shortens it, so the safe torque comes at the first sample
//! after `(W + H) T`, at most one period later, however the samples fell.

use crate::settings::{Clocking, RuntimeSettings};

/// What a sample after the watchdog time runs, for a plant of `N` joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Silence<const N: usize = 2> {
    /// The hold stage: the last applied command's torque, N m per joint.
    Hold([f64; N]),
    /// The watchdog trips with this sample: the safe torque from now on.
    Trip,
    /// Tripped earlier: the safe torque.
    Safe,
}

/// The watchdog of one plant of `N` joints (see the module docs).
#[derive(Debug, Clone)]
pub struct Watchdog<const N: usize = 2> {
    /// `W T`, ns; 0 = off.
    watchdog_ns: u64,
    /// `H T`, ns.
    hold_ns: u64,
    /// Whether a command's `NO_DEADLINE` disarms it (follow clocking).
    honours_no_deadline: bool,
    /// `t_a`: when the last applied command was judged.
    last_applied_ns: u64,
    /// A command has been applied since the start.
    fed_once: bool,
    /// Disarmed by a disabled command, or by an applied one with
    /// `NO_DEADLINE` in follow clocking.
    disarmed: bool,
    /// The last command judged was applied: its torque, what the hold
    /// stage keeps.
    hold_torque: Option<[f64; N]>,
    tripped: bool,
    /// Samples of the current hold stage.
    held: u64,
}

impl<const N: usize> Watchdog<N> {
    /// The watchdog of `settings` (`watchdog_periods`, `hold_last_periods`,
    /// `period_ns`, `clocking`).
    pub fn new(settings: &RuntimeSettings) -> Self {
        let periods = |n: u32| u64::from(n).saturating_mul(settings.period_ns);
        Self {
            watchdog_ns: periods(settings.watchdog_periods),
            hold_ns: periods(settings.hold_last_periods),
            honours_no_deadline: settings.clocking == Clocking::Follow,
            last_applied_ns: 0,
            fed_once: false,
            disarmed: false,
            hold_torque: None,
            tripped: false,
            held: 0,
        }
    }

    /// Whether it guards anything: on, a command applied, not disarmed.
    pub fn armed(&self) -> bool {
        self.watchdog_ns > 0 && self.fed_once && !self.disarmed
    }

    /// The first instant at which it has expired, if armed.
    pub fn expires_at_ns(&self) -> Option<u64> {
        self.armed()
            .then(|| self.last_applied_ns + self.watchdog_ns + 1)
    }

    /// Armed, and no command applied for more than `W T` before `now_ns`.
    pub fn expired(&self, now_ns: u64) -> bool {
        self.armed() && now_ns.saturating_sub(self.last_applied_ns) > self.watchdog_ns
    }

    /// Tripped and not cleared yet (`WATCHDOG_TRIPPED`).
    pub fn tripped(&self) -> bool {
        self.tripped
    }

    /// Samples of the current (or last) hold stage.
    pub fn held_in_stage(&self) -> u64 {
        self.held
    }

    /// A command applied at `now_ns` with torque `tau`: feeds and arms the
    /// watchdog (a follow plant leaves it disarmed for a `no_deadline`
    /// sender), ends a hold stage and clears a trip. Returns whether a trip
    /// was cleared.
    pub fn applied(&mut self, now_ns: u64, tau: [f64; N], no_deadline: bool) -> bool {
        self.last_applied_ns = now_ns;
        self.fed_once = true;
        self.disarmed = no_deadline && self.honours_no_deadline;
        self.hold_torque = Some(tau);
        self.held = 0;
        std::mem::replace(&mut self.tripped, false)
    }

    /// A disabled command: the plant applies the safe torque already, so
    /// the watchdog disarms (a trip stays flagged until a command is
    /// applied).
    pub fn disabled(&mut self) {
        self.disarmed = true;
        self.hold_torque = None;
    }

    /// A refused command: nothing to hold any more, so silence trips at
    /// once; it does not feed the watchdog.
    pub fn refused(&mut self) {
        self.hold_torque = None;
    }

    /// What a sample at `now_ns` runs once [`Self::expired`]: the held
    /// torque while `now - t_a <= (W + H) T` and the last command judged
    /// was applied, then one [`Silence::Trip`], then [`Silence::Safe`].
    pub fn silence(&mut self, now_ns: u64) -> Silence<N> {
        if self.tripped {
            return Silence::Safe;
        }
        let silent_ns = now_ns.saturating_sub(self.last_applied_ns);
        if let Some(tau) = self.hold_torque {
            if silent_ns <= self.watchdog_ns.saturating_add(self.hold_ns) {
                self.held += 1;
                return Silence::Hold(tau);
            }
        }
        self.tripped = true;
        Silence::Trip
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::{OverLimit, SafeTorque};

    const MS: u64 = 1_000_000;

    fn watchdog(clocking: Clocking, w: u32, h: u32) -> Watchdog {
        Watchdog::new(&RuntimeSettings {
            clocking,
            period_ns: MS,
            torque_limit_nm: 50.0,
            over_limit: OverLimit::Reject,
            safe_torque: SafeTorque::Zero,
            safe_damping_nm_s: 0.0,
            watchdog_periods: w,
            hold_last_periods: h,
        })
    }

    /// Runs the plant's own ticks from expiry on as the follow clocking
    /// schedules them (absolute deadlines, whole missed periods skipped),
    /// with the process stalled for `stall_ms` after the tick `stall_at`
    /// (the tick then comes when it wakes). Returns the held samples, the
    /// tripping sample's time after `t_a` and the stall's end, ms.
    fn ticks_until_trip(w: u32, h: u32, stall_at: u64, stall_ms: u64) -> (u64, f64, f64) {
        use nncomp_core::rt::deadline::next_deadline_after;
        let t_a = 1_000 * MS;
        let ms_after = |t: u64| (t - t_a) as f64 / MS as f64;
        let mut dog = watchdog(Clocking::Follow, w, h);
        dog.applied(t_a, [1.0, -1.0], false);
        let mut deadline = dog.expires_at_ns().unwrap();
        let mut now = deadline;
        let mut stall_end = 0.0;
        for tick in 0.. {
            assert!(dog.expired(now));
            match dog.silence(now) {
                Silence::Hold(tau) => assert_eq!(tau, [1.0, -1.0]),
                Silence::Trip => return (dog.held_in_stage(), ms_after(now), stall_end),
                Silence::Safe => unreachable!("tripped without a Trip"),
            }
            deadline = next_deadline_after(deadline + MS, now, MS);
            now = if tick == stall_at {
                stall_end = ms_after(now + stall_ms * MS);
                deadline.max(now + stall_ms * MS)
            } else {
                deadline
            };
        }
        unreachable!()
    }

    #[test]
    fn the_hold_stage_runs_h_samples_then_trips_after_w_plus_h_periods() {
        let (held, trip_ms, _) = ticks_until_trip(3, 20, u64::MAX, 0);
        assert_eq!(held, 20);
        assert!(trip_ms > 23.0 && trip_ms <= 24.0, "trip at {trip_ms} ms");
    }

    /// Regression (issue 19, item 8): the hold counted 20 samples, so a
    /// skipped period moved the trip to 24.2 ms. In wall time the trip
    /// comes at most (W + H + 1) periods after the last applied command, or
    /// at the first sample after a stall that outlasts that.
    #[test]
    fn a_stall_during_the_hold_shortens_it_and_the_trip_stays_in_time() {
        for (stall_at, stall_ms) in [(0, 2), (4, 2), (9, 7), (18, 3), (17, 2), (2, 40)] {
            let (held, trip_ms, stall_end) = ticks_until_trip(3, 20, stall_at, stall_ms);
            let what = format!("stall of {stall_ms} ms after tick {stall_at}");
            assert!(held < 20, "{what}: held {held} samples");
            assert!(trip_ms > 23.0, "{what}: trip at {trip_ms} ms");
            assert!(
                trip_ms <= 24.0_f64.max(stall_end),
                "{what}: trip at {trip_ms} ms, stall until {stall_end} ms"
            );
        }
    }

    #[test]
    fn nothing_to_hold_trips_at_expiry() {
        let mut dog = watchdog(Clocking::Follow, 3, 20);
        dog.applied(0, [1.0; 2], false);
        dog.refused();
        assert_eq!(dog.silence(3 * MS + 1), Silence::Trip);
        assert_eq!(dog.silence(4 * MS), Silence::Safe);
        assert!(dog.tripped());
        // An applied command clears the trip and feeds it again.
        assert!(dog.applied(5 * MS, [0.0; 2], false));
        assert!(!dog.expired(8 * MS) && dog.expired(8 * MS + 1));
        // H = 0 trips at the watchdog time.
        let mut dog = watchdog(Clocking::Follow, 3, 0);
        dog.applied(0, [1.0; 2], false);
        assert_eq!(dog.silence(3 * MS + 1), Silence::Trip);
    }

    #[test]
    fn arming_follows_the_commands_and_the_no_deadline_flag() {
        let mut dog = watchdog(Clocking::Follow, 3, 20);
        assert!(!dog.armed(), "armed before any command");
        dog.applied(0, [0.0; 2], false);
        assert!(dog.armed());
        dog.disabled();
        assert!(!dog.armed() && !dog.expired(u64::MAX));
        // A lockstep controller's commands never arm a follow plant ...
        dog.applied(MS, [0.0; 2], true);
        assert!(!dog.armed() && !dog.expired(u64::MAX));
        // ... but do arm a free-run one, which keeps its own clock anyway.
        let mut free = watchdog(Clocking::FreeRun, 3, 20);
        free.applied(MS, [0.0; 2], true);
        assert!(free.armed());
        // Off is off.
        let mut off = watchdog(Clocking::Follow, 0, 20);
        off.applied(0, [0.0; 2], false);
        assert!(!off.armed() && !off.expired(u64::MAX));
    }
}
