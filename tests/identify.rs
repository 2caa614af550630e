//! `nncomp identify` (issue 22, item 1) against real plant processes over
//! iceoryx2, each on its own instance: the five-bar's four coefficients
//! fitted from a plant whose `[plant.dynamics]` the test picks (not a
//! preset's), with exact sensors and with the robust presets' encoders and
//! force noise; the mock device (not a five-bar) refused with the reason;
//! and the fitted model used as `[controller.nominal]` in a run.

mod support;

use serde_json::Value;
use support::*;

/// The test's true robot: none of the presets' numbers.
const TRUTH: [(&str, f64); 4] = [
    ("m11", 2.1),
    ("m22", 1.2),
    ("m12", 0.55),
    ("coriolis", 0.55),
];

fn dynamics_toml(values: &[(&str, f64); 4], table: &str) -> String {
    let mut text = format!("[{table}]\n");
    for (k, v) in values {
        text.push_str(&format!("{k} = {v:?}\n"));
    }
    text
}

/// Starts nncomp-plant on its own instance with `preset` and the test's
/// plant dynamics (`truth`) layered over it, in lockstep.
fn plant(scratch: &Scratch, id: &str, preset: &str, overlay: &str) -> Proc {
    let config = scratch.write("plant.toml", overlay);
    let mut p = Proc::spawn(
        scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            id,
            "--preset",
            preset,
            "--config",
            &config,
            "--no-watchdog",
            "--json",
        ],
    );
    p.wait_for_log("plant running", |l| l.contains("plant running"));
    p
}

/// `nncomp identify --lockstep --json` on `id`, with `extra` arguments.
fn identify(scratch: &Scratch, id: &str, preset: &str, extra: &[&str]) -> Proc {
    let mut args = vec![
        "identify",
        "--instance",
        id,
        "--preset",
        preset,
        "--lockstep",
        "--json",
    ];
    args.extend_from_slice(extra);
    let mut p = Proc::spawn(scratch, "identify", NNCOMP, &args);
    p.wait();
    p
}

/// Identifies the test's robot under `preset`'s sensors; each coefficient
/// within `tolerance` (relative) of the truth.
fn recovers_the_truth(label: &str, preset: &str, tolerance: f64) {
    let _ipc = shared();
    let id = instance(label);
    let scratch = Scratch::new(&id);
    let mut plant = plant(
        &scratch,
        &id,
        preset,
        &dynamics_toml(&TRUTH, "plant.dynamics"),
    );
    let mut run = identify(&scratch, &id, preset, &[]);
    assert_eq!(run.wait().code(), Some(0), "{}", run.dump());
    plant.signal(libc::SIGTERM);
    plant.wait();
    let found = run.json();
    assert_eq!(found["accepted"], Value::Bool(true), "{found}");
    let nominal = found["nominal"].as_object().expect("a table");
    // Exactly the keys of [controller.nominal], with a standard error each.
    let mut keys: Vec<&str> = nominal.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["coriolis", "m11", "m12", "m22"], "{found}");
    let mut report = Vec::new();
    for (key, truth) in TRUTH {
        let fitted = nominal[key].as_f64().expect("a number");
        let error = fitted / truth - 1.0;
        let se = found["standard_error"][key].as_f64().expect("a number");
        report.push(format!(
            "{key} {fitted:.5} ({:+.3} %, se {se:.2e})",
            100.0 * error
        ));
        assert!(
            error.abs() <= tolerance,
            "{key}: {fitted} against {truth} ({:+.2} %)\n{found}",
            100.0 * error
        );
    }
    eprintln!(
        "{label}: {}; residual {:.2e}, condition {:.1}",
        report.join(", "),
        found["residual_relative"].as_f64().unwrap_or(f64::NAN),
        found["condition"].as_f64().unwrap_or(f64::NAN)
    );
}

#[test]
fn the_coefficients_come_back_within_2_percent_with_exact_sensors() {
    recovers_the_truth("identify-exact", "tuned-case1", 0.02);
}

