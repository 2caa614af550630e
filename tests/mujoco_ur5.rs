//! examples/mujoco_bridge.py with a URDF arm (issue 21, item 6): the UR5 of
//! `ur5-table` loaded from its URDF into MuJoCo (examples/mujoco_arm.py) as
//! a plant nobody here wrote, checked against the project's own model and
//! plant (docs/BRIDGE.md, "A URDF arm: the UR5 on MuJoCo"):
//!
//! - MuJoCo's mass matrix and bias of the loaded UR5 equal `nncomp model`'s
//!   within 1e-9 relative at random states, its tool point within 1e-12 m,
//!   and the bridge's start (its own inverse kinematics on MuJoCo's
//!   kinematics) equals the Rust start (`nncomp model --start`) within
//!   1e-9 rad;
//! - a lockstep `nncomp run --bridge` of `ur5-table` on it holds contact
//!   and tracks as `nncomp sim` does: position and force error RMS over
//!   [6, 12] s within 0.5 % (measured: +0.02 % and +0.05 %; MuJoCo's
//!   contact is soft where the project's table is rigid, so equality to the
//!   bit is not the claim).
//!
//! - started alone in free-run, with no controller, the bridge's safe
//!   torque holds the UR5 against gravity (MuJoCo's `g(q)`): its joints do
//!   not move (without it they drifted 0.049 rad in 2.5 s on MuJoCo's soft
//!   table).
//!
//! Needs `python3` with `iceoryx2` 0.10.0 and `mujoco` (4.1.0 checked);
//! without mujoco the tests print why they were skipped.

mod support;

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;
use support::{
    instance, joints_moved_until, mujoco_ready, run_ok, shared, sim, u64_of, Proc, Scratch, NNCOMP,
};

/// The claim of the model check: relative difference at most this.
const MODEL_TOLERANCE: f64 = 1e-9;
/// The claim on the start, rad.
const START_TOLERANCE_RAD: f64 = 1e-9;
/// The claim of the lockstep run: relative difference of each RMS from
/// `nncomp sim`'s (ten times the measured differences).
const RMS_TOLERANCE: f64 = 0.005;
/// Random states.
const STATES: usize = 300;
/// The UR5's joints.
const JOINTS: usize = 6;

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/mujoco_bridge.py")
}

/// SplitMix64 mapped to [lo, hi): the test's states, the same every run.
struct Draw(u64);

impl Draw {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        other => vec![other
            .as_f64()
            .unwrap_or_else(|| panic!("not a number: {other}"))],
    }
}

/// `max |a - b|` and `max |a - b| / max |b|`.
fn differences(a: &[f64], b: &[f64]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    (diff, diff / b.iter().map(|y| y.abs()).fold(0.0, f64::max))
}

/// The JSON lines a command prints, checked for exit status 0.
fn json_lines(label: &str, command: &mut Command) -> Vec<Value> {
    let out = command.output().unwrap_or_else(|e| panic!("{label}: {e}"));
    assert!(
        out.status.success(),
        "{label} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .expect("utf-8")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{label}: {e}: {l}")))
        .collect()
}

/// M, the bias and the tool point of MuJoCo's UR5 (the bridge's `--states`)
/// against `nncomp model --preset ur5-table --states` at 300 random states
/// (q in [-pi, pi]^6 rad, q' in [-3, 3]^6 rad/s, gravity on), and the
/// bridge's start against the Rust start.
#[test]
fn mujoco_ur5_has_the_projects_mass_matrix_bias_and_start() {
    let test = "mujoco_ur5_has_the_projects_mass_matrix_bias_and_start";
    if !mujoco_ready(test) {
        return;
    }
    let scratch = Scratch::new(&instance("ur5-model"));
    let mut draw = Draw(0x0075_5EED);
    let pi = std::f64::consts::PI;
    let lines: String = (0..STATES)
        .map(|_| {
            let q: Vec<f64> = (0..JOINTS).map(|_| draw.uniform(-pi, pi)).collect();
            let dq: Vec<f64> = (0..JOINTS).map(|_| draw.uniform(-3.0, 3.0)).collect();
            format!("{}\n", serde_json::json!({"q": q, "dq": dq}))
        })
        .collect();
    let states = scratch.write("states.jsonl", &lines);
    let preset = ["--preset", "ur5-table"];
    let mujoco = json_lines(
        "the bridge's --states",
        Command::new("python3")
            .arg(script())
            .args(preset)
            .args(["--states", &states]),
    );
    let project = json_lines(
        "nncomp model --states",
        Command::new(NNCOMP)
            .arg("model")
            .args(preset)
            .args(["--states", &states]),
    );
    assert_eq!(mujoco.len(), STATES);
    assert_eq!(project.len(), STATES);
    let mut worst = [(0.0f64, 0.0f64); 3];
    for (mj, rs) in mujoco.iter().zip(&project) {
        for (k, key) in ["mass_matrix", "bias", "tool_position_m"]
            .iter()
            .enumerate()
        {
            let (abs, rel) = differences(&numbers(&mj[key]), &numbers(&rs[key]));
            worst[k] = (worst[k].0.max(abs), worst[k].1.max(rel));
        }
    }
    let [m, bias, tool] = worst;
    eprintln!(
        "UR5, {STATES} states: M {:.2e} / {:.2e}, bias {:.2e} / {:.2e} (absolute / relative); \
         tool point {:.2e} m",
        m.0, m.1, bias.0, bias.1, tool.0
    );
    assert!(m.1 <= MODEL_TOLERANCE, "M differs by {:e}", m.1);
    assert!(
        bias.1 <= MODEL_TOLERANCE,
        "the bias differs by {:e}",
        bias.1
    );
    assert!(tool.0 <= 1e-12, "the tool point differs by {:e} m", tool.0);

    let bridge_start = &json_lines(
        "the bridge's --start",
        Command::new("python3")
            .arg(script())
            .args(preset)
            .arg("--start"),
    )[0];
    let rust_start = &json_lines(
        "nncomp model --start",
        Command::new(NNCOMP)
            .arg("model")
            .args(preset)
            .arg("--start"),
    )[0];
    assert_eq!(bridge_start["joints"], rust_start["joints"]);
    let (start, _) = differences(
        &numbers(&bridge_start["start_q_rad"]),
        &numbers(&rust_start["start_q_rad"]),
    );
    eprintln!("start: {start:.2e} rad from the Rust start");
    assert!(
        start <= START_TOLERANCE_RAD,
        "the bridge starts {start:e} rad from nncomp's start: {bridge_start} against {rust_start}"
    );
}

