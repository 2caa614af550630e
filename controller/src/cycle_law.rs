//! What the controller loop runs each cycle, whatever the robot: the law
//! of `N` joints and `P` free task coordinates (eqs. 24-41) with its
//! desired motion, reading its measurement from the wire's joint state.
//!
//! The loop (`crate::controller_loop`) knows the wire, the clock and the
//! plant; a [`CycleLaw`] knows the robot. The five-bar's ([`FiveBarCycle`])
//! and a URDF arm's ([`ArmCycle`]) are the same [`Steered`] law, chosen
//! once at load, so the loop is compiled once per joint count and its cycle
//! stays allocation-free and fixed-size.

use nalgebra::SVector;

use nncomp_core::model::chain::SerialChain;
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::model::{ConstraintKinematics, RobotDynamics};
use nncomp_core::plane_motion::{DesiredMotion, PlaneMotion};
use nncomp_core::trajectory::{Desired, SineTrajectory};
use nncomp_core::wire::{first, state_flags, JointState, MAX_JOINTS};

use crate::compensator::FreezeReason;
use crate::control_law::{ControlFault, ControlLaw, ControlOutput, Measurement};
use crate::phases::PhaseChange;
use crate::tracking::{LawTally, Record, Tracker};

/// How a law reads the contact force of a joint state.
pub trait ForceReading<const N: usize> {
    /// `lambda`, N, positive pressing, from `state` at the measured angles
    /// `q`: the state's `contact_force_n`, or a projection of its wrench.
    fn contact_force(&self, state: &JointState, q: &SVector<f64, N>) -> f64;
}

impl ForceReading<2> for FiveBarKinematics {
    /// The five-bar reads `contact_force_n`, whatever else the state
    /// carries (its simulator's wrench is `lambda n`, the same number).
    fn contact_force(&self, state: &JointState, _q: &SVector<f64, 2>) -> f64 {
        state.contact_force_n
    }
}

impl<const N: usize, const P: usize> ForceReading<N> for ConstrainedArm<N, P> {
    /// A URDF arm projects the wrench on the surface normal when the state
    /// carries one (`WRENCH_VALID`: a 6-axis sensor at the tool, the force
    /// in the tool frame), `n . R(q) f`, with the controller's own
    /// kinematics at the measured angles; otherwise it reads
    /// `contact_force_n` (docs/CONTRACT.md, "Units, clocks and signs").
    fn contact_force(&self, state: &JointState, q: &SVector<f64, N>) -> f64 {
        if state.has(state_flags::WRENCH_VALID) {
            self.normal_force(q, &state.wrench)
        } else {
            state.contact_force_n
        }
    }
}

/// The law behind the controller loop (see the module docs). Every method
/// but `Clone`'s is real-time safe.
pub trait CycleLaw: Clone {
    /// The joints it commands: the `joint_count` of the states it takes
    /// and of the commands it sends.
    const JOINTS: u32;

    /// The constraint `Phi` at the state's angles, m, signed: negative
    /// into the wall (the plausibility check's).
    fn constraint_m(&self, state: &JointState) -> f64;

    /// The law on `state` against the desired values at `desired_at_s`
    /// (the state's time; the warm-up looks a sample ahead): the torque
    /// and what the statistics and the telemetry take.
    fn step(&mut self, state: &JointState, desired_at_s: f64) -> Result<Record, ControlFault>;

    /// The plant clipped the last torque (anti-windup).
    fn note_saturated(&mut self, saturated: bool);
    /// Whether the law has an NN.
    fn has_nn(&self) -> bool;
    /// Why the NN froze, if it did.
    fn nn_frozen(&self) -> Option<FreezeReason>;
    /// The norm of all NN weights (0 without NN).
    fn nn_weight_norm(&self) -> f64;
    /// A change of contact phase not yet taken.
    fn take_phase_change(&mut self) -> Option<PhaseChange>;
    /// Contacts made (1 without the phases: the law starts on the surface).
    fn contacts_made(&self) -> u32;
    /// Contacts lost (0 without the phases).
    fn contacts_lost(&self) -> u32;
    /// With the phases on, an error when no contact was ever made.
    fn check_contact_made(&self) -> Result<(), ControlFault>;
    /// Starts afresh (a plant came back), keeping the NN's weights or not.
    fn reset(&mut self, keep_weights: bool);
    /// What the run's summary takes from the law.
    fn tally(&self) -> LawTally;
    /// The tracker of this law's runs: from `window_from_s`, sampled every
    /// `period_s`, room for `cycles` samples when `record`.
    fn tracker(&self, window_from_s: f64, period_s: f64, cycles: u64, record: bool) -> Tracker;
}

/// The paper's law `ControlLaw<D, K, N, 1, P>` with its desired motion `T`.
#[derive(Debug, Clone)]
pub struct Steered<D, K, T, const N: usize, const P: usize> {
    /// The law, eqs. (24)-(41).
    pub law: ControlLaw<D, K, N, 1, P>,
    /// The desired motion.
    pub motion: T,
    /// The kinematics that read the force (the law's own).
    force: K,
    /// A URDF arm's runs: the path's coordinates the position error is
    /// taken along ([`Tracker::for_arm`]); `None` for the five-bar.
    arm_path: Option<usize>,
}

