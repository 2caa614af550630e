//! One control cycle on one joint state, the same in both modes, in four
//! steps (copper-rs's preprocess, process, postprocess; ros2_control's
//! read, update, write):
//!
//! 1. **measure**: the state's flags (the plant refused the last command,
//!    clipped its torque, had a bridge fault), the plausibility check, the
//!    state's age and the round trip;
//! 2. **law**: the desired values at the state's time and the control law,
//!    eqs. (24)-(41) ([`crate::control_law::ControlLaw::update`]);
//! 3. **publish**: the torque command; the execution time ends here;
//! 4. **account**: the tracking statistics, the telemetry sample, the
//!    counters and histograms, and the statistics log once per interval.
//!
//! Real-time safe: no allocation, no locks; the only I/O is the
//! transport's, and the log only on rare events (the NN freezes, the
//! contact phase changes) and once per `log_interval_s`.

use nncomp_core::rt::clock::{monotonic_ns, Clock};
use nncomp_core::wire::{
    command_flags, state_flags, telemetry_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
};

use super::{ControllerError, ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;
use crate::phases::{Phase, PhaseChange};
use crate::tracking::{Record, TelemetryIds};

/// What step 1 read from the state.
#[derive(Debug, Clone, Copy)]
struct Reading {
    /// The plant's stamp of the state to the controller's read of it, ns.
    age_ns: u64,
    /// The command's stamp to this read, if the state reports a command
    /// applied that no state reported before.
    round_trip_ns: Option<u64>,
}

/// What step 3 sent.
#[derive(Debug, Clone, Copy)]
struct Published {
    /// The command's sequence.
    sequence: u64,
    /// The command carried `NN_ACTIVE`.
    nn_active: bool,
    /// The loop's clock after the publication, ns.
    published_ns: u64,
}

/// The loop's clock through one cycle, ns.
#[derive(Debug, Clone, Copy)]
struct Times {
    /// The cycle's start (its deadline's release in real time).
    release_ns: u64,
    /// Release minus deadline; `None` in lockstep.
    lateness_ns: Option<u64>,
    /// The state in hand.
    in_hand_ns: u64,
    /// The torque computed.
    computed_ns: u64,
}

/// What `state` says of a command of this controller (numbered from
/// `first_sent`) not answered before (above `answered`): `Some(true)` if
/// the plant refused it and applied its safe torque instead, `Some(false)`
/// if it processed it, `None` if the state answers nothing new (a
/// republication, or another controller's command).
fn answer(state: &JointState, first_sent: u64, answered: u64) -> Option<bool> {
    let seq = state.last_command_sequence;
    (seq >= first_sent && seq > answered).then(|| state.has(state_flags::COMMAND_REJECTED))
}

/// The flags of a cycle's command: ENABLE, or only `KEEP_PAIRED` once the
/// contact is released (`on_loss = "safe"`: the plant's safe torque from a
/// controller still in charge); the mode's `deadline_flag`; `NN_ACTIVE`.
fn command_flags_for(phase: Phase, deadline_flag: u16, nn_active: bool) -> u16 {
    let enable = if phase == Phase::Released {
        command_flags::KEEP_PAIRED
    } else {
        command_flags::ENABLE
    };
    enable
        | deadline_flag
        | if nn_active {
            command_flags::NN_ACTIVE
        } else {
            0
        }
}

/// The flags of a cycle's telemetry sample.
fn telemetry_flags_for(nn_active: bool, nn_frozen: bool, missed: bool) -> u16 {
    let mut flags = 0;
    if nn_active {
        flags |= telemetry_flags::NN_ACTIVE;
    }
    if nn_frozen {
        flags |= telemetry_flags::NN_FROZEN;
    }
    if missed {
        flags |= telemetry_flags::DEADLINE_MISSED;
    }
    flags
}

/// Whether a cycle released `lateness_ns` late (`None`: lockstep, no
/// deadline) that ran `execution_ns` to its publication is over
/// `budget_ns`. The schedule counts the miss once the cycle is over; the
/// telemetry flags it from here.
fn deadline_missed(lateness_ns: Option<u64>, execution_ns: u64, budget_ns: u64) -> bool {
    lateness_ns.is_some_and(|l| l + execution_ns > budget_ns)
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// One control cycle from `state` (see the module docs), started at
    /// `release_ns`. `lateness` is `None` in lockstep, where there is no
    /// deadline.
    pub(super) fn cycle(
        &mut self,
        state: &JointState,
        release_ns: u64,
        lateness: Option<u64>,
    ) -> Result<(), ControllerError> {
        let in_hand_ns = self.clock.now_ns();
        let read_ns = monotonic_ns();
        let Some(reading) = self.measure(state, read_ns)? else {
            return Ok(());
        };
        // The law, the telemetry and the statistics see the controller's
        // time: the plant's, less the time of the first state used.
        let state = &JointState {
            time_s: state.time_s - self.time_origin_s,
            ..*state
        };
        let computed = self.compute(state)?;
        let times = Times {
            release_ns,
            lateness_ns: lateness,
            in_hand_ns,
            computed_ns: self.clock.now_ns(),
        };
        let published = self.publish(state, &computed)?;
        self.account(state, &reading, &computed, &published, &times)
    }

    /// Step 1: takes in the state's flags and checks it; `None` when it is
    /// not plausible (then the safe command went out instead).
    fn measure(
        &mut self,
        state: &JointState,
        read_ns: u64,
    ) -> Result<Option<Reading>, ControllerError> {
        self.last_state_sequence = Some(state.sequence);
        if let Some(refused) = answer(state, self.first_command_sequence, self.last_answered) {
            self.last_answered = state.last_command_sequence;
            if refused {
                // The plant refused a command and applied its safe torque.
                self.note_refusal()?;
            } else {
                self.refused_in_row = 0;
            }
        }
        // The plant clipped the last torque: hold the force integral
        // (anti-windup, when the law's shaping is on).
        self.law
            .note_saturated(state.has(state_flags::TORQUE_SATURATED));
        if state.has(state_flags::BRIDGE_ERROR) {
            // The plant's bridge had a transient fault before this state.
            self.counters.plant_bridge_faults += 1;
        }
        if let Some(why) = self.settings.plausibility.check(
            self.law.constraint_m(state),
            &state.dq_rad_s[..L::JOINTS as usize],
            state.time_s,
            self.last_used_time_s,
        ) {
            self.reject_implausible(why)?;
            return Ok(None);
        }
        self.implausible_in_row = 0;
        self.last_used_time_s = Some(state.time_s);
        Ok(Some(Reading {
            age_ns: read_ns.saturating_sub(state.stamp_ns),
            round_trip_ns: self
                .round_trips
                .measure(state.last_command_sequence, read_ns),
        }))
    }

    /// Step 2: the measurement of `state`, the desired values at its time
    /// and the law, eqs. (24)-(41).
    fn compute(&mut self, state: &JointState) -> Result<Record, ControllerError> {
        self.last_used_state = Some(*state);
        Ok(self.law.step(state, state.time_s)?)
    }

    /// Step 3: the torque command `out.u` in answer to `state`.
    fn publish(&mut self, state: &JointState, out: &Record) -> Result<Published, ControllerError> {
        self.command_sequence += 1;
        let stamp_ns = monotonic_ns();
        let nn_active = self.law.has_nn() && self.law.nn_frozen().is_none();
        self.report_law_events(state.time_s);
        let command = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: command_flags_for(
                Phase::from_wire(out.phase).unwrap_or(Phase::Contact),
                self.deadline_flag,
                nn_active,
            ),
            sequence: self.command_sequence,
            state_sequence: state.sequence,
            stamp_ns,
            joint_count: L::JOINTS,
            reserved: 0,
            torque_nm: out.u,
        };
        self.ports.publish(&command)?;
        let published_ns = self.clock.now_ns();
        self.last_torque_nm = out.u[..L::JOINTS as usize]
            .iter()
            .fold(0.0, |m, u| m.max(u.abs()));
        self.round_trips.remember(command.sequence, stamp_ns);
        Ok(Published {
            sequence: command.sequence,
            nn_active,
            published_ns,
        })
    }

    /// Step 4: tracking statistics, telemetry, counters, histograms, and
    /// the statistics log when its interval is over.
    fn account(
        &mut self,
        state: &JointState,
        reading: &Reading,
        computed: &Record,
        published: &Published,
        times: &Times,
    ) -> Result<(), ControllerError> {
        let lateness_ns = times.lateness_ns.unwrap_or(0);
        let execution = published.published_ns.saturating_sub(times.release_ns);
        self.tracker.add_record(computed);
        let missed = deadline_missed(times.lateness_ns, execution, self.settings.budget_ns);
        let flags =
            telemetry_flags_for(published.nn_active, self.law.nn_frozen().is_some(), missed);
        // The sample's time and phase are the state's and the law's.
        let telemetry = computed.telemetry(&TelemetryIds {
            flags,
            command_sequence: published.sequence,
            state_sequence: state.sequence,
            stamp_ns: monotonic_ns(),
            nn_weight_norm: self.law.nn_weight_norm(),
            wake_lateness_ns: lateness_ns,
            execution_ns: execution,
            contacts_lost: self.law.contacts_lost(),
        });
        self.ports.publish_telemetry(&telemetry)?;
        self.counters.cycles += 1;
        let (age, published_ns) = (reading.age_ns, published.published_ns);
        self.histograms.record(|h| {
            if times.lateness_ns.is_some() {
                h.wake_lateness.record_ns(lateness_ns);
            }
            h.execution.record_ns(execution);
            h.state_age.record_ns(age);
            h.phase_receive
                .record_ns(times.in_hand_ns.saturating_sub(times.release_ns));
            h.phase_law
                .record_ns(times.computed_ns.saturating_sub(times.in_hand_ns));
            h.phase_publish
                .record_ns(published_ns.saturating_sub(times.computed_ns));
        });
        if let Some(rt) = reading.round_trip_ns {
            self.histograms.record(|h| h.round_trip.record_ns(rt));
        }
        // Still inside the cycle: in real time the log event (tens of us)
        // counts against this cycle's deadline, as it always has.
        if self.log_due.due(self.clock.now_ns()) {
            self.log_window(false);
        }
        Ok(())
    }

    /// Counts a refused command; warns at once about the first, then at
    /// most once a second with the count since the last warning; stops the
    /// run after `refusals_to_fault` in a row. Real-time safe but for the
    /// rare warning (formatted only when it is logged).
    fn note_refusal(&mut self) -> Result<(), ControllerError> {
        self.counters.commands_refused += 1;
        self.refused_in_row += 1;
        self.refusals_unreported += 1;
        if self.refused_in_row >= self.settings.refusals_to_fault {
            return Err(ControllerError::Refused {
                count: self.refused_in_row,
                total: self.counters.commands_refused,
                last_torque_nm: self.last_torque_nm,
                limit_nm: self.settings.torque_limit_nm,
            });
        }
        if self.refusal_warning.due(self.clock.now_ns()) {
            tracing::warn!(
                target: LOG_TARGET,
                refused = self.refusals_unreported,
                total_refused = self.counters.commands_refused,
                in_row = self.refused_in_row,
                last_torque_nm = self.last_torque_nm,
                torque_limit_nm = self.settings.torque_limit_nm,
                refusals_to_fault = self.settings.refusals_to_fault,
                "the plant refused commands (COMMAND_REJECTED) and applied its safe torque; \
                 this warning folds in every refusal since the last one"
            );
            self.refusals_unreported = 0;
        }
        Ok(())
    }

    /// Logs what the law reports once: the NN's freeze (a warning, the
    /// first time) and a change of contact phase, at the state's time
    /// `t_s`.
    fn report_law_events(&mut self, t_s: f64) {
        if let (Some(reason), false) = (self.law.nn_frozen(), self.nn_freeze_reported) {
            self.nn_freeze_reported = true;
            tracing::warn!(
                target: LOG_TARGET,
                reason = ?reason,
                weight_norm = self.law.nn_weight_norm(),
                t_s = t_s,
                "NN frozen: its output is zero from now on; the model-based law goes on"
            );
        }
        if let Some(change) = self.law.take_phase_change() {
            log_phase_change(&change);
        }
    }
}

