//! The wire contract between the plant (or a hardware bridge) and the
//! controller: the `#[repr(C)]` payloads on iceoryx2 shared memory and the
//! service names. docs/CONTRACT.md is the human-readable copy of this module;
//! the two change together.
//!
//! Every payload starts with the same 8-byte preamble, `magic: u32`,
//! `layout_version: u16`, `flags: u16`, and has only naturally aligned
//! fixed-size fields with no implicit padding (the tests check each offset).
//! iceoryx2 matches a payload by type name, size and alignment only, so the
//! receiver must check `magic` and `layout_version` itself: see
//! [`Checked::check`].

use iceoryx2::prelude::ZeroCopySend;

/// Layout version of every payload in this module. Bumped whenever a field
/// changes meaning, order, unit or size. Version 2 added the telemetry's
/// `phase` and `contacts_lost` (the contact phases); the joint state and
/// the torque command are as in version 1.
pub const LAYOUT_VERSION: u16 = 2;

/// Prefix of every service name: `nncomp/<instance>/<service>`.
pub const SERVICE_PREFIX: &str = "nncomp";

/// Largest step of `TorqueCommand::sequence` over the last command applied
/// that a plant accepts from its paired controller (about 17 minutes of
/// commands at 1 kHz, lost or not). A bigger jump is refused, so that one
/// command cannot move the staleness reference out of reach (a sequence of
/// 2^64 - 1 would lock every later command out as stale). The first
/// command of a pairing may be at most this far above `CLOCK_MONOTONIC` in
/// ns, the start the contract gives controllers.
pub const MAX_SEQUENCE_STEP: u64 = 1 << 20;

/// Last segment of the event service the controller notifies after each
/// command: `nncomp/<instance>/command_ready`.
pub const COMMAND_READY_EVENT: &str = "command_ready";

/// Last segment of the event service the plant notifies after each state:
/// `nncomp/<instance>/state_ready`.
pub const STATE_READY_EVENT: &str = "state_ready";

/// Longest instance name accepted (the service name must stay well below
/// iceoryx2's limit of 255 bytes).
pub const MAX_INSTANCE_LEN: usize = 64;

/// Why a received payload was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The first four bytes are not this payload's magic number.
    #[error("wrong magic {found:#010x}, expected {expected:#010x}")]
    Magic {
        /// What arrived.
        found: u32,
        /// What this payload type carries.
        expected: u32,
    },
    /// The sender was built with another layout.
    #[error("layout version {found}, this build speaks {expected}")]
    Version {
        /// What arrived.
        found: u16,
        /// [`LAYOUT_VERSION`].
        expected: u16,
    },
}

/// A payload with the common preamble.
pub trait Checked {
    /// This payload's magic number.
    const MAGIC: u32;
    /// `(magic, layout_version)` as received.
    fn preamble(&self) -> (u32, u16);

    /// Accepts the payload only if magic and layout version are this build's.
    fn check(&self) -> Result<(), WireError> {
        let (magic, version) = self.preamble();
        if magic != Self::MAGIC {
            return Err(WireError::Magic {
                found: magic,
                expected: Self::MAGIC,
            });
        }
        if version != LAYOUT_VERSION {
            return Err(WireError::Version {
                found: version,
                expected: LAYOUT_VERSION,
            });
        }
        Ok(())
    }
}

/// Status bits of [`JointState::flags`].
pub mod state_flags {
    /// The end effector touches the wall (the bridge's reading; the rigid
    /// simulator is always on it).
    pub const IN_CONTACT: u16 = 1 << 0;
    /// No command was applied within the watchdog time (refused ones do not
    /// feed it); the safe torque is applied until the next applied command.
    pub const WATCHDOG_TRIPPED: u16 = 1 << 1;
    /// The last command received was refused (non-finite, over the limit,
    /// stale or of another layout); the safe torque was applied instead.
    pub const COMMAND_REJECTED: u16 = 1 << 2;
    /// The applied torque was clipped to the configured limit.
    pub const TORQUE_SATURATED: u16 = 1 << 3;
    /// The plant hit a fault (singular dynamics, diverged state, a bridge
    /// that failed for good) and stops; the state is the last good one.
    pub const FAULT: u16 = 1 << 4;
    /// The bridge reported a transient fault since the previous state (a
    /// read or a write failed): at least one sample ran with the safe torque.
    pub const BRIDGE_ERROR: u16 = 1 << 5;
    /// No command came within the watchdog time: the plant holds the last
    /// applied torque (the hold stage, at most `plant.hold_last_periods`
    /// samples) before the safe torque and `WATCHDOG_TRIPPED`.
    pub const TORQUE_HELD: u16 = 1 << 6;
}

