//! `nncomp identify` for URDF arms (issue 22, item 1's last part), against
//! real `nncomp-plant` processes over iceoryx2, each on its own instance.
//! The plant runs a *true* arm the test writes: the shipped URDF with other
//! masses and centres of mass; the controller knows the shipped URDF with
//! the presets' 30 % light model. Identify fits the base parameters from a
//! motion on the surface and writes whole bodies as
//! `[controller.nominal_links]`; the test then runs `nncomp sim` on the true
//! arm with the identified bodies, with the exact ones and with the
//! preset's, NN on and off.
//!
//! The UR5 is identified from MuJoCo too (examples/mujoco_bridge.py on the
//! true URDF). Also: the keys' errors at load, the waypoint columns an arm
//! may take, and the example of docs/ROBOTS.md.

mod support;

use serde_json::Value;
use support::*;

use nncomp::controller::nominal_arm::LinkInertia;
use nncomp::model::urdf::{UrdfModel, UrdfOptions};

/// planar3 with other bodies: link masses 2.6 / 1.2 / 1.1 kg (the shipped
/// 2.0 / 1.5 / 0.8), centres moved along and off each link, two inertias
/// larger.
fn planar3_truth() -> String {
    let mut s = include_str!("../presets/robots/planar3.urdf").to_owned();
    for (from, to) in [
        (
            "<origin xyz=\"0.2 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"2.0\"/>",
            "<origin xyz=\"0.22 0.01 0\" rpy=\"0 0 0\"/>\n      <mass value=\"2.6\"/>",
        ),
        (
            "<origin xyz=\"0.175 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"1.5\"/>",
            "<origin xyz=\"0.16 -0.01 0\" rpy=\"0 0 0\"/>\n      <mass value=\"1.2\"/>",
        ),
        (
            "<origin xyz=\"0.075 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"0.8\"/>",
            "<origin xyz=\"0.09 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"1.1\"/>",
        ),
        (
            "iyy=\"0.0277\" iyz=\"0\" izz=\"0.0277\"",
            "iyy=\"0.035\" iyz=\"0\" izz=\"0.035\"",
        ),
        (
            "iyy=\"0.0015\" iyz=\"0\" izz=\"0.0015\"",
            "iyy=\"0.0025\" iyz=\"0\" izz=\"0.0025\"",
        ),
    ] {
        assert!(s.contains(from), "the shipped planar3 changed: {from}");
        s = s.replace(from, to);
    }
    s
}

/// The UR5 with other bodies: shoulder 4.4 kg (3.7), upper arm 9.6 kg
/// (8.393) with its centre moved, forearm 2.7 kg (2.275) likewise, wrist 1
/// lighter, and a 0.35 kg tool on wrist 3 (0.1879) 2 cm out.
fn ur5_truth() -> String {
    let mut s = include_str!("../presets/robots/ur5.urdf").to_owned();
    for (from, to) in [
        ("<mass value=\"3.7\"/>", "<mass value=\"4.4\"/>"),
        (
            "<mass value=\"8.393\"/>\n      <origin xyz=\"0 0 0.28\" rpy=\"0 0 0\"/>",
            "<mass value=\"9.6\"/>\n      <origin xyz=\"0.01 0 0.26\" rpy=\"0 0 0\"/>",
        ),
        (
            "<mass value=\"2.275\"/>\n      <origin xyz=\"0 0 0.25\" rpy=\"0 0 0\"/>",
            "<mass value=\"2.7\"/>\n      <origin xyz=\"0 0.005 0.23\" rpy=\"0 0 0\"/>",
        ),
        (
            "<mass value=\"0.1879\"/>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>",
            "<mass value=\"0.35\"/>\n      <origin xyz=\"0 0 0.02\" rpy=\"0 0 0\"/>",
        ),
    ] {
        assert!(s.contains(from), "the shipped UR5 changed: {from}");
        s = s.replacen(from, to, 1);
    }
    let wrist1 = "<mass value=\"1.219\"/>";
    assert!(s.contains(wrist1));
    s.replacen(wrist1, "<mass value=\"1.0\"/>", 1)
}

/// One of the two arms: its preset, shipped URDF, tool link, gravity.
struct Arm {
    preset: &'static str,
    shipped: &'static str,
    tool: &'static str,
    gravity: [f64; 3],
    truth: fn() -> String,
}

