//! The two sides of the compliant wall (`[plant.contact] side`) under the
//! contact phases, with the one sign of docs/CONTRACT.md "Units, clocks and
//! signs": `lambda` is the x component of the wall's force on the end
//! effector. The far wall pushes along -x and never pulls; robust-case1 as
//! it is (the near side: the wall pushes along +x, `force_n = +10`) and mirrored (the far side: it pushes along -x,
//! `force_n = -10`) starts 5 mm off the wall on its free side, makes
//! contact, holds it and tracks the force; a run that can never make
//! contact ends with an error, in process, through `nncomp sim` and through
//! the two processes; the far side's lockstep run equals the simulation.

mod support;

use nalgebra::Vector2;

use nncomp::controller::control_law::ControlFault;
use nncomp::experiment::Config;
use nncomp::model::ConstraintKinematics;
use nncomp::plant::sim::contact::{ContactModel, WallSide};
use nncomp::plant::sim::SimPlant;
use nncomp::sim::{simulate, Sample, SimError};
use nncomp::wire::phase;
use support::{instance, shared, Proc, Scratch, NNCOMP};

/// The force error RMS over [6, 12] s that both sides must stay within. The
/// force sensor's noise alone is 0.05 N (robust-case1's sigma, 30 Hz
/// low-pass in the law); measured 0.147 N (near) and 0.150 N (far) with the
/// preset's seed, 0.134-0.157 N over noise seeds 1-5 on either side
/// (docs/REALISM.md). 0.25 N leaves 60% above the worst of those, and is
/// 40 times below the 10 N of a run that never made contact.
const FORCE_ERROR_RMS_BOUND_N: f64 = 0.25;

/// The far side of robust-case1: the wall's material beyond x = 0.55 and
/// -10 N commanded; everything else the preset's.
fn far_side() -> Config {
    let mut config = Config::preset("robust-case1").expect("preset");
    config.plant.contact.side = WallSide::Far;
    config.trajectory.force_n = -10.0;
    config
        .validate()
        .expect("the far side is a valid configuration");
    config
}

/// The preset's text with the far side and -10 N, for the command lines.
fn far_side_toml() -> String {
    let text = nncomp_core::cli::preset_text("robust-case1").expect("preset text");
    let with_side = text.replacen("side = \"near\" ", "side = \"far\"  ", 1);
    let with_force = with_side.replacen("force_n = 10.0 ", "force_n = -10.0", 1);
    assert_ne!(with_side, text, "the preset lists plant.contact.side");
    assert_ne!(with_force, with_side, "the preset lists trajectory.force_n");
    with_force
}

fn is_law(code: u32) -> bool {
    code == phase::TRANSFER || code == phase::CONTACT
}

#[test]
fn both_sides_start_on_their_free_side_make_contact_hold_it_and_track_the_force() {
    let near = Config::preset("robust-case1").expect("preset");
    assert_eq!(near.plant.contact.side, WallSide::Near, "the preset's side");
    for (what, config, s) in [("near", near, 1.0), ("far", far_side(), -1.0)] {
        // The start: at rest 5 mm off the wall on the free side, where
        // s Phi = s (x - 0.55) > 0 (s: the direction of the wall's push).
        let plant = config.sim_plant();
        let phi0 = config.robot.constraint(&plant.state().q)[0];
        assert!(
            (phi0 - s * 0.005).abs() < 1e-9,
            "{what}: starts at Phi = {phi0} m"
        );
        assert!(!plant.in_contact(), "{what}: starts off the wall");
        assert_eq!(plant.state().lambda[0], 0.0);

        let run = simulate(&config, what, 6.0, true).expect("the run completes");
        let samples: &[Sample] = &run.samples;
        assert_eq!(samples.len(), 12_000);
        assert_eq!(
            samples[0].phase,
            phase::APPROACH,
            "{what}: approaches first"
        );
        let sw = samples
            .iter()
            .position(|x| is_law(x.phase))
            .unwrap_or_else(|| panic!("{what}: no contact made"));
        let left = samples[sw..].iter().filter(|x| !is_law(x.phase)).count();
        assert_eq!(
            left, 0,
            "{what}: {left} samples off the law after the switch"
        );
        assert_eq!(
            (run.summary.contacts_made, run.summary.contacts_lost),
            (1, 0)
        );
        // The force has the side's sign in steady contact, and tracks -10 or +10 N.
        let window: Vec<&Sample> = samples.iter().filter(|x| x.t >= 6.0).collect();
        assert!(
            window.iter().all(|x| s * x.lambda > 0.0),
            "{what}: a force of the wrong sign in [6, 12] s"
        );
        assert!(
            (samples.last().unwrap().lambda - config.trajectory.force_n).abs() < 2.0,
            "{what}: {} N at the end",
            samples.last().unwrap().lambda
        );
        let rms = run.summary.force_error_rms_n;
        assert!(
            rms < FORCE_ERROR_RMS_BOUND_N,
            "{what}: force error RMS {rms} N over [6, 12] s"
        );
        // The peak is a magnitude, under 3x the command.
        let peak = samples.iter().map(|x| x.lambda.abs()).fold(0.0, f64::max);
        assert_eq!(
            run.summary.force_peak_n, peak,
            "{what}: the peak is max |lambda|"
        );
        assert!(peak < 30.0, "{what}: peak |lambda| {peak} N");
        eprintln!(
            "{what}: contact at {:.3} s (force {:.3} N), peak |lambda| {peak:.2} N; over [6, 12] s: force error RMS {rms:.4} N, position error RMS {:.3} mm",
            samples[sw].t,
            samples[sw].lambda,
            run.summary.position_error_rms_m * 1e3
        );
    }
}

