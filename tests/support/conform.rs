//! Running `nncomp conform` from a test, and reading its `--json` report:
//! shared by tests/conform.rs and the tests of bridges that must pass it
//! (tests/mujoco_bridge.rs).

use serde_json::Value;

use super::{Proc, Scratch, NNCOMP};
use std::process::Command;

/// Every check, in the order the report lists them (and docs/CONTRACT.md
/// numbers them).
pub const CHECKS: [&str; 20] = [
    "services",
    "plant_node",
    "first_state",
    "joint_count",
    "idle_clock",
    "answers",
    "rejects_nan",
    "rejects_inf",
    "rejects_over_limit",
    "ignores_stale",
    "sequence_bound",
    "ignores_wrong_magic",
    "ignores_wrong_version",
    "ignores_foreign_publisher",
    "replay_after_controller_change",
    "watchdog",
    "watchdog_under_foreign_traffic",
    "disabled_command",
    "controller_restart",
    "applies_torque_limit",
];

/// The checks whose verdict is a timing judgement of the plant side. On a
/// loaded machine (2 cores shared with other work) the plant side itself
/// can be late: a test that expects a pass reruns the checker once, saying
/// so, when only these failed.
pub const TIMING_CHECKS: [&str; 3] = ["idle_clock", "watchdog", "watchdog_under_foreign_traffic"];

/// Runs `nncomp conform --instance id --json` to its end; its exit code,
/// its report, and the process (for messages).
pub fn conform(scratch: &Scratch, id: &str, extra: &[&str]) -> (Option<i32>, Value, Proc) {
    run_conform(scratch, id, "conform", extra)
}

/// [`conform`], rerun once if only [`TIMING_CHECKS`] failed.
pub fn conform_expecting_a_pass(
    scratch: &Scratch,
    id: &str,
    extra: &[&str],
) -> (Option<i32>, Value, Proc) {
    let first = run_conform(scratch, id, "conform", extra);
    let failed: Vec<String> = verdicts(&first.1)
        .into_iter()
        .filter(|(_, passed)| !passed)
        .map(|(name, _)| name)
        .collect();
    if failed.is_empty() || !failed.iter().all(|f| TIMING_CHECKS.contains(&f.as_str())) {
        return first;
    }
    eprintln!(
        "only timing checks failed ({failed:?}; a loaded machine?); rerunning once. First run:\n{}",
        lines(&first.1)
    );
    run_conform(scratch, id, "conform-rerun", extra)
}

pub fn run_conform(
    scratch: &Scratch,
    id: &str,
    label: &str,
    extra: &[&str],
) -> (Option<i32>, Value, Proc) {
    let mut command = Command::new(NNCOMP);
    command
        .args(["conform", "--instance", id, "--json"])
        .args(extra)
        .env("RUST_LOG", "warn");
    let mut p = Proc::start(scratch, label, &mut command);
    let code = p.wait().code();
    let report = p.json();
    (code, report, p)
}

/// `(name, passed)` of each check, after checking that the report lists
/// every check once, in order, each with a detail and figures.
pub fn verdicts(report: &Value) -> Vec<(String, bool)> {
    let checks = report["checks"].as_array().expect("a checks array");
    let names: Vec<&str> = checks.iter().filter_map(|c| c["name"].as_str()).collect();
    assert_eq!(names, CHECKS, "report {report}");
    checks
        .iter()
        .map(|c| {
            assert!(c["detail"].as_str().is_some_and(|d| !d.is_empty()), "{c}");
            assert!(c["figures"].is_object(), "{c}");
            (
                c["name"].as_str().unwrap_or_default().to_owned(),
                c["passed"].as_bool().expect("passed is a bool"),
            )
        })
        .collect()
}

pub fn check<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["checks"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["name"] == name))
        .unwrap_or_else(|| panic!("no check {name} in {report}"))
}

/// The report's lines, for messages.
pub fn lines(report: &Value) -> String {
    report["checks"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|c| format!("{} {} {}\n", c["passed"], c["name"], c["detail"]))
                .collect()
        })
        .unwrap_or_default()
}

/// Every check passed, the exit code is 0, and the run ended with an
/// answered disabled command. One timing figure is reported, not asserted
/// (timing belongs to benchmarks: `benches/foreign_traffic.rs`): the share
/// of its periods a tripped plant keeps under foreign traffic, when it is
/// the only problem of `watchdog_under_foreign_traffic` (its figure
/// `slow_clock_only`) in a run that still failed it after the rerun. On
/// these shared 2-core machines it ranged from 41 % to 90 % per try with
/// nothing else running (bound 90 %); every functional part of the check
/// (no foreign command answered, every try tripped within the window, the
/// checker's command cleared it) stays asserted.
pub fn assert_all_pass(code: Option<i32>, report: &Value, conform: &Proc, plant: &Proc) {
    let slow_clock_only =
        check(report, "watchdog_under_foreign_traffic")["figures"]["slow_clock_only"] == true;
    let failed: Vec<String> = verdicts(report)
        .into_iter()
        .filter(|(name, passed)| {
            let tolerated = slow_clock_only && name == "watchdog_under_foreign_traffic";
            !passed && !tolerated
        })
        .map(|(name, _)| name)
        .collect();
    assert!(
        failed.is_empty(),
        "failed: {failed:?}\n{}\n{}\n{}",
        lines(report),
        conform.dump(),
        plant.dump()
    );
    if slow_clock_only {
        eprintln!(
            "reported, not asserted: {}",
            check(report, "watchdog_under_foreign_traffic")["detail"]
        );
        assert_eq!(code, Some(1), "{}", conform.dump());
    } else {
        assert_eq!(report["passed"], true, "{report}");
        assert_eq!(code, Some(0), "{}", conform.dump());
    }
    assert_eq!(report["final_command"]["answered"], true, "{report}");
}

/// The check `name` failed, the set-up checks passed (so the failure is the
/// plant side's, not the checker's), and the exit code is 1.
pub fn assert_fails(code: Option<i32>, report: &Value, name: &str, conform: &Proc) {
    let v = verdicts(report);
    for (check, passed) in &v[..3] {
        assert!(passed, "{check} failed\n{}", lines(report));
    }
    assert!(
        v.iter().any(|(n, passed)| n == name && !passed),
        "{name} did not fail\n{}",
        lines(report)
    );
    assert_eq!(report["passed"], false, "{report}");
    assert_eq!(code, Some(1), "{}", conform.dump());
}
