//! Mismatched deadlines between the two sides are said out loud
//! (docs/CONTRACT.md, "Watchdog"): a lockstep controller against a
//! free-run plant (which keeps its own clock, so the run is not
//! deterministic) and a real-time controller against a plant whose
//! watchdog is off (nothing guards the joints if it stops).

mod support;

use support::{instance, shared, u64_of, Proc, Scratch, CONTROLLER, PLANT};

fn pair(label: &str, plant_args: &[&str], mode: &str) -> (Scratch, Proc, Proc) {
    let name = instance(label);
    let scratch = Scratch::new(&name);
    let mut args = vec![
        "--instance",
        name.as_str(),
        "--json",
        "--log-format",
        "json",
    ];
    args.extend_from_slice(plant_args);
    let mut plant = Proc::spawn(&scratch, "plant", PLANT, &args);
    plant.wait_for_log("plant running", |l| l.contains("plant running"));
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &["--instance", &name, mode, "--duration", "0.3", "--json"],
    );
    controller.wait_for_code(0);
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    (scratch, plant, controller)
}

#[test]
fn a_lockstep_controller_against_a_free_run_plant_is_warned_about() {
    let _ipc = shared();
    let (_scratch, plant, controller) =
        pair("mismatch-free", &["--clock", "free-run"], "--lockstep");
    assert!(
        plant
            .stderr()
            .contains("a lockstep controller (NO_DEADLINE) drives a free-run plant"),
        "{}",
        plant.dump()
    );
    // The run itself completes: the free-run plant answers each command
    // at its next tick.
    assert_eq!(u64_of(&controller.json(), "cycles"), 300);
}

#[test]
fn a_real_time_controller_against_a_plant_without_watchdog_is_warned_about() {
    let _ipc = shared();
    let (_scratch, plant, _) = pair("mismatch-nowd", &["--no-watchdog"], "--realtime");
    assert!(
        plant.stderr().contains(
            "the watchdog is off (plant.watchdog_periods = 0) but the controller has a deadline"
        ),
        "{}",
        plant.dump()
    );
    assert_eq!(u64_of(&plant.json(), "watchdog_trips"), 0);
}