/// Open loop, `samples` samples of a Cartesian force of `push_x_n` N along
/// +x on the end effector (`u = J^T push_x_n`), re-evaluated every sample;
/// `check` sees each state's force.
fn push_x(plant: &mut SimPlant, samples: usize, push_x_n: f64, mut check: impl FnMut(f64)) {
    for _ in 0..samples {
        let q = plant.state().q;
        let u = plant.kinematics().constraint_jacobian(&q).transpose() * push_x_n;
        plant.step(&Vector2::new(u[0], u[1])).expect("step");
        check(plant.state().lambda[0]);
    }
}

#[test]
fn the_far_wall_pushes_along_minus_x_and_never_pulls() {
    for damping in ["hunt-crossley", "kelvin-voigt"] {
        let c = Config::from_toml(&format!(
            "[plant]\ninitial_gap_m = 0.005\n[plant.contact]\nmodel = \"compliant\"\nside = \"far\"\ndamping = \"{damping}\"\n"
        ))
        .expect("config");
        let mut plant = c.sim_plant();
        let phi = plant.kinematics().constraint(&plant.state().q)[0];
        assert!(
            (phi + 0.005).abs() < 1e-12,
            "starts at x = 0.545 m: Phi = {phi}"
        );
        assert!(!plant.in_contact());
        // Pressing towards +x: contact, and the force the wall exerts is
        // along -x, 10 N under a 10 N push; the penetration Phi = 10 N / k.
        push_x(&mut plant, 3000, 10.0, |lambda| assert!(lambda <= 0.0));
        let f = plant.state().lambda[0];
        let depth = plant.kinematics().constraint(&plant.state().q)[0];
        assert!(plant.in_contact(), "{damping}");
        assert!((f + 10.0).abs() < 0.2, "{damping}: force {f} N");
        assert!(
            (depth - 1e-4).abs() < 0.05 * 1e-4,
            "{damping}: penetration {depth} m"
        );
        // Pulling away (towards -x): contact is lost, the force exactly 0.
        push_x(&mut plant, 1000, -5.0, |lambda| assert!(lambda <= 0.0));
        assert!(!plant.in_contact(), "{damping}: still touching");
        assert_eq!(plant.state().lambda[0], 0.0);
    }
}

#[test]
fn the_near_side_named_in_a_file_is_the_preset_to_the_last_bit() {
    let preset = Config::preset("robust-case1").expect("preset");
    let text = nncomp_core::cli::preset_text("robust-case1").expect("preset text");
    let named = Config::from_toml(text).expect("the preset's text loads");
    assert_eq!(named.plant.contact.side, WallSide::Near);
    let (a, b) = (
        simulate(&preset, "robust-case1", 6.0, false).expect("runs"),
        simulate(&named, "robust-case1", 6.0, false).expect("runs"),
    );
    let (a, b) = (
        serde_json::to_string(&a.summary).unwrap(),
        serde_json::to_string(&b.summary).unwrap(),
    );
    support::assert_same_tracking(&a, &b, "side = \"near\" against the default");
}

#[test]
fn a_bad_side_is_refused_with_its_key_and_value() {
    let err = Config::from_toml("[plant.contact]\nmodel = \"compliant\"\nside = \"sideways\"\n")
        .expect_err("an unknown side")
        .to_string();
    assert!(
        err.contains("side") && err.contains("sideways") && err.contains("far"),
        "{err}"
    );
    // The rigid wall is bilateral: a side would mean nothing.
    let err = Config::from_toml("[plant.contact]\nmodel = \"rigid\"\nside = \"far\"\n")
        .expect_err("a side for the rigid wall")
        .to_string();
    assert!(
        err.contains("plant.contact.side") && err.contains("far") && err.contains("rigid"),
        "{err}"
    );
    let config = Config::from_toml("[plant.contact]\nmodel = \"compliant\"\nside = \"far\"\n")
        .expect("the far side of a compliant wall");
    assert_eq!(config.plant.contact.model, ContactModel::Compliant);
    assert_eq!(config.plant.contact.side, WallSide::Far);
}

