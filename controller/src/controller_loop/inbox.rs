//! Intake and pairing: drains the joint-state subscriber and keeps the
//! newest state worth a cycle (docs/CONTRACT.md, "Pairing"). Each state is
//! judged by [`classify`], a pure function of the state, its publisher and
//! what the loop has used before, so that the order of the checks is
//! written once and tested as a table: the wrong layout, the wrong joint
//! count, a foreign publisher, a faulted plant, an old state, a new one. The first state
//! used pairs the controller with its publisher.

use nncomp_core::rt::clock::Clock;
use nncomp_core::transport::Origin;
use nncomp_core::wire::{check_joint_count, state_flags, Checked, JointState};

use super::{ControllerError, ControllerLoop, LOG_TARGET};
use crate::cycle_law::CycleLaw;

/// What the intake makes of one joint state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Intake {
    /// Wrong magic or layout version: counted, not used.
    WrongLayout,
    /// The right layout for another number of joints than the controller's:
    /// counted, warned about, not used.
    WrongJointCount,
    /// From another publisher than the paired plant's: counted, ignored.
    Foreign,
    /// The plant reports a fault: the run ends.
    Fault,
    /// Not newer than the last state used: dropped.
    Old,
    /// A candidate for the next cycle.
    New,
}

/// The verdict on `state` from `origin`, with `plant` the paired publisher
/// (if any) and `after` the sequence the state must be newer than (`None`
/// while any state will do: at the start, and after the plant was lost).
/// Checks in this order: layout, joint count (`joints`, the law's),
/// publisher, fault, sequence.
pub(super) fn classify<O: Copy + PartialEq>(
    state: &JointState,
    joints: u32,
    origin: O,
    plant: Option<O>,
    after: Option<u64>,
) -> Intake {
    if state.check().is_err() {
        Intake::WrongLayout
    } else if check_joint_count(state.joint_count, joints).is_err() {
        Intake::WrongJointCount
    } else if plant.is_some_and(|plant| plant != origin) {
        Intake::Foreign
    } else if state.has(state_flags::FAULT) {
        Intake::Fault
    } else if after.is_none_or(|last| state.sequence > last) {
        Intake::New
    } else {
        Intake::Old
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// Drains the subscriber; the newest valid state newer than the last one
    /// used, if any. Faulted states end the run.
    pub(super) fn newest_state(&mut self) -> Result<Option<JointState>, ControllerError> {
        let after = if self.awaiting_first_state {
            None
        } else {
            self.last_state_sequence
        };
        let mut newest: Option<(JointState, Origin)> = None;
        while let Some((state, origin)) = self.ports.receive_with_origin()? {
            self.counters.states_received += 1;
            match classify(&state, L::JOINTS, origin, self.plant, after) {
                Intake::WrongLayout => self.counters.states_rejected_version += 1,
                Intake::WrongJointCount => self.refuse_joint_count(&state),
                // Another publisher on the joint states: not our plant.
                Intake::Foreign => self.counters.states_foreign += 1,
                Intake::Fault => {
                    // The final safe command names the faulted state, as it
                    // names a state the law refused.
                    self.last_state_sequence = Some(state.sequence);
                    return Err(ControllerError::PlantFault {
                        sequence: state.sequence,
                    });
                }
                Intake::Old => {}
                Intake::New => {
                    if newest.is_none_or(|(n, _)| state.sequence > n.sequence) {
                        newest = Some((state, origin));
                    }
                }
            }
        }
        Ok(newest.map(|(state, origin)| {
            // The first state used pairs the controller with its plant.
            self.plant.get_or_insert(origin);
            state
        }))
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// Counts a state of another joint count and warns, at most once a
    /// second, naming both counts. Real-time safe but for the rare warning.
    fn refuse_joint_count(&mut self, state: &JointState) {
        self.counters.states_rejected_joint_count += 1;
        let Err(e) = check_joint_count(state.joint_count, L::JOINTS) else {
            return;
        };
        self.joint_count_refusal = Some(e);
        if self.joint_count_warning.due(self.clock.now_ns()) {
            tracing::warn!(
                target: LOG_TARGET,
                state_joint_count = state.joint_count,
                controller_joint_count = L::JOINTS,
                refused = self.counters.states_rejected_joint_count,
                "joint state refused: {e} (the plant and the controller are configured for \
                 different robots)"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_loop::JOINT_COUNT;
    use nncomp_core::wire::LAYOUT_VERSION;

    fn state(sequence: u64, flags: u16) -> JointState {
        super::super::fixtures::joint_state(sequence, 0, flags)
    }

    #[test]
    fn each_kind_of_state_gets_its_own_verdict() {
        let (ours, theirs) = (1_u8, 2_u8);
        let s = state(10, 0);
        assert_eq!(
            classify(&s, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::New
        );
        assert_eq!(
            classify(&s, JOINT_COUNT, ours, Some(ours), Some(10)),
            Intake::Old
        );
        assert_eq!(
            classify(&s, JOINT_COUNT, ours, Some(ours), Some(11)),
            Intake::Old
        );
        assert_eq!(
            classify(&s, JOINT_COUNT, theirs, Some(ours), Some(9)),
            Intake::Foreign
        );
        let mut bad = s;
        bad.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            classify(&bad, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::WrongLayout
        );
        bad = s;
        bad.magic = 0;
        assert_eq!(
            classify(&bad, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::WrongLayout
        );
        bad = s;
        for count in [0, 1, 3, 8] {
            bad.joint_count = count;
            assert_eq!(
                classify(&bad, JOINT_COUNT, ours, Some(ours), Some(9)),
                Intake::WrongJointCount,
                "{count}"
            );
        }
        let fault = state(10, state_flags::FAULT);
        assert_eq!(
            classify(&fault, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::Fault
        );
        // Other flags do not matter here.
        let held = state(10, state_flags::TORQUE_HELD | state_flags::BRIDGE_ERROR);
        assert_eq!(
            classify(&held, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::New
        );
    }

    #[test]
    fn the_checks_go_layout_publisher_fault_sequence() {
        let (ours, theirs) = (1_u8, 2_u8);
        // A foreign, faulted, old state of the wrong layout: the layout first.
        let mut s = state(3, state_flags::FAULT);
        s.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            classify(&s, JOINT_COUNT, theirs, Some(ours), Some(9)),
            Intake::WrongLayout
        );
        // Then the joint count, before the publisher and the fault.
        s.layout_version = LAYOUT_VERSION;
        s.joint_count = 6;
        assert_eq!(
            classify(&s, JOINT_COUNT, theirs, Some(ours), Some(9)),
            Intake::WrongJointCount
        );
        assert_eq!(
            classify(&s, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::WrongJointCount
        );
        // A foreign plant's fault does not end the run.
        s.joint_count = JOINT_COUNT;
        assert_eq!(
            classify(&s, JOINT_COUNT, theirs, Some(ours), Some(9)),
            Intake::Foreign
        );
        // Our plant's fault ends it, however old the state.
        assert_eq!(
            classify(&s, JOINT_COUNT, ours, Some(ours), Some(9)),
            Intake::Fault
        );
    }

    #[test]
    fn unpaired_any_publisher_and_any_sequence_will_do() {
        let s = state(0, 0);
        // The start, or a plant back after a loss: it counts from 0 again.
        assert_eq!(classify(&s, JOINT_COUNT, 7_u8, None, None), Intake::New);
        // Paired, but any state will do: only the publisher is checked.
        assert_eq!(classify(&s, JOINT_COUNT, 7_u8, Some(7), None), Intake::New);
        assert_eq!(
            classify(&s, JOINT_COUNT, 8_u8, Some(7), None),
            Intake::Foreign
        );
        // Unpaired but after a state: the sequence is checked.
        assert_eq!(classify(&s, JOINT_COUNT, 7_u8, None, Some(0)), Intake::Old);
    }
}
