//! The controller's real-time loop against a plain absolute-deadline
//! sleeper, measured the same way, in the same run, with the same real-time
//! settings in force (SCHED_FIFO 80, mlockall, CPU 1, cpu_dma_latency 0).
//! Also cyclictest from rt-tests where it is installed. Prints the
//! distributions and the ratios; asserts nothing.
//!
//! `cargo bench --bench jitter` (as root, so that SCHED_FIFO is allowed).
//! `JITTER_SECONDS` sets the length of each measurement (default 20).

use std::process::Command;

use nncomp::rt::clock::{Clock, MonotonicClock};
use nncomp::rt::setup::{self, RealtimeConfig};
use nncomp::rt::stats::{DurationHistogram, Percentiles};

const PERIOD_NS: u64 = 1_000_000;

fn settings() -> RealtimeConfig {
    RealtimeConfig {
        mlockall: true,
        fifo_priority: 80,
        cpu_affinity: vec![1],
        cpu_dma_latency_zero: true,
        spin_margin_us: 0,
    }
}

/// A thread that does nothing but sleep to absolute 1 ms deadlines and
/// record how late it woke, under the same settings as the controller.
fn plain_sleeper(seconds: u64) -> Percentiles {
    std::thread::spawn(move || {
        let force = setup::apply(&settings());
        assert!(force.refused.is_empty(), "refused: {:?}", force.refused);
        let clock = MonotonicClock;
        let mut h = DurationHistogram::new();
        let mut deadline = clock.now_ns() + PERIOD_NS;
        for _ in 0..seconds * 1000 {
            clock.sleep_until_ns(deadline);
            h.record_ns(clock.now_ns().saturating_sub(deadline));
            deadline += PERIOD_NS;
        }
        h.percentiles()
    })
    .join()
    .expect("sleeper thread")
}

fn controller(seconds: u64) -> (Percentiles, Percentiles, u64) {
    let dir = std::env::temp_dir().join(format!("nncomp-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("rt.toml");
    std::fs::write(
        &config,
        "[controller.realtime]\nmlockall = true\nfifo_priority = 80\ncpu_affinity = [1]\ncpu_dma_latency_zero = true\n\
         [plant.realtime]\nmlockall = true\nfifo_priority = 79\ncpu_affinity = [0]\n",
    )
    .expect("config");
    let out = Command::new(env!("CARGO_BIN_EXE_nncomp"))
        .args([
            "run",
            "--realtime",
            "--json",
            "--duration",
            &seconds.to_string(),
        ])
        .arg("--config")
        .arg(&config)
        .output()
        .expect("nncomp run");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("run JSON");
    let t = &v["timing"];
    let p = |key: &str| serde_json::from_value::<Percentiles>(t[key].clone()).expect("percentiles");
    (
        p("wake_lateness_us"),
        p("execution_us"),
        t["deadline_misses"].as_u64().unwrap_or(0),
    )
}

fn cyclictest(seconds: u64) -> Option<String> {
    let out = Command::new("cyclictest")
        .args(["-m", "-p", "80", "-a", "1", "-i", "1000", "-q"])
        .args(["-l", &(seconds * 1000).to_string()])
        .output()
        .ok()?;
    Some(String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

fn row(name: &str, p: &Percentiles) {
    println!(
        "  {name:<26} {:>8.1} {:>8.1} {:>8.1} {:>9.1}",
        p.p50, p.p99, p.p999, p.max
    );
}

fn main() {
    let seconds: u64 = std::env::var("JITTER_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    // Interleaved, twice each, so that a noisy minute hits both.
    let s1 = plain_sleeper(seconds);
    let (c1, e1, m1) = controller(seconds);
    let s2 = plain_sleeper(seconds);
    let (c2, e2, m2) = controller(seconds);
    println!(
        "wake-up lateness, us ({seconds} s each, FIFO 80, mlockall, CPU 1, cpu_dma_latency 0):"
    );
    println!(
        "  {:<26} {:>8} {:>8} {:>8} {:>9}",
        "", "p50", "p99", "p99.9", "max"
    );
    row("plain sleeper, run 1", &s1);
    row("controller loop, run 1", &c1);
    row("plain sleeper, run 2", &s2);
    row("controller loop, run 2", &c2);
    println!("controller execution, us:");
    row("run 1", &e1);
    row("run 2", &e2);
    println!("deadline misses: {m1}, {m2}");
    for (k, (s, c)) in [(s1, c1), (s2, c2)].iter().enumerate() {
        println!(
            "ratio controller / sleeper, run {}: p50 {:.2}, p99 {:.2}",
            k + 1,
            c.p50 / s.p50,
            c.p99 / s.p99
        );
    }
    if let Some(text) = cyclictest(seconds) {
        println!("cyclictest (same settings): {text}");
    } else {
        println!("cyclictest not installed (Debian: rt-tests)");
    }
}
