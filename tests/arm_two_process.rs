//! A URDF arm through the two processes (issue 20): `nncomp-plant` runs
//! the arm's simulator ([`nncomp::plant::sim::arm::ArmSim`], a bridge of
//! `N` joints) and `nncomp-controller` its law, both built from the same
//! `[robot]` and `[surface]`, over iceoryx2 with wire layout 3. A lockstep
//! run equals `nncomp sim` to the last bit for the URDF presets, NN on and
//! off, and with robust-case1's compliant plane, noisy sensors, the contact
//! phases and a 6-axis force/torque sensor (the controller projects the
//! wrench itself). A controller for 3 joints against a plant of 6 refuses
//! every state and stops with the reason.
//!
//! Every test uses its own instance name; no timing assertions.

mod support;

use serde_json::Value;
use support::*;

/// `nncomp sim` of a URDF arm prints who the robot is beside the numbers;
/// the daemons' summaries carry the numbers. The sim's JSON without
/// `robot` and `joints`, as text, for [`assert_same_tracking`].
fn tracking_of_sim(sim_line: &str) -> String {
    let mut v: Value = serde_json::from_str(sim_line).expect("sim JSON");
    let map = v.as_object_mut().expect("an object");
    assert_eq!(map.remove("robot"), Some(Value::from("urdf")));
    assert!(map.remove("joints").is_some_and(|j| j.is_array()));
    serde_json::to_string(&v).expect("JSON")
}

fn lockstep_equals_sim(scratch: &Scratch, label: &str, args: &[&str]) -> Value {
    let expected = tracking_of_sim(&sim(scratch, &format!("sim-{label}"), args));
    let mut run_args = vec!["run", "--lockstep", "--json"];
    run_args.extend_from_slice(args);
    let run = run_ok(scratch, &format!("run-{label}"), NNCOMP, &run_args);
    assert_same_tracking(
        &expected,
        &run.json_line(),
        &format!("nncomp run --lockstep {label}"),
    );
    let summary = run.json();
    let plant = &summary["plant"];
    assert_eq!(plant["error"], Value::Null, "{summary}");
    assert_eq!(
        u64_of(plant, "commands_applied"),
        u64_of(&summary, "cycles"),
        "{summary}"
    );
    for refused in [
        "commands_rejected_joint_count",
        "commands_rejected_limit",
        "commands_rejected_nonfinite",
    ] {
        assert_eq!(u64_of(plant, refused), 0, "plant.{refused}: {summary}");
    }
    assert_eq!(u64_of(&summary, "states_rejected_joint_count"), 0);
    summary
}

#[test]
fn a_urdf_preset_through_both_processes_equals_sim_to_the_last_bit() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("arm-equal"));
    for (preset, no_nn) in [
        ("ur5-table", false),
        ("ur5-table", true),
        ("planar3-wall", false),
    ] {
        let mut args = vec!["--preset", preset, "--duration", "2", "--from", "1"];
        if no_nn {
            args.push("--no-nn");
        }
        let label = format!("{preset}{}", if no_nn { "-no-nn" } else { "" });
        let summary = lockstep_equals_sim(&scratch, &label, &args);
        assert_eq!(u64_of(&summary, "cycles"), 2000, "{summary}");
        assert_eq!(summary["nn"], !no_nn);
        // The arm's own numbers are in the daemons' summary too.
        for key in ["task_error_rms", "force_min_n", "torque_max_nm"] {
            assert!(summary[key].is_number(), "`{key}` in {summary}");
        }
        assert!(number(&summary, "force_min_n") > 9.0, "pressing: {summary}");
    }
}

/// robust-case1's plant and law settings (docs/REALISM.md) over
/// planar3-wall, read by a 6-axis force/torque sensor at the tool.
const ROBUST_SIX_AXIS: &str = "[plant]\ninitial_gap_m = 0.005\n\
[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = 1e5\nsubsteps = 10\n\
[plant.sensors]\nforce_sensor = \"six-axis\"\nforce_noise_sigma_n = 0.05\n\
force_resolution_n = 0.003125\nencoder_counts_per_rev = 131072\nvelocity = \"differenced\"\n\
[controller]\nlambda2 = 0.3\nk_f = 20.0\nk_n = 300.0\nmax_constraint_error_m = 0.01\n\
[controller.filters]\nforce_cutoff_hz = 30.0\nvelocity_cutoff_hz = 30.0\n\
[controller.contact]\nphases = true\napproach_speed_m_s = 0.005\nloss_time_s = 0.1\n\
[controller.nn]\nsigma_mod = 0.01\n";