/// A configuration that can never make contact: the force commanded pulls
/// away from the wall (`+10 N` against a far-side wall, `-10 N` against a
/// near-side one), so the approach walks away from it.
fn pulling_away(side: WallSide) -> Config {
    let mut config = Config::preset("robust-case1").expect("preset");
    config.plant.contact.side = side;
    config.trajectory.force_n = match side {
        WallSide::Near => -10.0,
        WallSide::Far => 10.0,
    };
    config
}

#[test]
fn a_run_that_never_makes_contact_ends_with_an_error() {
    for side in [WallSide::Near, WallSide::Far] {
        // 4 s: the set-point walks 20 mm away (under max_travel_m); the
        // run's end finds no contact made.
        let mut config = pulling_away(side);
        config.run.duration_s = 4.0;
        match simulate(&config, "robust-case1", 0.0, false) {
            Err(SimError::Control(ControlFault::NoContactMade {
                t_s,
                pressing_peak_n,
                contact_force_n,
            })) => {
                assert!((t_s - 3.999).abs() < 1e-9, "{side:?}: at {t_s} s");
                assert!(
                    pressing_peak_n < contact_force_n,
                    "{side:?}: {pressing_peak_n} N"
                );
            }
            other => panic!("{side:?}: expected NoContactMade, got {other:?}"),
        }
        // 12 s: the set-point passes max_travel_m (0.05 m at 5 mm/s: 10 s) first.
        let config = pulling_away(side);
        match simulate(&config, "robust-case1", 0.0, false) {
            Err(SimError::Control(ControlFault::NoContact { travel_m, t_s })) => {
                assert!(travel_m > 0.05 && travel_m < 0.0501, "{travel_m}");
                assert!((t_s - 10.0).abs() < 0.01, "{side:?}: at {t_s} s");
            }
            other => panic!("{side:?}: expected NoContact, got {other:?}"),
        }
    }
    // With no contact force commanded (below contact_force_n) the approach
    // holds off the wall: no contact either.
    let mut config = Config::preset("robust-case1").expect("preset");
    config.trajectory.force_n = 0.5;
    config.run.duration_s = 2.0;
    assert!(matches!(
        simulate(&config, "robust-case1", 0.0, false),
        Err(SimError::Control(ControlFault::NoContactMade { .. }))
    ));
}

#[test]
fn nncomp_sim_exits_non_zero_and_names_the_reason() {
    let scratch = Scratch::new(&instance("sides-sim"));
    let far = far_side_toml();
    let pulling = scratch.write(
        "far-pulling.toml",
        &far.replacen("force_n = -10.0", "force_n = 10.0 ", 1),
    );
    let mut sim = Proc::spawn(
        &scratch,
        "sim",
        NNCOMP,
        &["sim", "--config", &pulling, "--duration", "3", "--json"],
    );
    let status = sim.wait();
    assert_eq!(status.code(), Some(1), "{}", sim.dump());
    let err = sim.stderr();
    assert!(err.contains("no contact made"), "{err}");
    assert!(sim.stdout().trim().is_empty(), "no summary of a failed run");
}

#[test]
fn through_the_two_processes_the_far_side_equals_the_simulation_and_no_contact_is_an_error() {
    let _guard = shared();
    let scratch = Scratch::new(&instance("sides-run"));
    let far = scratch.write("far.toml", &far_side_toml());
    support::assert_lockstep_equals_sim(&scratch, &far, "4", "robust-case1, far side, -10 N");

    // A wall out of reach: 0.1 m off (the controller's plausibility guard
    // widened to accept such states), too far for 2 s of approach.
    let text = nncomp_core::cli::preset_text("robust-case1").expect("preset text");
    let out_of_reach = scratch.write(
        "out-of-reach.toml",
        &text
            .replacen("initial_gap_m = 0.005 ", "initial_gap_m = 0.1   ", 1)
            .replacen(
                "max_constraint_error_m = 0.01 ",
                "max_constraint_error_m = 0.2  ",
                1,
            ),
    );
    let mut run = Proc::spawn(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--lockstep",
            "--config",
            &out_of_reach,
            "--duration",
            "2",
            "--json",
        ],
    );
    let status = run.wait();
    assert_eq!(status.code(), Some(1), "{}", run.dump());
    let summary = run.json();
    let error = summary["error"].as_str().unwrap_or_default();
    assert!(error.contains("no contact made"), "{summary}");
    assert_eq!(summary["contacts_made"], 0, "{summary}");
    let log = run.stderr();
    assert!(
        log.lines()
            .any(|l| l.contains("no contact made: the run ends with an error")),
        "no log line of the reason:\n{log}"
    );
}
