//! Accuracy of the constrained plant: energy conservation of the unforced
//! robot (and its failure with the printed Coriolis coefficient), constraint
//! drift over a long forced run, fourth-order convergence of the integrator,
//! and the force sensor in a static hold.

use std::f64::consts::TAU;

use nalgebra::{Vector1, Vector2};
use proptest::prelude::*;

use nncomp::experiment::Config;
use nncomp::model::five_bar::{
    ElbowBranch, FiveBarDynamics, FiveBarKinematics, PRINTED_CORIOLIS_COEFFICIENT,
};
use nncomp::model::{ConstraintKinematics, RobotDynamics};
use nncomp::plant::sim::integrator::ConstrainedPlant;
use nncomp::plant::sim::SimPlant as FiveBarPlant;

/// A joint velocity in the null space of `J` at `q` whose task velocity
/// `P dq` is `speed` (m/s): the robot slides along the wall.
fn along_wall(k: &FiveBarKinematics, q: &Vector2<f64>, speed: f64) -> Vector2<f64> {
    let j = k.constraint_jacobian(q);
    let n = Vector2::new(j[1], -j[0]);
    let p_n = (k.task_jacobian(q) * n)[0];
    n * (speed / p_n)
}

fn wall_configuration(k: &FiveBarKinematics, r_p: f64) -> Vector2<f64> {
    k.inverse_kinematics_on_constraint(&Vector1::new(r_p))
        .unwrap_or_else(|| panic!("r_p = {r_p} must be reachable"))
}

/// The paper-case1 plant (T = 1 ms, its 2 substeps) with the Coriolis
/// coefficient `coriolis`, sliding along the wall from `r_p = 0.35 m` at
/// `speed`.
fn sliding(coriolis: f64, speed: f64) -> FiveBarPlant {
    let mut config = Config::preset("paper-case1").expect("preset loads");
    config.plant.dynamics.coriolis = coriolis;
    let mut plant = config.sim_plant();
    let q0 = plant.state().q;
    let dq0 = along_wall(plant.kinematics(), &q0, speed);
    plant.set_motion(q0, dq0);
    assert!(
        (plant.state().dq - dq0).amax() < 1e-12,
        "dq0 is on the wall"
    );
    plant
}

struct EnergyRun {
    /// Largest `|E(t) - E(0)| / E(0)` over the run.
    max_relative_drift: f64,
    /// `E(end) - E(0)` in J.
    change: f64,
    /// `int 1/2 dq^T (dM/dt - 2C) dq dt` by the trapezoidal rule over the
    /// samples, in J: what the energy change must be if the plant integrates
    /// its ODE faithfully.
    predicted_change: f64,
    /// Range of `r_p` visited, in m.
    r_p_range: (f64, f64),
}

/// Runs the unforced plant for `seconds` and tracks its kinetic energy.
fn unforced(plant: &mut FiveBarPlant, seconds: f64) -> EnergyRun {
    let d = *plant.dynamics();
    let power = |q: &Vector2<f64>, dq: &Vector2<f64>| {
        0.5 * (dq.transpose() * (d.inertia_dot(q, dq) - d.coriolis(q, dq) * 2.0) * dq)[0]
    };
    let e0 = plant.kinetic_energy();
    let period = 0.001;
    let samples = (seconds / period).round() as usize;
    let mut run = EnergyRun {
        max_relative_drift: 0.0,
        change: 0.0,
        predicted_change: 0.0,
        r_p_range: (f64::INFINITY, f64::NEG_INFINITY),
    };
    let mut p_prev = power(&plant.state().q, &plant.state().dq);
    for _ in 0..samples {
        let s = *plant.step(&Vector2::zeros()).expect("unforced step");
        let p = power(&s.q, &s.dq);
        run.predicted_change += 0.5 * (p + p_prev) * period;
        p_prev = p;
        let e = plant.kinetic_energy();
        run.max_relative_drift = run.max_relative_drift.max((e - e0).abs() / e0);
        run.change = e - e0;
        let y = plant.kinematics().task_position(&s.q)[0];
        run.r_p_range = (run.r_p_range.0.min(y), run.r_p_range.1.max(y));
    }
    run
}

