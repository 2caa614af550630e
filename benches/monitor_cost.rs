//! What a recorder costs the loop: `nncomp run` in real time (the README's
//! main command, 12 s) with and without `--mcap` (a recorder process
//! draining all four streams every millisecond), interleaved round by
//! round. Prints the controller's own timing (medians over the rounds of
//! its whole-run p50/p99) and what the recorder wrote and missed. Asserts
//! nothing.
//!
//! `cargo bench --bench monitor_cost`

use std::process::{Command, Stdio};

use serde_json::Value;

const ROUNDS: usize = 4;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn run(recorded: bool, round: usize) -> Value {
    let dir = std::env::temp_dir().join(format!("nncomp-monitor-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nncomp"));
    cmd.args(["run", "--json", "--instance"]).arg(format!(
        "bench-mon-{}-{round}-{recorded}",
        std::process::id()
    ));
    if recorded {
        cmd.arg("--mcap").arg(dir.join("run.mcap"));
    }
    let out = cmd.stderr(Stdio::null()).output().expect("nncomp run");
    assert!(out.status.success(), "nncomp run failed");
    let line = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(line.lines().last().expect("a JSON line")).expect("JSON summary")
}

fn main() {
    let quantities = [
        ("execution", "execution_us"),
        ("wake lateness", "wake_lateness_us"),
        ("round trip", "round_trip_us"),
    ];
    let mut table: Vec<[Vec<f64>; 2]> = vec![Default::default(); quantities.len() * 2];
    let mut misses: [Vec<f64>; 2] = Default::default();
    let mut missed_samples = Vec::new();
    let mut written = Vec::new();
    for round in 0..ROUNDS {
        for (col, recorded) in [false, true].into_iter().enumerate() {
            let v = run(recorded, round);
            for (k, (_, key)) in quantities.iter().enumerate() {
                let t = &v["timing"][key];
                table[2 * k][col].push(t["p50"].as_f64().unwrap_or(f64::NAN));
                table[2 * k + 1][col].push(t["p99"].as_f64().unwrap_or(f64::NAN));
            }
            misses[col].push(v["deadline_misses"].as_f64().unwrap_or(f64::NAN));
            if recorded {
                let m = &v["recording"]["mcap"];
                let missed: u64 = ["joint_state", "torque_command", "telemetry"]
                    .iter()
                    .map(|s| m[s]["missed"].as_u64().unwrap_or(0))
                    .sum();
                missed_samples.push(missed);
                written.push(m["telemetry"]["written"].as_u64().unwrap_or(0));
            }
        }
    }
    println!("nncomp run (real time, 12 s), {ROUNDS} interleaved rounds, medians of the whole-run figures:");
    println!("{:<22} {:>12} {:>14}", "us", "no recorder", "with --mcap");
    for (k, (name, _)) in quantities.iter().enumerate() {
        for (j, p) in ["p50", "p99"].iter().enumerate() {
            let row = &table[2 * k + j];
            println!(
                "{:<22} {:>12.2} {:>14.2}",
                format!("{name} {p}"),
                median(row[0].clone()),
                median(row[1].clone())
            );
        }
    }
    println!(
        "{:<22} {:>12.0} {:>14.0}",
        "deadline misses",
        median(misses[0].clone()),
        median(misses[1].clone())
    );
    println!("recorder: telemetry samples written per run {written:?}, sequence gaps per run {missed_samples:?}");
}
