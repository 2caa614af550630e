//! Judging one command: docs/CONTRACT.md, "Command validation". A pure
//! function of the command, the sequence window and the limits, generic
//! over the plant's joint count `N`, so that the order of the checks is
//! written once and tested as a table.

use nncomp_core::wire::{command_flags, first, Checked, TorqueCommand, MAX_SEQUENCE_STEP};

use crate::bridge::wire_joint_count;
use crate::settings::{OverLimit, RuntimeSettings};

/// The torque of one sample of a plant of `N` joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Torque<const N: usize = 2> {
    /// A command's torque, N m per joint (validated).
    Command([f64; N]),
    /// The hold stage: the last applied command's torque again, N m, run by
    /// the runtime on its own after the watchdog time (`TORQUE_HELD`).
    Held([f64; N]),
    /// The safe torque (`plant.safe_torque`).
    Safe,
}

/// The verdict on one command to a plant of `N` joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict<const N: usize = 2> {
    /// Apply this torque.
    Apply {
        /// N m per joint, each within the limit.
        torque_nm: [f64; N],
        /// It was clipped to the limit.
        clipped: bool,
    },
    /// Apply the safe torque: the command asks for it.
    Disabled,
    /// Wrong magic or layout version.
    RejectVersion,
    /// Sequence not above the staleness reference.
    RejectStale,
    /// Sequence too far above the staleness reference
    /// ([`MAX_SEQUENCE_STEP`]).
    RejectSequence,
    /// `joint_count` is not the plant's `N` ([`wire_joint_count`]): the
    /// sender is configured for another robot.
    RejectJointCount,
    /// NaN or infinite torque.
    RejectNonFinite,
    /// Some joint over the limit.
    RejectLimit,
}

impl<const N: usize> Verdict<N> {
    /// Whether the command is processed, i.e. answered: applied, disabled
    /// or refused for its values. Stale, too-far-ahead and foreign-layout
    /// commands are not (nothing in them can be trusted to move the
    /// answer).
    pub fn is_processed(&self) -> bool {
        matches!(
            self,
            Self::Apply { .. }
                | Self::Disabled
                | Self::RejectJointCount
                | Self::RejectNonFinite
                | Self::RejectLimit
        )
    }
}

/// The sequences a command may carry: `above < sequence <= at_most`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SequenceWindow {
    /// The staleness reference: the last applied (or disabled) sequence of
    /// the plant's life, whichever controller sent it.
    pub above: u64,
    /// The largest sequence accepted.
    pub at_most: u64,
}

impl SequenceWindow {
    /// The window while paired: at most [`MAX_SEQUENCE_STEP`] above the
    /// staleness reference `reference`.
    pub fn paired(reference: u64) -> Self {
        Self {
            above: reference,
            at_most: reference.saturating_add(MAX_SEQUENCE_STEP),
        }
    }

    /// The window of a command that may start a pairing at `now_ns`
    /// (`CLOCK_MONOTONIC`): at most [`MAX_SEQUENCE_STEP`] above the clock
    /// (where controllers start their count) or above the reference,
    /// whichever is higher.
    pub fn unpaired(reference: u64, now_ns: u64) -> Self {
        Self {
            above: reference,
            at_most: now_ns.max(reference).saturating_add(MAX_SEQUENCE_STEP),
        }
    }
}