/// Item 1: with the Christoffel coefficient 0.467 the unforced robot sliding
/// along the wall conserves its kinetic energy (the wall does no work and
/// Property 2 holds); with the printed 0.476 it does not, by exactly the
/// power `1/2 dq^T (dM/dt - 2C) dq` that the broken Property 2 injects.
///
/// Measured over 10 s at 0.08 m/s (r_p from 0.35 down to -0.23 m): the
/// largest relative drift is 8.1e-14 with 0.467 (round-off: ~1e4 RK4 steps
/// of a quantity of ~1e-2 J) and 1.07e-3 with 0.476.
#[test]
fn kinetic_energy_is_conserved_only_with_the_christoffel_coefficient() {
    let speed = -0.08;
    let mut good = sliding(FiveBarDynamics::PAPER.coriolis, speed);
    let e0 = good.kinetic_energy();
    assert!(e0 > 1e-3, "the robot moves: E0 = {e0}");
    let good = unforced(&mut good, 10.0);
    // It really travelled along the wall, clear of the singular ends.
    assert!(
        good.r_p_range.0 < -0.2 && good.r_p_range.1 > 0.34,
        "{:?}",
        good.r_p_range
    );
    // Bound: ~12x the measured 8.1e-14, still nine decades below the
    // printed-coefficient drift.
    assert!(
        good.max_relative_drift < 1e-12,
        "0.467: relative energy drift {:e}",
        good.max_relative_drift
    );
    assert!(good.predicted_change.abs() < 1e-15 * e0);

    let mut bad = sliding(PRINTED_CORIOLIS_COEFFICIENT, speed);
    let bad = unforced(&mut bad, 10.0);
    println!(
        "energy over 10 s: 0.467 max rel drift {:e}; 0.476 max rel drift {:e}, \
         change {:e} J vs predicted {:e} J; r_p in {:?}",
        good.max_relative_drift,
        bad.max_relative_drift,
        bad.change,
        bad.predicted_change,
        good.r_p_range
    );
    assert!(
        bad.max_relative_drift > 1e-4,
        "0.476: relative energy drift only {:e}",
        bad.max_relative_drift
    );
    assert!(
        bad.max_relative_drift > 1e6 * good.max_relative_drift,
        "0.476 drifts {:e}, 0.467 drifts {:e}",
        bad.max_relative_drift,
        good.max_relative_drift
    );
    // The drift is the physics of the wrong C, not numerical error: it
    // matches the injected power integrated along the path (trapezoidal
    // rule over the samples). Measured: 5.7394058e-6 J vs 5.7394055e-6 J,
    // 5e-8 apart relative; the bound is 1e-5.
    assert!(
        (bad.change - bad.predicted_change).abs() < 1e-5 * bad.predicted_change.abs(),
        "energy change {:e} J vs predicted {:e} J",
        bad.change,
        bad.predicted_change
    );
}

/// The energy error of the printed model is a property of the path, not of
/// the speed: the unforced equations are homogeneous of degree two in the
/// velocity, so starting at twice the speed traces the same path in half the
/// time, and the relative energy change at the same point is the same.
/// Measured: 7.1402096119e-4 (slow, 4 s) and 7.1402096119e-4 (fast, 2 s),
/// 4e-12 apart relative; the bound is 1e-6.
#[test]
fn printed_coefficient_energy_error_is_a_function_of_the_path() {
    let (mut slow, mut fast) = (
        sliding(PRINTED_CORIOLIS_COEFFICIENT, -0.05),
        sliding(PRINTED_CORIOLIS_COEFFICIENT, -0.1),
    );
    let (e_slow, e_fast) = (slow.kinetic_energy(), fast.kinetic_energy());
    // The slow robot covers in 4 s what the fast one covers in 2 s.
    let slow = unforced(&mut slow, 4.0);
    let fast = unforced(&mut fast, 2.0);
    let (rel_slow, rel_fast) = (slow.change / e_slow, fast.change / e_fast);
    println!("0.476 relative energy change: slow {rel_slow:e}, fast {rel_fast:e}");
    assert!(rel_slow.abs() > 1e-4, "{rel_slow:e}");
    assert!(
        (rel_slow - rel_fast).abs() < 1e-6 * rel_slow.abs(),
        "relative change {rel_slow:e} (slow) vs {rel_fast:e} (fast)"
    );
}

