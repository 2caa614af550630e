//! The hardware side of the plant, behind one trait.
//!
//! A [`Bridge`] is what changes from one robot to the next: the simulated
//! five-bar ([`crate::sim::SimBridge`]), a mirror with fault switches
//! ([`crate::mock::MockBridge`]), or a driver for EtherCAT drives, a vendor
//! SDK or a CAN bus. Everything that keeps the robot safe lives in
//! [`crate::runtime::PlantRuntime`] and is written once: command
//! validation, the watchdog, the safe torque, the clockings, the state
//! publication with its flags and counters. A bridge never sees a command,
//! a limit or the watchdog; it only reads the joints and writes torques.
//!
//! # Lifecycle
//!
//! Shaped after ros2_control's hardware interface:
//!
//! ```text
//! unconfigured --configure--> inactive --activate--> active --deactivate--> inactive
//!                            (read works)           (read and write)
//! ```
//!
//! The runtime calls [`Bridge::configure`] and [`Bridge::activate`] once
//! before its loop, then [`Bridge::read`] for the initial state, then per
//! sample `write` followed by `read`, and [`Bridge::deactivate`] once after
//! the loop, after it has written the safe torque a last time. The lifecycle
//! methods may allocate, block and log; `read` and `write` are on the
//! real-time path.
//!
//! # Errors
//!
//! `read` and `write` return [`Fault`] rather than panicking:
//!
//! - [`Fault::Transient`]: this sample went wrong, the next may not (a
//!   dropped bus frame, a late sensor packet). The runtime counts it, applies
//!   the safe torque for the sample, sets `BRIDGE_ERROR` in the next state it
//!   publishes, and carries on. [`MAX_TRANSIENT_IN_ROW`] of them in a row are
//!   fatal.
//! - [`Fault::Fatal`]: the hardware cannot go on. The runtime publishes the
//!   last good state with `FAULT`, writes the safe torque (best effort),
//!   deactivates the bridge and stops; `nncomp-plant` exits with status 1.
//!
//! # Joints
//!
//! A bridge is one of `N` joints: [`Bridge<N>`] reads a [`Measured<N>`] and
//! writes `[f64; N]`, on the stack. `N` defaults to the five-bar's 2, so
//! `impl Bridge for MyBridge` is a 2-joint bridge; the runtime publishes `N`
//! as the state's `joint_count` and refuses a command of another count.

use nncomp_core::wire::{padded, state_flags, Checked, JointState, LAYOUT_VERSION, MAX_JOINTS};

/// Transient faults in a row after which the runtime treats the bridge as
/// failed (libfranka raises `communication_constraints_violation` after 20
/// lost packets in a row).
pub const MAX_TRANSIENT_IN_ROW: u32 = 20;

/// `N` as the wire's `joint_count`: what the runtime publishes in every
/// joint state and the count a command must carry to be judged. A bridge
/// has 1 to [`MAX_JOINTS`] joints (the five-bar: 2); any other `N`
/// does not compile where the runtime is built for it:
///
/// ```compile_fail
/// let _ = nncomp_plant::bridge::wire_joint_count::<0>();
/// ```
///
/// ```compile_fail
/// let _ = nncomp_plant::bridge::wire_joint_count::<9>();
/// ```
pub const fn wire_joint_count<const N: usize>() -> u32 {
    const {
        assert!(N >= 1, "a bridge has at least one joint");
        assert!(N <= MAX_JOINTS, "more joints than the wire has slots");
    };
    N as u32
}

/// One reading of a robot of `N` joints (the five-bar's 2 by default) at a
/// sample instant, in the contract's units and signs (docs/CONTRACT.md,
/// "Units, clocks and signs").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured<const N: usize = 2> {
    /// Time of the reading on the bridge's own clock, s since the bridge
    /// started (the simulator: simulated time).
    pub time_s: f64,
    /// Joint angles in rad, one per joint.
    pub q_rad: [f64; N],
    /// Joint velocities in rad/s, one per joint.
    pub dq_rad_s: [f64; N],
    /// Contact force as the force sensor reads it, N.
    pub contact_force_n: f64,
    /// The wrench the surface exerts on the tool, at the tool point, in the
    /// tool frame: force x, y, z in N, then moment x, y, z in N m; `None`
    /// from a bridge whose sensor reads along the surface normal only. When
    /// given, `contact_force_n` is the surface normal dotted with its force
    /// (docs/CONTRACT.md, "Units, clocks and signs"). The runtime sets
    /// `WRENCH_VALID` from it.
    pub wrench: Option<[f64; 6]>,
    /// Whether the end effector touches the wall.
    pub in_contact: bool,
}

/// By hand, since the standard library has `Default` for arrays of up to
/// 32 elements only, not for `[f64; N]`: every number 0, no wrench, out of
/// contact (what the derive gave for the 2-joint reading).
impl<const N: usize> Default for Measured<N> {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            q_rad: [0.0; N],
            dq_rad_s: [0.0; N],
            contact_force_n: 0.0,
            wrench: None,
            in_contact: false,
        }
    }
}

