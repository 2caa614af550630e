//! The pre-flight at load (issue 23; docs/SAFETY.md, "The pre-flight"):
//! the paths the issue found getting through validation are refused by
//! `nncomp sim` and `nncomp-controller` before any cycle runs, with the
//! status of a bad configuration and the key named; every preset and every
//! point of the envelope sweeps passes unchanged; and a seeded fuzz of
//! mutated configurations never panics and names a key in every refusal.

mod support;

use std::collections::BTreeSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::process::Command;

use nncomp::experiment::{Config, PRESETS};
use nncomp::sweep::Sweep;
use nncomp_controller::cli::ControllerFile;
use nncomp_core::random::SplitMix64;
use support::{instance, Scratch, CONTROLLER, NNCOMP};

/// The three configurations of issue 23, and the key each must name.
const ISSUE_23: [(&str, &str, &str); 3] = [
    (
        "[trajectory]\noffset_m = 1.5\n",
        "trajectory.offset_m",
        "1.5",
    ),
    (
        "[trajectory]\namplitude_m = 0.9\n",
        "trajectory.amplitude_m",
        "0.9",
    ),
    (
        "[trajectory]\noffset_m = 9223372036854775807\n",
        "trajectory.offset_m",
        "9223372036854776000",
    ),
];

/// A configuration every program refuses for a bad value (README: "A bad
/// value stops the run before it starts"): the status to compare with.
const BAD_VALUE: &str = "[controller]\nk_d = -1.0\n";

fn run(program: &str, args: &[&str]) -> std::process::Output {
    Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program} runs: {e}"))
}

#[test]
fn the_issue_s_paths_are_refused_by_the_library_naming_key_and_value() {
    let scratch = Scratch::new(&instance("lib"));
    for (i, (text, key, value)) in ISSUE_23.iter().enumerate() {
        let path = scratch.write(&format!("case{i}.toml"), text);
        let err = Config::layered("tuned-case1", Some(Path::new(&path)))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(value),
            "{text}: {err}"
        );
        let err =
            ControllerFile::experiment("tuned-case1", Some(Path::new(&path)), None, false, 0.0)
                .unwrap_err()
                .to_string();
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(value),
            "controller view, {text}: {err}"
        );
    }
    // What each says: the start, and the first time and value of the
    // singularity margin.
    let path = scratch.write("far.toml", ISSUE_23[0].0);
    let err = Config::layered("tuned-case1", Some(Path::new(&path)))
        .unwrap_err()
        .to_string();
    assert!(err.contains("1.1500 m from the robot's start"), "{err}");
    let path = scratch.write("wide.toml", ISSUE_23[1].0);
    let err = Config::layered("tuned-case1", Some(Path::new(&path)))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("singularity guard's margin at t = ") && err.contains("|det [J; P]| = "),
        "{err}"
    );
}

#[test]
fn the_issue_s_paths_are_refused_by_sim_and_the_controller_daemon_before_any_cycle() {
    let scratch = Scratch::new(&instance("bins"));
    let bad = scratch.write("bad.toml", BAD_VALUE);
    let inst = instance("refused");
    let sim_status = run(NNCOMP, &["sim", "--config", &bad]).status.code();
    let controller_status = run(
        CONTROLLER,
        &["--instance", &inst, "--lockstep", "--config", &bad],
    )
    .status
    .code();
    assert_ne!(sim_status, Some(0));
    assert_ne!(controller_status, Some(0));
    for (i, (text, key, _)) in ISSUE_23.iter().enumerate() {
        let path = scratch.write(&format!("case{i}.toml"), text);
        let out = run(NNCOMP, &["sim", "--config", &path, "--json"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), sim_status, "nncomp sim, {text}: {err}");
        assert!(err.contains(key), "nncomp sim, {text}: {err}");
        assert!(
            !err.contains("controller fault") && out.stdout.is_empty(),
            "nncomp sim ran: {err}"
        );
        let out = run(
            CONTROLLER,
            &[
                "--instance",
                &inst,
                "--lockstep",
                "--config",
                &path,
                "--json",
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            controller_status,
            "nncomp-controller, {text}: {err}"
        );
        assert!(err.contains(key), "nncomp-controller, {text}: {err}");
        assert!(
            !err.contains("controller running") && out.stdout.is_empty(),
            "nncomp-controller started its loop: {err}"
        );
    }
}

#[test]
fn every_preset_and_every_envelope_point_passes_the_preflight_unchanged() {
    for (name, _) in PRESETS {
        for no_nn in [false, true] {
            let c = Config::experiment(name, None, None, no_nn, 0.0)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            // Timed for the note only (no timing is asserted).
            let started = std::time::Instant::now();
            let p = c.preflight().unwrap_or_else(|e| panic!("{name}: {e}"));
            let took_ms = started.elapsed().as_secs_f64() * 1e3;
            assert!(p.warnings.is_empty(), "{name}: {:?}", p.warnings);
            ControllerFile::experiment(name, None, None, no_nn, 0.0)
                .unwrap_or_else(|e| panic!("{name}, the controller's view: {e}"));
            if !no_nn {
                eprintln!(
                    "{name}: {} samples over {} s in {took_ms:.2} ms, min |det [J; P]| {:.4} at {} s, peak |tau_{}| {:.2} N m at {} s, first cycle {:.2} N m",
                    p.walk.samples,
                    p.walk.horizon_s,
                    p.walk.min_det.0,
                    p.walk.min_det.1,
                    p.walk.peak.joint + 1,
                    p.walk.peak.torque_nm,
                    p.walk.peak.at_s,
                    p.first_cycle_nm
                );
            }
        }
    }
    for case in ["1", "2"] {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("sweeps/envelope-case{case}.toml"));
        let sweep = Sweep::load(&path).unwrap();
        let mut peak: f64 = 0.0;
        for i in 0..sweep.len() {
            let (_, c) = sweep
                .point_config(i)
                .unwrap_or_else(|e| panic!("envelope-case{case} point {i}: {e}"));
            let p = c.preflight().expect("passed above");
            peak = peak.max(p.walk.peak.torque_nm.max(p.first_cycle_nm));
        }
        eprintln!("envelope-case{case}: every point passes; largest torque {peak:.2} N m");
    }
}

