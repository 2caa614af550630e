//! Force profiles on the rigid wall (`trajectory.force_profile`): the
//! measured force follows each, and a ramp or a sine causes no torque jump
//! (the largest torque step of the run stays within twice the constant
//! profile's).

use nncomp::experiment::Config;
use nncomp::sim::simulate;
use nncomp::trajectory::{ForceProfile, SineTrajectory};

/// Force error RMS over [6, 12] s, force error RMS over the whole run, and
/// the largest torque step of the run.
fn run(profile: impl Fn(&mut SineTrajectory)) -> (f64, f64, f64) {
    let mut config = Config::preset("tuned-case1").expect("preset");
    profile(&mut config.trajectory);
    config.validate().expect("valid");
    let whole = simulate(&config, "tuned-case1", 0.0, true).expect("runs");
    let late = simulate(&config, "tuned-case1", 6.0, false).expect("runs");
    let max_step = whole
        .samples
        .windows(2)
        .map(|w| (w[1].u1 - w[0].u1).abs().max((w[1].u2 - w[0].u2).abs()))
        .fold(0.0, f64::max);
    (
        late.summary.force_error_rms_n,
        whole.summary.force_error_rms_n,
        max_step,
    )
}

#[test]
fn each_profile_is_followed_without_a_torque_jump() {
    let (constant_late, constant_all, constant_step) = run(|_| {});
    eprintln!("constant: force error rms {constant_late:.4} N over [6, 12] s, {constant_all:.4} N over the run; largest torque step {constant_step:.4} N m");
    let ramp = |t: &mut SineTrajectory| {
        t.force_profile = ForceProfile::Ramp;
        t.force_ramp_s = 2.0;
    };
    let sine = |t: &mut SineTrajectory| {
        t.force_profile = ForceProfile::Sine;
        t.force_amplitude_n = 2.0;
        t.force_frequency_hz = 0.5;
    };
    // Down to 0 N at 2 s and back at 4 s: followed again by [6, 12] s (a
    // step asks for a torque step, so its jump is not bounded here).
    let steps = |t: &mut SineTrajectory| {
        t.force_profile = ForceProfile::Steps;
        t.force_steps = vec![[2.0, 0.0], [4.0, 10.0]];
    };
    let (late, all, step) = run(steps);
    eprintln!("steps 10-0-10 N: force error rms {late:.4} N over [6, 12] s, {all:.4} N over the run; largest torque step {step:.4} N m");
    assert!(late < 0.5, "steps: {late} N");
    for (name, (late, all, step)) in [("ramp 2 s", run(ramp)), ("sine 2 N, 0.5 Hz", run(sine))] {
        eprintln!("{name}: force error rms {late:.4} N over [6, 12] s, {all:.4} N over the run; largest torque step {step:.4} N m");
        assert!(late < 0.5, "{name}: {late} N");
        assert!(
            step <= 2.0 * constant_step,
            "{name}: a torque step of {step} N m against {constant_step} N m"
        );
    }
}
