//! `nncomp conform` against real plant sides, each test on its own
//! instance: it passes against `nncomp-plant` in follow and free-run
//! clocking, against `nncomp-plant --bridge mock`, against
//! examples/bridge_template.rs run as docs/BRIDGE.md says, and against
//! examples/python_bridge.py, and fails, naming the
//! failing check, against each of the bridge's deliberately broken modes
//! (`--break no-watchdog`, `no-hold`, `apply-nan`, `no-echo`, `no-pairing`,
//! `no-sequence-bound`, `per-controller-sequences`, the replay of issue
//! 19, and `three-joints`, a plant of another joint count), and against a
//! service created with a setting below the contract's.
//!
//! The assertions are on the check names and pass/fail of the `--json`
//! report; the only timing judged is the checker's own. The tests that
//! measure run one at a time (`support::exclusive`): the checker judges the
//! watchdog's timing, and two runs at once on a 2-core machine would load it.
//!
//! The Python tests need `python3` with `iceoryx2` 0.10.0 (`python3 -m pip
//! install iceoryx2==0.10.0`); without it they fail, unless
//! `NNCOMP_SKIP_PYTHON_BRIDGE=1` is set, in which case they print that they
//! were skipped.

mod support;

use std::path::PathBuf;
use std::process::Command;

use support::conform::{
    assert_all_pass, assert_fails, check, conform, conform_expecting_a_pass, lines, verdicts,
    TIMING_CHECKS,
};
use support::{exclusive, instance, python_ready, shared, u64_of, Proc, Scratch, NNCOMP, PLANT};

/// Safety net passed to the bridge, in s.
const BRIDGE_SELF_TIMEOUT_S: &str = "600";

/// Starts nncomp-plant on `id` with `--clock clock`, and waits until it runs.
fn plant(scratch: &Scratch, id: &str, clock: &str) -> Proc {
    plant_with(scratch, id, &["--clock", clock])
}

/// Starts nncomp-plant on `id` with `extra` arguments, and waits until it
/// runs.
fn plant_with(scratch: &Scratch, id: &str, extra: &[&str]) -> Proc {
    let mut command = Command::new(PLANT);
    command
        .args(["--instance", id, "--json"])
        .args(extra)
        .env("RUST_LOG", "info");
    let mut p = Proc::start(scratch, "nncomp-plant", &mut command);
    p.wait_for_log("that it runs", |l| l.contains("plant running"));
    p
}

/// Starts examples/python_bridge.py on `id` with `extra` arguments, and
/// waits until it has published its first state.
fn bridge(scratch: &Scratch, id: &str, extra: &[&str]) -> Proc {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/python_bridge.py");
    let mut command = Command::new("python3");
    command
        .arg(script)
        .args(["--instance", id, "--timeout", BRIDGE_SELF_TIMEOUT_S])
        .args(extra);
    let mut p = Proc::start(scratch, "python_bridge", &mut command);
    p.wait_for_log("that it is ready", |l| l.contains("python_bridge: ready"));
    p
}

#[test]
fn conform_passes_against_nncomp_plant_in_follow_clocking() {
    let _one = exclusive();
    let id = instance("follow");
    let scratch = Scratch::new(&id);
    let plant = plant(&scratch, &id, "follow");
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &plant);
    assert_eq!(report["clocking"], "follow", "{report}");
    assert_eq!(
        check(&report, "idle_clock")["figures"]["clocking"],
        "follow"
    );
}

#[test]
fn conform_passes_against_nncomp_plant_in_free_run() {
    let _one = exclusive();
    let id = instance("free");
    let scratch = Scratch::new(&id);
    let plant = plant(&scratch, &id, "free-run");
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &plant);
    assert_eq!(report["clocking"], "free-run", "{report}");
}

