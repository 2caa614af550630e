//! examples/mujoco_bridge.py: the paper's five-bar simulated by MuJoCo, a
//! physics engine this project did not write, as a plant-side bridge on the
//! project's Python wire module (docs/BRIDGE.md, "Your simulator as a
//! bridge"). Three claims, each checked against the project's own code:
//!
//! - the serial arm the bridge builds has the five-bar's dynamics: MuJoCo's
//!   mass matrix and bias, mapped to nncomp's absolute joint angles, equal
//!   `FiveBarDynamics` (and its tool point `FiveBarKinematics`) at random
//!   states, for the presets' robot and for two others;
//! - the real `nncomp-controller --lockstep` against it tracks as it does
//!   in `nncomp sim`: position and force error RMS over [6, 12] s within 1 %,
//!   tuned-case1 and paper-case1, NN on and off (MuJoCo's contact is soft
//!   and unilateral where the project's default wall is rigid, so equality
//!   to the bit is not the claim);
//! - `nncomp conform` passes against it with default options, follow and
//!   free-run clocking.
//!
//! Needs `python3` with `iceoryx2` 0.10.0 and `mujoco` (4.1.0 checked):
//! `python3 -m pip install iceoryx2==0.10.0 mujoco==4.1.0`. Without
//! iceoryx2 the tests fail as tests/python_bridge.rs does (unless
//! `NNCOMP_SKIP_PYTHON_BRIDGE=1`); without mujoco they print why they
//! were skipped.

mod support;

use std::path::PathBuf;
use std::process::Command;

use nalgebra::Vector2;
use nncomp::experiment::Config;
use nncomp::model::{ConstraintKinematics, RobotDynamics};
use serde_json::Value;
use support::conform::{assert_all_pass, conform_expecting_a_pass};
use support::{exclusive, instance, mujoco_ready, shared, sim, u64_of, Proc, Scratch, CONTROLLER};

/// Safety net passed to the bridge, in s.
const BRIDGE_SELF_TIMEOUT_S: &str = "600";
/// The claim of the model check: relative difference at most this.
const MODEL_TOLERANCE: f64 = 1e-9;
/// The claim of the lockstep runs: relative difference of each RMS.
const RMS_TOLERANCE: f64 = 0.01;
/// Random states per robot.
const STATES: usize = 500;

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/mujoco_bridge.py")
}

/// Starts the bridge on `id` with `args`, and waits until it has published
/// its first state.
fn bridge(scratch: &Scratch, id: &str, args: &[&str]) -> Proc {
    let mut command = Command::new("python3");
    command
        .arg(script())
        .args(["--instance", id, "--timeout", BRIDGE_SELF_TIMEOUT_S])
        .args(args);
    let mut p = Proc::start(scratch, "mujoco_bridge", &mut command);
    p.wait_for_log("that it is ready", |l| l.contains("mujoco_bridge: ready"));
    p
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

/// `max |a - b| / max |b|` over the entries; where `b` is all 0,
/// relative to `zero_scale` instead.
fn relative(a: &[f64], b: &[f64], zero_scale: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let scale = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    diff / if scale > 0.0 { scale } else { zero_scale }
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        other => vec![other
            .as_f64()
            .unwrap_or_else(|| panic!("not a number: {other}"))],
    }
}

