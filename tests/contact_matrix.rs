//! The robust presets on contacts they were not tuned on (issue 21, item 3;
//! docs/REALISM.md, "The robust presets on other contacts"): robust-case1
//! and robust-case2, 12 s, errors over [6, 12] s, on the project's
//! compliant wall at 1e4 and 1e6 N/m (`nncomp sim`) and on the MuJoCo
//! bridge at its default contact (`nncomp run --lockstep --bridge`, real
//! processes), each against the same preset on its own 1e5 N/m wall:
//!
//! - contact made once and held (no loss);
//! - force error RMS at most 1.2x the 1e5 wall's, with the NN;
//! - the force's peak under 15 N;
//! - the NN's gain in position error over the run without it at least 2x.
//!
//! scripts/contact_matrix.py prints the same matrix as a table. Without
//! `mujoco` the MuJoCo rows are skipped with the reason, as in
//! tests/mujoco_bridge.rs.

mod support;

use serde_json::Value;
use support::*;

/// Largest force error RMS, as a multiple of the 1e5 N/m wall's.
const FORCE_RATIO: f64 = 1.2;
/// Largest force peak, N.
const PEAK_N: f64 = 15.0;
/// Smallest position error without the NN over the error with it.
const NN_GAIN: f64 = 2.0;

/// Where a run's plant comes from.
#[derive(Clone, Copy)]
enum Wall {
    /// The project's compliant wall at this stiffness, N/m (`nncomp sim`).
    Compliant(f64),
    /// examples/mujoco_bridge.py at its default contact, lockstep.
    Mujoco,
}

impl Wall {
    fn label(self) -> String {
        match self {
            Wall::Compliant(k) => format!("{k:e} N/m"),
            Wall::Mujoco => "MuJoCo".into(),
        }
    }
}

/// One 12 s run's summary over [6, 12] s.
fn run(scratch: &Scratch, preset: &str, wall: Wall, nn: bool) -> Value {
    let label = format!(
        "{preset}-{}-{}",
        wall.label(),
        if nn { "nn" } else { "off" }
    )
    .replace([' ', '/'], "");
    let mut args = vec!["--preset", preset, "--from", "6", "--json"];
    if !nn {
        args.push("--no-nn");
    }
    let summary = match wall {
        Wall::Compliant(k) => {
            let overlay = scratch.write(
                &format!("{label}.toml"),
                &format!("[plant.contact]\nstiffness_n_per_m = {k:?}\n"),
            );
            args.extend(["--config", overlay.as_str()]);
            let mut full = vec!["sim"];
            full.extend_from_slice(&args);
            run_ok(scratch, &label, NNCOMP, &full).json()
        }
        Wall::Mujoco => {
            let id = instance(&label);
            let bridge = "python3 examples/mujoco_bridge.py --no-watchdog --timeout 600";
            let mut full = vec!["run", "--lockstep", "--instance", &id, "--bridge", bridge];
            full.extend_from_slice(&args);
            let mut command = std::process::Command::new(NNCOMP);
            command
                .args(&full)
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .env("RUST_LOG", "warn");
            let mut p = Proc::start(scratch, &label, &mut command);
            p.wait_for_code(0);
            p.json()
        }
    };
    assert_eq!(summary["error"], Value::Null, "{label}: {summary}");
    summary
}

fn number(summary: &Value, key: &str) -> f64 {
    summary[key]
        .as_f64()
        .or_else(|| summary["controller"][key].as_f64())
        .unwrap_or_else(|| panic!("no {key} in {summary}"))
}

/// The four claims for `preset` on `wall`, against its 1e5 N/m figure.
fn holds_on(preset: &str, wall: Wall) {
    let scratch = Scratch::new(&instance(&format!("matrix-{preset}")));
    let reference = run(&scratch, preset, Wall::Compliant(1e5), true);
    let on = run(&scratch, preset, wall, true);
    let off = run(&scratch, preset, wall, false);
    let what = format!("{preset} on {}", wall.label());
    for (summary, nn) in [(&on, "NN on"), (&off, "NN off")] {
        assert_eq!(
            number(summary, "contacts_made"),
            1.0,
            "{what}, {nn}: {summary}"
        );
        assert_eq!(
            number(summary, "contacts_lost"),
            0.0,
            "{what}, {nn}: {summary}"
        );
        let peak = number(summary, "force_peak_n");
        assert!(peak < PEAK_N, "{what}, {nn}: force peak {peak} N");
    }
    let ratio = number(&on, "force_error_rms_n") / number(&reference, "force_error_rms_n");
    let gain = number(&off, "position_error_rms_m") / number(&on, "position_error_rms_m");
    eprintln!(
        "{what}: force error {:.4} N ({ratio:.3}x the 1e5 wall's), position {:.3} / {:.3} mm \
         with / without the NN ({gain:.2}x), peak {:.2} N",
        number(&on, "force_error_rms_n"),
        1e3 * number(&on, "position_error_rms_m"),
        1e3 * number(&off, "position_error_rms_m"),
        number(&on, "force_peak_n"),
    );
    assert!(
        ratio <= FORCE_RATIO,
        "{what}: force error {ratio}x the 1e5 wall's"
    );
    assert!(
        gain >= NN_GAIN,
        "{what}: the NN gains only {gain}x in position"
    );
}

#[test]
fn robust_case1_holds_on_a_soft_and_a_stiff_wall() {
    for k in [1e4, 1e6] {
        holds_on("robust-case1", Wall::Compliant(k));
    }
}

#[test]
fn robust_case2_holds_on_a_soft_and_a_stiff_wall() {
    for k in [1e4, 1e6] {
        holds_on("robust-case2", Wall::Compliant(k));
    }
}

#[test]
fn robust_case1_holds_on_mujocos_contact() {
    if mujoco_ready("robust_case1_holds_on_mujocos_contact") {
        let _ipc = shared();
        holds_on("robust-case1", Wall::Mujoco);
    }
}

#[test]
fn robust_case2_holds_on_mujocos_contact() {
    if mujoco_ready("robust_case2_holds_on_mujocos_contact") {
        let _ipc = shared();
        holds_on("robust-case2", Wall::Mujoco);
    }
}
