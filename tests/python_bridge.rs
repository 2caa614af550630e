//! The wire contract (docs/CONTRACT.md) is enough to write a plant in
//! another language: examples/python_bridge.py, written from the contract
//! with the official iceoryx2 Python bindings, stands in for `nncomp-plant`
//! and the real `nncomp-controller` runs against it in lockstep; a stand-in
//! controller made of the transport's `ControllerPorts` checks its bound on
//! the sequence step.
//!
//! Needs `python3` with `iceoryx2` 0.10.0 (`pip install iceoryx2==0.10.0`).
//! Without it these tests fail, unless `NNCOMP_SKIP_PYTHON_BRIDGE=1` is set,
//! in which case they print that they were skipped.

mod support;

use std::path::PathBuf;
use std::process::Command;

use nncomp::rt::clock::monotonic_ns;
use nncomp::transport::ControllerPorts;
use nncomp::wire::{
    command_flags, state_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
    MAX_SEQUENCE_STEP,
};
use serde_json::Value;
use support::{instance, python_ready, u64_of, wait_for, Proc, Scratch, CONTROLLER};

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

/// Starts a 0.2 s lockstep controller on `instance`, with `extra`
/// arguments.
fn controller(scratch: &Scratch, instance: &str, extra: &[&str]) -> Proc {
    let mut command = Command::new(CONTROLLER);
    command
        .args(["--instance", instance])
        .args(["--lockstep", "--duration", "0.2", "--json"])
        .args(["--preset", "tuned-case1"])
        .args(extra)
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
    run_controller_with(scratch, instance, bridge_args, &[])
}

