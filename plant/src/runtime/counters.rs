//! What the plant counts; printed as its summary (docs/CONTRACT.md,
//! "Command validation", "Watchdog", "Bridge faults").

use serde::Serialize;

/// What the plant counted; printed as its summary.
///
/// In follow clocking without bridge faults every sample ran one of three
/// torques, so `samples = commands_applied + held_cycles +
/// safe_torque_cycles`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PlantCounters {
    /// Samples run (torque written, state read).
    pub samples: u64,
    /// States published (including republications).
    pub states_published: u64,
    /// Commands received from the paired controller (or from anyone while
    /// unpaired), valid or not.
    pub commands_received: u64,
    /// Commands whose torque reached the joints (clipped ones included).
    pub commands_applied: u64,
    /// Commands clipped to the limit (`over_limit = "clip"`).
    pub commands_clipped: u64,
    /// Refused: a torque was NaN or infinite.
    pub commands_rejected_nonfinite: u64,
    /// Refused: a torque was over the limit.
    pub commands_rejected_limit: u64,
    /// Refused: sequence not above the staleness reference.
    pub commands_rejected_stale: u64,
    /// Refused: wrong magic or layout version.
    pub commands_rejected_version: u64,
    /// Refused: sequence too far ahead (`wire::MAX_SEQUENCE_STEP`).
    pub commands_rejected_sequence: u64,
    /// Refused: `joint_count` is not the plant's `N` (its bridge's joints).
    pub commands_rejected_joint_count: u64,
    /// Ignored: sent by another publisher than the paired controller's
    /// (not counted in `commands_received`). The newest of them, judged
    /// after the paired controller's node was found gone, is not counted
    /// here but in `commands_received`.
    pub commands_foreign: u64,
    /// Times a controller was paired with.
    pub pairings: u64,
    /// Reads of iceoryx2's node list to see whether a silent paired
    /// controller is gone (at most one per `LIVENESS_CHECK_INTERVAL_NS`).
    pub liveness_checks: u64,
    /// Commands without the ENABLE flag (the safe torque was applied).
    pub commands_disabled: u64,
    /// Times the watchdog tripped.
    pub watchdog_trips: u64,
    /// Samples run with the safe torque.
    pub safe_torque_cycles: u64,
    /// Samples of the hold stage: the last applied torque, run by the
    /// runtime on its own after the watchdog time.
    pub held_cycles: u64,
    /// The most samples of one hold stage (how close the run came to a
    /// trip; the stage is bounded in wall time, so under stalls it holds
    /// fewer than `hold_last_periods`).
    pub held_longest: u64,
    /// Transient faults the bridge reported (each cost a safe-torque sample).
    pub bridge_transient_faults: u64,
}
