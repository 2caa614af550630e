//! Turns a validated `[controller]` section into the paper's control law
//! for the five-bar (or, [`law_for`], for any robot): nominal dynamics,
//! exact kinematics, the NN.

use nncomp_core::model::chain::{ChainDescription, ChainError, SerialChain};
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use nncomp_core::model::{ConstraintKinematics, RobotDynamics};
use nncomp_core::plane_motion::PlaneMotion;
use nncomp_core::settings::RunConfig;
use nncomp_core::trajectory::{PathShape, SineTrajectory};

use crate::compensator::{Compensator, CompensatorSpec, RobustUpdate};
use crate::control_law::{ControlLaw, Gains, Guards};
use crate::cycle_law::{ArmCycle, FiveBarCycle, Steered};
use crate::filters::{low_pass_gain, LowPass, Rate, RateLimit, Shaping};
use crate::settings::ControllerConfig;

/// The paper's controller: nominal five-bar dynamics, exact kinematics.
pub type FiveBarLaw = ControlLaw<FiveBarDynamics, FiveBarKinematics, 2, 1, 1>;

/// The compensator of `c` for the five-bar (`P = 1`), or `None` when
/// `controller.nn.enabled` is off.
pub fn compensator(c: &ControllerConfig, run: &RunConfig) -> Option<Compensator<2>> {
    compensator_for(c, run, 1)
}

/// The compensator of `c` for `N` joints and `task_coordinates` free task
/// coordinates (its inputs are sized from them), or `None` when
/// `controller.nn.enabled` is off.
pub fn compensator_for<const N: usize>(
    c: &ControllerConfig,
    run: &RunConfig,
    task_coordinates: usize,
) -> Option<Compensator<N>> {
    let nn = &c.nn;
    nn.enabled.then(|| {
        Compensator::new(CompensatorSpec {
            inputs: nn.wiring().input_count(task_coordinates),
            hidden: nn.hidden,
            activation: nn.activation,
            gamma1: nn.gamma1,
            gamma2: nn.gamma2,
            sample_period_s: run.sample_period_s,
            init: nn.init,
            init_range: nn.init_range,
            seed: nn.seed,
            weight_norm_bound: nn.weight_norm_bound,
            robust: RobustUpdate {
                e_mod_kappa: nn.e_mod_kappa,
                sigma_mod: nn.sigma_mod,
                dead_zone: nn.dead_zone,
                weight_norm_max: nn.weight_norm_max,
            },
        })
    })
}

/// The control law of `c` on `robot`, sampled as `run` says.
pub fn control_law(c: &ControllerConfig, robot: &FiveBarKinematics, run: &RunConfig) -> FiveBarLaw {
    law_for(c, c.nominal, *robot, run)
}

/// The paper's controller of `c` on `robot` along `trajectory`: what the
/// controller daemon runs for the five-bar.
pub fn five_bar_cycle(
    c: &ControllerConfig,
    robot: &FiveBarKinematics,
    run: &RunConfig,
    trajectory: &SineTrajectory,
) -> FiveBarCycle {
    Steered::new(control_law(c, robot, run), trajectory.clone(), *robot)
}

/// A URDF arm's controller: the law of `c` with the nominal chain
/// `nominal` and the exact kinematics `arm`, along `trajectory` about the
/// free coordinates of the arm's home (its start, the same numbers on the
/// plant's side and in `nncomp sim`). Set-up only.
pub fn arm_cycle<const N: usize, const P: usize>(
    c: &ControllerConfig,
    nominal: &ChainDescription,
    arm: ConstrainedArm<N, P>,
    run: &RunConfig,
    trajectory: &SineTrajectory,
) -> Result<ArmCycle<N, P>, ChainError> {
    let law = law_for(c, SerialChain::<N>::new(nominal)?, arm, run);
    let motion = PlaneMotion {
        start: arm.task_position(&arm.home()),
        trajectory: trajectory.clone(),
    };
    let path = match trajectory.path {
        PathShape::Circle if P >= 2 => 2,
        _ => 1,
    };
    Ok(Steered::new(law, motion, arm).tracked_as_arm(path))
}