/// The largest relative differences (M, bias) and the largest tool-point
/// distance (m) between the bridge's `--states` output and the project's
/// model, for preset `preset` with the overlay `overlay` (TOML, may be
/// empty).
fn model_differences(scratch: &Scratch, label: &str, preset: &str, overlay: &str) -> [f64; 3] {
    let config_file = scratch.write(&format!("{label}.toml"), overlay);
    let config = Config::layered(preset, Some(std::path::Path::new(&config_file)))
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    let (dynamics, kinematics) = (config.plant.dynamics, config.kinematics());
    let mut draw = Draw(0x5EED);
    let states: Vec<(Vector2<f64>, Vector2<f64>)> = (0..STATES)
        .map(|_| {
            let q = Vector2::new(draw.uniform(-3.2, 3.2), draw.uniform(-3.2, 3.2));
            let dq = Vector2::new(draw.uniform(-10.0, 10.0), draw.uniform(-10.0, 10.0));
            (q, dq)
        })
        .collect();
    let lines: String = states
        .iter()
        .map(|(q, dq)| {
            format!(
                "{{\"q\": [{}, {}], \"dq\": [{}, {}]}}\n",
                q[0], q[1], dq[0], dq[1]
            )
        })
        .collect();
    let states_file = scratch.write(&format!("{label}.jsonl"), &lines);
    let out = Command::new("python3")
        .arg(script())
        .args([
            "--preset",
            preset,
            "--config",
            &config_file,
            "--states",
            &states_file,
        ])
        .output()
        .expect("run the bridge's --states");
    assert!(
        out.status.success(),
        "{label}: --states failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let results: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(results.len(), STATES, "{label}: {text}");
    let mut worst = [0.0f64; 3];
    for ((q, dq), r) in states.iter().zip(&results) {
        let m = dynamics.inertia(q);
        let bias = dynamics.coriolis(q, dq) * dq + dynamics.gravity(q);
        let p = kinematics.forward_kinematics(q);
        let m_ref = [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]];
        // Without coupling (m12 = 0) the bias is 0: then relative to the
        // size of the inertial terms, max |M| max |q'|^2.
        let inertial = m.amax() * dq.amax().powi(2);
        worst[0] = worst[0].max(relative(&numbers(&r["mass_matrix"]), &m_ref, 0.0));
        worst[1] = worst[1].max(relative(
            &numbers(&r["bias"]),
            &[bias[0], bias[1]],
            inertial,
        ));
        let tool = numbers(&r["tool_position_m"]);
        worst[2] = worst[2].max(((tool[0] - p[0]).powi(2) + (tool[1] - p[1]).powi(2)).sqrt());
        assert_eq!(tool[2], 0.0, "{label}: the tool left the plane: {r}");
    }
    worst
}

/// The derivation of the module docstring of examples/mujoco_bridge.py,
/// checked at 500 random states (q in [-3.2, 3.2]^2 rad, q' in
/// [-10, 10]^2 rad/s) for three robots: the presets' (eq. 43, m12 = 0.467),
/// one with other links, a tilted wall and a negative m12 (the centre of
/// mass of link 2 on the other side of the elbow), and one with m12 = 0
/// (whose bias is 0: its difference is taken relative to
/// max |M| max |q'|^2).
#[test]
fn mujoco_model_has_the_five_bars_mass_matrix_and_bias() {
    let test = "mujoco_model_has_the_five_bars_mass_matrix_and_bias";
    if !mujoco_ready(test) {
        return;
    }
    let _shared = shared();
    let id = instance("model");
    let scratch = Scratch::new(&id);
    let other = "[robot]\nlink1_m = 0.5\nlink2_m = 0.7\n\
                 [surface]\npoint_m = [0.3, 0.2, 0.0]\nnormal = [0.6, -0.8, 0.0]\n\
                 [plant]\ninitial_position_m = 0.1\n\
                 [plant.dynamics]\nm11 = 2.2\nm22 = 0.8\nm12 = -0.6\ncoriolis = -0.6\n";
    let uncoupled = "[plant.dynamics]\nm12 = 0.0\ncoriolis = 0.0\n";
    for (label, overlay) in [("paper", ""), ("other", other), ("uncoupled", uncoupled)] {
        let [m, bias, tool] = model_differences(&scratch, label, "tuned-case1", overlay);
        eprintln!(
            "{label}: max relative difference M {m:.2e}, bias {bias:.2e}; tool point {tool:.2e} m"
        );
        assert!(m <= MODEL_TOLERANCE, "{label}: M differs by {m:e}");
        assert!(
            bias <= MODEL_TOLERANCE,
            "{label}: the bias differs by {bias:e}"
        );
        assert!(
            tool <= 1e-12,
            "{label}: the tool point differs by {tool:e} m"
        );
    }
}

/// The printed Coriolis coefficient (0.476, eq. 44) is no mechanism: the
/// bridge refuses it, naming the key.
#[test]
fn mujoco_bridge_refuses_a_coriolis_coefficient_other_than_m12() {
    let test = "mujoco_bridge_refuses_a_coriolis_coefficient_other_than_m12";
    if !mujoco_ready(test) {
        return;
    }
    let id = instance("printed");
    let scratch = Scratch::new(&id);
    let config = scratch.write("printed.toml", "[plant.dynamics]\ncoriolis = 0.476\n");
    let out = Command::new("python3")
        .arg(script())
        .args(["--config", &config, "--print-mjcf"])
        .output()
        .expect("run the bridge");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("plant.dynamics.coriolis"), "{stderr}");
}