/// Bits of [`TorqueCommand::flags`].
pub mod command_flags {
    /// Apply this torque. Without it the plant applies the safe torque.
    pub const ENABLE: u16 = 1 << 0;
    /// The NN compensator contributed to this torque.
    pub const NN_ACTIVE: u16 = 1 << 1;
    /// Without [`ENABLE`]: the safe torque, but the pairing stays (the
    /// controller is still in charge, e.g. after an implausible state).
    /// Without this bit a disabled command is the controller's sign-off and
    /// unpairs. A plant built before this bit ignores it (and unpairs).
    pub const KEEP_PAIRED: u16 = 1 << 2;
    /// The sender is a lockstep controller with no deadline: a follow plant
    /// does not arm its watchdog for it, so it never takes over the clock
    /// and a lockstep pair stays deterministic. A free-run plant keeps its
    /// watchdog and warns. A plant built before this bit ignores it.
    pub const NO_DEADLINE: u16 = 1 << 3;
}

/// Bits of [`Telemetry::flags`].
pub mod telemetry_flags {
    /// The NN is in the loop and not frozen.
    pub const NN_ACTIVE: u16 = 1 << 0;
    /// The NN has frozen (non-finite weights or norm bound).
    pub const NN_FROZEN: u16 = 1 << 1;
    /// This cycle missed its deadline.
    pub const DEADLINE_MISSED: u16 = 1 << 2;
}

/// Bits of [`TimingWindow::flags`].
pub mod timing_flags {
    /// The statistics cover the whole run (the controller's last event),
    /// not one window.
    pub const WHOLE_RUN: u16 = 1 << 0;
}

/// Values of [`Telemetry::phase`]: where the controller is in making and
/// keeping contact (0 is never sent).
pub mod phase {
    /// Moving toward the wall, or holding off it, under position control.
    pub const APPROACH: u32 = 1;
    /// The paper's law, with the bumpless-transfer offset still decaying.
    pub const TRANSFER: u32 = 2;
    /// The paper's law, eqs. (24)-(28) (always, when the phases are off).
    pub const CONTACT: u32 = 3;
    /// Contact was lost and the controller commands the safe torque.
    pub const RELEASED: u32 = 4;
}

/// Joint state, plant to controller: service `nncomp/<instance>/joint_state`,
/// type name `nncomp::JointState`, 80 bytes, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nncomp::JointState")]
pub struct JointState {
    /// [`JointState::MAGIC`].
    pub magic: u32,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u16,
    /// [`state_flags`].
    pub flags: u16,
    /// Counts published states from 0; advances by one per integrated sample.
    pub sequence: u64,
    /// Highest `sequence` of the commands processed: applied, disabled, or
    /// refused for their values (then `COMMAND_REJECTED` is set); 0 before
    /// the first. Stale and wrong-layout commands do not count.
    pub last_command_sequence: u64,
    /// `CLOCK_MONOTONIC` at publication, in ns.
    pub stamp_ns: u64,
    /// Simulation time (or hardware time since start) of the state, in s.
    pub time_s: f64,
    /// Joint angles in rad.
    pub q_rad: [f64; 2],
    /// Joint velocities in rad/s.
    pub dq_rad_s: [f64; 2],
    /// Contact force `lambda` as the force sensor reads it, in N.
    pub contact_force_n: f64,
}

impl JointState {
    /// Whether any of the bits in `flags` ([`state_flags`]) is set.
    pub fn has(&self, flags: u16) -> bool {
        self.flags & flags != 0
    }
}

impl Checked for JointState {
    /// ASCII "NNJS" read as a little-endian `u32`.
    const MAGIC: u32 = u32::from_le_bytes(*b"NNJS");
    fn preamble(&self) -> (u32, u16) {
        (self.magic, self.layout_version)
    }
}