const PLANAR3: Arm = Arm {
    preset: "planar3-wall",
    shipped: include_str!("../presets/robots/planar3.urdf"),
    tool: "tool",
    gravity: [0.0, -9.81, 0.0],
    truth: planar3_truth,
};

const UR5: Arm = Arm {
    preset: "ur5-table",
    shipped: include_str!("../presets/robots/ur5.urdf"),
    tool: "tool0",
    gravity: [0.0, 0.0, -9.81],
    truth: ur5_truth,
};

/// The preset's nominal model (the shipped URDF's bodies times 0.7)
/// written as `[controller.nominal_links]`, to run it on the true arm.
fn preset_links(arm: &Arm) -> String {
    let mut options = UrdfOptions::new(arm.tool);
    options.gravity_m_s2 = arm.gravity;
    let chain = UrdfModel::parse(arm.shipped, &options)
        .expect("the shipped URDF loads")
        .description
        .with_inertia_scaled(0.7);
    let mut text = String::new();
    for link in &chain.links {
        let b = LinkInertia::of(&link.inertia).expect("every shipped body has mass");
        text.push_str(&format!(
            "[controller.nominal_links.{}]\nmass_kg = {:?}\ncom_m = {:?}\ninertia_kg_m2 = {:?}\n",
            link.name, b.mass_kg, b.com_m, b.inertia_kg_m2
        ));
    }
    text
}

/// Position error RMS over [6, 12] s of `nncomp sim --preset` with
/// `overlay`, NN on or off.
fn position_error(scratch: &Scratch, preset: &str, label: &str, overlay: &str, nn: bool) -> f64 {
    let file = scratch.write(&format!("{label}.toml"), overlay);
    let mut args = vec!["--preset", preset, "--config", &file, "--from", "6"];
    if !nn {
        args.push("--no-nn");
    }
    let summary: Value = serde_json::from_str(&sim(scratch, label, &args)).expect("JSON");
    summary["position_error_rms_m"].as_f64().expect("a number")
}

/// What one identification of an arm measured.
struct Measured {
    found: Value,
    off_identified: f64,
    off_exact: f64,
    off_preset: f64,
    on_identified: f64,
    on_preset: f64,
}

/// What simulates the true arm.
#[derive(Clone, Copy, PartialEq)]
enum Device {
    /// `nncomp-plant`.
    Plant,
    /// examples/mujoco_bridge.py: MuJoCo loads the true URDF.
    MuJoCo,
}

