//! Lockstep throughput of the two processes (simulated seconds per wall
//! second) and the round trip state -> command -> state, against the same
//! experiment in one process. Prints numbers; asserts nothing.
//!
//! `cargo bench --bench two_process`

use std::process::{Command, Stdio};
use std::time::Instant;

use nncomp::experiment::Config;

const RUNS: usize = 5;
const DURATION_S: f64 = 20.0;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // In one process: the whole sampled-data loop, no transport.
    let mut config = Config::preset("tuned-case1").expect("preset");
    config.run.duration_s = DURATION_S;
    let cycles = (DURATION_S / config.run.sample_period_s).round();
    let mut in_process_us = Vec::new();
    for _ in 0..RUNS {
        let t = Instant::now();
        nncomp::sim::simulate(&config, "tuned-case1", 0.0, false).expect("sim");
        in_process_us.push(t.elapsed().as_secs_f64() * 1e6 / cycles);
    }

    // Two processes in lockstep over iceoryx2.
    let mut speed = Vec::new();
    let mut cycle_us = Vec::new();
    let mut rt_p50 = Vec::new();
    let mut rt_p99 = Vec::new();
    for i in 0..RUNS {
        let instance = format!("bench-{}-{i}", std::process::id());
        let mut plant = Command::new(env!("CARGO_BIN_EXE_nncomp-plant"))
            .args(["--instance", &instance, "--no-watchdog", "--json"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("plant starts");
        let t = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_nncomp-controller"))
            .args(["--instance", &instance, "--lockstep", "--json"])
            .args(["--duration", &DURATION_S.to_string()])
            .stderr(Stdio::null())
            .output()
            .expect("controller runs");
        let wall = t.elapsed().as_secs_f64();
        // SAFETY: our own child, not yet reaped.
        unsafe { libc::kill(plant.id() as libc::pid_t, libc::SIGTERM) };
        let _ = plant.wait();
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("controller JSON");
        assert_eq!(v["cycles"].as_f64(), Some(cycles), "run incomplete: {v}");
        // Wall time includes start-up (node creation, service opening).
        speed.push(DURATION_S / wall);
        cycle_us.push(wall * 1e6 / cycles);
        rt_p50.push(
            v["timing"]["round_trip_us"]["p50"]
                .as_f64()
                .unwrap_or(f64::NAN),
        );
        rt_p99.push(
            v["timing"]["round_trip_us"]["p99"]
                .as_f64()
                .unwrap_or(f64::NAN),
        );
    }

    let in_process = median(in_process_us);
    let cycle = median(cycle_us);
    println!("lockstep, {RUNS} runs of {DURATION_S} s simulated (tuned-case1), medians:");
    println!(
        "  two processes: {:.0}x real time ({:.2} us per cycle, start-up included)",
        median(speed),
        cycle
    );
    println!(
        "  round trip command -> state (controller's view): p50 {:.2} us, p99 {:.2} us",
        median(rt_p50),
        median(rt_p99)
    );
    println!(
        "  one process (nncomp sim): {in_process:.2} us per cycle ({:.0}x real time)",
        1000.0 / in_process
    );
    println!(
        "  ratio two-process cycle / in-process cycle: {:.2}",
        cycle / in_process
    );
}
