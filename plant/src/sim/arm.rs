//! A URDF arm on its plane, simulated: the chain's constrained dynamics
//! (CRBA, RNEA: `nncomp_core::model::chain`) against the rigid plane
//! (eqs. 1-6, with projection) or a compliant one, read by the five-bar's
//! sensor models, with a normal-force or a 6-axis force/torque sensor at
//! the tool. [`ArmSim`] is one [`Bridge`] of `N` joints
//! (`nncomp-plant --bridge sim` for `[robot] model = "urdf"`), and the
//! in-process simulator (`nncomp sim`) drives the same value, so a lockstep
//! run through both processes computes the same numbers to the last bit.

use nalgebra::SVector;

use nncomp_core::model::chain::SerialChain;
use nncomp_core::model::constrained_arm::{ConstrainedArm, ConstrainedArmError};

use super::bridge_fault;
use super::compliant::CompliantPlant;
use super::contact::{ContactConfig, ContactModel};
use super::integrator::{ConstrainedPlant, PlantFault, PlantState};
use super::sensors::{ForceSensor, SensorConfig, Sensors};
use crate::bridge::{Bridge, Fault, Measured};

/// The true arm on the rigid plane.
pub type ArmPlant<const N: usize, const P: usize> =
    ConstrainedPlant<SerialChain<N>, ConstrainedArm<N, P>, N, 1, P>;

/// The true arm against the configured plane (`[plant.contact] model`).
#[derive(Debug, Clone)]
pub enum ArmWall<const N: usize, const P: usize> {
    /// The rigid, bilateral plane (eqs. 2-6), with projection.
    Rigid(ArmPlant<N, P>),
    /// A compliant, unilateral plane (`nncomp_plant::sim::compliant`).
    Compliant(CompliantArm<N, P>),
}

/// The true arm against a compliant plane.
pub type CompliantArm<const N: usize, const P: usize> =
    CompliantPlant<SerialChain<N>, ConstrainedArm<N, P>, N, P>;

impl<const N: usize, const P: usize> ArmWall<N, P> {
    /// The true state at the current sample instant.
    pub fn state(&self) -> &PlantState<N, 1> {
        match self {
            Self::Rigid(p) => p.state(),
            Self::Compliant(p) => p.state(),
        }
    }

    /// Advances one sample under the held torque `u`. Real-time safe.
    pub fn step(&mut self, u: &SVector<f64, N>) -> Result<&PlantState<N, 1>, PlantFault> {
        match self {
            Self::Rigid(p) => p.step(u),
            Self::Compliant(p) => p.step(u),
        }
    }

    /// Whether the tool touches the plane.
    pub fn in_contact(&self) -> bool {
        match self {
            Self::Rigid(_) => true,
            Self::Compliant(p) => p.in_contact(),
        }
    }
}

/// What the plant side of an arm loop takes of `[plant]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlantConfig {
    /// RK4 steps per sample on the rigid plane.
    pub substeps: u32,
    /// The start off the plane along its normal, m (compliant plane).
    pub initial_gap_m: f64,
    /// The plane's model and its law (`[plant.contact]`).
    pub contact: ContactConfig,
    /// The sensor models (`[plant.sensors]`).
    pub sensors: SensorConfig,
}

impl ArmPlantConfig {
    /// The rigid plane with `substeps` RK4 steps, exact sensors.
    pub fn rigid(substeps: u32) -> Self {
        Self {
            substeps,
            initial_gap_m: 0.0,
            contact: ContactConfig::default(),
            sensors: SensorConfig::default(),
        }
    }
}

/// The simulated arm: its physics against the plane, and the sensors that
/// read it (see the module docs).
#[derive(Debug, Clone)]
pub struct ArmSim<const N: usize, const P: usize> {
    wall: ArmWall<N, P>,
    sensors: Sensors<N>,
    /// What the force sensor reads (`[plant.sensors] force_sensor`).
    force_sensor: ForceSensor,
    /// The arm's exact kinematics, for the wrench at the tool.
    arm: ConstrainedArm<N, P>,
}