/// [`run_controller_against_bridge`] with `controller_args` for the
/// controller.
fn run_controller_with(
    scratch: &Scratch,
    instance: &str,
    bridge_args: &[&str],
    controller_args: &[&str],
) -> (Proc, Value) {
    let mut bridge = bridge(scratch, instance, bridge_args);
    bridge.wait_for_log("that it is ready", |l| l.contains("python_bridge: ready"));

    let mut ctl = controller(scratch, instance, controller_args);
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
/// a controller told of a limit of 1000 N m (and to stand any number of
/// refusals) sends them, and the bridge refuses them. The controller
/// counts every refusal whose answer it read: all but possibly the last
/// command's, whose answer comes after its last cycle.
#[test]
fn python_bridge_answers_refused_commands() {
    let test = "python_bridge_answers_refused_commands";
    if !python_ready(test) {
        return;
    }
    let id = instance("limit");
    let scratch = Scratch::new(&id);
    let config = scratch.write(
        "high_limit.toml",
        "[controller]\ntorque_limit_nm = 1000.0\nrefusals_to_fault = 100000\n",
    );
    let (mut bridge, summary) = run_controller_with(
        &scratch,
        &id,
        &["--commands", "200", "--torque-limit", "50"],
        &["--config", &config],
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

/// Issue 22, item 3: the controller knows the plant's torque limit
/// (`controller.torque_limit_nm`, 50 N m by default, the bridge's here)
/// and keeps to it. Against the frozen joints whose wind-up used to pass
/// 50 N m after about 120 commands (the test above), every command is
/// applied: the law clips at the limit and, with anti-windup, neither its
/// force integral nor the NN winds up.
#[test]
fn python_bridge_applies_every_command_of_a_controller_that_knows_its_limit() {
    let test = "python_bridge_applies_every_command_of_a_controller_that_knows_its_limit";
    if !python_ready(test) {
        return;
    }
    let id = instance("knows");
    let scratch = Scratch::new(&id);
    let (mut bridge, summary) = run_controller_against_bridge(
        &scratch,
        &id,
        &["--commands", "200", "--torque-limit", "50"],
    );
    bridge.wait_for_code(0);
    let counts = bridge.json();
    assert_eq!(u64_of(&counts, "commands_received"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_applied"), CYCLES, "{counts}");
    assert_eq!(u64_of(&counts, "commands_rejected_limit"), 0, "{counts}");
    assert_eq!(u64_of(&summary, "commands_refused"), 0, "summary {summary}");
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

/// This test's stand-in controller: its ports and the newest sample it
/// has seen. Its commands carry `NO_DEADLINE`, as a lockstep controller's
/// do, so that the bridge never arms its watchdog however slowly the test
/// sends (it looks for states every 5 ms).
struct StandIn {
    ports: ControllerPorts,
    sample: u64,
}

impl StandIn {
    /// Opens the ports and waits for the bridge's initial state
    /// (republished while idle; history 1).
    fn open(instance: &str) -> Self {
        let ports = ControllerPorts::open(instance).expect("the test controller's ports");
        let mut initial = None;
        wait_for("the initial state", || {
            while let Some(s) = ports.receive().expect("receive a state") {
                initial = Some(s);
            }
            initial.is_some()
        });
        let initial = initial.expect("found");
        assert_eq!(initial.sequence, 0, "{initial:?}");
        Self { ports, sample: 0 }
    }

    /// Sends a command with `sequence` and `flags` (plus `NO_DEADLINE`) and
    /// returns the state of the sample it produced: the first valid state
    /// after the last one seen (follow clocking, watchdog not armed: one
    /// new sample per command judged, whatever the verdict).
    fn send(&mut self, bridge: &mut Proc, sequence: u64, flags: u16) -> JointState {
        let command = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: flags | command_flags::NO_DEADLINE,
            sequence,
            state_sequence: self.sample,
            stamp_ns: monotonic_ns(),
            joint_count: 2,
            reserved: 0,
            torque_nm: nncomp::wire::padded([0.1, -0.1]),
        };
        self.ports.publish(&command).expect("publish a command");
        let mut found = None;
        wait_for("the sample of a command", || {
            bridge.assert_running("it was sent commands");
            while let Some(s) = self.ports.receive().expect("receive a state") {
                if found.is_none() && s.check().is_ok() && s.sequence > self.sample {
                    found = Some(s);
                }
            }
            found.is_some()
        });
        let state = found.expect("found");
        self.sample = state.sequence;
        state
    }
}

/// `state` does not answer the command `what` (it still reports
/// `answered`) and says that it was refused.
fn assert_refused_unanswered(state: &JointState, answered: u64, what: &str) {
    assert_eq!(
        state.last_command_sequence, answered,
        "{what} was answered: {state:?}"
    );
    assert!(
        state.has(state_flags::COMMAND_REJECTED),
        "{what} was not refused: {state:?}"
    );
}

/// `state` answers the command `what` (`sequence`) as processed, not
/// refused.
fn assert_accepted(state: &JointState, sequence: u64, what: &str) {
    assert_eq!(
        state.last_command_sequence, sequence,
        "{what} was not answered: {state:?}"
    );
    assert!(
        !state.has(state_flags::COMMAND_REJECTED),
        "{what} was refused: {state:?}"
    );
}

/// Check 2a of the contract's validation: a sequence more than
/// `MAX_SEQUENCE_STEP` (2^20) ahead is refused and not answered, both as
/// the first command of a pairing (ahead of CLOCK_MONOTONIC ns: 2^64 - 1,
/// and one second ahead of the clock) and from the paired controller (ahead
/// of the staleness reference). It pairs nobody and moves nothing: the next
/// command, one above the reference, is applied, and so is one exactly 2^20
/// above it. `NO_DEADLINE` keeps the watchdog disarmed throughout: no
/// sample is held, none trips.
#[test]
fn python_bridge_refuses_a_sequence_far_ahead_and_does_not_answer_it() {
    let test = "python_bridge_refuses_a_sequence_far_ahead_and_does_not_answer_it";
    if !python_ready(test) {
        return;
    }
    let id = instance("seqstep");
    let scratch = Scratch::new(&id);
    let mut bridge = bridge(&scratch, &id, &[]);
    bridge.wait_for_log("that it is ready", |l| l.contains("python_bridge: ready"));
    {
        let mut c = StandIn::open(&id);
        let enable = command_flags::ENABLE;
        // Unpaired: too far ahead of the clock.
        let s = c.send(&mut bridge, u64::MAX, enable);
        assert_refused_unanswered(&s, 0, "a first command 2^64 - 1");
        let s = c.send(&mut bridge, monotonic_ns() + 1_000_000_000, enable);
        assert_refused_unanswered(&s, 0, "a first command 1 s ahead of the clock");
        // A start from the clock pairs; then the paired form of the bound.
        let base = monotonic_ns();
        let s = c.send(&mut bridge, base, enable);
        assert_accepted(&s, base, "the first command from the clock");
        let s = c.send(&mut bridge, base + MAX_SEQUENCE_STEP + 1, enable);
        assert_refused_unanswered(&s, base, "reference + 2^20 + 1");
        let s = c.send(&mut bridge, base + 1, enable);
        assert_accepted(&s, base + 1, "the command after the refusal");
        let edge = base + 1 + MAX_SEQUENCE_STEP;
        let s = c.send(&mut bridge, edge, enable);
        assert_accepted(&s, edge, "reference + 2^20");
        // The sign-off.
        let s = c.send(&mut bridge, edge + 1, 0);
        assert_accepted(&s, edge + 1, "the disabled sign-off");
        assert!(
            !s.has(state_flags::WATCHDOG_TRIPPED | state_flags::TORQUE_HELD),
            "{s:?}"
        );
    }
    bridge.signal(libc::SIGTERM);
    bridge.wait_for_code(0);
    let counts = bridge.json();
    for (key, expected) in [
        ("commands_received", 7),
        ("commands_rejected_sequence", 3),
        ("commands_applied", 3),
        ("commands_disabled", 1),
        ("commands_rejected_stale", 0),
        ("pairings", 1),
        ("samples", 7),
        ("held_cycles", 0),
        ("watchdog_trips", 0),
    ] {
        assert_eq!(u64_of(&counts, key), expected, "{key}: {counts}");
    }
}