#[test]
fn a_compliant_plane_a_six_axis_sensor_and_the_contact_phases_equal_sim_too() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("arm-robust"));
    let overlay = scratch.write("robust-six-axis.toml", ROBUST_SIX_AXIS);
    let args = [
        "--preset",
        "planar3-wall",
        "--config",
        &overlay,
        "--duration",
        "3",
        "--from",
        "2",
    ];
    let summary = lockstep_equals_sim(&scratch, "planar3-robust-six-axis", &args);
    assert_eq!(u64_of(&summary, "contacts_made"), 1, "{summary}");
    assert!(number(&summary, "force_min_n") > 5.0, "{summary}");
}

#[test]
fn a_controller_for_three_joints_refuses_a_plant_of_six_and_says_why() {
    let _ipc = shared();
    let name = instance("arm-mismatch");
    let scratch = Scratch::new(&name);
    let overlay = scratch.write(
        "short-timeout.toml",
        "[controller]\nlockstep_timeout_s = 0.5\n",
    );
    let mut plant = Proc::spawn(
        &scratch,
        "plant-ur5",
        PLANT,
        &[
            "--instance",
            &name,
            "--preset",
            "ur5-table",
            "--no-watchdog",
            "--json",
        ],
    );
    let mut controller = Proc::spawn(
        &scratch,
        "controller-planar3",
        CONTROLLER,
        &[
            "--instance",
            &name,
            "--preset",
            "planar3-wall",
            "--config",
            &overlay,
            "--lockstep",
            "--duration",
            "2",
            "--json",
        ],
    );
    controller.wait_for_code(1);
    let summary = controller.json();
    assert!(
        u64_of(&summary, "states_rejected_joint_count") > 0,
        "{summary}"
    );
    assert_eq!(u64_of(&summary, "cycles"), 0, "no cycle ran: {summary}");
    let error = summary["error"].as_str().unwrap_or_default();
    assert!(
        error.contains('6') && error.contains('3'),
        "the reason names both counts: {error}"
    );
    plant.signal(libc::SIGTERM);
    assert!(plant.wait().success(), "{}", plant.dump());
    let plant_summary = plant.json();
    // The controller's one safe command on its way out is for 3 joints:
    // refused for its count, never applied.
    assert_eq!(
        u64_of(&plant_summary, "commands_applied"),
        0,
        "{plant_summary}"
    );
}

fn number(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("`{key}` in {v}"))
}

#[test]
fn a_urdf_arm_s_csv_has_a_column_per_joint_equals_sim_s_and_plots() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("arm-csv"));
    let (run_csv, sim_csv) = (scratch.path("run.csv"), scratch.path("sim.csv"));
    let args = ["--preset", "planar3-wall", "--duration", "0.5"];
    let mut run_args = vec!["run", "--lockstep", "--json", "--csv"];
    let run_csv_text = run_csv.display().to_string();
    run_args.push(&run_csv_text);
    run_args.extend_from_slice(&args);
    run_ok(&scratch, "run-csv", NNCOMP, &run_args);
    let sim_csv_text = sim_csv.display().to_string();
    let mut sim_args = vec!["--csv", sim_csv_text.as_str()];
    sim_args.extend_from_slice(&args);
    sim(&scratch, "sim-csv", &sim_args);
    let (a, b) = (
        std::fs::read_to_string(&run_csv).expect("the run's CSV"),
        std::fs::read_to_string(&sim_csv).expect("sim's CSV"),
    );
    assert_eq!(
        a.lines().next(),
        Some(
            "t,r_p1,r_p2,r_pd1,r_pd2,lambda,lambda_d,e_p1,e_p2,force_error,s1,s2,\
             v1,v2,v3,u1,u2,u3,phase"
        ),
        "3 joints, 2 free coordinates"
    );
    assert_eq!(a, b, "the two processes' CSV is sim's, byte for byte");
    let rows = nncomp::report::read_records_csv(&run_csv).expect("reads back");
    assert_eq!(rows.len(), 500);
    assert!(rows.iter().all(|r| r.joints == 3 && r.tasks == 2));
    assert!(
        rows.iter().any(|r| r.u[2] != 0.0),
        "joint 3's torque is there"
    );
    let figures = scratch.path("figures");
    let figures_text = figures.display().to_string();
    run_ok(
        &scratch,
        "plot",
        NNCOMP,
        &["plot", "--csv", &run_csv_text, "--out", &figures_text],
    );
    let nn = std::fs::read_to_string(figures.join("nn_output.svg")).expect("the NN figure");
    assert!(nn.contains("v3"), "one series per joint");
}