/// Every dotted leaf key of `table`, with its value, and every table.
fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if let toml::Value::Table(t) = v {
            out.push((key.clone(), v.clone()));
            leaves(&key, t, out);
        } else {
            out.push((key, v.clone()));
        }
    }
}

/// Puts `value` at the dotted `key` of `table`.
fn insert(table: &mut toml::Table, key: &str, value: toml::Value) {
    match key.split_once('.') {
        None => {
            table.insert(key.to_owned(), value);
        }
        Some((head, rest)) => {
            let entry = table
                .entry(head.to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if !entry.is_table() {
                *entry = toml::Value::Table(toml::Table::new());
            }
            insert(entry.as_table_mut().unwrap(), rest, value);
        }
    }
}

/// One mutation of `value`, chosen by `rng`: a wrong type, NaN, infinities,
/// huge, negative, zero, an empty table or array, or the value scaled.
fn mutate(rng: &mut SplitMix64, key: &str, value: &toml::Value) -> toml::Value {
    use toml::Value as V;
    let pick = rng.next_u64() % 16;
    let scale = 6.0 * rng.next_unit() - 3.0;
    match pick {
        0 => V::String("fuzz".into()),
        1 => V::Boolean(true),
        2 => V::Float(f64::NAN),
        3 => V::Float(f64::INFINITY),
        4 => V::Float(f64::NEG_INFINITY),
        5 => V::Float(1e308),
        6 => V::Integer(i64::MAX),
        7 => V::Float(-1e6),
        8 => V::Float(0.0),
        9 => V::Integer(-1),
        10 => V::Table(toml::Table::new()),
        11 => V::Array(Vec::new()),
        _ => match value {
            V::Float(x) => V::Float(x * scale),
            V::Integer(i) => V::Integer((*i as f64 * scale).round() as i64),
            // The trajectory's geometry, over and beyond the reachable wall.
            _ if key.starts_with("trajectory.") => V::Float(scale),
            other => other.clone(),
        },
    }
}

/// Whether a refusal names a key: a dotted key in backticks, or the
/// mutated key's own name (the TOML parser quotes the offending line).
fn names_a_key(message: &str, mutated: &[String]) -> bool {
    let quoted = message.split('`').skip(1).step_by(2).any(|w| {
        !w.is_empty()
            && w.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '.')
    });
    let leaf = mutated.iter().any(|k| {
        let leaf = k.rsplit('.').next().unwrap_or(k);
        message.contains(leaf)
    });
    quoted || leaf
}