/// Starts `device` on the true arm (with `sensors` layered), identifies
/// it in lockstep, and runs the three nominal models in `nncomp sim` on
/// the true arm.
fn identify_and_run(arm: &Arm, label: &str, sensors: &str, device: Device) -> Measured {
    let _ipc = shared();
    let id = instance(label);
    let scratch = Scratch::new(&id);
    let urdf = scratch.write("truth.urdf", &(arm.truth)());
    let truth = format!("[robot]\nurdf = {urdf:?}\n");
    let plant_config = scratch.write("plant.toml", &format!("{truth}{sensors}"));
    let mut plant = match device {
        Device::Plant => {
            let mut p = Proc::spawn(
                &scratch,
                "plant",
                PLANT,
                &[
                    "--instance",
                    &id,
                    "--preset",
                    arm.preset,
                    "--config",
                    &plant_config,
                    "--no-watchdog",
                    "--json",
                ],
            );
            p.wait_for_log("plant running", |l| l.contains("plant running"));
            p
        }
        Device::MuJoCo => {
            let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/mujoco_bridge.py");
            let mut p = Proc::spawn(
                &scratch,
                "mujoco",
                "python3",
                &[
                    script,
                    "--instance",
                    &id,
                    "--preset",
                    arm.preset,
                    "--config",
                    &plant_config,
                    "--clock",
                    "follow",
                    "--no-watchdog",
                ],
            );
            p.wait_for_log("that it is ready", |l| l.contains("mujoco_bridge: ready"));
            p
        }
    };
    // The controller's side knows the shipped URDF (the preset's) and the
    // sensors' configuration, as a user's would.
    let identify_config = scratch.write("identify.toml", sensors);
    let snippet = scratch.path("nominal_links.toml").display().to_string();
    let mut run = Proc::spawn(
        &scratch,
        "identify",
        NNCOMP,
        &[
            "identify",
            "--instance",
            &id,
            "--preset",
            arm.preset,
            "--config",
            &identify_config,
            "--lockstep",
            "--json",
            "--toml",
            &snippet,
        ],
    );
    assert_eq!(run.wait().code(), Some(0), "{}", run.dump());
    plant.signal(libc::SIGTERM);
    plant.wait();
    let found = run.json();
    let identified = std::fs::read_to_string(&snippet).expect("the snippet was written");

    let with = |nominal: &str| format!("{truth}{sensors}{nominal}");
    // The exact model: the true URDF unscaled (in the overlay's own
    // [controller] table when it has one).
    let scale = "[controller]\nnominal_inertia_scale = 1.0\n";
    let exact = if sensors.contains("[controller]\n") {
        format!("{truth}{}", sensors.replace("[controller]\n", scale))
    } else {
        with(scale)
    };
    let preset = preset_links(arm);
    let p = arm.preset;
    let m = Measured {
        off_identified: position_error(&scratch, p, "off-id", &with(&identified), false),
        off_exact: position_error(&scratch, p, "off-exact", &exact, false),
        off_preset: position_error(&scratch, p, "off-preset", &with(&preset), false),
        on_identified: position_error(&scratch, p, "on-id", &with(&identified), true),
        on_preset: position_error(&scratch, p, "on-preset", &with(&preset), true),
        found,
    };
    eprintln!(
        "{label}: {} of {} base parameters excited, residual {:.2e} (nominal {:.3}), force check \
         {:.4} N; no NN: {:.3} um identified, {:.3} um exact ({:.3}x), {:.1} um preset's; NN: \
         {:.3} um identified, {:.3} um preset's",
        m.found["excited"],
        m.found["base_count"],
        m.found["residual_relative"].as_f64().unwrap_or(f64::NAN),
        m.found["nominal_residual_relative"]
            .as_f64()
            .unwrap_or(f64::NAN),
        m.found["force_residual_rms_n"].as_f64().unwrap_or(f64::NAN),
        1e6 * m.off_identified,
        1e6 * m.off_exact,
        m.off_identified / m.off_exact,
        1e6 * m.off_preset,
        1e6 * m.on_identified,
        1e6 * m.on_preset,
    );
    m
}

/// What every accepted arm fit must show: the keys, physical bodies, a
/// small residual, and the identified model far better than the preset's.
fn check_fit(m: &Measured, joints: &[&str], max_residual: f64, off_ratio: f64) {
    let f = &m.found;
    assert_eq!(f["accepted"], Value::Bool(true), "{f}");
    let links = f["nominal_links"].as_object().expect("a table");
    let mut names: Vec<&str> = links.keys().map(String::as_str).collect();
    names.sort_unstable();
    let mut expected = joints.to_vec();
    expected.sort_unstable();
    assert_eq!(names, expected, "{f}");
    for (name, body) in links {
        let mut keys: Vec<&str> = body
            .as_object()
            .expect("a body")
            .keys()
            .map(String::as_str)
            .collect();
        keys.sort_unstable();
        assert_eq!(keys, ["com_m", "inertia_kg_m2", "mass_kg"], "{name}");
        assert!(body["mass_kg"].as_f64().expect("a mass") > 0.0, "{name}");
    }
    assert_eq!(f["unphysical_bodies"], Value::Array(vec![]), "{f}");
    let residual = f["residual_relative"].as_f64().expect("a number");
    assert!(residual <= max_residual, "residual {residual}");
    // The nominal model the controller started from leaves far more.
    assert!(f["nominal_residual_relative"].as_f64().expect("a number") > 0.2);
    assert!(
        m.off_identified <= off_ratio * m.off_exact,
        "no NN: {} m identified against {} m exact",
        m.off_identified,
        m.off_exact
    );
    assert!(
        m.off_identified < 0.01 * m.off_preset,
        "no NN: {} m identified against {} m with the preset's model",
        m.off_identified,
        m.off_preset
    );
    assert!(
        m.on_identified <= m.on_preset,
        "NN: {} m identified against {} m with the preset's model",
        m.on_identified,
        m.on_preset
    );
}

