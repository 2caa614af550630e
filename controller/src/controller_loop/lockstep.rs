//! Lockstep: no timer. Each cycle waits for the state that answers the
//! previous command ([`answers`]), so the pair computes exactly what
//! `nncomp sim` computes. Waiting polls for [`SPIN_NS`], then blocks on the
//! plant's `state_ready` event for up to 1 ms at a time; it never spins
//! under SCHED_FIFO for longer than that. The same wait serves the real
//! time loop's first state and a lost plant's return.
//!
//! Every command carries `NO_DEADLINE`, so the plant must not step on its
//! own clock; one that does anyway (an older or a free-run plant) is
//! counted and warned about ([`own_clock_samples`]).

use std::sync::atomic::{AtomicBool, Ordering};

use nncomp_core::rt::clock::{monotonic_ns, poll_until, Clock, SPIN_NS};
use nncomp_core::wire::{state_flags, JointState};

use super::supervision::Silence;
use super::{ControllerError, ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;

/// How the wait for the plant ended.
// A joint state by value (232 bytes): boxing it would allocate per cycle.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Wait {
    /// The state to run the next cycle on.
    Answer(JointState),
    /// The stop flag was set.
    Stopped,
    /// The plant was silent for longer than `lockstep_timeout_ns`.
    Silent(Silence),
}

/// Whether `state` answers command `command_sequence`, the last one sent:
/// the plant processed it (or a later one).
pub(super) fn answers(state: &JointState, command_sequence: u64) -> bool {
    state.last_command_sequence >= command_sequence
}

