//! The simulated five-bar on its wall, as one [`Bridge`]: the plant that
//! stands in for the robot (`nncomp-plant --bridge sim`, the default).
//!
//! [`integrator`] integrates the constrained dynamics of eqs. (1)-(6) over
//! one sample under a held torque; [`SimBridge`] wraps it in the bridge
//! lifecycle: [`Bridge::write`] integrates one sample, [`Bridge::read`]
//! returns the state and the force sensor's reading at the sample instant.
//! The in-process simulator (`nncomp sim`) drives the same integrator
//! directly, so a lockstep run through both processes computes the same
//! numbers to the last bit.

pub mod compliant;
pub mod contact;
pub mod integrator;

use nalgebra::{Vector1, Vector2};

use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::model::ConstraintKinematics;
use nncomp_core::settings::RunConfig;

use crate::bridge::{Bridge, Fault, Measured};
use crate::settings::PlantConfig;
use compliant::CompliantPlant;
use contact::ContactModel;
use integrator::{ConstrainedPlant, PlantFault, PlantState};

/// The paper's plant: the true five-bar on the rigid wall.
pub type FiveBarPlant = ConstrainedPlant<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;

/// The true five-bar against a compliant wall.
pub type CompliantFiveBar = CompliantPlant<FiveBarDynamics, FiveBarKinematics, 2, 1>;

/// The simulated five-bar with the wall model of `[plant.contact]`.
#[derive(Debug, Clone)]
pub enum SimPlant {
    /// The rigid, bilateral wall (eqs. 2-6): always in contact.
    Rigid(FiveBarPlant),
    /// A compliant, unilateral wall.
    Compliant(CompliantFiveBar),
}

impl SimPlant {
    /// The state and force reading at the current sample instant.
    pub fn state(&self) -> &PlantState<2, 1> {
        match self {
            Self::Rigid(p) => p.state(),
            Self::Compliant(p) => p.state(),
        }
    }

    /// Advances one sample under the held torque `u`. Real-time safe.
    pub fn step(&mut self, u: &Vector2<f64>) -> Result<&PlantState<2, 1>, PlantFault> {
        match self {
            Self::Rigid(p) => p.step(u),
            Self::Compliant(p) => p.step(u),
        }
    }

    /// Whether the end effector touches the wall.
    pub fn in_contact(&self) -> bool {
        match self {
            Self::Rigid(_) => true,
            Self::Compliant(p) => p.in_contact(),
        }
    }

    /// The true dynamics.
    pub fn dynamics(&self) -> &FiveBarDynamics {
        match self {
            Self::Rigid(p) => p.dynamics(),
            Self::Compliant(p) => p.dynamics(),
        }
    }

    /// The kinematics of the wall.
    pub fn kinematics(&self) -> &FiveBarKinematics {
        match self {
            Self::Rigid(p) => p.kinematics(),
            Self::Compliant(p) => p.kinematics(),
        }
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy(&self) -> f64 {
        match self {
            Self::Rigid(p) => p.kinetic_energy(),
            Self::Compliant(p) => p.kinetic_energy(),
        }
    }

    /// Overwrites position and velocity (the rigid wall projects them onto
    /// the constraint), keeping time; for tests.
    pub fn set_motion(&mut self, q: Vector2<f64>, dq: Vector2<f64>) {
        match self {
            Self::Rigid(p) => p.set_motion(q, dq),
            Self::Compliant(p) => p.set_motion(q, dq),
        }
    }
}

/// Smallest `|sin(q1 - q2)|` of a start configuration; closer to a
/// singularity the constrained dynamics are ill-conditioned.
const MIN_START_SINGULARITY_MEASURE: f64 = 1e-3;

/// The joint angles at rest at `position_m` along the wall, on the elbow
/// branch of `robot`; `None` if unreachable or singular.
pub fn initial_configuration(robot: &FiveBarKinematics, position_m: f64) -> Option<Vector2<f64>> {
    initial_configuration_off_wall(robot, position_m, 0.0)
}

/// The joint angles at rest at `position_m` along the wall and `gap_m` off
/// it (on the free side, +x); `None` if unreachable or singular.
pub fn initial_configuration_off_wall(
    robot: &FiveBarKinematics,
    position_m: f64,
    gap_m: f64,
) -> Option<Vector2<f64>> {
    let shifted = FiveBarKinematics {
        wall_x_m: robot.wall_x_m + gap_m,
        ..*robot
    };
    let q = shifted.inverse_kinematics_on_constraint(&Vector1::new(position_m))?;
    (FiveBarKinematics::singularity_measure(&q).abs() > MIN_START_SINGULARITY_MEASURE).then_some(q)
}

/// The simulated plant of `plant` on `robot` with the sample period of
/// `run`, at rest at its initial position, against the configured wall
/// (the config must be validated).
pub fn plant(plant: &PlantConfig, robot: &FiveBarKinematics, run: &RunConfig) -> SimPlant {
    let q0 = initial_configuration_off_wall(robot, plant.initial_position_m, plant.initial_gap_m)
        .expect("validated config has a reachable start");
    match plant.contact.model {
        ContactModel::Rigid => SimPlant::Rigid(ConstrainedPlant::new(
            plant.dynamics,
            *robot,
            run.sample_period_s,
            plant.substeps,
            q0,
        )),
        ContactModel::Compliant => SimPlant::Compliant(CompliantPlant::new(
            plant.dynamics,
            *robot,
            plant.contact.law(),
            run.sample_period_s,
            plant.substeps,
            q0,
        )),
    }
}

/// The simulated five-bar as a bridge.
pub struct SimBridge {
    plant: SimPlant,
}

impl SimBridge {
    /// A bridge around `plant`.
    pub fn new(plant: SimPlant) -> Self {
        Self { plant }
    }

    /// The integrator inside.
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }
}

impl Bridge for SimBridge {
    fn name(&self) -> &'static str {
        "sim"
    }

    /// The state and the force sensor at the current sample instant (the
    /// rigid wall: always in contact).
    fn read(&mut self) -> Result<Measured, Fault> {
        let s = self.plant.state();
        Ok(Measured {
            time_s: s.t_s,
            q_rad: [s.q[0], s.q[1]],
            dq_rad_s: [s.dq[0], s.dq[1]],
            contact_force_n: s.lambda[0],
            in_contact: self.plant.in_contact(),
        })
    }

    /// Integrates one sample under `torque_nm` held constant. Real-time
    /// safe: a bounded number of flops, no allocation.
    fn write(&mut self, torque_nm: [f64; 2]) -> Result<(), Fault> {
        let u = Vector2::new(torque_nm[0], torque_nm[1]);
        self.plant
            .step(&u)
            .map(|_| ())
            .map_err(|fault| match fault {
                PlantFault::NonFiniteTorque(_) => {
                    Fault::Fatal("non-finite torque reached the simulator")
                }
                PlantFault::Singular { .. } => {
                    Fault::Fatal("singular dynamics (M or J M^-1 J^T not invertible)")
                }
                PlantFault::Diverged { .. } => Fault::Fatal("the simulated state diverged"),
            })
    }
}
