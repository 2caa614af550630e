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

pub mod arm;
pub mod compliant;
pub mod contact;
pub mod integrator;
pub mod sensors;

use nalgebra::{Vector1, Vector2};

use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::model::surface::Line;
use nncomp_core::model::ConstraintKinematics;
use nncomp_core::settings::RunConfig;

use crate::bridge::{Bridge, Fault, Measured};
use compliant::CompliantPlant;
use contact::{ContactConfig, ContactModel};
use integrator::{ConstrainedPlant, PlantFault, PlantState};
use sensors::{SensorConfig, Sensors};

/// The paper's plant: the true five-bar on the rigid wall.
pub type FiveBarPlant = ConstrainedPlant<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;

/// The true five-bar against a compliant wall.
pub type CompliantFiveBar = CompliantPlant<FiveBarDynamics, FiveBarKinematics, 2, 1>;

/// The wall model of `[plant.contact]` and its integrator.
#[derive(Debug, Clone)]
pub enum Wall {
    /// The rigid, bilateral wall (eqs. 2-6): always in contact.
    Rigid(FiveBarPlant),
    /// A compliant, unilateral wall.
    Compliant(CompliantFiveBar),
}

/// The simulated five-bar: its physics against the configured wall, and
/// the sensors that read it (`[plant.sensors]`).
#[derive(Debug, Clone)]
pub struct SimPlant {
    wall: Wall,
    sensors: Sensors,
}

impl SimPlant {
    /// A simulated robot of `wall` read by `sensors`.
    pub fn new(wall: Wall, sensors: Sensors) -> Self {
        Self { wall, sensors }
    }

    /// The true state and contact force at the current sample instant.
    pub fn state(&self) -> &PlantState<2, 1> {
        match &self.wall {
            Wall::Rigid(p) => p.state(),
            Wall::Compliant(p) => p.state(),
        }
    }

    /// What the sensors report at the current sample instant; call once per
    /// sample (noise and the velocity estimate have memory). With the
    /// sensors off it is the true state, bit for bit. The wrench is the
    /// wall's force on the end effector, the reading `lambda` along the
    /// surface normal `n` (base frame, which is the five-bar's tool frame),
    /// with no moment: `n . force = lambda`. Real-time safe.
    pub fn measure(&mut self) -> Measured {
        let in_contact = self.in_contact();
        let state = *self.state();
        let mut m = self.sensors.measure(&state, in_contact);
        m.wrench = Some(wall_wrench(&self.kinematics().surface, m.contact_force_n));
        m
    }

    /// Advances one sample under the held torque `u`. Real-time safe.
    pub fn step(&mut self, u: &Vector2<f64>) -> Result<&PlantState<2, 1>, PlantFault> {
        match &mut self.wall {
            Wall::Rigid(p) => p.step(u),
            Wall::Compliant(p) => p.step(u),
        }
    }

    /// Whether the end effector touches the wall.
    pub fn in_contact(&self) -> bool {
        match &self.wall {
            Wall::Rigid(_) => true,
            Wall::Compliant(p) => p.in_contact(),
        }
    }

    /// The true dynamics.
    pub fn dynamics(&self) -> &FiveBarDynamics {
        match &self.wall {
            Wall::Rigid(p) => p.dynamics(),
            Wall::Compliant(p) => p.dynamics(),
        }
    }