/// Seeded, deterministic: 400 mutated configurations through the loaders
/// of `nncomp sim`/`run`/`sweep` and of `nncomp-controller` (load,
/// validation, pre-flight), and a handful of the refused through both
/// binaries.
#[test]
fn a_mutated_configuration_is_refused_naming_a_key_or_accepted_never_a_panic() {
    let scratch = Scratch::new(&instance("fuzz"));
    let presets = [
        "tuned-case1",
        "tuned-case1",
        "tuned-case1",
        "robust-case1",
        "paper-case2",
        "tuned-case2",
        "planar3-wall",
        "ur5-table",
    ];
    let mut rng = SplitMix64(23);
    let (mut accepted, mut refused) = (0, 0);
    let mut refused_files = Vec::new();
    let mut keys_refused = BTreeSet::new();
    for case in 0..400 {
        let preset = presets[(rng.next_u64() % presets.len() as u64) as usize];
        let base = toml::Table::try_from(Config::preset(preset).unwrap()).unwrap();
        let mut keys = Vec::new();
        leaves("", &base, &mut keys);
        keys.retain(|(k, _)| k != "description");
        let mut overlay = toml::Table::new();
        let mut mutated = Vec::new();
        for _ in 0..1 + rng.next_u64() % 3 {
            let (key, value) = &keys[(rng.next_u64() % keys.len() as u64) as usize];
            insert(&mut overlay, key, mutate(&mut rng, key, value));
            mutated.push(key.clone());
        }
        let text = toml::to_string(&overlay).unwrap();
        let what = format!("case {case} on {preset}:\n{text}");
        let path = scratch.write("case.toml", &text);
        let sim_side = catch_unwind(AssertUnwindSafe(|| {
            Config::experiment(preset, Some(Path::new(&path)), None, false, 0.0)
        }))
        .unwrap_or_else(|_| panic!("the loader panicked, {what}"));
        let controller_side = catch_unwind(AssertUnwindSafe(|| {
            ControllerFile::experiment(preset, Some(Path::new(&path)), None, false, 0.0)
        }))
        .unwrap_or_else(|_| panic!("the controller's loader panicked, {what}"));
        for result in [
            sim_side.as_ref().err().map(ToString::to_string),
            controller_side.as_ref().err().map(ToString::to_string),
        ]
        .into_iter()
        .flatten()
        {
            assert!(
                names_a_key(&result, &mutated),
                "no key named: {result}\n{what}"
            );
        }
        match &sim_side {
            Ok(_) => accepted += 1,
            Err(e) => {
                refused += 1;
                if let nncomp_core::settings::ConfigError::OutOfRange { key, .. } = e {
                    keys_refused.insert(*key);
                }
                if refused_files.len() < 4 && preset == "tuned-case1" && controller_side.is_err() {
                    refused_files.push((
                        scratch.write(&format!("refused{case}.toml"), &text),
                        what.clone(),
                    ));
                }
            }
        }
    }
    eprintln!("400 cases: {accepted} accepted, {refused} refused; keys named: {keys_refused:?}");
    assert!(
        accepted > 20 && refused > 100,
        "the fuzz exercises both outcomes"
    );
    // A handful through the binaries: the status of a bad configuration,
    // a key named.
    let bad = scratch.write("bad.toml", BAD_VALUE);
    let inst = instance("fuzzbin");
    let sim_status = run(NNCOMP, &["sim", "--config", &bad]).status.code();
    let controller_status = run(
        CONTROLLER,
        &["--instance", &inst, "--lockstep", "--config", &bad],
    )
    .status
    .code();
    assert!(!refused_files.is_empty());
    for (path, what) in &refused_files {
        let out = run(NNCOMP, &["sim", "--config", path, "--duration", "0.1"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), sim_status, "{what}{err}");
        assert!(err.contains("config"), "{what}{err}");
        let out = run(
            CONTROLLER,
            &["--instance", &inst, "--lockstep", "--config", path],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), controller_status, "{what}{err}");
        assert!(err.contains("config"), "{what}{err}");
    }
}

#[test]
fn torque_arms_and_waypoints_are_walked_too() {
    let scratch = Scratch::new(&instance("more"));
    let layered = |preset: &str, name: &str, text: &str| {
        let path = scratch.write(name, text);
        Config::layered(preset, Some(Path::new(&path)))
    };
    // A path too fast for the plant's 50 N m: refused, naming the first
    // time over the limit and the override; with it, a warning.
    let fast = "[trajectory]\nfrequency_hz = 3.0\n";
    let err = layered("tuned-case1", "fast.toml", fast)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`trajectory.frequency_hz` = 3")
            && err.contains("over plant.torque_limit_nm = 50 N m")
            && err.contains("controller.torque_preflight = \"warn\""),
        "{err}"
    );
    let warned = layered(
        "tuned-case1",
        "warned.toml",
        &format!("{fast}[controller]\ntorque_preflight = \"warn\"\n"),
    )
    .expect("the override runs it");
    let warnings = warned.preflight_warnings();
    assert!(
        warnings.iter().any(|w| w.contains("running anyway")),
        "{warnings:?}"
    );
    // A URDF arm's circle too wide for the UR5 on its table.
    let err = layered(
        "ur5-table",
        "wide.toml",
        "[trajectory]\namplitude_m = 0.6\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("`trajectory.amplitude_m` = 0.6")
            && err.contains("singularity guard's margin"),
        "{err}"
    );
    // Waypoints that run off the reachable wall (0.847 m at most).
    let csv = scratch.write("far.csv", "t_s,r_pd_m\n0.0,0.35\n1.0,0.95\n");
    let err = layered(
        "tuned-case1",
        "waypoints.toml",
        &format!("[trajectory]\nwaypoints_csv = \"{csv}\"\n"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("`trajectory.waypoints_csv`"), "{err}");
}