#[test]
fn conform_passes_against_the_mock_bridge() {
    let _one = exclusive();
    let id = instance("mock");
    let scratch = Scratch::new(&id);
    let mut plant = plant_with(&scratch, &id, &["--bridge", "mock"]);
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &plant);
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let p = plant.json();
    assert_eq!(p["bridge"], "mock", "{p}");
    assert!(u64_of(&p, "watchdog_trips") >= 3, "{p}");
    assert!(u64_of(&p, "commands_rejected_nonfinite") >= 2, "{p}");
}

/// docs/BRIDGE.md, step 2: the template as shipped runs as a bridge and
/// passes the checker (free-run, its default clocking for hardware).
#[test]
fn conform_passes_against_the_bridge_template_as_the_bridge_guide_runs_it() {
    let _one = exclusive();
    let id = instance("tpl");
    let scratch = Scratch::new(&id);
    // `cargo test` builds the examples next to the test binaries' folder.
    let template = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.join("examples/bridge_template")))
        .filter(|p| p.exists())
        .expect("target/<profile>/examples/bridge_template (built by `cargo test`)");
    let mut command = Command::new(template);
    command.args(["--instance", &id]);
    let mut bridge = Proc::start(&scratch, "bridge_template", &mut command);
    bridge.wait_for_log("that it is ready", |l| l.contains("bridge_template: ready"));
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &bridge);
    assert_eq!(report["clocking"], "free-run", "{report}");
    bridge.signal(libc::SIGTERM);
    bridge.wait_for_code(0);
    // Issue 22, item 4: the template sets up a `tracing` subscriber, so
    // the runtime's events reach the bridge author: the pairing, the
    // refusals of conform's bad commands, the watchdog's trips.
    let log = bridge.stderr();
    for event in [
        "paired with a controller",
        "refused a command over the torque limit or not finite",
        "no command within the watchdog time",
        "ignored commands from a publisher other than the paired controller",
    ] {
        assert!(
            log.contains(event),
            "the template's log lacks {event:?}:\n{log}"
        );
    }
}

/// Also: the last command the bridge received is the checker's final
/// disabled command.
#[test]
fn conform_passes_against_the_python_bridge() {
    let test = "conform_passes_against_the_python_bridge";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("py");
    let scratch = Scratch::new(&id);
    let mut bridge = bridge(&scratch, &id, &[]);
    let (code, report, conform) = conform_expecting_a_pass(&scratch, &id, &[]);
    assert_all_pass(code, &report, &conform, &bridge);
    bridge.signal(libc::SIGTERM);
    bridge.wait_for_code(0);
    let counts = bridge.json();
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
fn conform_fails_the_watchdog_check_against_a_bridge_without_watchdog() {
    let test = "conform_fails_the_watchdog_check_against_a_bridge_without_watchdog";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("nowd");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "no-watchdog"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "watchdog", &conform);
    let detail = check(&report, "watchdog")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(detail.contains("never tripped"), "{detail}");
}

#[test]
fn conform_fails_the_pairing_check_against_a_bridge_that_does_not_pair() {
    let test = "conform_fails_the_pairing_check_against_a_bridge_that_does_not_pair";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("nopair");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "no-pairing"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "ignores_foreign_publisher", &conform);
    let detail = check(&report, "ignores_foreign_publisher")["detail"]
        .as_str()
        .unwrap_or_default();
    // The foreign command carries the sequence the checker would send next,
    // so only the pairing can make a plant ignore it.
    assert!(detail.contains("does not pair"), "{detail}");
    assert!(detail.contains("the priming's + 1"), "{detail}");
    // The foreign traffic during the checker's silence is applied too.
    let detail = check(&report, "watchdog_under_foreign_traffic")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(
        detail.contains("a foreign command was answered"),
        "{detail}"
    );
}

