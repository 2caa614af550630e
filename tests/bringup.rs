//! Issue 22: bringing up a plant that is not the simulation. A free-run
//! plant started before the controller gives no jump (the controller's
//! time starts at its first state); a plant whose torque limit is below
//! the controller's fails `nncomp conform` naming the limit, and a run
//! against it stops within 100 cycles naming the refusals, which both logs
//! show. Real processes over iceoryx2, each test on its own instance.

mod support;

use std::process::Command;

use nncomp::transport::StateMonitorPorts;
use support::conform::conform;
use support::{
    instance, joints_moved_until, shared, u64_of, wait_for, Proc, Scratch, CONTROLLER, NNCOMP,
    PLANT,
};

/// A plant of `config` on `id`, `clock` follow or free-run, JSON summary.
fn plant(scratch: &Scratch, id: &str, config: &str, extra: &[&str]) -> Proc {
    let mut command = Command::new(PLANT);
    command
        .args(["--instance", id, "--config", config, "--json"])
        .args(extra);
    let mut p = Proc::start(scratch, "nncomp-plant", &mut command);
    p.wait_for_log("that it runs", |l| l.contains("plant running"));
    p
}

/// Issue 22, item 3: a bridge at 1 N m passed conform against a controller
/// at 50 N m; now the check `applies_torque_limit` fails, naming the limit.
#[test]
fn conform_fails_a_plant_whose_torque_limit_is_below_the_controller_s() {
    let _ipc = shared();
    let id = instance("c1nm");
    let scratch = Scratch::new(&id);
    let config = scratch.write("plant.toml", "[plant]\ntorque_limit_nm = 1.0\n");
    let mut p = plant(&scratch, &id, &config, &[]);
    let (code, report, proc_) = conform(&scratch, &id, &[]);
    assert_eq!(code, Some(1), "{}", proc_.dump());
    let check = report["checks"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == "applies_torque_limit"))
        .unwrap_or_else(|| panic!("no applies_torque_limit check: {report}"));
    assert_eq!(check["passed"], false, "{check}");
    let detail = check["detail"].as_str().unwrap_or_default();
    assert!(
        detail.contains("torque limit") && detail.contains("50 N m"),
        "{detail}"
    );
    // The plant's own log names the refusal, through the runtime's tracing.
    assert!(
        p.stderr()
            .contains("refused a command over the torque limit"),
        "{}",
        p.dump()
    );
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
}

/// Issue 22, item 3: against a 1 N m plant the default controller (50 N m)
/// had 1263 commands refused over 1.3 s with nothing logged; now it warns at
/// the first refusal and stops after `refusals_to_fault` (20) in a row, well
/// within 100 cycles (100 ms at 1 kHz), exit 1, its error naming them.
#[test]
fn a_run_against_a_1_nm_plant_stops_within_100_cycles_naming_the_refusals() {
    let _ipc = shared();
    let id = instance("r1nm");
    let scratch = Scratch::new(&id);
    let config = scratch.write("plant.toml", "[plant]\ntorque_limit_nm = 1.0\n");
    let mut p = plant(&scratch, &id, &config, &["--no-watchdog"]);
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &["--instance", &id, "--lockstep", "--json"],
    );
    ctl.wait_for_code(1);
    let summary = ctl.json();
    let cycles = u64_of(&summary, "cycles");
    assert!(cycles <= 100, "{cycles} cycles: {summary}");
    assert!(u64_of(&summary, "commands_refused") >= 20, "{summary}");
    let error = summary["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("refused 20 commands in a row")
            && error.contains("controller.torque_limit_nm"),
        "{error}"
    );
    let log = ctl.stderr();
    assert!(
        log.contains("the plant refused commands (COMMAND_REJECTED)"),
        "{}",
        ctl.dump()
    );
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
    assert!(p
        .stderr()
        .contains("refused a command over the torque limit"));
    assert!(u64_of(&p.json(), "commands_rejected_limit") >= 20);
}

