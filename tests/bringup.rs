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
use support::{instance, shared, u64_of, wait_for, Proc, Scratch, CONTROLLER, PLANT};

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