/// `nncomp run --lockstep --bridge` of ur5-table (NN on, 12 s) on MuJoCo's
/// UR5 against `nncomp sim` on the project's plant, over [6, 12] s.
#[test]
fn ur5_table_on_mujoco_holds_contact_and_tracks_like_sim() {
    let test = "ur5_table_on_mujoco_holds_contact_and_tracks_like_sim";
    if !mujoco_ready(test) {
        return;
    }
    let _ipc = shared();
    let scratch = Scratch::new(&instance("ur5-run"));
    let args = ["--preset", "ur5-table", "--from", "6"];
    let reference: Value = serde_json::from_str(&sim(&scratch, "sim", &args)).expect("sim JSON");
    let bridge = format!("python3 {} --no-watchdog", script().display());
    let mut run_args = vec!["run", "--lockstep", "--json", "--bridge", &bridge];
    run_args.extend_from_slice(&args);
    let run = run_ok(&scratch, "run", NNCOMP, &run_args);
    let summary = run.json();
    assert_eq!(summary["error"], Value::Null, "{}", run.dump());
    assert_eq!(u64_of(&summary, "cycles"), 12_000, "{summary}");
    assert_eq!(u64_of(&summary, "contacts_lost"), 0, "{summary}");
    let plant = &summary["plant"];
    assert_eq!(u64_of(plant, "samples_out_of_contact"), 0, "{plant}");
    assert_eq!(u64_of(plant, "commands_rejected_joint_count"), 0, "{plant}");
    let force_min = summary["force_min_n"].as_f64().expect("force_min_n");
    assert!(
        force_min > 9.9,
        "the force fell to {force_min} N: {summary}"
    );
    for key in ["position_error_rms_m", "force_error_rms_n"] {
        let mj = summary[key].as_f64().expect(key);
        let own = reference[key].as_f64().expect(key);
        let rel = (mj - own) / own;
        eprintln!(
            "{key}: MuJoCo {mj:.6e}, nncomp sim {own:.6e} ({:+.3} %)",
            rel * 1e2
        );
        assert!(
            rel.abs() <= RMS_TOLERANCE,
            "{key}: MuJoCo {mj} against nncomp sim {own} ({:+.3} %)",
            rel * 1e2
        );
    }
}

/// The bridge alone in free-run for 2 s of its own clock: the safe torque
/// (damping plus MuJoCo's `g(q)`) holds the UR5 where it started.
#[test]
fn the_mujoco_ur5_alone_holds_itself_against_gravity() {
    let test = "the_mujoco_ur5_alone_holds_itself_against_gravity";
    if !mujoco_ready(test) {
        return;
    }
    let _ipc = shared();
    let id = instance("ur5-hold");
    let scratch = Scratch::new(&id);
    let script = script().display().to_string();
    let mut bridge = Proc::spawn(
        &scratch,
        "mujoco",
        "python3",
        &[
            &script,
            "--instance",
            &id,
            "--preset",
            "ur5-table",
            "--clock",
            "free-run",
        ],
    );
    bridge.wait_for_log("that it is ready", |l| l.contains("mujoco_bridge: ready"));
    let (moved, time_s) = joints_moved_until(&id, 2.0);
    eprintln!("MuJoCo's UR5 alone for {time_s:.3} s: joints moved up to {moved:.3e} rad");
    assert!(
        moved < 1e-6,
        "the joints moved {moved} rad in {time_s} s without a controller"
    );
    bridge.signal(libc::SIGTERM);
    bridge.wait();
}