/// Torque command, controller to plant: service
/// `nncomp/<instance>/torque_command`, type name `nncomp::TorqueCommand`,
/// 48 bytes, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nncomp::TorqueCommand")]
pub struct TorqueCommand {
    /// [`TorqueCommand::MAGIC`].
    pub magic: u32,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u16,
    /// [`command_flags`].
    pub flags: u16,
    /// Strictly increasing. The controller starts it at its own
    /// `CLOCK_MONOTONIC` in ns, so that a restarted controller continues
    /// above its predecessor; any start above 0 is valid.
    pub sequence: u64,
    /// `sequence` of the joint state this command was computed from.
    pub state_sequence: u64,
    /// `CLOCK_MONOTONIC` at publication, in ns.
    pub stamp_ns: u64,
    /// Joint torques in N m.
    pub torque_nm: [f64; 2],
}

impl Checked for TorqueCommand {
    /// ASCII "NNTC" read as a little-endian `u32`.
    const MAGIC: u32 = u32::from_le_bytes(*b"NNTC");
    fn preamble(&self) -> (u32, u16) {
        (self.magic, self.layout_version)
    }
}

/// Per-cycle telemetry, controller to any number of monitors: service
/// `nncomp/<instance>/telemetry`, type name `nncomp::Telemetry`, 152 bytes,
/// alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nncomp::Telemetry")]
pub struct Telemetry {
    /// [`Telemetry::MAGIC`].
    pub magic: u32,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u16,
    /// [`telemetry_flags`].
    pub flags: u16,
    /// `sequence` of the command this cycle published.
    pub command_sequence: u64,
    /// `sequence` of the joint state this cycle read.
    pub state_sequence: u64,
    /// `CLOCK_MONOTONIC` at publication, in ns.
    pub stamp_ns: u64,
    /// Time of the state, in s.
    pub time_s: f64,
    /// Position along the wall `r_p`, in m.
    pub r_p_m: f64,
    /// Desired position `r_pd`, in m.
    pub r_pd_m: f64,
    /// Measured contact force, in N.
    pub lambda_n: f64,
    /// Desired contact force, in N.
    pub lambda_d_n: f64,
    /// Position error `e_p`, in m.
    pub e_p_m: f64,
    /// Force error `lambda - lambda_d`, in N.
    pub force_error_n: f64,
    /// Filtered error `s`, in m/s.
    pub s_m_s: f64,
    /// NN output `v`, in N m.
    pub v_nm: [f64; 2],
    /// Torque command `u`, in N m.
    pub u_nm: [f64; 2],
    /// Norm of the NN weights.
    pub nn_weight_norm: f64,
    /// Wake-up lateness of this cycle (release minus deadline), in ns.
    pub wake_lateness_ns: u32,
    /// Execution time of this cycle up to the command's publication, in ns.
    pub execution_ns: u32,
    /// The contact phase of this cycle, one of [`phase`].
    pub phase: u32,
    /// Contacts lost since the controller started.
    pub contacts_lost: u32,
}

impl Checked for Telemetry {
    /// ASCII "NNTM" read as a little-endian `u32`.
    const MAGIC: u32 = u32::from_le_bytes(*b"NNTM");
    fn preamble(&self) -> (u32, u16) {
        (self.magic, self.layout_version)
    }
}

/// Percentiles of one timing quantity over a window, in us (0 when the
/// window had no value of it).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("nncomp::TimingPercentiles")]
pub struct TimingPercentiles {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest value.
    pub max_us: f64,
}