impl<const N: usize, const P: usize> ArmSim<N, P> {
    /// `arm` (its true chain), started at rest at its home moved
    /// `plant.initial_gap_m` off the plane (and projected on the plane
    /// when it is rigid), against the plane and with the sensors of
    /// `plant`, sampled every `sample_period_s`. Set-up only.
    pub fn new(
        arm: ConstrainedArm<N, P>,
        plant: &ArmPlantConfig,
        sample_period_s: f64,
    ) -> Result<Self, ConstrainedArmError> {
        let arm = arm.with_home_off_surface(plant.initial_gap_m)?;
        let truth = *arm.chain();
        let wall = match plant.contact.model {
            ContactModel::Rigid => ArmWall::Rigid(ConstrainedPlant::new(
                truth,
                arm,
                sample_period_s,
                plant.substeps,
                arm.home(),
            )),
            ContactModel::Compliant => ArmWall::Compliant(CompliantPlant::new(
                truth,
                arm,
                plant.contact.law(),
                sample_period_s,
                plant.contact.substeps,
                arm.home(),
            )),
        };
        Ok(Self {
            wall,
            sensors: Sensors::new(plant.sensors, sample_period_s),
            force_sensor: plant.sensors.force_sensor,
            arm,
        })
    }

    /// The true state at the current sample instant.
    pub fn state(&self) -> &PlantState<N, 1> {
        self.wall.state()
    }

    /// The torque that holds the arm against gravity where it is: `g(q)`
    /// of its true chain ([`Bridge::holding_torque`]).
    pub fn holding(&self) -> SVector<f64, N> {
        self.arm.chain().gravity_torque(&self.state().q)
    }

    /// The true arm against its plane.
    pub fn wall(&self) -> &ArmWall<N, P> {
        &self.wall
    }

    /// The arm's exact kinematics on its plane (its home moved off the
    /// plane by the gap).
    pub fn arm(&self) -> &ConstrainedArm<N, P> {
        &self.arm
    }

    /// What the sensors report at the current sample instant; call once per
    /// sample (noise and the velocity estimate have memory). With
    /// `force_sensor = "six-axis"` the reading carries the wrench the
    /// surface exerts on the tool, in the tool frame (`R^T lambda n` with
    /// the sensor's noise on each axis), and `contact_force_n` is its
    /// projection on the normal at the measured angles, `n . R(q) f`
    /// (docs/CONTRACT.md); otherwise the normal sensor's reading and no
    /// wrench. Real-time safe.
    pub fn measure(&mut self) -> Measured<N> {
        let s = *self.wall.state();
        let reading = self.sensors.read(&s);
        let (contact_force_n, wrench) = match self.force_sensor {
            ForceSensor::Normal => (reading.contact_force_n, None),
            ForceSensor::SixAxis => {
                let wrench = self
                    .sensors
                    .read_wrench(&self.arm.tool_wrench(&s.q, s.lambda[0]));
                (self.arm.normal_force(&reading.q, &wrench), Some(wrench))
            }
        };
        Measured {
            time_s: s.t_s,
            q_rad: reading.q.into(),
            dq_rad_s: reading.dq.into(),
            contact_force_n,
            wrench,
            in_contact: self.wall.in_contact(),
        }
    }

    /// Advances one sample under the held torque `u`. Real-time safe.
    pub fn step(&mut self, u: &SVector<f64, N>) -> Result<&PlantState<N, 1>, PlantFault> {
        self.wall.step(u)
    }
}

impl<const N: usize, const P: usize> Bridge<N> for ArmSim<N, P> {
    fn name(&self) -> &'static str {
        "sim"
    }

    /// What the simulated sensors read at the current sample instant.
    fn read(&mut self) -> Result<Measured<N>, Fault> {
        Ok(self.measure())
    }

    /// Integrates one sample under `torque_nm` held constant. Real-time
    /// safe: a bounded number of flops, no allocation.
    fn write(&mut self, torque_nm: [f64; N]) -> Result<(), Fault> {
        self.step(&SVector::<f64, N>::from(torque_nm))
            .map(|_| ())
            .map_err(bridge_fault)
    }

    /// `g(q)` of the true chain at the current sample instant (RNEA at
    /// rest; stack only).
    fn holding_torque(&self) -> [f64; N] {
        self.holding().into()
    }
}
