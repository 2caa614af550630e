//! Soak: ten minutes (SOAK_SECONDS) of real-time running under `stress-ng`
//! CPU and memory load, with the real-time settings of deploy/example.toml.
//! Reports deadline misses, skipped periods, watchdog trips and the worst
//! lateness. Prints numbers; asserts nothing.
//!
//! `cargo bench --bench soak` (as root; needs `stress-ng`, Debian package
//! of the same name).

use std::process::{Command, Stdio};

fn main() {
    let seconds: u64 = std::env::var("SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let dir = std::env::temp_dir().join(format!("nncomp-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("soak.toml");
    std::fs::write(
        &config,
        format!(
            "[run]\nduration_s = {seconds}.0\n\
             [plant.realtime]\nmlockall = true\nfifo_priority = 79\ncpu_affinity = [0]\n\
             [controller.realtime]\nmlockall = true\nfifo_priority = 80\ncpu_affinity = [1]\ncpu_dma_latency_zero = true\n"
        ),
    )
    .expect("config");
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
    println!("soak: {seconds} s real time under stress-ng --cpu 2 --vm 1 (512 MiB), FIFO 80/79, mlockall, CPUs 1/0");
    println!("  cycles {} of {}", v["cycles"], seconds * 1000);
    println!(
        "  deadline misses {}, skipped periods {}, stale states {}",
        t["deadline_misses"], t["skipped_periods"], t["stale_states"]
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
