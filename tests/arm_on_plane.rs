//! The paper's law for robots that are not the five-bar (issue 20, items
//! 5 and 7, in one process): the 3-joint planar arm of
//! `presets/robots/planar3.urdf` in a vertical plane (gravity along -y),
//! pressing 10 N on a wall inclined 15 degrees from the vertical, while its
//! tool slides 0.1 m up and down the wall at 0.25 Hz with its angle held;
//! and the presets `planar3-wall` and `ur5-table` (a UR5 pressing 10 N on
//! a table while its tool traces a circle of 0.1 m diameter at 0.25 Hz,
//! the tool vertical) through `nncomp sim`. The true robot is the URDF's
//! chain; the law's nominal model is the same chain 30% light in every
//! link (the way the paper's Case 1 errs). Measured over [6, 12] s, NN on
//! and off.

use std::path::PathBuf;

use nalgebra::{Vector2, Vector3};

use nncomp::arm_loop::{ArmLoop, ArmSummary};
use nncomp::experiment::Config;
use nncomp::model::constrained_arm::ConstrainedArm;
use nncomp::model::surface::Line;
use nncomp::model::urdf::{UrdfModel, UrdfOptions};
use nncomp::model::ConstraintKinematics;

fn planar3() -> nncomp::model::chain::ChainDescription {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("presets/robots/planar3.urdf");
    let mut d = UrdfModel::from_file(&path, &UrdfOptions::new("tool"))
        .expect("the planar arm loads")
        .description;
    d.gravity_m_s2 = Vector3::new(0.0, -9.81, 0.0);
    d
}

/// The wall: through (0.6, 0.2), its normal towards the base, turned 15
/// degrees from -x. The home pose puts the tool there, pointing into the
/// wall (tool angle 15 degrees), elbow up.
fn wall() -> Line {
    let a = 15f64.to_radians();
    Line {
        point: Vector2::new(0.6, 0.2),
        normal: Vector2::new(-a.cos(), -a.sin()),
    }
}

fn run(nn: bool) -> ArmSummary {
    let description = planar3();
    let arm =
        ConstrainedArm::<3, 2>::planar(&description, wall(), Vector3::new(-0.454, 1.749, -1.033))
            .expect("a 3-joint planar arm on a line");
    let mut config = Config::preset("tuned-case1").expect("preset");
    config.controller.nn.enabled = nn;
    let mut lp = ArmLoop::new(
        arm,
        &description.with_inertia_scaled(0.7),
        &config.controller,
        &config.run,
        &nncomp::arm_loop::ArmPlantConfig::rigid(2),
        &nncomp::trajectory::SineTrajectory {
            amplitude_m: 0.1,
            frequency_hz: 0.25,
            force_n: 10.0,
            ..Default::default()
        },
    )
    .expect("set up");
    let q0 = lp.plant.state().q;
    assert!(
        arm.constraint(&q0)[0].abs() < 1e-12,
        "starts on the wall: {q0}"
    );
    lp.run(12.0, 6.0).expect("the run completes")
}

#[test]
fn a_urdf_arm_presses_and_slides_on_an_inclined_wall_and_the_nn_learns_its_model_error() {
    let on = run(true);
    let off = run(false);
    eprintln!("planar3 on an inclined wall, [6, 12] s, NN on:  {on:?}");
    eprintln!("planar3 on an inclined wall, [6, 12] s, NN off: {off:?}");
    for (what, s) in [("on", &on), ("off", &off)] {
        assert_eq!(s.cycles, 12_000, "NN {what}");
        assert!(s.force_min_n > 0.0, "NN {what}: the contact let go ({s:?})");
        assert!(s.force_error_rms_n < 1.0, "NN {what}: {s:?}");
    }
    // Measured: 2.51 mm and 0.0066 N with the NN, 93.7 mm and 0.074 N
    // without (4 RK4 steps per sample; docs/ROBOTS.md has the table).
    assert!(on.position_error_rms_m < 5e-3, "{on:?}");
    assert!(
        off.position_error_rms_m > 2.0 * on.position_error_rms_m,
        "the NN gains less than 2x: on {on:?}, off {off:?}"
    );
}