/// Issue 22, item 2: a free-run plant started first had `time_s` 0.514 s at
/// the controller's first state, and the trajectory started part-way (an
/// 18 cm error on cycle 1). Now the controller's time starts at its first
/// state. The plant runs 2 s alone; the desired path holds 0.35 m (the
/// start) for 0.5 s and is at 0.25 m by 2 s, so a controller on the
/// plant's clock would start 0.1 m off. The position error over the first
/// 100 cycles stays under 5 mm, and no command is refused.
#[test]
fn a_free_run_plant_started_2_s_early_gives_no_jump() {
    let _ipc = shared();
    let id = instance("early");
    let scratch = Scratch::new(&id);
    let waypoints = scratch.write(
        "path.csv",
        "t_s,r_pd_m\n0,0.35\n0.25,0.35\n0.5,0.35\n2.0,0.25\n3.0,0.25\n",
    );
    let config = scratch.write(
        "run.toml",
        &format!("[trajectory]\nwaypoints_csv = \"{waypoints}\"\n"),
    );
    let mut p = plant(&scratch, &id, &config, &["--clock", "free-run"]);
    // Wait until the plant's own clock has passed 2 s.
    let monitor = StateMonitorPorts::open(&id).expect("monitor ports");
    let mut plant_time_s = 0.0;
    wait_for("the plant's clock to pass 2 s", || {
        while let Ok(Some(s)) = monitor.receive() {
            plant_time_s = s.time_s;
        }
        plant_time_s >= 2.0
    });
    drop(monitor);
    let csv = scratch.path("run.csv");
    let csv_arg = csv.display().to_string();
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &[
            "--instance",
            &id,
            "--realtime",
            "--duration",
            "0.3",
            "--config",
            &config,
            "--csv",
            &csv_arg,
            "--json",
        ],
    );
    ctl.wait_for_code(0);
    let summary = ctl.json();
    assert_eq!(u64_of(&summary, "commands_refused"), 0, "{summary}");
    let text = std::fs::read_to_string(&csv).expect("the controller's CSV");
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .take(100)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 100, "{text}");
    assert_eq!(
        rows[0][0], 0.0,
        "the controller's time starts at 0: {:?}",
        rows[0]
    );
    let worst = rows.iter().map(|r| r[5].abs()).fold(0.0, f64::max);
    eprintln!("first 100 cycles: |e_p| up to {worst:.3e} m, plant clock at {plant_time_s:.3} s");
    assert!(
        worst < 0.005,
        "position error up to {worst} m in the first 100 cycles (plant at {plant_time_s} s)"
    );
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
    let counts = p.json();
    for key in [
        "commands_rejected_limit",
        "commands_rejected_nonfinite",
        "commands_rejected_stale",
    ] {
        assert_eq!(u64_of(&counts, key), 0, "{key}: {counts}");
    }
}

/// A URDF arm under gravity started first: before any command the plant
/// applies its safe torque, which now holds the arm against gravity
/// (`Bridge::holding_torque`, the simulated arm's `g(q)`). The UR5 of
/// ur5-table stood 2 s on its own and fell along the table before (the
/// controller then started 0.0188 from the singularity guard and stopped
/// at once); now its joints stay put and the controller's first 100
/// cycles track as from rest.
#[test]
fn a_free_run_ur5_started_2_s_early_holds_itself_against_gravity() {
    let _ipc = shared();
    let id = instance("ur5-early");
    let scratch = Scratch::new(&id);
    let config = scratch.write("run.toml", "");
    let mut p = plant(
        &scratch,
        &id,
        &config,
        &["--preset", "ur5-table", "--clock", "free-run"],
    );
    let (moved, plant_time_s) = joints_moved_until(&id, 2.0);
    eprintln!("the UR5 alone for {plant_time_s:.3} s: joints moved up to {moved:.3e} rad");
    assert!(
        moved < 1e-6,
        "the joints moved {moved} rad in {plant_time_s} s without a controller"
    );
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &[
            "--instance",
            &id,
            "--preset",
            "ur5-table",
            "--realtime",
            "--duration",
            "0.3",
            "--json",
        ],
    );
    ctl.wait_for_code(0);
    let summary = ctl.json();
    assert_eq!(summary["error"], serde_json::Value::Null, "{summary}");
    assert_eq!(u64_of(&summary, "commands_refused"), 0, "{summary}");
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
}

// The papercuts a newcomer hit (issue 22, item 5), each with its test.

