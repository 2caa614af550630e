//! The stability envelope of the `robust-case*` presets (docs/ROBUSTNESS.md),
//! run as a user runs it: `nncomp sweep` over the shipped grids
//! (`sweeps/envelope-case*.toml`: the nominal model scaled by 0.5 to 1.6 and
//! the true one, four trajectory frequencies, NN on and off, 60 s each).
//! Every run stays in contact after the approach, no guard fires, the NN
//! never freezes and never hurts, and where the nominal model is the printed
//! one or smaller it helps at least 2x at 0.25 Hz and 1.5x at 0.5 Hz. Also:
//! the weight norm under 0.2 N of force noise over 600 s, and the tuned
//! presets' NN gain on the paper's trajectory.

mod support;

use std::collections::BTreeMap;

use nncomp::experiment::Config;
use nncomp::sim::simulate;
use serde_json::Value;
use support::{instance, run_ok, Scratch, NNCOMP};

/// The nominal model's label: its scale of the preset's `m11` (1.0), or
/// "exact" for the true model.
fn label(nominal: &Value) -> String {
    let m11 = nominal["m11"].as_f64().unwrap();
    if (m11 - 1.747).abs() < 1e-9 {
        "exact".into()
    } else {
        format!("{m11}")
    }
}

#[test]
fn the_robust_presets_hold_the_envelope() {
    let scratch = Scratch::new(&instance("envelope"));
    for case in ["1", "2"] {
        let grid = format!(
            "{}/sweeps/envelope-case{case}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let out = scratch.path(&format!("case{case}.jsonl"));
        run_ok(
            &scratch,
            &format!("sweep-{case}"),
            NNCOMP,
            &["sweep", &grid, "--out", out.to_str().unwrap()],
        );
        let text = std::fs::read_to_string(&out).unwrap();
        // (nominal, frequency) -> (NN on, NN off) position error RMS in mm.
        let mut table: BTreeMap<(String, String), [f64; 2]> = BTreeMap::new();
        let mut lines = 0;
        for line in text.lines() {
            lines += 1;
            let v: Value = serde_json::from_str(line).unwrap();
            let p = &v["point"];
            let what = format!("robust-case{case} at {p}");
            assert!(v.get("refused").is_none(), "{what}: {}", v["refused"]);
            assert!(v.get("error").is_none(), "{what}: {}", v["error"]);
            let s = &v["summary"];
            assert!(
                s["contacts_made"].as_u64().unwrap() >= 1,
                "{what}: no contact"
            );
            assert_eq!(s["contacts_lost"], 0, "{what}: contact lost");
            assert_eq!(s["nn_frozen"], false, "{what}: NN froze");
            let key = (
                label(&p["controller.nominal"]),
                p["trajectory"]["frequency_hz"].to_string(),
            );
            let nn = p["controller.nn.enabled"].as_bool().unwrap();
            table.entry(key).or_insert([0.0; 2])[usize::from(!nn)] =
                s["position_error_rms_m"].as_f64().unwrap() * 1e3;
        }
        assert_eq!(lines, 48);
        for ((nominal, f), [on, off]) in &table {
            let what = format!(
                "robust-case{case}, nominal x{nominal}, {f} Hz: NN on {on:.3} mm, off {off:.3} mm"
            );
            eprintln!("{what}");
            assert!(*on <= (1.2 * off).max(off + 0.05), "{what}: the NN hurts");
            if ["0.5", "0.7", "1"].contains(&nominal.as_str()) {
                if f == "0.25" {
                    assert!(off / on >= 2.0, "{what}: NN gain under 2x");
                }
                if f == "0.5" {
                    assert!(off / on >= 1.5, "{what}: NN gain under 1.5x");
                }
            }
        }
    }
}

#[test]
fn under_force_noise_the_weight_norm_stays_bounded_for_600_s() {
    // The weight norm at 150, 300 and 600 s of the same run (each a run of
    // its own length: the runs are deterministic, so the shorter ones are
    // the longer one's beginning).
    let norm_at = |duration_s: f64, sigma_mod: f64| {
        let mut c = Config::preset("robust-case1").expect("preset");
        c.plant.sensors.force_noise_sigma_n = 0.2;
        c.controller.nn.sigma_mod = sigma_mod;
        c.run.duration_s = duration_s;
        let run = simulate(&c, "robust-case1", 0.0, false).expect("runs");
        assert_eq!(run.summary.contacts_lost, 0);
        run.summary.nn_weight_norm
    };
    let robust: Vec<f64> = [150.0, 300.0, 600.0]
        .iter()
        .map(|d| norm_at(*d, 0.01))
        .collect();
    let plain: Vec<f64> = [150.0, 300.0, 600.0]
        .iter()
        .map(|d| norm_at(*d, 0.0))
        .collect();
    eprintln!("weight norm at 150, 300, 600 s: sigma-mod 0.01 {robust:?}, paper's laws {plain:?}");
    assert!(robust[2] <= robust[0] * 1.02, "{robust:?}");
    assert!(
        robust[2] < plain[2],
        "the leakage holds the norm lower: {robust:?} {plain:?}"
    );
}

#[test]
fn the_tuned_presets_keep_an_nn_gain_of_5x_on_the_papers_trajectory() {
    for preset in ["tuned-case1", "tuned-case2"] {
        let mut with = Config::preset(preset).expect("preset");
        let mut without = with.clone();
        without.controller.nn.enabled = false;
        with.controller.nn.enabled = true;
        let on = simulate(&with, preset, 6.0, false)
            .unwrap()
            .summary
            .position_error_rms_m;
        let off = simulate(&without, preset, 6.0, false)
            .unwrap()
            .summary
            .position_error_rms_m;
        eprintln!("{preset}: NN gain {:.2}x", off / on);
        assert!(
            off / on >= 5.0,
            "{preset}: {on} m with the NN, {off} m without"
        );
    }
}
