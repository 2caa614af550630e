//! The compliant, unilateral wall (`[plant.contact] model = "compliant"`):
//! it pushes back what the robot pushes into it, lets go when the robot
//! leaves, and the integrator stays accurate at the stiffest setting.

use nalgebra::Vector2;

use nncomp::experiment::Config;
use nncomp::model::ConstraintKinematics;
use nncomp::plant::sim::SimPlant;

fn config(text: &str) -> Config {
    Config::from_toml(text).expect("a valid config")
}

/// A torque that pushes the end effector into the wall with `push_n`
/// (a Cartesian force along -x, `-J^T push`) plus `along` N m on joint 2.
fn pushing(plant: &SimPlant, push_n: f64, along: f64) -> Vector2<f64> {
    let q = plant.state().q;
    let j = plant.kinematics().constraint_jacobian(&q);
    let u = j.transpose() * -push_n;
    Vector2::new(u[0], u[1] + along)
}

/// Runs `seconds` of samples under [`pushing`], re-evaluated every sample.
fn run(plant: &mut SimPlant, seconds: f64, push_n: f64, along: f64) {
    let samples = (seconds / 0.001).round() as usize;
    for _ in 0..samples {
        let u = pushing(plant, push_n, along);
        plant.step(&u).expect("step");
    }
}

#[test]
fn the_wall_pushes_back_what_the_robot_pushes_into_it() {
    for stiffness in ["1e4", "1e5", "1e6"] {
        for damping in ["hunt-crossley", "kelvin-voigt"] {
            let c = config(&format!(
                "[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = {stiffness}\ndamping = \"{damping}\"\n"
            ));
            let mut plant = c.sim_plant();
            assert!(
                !plant.in_contact(),
                "at rest on the wall: no penetration yet"
            );
            run(&mut plant, 2.0, 10.0, 0.0);
            let f = plant.state().lambda[0];
            assert!(plant.in_contact(), "{stiffness} {damping}");
            assert!((f - 10.0).abs() < 0.2, "{stiffness} {damping}: force {f} N");
            let k: f64 = stiffness.parse().unwrap();
            let depth = -plant.kinematics().constraint(&plant.state().q)[0];
            assert!(
                (depth - 10.0 / k).abs() < 0.05 * 10.0 / k,
                "{stiffness} {damping}: penetration {depth} m"
            );
        }
    }
}

#[test]
fn the_rigid_wall_reads_the_same_force_under_the_same_push() {
    let mut rigid = config("").sim_plant();
    run(&mut rigid, 0.5, 10.0, 0.0);
    assert!(
        (rigid.state().lambda[0] - 10.0).abs() < 0.05,
        "{:?}",
        rigid.state()
    );
}

#[test]
fn a_robot_off_the_wall_touches_it_pushes_and_lets_go() {
    let c = config(
        "[plant]\ninitial_gap_m = 0.005\n[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = 1e5\n",
    );
    let mut plant = c.sim_plant();
    let gap = plant.kinematics().constraint(&plant.state().q)[0];
    assert!(
        (gap - 0.005).abs() < 1e-12,
        "starts 5 mm off the wall: {gap}"
    );
    assert!(!plant.in_contact());
    assert_eq!(plant.state().lambda[0], 0.0);
    // Push towards the wall: contact is made.
    let mut touched_at = None;
    for k in 0..3000 {
        let u = pushing(&plant, 5.0, 0.0);
        plant.step(&u).expect("step");
        if plant.in_contact() && touched_at.is_none() {
            touched_at = Some(k);
        }
    }
    assert!(touched_at.is_some(), "never touched the wall");
    assert!(plant.in_contact() && plant.state().lambda[0] > 1.0);
    // Pull away: contact is lost and the force is exactly 0, never a pull.
    for _ in 0..1000 {
        let u = pushing(&plant, -5.0, 0.0);
        plant.step(&u).expect("step");
        assert!(plant.state().lambda[0] >= 0.0);
    }
    assert!(!plant.in_contact(), "still touching");
    assert_eq!(plant.state().lambda[0], 0.0);
}

/// The error of the default 10 RK4 steps per sample against a 100x finer
/// step, over 0.5 s of pushing and sliding along the wall, and with an
/// impact from a 1 mm gap, up to 1e6 N/m. In steady contact the error is at
/// round-off level; the impact (a switch of the force law inside a step,
/// which RK4 does not locate) costs accuracy, bounded here relative to the
/// impact's peak force (docs/REALISM.md quotes the numbers).
#[test]
fn the_compliant_integrator_converges_at_1e6_n_per_m() {
    for (stiffness, gap) in [("1e5", "0.0"), ("1e6", "0.0"), ("1e6", "0.001")] {
        let text = |substeps: u32| {
            format!(
                "[plant]\ninitial_gap_m = {gap}\n[plant.contact]\nsubsteps = {substeps}\nmodel = \"compliant\"\nstiffness_n_per_m = {stiffness}\n"
            )
        };
        let mut coarse = config(&text(10)).sim_plant();
        let mut fine = config(&text(1000)).sim_plant();
        let mut worst_q: f64 = 0.0;
        let mut worst_f: f64 = 0.0;
        let mut peak_f: f64 = 0.0;
        for _ in 0..500 {
            // The same torque for both: computed from the fine state.
            let u = pushing(&fine, 10.0, 0.3);
            coarse.step(&u).expect("coarse");
            fine.step(&u).expect("fine");
            let dq = (coarse.state().q - fine.state().q).amax();
            worst_q = worst_q.max(dq);
            worst_f = worst_f.max((coarse.state().lambda[0] - fine.state().lambda[0]).abs());
            peak_f = peak_f.max(fine.state().lambda[0]);
        }
        eprintln!(
            "k {stiffness}, gap {gap}: max |q error| {worst_q:.3e} rad, max |F error| {worst_f:.3e} N, peak force {peak_f:.1} N"
        );
        let (q_bound, f_bound) = if gap == "0.0" {
            (1e-10, 1e-4)
        } else {
            (1e-6, 0.01 * peak_f)
        };
        assert!(
            worst_q < q_bound,
            "k {stiffness}, gap {gap}: q error {worst_q}"
        );
        assert!(
            worst_f < f_bound,
            "k {stiffness}, gap {gap}: force error {worst_f}"
        );
    }
}

#[test]
fn a_gap_with_the_rigid_wall_is_refused() {
    let err = Config::from_toml("[plant]\ninitial_gap_m = 0.005\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("plant.initial_gap_m") && err.contains("rigid"),
        "{err}"
    );
}