/// iceoryx2 warned "No config file was loaded" in every process of every
/// run; the transport now looks its config up quietly first.
#[test]
fn a_run_does_not_warn_that_no_iceoryx2_config_file_was_loaded() {
    let _ipc = shared();
    let id = instance("quiet");
    let scratch = Scratch::new(&id);
    let mut run = Proc::spawn(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--instance",
            &id,
            "--lockstep",
            "--duration",
            "0.05",
            "--json",
        ],
    );
    run.wait_for_code(0);
    let log = run.stderr();
    assert!(
        log.contains("plant running"),
        "the daemons' logs reach stderr: {log}"
    );
    assert!(!log.contains("No config file was loaded"), "{log}");
}

/// A deadline miss every second said nothing about SCHED_OTHER on a shared
/// machine; the first now adds one hint, once, naming deploy/PREPARING.md.
/// A budget of 1 us makes every cycle miss.
#[test]
fn deadline_misses_hint_once_at_sched_other_and_deploy_preparing() {
    let _ipc = shared();
    let id = instance("hint");
    let scratch = Scratch::new(&id);
    let plant_config = scratch.write("plant.toml", "");
    let mut p = plant(&scratch, &id, &plant_config, &["--clock", "free-run"]);
    let config = scratch.write(
        "ctl.toml",
        "[controller]\nbudget_us = 1\nlost_after_cycles = 100000\n",
    );
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &[
            "--instance",
            &id,
            "--realtime",
            "--duration",
            "0.2",
            "--config",
            &config,
            "--json",
        ],
    );
    ctl.wait_for_code(0);
    assert!(u64_of(&ctl.json()["timing"], "deadline_misses") > 0);
    let log = ctl.stderr();
    let hints = log.matches("hint: deadline misses").count();
    assert_eq!(hints, 1, "{log}");
    assert!(
        log.contains("deploy/PREPARING.md") && log.contains("SCHED_OTHER"),
        "{log}"
    );
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
}

/// `nncomp sim` and `run` exited 1 on a bad configuration, the daemons 2:
/// now 2 from every program (README, "exit status").
#[test]
fn a_bad_configuration_exits_2_from_every_program() {
    let id = instance("exit2");
    let scratch = Scratch::new(&id);
    let bad = scratch.write("bad.toml", "[controller]\nk_d = -1.0\n");
    for (program, args) in [
        (NNCOMP, vec!["sim", "--config", &bad]),
        (NNCOMP, vec!["run", "--config", &bad, "--instance", &id]),
        (CONTROLLER, vec!["--config", &bad, "--instance", &id]),
    ] {
        let out = Command::new(program).args(&args).output().expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{program} {args:?}: {err}");
        assert!(err.contains("controller.k_d"), "{err}");
    }
    let bad_plant = scratch.write("bad_plant.toml", "[plant]\ntorque_limit_nm = 0.0\n");
    let out = Command::new(PLANT)
        .args(["--config", &bad_plant, "--instance", &id])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
}

/// `nncomp-controller` with no plant printed a table of zeros and
/// "contacts made / lost 1 / 0" after 0 cycles; now it says no cycle ran.
/// A summary over a window the run never reached says so too.
#[test]
fn a_controller_without_a_plant_prints_no_table_of_zeros() {
    let _ipc = shared();
    let id = instance("noplant");
    let scratch = Scratch::new(&id);
    let config = scratch.write("ctl.toml", "[controller]\nlockstep_timeout_s = 0.3\n");
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &["--instance", &id, "--lockstep", "--config", &config],
    );
    ctl.wait_for_code(1);
    let table = ctl.stdout();
    assert!(table.contains("no cycle ran"), "{table}");
    assert!(!table.contains("contacts made / lost"), "{table}");
    assert!(!table.contains("position error rms"), "{table}");
    // The same in JSON: the figures are null, and the reason is given.
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller-json",
        CONTROLLER,
        &[
            "--instance",
            &id,
            "--lockstep",
            "--config",
            &config,
            "--json",
        ],
    );
    ctl.wait_for_code(1);
    let s = ctl.json();
    assert!(s["position_error_rms_m"].is_null(), "{s}");
    assert_eq!(s["contacts_made"], 0, "{s}");
    assert!(
        s["window_empty"]
            .as_str()
            .is_some_and(|w| w.contains("no cycle ran")),
        "{s}"
    );
}