#[test]
fn the_coefficients_come_back_within_5_percent_through_the_robust_presets_sensors() {
    // 2^17-count encoders, differenced velocity, force noise 0.05 N, the
    // compliant wall from 5 mm off it, contact phases.
    recovers_the_truth("identify-robust", "robust-case1", 0.05);
}

#[test]
fn the_mock_device_is_refused_with_the_reason() {
    let _ipc = shared();
    let id = instance("identify-mock");
    let scratch = Scratch::new(&id);
    let mut mock = Proc::spawn(
        &scratch,
        "mock",
        PLANT,
        &[
            "--instance",
            &id,
            "--preset",
            "tuned-case1",
            "--bridge",
            "mock",
            "--no-watchdog",
        ],
    );
    mock.wait_for_log("plant running", |l| l.contains("plant running"));
    let mut run = identify(&scratch, &id, "tuned-case1", &[]);
    assert_eq!(run.wait().code(), Some(1), "{}", run.dump());
    mock.signal(libc::SIGTERM);
    mock.wait();
    let err = run.stderr();
    // The device leaves the wall at once (J q'' = tau - b q' per joint):
    // the controller refuses its states, and nothing is fitted.
    assert!(err.contains("off the wall"), "{err}");
    assert!(err.contains("nothing was fitted"), "{err}");
}

/// Position error RMS over [6, 12] s of `nncomp sim` with `overlay`.
fn position_error(scratch: &Scratch, label: &str, overlay: &str, no_nn: bool) -> f64 {
    let file = scratch.write(&format!("{label}.toml"), overlay);
    let mut args = vec!["--preset", "tuned-case1", "--config", &file, "--from", "6"];
    if no_nn {
        args.push("--no-nn");
    }
    let summary: Value = serde_json::from_str(&sim(scratch, label, &args)).expect("JSON");
    summary["position_error_rms_m"].as_f64().expect("a number")
}

#[test]
fn the_identified_model_brings_the_run_without_nn_near_the_exact_model() {
    let _ipc = shared();
    let id = instance("identify-30");
    let scratch = Scratch::new(&id);
    // The true robot 30 % heavier than the paper's (the preset's plant).
    let heavier = [
        ("m11", 1.3 * 1.747),
        ("m22", 1.3 * 1.439),
        ("m12", 1.3 * 0.467),
        ("coriolis", 1.3 * 0.467),
    ];
    let truth = dynamics_toml(&heavier, "plant.dynamics");
    let mut plant = plant(&scratch, &id, "tuned-case1", &truth);
    let snippet = scratch.path("nominal.toml");
    let snippet_arg = snippet.display().to_string();
    let mut run = identify(&scratch, &id, "tuned-case1", &["--toml", &snippet_arg]);
    assert_eq!(run.wait().code(), Some(0), "{}", run.dump());
    plant.signal(libc::SIGTERM);
    plant.wait();
    let identified = std::fs::read_to_string(&snippet).expect("the snippet was written");
    assert!(identified.contains("[controller.nominal]"), "{identified}");

    let with = |nominal: &str| format!("{truth}{nominal}");
    let exact = dynamics_toml(&heavier, "controller.nominal");
    let off_identified = position_error(&scratch, "off-id", &with(&identified), true);
    let off_exact = position_error(&scratch, "off-exact", &with(&exact), true);
    let on_identified = position_error(&scratch, "on-id", &with(&identified), false);
    let on_preset = position_error(&scratch, "on-preset", &truth, false);
    eprintln!(
        "no NN: {:.4} mm identified, {:.4} mm exact ({:.3}x); NN: {:.4} mm identified, {:.4} mm \
         the preset's model",
        1e3 * off_identified,
        1e3 * off_exact,
        off_identified / off_exact,
        1e3 * on_identified,
        1e3 * on_preset
    );
    assert!(
        off_identified <= 1.2 * off_exact,
        "{off_identified} vs {off_exact}"
    );
    assert!(on_identified <= on_preset, "{on_identified} vs {on_preset}");
}
