//! Soak: ten minutes (SOAK_SECONDS) of real-time running under `stress-ng`
//! CPU and memory load, with deploy/example.toml as the config (its
//! duration replaced, and `controller.on_plant_lost` set to SOAK_ON_PLANT_LOST,
//! default `wait`, so that a stall of the machine does not end the soak).
//! Reports deadline misses, skipped periods, plant-lost events, watchdog
//! trips and the worst lateness. Prints numbers; asserts nothing.
//!
//! `cargo bench --bench soak` (as root; needs `stress-ng`, Debian package
//! of the same name).

use std::process::{Command, Stdio};

/// Sets `[section] key = value` in `table`, making the section if needed.
fn set(table: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    table
        .entry(section)
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .expect("a table")
        .insert(key.into(), value);
}

fn main() {
    let seconds: u64 = std::env::var("SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let dir = std::env::temp_dir().join(format!("nncomp-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("soak.toml");
    let on_plant_lost = std::env::var("SOAK_ON_PLANT_LOST").unwrap_or_else(|_| "wait".into());
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/example.toml");
    let mut table: toml::Table = std::fs::read_to_string(example)
        .expect("deploy/example.toml")
        .parse()
        .expect("deploy/example.toml is TOML");
    set(&mut table, "run", "duration_s", (seconds as f64).into());
    set(
        &mut table,
        "controller",
        "on_plant_lost",
        on_plant_lost.clone().into(),
    );
    std::fs::write(&config, table.to_string()).expect("config");
    let mut stress = match Command::new("stress-ng")
        .args(["--cpu", "2", "--vm", "1", "--vm-bytes", "512M", "--timeout"])
        .arg(format!("{}s", seconds + 30))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(child) => child,
        Err(e) => {
            println!("stress-ng not available ({e}); install it (Debian: stress-ng)");
            return;
        }
    };
    let out = Command::new(env!("CARGO_BIN_EXE_nncomp"))
        .args(["run", "--realtime", "--json", "--config"])
        .arg(&config)
        .stderr(Stdio::null())
        .output()
        .expect("nncomp run");
    // SAFETY: our own child, not yet reaped.
    unsafe { libc::kill(stress.id() as libc::pid_t, libc::SIGTERM) };
    let _ = stress.wait();
    let v: serde_json::Value = match serde_json::from_slice(&out.stdout) {
        Ok(v) => v,
        Err(e) => {
            println!("no summary ({e}); status {}", out.status);
            return;
        }
    };
    let t = &v["timing"];
    println!(
        "soak: {seconds} s real time under stress-ng --cpu 2 --vm 1 (512 MiB), deploy/example.toml, on_plant_lost = {on_plant_lost}"
    );
    println!("  realtime in force: {}", v["realtime"]);
    println!(
        "  cycles {} of {}, plant lost {} times",
        v["cycles"],
        seconds * 1000,
        v["plant_lost_events"]
    );
    println!(
        "  deadline misses {}, skipped periods {}, stale states {}, warm-ups {}",
        t["deadline_misses"], t["skipped_periods"], t["stale_states"], t["warm_ups"]
    );
    println!(
        "  plant: watchdog trips {}, safe-torque samples {}",
        v["plant"]["watchdog_trips"], v["plant"]["safe_torque_cycles"]
    );
    for key in [
        "wake_lateness_us",
        "execution_us",
        "round_trip_us",
        "period_us",
    ] {
        let p = &t[key];
        println!(
            "  {key:<18} p50 {:>8} p99 {:>8} p99.9 {:>8} max {:>9}",
            p["p50"], p["p99"], p["p999"], p["max"]
        );
    }
    println!(
        "  position error rms {} m, force error rms {} N, error {}",
        v["position_error_rms_m"], v["force_error_rms_n"], v["error"]
    );
}