#[test]
fn conform_fails_the_sequence_bound_check_against_a_bridge_without_it() {
    let test = "conform_fails_the_sequence_bound_check_against_a_bridge_without_it";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("nobound");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "no-sequence-bound"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "sequence_bound", &conform);
    let detail = check(&report, "sequence_bound")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(
        detail.contains("answered: last_command_sequence became"),
        "{detail}"
    );
    assert!(detail.contains("check 2a"), "{detail}");
    // The checker numbers its next commands above the far one, so the
    // checks after it still run (those not judged on timing are asserted).
    for name in [
        "ignores_wrong_magic",
        "ignores_foreign_publisher",
        "replay_after_controller_change",
        "disabled_command",
        "controller_restart",
    ] {
        assert_eq!(check(&report, name)["passed"], true, "{}", lines(&report));
    }
}

/// Without a hold stage the watchdog trips at the watchdog time: both
/// watchdog checks fail, the one under foreign traffic because the trip
/// comes before `watchdog + hold - 1` periods.
#[test]
fn conform_fails_the_watchdog_checks_against_a_bridge_without_a_hold_stage() {
    let test = "conform_fails_the_watchdog_checks_against_a_bridge_without_a_hold_stage";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("nohold");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "no-hold"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "watchdog", &conform);
    assert_fails(code, &report, "watchdog_under_foreign_traffic", &conform);
    let detail = check(&report, "watchdog_under_foreign_traffic")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(detail.contains("the hold stage ended early"), "{detail}");
}

/// The replay of issue 19, item 14: a plant that gives each controller its
/// own sequence space (the staleness reference and last_command_sequence
/// start again from 0 when another publisher's command is judged while
/// unpaired) applies a signed-off controller's old command again: the
/// Python bridge's `--break per-controller-sequences`.
#[test]
fn conform_fails_the_replay_check_against_a_bridge_with_per_controller_sequences() {
    let test = "conform_fails_the_replay_check_against_a_bridge_with_per_controller_sequences";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("replay");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "per-controller-sequences"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "replay_after_controller_change", &conform);
    let c = check(&report, "replay_after_controller_change");
    let detail = c["detail"].as_str().unwrap_or_default();
    // Both cases: after a command of B judged unpaired, and after B paired
    // and signed off.
    assert_eq!(c["figures"]["case1_passed"], false, "{detail}");
    assert_eq!(c["figures"]["case2_passed"], false, "{detail}");
    assert!(detail.contains("the replay of"), "{detail}");
    // Everything else still holds: the replay check is what catches it.
    for (name, passed) in verdicts(&report) {
        if name != "replay_after_controller_change" && !TIMING_CHECKS.contains(&name.as_str()) {
            assert!(passed, "{name} failed\n{}", lines(&report));
        }
    }
}

#[test]
fn conform_fails_the_nan_check_against_a_bridge_that_applies_nan() {
    let test = "conform_fails_the_nan_check_against_a_bridge_that_applies_nan";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("nan");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "apply-nan"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "rejects_nan", &conform);
    let detail = check(&report, "rejects_nan")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(detail.contains("COMMAND_REJECTED not set"), "{detail}");
    assert!(detail.contains("non-finite"), "{detail}");
    // +inf is still refused by this breakage.
    assert_eq!(
        check(&report, "rejects_inf")["passed"],
        true,
        "{}",
        lines(&report)
    );
}

/// Nothing is ever answered: the answers check fails, and so does every
/// check after it, each saying it could not reach a known state.
#[test]
fn conform_fails_the_answers_check_against_a_bridge_that_never_answers() {
    let test = "conform_fails_the_answers_check_against_a_bridge_that_never_answers";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("noecho");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "no-echo"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "answers", &conform);
    let detail = check(&report, "answers")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(detail.contains("not answered"), "{detail}");
    for (name, passed) in &verdicts(&report)[6..] {
        assert!(!passed, "{name} passed against a bridge that never answers");
    }
    assert_eq!(report["final_command"]["answered"], false, "{report}");
}