/// A run that died at 20 ms summarised with `--from 6` printed
/// `position_error_rms_m: 0.0`; now the window's figures are null and
/// `window_empty` says when the run ended.
#[test]
fn a_summary_of_a_run_that_never_reached_its_window_says_so() {
    let _ipc = shared();
    let id = instance("window");
    let scratch = Scratch::new(&id);
    let config = scratch.write("plant.toml", "[plant]\ntorque_limit_nm = 1.0\n");
    let mut p = plant(&scratch, &id, &config, &["--no-watchdog"]);
    let mut ctl = Proc::spawn(
        &scratch,
        "nncomp-controller",
        CONTROLLER,
        &["--instance", &id, "--lockstep", "--from", "6", "--json"],
    );
    ctl.wait_for_code(1);
    let s = ctl.json();
    assert!(s["position_error_rms_m"].is_null(), "{s}");
    assert!(s["force_error_rms_n"].is_null(), "{s}");
    let why = s["window_empty"].as_str().unwrap_or_default();
    assert!(why.contains("before the window from 6 s"), "{s}");
    p.signal(libc::SIGTERM);
    p.wait_for_code(0);
}

/// `nncomp record --instance nosuch` waited forever, silently; now it says
/// which instance it waits for, lists the running ones, and `--timeout`
/// ends the wait (exit 1, naming the instance).
#[test]
fn record_of_an_instance_that_is_not_there_says_so_and_times_out() {
    let _ipc = shared();
    let id = instance("nosuch");
    let scratch = Scratch::new(&id);
    let csv = scratch.path("x.csv").display().to_string();
    let mut rec = Proc::spawn(
        &scratch,
        "record",
        NNCOMP,
        &[
            "record",
            "--instance",
            &id,
            "--csv",
            &csv,
            "--timeout",
            "0.5",
        ],
    );
    rec.wait_for_code(1);
    let log = rec.stderr();
    assert!(log.contains("waiting for its first sample"), "{log}");
    assert!(
        log.contains(&format!("no sample from instance `{id}`")),
        "{log}"
    );
    assert!(
        log.contains("running") || log.contains("no instance"),
        "{log}"
    );
}

/// The largest |number| among an SVG's text labels (its axes' ticks).
fn largest_label(svg: &str) -> f64 {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let inner = t.split('>').nth(1)?.split('<').next()?;
            inner.trim().parse::<f64>().ok()
        })
        .fold(0.0, |m, x| m.max(x.abs()))
}

/// `nncomp plot`: the -10 N force error at t = 0 set the force axis, so the
/// steady error could not be seen; `--from` draws the window and the axis
/// follows it (here a 4 s run from 2 s).
#[test]
fn plot_from_a_time_fits_the_force_axis_to_the_window() {
    let id = instance("plot");
    let scratch = Scratch::new(&id);
    let csv = scratch.path("run.csv").display().to_string();
    let out = Command::new(NNCOMP)
        .args(["sim", "--duration", "4", "--csv", &csv])
        .output()
        .expect("sim");
    assert!(out.status.success());
    let label = |from: &str, dir: &str| {
        let dir = scratch.path(dir).display().to_string();
        let out = Command::new(NNCOMP)
            .args(["plot", "--csv", &csv, "--out", &dir, "--from", from])
            .output()
            .expect("plot");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let svg = std::fs::read_to_string(format!("{dir}/force_error.svg")).expect("svg");
        largest_label(&svg)
    };
    let whole = label("0", "whole");
    let window = label("2", "window");
    // The labels are the force axis's and the time axis's (0 to 4 s).
    assert!(
        whole >= 9.0,
        "the whole run's axis reaches the -10 N: {whole}"
    );
    assert!(
        window <= 4.0,
        "from 2 s the force axis follows the steady error: {window}"
    );
}

/// README: the main job's summary and the results table are over the same
/// window, [6 s, 12 s].
#[test]
fn the_main_job_prints_the_window_of_the_readme_table() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let main_job = readme
        .lines()
        .find(|l| l.starts_with("cargo build --release && ./target/release/nncomp run"))
        .expect("the main job's command");
    assert!(main_job.ends_with("nncomp run --from 6"), "{main_job}");
    assert!(readme.contains("RMS over [6 s, 12 s] of a 12 s run (`--from 6`"));
}