/// Validates `cmd` for a plant of `N` joints against the sequence window
/// and the limits. The layout is checked first, since nothing else in a
/// foreign layout can be trusted; then the sequence (not stale, then not
/// too far ahead); then the joint count (`N`), whatever the flags, since a
/// sender of another count is configured for another robot; then ENABLE,
/// so that a disabled command is processed whatever its torque fields hold;
/// then the values of the plant's `N` joints, each against the limit (the
/// slots above are not read). `N` outside 1 to
/// [`MAX_JOINTS`](nncomp_core::wire::MAX_JOINTS) does not compile. Real-time safe (on the stack).
pub fn validate<const N: usize>(
    cmd: &TorqueCommand,
    window: SequenceWindow,
    settings: &RuntimeSettings,
) -> Verdict<N> {
    if cmd.check().is_err() {
        return Verdict::RejectVersion;
    }
    if cmd.sequence <= window.above {
        return Verdict::RejectStale;
    }
    if cmd.sequence > window.at_most {
        return Verdict::RejectSequence;
    }
    if cmd.joint_count != wire_joint_count::<N>() {
        return Verdict::RejectJointCount;
    }
    if cmd.flags & command_flags::ENABLE == 0 {
        return Verdict::Disabled;
    }
    let tau: [f64; N] = first(&cmd.torque_nm);
    if tau.iter().any(|t| !t.is_finite()) {
        return Verdict::RejectNonFinite;
    }
    let limit = settings.torque_limit_nm;
    if tau.iter().any(|t| t.abs() > limit) {
        return match settings.over_limit {
            OverLimit::Reject => Verdict::RejectLimit,
            OverLimit::Clip => Verdict::Apply {
                torque_nm: tau.map(|t| t.clamp(-limit, limit)),
                clipped: true,
            },
        };
    }
    Verdict::Apply {
        torque_nm: tau,
        clipped: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::{Clocking, SafeTorque};
    use nncomp_core::wire::{padded, LAYOUT_VERSION};

    pub(crate) fn settings(over_limit: OverLimit) -> RuntimeSettings {
        RuntimeSettings {
            clocking: Clocking::Follow,
            period_ns: 1_000_000,
            torque_limit_nm: 50.0,
            over_limit,
            safe_torque: SafeTorque::Zero,
            safe_damping_nm_s: 0.0,
            watchdog_periods: 3,
            hold_last_periods: 0,
        }
    }

    /// An enabled command for `M` joints.
    fn command<const M: usize>(sequence: u64, torque_nm: [f64; M]) -> TorqueCommand {
        TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: command_flags::ENABLE,
            sequence,
            state_sequence: 0,
            stamp_ns: 0,
            joint_count: M as u32,
            reserved: 0,
            torque_nm: padded(torque_nm),
        }
    }

    #[test]
    fn each_kind_of_bad_command_gets_its_own_verdict() {
        let s = settings(OverLimit::Reject);
        let w = SequenceWindow::paired(4);
        assert_eq!(
            validate::<2>(&command(5, [1.0, -2.0]), w, &s),
            Verdict::Apply {
                torque_nm: [1.0, -2.0],
                clipped: false
            }
        );
        assert_eq!(
            validate::<2>(&command(4, [1.0, 2.0]), w, &s),
            Verdict::RejectStale
        );
        assert_eq!(
            validate::<2>(&command(5, [f64::NAN, 0.0]), w, &s),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate::<2>(&command(5, [0.0, f64::INFINITY]), w, &s),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate::<2>(&command(5, [0.0, 50.1]), w, &s),
            Verdict::RejectLimit
        );
        let mut foreign = command(5, [0.0, 0.0]);
        foreign.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(validate::<2>(&foreign, w, &s), Verdict::RejectVersion);
        let mut off = command(5, [9.0, 9.0]);
        off.flags = 0;
        assert_eq!(validate::<2>(&off, w, &s), Verdict::Disabled);
        // KEEP_PAIRED does not change the verdict, only what pairing does.
        off.flags = command_flags::KEEP_PAIRED;
        assert_eq!(validate::<2>(&off, w, &s), Verdict::Disabled);
        off.flags = command_flags::ENABLE | command_flags::NO_DEADLINE;
        assert!(matches!(validate::<2>(&off, w, &s), Verdict::Apply { .. }));
    }

    #[test]
    fn another_joint_count_is_refused_whatever_the_flags() {
        let s = settings(OverLimit::Reject);
        let w = SequenceWindow::paired(4);
        for count in [0, 1, 3, 6, 8, u32::MAX] {
            let mut c = command(5, [1.0, -2.0]);
            c.joint_count = count;
            assert_eq!(
                validate::<2>(&c, w, &s),
                Verdict::RejectJointCount,
                "{count}"
            );
            c.flags = 0;
            assert_eq!(
                validate::<2>(&c, w, &s),
                Verdict::RejectJointCount,
                "{count}"
            );
        }
        // After the sequence: a stale command of another count is stale.
        let mut stale = command(4, [0.0; 2]);
        stale.joint_count = 6;
        assert_eq!(validate::<2>(&stale, w, &s), Verdict::RejectStale);
    }

    #[test]
    fn slots_above_the_joint_count_are_not_read() {
        let s = settings(OverLimit::Reject);
        let mut c = command(5, [1.0, -2.0]);
        c.torque_nm[2] = f64::NAN;
        c.torque_nm[7] = 1e9;
        assert_eq!(
            validate::<2>(&c, SequenceWindow::paired(4), &s),
            Verdict::Apply {
                torque_nm: [1.0, -2.0],
                clipped: false
            }
        );
    }

    #[test]
    fn processed_verdicts_are_the_answered_ones() {
        let answered: Vec<bool> = [
            Verdict::Apply {
                torque_nm: [0.0; 2],
                clipped: false,
            },
            Verdict::Disabled,
            Verdict::RejectVersion,
            Verdict::RejectStale,
            Verdict::RejectSequence,
            Verdict::RejectJointCount,
            Verdict::RejectNonFinite,
            Verdict::RejectLimit,
        ]
        .iter()
        .map(Verdict::is_processed)
        .collect();
        assert_eq!(
            answered,
            [true, true, false, false, false, true, true, true]
        );
    }

    /// Regression: a command with sequence 2^64 - 1 was applied and made
    /// every later command stale until the plant restarted.
    #[test]
    fn a_sequence_far_ahead_is_refused_not_taken_as_the_new_base() {
        let s = settings(OverLimit::Reject);
        let window = SequenceWindow::paired(1_000);
        assert_eq!(
            validate::<2>(&command(u64::MAX, [0.0; 2]), window, &s),
            Verdict::RejectSequence
        );
        assert_eq!(
            validate::<2>(
                &command(1_000 + MAX_SEQUENCE_STEP + 1, [0.0; 2]),
                window,
                &s
            ),
            Verdict::RejectSequence
        );
        assert!(matches!(
            validate::<2>(&command(1_000 + MAX_SEQUENCE_STEP, [0.0; 2]), window, &s),
            Verdict::Apply { .. }
        ));
        // A NaN command far ahead is refused for its sequence, so it cannot
        // move `last_command_sequence` either.
        assert_eq!(
            validate::<2>(&command(u64::MAX, [f64::NAN, 0.0]), window, &s),
            Verdict::RejectSequence
        );
        // The first command of a pairing: at most MAX_SEQUENCE_STEP above
        // the clock (controllers start at CLOCK_MONOTONIC ns), or any small
        // start such as 1 on a fresh plant.
        let fresh = SequenceWindow::unpaired(0, 5_000_000_000);
        assert_eq!(
            validate::<2>(&command(u64::MAX, [0.0; 2]), fresh, &s),
            Verdict::RejectSequence
        );
        assert!(matches!(
            validate::<2>(&command(1, [0.0; 2]), fresh, &s),
            Verdict::Apply { .. }
        ));
        assert!(matches!(
            validate::<2>(&command(5_000_000_001, [0.0; 2]), fresh, &s),
            Verdict::Apply { .. }
        ));
    }

    #[test]
    fn clipping_keeps_the_sign_and_flags_it() {
        let s = settings(OverLimit::Clip);
        assert_eq!(
            validate::<2>(&command(1, [-80.0, 10.0]), SequenceWindow::paired(0), &s),
            Verdict::Apply {
                torque_nm: [-50.0, 10.0],
                clipped: true
            }
        );
    }

    /// A plant of six joints takes commands for six and judges all six of
    /// them: the limit looks at the sixth joint as at the first.
    #[test]
    fn a_six_joint_plant_takes_six_joint_commands_and_limits_the_sixth_joint() {
        let s = settings(OverLimit::Reject);
        let w = SequenceWindow::paired(4);
        let tau = [1.0, -2.0, 3.0, -4.0, 5.0, -6.0];
        assert_eq!(
            validate::<6>(&command(5, tau), w, &s),
            Verdict::Apply {
                torque_nm: tau,
                clipped: false
            }
        );
        // The five-bar's command is for another robot, and the other way round.
        assert_eq!(
            validate::<6>(&command(5, [1.0, -2.0]), w, &s),
            Verdict::RejectJointCount
        );
        assert_eq!(
            validate::<2>(&command(5, tau), w, &s),
            Verdict::RejectJointCount
        );
        // Over the limit or not finite in the sixth slot only.
        let over = [0.0, 0.0, 0.0, 0.0, 0.0, 50.1];
        assert_eq!(
            validate::<6>(&command(5, over), w, &s),
            Verdict::RejectLimit
        );
        let nan = [0.0, 0.0, 0.0, 0.0, 0.0, f64::NAN];
        assert_eq!(
            validate::<6>(&command(5, nan), w, &s),
            Verdict::RejectNonFinite
        );
        let clip = settings(OverLimit::Clip);
        assert_eq!(
            validate::<6>(&command(5, [1.0, 0.0, 0.0, 0.0, 0.0, -80.0]), w, &clip),
            Verdict::Apply {
                torque_nm: [1.0, 0.0, 0.0, 0.0, 0.0, -50.0],
                clipped: true
            }
        );
        // The slots above the sixth are not read.
        let mut c = command(5, tau);
        c.torque_nm[6] = f64::NAN;
        c.torque_nm[7] = 1e9;
        assert!(matches!(validate::<6>(&c, w, &s), Verdict::Apply { .. }));
    }
}