/// A plant of another joint count fails `joint_count`, naming both counts,
/// and nothing after it runs: the plant would refuse every command.
#[test]
fn conform_fails_the_joint_count_check_against_a_bridge_of_three_joints() {
    let test = "conform_fails_the_joint_count_check_against_a_bridge_of_three_joints";
    if !python_ready(test) {
        return;
    }
    let _one = exclusive();
    let id = instance("joints3");
    let scratch = Scratch::new(&id);
    let _bridge = bridge(&scratch, &id, &["--break", "three-joints"]);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_fails(code, &report, "joint_count", &conform);
    let detail = check(&report, "joint_count")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(
        detail.contains("joint_count 3") && detail.contains("configured for 2 joints"),
        "{detail}"
    );
    assert_eq!(check(&report, "joint_count")["figures"]["joint_count"], 3);
    for c in &report["checks"].as_array().expect("checks")[4..] {
        assert!(
            c["passed"] == false
                && c["detail"]
                    .as_str()
                    .is_some_and(|d| d.starts_with("not run:")),
            "{c}"
        );
    }
}

/// Without a plant side, the checker does not hang: the first state does
/// not come, and every later check fails as not run.
#[test]
fn conform_without_a_plant_side_fails_every_check_that_needs_one() {
    let _many = shared();
    let id = instance("none");
    let scratch = Scratch::new(&id);
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_eq!(code, Some(1), "{}", conform.dump());
    let v = verdicts(&report);
    assert!(!v[0].1 && !v[1].1 && !v[2].1, "{}", lines(&report));
    let first = check(&report, "first_state")["detail"]
        .as_str()
        .unwrap_or_default();
    assert!(first.contains("no valid joint state"), "{first}");
    for c in &report["checks"].as_array().expect("checks")[3..] {
        assert!(
            c["detail"]
                .as_str()
                .is_some_and(|d| d.starts_with("not run:")),
            "{c}"
        );
    }
}

#[test]
fn conform_refuses_bad_arguments_with_status_2() {
    let _many = shared();
    let scratch = Scratch::new(&instance("args"));
    for args in [
        &["conform", "--instance", "a/b"][..],
        &["conform", "--instance", "ok", "--torque", "60"],
        &["conform", "--instance", "ok", "--watchdog-periods", "0"],
        &["conform", "--instance", "ok", "--period-ms", "-1"],
        &["conform"],
    ] {
        let mut p = Proc::spawn(&scratch, "conform", NNCOMP, args);
        p.wait_for_code(2);
    }
}

/// A plant side that created `joint_state` with a setting below the
/// contract's: `services` fails naming the setting, and the controller's
/// ports cannot open, so every check after `plant_node` fails as not run.
#[test]
fn conform_names_the_setting_of_a_service_created_with_the_wrong_settings() {
    use iceoryx2::prelude::*;
    let _many = shared();
    let id = instance("qos");
    let scratch = Scratch::new(&id);
    let node = NodeBuilder::new()
        .name(&NodeName::new(&format!("nncomp-plant-{id}")).expect("a node name"))
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<nncomp::transport::Svc>()
        .expect("a node");
    let _service = node
        .service_builder(&ServiceName::new(&format!("nncomp/{id}/joint_state")).expect("a name"))
        .publish_subscribe::<nncomp::wire::JointState>()
        .max_publishers(2)
        .max_subscribers(16)
        .subscriber_max_buffer_size(4096)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .expect("the service");
    let (code, report, conform) = conform(&scratch, &id, &[]);
    assert_eq!(code, Some(1), "{}", conform.dump());
    let services = check(&report, "services");
    assert_eq!(services["passed"], false, "{}", lines(&report));
    let detail = services["detail"].as_str().unwrap_or_default();
    assert!(detail.contains("joint_state: history_size"), "{detail}");
    assert_eq!(
        check(&report, "plant_node")["passed"],
        true,
        "{}",
        lines(&report)
    );
    for c in &report["checks"].as_array().expect("checks")[2..] {
        let d = c["detail"].as_str().unwrap_or_default();
        assert!(
            d.contains("not run: the controller's ports could not be opened"),
            "{c}"
        );
    }
}
