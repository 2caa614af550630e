//! What watching costs the loop: `nncomp run` in real time (the README's
//! main command, 12 s) alone, with `--mcap` (a recorder process draining
//! all four streams every millisecond) and with `nncomp watch` attached in
//! a tmux terminal (when tmux is installed), interleaved round by round.
//! Prints the controller's own timing (medians over the rounds of its
//! whole-run p50/p99) and what the recorder wrote and missed. Asserts
//! nothing.
//!
//! `cargo bench --bench monitor_cost`

use std::process::{Command, Stdio};

use serde_json::Value;

const ROUNDS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[derive(Clone, Copy, PartialEq)]
enum Beside {
    Nothing,
    Recorder,
    Watch,
}

fn run(beside: Beside, round: usize) -> Value {
    let dir = std::env::temp_dir().join(format!("nncomp-monitor-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let instance = format!("bench-mon-{}-{round}-{}", std::process::id(), beside as u8);
    let socket = format!("nncomp-{instance}");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nncomp"));
    cmd.args(["run", "--json", "--instance", &instance]);
    match beside {
        Beside::Nothing => {}
        Beside::Recorder => {
            cmd.arg("--mcap").arg(dir.join("run.mcap"));
        }
        Beside::Watch => {
            let watch = format!(
                "{} watch --instance {instance}",
                env!("CARGO_BIN_EXE_nncomp")
            );
            let ok = Command::new("tmux")
                .args([
                    "-L",
                    &socket,
                    "new-session",
                    "-d",
                    "-x",
                    "120",
                    "-y",
                    "30",
                    &watch,
                ])
                .status()
                .is_ok_and(|s| s.success());
            assert!(ok, "tmux starts the view");
        }
    }
    let out = cmd.stderr(Stdio::null()).output().expect("nncomp run");
    if beside == Beside::Watch {
        let _ = Command::new("tmux")
            .args(["-L", &socket, "kill-server"])
            .status();
    }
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
    let tmux = Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    let columns: Vec<(Beside, &str)> = [
        (Beside::Nothing, "alone"),
        (Beside::Recorder, "with --mcap"),
        (Beside::Watch, "with watch"),
    ]
    .into_iter()
    .filter(|(b, _)| tmux || *b != Beside::Watch)
    .collect();
    let cols = columns.len();
    let mut table: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); cols]; quantities.len() * 2 + 1];
    let mut missed_samples = Vec::new();
    let mut written = Vec::new();
    for round in 0..ROUNDS {
        for (col, (beside, _)) in columns.iter().enumerate() {
            let v = run(*beside, round);
            for (k, (_, key)) in quantities.iter().enumerate() {
                let t = &v["timing"][key];
                table[2 * k][col].push(t["p50"].as_f64().unwrap_or(f64::NAN));
                table[2 * k + 1][col].push(t["p99"].as_f64().unwrap_or(f64::NAN));
            }
            table[2 * quantities.len()][col]
                .push(v["timing"]["deadline_misses"].as_f64().unwrap_or(f64::NAN));
            if *beside == Beside::Recorder {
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
    print!("{:<22}", "us: median (range)");
    for (_, name) in &columns {
        print!(" {name:>24}");
    }
    println!();
    let mut names: Vec<String> = quantities
        .iter()
        .flat_map(|(n, _)| [format!("{n} p50"), format!("{n} p99")])
        .collect();
    names.push("deadline misses".into());
    for (name, row) in names.iter().zip(&table) {
        print!("{name:<22}");
        for col in row {
            let lo = col.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            print!(" {:>8.1} ({lo:.1}-{hi:.1})", median(col.clone()));
        }
        println!();
    }
    if !tmux {
        println!("(tmux not installed: no column with the watch)");
    }
    println!("recorder: telemetry samples written per run {written:?}, sequence gaps per run {missed_samples:?}");
}
