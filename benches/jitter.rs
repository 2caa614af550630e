//! The controller's real-time loop against a plain absolute-deadline
//! sleeper, measured the same way, in the same run, with the same real-time
//! settings in force (SCHED_FIFO 80, mlockall, CPU 1, cpu_dma_latency 0).
//! Three settings: no warm-up (a plain sleep to the deadline); the default
//! cache warm-up 50 us before the deadline, then a sleep to it; and the
//! warm-up with a 50 us spin to the deadline. The sleeper wakes at the same points (doing
//! nothing where the controller warms up). Also the
//! control law alone after a sleep and back to back (the machine's floor for
//! the execution time), and cyclictest from rt-tests where it is installed.
//! Prints the distributions and the ratios; asserts nothing.
//!
//! `cargo bench --bench jitter` (as root, so that SCHED_FIFO is allowed).
//! `JITTER_SECONDS` sets the length of each measurement (default 20);
//! `JITTER_ROUNDS` how many interleaved sleeper/controller pairs per setting
//! (default 3; the ratios' median is printed).

use std::process::Command;

use nncomp::experiment::Config;
use nncomp::rt::clock::{Clock, MonotonicClock};
use nncomp::rt::deadline::Wakeups;
use nncomp::rt::process::{self as setup, RealtimeConfig};
use nncomp::rt::stats::{CycleTiming, DurationHistogram, Percentiles};

const PERIOD_NS: u64 = 1_000_000;

/// The controller's real-time settings, with `spin_margin_us`.
fn settings(spin_margin_us: u32) -> RealtimeConfig {
    RealtimeConfig {
        mlockall: true,
        fifo_priority: 80,
        cpu_affinity: vec![1],
        cpu_dma_latency_zero: true,
        spin_margin_us,
    }
}

/// What the loop does before a deadline, in us.
#[derive(Clone, Copy)]
struct Waiting {
    warm_up_us: u32,
    spin_margin_us: u32,
}