impl<const N: usize> Measured<N> {
    /// The flags a reading sets by itself: `IN_CONTACT` and `WRENCH_VALID`.
    pub fn flags(&self) -> u16 {
        let mut flags = 0;
        if self.in_contact {
            flags |= state_flags::IN_CONTACT;
        }
        if self.wrench.is_some() {
            flags |= state_flags::WRENCH_VALID;
        }
        flags
    }

    /// The joint state that carries this reading (docs/CONTRACT.md,
    /// `JointState`): `flags` (the runtime's, with [`Self::flags`] among
    /// them), `sequence`, `last_command_sequence` and `stamp_ns` as given,
    /// the joints in the first `N` slots, the wrench or zeros. What the
    /// runtime publishes, and what `nncomp sim` hands its controller.
    /// Real-time safe.
    pub fn joint_state(
        &self,
        flags: u16,
        sequence: u64,
        last_command_sequence: u64,
        stamp_ns: u64,
    ) -> JointState {
        JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence,
            last_command_sequence,
            stamp_ns,
            time_s: self.time_s,
            joint_count: wire_joint_count::<N>(),
            reserved: 0,
            q_rad: padded(self.q_rad),
            dq_rad_s: padded(self.dq_rad_s),
            contact_force_n: self.contact_force_n,
            wrench: self.wrench.unwrap_or([0.0; 6]),
        }
    }

    /// Whether every number is finite (the runtime refuses anything else).
    pub fn is_finite(&self) -> bool {
        self.time_s.is_finite()
            && self.q_rad.iter().all(|x| x.is_finite())
            && self.dq_rad_s.iter().all(|x| x.is_finite())
            && self.contact_force_n.is_finite()
            && self.wrench.is_none_or(|w| w.iter().all(|x| x.is_finite()))
    }
}

/// What went wrong in [`Bridge::read`] or [`Bridge::write`]. The text is a
/// fixed string, so that returning it allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Fault {
    /// This sample failed; the runtime applies the safe torque and goes on.
    #[error("transient bridge fault: {0}")]
    Transient(&'static str),
    /// The hardware cannot go on; the runtime stops.
    #[error("fatal bridge fault: {0}")]
    Fatal(&'static str),
}

/// A lifecycle step failed (not on the real-time path, so it may say more).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bridge {step} failed: {message}")]
pub struct BridgeError {
    /// `configure`, `activate` or `deactivate`.
    pub step: &'static str,
    /// What went wrong.
    pub message: String,
}

/// The hardware side of a plant of `N` joints, the five-bar's 2 by default
/// (see the module docs). `N` is 1 to [`MAX_JOINTS`]
/// ([`wire_joint_count`]).
pub trait Bridge<const N: usize = 2> {
    /// A short name for logs and the summary (`sim`, `mock`, `ethercat`).
    fn name(&self) -> &'static str;

    /// Unconfigured to inactive: open the device, check it is the expected
    /// robot, load its parameters. Afterwards `read` works and no torque is
    /// applied. Not real-time.
    fn configure(&mut self) -> Result<(), BridgeError> {
        Ok(())
    }

    /// Inactive to active: enable the drives; from now on `write` applies
    /// torque. Not real-time.
    fn activate(&mut self) -> Result<(), BridgeError> {
        Ok(())
    }

    /// The state at this sample instant: the joints after the torque of the
    /// last `write` was held over one sample period.
    ///
    /// Real-time: no allocation, no locks, no blocking beyond the device's
    /// own bus cycle, no logging.
    fn read(&mut self) -> Result<Measured<N>, Fault>;

    /// Hold `torque_nm` (N m, the contract's signs, one per joint) over the
    /// next sample. The runtime has validated it: finite and each joint
    /// within the torque limit. The
    /// simulator integrates one sample here.
    ///
    /// Real-time, as [`Bridge::read`].
    fn write(&mut self, torque_nm: [f64; N]) -> Result<(), Fault>;

    /// The torque that holds the device where it is against gravity, N m
    /// (the contract's signs), which the runtime adds to its safe torque
    /// (docs/SAFETY.md, "The safe torque"): what a real arm's drive does in
    /// gravity compensation, so that an arm without a valid command stays
    /// where it is instead of falling. The default is none: the five-bar
    /// moves in a horizontal plane, and a device that holds itself (brakes,
    /// its own drive) needs none from the runtime. The simulated URDF arm
    /// gives `g(q)` of its true chain at the current sample instant.
    /// Real-time, as [`Bridge::read`].
    fn holding_torque(&self) -> [f64; N] {
        [0.0; N]
    }

    /// Active to inactive: disable the drives (brakes on, if any). The
    /// runtime has written the safe torque just before. Not real-time.
    fn deactivate(&mut self) -> Result<(), BridgeError> {
        Ok(())
    }
}
