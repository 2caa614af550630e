//! The hold stage against the README's main command: `nncomp run` in real
//! time with default settings (SCHED_OTHER), tuned-case1, 12 s, with
//! `plant.hold_last_periods` at its default and at 0 (no hold: the safe
//! torque at the first watchdog expiry), interleaved, against `nncomp sim`
//! of the same preset. Prints, per setting, the median over the runs of the
//! force and position error RMS and their ratio to the simulation's, and
//! the plant's watchdog trips, held and safe-torque samples. Asserts
//! nothing.
//!
//! `cargo bench --bench hold_stage` (about 2.5 minutes; `NNCOMP_HOLD_RUNS`
//! sets the runs per setting, default 5).

use std::process::Command;

use serde_json::Value;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

fn run(hold: Option<u32>, dir: &std::path::Path) -> Value {
    let nncomp = env!("CARGO_BIN_EXE_nncomp");
    let mut command = Command::new(nncomp);
    command.args(["run", "--json"]);
    if let Some(hold) = hold {
        let path = dir.join(format!("hold-{hold}.toml"));
        std::fs::write(&path, format!("[plant]\nhold_last_periods = {hold}\n")).expect("config");
        command.arg("--config").arg(path);
    }
    let out = command.output().expect("nncomp run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON summary")
}

fn main() {
    let runs: usize = std::env::var("NNCOMP_HOLD_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let dir = std::env::temp_dir().join(format!("nncomp-hold-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let sim = Command::new(env!("CARGO_BIN_EXE_nncomp"))
        .args(["sim", "--json"])
        .output()
        .expect("nncomp sim");
    let sim: Value = serde_json::from_slice(&sim.stdout).expect("sim JSON");
    let (sim_force, sim_position) = (
        num(&sim, "force_error_rms_n"),
        num(&sim, "position_error_rms_m"),
    );
    println!(
        "nncomp sim: force error rms {sim_force:.4} N, position error rms {sim_position:.4e} m"
    );

    let settings = [("default hold", None), ("hold 0", Some(0))];
    let mut results: Vec<Vec<Value>> = vec![Vec::new(); settings.len()];
    for round in 0..runs {
        for (i, (_, hold)) in settings.iter().enumerate() {
            let v = run(*hold, &dir);
            let p = &v["plant"];
            println!(
                "round {round} {:<12}: force {:.4} N, position {:.4e} m, trips {}, held {} (longest stage {}), safe {}, misses {}",
                settings[i].0,
                num(&v, "force_error_rms_n"),
                num(&v, "position_error_rms_m"),
                p["watchdog_trips"],
                p["held_cycles"],
                p["held_longest"],
                p["safe_torque_cycles"],
                v["timing"]["deadline_misses"],
            );
            results[i].push(v);
        }
    }
    for (i, (name, _)) in settings.iter().enumerate() {
        let r = &results[i];
        let col = |f: &dyn Fn(&Value) -> f64| median(r.iter().map(f).collect());
        let force = col(&|v| num(v, "force_error_rms_n"));
        let position = col(&|v| num(v, "position_error_rms_m"));
        println!(
            "{name:<12} medians of {runs}: force error rms {force:.4} N ({:.2}x sim), position {position:.4e} m ({:.2}x sim), trips {}, held {}, longest hold stage of all runs {}, safe-torque samples {}",
            force / sim_force,
            position / sim_position,
            col(&|v| num(&v["plant"], "watchdog_trips")),
            col(&|v| num(&v["plant"], "held_cycles")),
            r.iter()
                .map(|v| num(&v["plant"], "held_longest"))
                .fold(0.0, f64::max),
            col(&|v| num(&v["plant"], "safe_torque_cycles")),
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