/// The control law of `c` with the nominal dynamics `nominal` and the exact
/// kinematics `kinematics` of any robot (`N` joints, `M` constraints, `P`
/// free task coordinates), sampled as `run` says.
pub fn law_for<D, K, const N: usize, const M: usize, const P: usize>(
    c: &ControllerConfig,
    nominal: D,
    kinematics: K,
    run: &RunConfig,
) -> ControlLaw<D, K, N, M, P>
where
    D: RobotDynamics<N>,
    K: ConstraintKinematics<N, M, P>,
{
    let law = ControlLaw::new(
        nominal,
        kinematics,
        Gains {
            lambda1: c.lambda1,
            lambda2: c.lambda2,
            k_d: c.k_d,
            k_f: c.k_f,
            k_n: c.k_n,
            k_fd: c.k_fd,
            force_feedthrough: c.force_feedthrough,
        },
        run.sample_period_s,
        c.nn.wiring(),
        compensator_for(c, run, P),
    )
    .with_guards(Guards {
        max_position_error_m: c.max_position_error_m,
        min_jacobian_det: c.min_jacobian_det,
    })
    .with_shaping(shaping(c, run))
    .with_torque_limit(c.torque_limit_nm);
    match c.contact.settings(run.sample_period_s) {
        Some(phases) => law.with_phases(phases),
        None => law,
    }
}

/// The measurement filters and the torque-rate limit of `c` (all off by
/// default).
pub fn shaping<const N: usize, const M: usize>(
    c: &ControllerConfig,
    run: &RunConfig,
) -> Shaping<N, M> {
    let t = run.sample_period_s;
    Shaping {
        force: low_pass_gain(c.filters.force_cutoff_hz, t).map(LowPass::new),
        velocity: low_pass_gain(c.filters.velocity_cutoff_hz, t).map(LowPass::new),
        rate: (c.torque_rate_limit_nm_per_s > 0.0)
            .then(|| RateLimit::new(c.torque_rate_limit_nm_per_s, t)),
        force_rate: (c.k_fd > 0.0).then(|| Rate::new(t)),
        normal_velocity: low_pass_gain(c.filters.normal_velocity_cutoff_hz, t).map(LowPass::new),
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Vector1, Vector2};
    use nncomp_core::model::ConstraintKinematics;
    use nncomp_core::trajectory::Desired;

    use super::*;
    use crate::control_law::Measurement;

    /// The normal damping from the force's rate (`controller.k_fd`): with
    /// the force rising at 1000 N/s and everything else equal, the torque
    /// differs from the law without it by `+J^T k_fd lambda'`, which pushes
    /// the tool out of the wall (along +x, the paper wall's normal).
    #[test]
    fn a_rising_force_pushes_back_by_j_transpose_k_fd_times_its_rate() {
        let run = RunConfig::default();
        let robot = FiveBarKinematics::PAPER;
        let mut c = ControllerConfig::default();
        c.nn.enabled = false;
        let without = control_law(&c, &robot, &run);
        c.k_fd = 0.003;
        let with = control_law(&c, &robot, &run);
        let q = Vector2::new(1.7174, 3.0663);
        let desired = Desired {
            r_pd: Vector1::new(0.35),
            dr_pd: Vector1::zeros(),
            ddr_pd: Vector1::zeros(),
            lambda_d: Vector1::new(10.0),
        };
        let mut laws = [without, with];
        let mut torques = [Vector2::zeros(); 2];
        for (law, torque) in laws.iter_mut().zip(torques.iter_mut()) {
            for (k, lambda) in [10.0, 11.0].into_iter().enumerate() {
                let meas = Measurement {
                    t_s: k as f64 * run.sample_period_s,
                    q,
                    dq: Vector2::zeros(),
                    lambda: Vector1::new(lambda),
                };
                *torque = law.update(&meas, &desired).expect("a sample").u;
            }
        }
        let j = robot.constraint_jacobian(&q);
        let expected = j.transpose() * Vector1::new(0.003 * 1.0 / run.sample_period_s);
        let difference = torques[1] - torques[0];
        assert!(
            (difference - expected).norm() < 1e-12,
            "{difference} against {expected}"
        );
        // J J^T k_fd lambda' > 0: the extra torque works along +n, out of
        // the wall.
        assert!((j * difference)[0] > 0.0);
    }
}