impl<D, K, T, const N: usize, const P: usize> Steered<D, K, T, N, P>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, 1, P> + ForceReading<N> + Clone,
    T: DesiredMotion<P>,
{
    /// `law` along `motion`; `force` reads the contact force (the law's
    /// kinematics).
    pub fn new(law: ControlLaw<D, K, N, 1, P>, motion: T, force: K) -> Self {
        Self {
            law,
            motion,
            force,
            arm_path: None,
        }
    }

    /// This law's runs summarised as a URDF arm's, the position error
    /// along the path's first `path` coordinates (2 for a circle).
    pub fn tracked_as_arm(mut self, path: usize) -> Self {
        self.arm_path = Some(path);
        self
    }

    /// The controller's measurement from a joint state: its time, the
    /// first `N` angles and speeds, and the contact force.
    pub fn measurement(&self, state: &JointState) -> Measurement<N, 1> {
        let q = SVector::<f64, N>::from(first::<N>(&state.q_rad));
        Measurement {
            t_s: state.time_s,
            q,
            dq: SVector::<f64, N>::from(first::<N>(&state.dq_rad_s)),
            lambda: SVector::<f64, 1>::new(self.force.contact_force(state, &q)),
        }
    }

    /// The law on a measurement against `desired`: what [`CycleLaw::step`]
    /// runs, and the in-process simulator too.
    pub fn update(
        &mut self,
        meas: &Measurement<N, 1>,
        desired: &Desired<P, 1>,
    ) -> Result<ControlOutput<N, 1, P>, ControlFault> {
        self.law.update(meas, desired)
    }
}

impl<D, K, T, const N: usize, const P: usize> CycleLaw for Steered<D, K, T, N, P>
where
    D: RobotDynamics<N> + Clone,
    K: ConstraintKinematics<N, 1, P> + ForceReading<N> + Clone,
    T: DesiredMotion<P> + Clone,
{
    const JOINTS: u32 = {
        assert!(N >= 1 && N <= MAX_JOINTS, "1 to wire::MAX_JOINTS joints");
        N as u32
    };

    fn constraint_m(&self, state: &JointState) -> f64 {
        let q = SVector::<f64, N>::from(first::<N>(&state.q_rad));
        self.law.constraint_m(&q)
    }

    fn step(&mut self, state: &JointState, desired_at_s: f64) -> Result<Record, ControlFault> {
        let meas = self.measurement(state);
        let desired = self.motion.at(desired_at_s);
        let out = self.law.update(&meas, &desired)?;
        Ok(Record::of(meas.t_s, &desired, meas.lambda[0], &out))
    }

    fn note_saturated(&mut self, saturated: bool) {
        self.law.note_saturated(saturated);
    }

    fn has_nn(&self) -> bool {
        self.law.has_nn()
    }

    fn nn_frozen(&self) -> Option<FreezeReason> {
        self.law.nn_frozen()
    }

    fn nn_weight_norm(&self) -> f64 {
        self.law.nn_weight_norm()
    }

    fn take_phase_change(&mut self) -> Option<PhaseChange> {
        self.law.take_phase_change()
    }

    fn contacts_made(&self) -> u32 {
        self.law.phases().map_or(1, |p| p.contacts_made())
    }

    fn contacts_lost(&self) -> u32 {
        self.law.phases().map_or(0, |p| p.contacts_lost())
    }

    fn check_contact_made(&self) -> Result<(), ControlFault> {
        self.law.check_contact_made()
    }

    fn reset(&mut self, keep_weights: bool) {
        self.law.reset(keep_weights);
    }

    fn tally(&self) -> LawTally {
        LawTally::of(&self.law)
    }

    fn tracker(&self, window_from_s: f64, period_s: f64, cycles: u64, record: bool) -> Tracker {
        let tracker = Tracker::new(window_from_s, period_s, cycles, record);
        match self.arm_path {
            Some(path) => tracker.for_arm(path),
            None => tracker,
        }
    }
}

/// The paper's controller: nominal five-bar dynamics, exact kinematics,
/// the sine of `[trajectory]`.
pub type FiveBarCycle = Steered<FiveBarDynamics, FiveBarKinematics, SineTrajectory, 2, 1>;

/// A URDF arm's controller: the nominal chain, the exact kinematics on the
/// plane, the motion on the plane.
pub type ArmCycle<const N: usize, const P: usize> =
    Steered<SerialChain<N>, ConstrainedArm<N, P>, PlaneMotion<P>, N, P>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::ControllerConfig;
    use nncomp_core::settings::RunConfig;
    use nncomp_core::wire::{padded, Checked, LAYOUT_VERSION};

    fn state(flags: u16) -> JointState {
        JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence: 12,
            last_command_sequence: 0,
            stamp_ns: 0,
            time_s: 0.25,
            joint_count: 2,
            reserved: 0,
            q_rad: padded([1.5, -0.5]),
            dq_rad_s: padded([0.125, 2.0]),
            contact_force_n: 9.75,
            wrench: [3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn the_five_bar_s_measurement_is_the_state_s_time_angles_speeds_and_force() {
        let robot = FiveBarKinematics::PAPER;
        let law = crate::build::five_bar_cycle(
            &ControllerConfig::default(),
            &robot,
            &RunConfig::default(),
            &SineTrajectory::default(),
        );
        assert_eq!(FiveBarCycle::JOINTS, 2);
        // The five-bar reads `contact_force_n`, with or without a wrench.
        for flags in [0, state_flags::WRENCH_VALID] {
            let m = law.measurement(&state(flags));
            assert_eq!(m.t_s, 0.25);
            assert_eq!(m.q, SVector::<f64, 2>::new(1.5, -0.5));
            assert_eq!(m.dq, SVector::<f64, 2>::new(0.125, 2.0));
            assert_eq!(m.lambda[0], 9.75);
        }
    }
}