    /// The kinematics of the wall.
    pub fn kinematics(&self) -> &FiveBarKinematics {
        match &self.wall {
            Wall::Rigid(p) => p.kinematics(),
            Wall::Compliant(p) => p.kinematics(),
        }
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy(&self) -> f64 {
        match &self.wall {
            Wall::Rigid(p) => p.kinetic_energy(),
            Wall::Compliant(p) => p.kinetic_energy(),
        }
    }

    /// Overwrites position and velocity (the rigid wall projects them onto
    /// the constraint), keeping time; for tests.
    pub fn set_motion(&mut self, q: Vector2<f64>, dq: Vector2<f64>) {
        match &mut self.wall {
            Wall::Rigid(p) => p.set_motion(q, dq),
            Wall::Compliant(p) => p.set_motion(q, dq),
        }
    }
}

/// The wrench a line exerts on a planar tool pressing on it with
/// `lambda_n` (positive when pressing): force `lambda n` in the x-y plane,
/// no moment.
pub fn wall_wrench(surface: &Line, lambda_n: f64) -> [f64; 6] {
    let n = surface.normal;
    [lambda_n * n.x, lambda_n * n.y, 0.0, 0.0, 0.0, 0.0]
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
/// it on the tool's side (along the surface's normal); `None` if
/// unreachable or singular.
pub fn initial_configuration_off_wall(
    robot: &FiveBarKinematics,
    position_m: f64,
    gap_m: f64,
) -> Option<Vector2<f64>> {
    let shifted = robot.with_surface(robot.surface.shifted(gap_m));
    let q = shifted.inverse_kinematics_on_constraint(&Vector1::new(position_m))?;
    (FiveBarKinematics::singularity_measure(&q).abs() > MIN_START_SINGULARITY_MEASURE).then_some(q)
}

/// What the simulator takes of `[plant]` (`PlantConfig::sim_params`), so
/// that the simulator depends on no configuration file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimParams {
    /// The true dynamics, eq. (43).
    pub dynamics: FiveBarDynamics,
    /// RK4 steps per sample on the rigid wall.
    pub substeps: u32,
    /// The start along the wall, m.
    pub initial_position_m: f64,
    /// The start off the wall on the tool's side, m (compliant wall).
    pub initial_gap_m: f64,
    /// The wall model and its law.
    pub contact: ContactConfig,
    /// The sensor models.
    pub sensors: SensorConfig,
}

/// The start of `plant` on `robot`: at rest at `plant.initial_position_m`
/// along the wall, `plant.initial_gap_m` off it on the tool's side; `None`
/// if unreachable or singular.
pub fn start_configuration(plant: &SimParams, robot: &FiveBarKinematics) -> Option<Vector2<f64>> {
    initial_configuration_off_wall(robot, plant.initial_position_m, plant.initial_gap_m)
}

/// The simulated plant of `plant` on `robot` with the sample period of
/// `run`, at rest at its initial position, against the configured wall
/// (the config must be validated).
pub fn plant(plant: &SimParams, robot: &FiveBarKinematics, run: &RunConfig) -> SimPlant {
    let q0 = start_configuration(plant, robot).expect("validated config has a reachable start");
    let wall = match plant.contact.model {
        ContactModel::Rigid => Wall::Rigid(ConstrainedPlant::new(
            plant.dynamics,
            *robot,
            run.sample_period_s,
            plant.substeps,
            q0,
        )),
        ContactModel::Compliant => Wall::Compliant(CompliantPlant::new(
            plant.dynamics,
            *robot,
            plant.contact.law(),
            run.sample_period_s,
            plant.contact.substeps,
            q0,
        )),
    };
    SimPlant::new(wall, Sensors::new(plant.sensors, run.sample_period_s))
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

    /// What the simulated sensors read at the current sample instant (the
    /// rigid wall: always in contact).
    fn read(&mut self) -> Result<Measured, Fault> {
        Ok(self.plant.measure())
    }

    /// Integrates one sample under `torque_nm` held constant. Real-time
    /// safe: a bounded number of flops, no allocation.
    fn write(&mut self, torque_nm: [f64; 2]) -> Result<(), Fault> {
        let u = Vector2::new(torque_nm[0], torque_nm[1]);
        self.plant.step(&u).map(|_| ()).map_err(bridge_fault)
    }
}

/// The bridge's fault for a simulator's: every one is fatal.
pub(crate) fn bridge_fault(fault: PlantFault) -> Fault {
    match fault {
        PlantFault::NonFiniteTorque(_) => Fault::Fatal("non-finite torque reached the simulator"),
        PlantFault::Singular { .. } => {
            Fault::Fatal("singular dynamics (M or J M^-1 J^T not invertible)")
        }
        PlantFault::Diverged { .. } => Fault::Fatal("the simulated state diverged"),
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use super::*;

    /// docs/CONTRACT.md, `JointState`: with `WRENCH_VALID`, the normal
    /// dotted with the wrench's force is `contact_force_n`, whichever way
    /// the surface faces; the planar wall exerts no moment.
    #[test]
    fn the_wall_wrench_is_lambda_along_the_normal() {
        assert_eq!(
            wall_wrench(&Line::PAPER, 10.5),
            [10.5, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
        let a = 0.3_f64;
        let inclined = Line {
            point: Vector2::new(0.5, 0.1),
            normal: Vector2::new(-a.cos(), a.sin()),
        };
        for lambda in [0.0, 3.25, -1.0] {
            let w = wall_wrench(&inclined, lambda);
            let along = inclined.normal.x * w[0] + inclined.normal.y * w[1];
            assert!((along - lambda).abs() < 1e-12, "{w:?}");
            assert_eq!(&w[2..], &[0.0; 4]);
        }
    }

    #[test]
    fn the_sim_bridge_reads_the_wrench_of_its_wall() {
        let params = SimParams {
            dynamics: FiveBarDynamics::PAPER,
            substeps: 4,
            initial_position_m: 0.35,
            initial_gap_m: 0.0,
            contact: ContactConfig::default(),
            sensors: SensorConfig::default(),
        };
        let mut p = plant(&params, &FiveBarKinematics::PAPER, &RunConfig::default());
        p.step(&Vector2::new(1.0, -2.0)).expect("one sample");
        let m = p.measure();
        assert_eq!(
            m.wrench,
            Some(wall_wrench(&Line::PAPER, m.contact_force_n)),
            "{m:?}"
        );
    }
}
