//! Turns a validated [`Config`] into the five-bar plant and control law.
//! The in-process simulator and the two processes build through here, so
//! that they run the same objects from the same file.

use nalgebra::{Vector1, Vector2};

use crate::compensator::{Compensator, CompensatorSpec};
use crate::config::Config;
use crate::control_law::{ControlLaw, Gains, Guards, NnWiring};
use crate::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use crate::model::ConstraintKinematics;
use crate::plant::ConstrainedPlant;

/// The paper's plant: the true five-bar on the wall.
pub type FiveBarPlant = ConstrainedPlant<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;
/// The paper's controller: nominal five-bar dynamics, exact kinematics.
pub type FiveBarLaw = ControlLaw<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;

/// The joint angles at rest at `plant.initial_position_m` on the wall, on
/// the configured elbow branch; `None` if unreachable or singular.
pub fn initial_configuration(config: &Config) -> Option<Vector2<f64>> {
    let q = config
        .robot
        .inverse_kinematics_on_constraint(&Vector1::new(config.plant.initial_position_m))?;
    (FiveBarKinematics::singularity_measure(&q).abs() > 1e-3).then_some(q)
}

/// The plant of `config`, at rest at its initial position.
pub fn plant(config: &Config) -> FiveBarPlant {
    let q0 = initial_configuration(config).expect("validated config has a reachable start");
    ConstrainedPlant::new(
        config.plant.dynamics,
        config.robot,
        config.run.sample_period_s,
        config.plant.substeps,
        q0,
    )
}

/// How the NN of `config` is wired.
pub fn nn_wiring(config: &Config) -> NnWiring {
    let nn = &config.controller.nn;
    NnWiring {
        input: nn.input,
        taps: nn.taps,
        project_output: nn.project_output,
    }
}

/// The compensator of `config`, or `None` when `controller.nn.enabled` is off.
pub fn compensator(config: &Config) -> Option<Compensator<2>> {
    let nn = &config.controller.nn;
    nn.enabled.then(|| {
        Compensator::new(CompensatorSpec {
            inputs: nn_wiring(config).input_count(1),
            hidden: nn.hidden,
            activation: nn.activation,
            gamma1: nn.gamma1,
            gamma2: nn.gamma2,
            sample_period_s: config.run.sample_period_s,
            init: nn.init,
            init_range: nn.init_range,
            seed: nn.seed,
            weight_norm_bound: nn.weight_norm_bound,
        })
    })
}

/// The control law of `config`.
pub fn control_law(config: &Config) -> FiveBarLaw {
    let c = &config.controller;
    ControlLaw::new(
        c.nominal,
        config.robot,
        Gains {
            lambda1: c.lambda1,
            lambda2: c.lambda2,
            k_d: c.k_d,
            k_f: c.k_f,
        },
        config.run.sample_period_s,
        nn_wiring(config),
        compensator(config),
    )
    .with_guards(Guards {
        max_position_error_m: c.max_position_error_m,
        min_jacobian_det: c.min_jacobian_det,
    })
}
