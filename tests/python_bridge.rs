//! The wire contract (docs/CONTRACT.md) is enough to write a plant in
//! another language: examples/python_bridge.py, written from the contract
//! with the official iceoryx2 Python bindings, stands in for `nncomp-plant`
//! and the real `nncomp-controller` runs against it in lockstep.
//!
//! Needs `python3` with `iceoryx2` 0.10.0 (`pip install iceoryx2==0.10.0`).
//! Without it these tests fail, unless `NNCOMP_SKIP_PYTHON_BRIDGE=1` is set,
//! in which case they print that they were skipped.

mod support;

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;
use support::{instance, python_ready, u64_of, Proc, Scratch, CONTROLLER};

/// Safety net passed to the bridge, in s: it stops by itself even if this
/// test process is killed before its guards run.
const BRIDGE_SELF_TIMEOUT_S: &str = "600";
/// Cycles of a 0.2 s run at the presets' 1 ms sample period.
const CYCLES: u64 = 200;

/// Starts examples/python_bridge.py on `instance`, with `extra` arguments.
fn bridge(scratch: &Scratch, instance: &str, extra: &[&str]) -> Proc {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/python_bridge.py");
    let mut command = Command::new("python3");
    command
        .arg(script)
        .args(["--instance", instance, "--timeout", BRIDGE_SELF_TIMEOUT_S])
        .args(extra);
    Proc::start(scratch, "python_bridge", &mut command)
}

/// Starts a 0.2 s lockstep controller on `instance`.
fn controller(scratch: &Scratch, instance: &str) -> Proc {
    let mut command = Command::new(CONTROLLER);
    command
        .args(["--instance", instance])
        .args(["--lockstep", "--duration", "0.2", "--json"])
        .args(["--preset", "tuned-case1"])
        .env("RUST_LOG", "warn");
    Proc::start(scratch, "nncomp-controller", &mut command)
}

/// Starts the bridge, waits until it has published its first state (a
/// lockstep controller gives up on its first state after
/// `lockstep_timeout_s`, and starting Python can be slow on a busy machine),
/// then runs the controller to its end, checks its summary and returns it.
fn run_controller_against_bridge(
    scratch: &Scratch,
    instance: &str,
    bridge_args: &[&str],
) -> (Proc, Value) {
    let mut bridge = bridge(scratch, instance, bridge_args);
    bridge.wait_for_log("that it is ready", |l| l.contains("python_bridge: ready"));

    let mut ctl = controller(scratch, instance);
    ctl.wait_for_code(0);
    let summary = ctl.json();
    assert_eq!(
        summary["error"],
        Value::Null,
        "controller error\n{}",
        ctl.dump()
    );
    assert_eq!(u64_of(&summary, "cycles"), CYCLES, "summary {summary}");
    assert_eq!(u64_of(&summary, "states_stale"), 0, "summary {summary}");
    assert_eq!(
        u64_of(&summary, "plant_lost_events"),
        0,
        "summary {summary}"
    );
    (bridge, summary)
}

/// Checks the numbering: a controller's commands are one apart, starting
/// above 0 (at its start time on CLOCK_MONOTONIC, in ns).
fn assert_consecutive(counts: &Value, commands: u64) {
    let first = u64_of(counts, "first_sequence");
    let last = u64_of(counts, "last_sequence");
    assert!(first > 0, "{counts}");
    assert_eq!(last - first + 1, commands, "{counts}");
}

/// The bridge stops by itself after 200 commands. The controller sends
/// command k + 1 only after the state answering command k, and its final
/// disabled command only after its 200th cycle, so the bridge reads exactly
/// the 200 enabled commands, all valid.
#[test]
fn python_bridge_answers_every_lockstep_command() {
    let test = "python_bridge_answers_every_lockstep_command";
    if !python_ready(test) {
        return;
    }
    let id = instance("n200");
    let scratch = Scratch::new(&id);
    // No limit (the bridge's default is 50 N m, which the frozen joints'
    // wind-up passes after about 120 commands).
    let (mut bridge, summary) = run_controller_against_bridge(
        &scratch,
        &id,
        &["--commands", "200", "--torque-limit", "inf"],
    );
    bridge.wait_for_code(0);
    let counts = bridge.json();
    assert_eq!(u64_of(&counts, "commands_received"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_valid"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_applied"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_disabled"), 0, "{counts}");
    assert_consecutive(&counts, CYCLES);
    assert_eq!(u64_of(&summary, "commands_refused"), 0, "summary {summary}");
}

/// A command refused for its values is answered too (its sequence becomes
/// the state's `last_command_sequence`, with COMMAND_REJECTED set), so a
/// lockstep controller goes on instead of losing the plant. With the joints
/// frozen, the controller's torque passes 50 N m after about 120 commands;
/// from then on the bridge refuses them. The controller counts every refusal
/// whose answer it read: all but possibly the last command's, whose answer
/// comes after its last cycle.
#[test]
fn python_bridge_answers_refused_commands() {
    let test = "python_bridge_answers_refused_commands";
    if !python_ready(test) {
        return;
    }
    let id = instance("limit");
    let scratch = Scratch::new(&id);
    let (mut bridge, summary) = run_controller_against_bridge(
        &scratch,
        &id,
        &["--commands", "200", "--torque-limit", "50"],
    );
    bridge.wait_for_code(0);
    let counts = bridge.json();
    let applied = u64_of(&counts, "commands_applied");
    let refused = u64_of(&counts, "commands_rejected_limit");
    assert_eq!(u64_of(&counts, "commands_received"), CYCLES, "{counts}");
    assert_eq!(applied + refused, CYCLES, "{counts}");
    assert!(applied > 0 && refused > 0, "{counts}");
    let seen = u64_of(&summary, "commands_refused");
    assert!(
        seen == refused || seen + 1 == refused,
        "controller counted {seen} refusals, the bridge made {refused}; summary {summary}"
    );
    assert_consecutive(&counts, CYCLES);
}

/// Without a command limit the bridge also receives the controller's final
/// disabled command (the sequence after the 200th, valid layout, no ENABLE),
/// even when the controller has exited before the bridge reads it, and then
/// stops cleanly on SIGTERM.
#[test]
fn python_bridge_gets_the_final_disabled_command_and_stops_on_sigterm() {
    let test = "python_bridge_gets_the_final_disabled_command_and_stops_on_sigterm";
    if !python_ready(test) {
        return;
    }
    let id = instance("term");
    let scratch = Scratch::new(&id);
    let (mut bridge, _) = run_controller_against_bridge(&scratch, &id, &["--torque-limit", "inf"]);
    bridge.wait_for_log("the final disabled command", |l| {
        l.contains(" disabled: safe torque")
    });
    bridge.signal(libc::SIGTERM);
    bridge.wait_for_code(0);
    let counts = bridge.json();
    assert_eq!(u64_of(&counts, "commands_received"), CYCLES + 1, "{counts}");
    assert_eq!(u64_of(&counts, "commands_valid"), CYCLES + 1, "{counts}");
    assert_eq!(u64_of(&counts, "commands_applied"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_disabled"), 1, "{counts}");
    assert_consecutive(&counts, CYCLES + 1);
}
