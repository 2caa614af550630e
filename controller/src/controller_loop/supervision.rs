//! Supervision: what the loop does when the plant goes silent or sends
//! states it cannot use, and the safe command it falls back on.
//!
//! - **the plant lost**: a lockstep wait longer than
//!   `controller.lockstep_timeout_s`, or `lost_after` stale cycles in a row
//!   in real time ([`Silence`]). The loop commands the safe torque, then
//!   exits or waits for a plant to publish again (`controller.on_plant_lost`);
//!   a returning plant pairs afresh and the law starts again
//!   (`controller.on_plant_return`). Not real-time: the loop has stopped.
//! - **implausible states**: not used; the cycle commands the safe torque
//!   instead, and `implausible_states_to_fault` in a row stop the run.
//! - **the safe command**: a disabled command (no ENABLE), with
//!   `KEEP_PAIRED` while the controller stays in charge, without it as the
//!   sign-off.

use std::fmt;
use std::sync::atomic::AtomicBool;

use nncomp_core::rt::clock::{monotonic_ns, Clock};
use nncomp_core::transport::peer_alive;
use nncomp_core::wire::{
    command_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION, MAX_JOINTS,
};

use super::lockstep::Wait;
use super::{ControllerError, ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;
use crate::plausibility::Implausible;
use crate::settings::{OnPlantLost, OnPlantReturn};

/// Why the plant counts as lost (its `Display` is the log's `reason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Silence {
    /// No state at all within the timeout, waiting for the first one.
    NoFirstState {
        /// How long the loop waited, ns.
        waited_ns: u64,
    },
    /// No answer to the last command within the timeout (lockstep).
    NoAnswer {
        /// The command.
        command: u64,
        /// How long the loop waited, ns.
        waited_ns: u64,
    },
    /// No new state for this many cycles in a row (real time).
    Stale {
        /// Stale cycles in a row.
        cycles: u32,
    },
}

impl Silence {
    /// What a wait of `waited_ns` means with timeout `timeout_ns`: `None`
    /// up to the timeout itself, then lost; `first_state` while any state
    /// will do (at the start, or after a loss), else waiting for the
    /// answer to command `command`.
    pub(super) fn after_wait(
        waited_ns: u64,
        timeout_ns: u64,
        first_state: bool,
        command: u64,
    ) -> Option<Self> {
        if waited_ns <= timeout_ns {
            None
        } else if first_state {
            Some(Self::NoFirstState { waited_ns })
        } else {
            Some(Self::NoAnswer { command, waited_ns })
        }
    }

    /// Whether this counts in `plant_lost_events`: a plant that never
    /// answered (yet) was not lost.
    pub(super) fn is_loss(&self) -> bool {
        !matches!(self, Self::NoFirstState { .. })
    }
}

impl fmt::Display for Silence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = |ns: u64| ns as f64 / 1e9;
        match *self {
            Self::NoFirstState { waited_ns } => {
                write!(f, "no joint state within {:.1} s", s(waited_ns))
            }
            Self::NoAnswer { command, waited_ns } => write!(
                f,
                "no answer to command {command} within {:.1} s",
                s(waited_ns)
            ),
            Self::Stale { cycles } => write!(f, "no new joint state for {cycles} cycles"),
        }
    }
}