/// Item 2: over 60 s (60000 samples) of forced motion, `|Phi|` stays at
/// round-off: in closed loop with the tuned-case1 control law (NN learning),
/// and open loop under sinusoidal torques plus a 10 N pull.
///
/// Measured: max |Phi| = 1.0e-15 m in both runs (the projection stops at
/// |Phi| < 1e-15). The brief's bound is 1e-9 m; the test also asks for
/// 1e-14 m, round-off level as the plant's docs promise, which catches a
/// plant that skips the projection (index-reduction drift alone reaches
/// 5.5e-13 m closed loop and 6.1e-13 m open loop over these 60 s).
#[test]
fn constraint_drift_stays_at_round_off_over_60_s() {
    let config = Config::preset("tuned-case1").expect("preset loads");
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    let period = config.run.sample_period_s;
    let (mut drift, mut velocity_drift) = (0.0_f64, 0.0_f64);
    let mut r_p_range = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..60_000u64 {
        nncomp::sim::closed_loop_step(&config, &mut plant, &mut law).expect("closed loop");
        let s = *plant.state();
        let kin = plant.kinematics();
        drift = drift.max(kin.constraint(&s.q)[0].abs());
        velocity_drift = velocity_drift.max((kin.constraint_jacobian(&s.q) * s.dq)[0].abs());
        let y = kin.task_position(&s.q)[0];
        r_p_range = (r_p_range.0.min(y), r_p_range.1.max(y));
    }
    println!(
        "closed loop 60 s: max |Phi| {drift:e} m, max |J dq| {velocity_drift:e}, r_p in {r_p_range:?}"
    );
    assert!(drift <= 1e-9, "closed loop: max |Phi| = {drift:e} m");
    assert!(
        drift <= 1e-14,
        "closed loop: max |Phi| = {drift:e} m, above round-off"
    );
    assert!(
        velocity_drift <= 1e-9,
        "closed loop: max |J dq| = {velocity_drift:e}"
    );
    // The run did follow the 0.25 m sine along the wall.
    assert!(r_p_range.0 < 0.15 && r_p_range.1 > 0.55, "{r_p_range:?}");
    assert_eq!(law.nn_frozen(), None);

    let mut plant = config.sim_plant();
    let mut drift = 0.0_f64;
    let mut r_p_range = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..60_000u64 {
        let t = k as f64 * period;
        let q = plant.state().q;
        let pull = plant.kinematics().constraint_jacobian(&q).transpose() * -10.0;
        let u = Vector2::new(2.0 * (TAU * 0.5 * t).cos(), -1.5 * (TAU * 0.7 * t).cos()) + pull;
        let s = *plant.step(&u).expect("plant step");
        drift = drift.max(plant.kinematics().constraint(&s.q)[0].abs());
        let y = plant.kinematics().task_position(&s.q)[0];
        r_p_range = (r_p_range.0.min(y), r_p_range.1.max(y));
    }
    println!("open loop 60 s: max |Phi| {drift:e} m, r_p in {r_p_range:?}");
    assert!(drift <= 1e-9, "open loop: max |Phi| = {drift:e} m");
    assert!(
        drift <= 1e-14,
        "open loop: max |Phi| = {drift:e} m, above round-off"
    );
    assert!(r_p_range.1 - r_p_range.0 > 0.1, "{r_p_range:?}");
}

