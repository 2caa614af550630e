//! `nncomp sim --mcap`: the in-process loop's samples as the three streams
//! a live recording has (no timing events: the simulation has no clock).
//! Sequence numbers count samples from 0 (states) and 1 (commands); every
//! stamp is the sample's own time `t_k` in ns, mapped to the wall time at
//! the start of the run.

use crate::sim::Observed;
use crate::transport::Recorded;
use crate::wire::{
    command_flags, padded, state_flags, telemetry_flags, Checked, JointState, TorqueCommand,
    LAYOUT_VERSION,
};
use nncomp_controller::controller_loop::JOINT_COUNT;
use nncomp_controller::phases::Phase;
use nncomp_controller::tracking::TelemetryIds;

/// The joint state, command and telemetry of one simulated sample, as the
/// two daemons would have published them.
pub fn streams(o: &Observed, nn_enabled: bool) -> [Recorded; 3] {
    let m = &o.step.meas;
    let stamp_ns = (m.t_s * 1e9).round() as u64;
    let state = JointState {
        magic: JointState::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: if m.lambda[0] > 0.0 {
            state_flags::IN_CONTACT
        } else {
            0
        } | if o.step.wrench.is_some() {
            state_flags::WRENCH_VALID
        } else {
            0
        },
        sequence: o.k,
        last_command_sequence: o.k,
        stamp_ns,
        time_s: m.t_s,
        joint_count: JOINT_COUNT,
        reserved: 0,
        q_rad: padded([m.q[0], m.q[1]]),
        dq_rad_s: padded([m.dq[0], m.dq[1]]),
        contact_force_n: m.lambda[0],
        wrench: o.step.wrench.unwrap_or([0.0; 6]),
    };
    let out = &o.step.out;
    let enabled = out.phase != Phase::Released;
    let nn = nn_enabled && o.nn_weight_norm.is_finite();
    let command = TorqueCommand {
        magic: TorqueCommand::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: if enabled { command_flags::ENABLE } else { 0 }
            | if nn { command_flags::NN_ACTIVE } else { 0 },
        sequence: o.k + 1,
        state_sequence: o.k,
        stamp_ns,
        joint_count: JOINT_COUNT,
        reserved: 0,
        torque_nm: padded([out.u[0], out.u[1]]),
    };
    let telemetry = o.record.telemetry(&TelemetryIds {
        flags: if nn { telemetry_flags::NN_ACTIVE } else { 0 },
        command_sequence: o.k + 1,
        state_sequence: o.k,
        stamp_ns,
        nn_weight_norm: o.nn_weight_norm,
        ..TelemetryIds::default()
    });
    [
        Recorded::State(state),
        Recorded::Command(command),
        Recorded::Telemetry(telemetry),
    ]
}
