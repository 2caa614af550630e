//! `nncomp sim` as a user runs it: the JSON keys, the table, the files it
//! writes, and the errors for bad input.

mod support;

use std::process::Command;

use support::{instance, Scratch, NNCOMP};

fn nncomp(args: &[&str]) -> std::process::Output {
    Command::new(NNCOMP)
        .args(args)
        .output()
        .expect("nncomp runs")
}

#[test]
fn json_summary_has_every_documented_key() {
    let out = nncomp(&[
        "sim",
        "--preset",
        "paper-case2",
        "--duration",
        "1",
        "--from",
        "0.5",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in [
        "preset",
        "nn",
        "duration_s",
        "window_from_s",
        "cycles",
        "position_error_rms_m",
        "position_error_max_m",
        "force_error_rms_n",
        "force_error_max_n",
        "s_rms",
        "constraint_drift_max_m",
        "nn_weight_norm",
        "nn_frozen",
    ] {
        assert!(v.get(key).is_some(), "missing `{key}` in {v}");
    }
    assert_eq!(v["preset"], "paper-case2");
    assert_eq!(v["cycles"], 1000);
    assert_eq!(v["window_from_s"], 0.5);
    assert_eq!(v["nn"], true);
}

#[test]
fn no_nn_flag_reaches_the_summary() {
    let out = nncomp(&[
        "sim",
        "--preset",
        "tuned-case1",
        "--duration",
        "0.5",
        "--no-nn",
        "--json",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["nn"], false);
    assert_eq!(v["nn_weight_norm"], 0.0);
}

#[test]
fn table_is_printed_without_json() {
    let out = nncomp(&["sim", "--duration", "0.2"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("position error rms") && text.contains("tuned-case1"),
        "{text}"
    );
}

#[test]
fn csv_and_figures_are_written() {
    let scratch = Scratch::new(&instance("files"));
    let csv = scratch.path("run.csv");
    let plots = scratch.path("figs");
    let out = nncomp(&[
        "sim",
        "--duration",
        "1",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let samples = nncomp::report::read_csv(&csv).expect("CSV reads back");
    assert_eq!(samples.len(), 1000);
    assert!(samples.iter().all(|s| s.lambda_d == 10.0));
    for (fig, legend) in [
        ("position_error.svg", "without NN"),
        ("force_error.svg", "without NN"),
        ("nn_output.svg", "v2"),
    ] {
        let svg = std::fs::read_to_string(plots.join(fig)).expect("figure written");
        assert!(
            svg.starts_with("<svg") && svg.contains(legend),
            "{fig} lacks `{legend}`"
        );
        assert!(svg.contains("t [s]"), "{fig} has no x axis label");
    }
}

#[test]
fn unknown_preset_fails_and_lists_the_presets() {
    let out = nncomp(&["sim", "--preset", "paper-case3"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("paper-case3") && err.contains("paper-case1"),
        "{err}"
    );
}

#[test]
fn bad_config_file_names_the_key_and_value() {
    let scratch = Scratch::new(&instance("badcfg"));
    let path = scratch.write("bad.toml", "[controller.nn]\ngamma1 = -2.0\n");
    let out = nncomp(&["sim", "--config", &path]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller.nn.gamma1") && err.contains("-2"),
        "{err}"
    );

    scratch.write("bad.toml", "[plant]\nsubstepz = 3\n");
    let out = nncomp(&["sim", "--config", &path]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("substepz") && err.contains("bad.toml"),
        "{err}"
    );
}

#[test]
fn window_outside_the_run_is_refused() {
    let out = nncomp(&["sim", "--duration", "1", "--from", "2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--from"));
}

#[test]
fn a_diverging_run_stops_with_a_clear_message() {
    // The literal preset drifts off the trajectory; at 0.5 m the divergence
    // guard stops it (docs/SAFETY.md) instead of running into a singularity.
    let out = nncomp(&[
        "sim",
        "--preset",
        "paper-case1",
        "--duration",
        "60",
        "--json",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("diverged") && err.contains("0.5 m"), "{err}");
    assert!(
        out.stdout.is_empty(),
        "no summary is printed for a failed run"
    );
}

#[test]
fn record_without_an_output_names_both_and_relay_without_zenoh_says_how_to_build() {
    let out = nncomp(&["record", "--instance", "nothing-here"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--csv") && err.contains("--mcap"), "{err}");
    // The default build has no Zenoh: the relay says so instead of starting.
    if !cfg!(feature = "zenoh") {
        let out = nncomp(&["relay", "--instance", "nothing-here", "--zenoh"]);
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--features zenoh"), "{err}");
    }
}