/// A fixed forced motion: start sliding down the wall at 0.3 m/s from
/// `r_p = 0.35 m` and apply sinusoidal torques (held per sample) for 1 s.
/// Returns the final `(q, dq, lambda)`.
fn forced_motion(period: f64, substeps: u32) -> (Vector2<f64>, Vector2<f64>, f64) {
    let k = FiveBarKinematics::PAPER;
    let q0 = wall_configuration(&k, 0.35);
    let mut plant = ConstrainedPlant::new(FiveBarDynamics::PAPER, k, period, substeps, q0);
    plant.set_motion(q0, along_wall(&k, &q0, -0.3));
    let samples = (1.0 / period).round() as u64;
    for i in 0..samples {
        let t = i as f64 * period;
        let u = Vector2::new(
            3.0 * (TAU * 0.8 * t).sin() + 2.0,
            -2.0 * (TAU * 1.3 * t).cos() + 1.0,
        );
        plant.step(&u).expect("plant step");
    }
    let s = plant.state();
    (s.q, s.dq, s.lambda[0])
}

/// Item 3: RK4 with projection converges at fourth order.
///
/// At the configured T = 1 ms the error is already at round-off with one
/// substep (2e-13 rad), so the order is measured on a coarse sample of
/// T = 20 ms, where the errors in q after 1 s against 256 substeps are
/// 2.5e-8, 1.6e-9, 9.8e-11, 6.1e-12 rad for 1, 2, 4, 8 substeps: ratios
/// 15.9, 16.0, 16.0 (the RK4 value 2^4 = 16). The assertion asks for 12.
#[test]
fn integrator_converges_at_fourth_order() {
    let period = 0.02;
    let (q_ref, dq_ref, lambda_ref) = forced_motion(period, 256);
    let errors: Vec<(f64, f64, f64)> = [1, 2, 4, 8]
        .iter()
        .map(|&n| {
            let (q, dq, lambda) = forced_motion(period, n);
            (
                (q - q_ref).amax(),
                (dq - dq_ref).amax(),
                (lambda - lambda_ref).abs(),
            )
        })
        .collect();
    println!("T = {period} s, errors (q, dq, lambda) for 1, 2, 4, 8 substeps: {errors:?}");
    // The coarsest step is visibly inexact, so the ratios are not round-off.
    assert!(errors[0].0 > 1e-9, "{errors:?}");
    for w in errors.windows(2) {
        let ratio_q = w[0].0 / w[1].0;
        let ratio_dq = w[0].1 / w[1].1;
        let ratio_lambda = w[0].2 / w[1].2;
        assert!(ratio_q > 12.0, "q error ratio {ratio_q:.2}: {errors:?}");
        assert!(ratio_dq > 12.0, "dq error ratio {ratio_dq:.2}: {errors:?}");
        assert!(
            ratio_lambda > 12.0,
            "lambda ratio {ratio_lambda:.2}: {errors:?}"
        );
    }
    // And not faster than fourth order either (a test that passes for the
    // wrong reason would show ratios of, say, 1000).
    assert!(errors[0].0 / errors[1].0 < 20.0, "{errors:?}");
}

