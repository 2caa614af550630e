//! The closed loop of Section 5 reproduces the NN's benefit with the tuned
//! presets, and runs are deterministic (issue: "What must hold").

use nncomp::experiment::Config;
use nncomp::sim::{simulate, Summary};

const WINDOW_FROM_S: f64 = 6.0;

fn run(preset: &str, nn: bool) -> Summary {
    let mut config = Config::preset(preset).expect("preset loads");
    config.controller.nn.enabled = nn;
    simulate(&config, preset, WINDOW_FROM_S, false)
        .expect("run completes")
        .summary
}

fn check_case(case: u32) {
    let tuned = format!("tuned-case{case}");
    let paper = format!("paper-case{case}");
    let with_nn = run(&tuned, true);
    let without_nn = run(&tuned, false);
    let literal_without_nn = run(&paper, false);
    let gain = without_nn.position_error_rms_m / with_nn.position_error_rms_m;
    assert!(
        gain >= 3.0,
        "{tuned}: NN lowers the RMS position error only {gain:.2}x \
         ({:.3e} m with, {:.3e} m without)",
        with_nn.position_error_rms_m,
        without_nn.position_error_rms_m
    );
    assert!(
        with_nn.position_error_rms_m <= 0.5 * literal_without_nn.position_error_rms_m,
        "{tuned} with NN ({:.3e} m) is not at most half of {paper} without NN ({:.3e} m)",
        with_nn.position_error_rms_m,
        literal_without_nn.position_error_rms_m
    );
    assert!(
        with_nn.force_error_rms_n <= 0.05,
        "{tuned}: RMS force error {:.3e} N over 0.05 N",
        with_nn.force_error_rms_n
    );
    assert!(!with_nn.nn_frozen, "{tuned}: the NN froze");
    assert!(with_nn.constraint_drift_max_m <= 1e-9);
}

#[test]
fn tuned_case1_nn_beats_its_own_loop_without_nn_and_the_literal_preset() {
    check_case(1);
}

#[test]
fn tuned_case2_nn_beats_its_own_loop_without_nn_and_the_literal_preset() {
    check_case(2);
}

#[test]
fn same_seed_gives_the_same_numbers_to_the_last_bit() {
    let config = Config::preset("paper-case1").expect("preset loads");
    let a = simulate(&config, "paper-case1", 0.0, true).expect("run");
    let b = simulate(&config, "paper-case1", 0.0, true).expect("run");
    assert_eq!(a.summary, b.summary);
    assert_eq!(a.samples.len(), b.samples.len());
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.u1.to_bits(), y.u1.to_bits(), "t = {}", x.t);
        assert_eq!(x.u2.to_bits(), y.u2.to_bits(), "t = {}", x.t);
        assert_eq!(x.e_p.to_bits(), y.e_p.to_bits(), "t = {}", x.t);
    }
}

#[test]
fn a_different_seed_gives_different_numbers() {
    // Guards the test above against a seed that is silently ignored.
    let mut config = Config::preset("paper-case1").expect("preset loads");
    let a = simulate(&config, "paper-case1", 0.0, false)
        .expect("run")
        .summary;
    config.controller.nn.seed += 1;
    let b = simulate(&config, "paper-case1", 0.0, false)
        .expect("run")
        .summary;
    assert_ne!(a.position_error_rms_m, b.position_error_rms_m);
}

#[test]
fn the_window_excludes_the_transient() {
    let config = Config::preset("tuned-case1").expect("preset loads");
    let whole = simulate(&config, "tuned-case1", 0.0, false)
        .expect("run")
        .summary;
    let late = simulate(&config, "tuned-case1", WINDOW_FROM_S, false)
        .expect("run")
        .summary;
    assert_eq!(whole.cycles, late.cycles);
    assert!(late.position_error_max_m < whole.position_error_max_m);
}