/// Says a change of contact phase in the log: a lost contact as a warning,
/// the rest as information.
fn log_phase_change(change: &PhaseChange) {
    let (from, to) = (change.from, change.to);
    match (from, to) {
        (Phase::Transfer | Phase::Contact, Phase::Approach | Phase::Released) => {
            tracing::warn!(
                target: LOG_TARGET,
                from = ?from,
                to = ?to,
                t_s = change.t_s,
                force_n = change.force_n,
                "contact lost"
            )
        }
        _ => tracing::info!(
            target: LOG_TARGET,
            from = ?from,
            to = ?to,
            t_s = change.t_s,
            force_n = change.force_n,
            "contact phase"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_loop::JOINT_COUNT;
    use nncomp_core::wire::padded;

    fn state(flags: u16, last_command_sequence: u64) -> JointState {
        JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence: 12,
            last_command_sequence,
            stamp_ns: 0,
            time_s: 0.25,
            joint_count: JOINT_COUNT,
            reserved: 0,
            q_rad: padded([1.5, -0.5]),
            dq_rad_s: padded([0.125, 2.0]),
            contact_force_n: 9.75,
            wrench: [0.0; 6],
        }
    }

    #[test]
    fn each_command_of_ours_is_answered_once_refused_or_not() {
        use state_flags::{COMMAND_REJECTED, TORQUE_SATURATED};
        // Our commands are numbered from 5; 6 was answered before.
        assert_eq!(answer(&state(COMMAND_REJECTED, 7), 5, 6), Some(true));
        assert_eq!(answer(&state(TORQUE_SATURATED, 7), 5, 6), Some(false));
        assert_eq!(answer(&state(0, 7), 5, 6), Some(false));
        // A republication of an answer already counted.
        assert_eq!(answer(&state(COMMAND_REJECTED, 6), 5, 6), None);
        // Another controller's command (below our first).
        assert_eq!(answer(&state(COMMAND_REJECTED, 4), 5, 0), None);
        assert_eq!(answer(&state(COMMAND_REJECTED, 5), 5, 0), Some(true));
    }

    #[test]
    fn a_command_enables_until_the_contact_is_released() {
        use command_flags::{ENABLE, KEEP_PAIRED, NN_ACTIVE, NO_DEADLINE};
        for phase in [Phase::Approach, Phase::Transfer, Phase::Contact] {
            assert_eq!(command_flags_for(phase, 0, false), ENABLE, "{phase:?}");
        }
        assert_eq!(command_flags_for(Phase::Released, 0, false), KEEP_PAIRED);
        assert_eq!(
            command_flags_for(Phase::Contact, NO_DEADLINE, true),
            ENABLE | NO_DEADLINE | NN_ACTIVE
        );
        assert_eq!(
            command_flags_for(Phase::Released, NO_DEADLINE, true),
            KEEP_PAIRED | NO_DEADLINE | NN_ACTIVE
        );
    }

    #[test]
    fn each_telemetry_flag_has_its_own_cause() {
        use telemetry_flags::{DEADLINE_MISSED, NN_ACTIVE, NN_FROZEN};
        assert_eq!(telemetry_flags_for(false, false, false), 0);
        assert_eq!(telemetry_flags_for(true, false, false), NN_ACTIVE);
        assert_eq!(telemetry_flags_for(false, true, false), NN_FROZEN);
        assert_eq!(telemetry_flags_for(false, false, true), DEADLINE_MISSED);
        assert_eq!(
            telemetry_flags_for(true, true, true),
            NN_ACTIVE | NN_FROZEN | DEADLINE_MISSED
        );
    }

    #[test]
    fn a_deadline_is_missed_by_lateness_plus_execution_over_the_budget() {
        const US: u64 = 1_000;
        assert!(!deadline_missed(Some(300 * US), 700 * US, 1_000 * US));
        assert!(deadline_missed(Some(300 * US), 700 * US + 1, 1_000 * US));
        // Lateness alone, or execution alone, can miss it.
        assert!(deadline_missed(Some(1_001 * US), 0, 1_000 * US));
        assert!(deadline_missed(Some(0), 1_001 * US, 1_000 * US));
        // Lockstep has no deadline to miss, however long the cycle.
        assert!(!deadline_missed(None, 5_000 * US, 1_000 * US));
    }
}
