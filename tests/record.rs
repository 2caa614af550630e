//! `nncomp record` attaches to a running instance's telemetry and writes
//! CSV; `nncomp plot` draws the figures from it. Real processes, own
//! instance name.

use std::process::{Child, Command, Stdio};

struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(program: &str, args: &[&str]) -> Guard {
    Guard(
        Command::new(program)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn"),
    )
}

#[test]
fn record_writes_the_telemetry_of_a_run_and_plot_draws_it() {
    let instance = format!("rec-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("nncomp-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let csv = dir.join("live.csv");
    let mut plant = spawn(
        env!("CARGO_BIN_EXE_nncomp-plant"),
        &["--instance", &instance, "--no-watchdog", "--json"],
    );
    let mut recorder = spawn(
        env!("CARGO_BIN_EXE_nncomp"),
        &[
            "record",
            "--instance",
            &instance,
            "--csv",
            csv.to_str().unwrap(),
            "--idle-timeout",
            "1",
        ],
    );
    // Give the recorder time to subscribe before the controller starts
    // publishing (the telemetry service has no history).
    std::thread::sleep(std::time::Duration::from_millis(500));
    let controller = Command::new(env!("CARGO_BIN_EXE_nncomp-controller"))
        .args([
            "--instance",
            &instance,
            "--lockstep",
            "--duration",
            "1",
            "--json",
        ])
        .stderr(Stdio::null())
        .output()
        .expect("controller");
    assert!(controller.status.success());
    // The recorder stops by itself once the telemetry has been idle for 1 s.
    let status = recorder.0.wait().expect("recorder exits");
    assert!(status.success(), "recorder: {status}");
    // SAFETY: our own child, not yet reaped.
    unsafe { libc::kill(plant.0.id() as libc::pid_t, libc::SIGTERM) };
    let _ = plant.0.wait();

    let rows = nncomp::report::read_csv(&csv).expect("CSV reads back");
    // Telemetry is one sample per cycle, with safe overflow for a monitor
    // that falls behind: rows may be missing, never invented.
    assert!(
        !rows.is_empty() && rows.len() <= 1000,
        "{} rows",
        rows.len()
    );
    assert!(
        rows.windows(2).all(|w| w[1].t > w[0].t),
        "rows in time order"
    );
    assert!(rows.iter().all(|r| r.lambda_d == 10.0 && r.t < 1.0));

    let figs = dir.join("figs");
    let out = Command::new(env!("CARGO_BIN_EXE_nncomp"))
        .args([
            "plot",
            "--csv",
            csv.to_str().unwrap(),
            "--out",
            figs.to_str().unwrap(),
        ])
        .output()
        .expect("plot");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for fig in ["position_error.svg", "force_error.svg", "nn_output.svg"] {
        let svg = std::fs::read_to_string(figs.join(fig)).expect("figure");
        assert!(svg.starts_with("<svg") && svg.contains("t [s]"), "{fig}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
