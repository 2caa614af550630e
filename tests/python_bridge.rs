//! The wire contract (docs/CONTRACT.md) is enough to write a plant in
//! another language: examples/python_bridge.py, written from the contract
//! with the official iceoryx2 Python bindings, stands in for `nncomp-plant`
//! and the real `nncomp-controller` runs against it in lockstep.
//!
//! Needs `python3` with `iceoryx2` 0.10.0 (`pip install iceoryx2==0.10.0`).
//! Without it these tests fail, unless `NNCOMP_SKIP_PYTHON_BRIDGE=1` is set,
//! in which case they print that they were skipped.

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::Value;

/// The Python package version the contract was checked against.
const ICEORYX2_PY_VERSION: &str = "0.10.0";
/// Far beyond what a run takes (well under a second); only a hang hits it.
const GENEROUS: Duration = Duration::from_secs(120);
/// Safety net passed to the bridge, in s: it stops by itself even if this
/// test process is killed before its guards run.
const BRIDGE_SELF_TIMEOUT_S: &str = "600";
/// Cycles of a 0.2 s run at the presets' 1 ms sample period.
const CYCLES: u64 = 200;

/// Whether the Python side is available; panics with what to install when
/// it is not, unless `NNCOMP_SKIP_PYTHON_BRIDGE=1`.
fn python_ready(test: &str) -> bool {
    if std::env::var("NNCOMP_SKIP_PYTHON_BRIDGE").as_deref() == Ok("1") {
        eprintln!("{test}: skipped (NNCOMP_SKIP_PYTHON_BRIDGE=1)");
        return false;
    }
    let probe = Command::new("python3")
        .args([
            "-c",
            "import iceoryx2, importlib.metadata as m; print(m.version('iceoryx2'))",
        ])
        .output();
    let problem = match probe {
        Err(e) => format!("cannot run python3: {e}"),
        Ok(out) if !out.status.success() => format!(
            "`python3 -c \"import iceoryx2\"` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Ok(out) => {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_owned();
            if version == ICEORYX2_PY_VERSION {
                return true;
            }
            format!("python3 has iceoryx2 {version}, the contract is checked against {ICEORYX2_PY_VERSION}")
        }
    };
    panic!(
        "{test}: {problem}. Run `python3 -m pip install iceoryx2=={ICEORYX2_PY_VERSION}` \
         (or set NNCOMP_SKIP_PYTHON_BRIDGE=1 to skip this test)"
    );
}

/// A unique instance name, one path segment of at most 64 characters.
fn instance(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("pybridge-{tag}-{}-{nanos}", std::process::id())
}

/// A child process that is killed and reaped if the test ends early.
struct Guard {
    name: &'static str,
    child: Option<Child>,
    stdout: Option<JoinHandle<String>>,
}

impl Guard {
    fn spawn(name: &'static str, command: &mut Command) -> (Self, ChildStderr) {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        let mut out = child.stdout.take().expect("stdout is piped");
        let stderr = child.stderr.take().expect("stderr is piped");
        let stdout = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = out.read_to_string(&mut text);
            text
        });
        (
            Self {
                name,
                child: Some(child),
                stdout: Some(stdout),
            },
            stderr,
        )
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits for the exit (killing after `timeout`); returns the status and
    /// everything it wrote on stdout.
    fn finish(&mut self, timeout: Duration) -> (ExitStatus, String) {
        let mut child = self.child.take().expect("finished once");
        let until = Instant::now() + timeout;
        let status = loop {
            match child.try_wait() {
                Ok(Some(status)) => break status,
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                _ => {
                    eprintln!("{}: no exit within {timeout:?}, killing it", self.name);
                    let _ = child.kill();
                    break child.wait().expect("child can be reaped");
                }
            }
        };
        let stdout = self
            .stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        (status, stdout)
    }

    fn terminate(&self) {
        if let Some(child) = &self.child {
            // SAFETY: kill(2) on our own child, which has not been reaped
            // (`child` is still held, so its pid cannot have been reused).
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Collects a child's stderr lines and passes each one on to a channel.
fn stderr_lines(stderr: ChildStderr) -> Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits for a stderr line containing `needle`; the lines seen on the way
/// are appended to `log`.
fn wait_for_line(lines: &Receiver<String>, needle: &str, log: &mut Vec<String>) -> bool {
    let until = Instant::now() + GENEROUS;
    while let Some(left) = until.checked_duration_since(Instant::now()) {
        match lines.recv_timeout(left) {
            Ok(line) => {
                let hit = line.contains(needle);
                log.push(line);
                if hit {
                    return true;
                }
            }
            Err(_) => return false,
        }
    }
    false
}

fn drain(lines: &Receiver<String>, log: &mut Vec<String>) -> String {
    log.extend(lines.try_iter());
    log.join("\n")
}

fn bridge(instance: &str, extra: &[&str]) -> (Guard, Receiver<String>) {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/python_bridge.py");
    let mut command = Command::new("python3");
    command
        .arg(script)
        .args(["--instance", instance, "--timeout", BRIDGE_SELF_TIMEOUT_S])
        .args(extra);
    let (guard, stderr) = Guard::spawn("python_bridge.py", &mut command);
    (guard, stderr_lines(stderr))
}

fn controller(instance: &str) -> (Guard, Receiver<String>) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_nncomp-controller"));
    command
        .args(["--instance", instance])
        .args(["--lockstep", "--duration", "0.2", "--json"])
        .args(["--preset", "tuned-case1"])
        .env("RUST_LOG", "warn");
    let (guard, stderr) = Guard::spawn("nncomp-controller", &mut command);
    (guard, stderr_lines(stderr))
}

fn last_json(stdout: &str, who: &str, log: &str) -> Value {
    stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!("{who} printed no JSON summary; stdout:\n{stdout}\nstderr:\n{log}")
        })
}