fn nncomp(args: &[&str]) -> std::process::Output {
    nncomp_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

fn nncomp_in(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_nncomp"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("nncomp runs")
}

/// `nncomp sim --preset <preset> --from 6 --json [extra]`, parsed.
fn sim_json(preset: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["sim", "--preset", preset, "--from", "6", "--json"];
    args.extend_from_slice(extra);
    let out = nncomp(&args);
    assert!(
        out.status.success(),
        "{preset} {extra:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

#[test]
fn the_ur5_table_preset_presses_traces_its_circle_within_2_mm_and_the_nn_gains_2x() {
    let on = sim_json("ur5-table", &[]);
    let off = sim_json("ur5-table", &["--no-nn"]);
    eprintln!("nncomp sim --preset ur5-table: NN on {on}\nNN off {off}");
    assert_eq!(
        on["joints"],
        serde_json::json!([
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ])
    );
    for (what, s) in [("on", &on), ("off", &off)] {
        assert_eq!(s["cycles"], 12_000, "NN {what}");
        assert!(number(s, "force_min_n") > 0.0, "NN {what}: let go: {s}");
        assert!(number(s, "force_error_rms_n") <= 0.1, "NN {what}: {s}");
    }
    // Measured: 1.14 mm with the NN, 3.40 mm without (docs/ROBOTS.md).
    let (p_on, p_off) = (
        number(&on, "position_error_rms_m"),
        number(&off, "position_error_rms_m"),
    );
    assert!(p_on <= 2e-3, "NN on: {p_on} m");
    assert!(
        p_off >= 2.0 * p_on,
        "the NN gains less than 2x: {p_on} m, {p_off} m"
    );

    // The same numbers as the library's loop built from the preset.
    let config = Config::preset("ur5-table").expect("loads");
    let run = nncomp::arm_loop::simulate_urdf(&config, "ur5-table", 6.0).expect("runs");
    assert_eq!(serde_json::to_value(&run).unwrap(), on);
}

/// Every number of a JSON value, depth first.
fn numbers(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(items) => items.iter().flat_map(numbers).collect(),
        other => vec![other.as_f64().expect("numbers")],
    }
}

#[test]
fn the_built_in_ur5_is_example_robot_datas_ur5() {
    // The shipped presets/robots/ur5.urdf against the UR5 of PyPI's
    // example-robot-data, through `nncomp model`, at random states.
    let reference = nncomp::arm_loop::ur5_urdf()
        .expect("the UR5 URDF of example-robot-data (pip install as README.md says)")
        .display()
        .to_string();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("presets/robots/ur5.urdf")
        .display()
        .to_string();
    let mut rng = nncomp_core::random::SplitMix64(20);
    let mut worst = 0.0f64;
    for _ in 0..25 {
        let mut draw = |scale: f64| {
            (0..6)
                .map(|_| format!("{}", (rng.next_unit() - 0.5) * 2.0 * scale))
                .collect::<Vec<_>>()
                .join(",")
        };
        let (q, dq) = (draw(3.0), draw(2.0));
        let model = |urdf: &str, base: &[&str]| {
            let mut args = vec![
                "model",
                "--urdf",
                urdf,
                "--tool-link",
                "tool0",
                "--q",
                &q,
                "--dq",
                &dq,
                "--json",
            ];
            args.extend_from_slice(base);
            let out = nncomp(&args);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("JSON")
        };
        let ours = model(&shipped, &[]);
        let theirs = model(&reference, &["--base-link", "base_link"]);
        assert_eq!(ours["joints"], theirs["joints"]);
        for key in [
            "mass_matrix",
            "bias",
            "gravity",
            "tool_position_m",
            "tool_rotation",
            "jacobian",
            "jacobian_dot_qdot",
        ] {
            let (a, b) = (numbers(&ours[key]), numbers(&theirs[key]));
            assert_eq!(a.len(), b.len(), "{key}");
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max((x - y).abs() / y.abs().max(1.0));
            }
        }
    }
    eprintln!("built-in UR5 against example-robot-data's: worst relative difference {worst:e}");
    assert!(worst <= 1e-12, "{worst:e}");
}

#[test]
fn a_configuration_reads_its_urdf_from_its_own_directory_and_names_unknown_built_ins() {
    let dir = std::env::temp_dir().join(format!("nncomp-urdf-path-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    std::fs::copy(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/robots/planar3.urdf"),
        dir.join("robots/mine.urdf"),
    )
    .unwrap();
    std::fs::write(
        dir.join("mine.toml"),
        "[robot]\nurdf = \"robots/mine.urdf\"\n[run]\nduration_s = 1.0\n",
    )
    .unwrap();
    // Run from elsewhere: the path is read from the file's directory, not
    // the working directory.
    let config = dir.join("mine.toml").display().to_string();
    let out = nncomp_in(
        &std::env::temp_dir(),
        &[
            "sim",
            "--preset",
            "planar3-wall",
            "--config",
            &config,
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mine: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let builtin = nncomp(&[
        "sim",
        "--preset",
        "planar3-wall",
        "--duration",
        "1",
        "--json",
    ]);
    assert!(
        builtin.status.success(),
        "{}",
        String::from_utf8_lossy(&builtin.stderr)
    );
    let builtin: serde_json::Value = serde_json::from_slice(&builtin.stdout).unwrap();
    assert_eq!(mine["cycles"], 1000);
    assert_eq!(
        mine["position_error_rms_m"],
        builtin["position_error_rms_m"]
    );

    std::fs::write(
        dir.join("nosuch.toml"),
        "[robot]\nurdf = \"builtin:nosuch\"\n",
    )
    .unwrap();
    let config = dir.join("nosuch.toml").display().to_string();
    let out = nncomp(&["sim", "--preset", "planar3-wall", "--config", &config]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("robot.urdf") && err.contains("nosuch") && err.contains("planar3, ur5"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn nncomp_sim_runs_the_planar3_wall_preset() {
    let on = sim_json("planar3-wall", &[]);
    let off = sim_json("planar3-wall", &["--no-nn"]);
    eprintln!("nncomp sim --preset planar3-wall: NN on {on}\nNN off {off}");
    assert_eq!(on["robot"], "urdf");
    assert_eq!(
        on["joints"],
        serde_json::json!(["joint1", "joint2", "joint3"])
    );
    assert_eq!(on["cycles"], 12_000);
    let (p_on, p_off) = (
        number(&on, "position_error_rms_m"),
        number(&off, "position_error_rms_m"),
    );
    assert!(
        p_on < 5e-3 && p_off > 2.0 * p_on,
        "on {p_on} m, off {p_off} m"
    );
    assert!(number(&on, "force_min_n") > 0.0, "{on}");

    // The same numbers as the library's loop built from the preset.
    let config = Config::preset("planar3-wall").expect("loads");
    let run = nncomp::arm_loop::simulate_urdf(&config, "planar3-wall", 6.0).expect("runs");
    assert_eq!(serde_json::to_value(&run).unwrap(), on);
    // The two processes run it too: tests/arm_two_process.rs.
}

#[test]
fn a_urdf_configuration_with_a_bad_key_is_refused_naming_it() {
    let text = nncomp::experiment::PRESETS
        .iter()
        .find(|(name, _)| *name == "planar3-wall")
        .expect("the preset")
        .1;
    let refused = |from: &str, to: &str, key: &str| {
        let changed = text.replacen(from, to, 1);
        assert_ne!(changed, text, "{from}");
        let err = Config::from_toml(&changed).expect_err(to).to_string();
        assert!(err.contains(key), "{to}: {err}");
    };
    refused(
        "home_q_rad = [-0.454, 1.749, -1.033]",
        "home_q_rad = [0.1, 0.2]",
        "robot.home_q_rad",
    );
    refused("tool_link = \"tool\"", "tool_link = \"hand\"", "robot.urdf");
    refused(
        "urdf = \"builtin:planar3\"",
        "urdf = \"no/such/file.urdf\"",
        "robot.urdf",
    );
    refused(
        "normal = [-0.96592583, -0.25881905, 0.0]",
        "normal = [0.0, 0.0, 1.0]",
        "surface.normal",
    );
    refused("path = \"sine\"", "path = \"circle\"", "trajectory.path");
    refused(
        "substeps = 2",
        "substeps = 2\ninitial_gap_m = 0.005",
        "plant.initial_gap_m",
    );
    refused(
        "[controller]",
        "[plant.sensors]\nforce_noise_sigma_n = -1.0\n[controller]",
        "plant.sensors.force_noise_sigma_n",
    );
    refused(
        "outputs = 3",
        "outputs = 2",
        "`controller.nn.outputs` = 2 must be 3 (one per joint)",
    );
    refused(
        "tool_orientation = \"normal\"",
        "tool_orientation = \"sideways\"",
        "tool_orientation",
    );
}

#[test]
fn a_urdf_arm_follows_waypoints_from_its_start_and_a_force_profile() {
    // planar3-wall with waypoints (a displacement from the start along the
    // wall, read from the configuration file's directory) and a force step
    // from 10 N to 15 N at 3 s.
    let dir = std::env::temp_dir().join(format!("nncomp-urdf-waypoints-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("path.csv"),
        "t_s,r_pd_m\n0.0,0.0\n1.5,0.04\n3.0,-0.03\n4.5,0.02\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("steps.toml"),
        "[run]\nduration_s = 6.0\n[trajectory]\nwaypoints_csv = \"path.csv\"\n\
         force_profile = \"steps\"\nforce_steps = [[3.0, 15.0]]\n",
    )
    .unwrap();
    let file = dir.join("steps.toml");
    let config = Config::experiment("planar3-wall", Some(&file), None, false, 4.0).expect("loads");
    let spline = config.trajectory.waypoints.clone().expect("the waypoints");
    let run = nncomp::arm_loop::simulate_urdf(&config, "planar3-wall", 4.0).expect("runs");
    eprintln!("planar3-wall, waypoints and a force step, [4, 6] s: {run:?}");
    let s = run.summary;
    // Pressing 15 N after the step (10 N if the profile were ignored);
    // measured: at least 14.2 N over [4, 6] s, 0.026 N RMS error.
    assert!(s.force_min_n > 13.0, "{s:?}");
    assert!(s.force_error_rms_n < 0.1, "{s:?}");
    assert!(s.position_error_rms_m < 5e-3, "{s:?}");
    // The desired path is the start plus the spline.
    let cli = nncomp(&[
        "sim",
        "--preset",
        "planar3-wall",
        "--config",
        &file.display().to_string(),
        "--from",
        "4",
        "--json",
    ]);
    assert!(
        cli.status.success(),
        "{}",
        String::from_utf8_lossy(&cli.stderr)
    );
    let cli: serde_json::Value = serde_json::from_slice(&cli.stdout).unwrap();
    assert_eq!(cli, serde_json::to_value(&run).unwrap());
    let sine = nncomp::plane_motion::PlaneMotion::<2> {
        start: nalgebra::Vector2::new(0.1, 0.2),
        trajectory: config.trajectory.clone(),
    };
    for t in [0.0, 0.7, 1.5, 2.2, 4.5, 5.0] {
        let d = nncomp::plane_motion::DesiredMotion::at(&sine, t);
        let (r, dr, ddr) = spline.eval(t);
        assert_eq!(d.r_pd[0], 0.1 + r, "at {t}");
        assert_eq!((d.dr_pd[0], d.ddr_pd[0]), (dr, ddr), "at {t}");
        assert_eq!(d.r_pd[1], 0.2, "the angle is held");
        assert_eq!(d.lambda_d[0], if t < 3.0 { 10.0 } else { 15.0 });
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// robust-case1's plant and law settings (docs/REALISM.md) over a URDF
/// preset: a compliant plane (1e5 N/m, Hunt-Crossley) approached from
/// 5 mm under the contact phases, noisy force sensor, encoders, the
/// velocity differenced, 30 Hz filters, k_n = 300 N s/m, sigma-mod.
const ROBUST: &str = "[plant]\ninitial_gap_m = 0.005\n\
[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = 1e5\nsubsteps = 10\n\
[plant.sensors]\nforce_noise_sigma_n = 0.05\nforce_resolution_n = 0.003125\n\
encoder_counts_per_rev = 131072\nvelocity = \"differenced\"\n\
[controller]\nlambda2 = 0.3\nk_f = 20.0\nk_n = 300.0\n\
[controller.filters]\nforce_cutoff_hz = 30.0\nvelocity_cutoff_hz = 30.0\n\
[controller.contact]\nphases = true\napproach_speed_m_s = 0.005\nloss_time_s = 0.1\n\
[controller.nn]\nsigma_mod = 0.01\n";

#[test]
fn urdf_arms_make_and_hold_contact_with_a_compliant_plane_through_noisy_sensors() {
    let dir = std::env::temp_dir().join(format!("nncomp-urdf-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("robust.toml");
    std::fs::write(&file, ROBUST).unwrap();
    let file = file.display().to_string();
    let run = |preset: &str, nn: bool| {
        let mut args = vec![
            "sim", "--preset", preset, "--config", &file, "--from", "6", "--json",
        ];
        if !nn {
            args.push("--no-nn");
        }
        let out = nncomp(&args);
        assert!(
            out.status.success(),
            "{preset}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    for (preset, gain, force) in [("planar3-wall", 2.0, 0.15), ("ur5-table", 1.5, 0.3)] {
        let (on, off) = (run(preset, true), run(preset, false));
        eprintln!("{preset}, robust plant: NN on {on}\nNN off {off}");
        for s in [&on, &off] {
            assert_eq!(s["cycles"], 12_000, "{preset}");
            assert_eq!(
                (&s["contacts_made"], &s["contacts_lost"]),
                (&serde_json::json!(1), &serde_json::json!(0)),
                "{preset}: contact made once from 5 mm and held: {s}"
            );
            assert!(number(s, "force_min_n") > 5.0, "{preset}: {s}");
        }
        assert!(number(&on, "force_error_rms_n") < force, "{preset}: {on}");
        let (p_on, p_off) = (
            number(&on, "position_error_rms_m"),
            number(&off, "position_error_rms_m"),
        );
        assert!(p_off > gain * p_on, "{preset}: {p_on} m against {p_off} m");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_six_axis_sensor_at_the_tool_projected_on_the_normal_reads_what_the_normal_sensor_does() {
    let dir = std::env::temp_dir().join(format!("nncomp-urdf-ft-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |preset: &str, sensors: &str| {
        let file = dir.join("sensors.toml");
        std::fs::write(&file, format!("[plant.sensors]\n{sensors}\n")).unwrap();
        let file = file.display().to_string();
        let out = nncomp(&[
            "sim", "--preset", preset, "--config", &file, "--from", "6", "--json",
        ]);
        (
            out.status.code(),
            serde_json::from_slice::<serde_json::Value>(&out.stdout).ok(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    for preset in ["ur5-table", "planar3-wall"] {
        // Exact: the wrench R^T lambda n projected back, n . R f, is lambda
        // to rounding.
        let (_, normal, e) = run(preset, "force_sensor = \"normal\"");
        let (_, six, e6) = run(preset, "force_sensor = \"six-axis\"");
        let (normal, six) = (normal.expect(&e), six.expect(&e6));
        for key in ["position_error_rms_m", "force_error_rms_n"] {
            let (a, b) = (number(&normal, key), number(&six, key));
            assert!((a - b).abs() <= 1e-9 * a.abs(), "{preset} {key}: {a} {b}");
        }
        // Noisy: 0.05 N on each of the six axes projects to 0.05 N along
        // the normal, as the normal sensor's own 0.05 N.
        let (_, normal, e) = run(
            preset,
            "force_noise_sigma_n = 0.05\nforce_sensor = \"normal\"",
        );
        let (_, six, e6) = run(
            preset,
            "force_noise_sigma_n = 0.05\nforce_sensor = \"six-axis\"",
        );
        let (normal, six) = (normal.expect(&e), six.expect(&e6));
        eprintln!("{preset}, 0.05 N noise: normal sensor {normal}\nsix-axis {six}");
        let (a, b) = (
            number(&normal, "force_error_rms_n"),
            number(&six, "force_error_rms_n"),
        );
        assert!((b / a - 1.0).abs() < 0.2, "{preset}: {a} N against {b} N");
        assert!(number(&six, "force_min_n") > 9.0, "{six}");
    }
    // The five-bar's sensor reads along the normal: refused, naming the key,
    // with the status of a bad configuration (README, "exit status").
    let (code, _, err) = run("tuned-case1", "force_sensor = \"six-axis\"");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("plant.sensors.force_sensor"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_controller_reads_a_wrench_by_projecting_it_on_the_normal_itself() {
    use nncomp::wire::{padded, state_flags, Checked, JointState, LAYOUT_VERSION};
    let config = Config::preset("tuned-case1").expect("preset");
    let ur5 = nncomp::arm_loop::ur5_on_a_table(
        &config.controller,
        &config.run,
        nncomp::trajectory::PathShape::Circle,
        0.05,
        10.0,
    )
    .expect("the UR5 on a table");
    let q = ur5.plant.state().q;
    let arm = ur5.plant.arm();
    // The table pushes 7 N on the tool, in the tool frame (tool z points
    // into the table here, so the force is mostly along -z of the tool).
    let wrench = arm.tool_wrench(&q, 7.0);
    let state = |flags: u16| JointState {
        magic: JointState::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags,
        sequence: 1,
        last_command_sequence: 0,
        stamp_ns: 0,
        time_s: 0.0,
        joint_count: 6,
        reserved: 0,
        q_rad: padded::<6>(q.into()),
        dq_rad_s: padded([0.0; 6]),
        // Not the wrench's projection: which one the controller took shows.
        contact_force_n: 3.0,
        wrench,
    };
    let with_wrench = ur5
        .controller
        .measurement(&state(state_flags::WRENCH_VALID));
    assert!(
        (with_wrench.lambda[0] - 7.0).abs() < 1e-12,
        "n . R(q) f: {}",
        with_wrench.lambda[0]
    );
    let without = ur5.controller.measurement(&state(0));
    assert_eq!(without.lambda[0], 3.0, "no WRENCH_VALID: contact_force_n");
}