/// Item 3, at the configured sample period: the default substeps (2) are
/// within round-off of 256 substeps, as 10 were (docs/REPRODUCTION.md has
/// the table). The brief asks for 1e-9; the assertion is 1e-11.
#[test]
fn default_substeps_are_accurate_at_the_configured_period() {
    let config = Config::preset("paper-case1").expect("preset loads");
    assert_eq!(config.plant.substeps, 2);
    let period = config.run.sample_period_s;
    let (q_ref, dq_ref, lambda_ref) = forced_motion(period, 256);
    let (q, dq, lambda) = forced_motion(period, config.plant.substeps);
    for n in [1, 2, 3, 5, 10] {
        let (qn, dqn, lambdan) = forced_motion(period, n);
        println!(
            "T = {period} s, {n} substeps: q error {:e} rad, q' error {:e} rad/s, lambda error {:e} N",
            (qn - q_ref).amax(),
            (dqn - dq_ref).amax(),
            (lambdan - lambda_ref).abs()
        );
    }
    assert!(
        (q - q_ref).amax() < 1e-11,
        "q error {:e}",
        (q - q_ref).amax()
    );
    assert!(
        (dq - dq_ref).amax() < 1e-10,
        "dq error {:e}",
        (dq - dq_ref).amax()
    );
    assert!(
        (lambda - lambda_ref).abs() < 1e-9,
        "lambda error {:e}",
        (lambda - lambda_ref).abs()
    );
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(200)
    })]

    /// Item 4: at rest, with zero velocity, `M q'' = u + J^T lambda` and
    /// `J q'' = 0`. With `u = -J^T f` the balancing solution is `lambda = f`,
    /// `q'' = 0`: the sensor reads exactly the pushed force and the robot
    /// stays put.
    ///
    /// In task space, `u = -J^T f` is the torque of a Cartesian force
    /// `(-f, 0)` applied by the robot at the end effector, and `lambda = f`
    /// is the wall's reaction `(f, 0)` (the convention of NOTES.md).
    #[test]
    fn force_sensor_balances_a_static_push(
        r_p in 0.05f64..0.65,
        up in any::<bool>(),
        f in -50.0f64..50.0,
    ) {
        let k = FiveBarKinematics {
            elbow: if up { ElbowBranch::Up } else { ElbowBranch::Down },
            ..FiveBarKinematics::PAPER
        };
        let q0 = wall_configuration(&k, r_p);
        let mut plant = ConstrainedPlant::new(FiveBarDynamics::PAPER, k, 0.001, 10, q0);
        prop_assert_eq!(plant.state().dq, Vector2::zeros());
        let u = k.constraint_jacobian(&q0).transpose() * -f;

        let (ddq, lambda) = plant.acceleration(&q0, &Vector2::zeros(), &u).expect("regular");
        prop_assert!((lambda[0] - f).abs() <= 1e-12 * (1.0 + f.abs()), "lambda {} vs {f}", lambda[0]);
        prop_assert!(ddq.amax() < 1e-12, "q'' = {ddq}");

        for _ in 0..10 {
            plant.step(&u).expect("step");
        }
        let s = plant.state();
        prop_assert!((s.lambda[0] - f).abs() <= 1e-12 * (1.0 + f.abs()), "sensor {} vs {f}", s.lambda[0]);
        prop_assert!(s.dq.amax() < 1e-13, "dq = {}", s.dq);
        prop_assert!((s.q - q0).amax() < 1e-13, "q moved by {}", s.q - q0);
    }

    /// The plant's acceleration and force satisfy eq. (1) with eq. (6) and
    /// the twice-differentiated constraint, at moving states under arbitrary
    /// torques; and the sensor reads `lambda` at the end of the sample under
    /// the torque held during it.
    #[test]
    fn plant_acceleration_satisfies_the_constrained_equations(
        r_p in 0.05f64..0.65,
        up in any::<bool>(),
        speed in -1.0f64..1.0,
        u in (-20.0f64..20.0, -20.0f64..20.0),
    ) {
        let k = FiveBarKinematics {
            elbow: if up { ElbowBranch::Up } else { ElbowBranch::Down },
            ..FiveBarKinematics::PAPER
        };
        let d = FiveBarDynamics::PAPER;
        let q = wall_configuration(&k, r_p);
        let dq = along_wall(&k, &q, speed);
        let u = Vector2::new(u.0, u.1);
        let mut plant = ConstrainedPlant::new(d, k, 0.001, 10, q);
        let (ddq, lambda) = plant.acceleration(&q, &dq, &u).expect("regular");
        let j = k.constraint_jacobian(&q);
        let residual = d.inertia(&q) * ddq + d.coriolis(&q, &dq) * dq + d.gravity(&q)
            - u - j.transpose() * lambda;
        prop_assert!(residual.amax() < 1e-11, "eq. (1) residual {residual}");
        let constraint = (j * ddq + k.constraint_jacobian_dot(&q, &dq) * dq)[0];
        prop_assert!(constraint.abs() < 1e-11, "J q'' + J' q' = {constraint}");

        plant.set_motion(q, dq);
        let s = *plant.step(&u).expect("step");
        let (_, lambda_end) = plant.acceleration(&s.q, &s.dq, &u).expect("regular");
        prop_assert_eq!(s.lambda, lambda_end);
        prop_assert!((s.t_s - 0.001).abs() < 1e-15);
    }
}