#[test]
fn planar3_s_bodies_come_back_from_a_plant_with_other_ones() {
    let m = identify_and_run(&PLANAR3, "identify-planar3", "", Device::Plant);
    check_fit(&m, &["joint1", "joint2", "joint3"], 1e-3, 1.2);
    // A planar 3R arm has 9 base parameters, and the motion (along the
    // wall and the tool's angle) excites them all.
    assert_eq!(m.found["base_count"], 9);
    assert_eq!(m.found["excited"], 9);
}

/// robust-case1's plant and law settings over planar3-wall (as
/// tests/arm_two_process.rs runs it): the compliant plane from 5 mm off
/// it, the contact phases, encoders, differenced velocity, force noise.
const ROBUST: &str = "[plant]\ninitial_gap_m = 0.005\n\
[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = 1e5\nsubsteps = 10\n\
[plant.sensors]\nforce_noise_sigma_n = 0.05\nforce_resolution_n = 0.003125\n\
encoder_counts_per_rev = 131072\nvelocity = \"differenced\"\n\
[controller]\nlambda2 = 0.3\nk_f = 20.0\nk_n = 300.0\nmax_constraint_error_m = 0.01\n\
[controller.filters]\nforce_cutoff_hz = 30.0\nvelocity_cutoff_hz = 30.0\n\
[controller.contact]\nphases = true\napproach_speed_m_s = 0.005\nloss_time_s = 0.1\n\
[controller.nn]\nsigma_mod = 0.01\n";

#[test]
fn planar3_s_bodies_come_back_on_a_compliant_wall_through_noisy_sensors() {
    let m = identify_and_run(&PLANAR3, "identify-planar3-robust", ROBUST, Device::Plant);
    check_fit(&m, &["joint1", "joint2", "joint3"], 1e-2, 1.2);
}

const UR5_JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

#[test]
fn the_ur5_s_bodies_come_back_from_a_plant_with_other_ones() {
    let m = identify_and_run(&UR5, "identify-ur5", "", Device::Plant);
    check_fit(&m, &UR5_JOINTS, 1e-3, 1.2);
    assert_eq!(m.found["base_count"], 36);
}

#[test]
fn the_ur5_s_bodies_come_back_through_encoders_and_force_noise() {
    // The robust presets' sensors: 2^17-count encoders, differenced
    // velocity, 0.05 N force noise with the Nano17's resolution.
    let sensors = "[plant.sensors]\nseed = 1\nforce_noise_sigma_n = 0.05\n\
                   force_resolution_n = 0.003125\nencoder_counts_per_rev = 131072\n\
                   velocity = \"differenced\"\n";
    let m = identify_and_run(&UR5, "identify-ur5-sensors", sensors, Device::Plant);
    check_fit(&m, &UR5_JOINTS, 1e-2, 2.0);
}

#[test]
fn the_ur5_s_bodies_come_back_from_mujoco() {
    // A plant nobody here wrote: MuJoCo loads the true URDF
    // (examples/mujoco_arm.py) and integrates it with its own soft contact.
    if !mujoco_ready("the_ur5_s_bodies_come_back_from_mujoco") {
        return;
    }
    let m = identify_and_run(&UR5, "identify-ur5-mujoco", "", Device::MuJoCo);
    check_fit(&m, &UR5_JOINTS, 1e-3, 1.2);
}

#[test]
fn a_nominal_link_that_is_no_joint_of_the_arm_is_refused_at_load() {
    let _ipc = shared();
    let id = instance("identify-badlink");
    let scratch = Scratch::new(&id);
    let file = scratch.write(
        "bad.toml",
        "[controller.nominal_links.elbow]\nmass_kg = 1.0\ncom_m = [0.0, 0.0, 0.0]\n\
         inertia_kg_m2 = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]\n",
    );
    for program in [NNCOMP, CONTROLLER] {
        let args: Vec<&str> = if program == NNCOMP {
            vec!["sim", "--preset", "planar3-wall", "--config", &file]
        } else {
            vec![
                "--instance",
                &id,
                "--preset",
                "planar3-wall",
                "--config",
                &file,
            ]
        };
        let mut p = Proc::spawn(&scratch, "bad", program, &args);
        assert_eq!(p.wait().code(), Some(2), "{}", p.dump());
        let err = p.stderr();
        assert!(err.contains("controller.nominal_links"), "{err}");
        assert!(err.contains("`elbow`"), "{err}");
        assert!(err.contains("joint1, joint2, joint3"), "{err}");
    }
    let massless = scratch.write(
        "massless.toml",
        "[controller.nominal_links.joint2]\nmass_kg = 0.0\ncom_m = [0.0, 0.0, 0.0]\n\
         inertia_kg_m2 = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]\n",
    );
    let mut p = Proc::spawn(
        &scratch,
        "massless",
        NNCOMP,
        &["sim", "--preset", "planar3-wall", "--config", &massless],
    );
    assert_eq!(p.wait().code(), Some(2), "{}", p.dump());
    assert!(p.stderr().contains("needs a mass > 0"), "{}", p.stderr());
}

