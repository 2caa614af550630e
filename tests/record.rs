//! `nncomp record` attaches to a running instance's telemetry and writes
//! CSV; `nncomp plot` draws the figures from it. Real processes, own
//! instance name.

mod support;

use support::{instance, run_ok, Proc, Scratch, CONTROLLER, NNCOMP, PLANT};

#[test]
fn record_writes_the_telemetry_of_a_run_and_plot_draws_it() {
    let name = instance("rec");
    let scratch = Scratch::new(&name);
    let csv_path = scratch.path("live.csv");
    let csv = csv_path.to_str().unwrap();
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &["--instance", &name, "--no-watchdog", "--json"],
    );
    let mut recorder = support::start_recorder(&scratch, &name, &csv_path);
    run_ok(
        &scratch,
        "controller",
        CONTROLLER,
        &[
            "--instance",
            &name,
            // Real time, 1 s: in lockstep the run is over in a fraction of
            // a second, and on a loaded machine the recorder could miss the
            // whole of it (seen once: 0 rows).
            "--duration",
            "1",
            "--json",
        ],
    );
    // The recorder stops by itself once the telemetry has been idle for 1 s.
    recorder.wait_for_code(0);
    plant.signal(libc::SIGTERM);
    plant.wait();

    let rows = nncomp::report::read_csv(&csv_path).expect("CSV reads back");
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

    let figs = scratch.path("figs");
    run_ok(
        &scratch,
        "plot",
        NNCOMP,
        &["plot", "--csv", csv, "--out", figs.to_str().unwrap()],
    );
    for fig in ["position_error.svg", "force_error.svg", "nn_output.svg"] {
        let svg = std::fs::read_to_string(figs.join(fig)).expect("figure");
        assert!(svg.starts_with("<svg") && svg.contains("t [s]"), "{fig}");
    }
}
