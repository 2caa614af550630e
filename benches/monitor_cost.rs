//! What watching costs the loop: `nncomp run` in real time (the README's
//! main command, 12 s) alone, with `--mcap` (a recorder process draining
//! all four streams every millisecond) and with `nncomp watch` attached in
//! a tmux terminal (when tmux is installed), interleaved round by round.
//! Built with the `zenoh` feature it adds a relay (`nncomp relay`, at 100 Hz
//! and at full rate, a remote recorder connected over loopback) and prints
//! the relay's CPU time and payload bandwidth.
//! Prints the controller's own timing (medians over the rounds of its
//! whole-run p50/p99) and what the recorder wrote and missed. Asserts
//! nothing.
//!
//! `cargo bench --bench monitor_cost [--features zenoh]`

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};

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
    Relay100,
    RelayFull,
}

/// A relay and a remote recorder connected to it over loopback.
struct Relay {
    relay: Child,
    remote: Child,
}

impl Relay {
    fn start(instance: &str, rate: &str, dir: &std::path::Path) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut relay = Command::new(env!("CARGO_BIN_EXE_nncomp"))
            .args(["relay", "--zenoh", "--instance", instance, "--rate", rate])
            .args(["--endpoint", &endpoint])
            .stderr(Stdio::piped())
            .spawn()
            .expect("the relay starts");
        let mut err = BufReader::new(relay.stderr.take().unwrap());
        let mut line = String::new();
        while !line.starts_with("relaying") {
            line.clear();
            assert!(err.read_line(&mut line).unwrap() > 0, "the relay ended");
        }
        relay.stderr = Some(err.into_inner());
        let remote = Command::new(env!("CARGO_BIN_EXE_nncomp"))
            .args([
                "record",
                "--zenoh",
                "--endpoint",
                &endpoint,
                "--instance",
                instance,
            ])
            .arg("--csv")
            .arg(dir.join("remote.csv"))
            .args(["--idle-timeout", "1"])
            .stderr(Stdio::null())
            .spawn()
            .expect("the remote recorder starts");
        std::thread::sleep(std::time::Duration::from_millis(1000));
        Self { relay, remote }
    }

    /// Stops both; the relay's CPU time in s and its payload bytes.
    fn stop(mut self) -> (f64, f64) {
        let stat =
            std::fs::read_to_string(format!("/proc/{}/stat", self.relay.id())).unwrap_or_default();
        let fields: Vec<&str> = stat.rsplit(") ").next().unwrap_or("").split(' ').collect();
        let ticks: f64 = [11, 12]
            .iter()
            .map(|&i| {
                fields
                    .get(i)
                    .and_then(|f| f.parse::<f64>().ok())
                    .unwrap_or(0.0)
            })
            .sum();
        // SAFETY: kill(2) on our own children.
        unsafe {
            libc::kill(self.relay.id() as libc::pid_t, libc::SIGTERM);
            libc::kill(self.remote.id() as libc::pid_t, libc::SIGTERM);
        }
        let mut text = String::new();
        let _ = self.relay.stderr.take().unwrap().read_to_string(&mut text);
        let _ = self.relay.wait();
        let _ = self.remote.wait();
        let bytes = text
            .split(" bytes)")
            .next()
            .and_then(|t| t.rsplit('(').next())
            .and_then(|b| b.parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        // USER_HZ is 100 on Linux.
        (ticks / 100.0, bytes)
    }
}

fn run(beside: Beside, round: usize) -> (Value, Option<(f64, f64)>) {
    let dir = std::env::temp_dir().join(format!("nncomp-monitor-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let instance = format!("bench-mon-{}-{round}-{}", std::process::id(), beside as u8);
    let socket = format!("nncomp-{instance}");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nncomp"));
    cmd.args(["run", "--json", "--instance", &instance]);
    let relay = match beside {
        Beside::Relay100 => Some(Relay::start(&instance, "100", &dir)),
        Beside::RelayFull => Some(Relay::start(&instance, "full", &dir)),
        _ => None,
    };
    match beside {
        Beside::Nothing | Beside::Relay100 | Beside::RelayFull => {}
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
    let cost = relay.map(Relay::stop);
    assert!(out.status.success(), "nncomp run failed");
    let line = String::from_utf8_lossy(&out.stdout);
    let summary =
        serde_json::from_str(line.lines().last().expect("a JSON line")).expect("JSON summary");
    (summary, cost)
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
        (Beside::Relay100, "relay 100 Hz"),
        (Beside::RelayFull, "relay full"),
    ]
    .into_iter()
    .filter(|(b, _)| tmux || *b != Beside::Watch)
    .filter(|(b, _)| cfg!(feature = "zenoh") || !matches!(b, Beside::Relay100 | Beside::RelayFull))
    .collect();
    let mut relay_cost: Vec<(&str, f64, f64)> = Vec::new();
    let cols = columns.len();
    let mut table: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); cols]; quantities.len() * 2 + 1];
    let mut missed_samples = Vec::new();
    let mut written = Vec::new();
    for round in 0..ROUNDS {
        for (col, (beside, _)) in columns.iter().enumerate() {
            let (v, cost) = run(*beside, round);
            if let Some((cpu_s, bytes)) = cost {
                relay_cost.push((columns[col].1, cpu_s, bytes));
            }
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
    for (name, cpu_s, bytes) in &relay_cost {
        println!(
            "{name}: relay CPU {:.2} s of 12 s ({:.1}%), payload {:.1} kB/s",
            cpu_s,
            cpu_s / 12.0 * 100.0,
            bytes / 12.0 / 1e3
        );
    }
}