/// The controller's timing statistics, once a second and once at the end of
/// the run (the same numbers as its `controller timing` log event),
/// controller to any number of monitors: service `nncomp/<instance>/timing`,
/// type name `nncomp::TimingWindow`, 216 bytes, alignment 8. Added in layout
/// version 2 after the others; a bridge never touches it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("nncomp::TimingWindow")]
pub struct TimingWindow {
    /// [`TimingWindow::MAGIC`].
    pub magic: u32,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u16,
    /// [`timing_flags`].
    pub flags: u16,
    /// Control cycles since the controller started.
    pub cycles: u64,
    /// `CLOCK_MONOTONIC` at publication, in ns.
    pub stamp_ns: u64,
    /// Time of the last state used, in s.
    pub time_s: f64,
    /// Release time minus deadline (0 in lockstep).
    pub wake_lateness: TimingPercentiles,
    /// Release to command published.
    pub execution: TimingPercentiles,
    /// Plant's stamp of the state to the controller's read of it.
    pub state_age: TimingPercentiles,
    /// Command's stamp to the first state reporting it applied.
    pub round_trip: TimingPercentiles,
    /// Release to release (0 in lockstep).
    pub period: TimingPercentiles,
    /// Deadlines missed since the start.
    pub deadline_misses: u64,
    /// Periods skipped since the start.
    pub skipped_periods: u64,
    /// Cycles without a new state since the start.
    pub states_stale: u64,
}

impl Checked for TimingWindow {
    /// ASCII "NNTW" read as a little-endian `u32`.
    const MAGIC: u32 = u32::from_le_bytes(*b"NNTW");
    fn preamble(&self) -> (u32, u16) {
        (self.magic, self.layout_version)
    }
}

/// The service names of one running instance.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    /// `nncomp/<instance>/joint_state`.
    pub joint_state: String,
    /// `nncomp/<instance>/torque_command`.
    pub torque_command: String,
    /// `nncomp/<instance>/telemetry`.
    pub telemetry: String,
    /// `nncomp/<instance>/timing`.
    pub timing: String,
}

