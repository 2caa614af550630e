//! Lockstep throughput of the two processes (simulated seconds per wall
//! second) and the round trip state -> command -> state, against the same
//! experiment in one process. Prints numbers; asserts nothing.
//!
//! The second part times the user's whole command, `nncomp run --lockstep`
//! (the launcher, both daemons' start-up and tear-down), for a short and a
//! long run and an almost empty one, interleaved, so that the fixed cost and
//! the cost per cycle can be told apart.
//!
//! `cargo bench --bench two_process`

use std::process::{Command, Stdio};
use std::time::Instant;

use nncomp::experiment::Config;

const RUNS: usize = 5;
const DURATION_S: f64 = 20.0;
/// The whole-command durations: almost nothing (the fixed cost), the
/// paper's 12 s, and a long run.
const WHOLE_COMMAND_S: [f64; 3] = [0.01, 12.0, 120.0];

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

    whole_command();
}

/// `nncomp run --lockstep --duration D` timed from spawn to exit, the
/// durations interleaved round by round.
fn whole_command() {
    let mut wall_s: Vec<Vec<f64>> = vec![Vec::new(); WHOLE_COMMAND_S.len()];
    for round in 0..RUNS {
        for (k, duration) in WHOLE_COMMAND_S.iter().enumerate() {
            let instance = format!("bench-whole-{}-{round}-{k}", std::process::id());
            let t = Instant::now();
            let status = Command::new(env!("CARGO_BIN_EXE_nncomp"))
                .args(["run", "--lockstep", "--instance", &instance])
                .args(["--duration", &duration.to_string()])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .expect("nncomp run starts");
            assert!(status.success(), "nncomp run --lockstep failed: {status}");
            wall_s[k].push(t.elapsed().as_secs_f64());
        }
    }
    let medians: Vec<f64> = wall_s.into_iter().map(median).collect();
    let fixed = medians[0];
    println!("nncomp run --lockstep, whole command, {RUNS} interleaved rounds, medians:");
    for (duration, wall) in WHOLE_COMMAND_S.iter().zip(&medians).skip(1) {
        println!(
            "  {duration:>5} s simulated: {:.1} ms, {:.0}x real time; without the fixed cost {:.2} us per cycle",
            wall * 1e3,
            duration / wall,
            (wall - fixed) * 1e3 / duration
        );
    }
    println!(
        "  fixed cost (a {} s run: spawn, start-up, tear-down): {:.1} ms",
        WHOLE_COMMAND_S[0],
        fixed * 1e3
    );
}