/// Waits for `deadline_ns` at the controller's wake-ups ([`Wakeups`]),
/// doing nothing at the warm-up's.
fn wait_until(clock: &MonotonicClock, deadline_ns: u64, w: Waiting) {
    let wakeups = Wakeups::before(
        deadline_ns,
        u64::from(w.warm_up_us) * 1000,
        u64::from(w.spin_margin_us) * 1000,
    );
    if let Some(at) = wakeups.warm_up_at_ns {
        clock.sleep_until_ns(at);
    }
    clock.sleep_until_ns(wakeups.sleep_to_ns);
    while clock.now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// A thread that does nothing but wait for absolute 1 ms deadlines (as the
/// controller does with `w`) and record how late it woke, under the same
/// settings as the controller.
fn plain_sleeper(seconds: u64, w: Waiting) -> Percentiles {
    std::thread::spawn(move || {
        let force = setup::apply(&settings(w.spin_margin_us));
        assert!(force.refused.is_empty(), "refused: {:?}", force.refused);
        let clock = MonotonicClock;
        let mut h = DurationHistogram::new();
        let mut deadline = clock.now_ns() + PERIOD_NS;
        for _ in 0..seconds * 1000 {
            wait_until(&clock, deadline, w);
            h.record_ns(clock.now_ns().saturating_sub(deadline));
            deadline += PERIOD_NS;
        }
        h.percentiles()
    })
    .join()
    .expect("sleeper thread")
}

/// The machine's floor for the execution time: the control law alone (no
/// transport), on recorded closed-loop states, timed once right after each
/// absolute 1 ms sleep and once back to back without sleeping, under the
/// same settings. Returns (after a sleep, back to back).
fn law_alone(seconds: u64) -> (Percentiles, Percentiles) {
    let config = Config::preset("tuned-case1").expect("preset");
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    // Record 12 s of closed-loop measurements to replay.
    let mut states = Vec::with_capacity(12_000);
    for _ in 0..12_000 {
        let step =
            nncomp::sim::closed_loop_step(&config, &mut plant, &mut law).expect("closed loop");
        states.push(step.meas);
    }
    std::thread::spawn(move || {
        let force = setup::apply(&settings(0));
        assert!(force.refused.is_empty(), "refused: {:?}", force.refused);
        let clock = MonotonicClock;
        let timed = |sleep: bool| {
            let mut law = config.control_law();
            let mut h = DurationHistogram::new();
            let mut deadline = clock.now_ns() + PERIOD_NS;
            for k in 0..seconds as usize * 1000 {
                let meas = &states[k % states.len()];
                if sleep {
                    clock.sleep_until_ns(deadline);
                    deadline += PERIOD_NS;
                }
                let t0 = clock.now_ns();
                let desired = config.trajectory.at(meas.t_s);
                std::hint::black_box(law.update(meas, &desired).expect("law"));
                h.record_ns(clock.now_ns() - t0);
            }
            h.percentiles()
        };
        (timed(true), timed(false))
    })
    .join()
    .expect("law thread")
}

/// `nncomp run --realtime` for `seconds` waiting as `w` says: its timing
/// and deadline misses.
fn controller(seconds: u64, w: Waiting) -> (CycleTiming, u64) {
    let dir = std::env::temp_dir().join(format!("nncomp-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("rt.toml");
    std::fs::write(
        &config,
        format!(
            "[controller]\nwarm_up_us = {}\n\
             [controller.realtime]\nmlockall = true\nfifo_priority = 80\ncpu_affinity = [1]\n\
             cpu_dma_latency_zero = true\nspin_margin_us = {}\n\
             [plant.realtime]\nmlockall = true\nfifo_priority = 79\ncpu_affinity = [0]\n",
            w.warm_up_us, w.spin_margin_us
        ),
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
    (
        serde_json::from_value(t.clone()).expect("timing"),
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

fn header() {
    println!(
        "  {:<30} {:>8} {:>8} {:>8} {:>9}",
        "", "p50", "p99", "p99.9", "max"
    );
}

fn row(name: &str, p: &Percentiles) {
    println!(
        "  {name:<30} {:>8.1} {:>8.1} {:>8.1} {:>9.1}",
        p.p50, p.p99, p.p999, p.max
    );
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `rounds` interleaved sleeper / controller pairs waiting as `w` says,
/// printed, with the lateness ratios and their median.
fn compare(seconds: u64, rounds: usize, w: Waiting) {
    let mut pairs = Vec::new();
    for _ in 0..rounds {
        let s = plain_sleeper(seconds, w);
        let c = controller(seconds, w);
        pairs.push((s, c));
    }
    let what = format!(
        "warm_up_us = {}, spin_margin_us = {}",
        w.warm_up_us, w.spin_margin_us
    );
    println!("\n== {what} ({seconds} s each, FIFO 80, mlockall, CPU 1, cpu_dma_latency 0)");
    println!("wake-up lateness, us:");
    header();
    for (k, (s, (c, _))) in pairs.iter().enumerate() {
        row(&format!("plain sleeper, round {}", k + 1), s);
        row(
            &format!("controller loop, round {}", k + 1),
            &c.wake_lateness_us,
        );
    }
    println!("controller execution (release to command published), us:");
    header();
    for (k, (_, (c, misses))) in pairs.iter().enumerate() {
        row(
            &format!("round {} ({misses} misses)", k + 1),
            &c.execution_us,
        );
        row("  phase receive", &c.execution_phases.receive_us);
        row("  phase law", &c.execution_phases.law_us);
        row("  phase publish", &c.execution_phases.publish_us);
    }
    let ratio = |f: fn(&Percentiles) -> f64| -> Vec<f64> {
        pairs
            .iter()
            .map(|(s, (c, _))| f(&c.wake_lateness_us) / f(s))
            .collect()
    };
    let (p50, p99) = (ratio(|p| p.p50), ratio(|p| p.p99));
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "lateness ratio controller / sleeper: p50 {} (median {:.2}); p99 {} (median {:.2})",
        list(&p50),
        median(p50.clone()),
        list(&p99),
        median(p99.clone())
    );
    // The noise floor: how much the sleeper differs from itself across rounds.
    let spread = |f: fn(&Percentiles) -> f64| {
        let v: Vec<f64> = pairs.iter().map(|(s, _)| f(s)).collect();
        v.iter().copied().fold(f64::MIN, f64::max) / v.iter().copied().fold(f64::MAX, f64::min)
    };
    println!(
        "the sleeper against itself across rounds, largest / smallest: p50 {:.2}, p99 {:.2}",
        spread(|p| p.p50),
        spread(|p| p.p99)
    );
    let exec_p99: Vec<f64> = pairs.iter().map(|(_, (c, _))| c.execution_us.p99).collect();
    println!(
        "execution p99: {} us (median {:.1})",
        list(&exec_p99),
        median(exec_p99.clone())
    );
}

fn main() {
    let env = |key: &str, default: u64| {
        std::env::var(key)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    };
    let seconds = env("JITTER_SECONDS", 20);
    let rounds = env("JITTER_ROUNDS", 3) as usize;
    for (warm_up_us, spin_margin_us) in [(0, 0), (50, 0), (50, 50)] {
        let w = Waiting {
            warm_up_us,
            spin_margin_us,
        };
        compare(seconds, rounds, w);
    }
    let (slept, warm) = law_alone(seconds);
    println!("\n== the control law alone (trajectory + eqs. 24-41, no transport), us:");
    header();
    row("right after a 1 ms sleep", &slept);
    row("back to back", &warm);
    println!(
        "after a sleep / back to back: p50 {:.2}, p99 {:.2}",
        slept.p50 / warm.p50,
        slept.p99 / warm.p99
    );
    if let Some(text) = cyclictest(seconds) {
        println!("\ncyclictest (FIFO 80, CPU 1, mlockall, 1 ms): {text}");
    } else {
        println!("\ncyclictest not installed (Debian: rt-tests)");
    }
}