/// Samples the plant ran on its own clock between the state used before
/// (sequence `previous`) and `state`: the jump of its `sequence` beyond
/// one, and at least one if `state` was held or tripped (the plant's
/// watchdog took the clock). 0: the plant followed.
pub(super) fn own_clock_samples(previous: Option<u64>, state: &JointState) -> u64 {
    let jumped = previous.map_or(0, |p| state.sequence.saturating_sub(p + 1));
    let took_clock = state.has(state_flags::TORQUE_HELD | state_flags::WATCHDOG_TRIPPED);
    if jumped == 0 && !took_clock {
        0
    } else {
        jumped.max(1)
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    pub(super) fn run_lockstep(
        &mut self,
        stop: &AtomicBool,
        until: u64,
    ) -> Result<(), ControllerError> {
        while self.counters.cycles < until && !stop.load(Ordering::Relaxed) {
            let previous = self.last_state_sequence;
            let Some(state) = self.answer_or_lost(stop)? else {
                return Ok(());
            };
            let start = self.clock.now_ns();
            self.note_own_clock(previous, &state, start);
            self.cycle(&state, start, None)?;
        }
        Ok(())
    }

    /// [`Self::wait_for_answer`], and when the plant is lost meanwhile, what
    /// the `on_plant_lost` policy makes of it; `None` when stopped.
    pub(super) fn answer_or_lost(
        &mut self,
        stop: &AtomicBool,
    ) -> Result<Option<JointState>, ControllerError> {
        let since = self.clock.now_ns();
        match self.wait_for_answer(since, stop)? {
            Wait::Answer(state) => Ok(Some(state)),
            Wait::Stopped => Ok(None),
            Wait::Silent(why) => self.plant_lost(why, stop),
        }
    }

    /// The newest state that answers the last command (any state before the
    /// first command), waiting for it since `since_ns`.
    pub(super) fn wait_for_answer(
        &mut self,
        since_ns: u64,
        stop: &AtomicBool,
    ) -> Result<Wait, ControllerError> {
        loop {
            if let Some(state) = self.newest_state()? {
                if self.awaiting_first_state || answers(&state, self.command_sequence) {
                    if self.awaiting_first_state {
                        // The law's time starts at the first state used,
                        // whatever the plant's clock reads (a free-run
                        // plant started early): no jump in the desired
                        // motion. A plant started with the controller
                        // reads 0 here, and nothing changes.
                        self.time_origin_s = state.time_s;
                    }
                    self.awaiting_first_state = false;
                    return Ok(Wait::Answer(state));
                }
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(Wait::Stopped);
            }
            let waited = self.clock.now_ns().saturating_sub(since_ns);
            if let Some(why) = Silence::after_wait(
                waited,
                self.settings.lockstep_timeout_ns,
                self.awaiting_first_state,
                self.command_sequence,
            ) {
                if why.is_loss() {
                    self.counters.plant_lost_events += 1;
                }
                return Ok(Wait::Silent(why));
            }
            // Spin first; then block on the plant's `state_ready` event (it
            // wakes at once on a publication) for up to 1 ms, and look again
            // at the stop flag and the timeout.
            let spin = SPIN_NS.saturating_sub(waited);
            let mut failure = None;
            let ready = poll_until(spin, monotonic_ns() + spin, || {
                match self.ports.has_state() {
                    Ok(ready) => ready,
                    Err(e) => {
                        failure = Some(e);
                        true
                    }
                }
            });
            if let Some(e) = failure {
                return Err(e.into());
            }
            if !ready {
                self.ports
                    .wait_for_state(std::time::Duration::from_millis(1))?;
            }
        }
    }

    /// Counts and reports the samples the plant ran on its own between the
    /// state used before (`previous`) and `state` ([`own_clock_samples`]):
    /// the plant took the clock, so the run is no longer deterministic.
    /// Warns at most once a second. Allocation-free.
    fn note_own_clock(&mut self, previous: Option<u64>, state: &JointState, now_ns: u64) {
        let samples = own_clock_samples(previous, state);
        if samples == 0 {
            return;
        }
        self.counters.plant_own_clock_samples += samples;
        if self.own_clock_warning.due(now_ns) {
            tracing::warn!(
                target: LOG_TARGET,
                state_sequence = state.sequence,
                samples = self.counters.plant_own_clock_samples,
                "the plant stepped on its own clock between two lockstep cycles: this run is \
                 not deterministic (a plant that ignores NO_DEADLINE, or a free-run plant)"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(sequence: u64, last_command_sequence: u64, flags: u16) -> JointState {
        super::super::fixtures::joint_state(sequence, last_command_sequence, flags)
    }

    #[test]
    fn a_state_answers_the_last_command_or_a_later_one() {
        assert!(!answers(&state(5, 99, 0), 100), "the command before");
        assert!(answers(&state(5, 100, 0), 100));
        assert!(answers(&state(5, 101, 0), 100));
    }

    #[test]
    fn a_plant_that_follows_runs_nothing_on_its_own() {
        assert_eq!(own_clock_samples(None, &state(0, 0, 0)), 0);
        assert_eq!(own_clock_samples(Some(4), &state(5, 0, 0)), 0);
        // Republished (the same sequence again) is not a step either.
        assert_eq!(own_clock_samples(Some(5), &state(5, 0, 0)), 0);
        // Flags that do not mean the plant took the clock.
        let other = state_flags::IN_CONTACT | state_flags::COMMAND_REJECTED;
        assert_eq!(own_clock_samples(Some(4), &state(5, 0, other)), 0);
    }

    #[test]
    fn a_jump_or_a_held_or_tripped_state_counts_its_samples() {
        // Two samples between 4 and 7.
        assert_eq!(own_clock_samples(Some(4), &state(7, 0, 0)), 2);
        let held = state(5, 0, state_flags::TORQUE_HELD);
        assert_eq!(own_clock_samples(Some(4), &held), 1, "held: at least one");
        let tripped = state(9, 0, state_flags::WATCHDOG_TRIPPED);
        assert_eq!(own_clock_samples(Some(4), &tripped), 4, "the jump counts");
        // The first state: no jump to measure, but the flag counts.
        assert_eq!(own_clock_samples(None, &held), 1);
        assert_eq!(own_clock_samples(None, &state(9, 0, 0)), 0);
    }
}