/// How the log names the lost plant's process, alive or gone.
fn process_words(alive: bool) -> &'static str {
    if alive {
        "its process is alive"
    } else {
        "its process is gone"
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// The plant is lost: command the safe torque, then exit (returns the
    /// error) or wait for a plant to publish again (returns its first state;
    /// `None` if stopped meanwhile). Not real-time: the loop has stopped.
    pub(super) fn plant_lost(
        &mut self,
        why: Silence,
        stop: &AtomicBool,
    ) -> Result<Option<JointState>, ControllerError> {
        self.command_safe();
        let alive = peer_alive(self.ports.node(), "plant", self.ports.instance());
        let process = process_words(alive);
        if self.settings.on_plant_lost == OnPlantLost::Exit {
            tracing::error!(
                target: LOG_TARGET,
                reason = %why,
                "plant lost ({process}): safe torque commanded, exiting"
            );
            let refused = self.joint_count_refusal.map_or(String::new(), |e| {
                format!(
                    "; {} joint states refused, the last for {e}",
                    self.counters.states_rejected_joint_count
                )
            });
            return Err(ControllerError::PlantLost(format!(
                "{why}; {process}{refused}"
            )));
        }
        tracing::warn!(
            target: LOG_TARGET,
            reason = %why,
            "plant lost ({process}): safe torque commanded, waiting for it"
        );
        self.awaiting_first_state = true;
        // A returning (or new) plant pairs afresh, and its time starts
        // again from 0.
        self.plant = None;
        self.last_used_time_s = None;
        self.implausible_in_row = 0;
        self.last_state_sequence = None;
        loop {
            let since = self.clock.now_ns();
            match self.wait_for_answer(since, stop)? {
                Wait::Answer(state) => {
                    let keep = self.settings.on_plant_return == OnPlantReturn::KeepWeights;
                    self.law.reset(keep);
                    tracing::info!(
                        target: LOG_TARGET,
                        state_sequence = state.sequence,
                        nn_weights_kept = keep,
                        "plant back: the law starts afresh"
                    );
                    return Ok(Some(state));
                }
                Wait::Stopped => return Ok(None),
                Wait::Silent(_) => continue,
            }
        }
    }

    /// A state that is not plausible is not used: the cycle commands the
    /// safe torque instead (a disabled command, which the plant answers so
    /// that a lockstep run goes on), counts it, and stops the run after
    /// `implausible_states_to_fault` in a row. Allocation-free.
    pub(super) fn reject_implausible(&mut self, why: Implausible) -> Result<(), ControllerError> {
        self.counters.states_rejected_implausible += 1;
        self.implausible_in_row += 1;
        if self.implausible_in_row >= self.settings.implausible_states_to_fault {
            return Err(ControllerError::Implausible {
                count: self.implausible_in_row,
                why,
            });
        }
        // The safe torque for this cycle; the controller stays paired.
        self.publish_disabled(command_flags::KEEP_PAIRED | self.deadline_flag);
        self.counters.cycles += 1;
        Ok(())
    }

    /// The sign-off: a disabled command without `KEEP_PAIRED`, after which
    /// the plant applies its safe torque and may pair with another
    /// controller.
    pub(super) fn command_safe(&mut self) {
        self.publish_disabled(0);
    }

    /// Publishes one command with `flags` and without ENABLE: the plant
    /// applies its safe torque.
    fn publish_disabled(&mut self, flags: u16) {
        self.command_sequence += 1;
        let command = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence: self.command_sequence,
            state_sequence: self.last_state_sequence.unwrap_or(0),
            stamp_ns: monotonic_ns(),
            joint_count: L::JOINTS,
            reserved: 0,
            torque_nm: [0.0; MAX_JOINTS],
        };
        if let Err(e) = self.ports.publish(&command) {
            tracing::error!(
                target: LOG_TARGET,
                error = %e,
                "could not publish the final safe command"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_wait_up_to_the_timeout_is_not_a_loss() {
        assert_eq!(Silence::after_wait(0, 2 * S, false, 7), None);
        assert_eq!(Silence::after_wait(2 * S, 2 * S, false, 7), None);
        assert_eq!(
            Silence::after_wait(2 * S + 1, 2 * S, false, 7),
            Some(Silence::NoAnswer {
                command: 7,
                waited_ns: 2 * S + 1
            })
        );
        assert_eq!(
            Silence::after_wait(2 * S + 1, 2 * S, true, 7),
            Some(Silence::NoFirstState {
                waited_ns: 2 * S + 1
            })
        );
    }

    #[test]
    fn only_a_plant_that_answered_before_is_counted_lost() {
        assert!(!Silence::NoFirstState { waited_ns: 3 * S }.is_loss());
        assert!(Silence::NoAnswer {
            command: 1,
            waited_ns: 3 * S
        }
        .is_loss());
        assert!(Silence::Stale { cycles: 50 }.is_loss());
    }

    #[test]
    fn the_reasons_read_as_the_log_has_always_said_them() {
        assert_eq!(
            Silence::NoFirstState {
                waited_ns: 2_049_999_999
            }
            .to_string(),
            "no joint state within 2.0 s"
        );
        assert_eq!(
            Silence::NoAnswer {
                command: 1_234_567_890_123,
                waited_ns: 5_260_000_000
            }
            .to_string(),
            "no answer to command 1234567890123 within 5.3 s"
        );
        assert_eq!(
            Silence::Stale { cycles: 50 }.to_string(),
            "no new joint state for 50 cycles"
        );
        assert_eq!(process_words(true), "its process is alive");
        assert_eq!(process_words(false), "its process is gone");
    }
}
