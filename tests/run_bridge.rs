//! `nncomp run --bridge COMMAND` (issue 21, item 2): the experiment on a
//! bridge of the user's, started in place of `nncomp-plant` with the
//! instance and the configuration appended, and stopped at the end. Here
//! the bridge is `nncomp-plant` itself run as a foreign command (a lockstep
//! run then equals `nncomp sim` to the last bit), one that exits at once,
//! and one that never publishes. Real processes, own instances, no timing
//! asserts.

mod support;

use support::*;

#[test]
fn a_bridge_command_runs_the_experiment_in_place_of_nncomp_plant() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("bridge-cmd"));
    let args = ["--preset", "tuned-case1", "--duration", "2", "--from", "1"];
    let expected = sim(&scratch, "sim", &args);
    // Its own options first; the launcher appends --instance, --preset.
    let bridge = format!("{PLANT} --no-watchdog --clock follow");
    let mut run_args = vec!["run", "--lockstep", "--json", "--bridge", &bridge];
    run_args.extend_from_slice(&args);
    let run = run_ok(&scratch, "run", NNCOMP, &run_args);
    assert_same_tracking(&expected, &run.json_line(), "nncomp run --bridge");
    let summary = run.json();
    // nncomp-plant prints its summary without --json too; it is merged.
    assert_eq!(u64_of(&summary, "cycles"), 2000, "{summary}");
}

#[test]
fn a_bridge_that_exits_before_its_first_state_is_named_with_its_status() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("bridge-dies"));
    let mut run = Proc::spawn(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--lockstep",
            "--duration",
            "1",
            "--bridge",
            "sh -c 'exit 3'",
        ],
    );
    run.wait_for_code(1);
    let err = run.stderr();
    assert!(
        err.contains("the bridge `sh -c 'exit 3'` exited with status 3 before it published"),
        "{err}"
    );
}

#[test]
fn a_silent_bridge_is_stopped_after_its_timeout_and_named() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("bridge-silent"));
    let mut run = Proc::spawn(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--lockstep",
            "--duration",
            "1",
            "--bridge",
            "sh -c 'exec sleep 30'",
            "--bridge-timeout",
            "0.5",
        ],
    );
    run.wait_for_code(1);
    let err = run.stderr();
    assert!(
        err.contains("the bridge `sh -c 'exec sleep 30'` published no joint state")
            && err.contains("within 0.5 s"),
        "{err}"
    );
    assert!(err.contains("killed by signal 15"), "stopped: {err}");
}