#[test]
fn waypoints_move_as_many_coordinates_as_the_robot_has() {
    let _ipc = shared();
    let id = instance("identify-columns");
    let scratch = Scratch::new(&id);
    let csv = |name: &str, header: &str, row: &str| {
        let mut text = format!("{header}\n");
        for k in 0..=20 {
            text.push_str(&format!("{:.1},{row}\n", 0.1 * k as f64));
        }
        scratch.write(name, &text)
    };
    let run = |label: &str, preset: &str, path: &str| {
        let file = scratch.write(
            &format!("{label}.toml"),
            &format!("[run]\nduration_s = 1.0\n[trajectory]\npath = \"sine\"\nwaypoints_csv = {path:?}\n"),
        );
        let mut p = Proc::spawn(
            &scratch,
            label,
            NNCOMP,
            &["sim", "--preset", preset, "--config", &file, "--json"],
        );
        let code = p.wait().code();
        (code, p.stderr())
    };
    // planar3 has two free coordinates (along the wall, the tool's angle).
    let two = csv("two.csv", "t_s,r_pd_m,r_pd_2", "0.0,0.0");
    assert_eq!(run("two", "planar3-wall", &two).0, Some(0));
    let three = csv("three.csv", "t_s,r_pd_m,r_pd_2,r_pd_3", "0.0,0.0,0.0");
    let (code, err) = run("three", "planar3-wall", &three);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("has 3 position columns"), "{err}");
    assert!(err.contains("2 free coordinates"), "{err}");
    // The five-bar moves along a line: one column.
    let (code, err) = run("five-bar", "tuned-case1", &two);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("has 2 position columns"), "{err}");
    // A header out of order names what it should be.
    let wrong = csv("wrong.csv", "t_s,r_pd_2,r_pd_m", "0.0,0.0");
    let (code, err) = run("wrong", "planar3-wall", &wrong);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("t_s,r_pd_2,r_pd_m"), "{err}");
}

/// The first ```toml block after `marker` in docs/ROBOTS.md.
fn docs_block(marker: &str) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/ROBOTS.md"))
        .expect("docs/ROBOTS.md");
    let from = text.find(marker).expect("the section is there");
    let rest = &text[from..];
    let start = rest.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let end = rest[start..].find("```").expect("the block ends");
    rest[start..start + end].to_owned()
}

#[test]
fn the_docs_example_of_nominal_links_is_the_preset_s_model_spelled_out() {
    // docs/ROBOTS.md writes planar3-wall's nominal model (every link 30 %
    // light) as [controller.nominal_links]: the run is the preset's.
    let _ipc = shared();
    let id = instance("identify-docs");
    let scratch = Scratch::new(&id);
    let block = docs_block("The nominal bodies, one by one");
    assert!(
        block.contains("[controller.nominal_links.joint1]"),
        "{block}"
    );
    let file = scratch.write("docs.toml", &block);
    let spelled: Value = serde_json::from_str(&sim(
        &scratch,
        "docs",
        &["--preset", "planar3-wall", "--config", &file, "--from", "6"],
    ))
    .expect("JSON");
    let preset: Value = serde_json::from_str(&sim(
        &scratch,
        "preset",
        &["--preset", "planar3-wall", "--from", "6"],
    ))
    .expect("JSON");
    for key in ["position_error_rms_m", "force_error_rms_n"] {
        let (a, b) = (
            spelled[key].as_f64().expect("a number"),
            preset[key].as_f64().expect("a number"),
        );
        assert!((a - b).abs() <= 1e-6 * b, "{key}: {a} vs {b}");
    }
}