/// Lockstep, 12 s of `preset` (NN off with `no_nn`): the real controller
/// against the bridge with its defaults, and `nncomp sim`, each over
/// [6, 12] s.
fn lockstep_tracks_like_sim(preset: &str, no_nn: bool) {
    let label = format!("{preset}{}", if no_nn { "-no-nn" } else { "" });
    let id = instance(&label);
    let scratch = Scratch::new(&id);
    let mut args = vec!["--preset", preset, "--from", "6"];
    if no_nn {
        args.push("--no-nn");
    }
    let reference: Value = serde_json::from_str(&sim(&scratch, "sim", &args)).expect("sim JSON");

    let mut plant = bridge(&scratch, &id, &["--preset", preset]);
    let mut command = Command::new(CONTROLLER);
    command
        .args(["--instance", &id, "--lockstep", "--json"])
        .args(&args)
        .env("RUST_LOG", "warn");
    let mut controller = Proc::start(&scratch, "nncomp-controller", &mut command);
    controller.wait_for_code(0);
    let summary = controller.json();
    assert_eq!(summary["error"], Value::Null, "{}", controller.dump());
    assert_eq!(u64_of(&summary, "cycles"), 12_000, "{summary}");
    assert_eq!(
        u64_of(&summary, "states_rejected_implausible"),
        0,
        "{summary}"
    );
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let counts = plant.json();
    assert_eq!(u64_of(&counts, "commands_applied"), 12_000, "{counts}");
    assert_eq!(u64_of(&counts, "samples_out_of_contact"), 0, "{counts}");
    assert_eq!(u64_of(&counts, "watchdog_trips"), 0, "{counts}");

    let mut report = Vec::new();
    for key in ["position_error_rms_m", "force_error_rms_n"] {
        let (here, there) = (summary[key].as_f64(), reference[key].as_f64());
        let (here, there) = (here.expect("a number"), there.expect("a number"));
        let difference = here / there - 1.0;
        report.push(format!(
            "{key} {here:.6e} against sim's {there:.6e} ({:+.3} %)",
            100.0 * difference
        ));
        assert!(
            difference.abs() <= RMS_TOLERANCE,
            "{label}: {key} is {here:e} on MuJoCo, {there:e} in nncomp sim\n{summary}"
        );
    }
    eprintln!(
        "{label}: {}; deepest penetration {:.3} mm",
        report.join(", "),
        counts["max_penetration_m"].as_f64().unwrap_or(f64::NAN) * 1e3
    );
}

#[test]
fn lockstep_on_mujoco_tracks_like_nncomp_sim_tuned_case1() {
    if mujoco_ready("lockstep_on_mujoco_tracks_like_nncomp_sim_tuned_case1") {
        let _shared = shared();
        lockstep_tracks_like_sim("tuned-case1", false);
    }
}

#[test]
fn lockstep_on_mujoco_tracks_like_nncomp_sim_tuned_case1_without_nn() {
    if mujoco_ready("lockstep_on_mujoco_tracks_like_nncomp_sim_tuned_case1_without_nn") {
        let _shared = shared();
        lockstep_tracks_like_sim("tuned-case1", true);
    }
}

#[test]
fn lockstep_on_mujoco_tracks_like_nncomp_sim_paper_case1() {
    if mujoco_ready("lockstep_on_mujoco_tracks_like_nncomp_sim_paper_case1") {
        let _shared = shared();
        lockstep_tracks_like_sim("paper-case1", false);
    }
}

#[test]
fn lockstep_on_mujoco_tracks_like_nncomp_sim_paper_case1_without_nn() {
    if mujoco_ready("lockstep_on_mujoco_tracks_like_nncomp_sim_paper_case1_without_nn") {
        let _shared = shared();
        lockstep_tracks_like_sim("paper-case1", true);
    }
}

/// Default options, `clock` clocking; the last command the bridge received
/// is the checker's final disabled command.
fn conform_passes(clock: &str) {
    let _one = exclusive();
    let id = instance(&format!("conform-{clock}"));
    let scratch = Scratch::new(&id);
    let mut plant = bridge(&scratch, &id, &["--clock", clock]);
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &plant);
    assert_eq!(report["clocking"], clock, "{report}");
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let counts = plant.json();
    assert_eq!(
        u64_of(&counts, "last_sequence"),
        report["final_command"]["sequence"]
            .as_u64()
            .expect("a sequence"),
        "bridge {counts}, report {report}"
    );
    assert!(u64_of(&counts, "watchdog_trips") >= 3, "{counts}");
}

#[test]
fn conform_passes_against_the_mujoco_bridge_in_follow_clocking() {
    if mujoco_ready("conform_passes_against_the_mujoco_bridge_in_follow_clocking") {
        conform_passes("follow");
    }
}

#[test]
fn conform_passes_against_the_mujoco_bridge_in_free_run() {
    if mujoco_ready("conform_passes_against_the_mujoco_bridge_in_free_run") {
        conform_passes("free-run");
    }
}
