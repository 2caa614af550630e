//! Finding and joining a run, with real processes: `nncomp list` finds a
//! running `nncomp run --instance x` with the pids its summary reports, and
//! a recorder that joins late starts with the telemetry's history (the
//! last 1000 samples, `transport::TELEMETRY_HISTORY`).

mod support;

use std::time::Duration;

use nncomp::rt::clock::monotonic_ns;
use nncomp::transport::{MonitorPorts, TELEMETRY_HISTORY};

use serde_json::Value;
use support::{instance, shared, u64_of, wait_for, Proc, Scratch, NNCOMP};

/// `nncomp list --json`, parsed; the entry of `name`, if listed.
fn listed(scratch: &Scratch, name: &str) -> Option<Value> {
    let out = std::process::Command::new(NNCOMP)
        .args(["list", "--json"])
        .output()
        .expect("nncomp list");
    assert!(out.status.success(), "{out:?}");
    let _ = scratch;
    let all: Value = serde_json::from_slice(&out.stdout).expect("a JSON array");
    all.as_array()?
        .iter()
        .find(|e| e["instance"] == name)
        .cloned()
}

/// The pid of the alive node of `role` in a listed entry.
fn pid_of(entry: &Value, role: &str) -> Option<u64> {
    entry["nodes"]
        .as_array()?
        .iter()
        .find(|n| n["role"] == role && n["alive"] == true)
        .and_then(|n| n["pid"].as_u64())
}

#[test]
fn nncomp_list_finds_a_named_run_and_a_late_recorder_gets_the_history() {
    let _ipc = shared();
    let name = instance("listed");
    let scratch = Scratch::new(&name);
    // A real-time run until stopped (1 kHz: a monitor's buffer of 1000 holds
    // the history and what follows for a second; in lockstep the live
    // samples would overwrite the history before a monitor drained it). Its
    // controller tolerates 100 s without a state, so that stopping the plant
    // freezes the run without losing it.
    let config = scratch.write(
        "wait.toml",
        "[controller]\nlost_after_cycles = 100000\non_plant_lost = \"wait\"\n",
    );
    let mut run = Proc::spawn(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--instance",
            &name,
            "--realtime",
            "--duration",
            "inf",
            "--config",
            &config,
            "--json",
        ],
    );
    let mut entry = None;
    wait_for("nncomp list to show the run's plant and controller", || {
        run.assert_running("it was started");
        entry = listed(&scratch, &name)
            .filter(|e| pid_of(e, "plant").is_some() && pid_of(e, "controller").is_some());
        entry.is_some()
    });
    let entry = entry.expect("listed");
    let plant_pid = pid_of(&entry, "plant").expect("plant pid");
    let controller_pid = pid_of(&entry, "controller").expect("controller pid");

    // Let the pair run well past one second of simulated time, then freeze
    // it: with the plant stopped the controller waits, its telemetry
    // publisher alive and silent.
    std::thread::sleep(Duration::from_millis(1500));
    let plant = i32::try_from(plant_pid).expect("a pid");
    // SAFETY: signals a process of this test (the run's plant).
    unsafe { libc::kill(plant, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(200));

    // Two late monitors join the frozen run: this test's own, which sees
    // each sample's publication stamp, and `nncomp record`. Then the run
    // goes on (iceoryx2 delivers a late subscriber's history with the
    // publisher's next sample) and is stopped a moment later.
    let monitor = MonitorPorts::open(&name).expect("a monitor");
    let joined_ns = monotonic_ns();
    let csv = scratch.path("late.csv");
    let mut recorder = support::start_recorder(&scratch, &name, &csv);
    // SAFETY: as above.
    unsafe { libc::kill(plant, libc::SIGCONT) };
    let mut seen = Vec::new();
    let until = std::time::Instant::now() + Duration::from_millis(300);
    while std::time::Instant::now() < until {
        while let Some(t) = monitor.receive().expect("receive") {
            seen.push((t.time_s, t.stamp_ns));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    run.signal(libc::SIGTERM);
    run.wait_for_code(0);
    recorder.wait_for_code(0);

    let summary = run.json();
    assert_eq!(u64_of(&summary, "plant_pid"), plant_pid, "{summary}");
    assert_eq!(
        u64_of(&summary, "controller_pid"),
        controller_pid,
        "{summary}"
    );

    // The history: the last second published before the monitor joined.
    let history: Vec<f64> = seen
        .iter()
        .filter(|(_, stamp)| *stamp < joined_ns)
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(
        history.len(),
        TELEMETRY_HISTORY,
        "{} samples seen",
        seen.len()
    );
    assert!(
        history[0] > 0.0,
        "the run had gone on before: {}",
        history[0]
    );
    // In time order and spanning at least a second (in real time a late
    // cycle can skip a sample time; none is repeated or out of order).
    assert!(
        history.windows(2).all(|w| w[1] > w[0]),
        "in time order: {history:?}"
    );
    assert!(
        history[TELEMETRY_HISTORY - 1] - history[0] >= 0.999 - 1e-9,
        "{} to {}",
        history[0],
        history[TELEMETRY_HISTORY - 1]
    );
    assert!(seen.len() > history.len(), "and the live samples after it");
    // `nncomp record` got the same history: its first row is the first
    // sample of the history.
    let rows = nncomp::report::read_csv(&csv).expect("the CSV reads back");
    assert!(
        rows.len() > TELEMETRY_HISTORY,
        "{} rows\n{}",
        rows.len(),
        recorder.dump()
    );
    assert_eq!(rows[0].t, history[0], "{}", recorder.dump());
}
