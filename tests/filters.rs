//! The controller's measurement filters, torque-rate limit and anti-windup
//! (`[controller.filters]`, `controller.torque_rate_limit_nm_per_s`): the
//! limit bounds every step of the torque, the force integral holds while
//! the limit bites, and a lockstep run with all of it on equals the
//! simulation to the last bit.

mod support;

use nncomp::experiment::Config;
use nncomp::sim::closed_loop_step;
use support::{instance, shared, Scratch};

const SHAPED: &str = "[controller]\ntorque_rate_limit_nm_per_s = 1000.0\n[controller.filters]\nforce_cutoff_hz = 100.0\nvelocity_cutoff_hz = 200.0\n";

#[test]
fn the_rate_limit_bounds_every_torque_step() {
    let mut config = Config::from_toml(SHAPED).expect("valid");
    config.run.duration_s = 2.0;
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    let max_step = 1000.0 * config.run.sample_period_s;
    let mut last = None;
    for _ in 0..2000 {
        let step = closed_loop_step(&config, &mut plant, &mut law).expect("closed loop");
        if let Some(prev) = last {
            let d: nalgebra::Vector2<f64> = step.out.u - prev;
            assert!(d.amax() <= max_step + 1e-12, "a step of {} N m", d.amax());
        }
        last = Some(step.out.u);
    }
}

#[test]
fn the_force_integral_holds_while_the_rate_limit_bites() {
    // A limit so tight that it bites from the second sample on.
    let text = "[controller]\ntorque_rate_limit_nm_per_s = 1.0\n";
    let config = Config::from_toml(text).expect("valid");
    let free = Config::from_toml("").expect("valid");
    let mut limited = (config.sim_plant(), config.control_law());
    let mut unlimited = (free.sim_plant(), free.control_law());
    let mut e_f = Vec::new();
    let mut e_f_free = Vec::new();
    for _ in 0..5 {
        let a = closed_loop_step(&config, &mut limited.0, &mut limited.1).expect("limited");
        let b = closed_loop_step(&free, &mut unlimited.0, &mut unlimited.1).expect("free");
        e_f.push(a.out.e_f[0]);
        e_f_free.push(b.out.e_f[0]);
    }
    // The first sample integrates (nothing held back yet); after that the
    // limit holds the torque back and the integral stays put.
    assert_ne!(e_f[0], 0.0);
    for k in 2..5 {
        assert_eq!(e_f[k], e_f[1], "sample {k}: {e_f:?}");
    }
    assert_ne!(
        e_f_free[4], e_f_free[1],
        "without the limit it integrates: {e_f_free:?}"
    );
}

#[test]
fn filters_off_leave_the_paper_law_bit_for_bit() {
    let off = "[controller]\ntorque_rate_limit_nm_per_s = 0.0\n[controller.filters]\nforce_cutoff_hz = 0.0\nvelocity_cutoff_hz = 0.0\n";
    let mut a = Config::from_toml(off).expect("valid");
    let mut b = Config::default();
    a.run.duration_s = 2.0;
    b.run.duration_s = 2.0;
    let run = |c: &Config| {
        let r = nncomp::sim::simulate(c, "x", 0.0, false).expect("runs");
        serde_json::to_string(&r.summary).expect("JSON")
    };
    assert_eq!(run(&a), run(&b));
}

#[test]
fn a_lockstep_run_with_filters_and_rate_limit_equals_the_simulation() {
    let _ipc = shared();
    let name = instance("filters");
    let scratch = Scratch::new(&name);
    let config = scratch.write("shaped.toml", SHAPED);
    support::assert_lockstep_equals_sim(
        &scratch,
        &config,
        "2",
        "lockstep with filters and rate limit",
    );
}