/// An instance name is 1 to [`MAX_INSTANCE_LEN`] characters of
/// `[A-Za-z0-9_-]`, so that it is one path segment of the service names.
pub fn service_names(instance: &str) -> Result<ServiceNames, String> {
    let valid = !instance.is_empty()
        && instance.len() <= MAX_INSTANCE_LEN
        && instance
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !valid {
        return Err(format!(
            "invalid instance name `{instance}`: use 1 to {MAX_INSTANCE_LEN} characters of A-Z a-z 0-9 _ -"
        ));
    }
    let name = |service: &str| format!("{SERVICE_PREFIX}/{instance}/{service}");
    Ok(ServiceNames {
        joint_state: name("joint_state"),
        torque_command: name("torque_command"),
        telemetry: name("telemetry"),
        timing: name("timing"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn joint_state_layout_is_the_documented_one() {
        assert_eq!(size_of::<JointState>(), 80);
        assert_eq!(align_of::<JointState>(), 8);
        assert_eq!(offset_of!(JointState, magic), 0);
        assert_eq!(offset_of!(JointState, layout_version), 4);
        assert_eq!(offset_of!(JointState, flags), 6);
        assert_eq!(offset_of!(JointState, sequence), 8);
        assert_eq!(offset_of!(JointState, last_command_sequence), 16);
        assert_eq!(offset_of!(JointState, stamp_ns), 24);
        assert_eq!(offset_of!(JointState, time_s), 32);
        assert_eq!(offset_of!(JointState, q_rad), 40);
        assert_eq!(offset_of!(JointState, dq_rad_s), 56);
        assert_eq!(offset_of!(JointState, contact_force_n), 72);
    }

    #[test]
    fn torque_command_layout_is_the_documented_one() {
        assert_eq!(size_of::<TorqueCommand>(), 48);
        assert_eq!(align_of::<TorqueCommand>(), 8);
        assert_eq!(offset_of!(TorqueCommand, flags), 6);
        assert_eq!(offset_of!(TorqueCommand, sequence), 8);
        assert_eq!(offset_of!(TorqueCommand, state_sequence), 16);
        assert_eq!(offset_of!(TorqueCommand, stamp_ns), 24);
        assert_eq!(offset_of!(TorqueCommand, torque_nm), 32);
    }

    #[test]
    fn telemetry_layout_is_the_documented_one() {
        assert_eq!(size_of::<Telemetry>(), 152);
        assert_eq!(align_of::<Telemetry>(), 8);
        assert_eq!(offset_of!(Telemetry, command_sequence), 8);
        assert_eq!(offset_of!(Telemetry, state_sequence), 16);
        assert_eq!(offset_of!(Telemetry, stamp_ns), 24);
        assert_eq!(offset_of!(Telemetry, time_s), 32);
        assert_eq!(offset_of!(Telemetry, r_p_m), 40);
        assert_eq!(offset_of!(Telemetry, r_pd_m), 48);
        assert_eq!(offset_of!(Telemetry, lambda_n), 56);
        assert_eq!(offset_of!(Telemetry, lambda_d_n), 64);
        assert_eq!(offset_of!(Telemetry, e_p_m), 72);
        assert_eq!(offset_of!(Telemetry, force_error_n), 80);
        assert_eq!(offset_of!(Telemetry, s_m_s), 88);
        assert_eq!(offset_of!(Telemetry, v_nm), 96);
        assert_eq!(offset_of!(Telemetry, u_nm), 112);
        assert_eq!(offset_of!(Telemetry, nn_weight_norm), 128);
        assert_eq!(offset_of!(Telemetry, wake_lateness_ns), 136);
        assert_eq!(offset_of!(Telemetry, phase), 144);
        assert_eq!(offset_of!(Telemetry, contacts_lost), 148);
        assert_eq!(offset_of!(Telemetry, execution_ns), 140);
    }

    #[test]
    fn timing_window_layout_is_the_documented_one() {
        assert_eq!(size_of::<TimingPercentiles>(), 32);
        assert_eq!(size_of::<TimingWindow>(), 216);
        assert_eq!(align_of::<TimingWindow>(), 8);
        assert_eq!(offset_of!(TimingWindow, cycles), 8);
        assert_eq!(offset_of!(TimingWindow, stamp_ns), 16);
        assert_eq!(offset_of!(TimingWindow, time_s), 24);
        assert_eq!(offset_of!(TimingWindow, wake_lateness), 32);
        assert_eq!(offset_of!(TimingWindow, execution), 64);
        assert_eq!(offset_of!(TimingWindow, state_age), 96);
        assert_eq!(offset_of!(TimingWindow, round_trip), 128);
        assert_eq!(offset_of!(TimingWindow, period), 160);
        assert_eq!(offset_of!(TimingWindow, deadline_misses), 192);
        assert_eq!(offset_of!(TimingWindow, skipped_periods), 200);
        assert_eq!(offset_of!(TimingWindow, states_stale), 208);
        assert_eq!(TimingWindow::MAGIC, 0x5754_4E4E);
    }

    #[test]
    fn magic_numbers_are_the_documented_values() {
        assert_eq!(JointState::MAGIC, 0x534A_4E4E);
        assert_eq!(TorqueCommand::MAGIC, 0x4354_4E4E);
        assert_eq!(Telemetry::MAGIC, 0x4D54_4E4E);
    }

    #[test]
    fn type_names_are_explicit() {
        // SAFETY: `type_name` is unsafe only because an implementation could
        // lie about the layout; these are derived.
        unsafe {
            assert_eq!(
                <JointState as iceoryx2::prelude::ZeroCopySend>::type_name(),
                "nncomp::JointState"
            );
            assert_eq!(
                <TorqueCommand as iceoryx2::prelude::ZeroCopySend>::type_name(),
                "nncomp::TorqueCommand"
            );
            assert_eq!(
                <Telemetry as iceoryx2::prelude::ZeroCopySend>::type_name(),
                "nncomp::Telemetry"
            );
        }
    }

    #[test]
    fn a_wrong_version_or_magic_is_refused() {
        let mut cmd = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: command_flags::ENABLE,
            sequence: 1,
            state_sequence: 0,
            stamp_ns: 0,
            torque_nm: [0.0; 2],
        };
        assert_eq!(cmd.check(), Ok(()));
        // A peer built to version 1 (before the telemetry's phase) is refused.
        cmd.layout_version = 1;
        assert!(matches!(
            cmd.check(),
            Err(WireError::Version { found: 1, .. })
        ));
        cmd.layout_version = LAYOUT_VERSION;
        cmd.magic = JointState::MAGIC;
        assert!(matches!(cmd.check(), Err(WireError::Magic { .. })));
    }

    #[test]
    fn instance_names_are_one_path_segment() {
        let names = service_names("run-42_a").expect("valid");
        assert_eq!(names.joint_state, "nncomp/run-42_a/joint_state");
        for bad in ["", "a/b", "a b", &"x".repeat(65)] {
            assert!(service_names(bad).is_err(), "{bad:?} accepted");
        }
    }
}
