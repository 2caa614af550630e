//! Logs that read well where they are read (issue 23): with stderr not a
//! terminal (a file here, as under a log collector, journald or `grep`),
//! no program writes an escape character (0x1b) to it, in either log
//! format; `--log-format json` gives one JSON object per line.

mod support;

use serde_json::Value;
use support::{instance, run_ok, shared, Proc, Scratch, CONTROLLER, NNCOMP, PLANT};

const ESC: char = '\u{1b}';

/// `p`'s stderr has log lines (`needle`) and no escape character.
fn assert_plain(p: &Proc, what: &str, needle: &str) -> String {
    let err = p.stderr();
    assert!(
        err.contains(needle),
        "{what}: no `{needle}` in its stderr:\n{err}"
    );
    assert!(
        !err.contains(ESC),
        "{what} wrote an escape character to a non-terminal stderr:\n{}",
        err.escape_debug()
    );
    err
}

#[test]
fn nncomp_run_and_its_daemons_log_without_colour_to_a_file() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("plain"));
    // The daemons' stderr is `nncomp run`'s: their INFO lines, which
    // carried `\x1b[2m...\x1b[32m INFO` before.
    let run = run_ok(
        &scratch,
        "run",
        NNCOMP,
        &["run", "--lockstep", "--duration", "0.3", "--json"],
    );
    assert_plain(&run, "nncomp run", "controller running");
    assert_plain(&run, "nncomp-plant under nncomp run", "plant running");
}

#[test]
fn the_daemons_log_json_lines_without_escapes() {
    let _ipc = shared();
    let name = instance("json");
    let scratch = Scratch::new(&name);
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            &name,
            "--clock",
            "follow",
            "--log-format",
            "json",
        ],
    );
    let controller = run_ok(
        &scratch,
        "controller",
        CONTROLLER,
        &[
            "--instance",
            &name,
            "--lockstep",
            "--duration",
            "0.3",
            "--log-format",
            "json",
        ],
    );
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    for (p, what, needle) in [
        (&controller, "nncomp-controller", "controller running"),
        (&plant, "nncomp-plant", "plant running"),
    ] {
        let err = assert_plain(p, what, needle);
        for line in err.lines().filter(|l| l.starts_with('{')) {
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{what}: not one JSON object ({e}): {line}"));
            assert!(v.get("level").is_some(), "{what}: {line}");
        }
    }
}

#[test]
fn refusals_warnings_and_a_sweep_s_progress_are_plain_too() {
    let scratch = Scratch::new(&instance("refusal"));
    let bad = scratch.write("far.toml", "[trajectory]\noffset_m = 1.5\n");
    let name = instance("refused");
    let mut sim = Proc::spawn(&scratch, "sim", NNCOMP, &["sim", "--config", &bad]);
    sim.wait();
    assert_plain(&sim, "nncomp sim, refused", "trajectory.offset_m");
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &["--instance", &name, "--lockstep", "--config", &bad],
    );
    controller.wait();
    assert_plain(
        &controller,
        "nncomp-controller, refused",
        "trajectory.offset_m",
    );
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            &name,
            "--config",
            &scratch.write("p.toml", "[plant]\ntorque_limit_nm = -1.0\n"),
        ],
    );
    plant.wait();
    assert_plain(&plant, "nncomp-plant, refused", "plant.torque_limit_nm");
    let grid = scratch.write(
        "grid.toml",
        "[set]\nrun.duration_s = 0.05\n[grid]\n\"trajectory.frequency_hz\" = [0.1, 0.25]\n",
    );
    let out = scratch.path("grid.jsonl");
    let sweep = run_ok(
        &scratch,
        "sweep",
        NNCOMP,
        &["sweep", &grid, "--out", out.to_str().unwrap()],
    );
    assert!(
        !sweep.stderr().contains(ESC),
        "{}",
        sweep.stderr().escape_debug()
    );
}

#[test]
fn colour_is_for_text_on_a_terminal_only() {
    use nncomp_core::cli::{log_colour, LogFormat};
    assert!(log_colour(LogFormat::Text, true));
    assert!(!log_colour(LogFormat::Text, false));
    assert!(!log_colour(LogFormat::Json, true));
    assert!(!log_colour(LogFormat::Json, false));
}
