//! Who owns the clock: docs/CONTRACT.md, "Plant, follow clocking" and
//! "Plant, free-run clocking", and "Events and waiting" for how the plant
//! waits.
//!
//! - **follow** (default): one sample per command received, so the
//!   controller's clock is the only clock. While no command arrives the
//!   plant stands still and republishes its state every
//!   [`REPUBLISH_INTERVAL_NS`]; once the watchdog has expired the runtime
//!   takes over the clock at the sample period (the hold stage, then the
//!   safe torque) until commands resume.
//! - **free-run**: the runtime keeps its own clock at the sample period on
//!   absolute deadlines and writes the torque of the last verdict, as
//!   hardware with its own bus clock does; the watchdog replaces it with
//!   the held, then the safe torque when commands stop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nncomp_core::rt::clock::{monotonic_ns, poll_until, Clock, MonotonicClock, SPIN_NS};
use nncomp_core::rt::deadline::next_deadline_after;

use super::{PlantRuntime, RuntimeError, Torque};
use crate::bridge::Bridge;

/// A follow-mode plant that has nothing to do republishes its state this
/// often, so that a controller that subscribed late still gets it.
pub const REPUBLISH_INTERVAL_NS: u64 = 10_000_000;

/// Bounds of one blocking wait on `command_ready`, ns: iceoryx2's timed
/// wait misbehaves below a microsecond, and a wait never outlasts one
/// republication interval.
const EVENT_WAIT_NS: (u64, u64) = (1_000, REPUBLISH_INTERVAL_NS);

impl<B: Bridge<N>, const N: usize> PlantRuntime<B, N> {
    pub(super) fn run_follow(&mut self, stop: &AtomicBool) -> Result<(), RuntimeError> {
        let clock = MonotonicClock;
        let period = self.settings.period_ns;
        let mut last_publish_ns = clock.now_ns();
        let mut next_own_tick_ns = 0;
        let mut own_clock = false;
        while !stop.load(Ordering::Relaxed) {
            if let Some(torque) = self.after_liveness_answer(clock.now_ns()) {
                self.sample(torque)?;
                last_publish_ns = clock.now_ns();
                continue;
            }
            if let Some((cmd, origin)) = self.ports.receive_with_origin()? {
                // A foreign command is not answered and takes no sample.
                if let Some(torque) = self.judge(&cmd, origin, clock.now_ns()) {
                    self.sample(torque)?;
                    last_publish_ns = clock.now_ns();
                }
                continue;
            }
            let now = clock.now_ns();
            if self.watchdog.expired(now) {
                // The controller is late or gone: take over the clock, on
                // absolute deadlines, with the hold stage's torque, then
                // the safe torque, until commands resume.
                if !own_clock {
                    own_clock = true;
                    next_own_tick_ns = now;
                }
                if now >= next_own_tick_ns {
                    let torque = self.silence_torque(now);
                    self.sample(torque)?;
                    last_publish_ns = now;
                    next_own_tick_ns = next_deadline_after(next_own_tick_ns + period, now, period);
                }
                self.wait_for_command(0, next_own_tick_ns)?;
                continue;
            }
            own_clock = false;
            if now.saturating_sub(last_publish_ns) >= REPUBLISH_INTERVAL_NS {
                self.publish()?;
                last_publish_ns = now;
            }
            // Until a command arrives, the watchdog could expire, or the
            // state is due for republication, whichever comes first.
            let expiry = self.watchdog.expires_at_ns().unwrap_or(u64::MAX);
            let until = expiry.min(last_publish_ns + REPUBLISH_INTERVAL_NS);
            self.wait_for_command(SPIN_NS, until)?;
        }
        Ok(())
    }

    /// Waits for a command until `deadline_ns`: spins for `spin_ns`; then,
    /// while the watchdog is armed, polls in short `clock_nanosleep` steps
    /// (its deadline must hold to a fraction of a period, and iceoryx2's
    /// timed waits are coarse); otherwise blocks on the controller's
    /// `command_ready` event, which wakes it as soon as a command is sent.
    fn wait_for_command(&self, spin_ns: u64, deadline_ns: u64) -> Result<(), RuntimeError> {
        let mut failure = None;
        let mut ready = || match self.ports.has_command() {
            Ok(ready) => ready,
            Err(e) => {
                failure = Some(e);
                true
            }
        };
        let spin_until = monotonic_ns().saturating_add(spin_ns).min(deadline_ns);
        if poll_until(spin_ns, spin_until, &mut ready) {
            return failure.map_or(Ok(()), |e| Err(e.into()));
        }
        if self.watchdog.armed() {
            poll_until(0, deadline_ns, &mut ready);
            return failure.map_or(Ok(()), |e| Err(e.into()));
        }
        let left = deadline_ns.saturating_sub(monotonic_ns());
        self.ports.wait_for_command(Duration::from_nanos(
            left.clamp(EVENT_WAIT_NS.0, EVENT_WAIT_NS.1),
        ))?;
        Ok(())
    }

    pub(super) fn run_free<C: Clock>(
        &mut self,
        stop: &AtomicBool,
        clock: &C,
    ) -> Result<(), RuntimeError> {
        let period = self.settings.period_ns;
        let mut deadline = clock.now_ns() + period;
        while !stop.load(Ordering::Relaxed) {
            clock.sleep_until_ns(deadline);
            let now = clock.now_ns();
            if let Some(torque) = self.after_liveness_answer(now) {
                self.held = torque;
            }
            while let Some((cmd, origin)) = self.ports.receive_with_origin()? {
                if let Some(torque) = self.judge(&cmd, origin, now) {
                    self.held = torque;
                }
            }
            let torque = if self.safe_next {
                Torque::Safe
            } else if self.watchdog.expired(now) {
                self.silence_torque(now)
            } else {
                self.held
            };
            self.safe_next = false;
            self.free_run_sample(torque)?;
            deadline = next_deadline_after(deadline + period, now, period);
        }
        Ok(())
    }
}
