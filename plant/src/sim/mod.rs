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

pub mod integrator;

use nalgebra::{Vector1, Vector2};

use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::model::ConstraintKinematics;
use nncomp_core::settings::RunConfig;

use crate::bridge::{Bridge, Fault, Measured};
use crate::settings::PlantConfig;
use integrator::{ConstrainedPlant, PlantFault};

/// The paper's plant: the true five-bar on the wall.
pub type FiveBarPlant = ConstrainedPlant<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;

/// Smallest `|sin(q1 - q2)|` of a start configuration; closer to a
/// singularity the constrained dynamics are ill-conditioned.
const MIN_START_SINGULARITY_MEASURE: f64 = 1e-3;

/// The joint angles at rest at `position_m` along the wall, on the elbow
/// branch of `robot`; `None` if unreachable or singular.
pub fn initial_configuration(robot: &FiveBarKinematics, position_m: f64) -> Option<Vector2<f64>> {
    let q = robot.inverse_kinematics_on_constraint(&Vector1::new(position_m))?;
    (FiveBarKinematics::singularity_measure(&q).abs() > MIN_START_SINGULARITY_MEASURE).then_some(q)
}

/// The simulated plant of `plant` on `robot` with the sample period of
/// `run`, at rest at its initial position (the config must be validated).
pub fn plant(plant: &PlantConfig, robot: &FiveBarKinematics, run: &RunConfig) -> FiveBarPlant {
    let q0 = initial_configuration(robot, plant.initial_position_m)
        .expect("validated config has a reachable start");
    ConstrainedPlant::new(
        plant.dynamics,
        *robot,
        run.sample_period_s,
        plant.substeps,
        q0,
    )
}

/// The simulated five-bar as a bridge.
pub struct SimBridge {
    plant: FiveBarPlant,
}

impl SimBridge {
    /// A bridge around `plant`.
    pub fn new(plant: FiveBarPlant) -> Self {
        Self { plant }
    }

    /// The integrator inside.
    pub fn plant(&self) -> &FiveBarPlant {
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
            in_contact: true,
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