fn count(summary: &Value, key: &str) -> u64 {
    summary[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no integer `{key}` in {summary}"))
}

/// Starts the bridge, waits until it has published its first state (a
/// lockstep controller gives up on its first state after
/// `lockstep_timeout_s`, and starting Python can be slow on a busy machine),
/// then runs the controller to its end, checks its summary and returns it.
fn run_controller_against_bridge(
    instance: &str,
    bridge_args: &[&str],
) -> (Guard, Receiver<String>, Vec<String>, Value) {
    let (bridge, bridge_err) = bridge(instance, bridge_args);
    let mut bridge_log = Vec::new();
    assert!(
        wait_for_line(&bridge_err, "python_bridge: ready", &mut bridge_log),
        "the bridge (pid {}) never became ready; stderr:\n{}",
        bridge.pid(),
        drain(&bridge_err, &mut bridge_log)
    );

    let (mut ctl, ctl_err) = controller(instance);
    let (status, stdout) = ctl.finish(GENEROUS);
    let mut ctl_log = Vec::new();
    let ctl_log = drain(&ctl_err, &mut ctl_log);
    let summary = last_json(&stdout, "nncomp-controller", &ctl_log);
    assert!(
        status.success(),
        "nncomp-controller {status}; summary {summary}\nstderr:\n{ctl_log}"
    );
    assert_eq!(
        summary["error"],
        Value::Null,
        "controller error; stderr:\n{ctl_log}"
    );
    assert_eq!(count(&summary, "cycles"), CYCLES, "summary {summary}");
    assert_eq!(count(&summary, "states_stale"), 0, "summary {summary}");
    assert_eq!(count(&summary, "plant_lost_events"), 0, "summary {summary}");
    (bridge, bridge_err, bridge_log, summary)
}

/// Checks the numbering: a controller's commands are one apart, starting
/// above 0 (at its start time on CLOCK_MONOTONIC, in ns).
fn assert_consecutive(counts: &Value, commands: u64) {
    let first = count(counts, "first_sequence");
    let last = count(counts, "last_sequence");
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
    let (mut bridge, bridge_err, mut bridge_log, summary) =
        run_controller_against_bridge(&id, &["--commands", "200"]);
    let (status, stdout) = bridge.finish(GENEROUS);
    let log = drain(&bridge_err, &mut bridge_log);
    let counts = last_json(&stdout, "python_bridge.py", &log);
    assert!(
        status.success(),
        "python_bridge.py {status}\nstderr:\n{log}"
    );
    assert_eq!(count(&counts, "commands_received"), CYCLES, "{counts}");
    assert_eq!(count(&counts, "commands_valid"), CYCLES, "{counts}");
    assert_eq!(count(&counts, "commands_applied"), CYCLES, "{counts}");
    assert_eq!(count(&counts, "commands_disabled"), 0, "{counts}");
    assert_consecutive(&counts, CYCLES);
    assert_eq!(count(&summary, "commands_refused"), 0, "summary {summary}");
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
    let (mut bridge, bridge_err, mut bridge_log, summary) =
        run_controller_against_bridge(&id, &["--commands", "200", "--torque-limit", "50"]);
    let (status, stdout) = bridge.finish(GENEROUS);
    let log = drain(&bridge_err, &mut bridge_log);
    let counts = last_json(&stdout, "python_bridge.py", &log);
    assert!(
        status.success(),
        "python_bridge.py {status}\nstderr:\n{log}"
    );
    let applied = count(&counts, "commands_applied");
    let refused = count(&counts, "commands_rejected_limit");
    assert_eq!(count(&counts, "commands_received"), CYCLES, "{counts}");
    assert_eq!(applied + refused, CYCLES, "{counts}");
    assert!(applied > 0 && refused > 0, "{counts}");
    let seen = count(&summary, "commands_refused");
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
    let (mut bridge, bridge_err, mut bridge_log, _) = run_controller_against_bridge(&id, &[]);
    assert!(
        wait_for_line(&bridge_err, " disabled: safe torque", &mut bridge_log),
        "the bridge never reported the final disabled command; stderr:\n{}",
        drain(&bridge_err, &mut bridge_log)
    );
    bridge.terminate();
    let (status, stdout) = bridge.finish(GENEROUS);
    let log = drain(&bridge_err, &mut bridge_log);
    let counts = last_json(&stdout, "python_bridge.py", &log);
    assert!(
        status.success(),
        "python_bridge.py {status} after SIGTERM\nstderr:\n{log}"
    );
    assert_eq!(count(&counts, "commands_received"), CYCLES + 1, "{counts}");
    assert_eq!(count(&counts, "commands_valid"), CYCLES + 1, "{counts}");
    assert_eq!(count(&counts, "commands_applied"), CYCLES, "{counts}");
    assert_eq!(count(&counts, "commands_disabled"), 1, "{counts}");
    assert_consecutive(&counts, CYCLES + 1);
}
