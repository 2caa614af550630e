//! Position along the wall from a CSV of waypoints (`trajectory.waypoints_csv`):
//! a natural cubic spline, followed by the loop, read the same way by the
//! controller daemon; a bad file is refused naming the key and the path.

mod support;

use nncomp::experiment::Config;
use nncomp::sim::simulate;
use support::{instance, shared, Scratch};

const WAYPOINTS: &str = "t_s,r_pd_m\n0.0,0.35\n1.0,0.40\n2.5,0.30\n4.0,0.33\n";

fn config_text(path: &str) -> String {
    format!("[trajectory]\nwaypoints_csv = \"{path}\"\n")
}

#[test]
fn the_loop_follows_the_waypoints_and_a_lockstep_run_reads_them_alike() {
    let _ipc = shared();
    let name = instance("waypoints");
    let scratch = Scratch::new(&name);
    let csv = scratch.write("waypoints.csv", WAYPOINTS);
    let config_path = scratch.write("waypoints.toml", &config_text(&csv));

    let mut config = Config::preset("tuned-case1").expect("preset");
    config.trajectory.waypoints_csv = Some(csv.clone());
    config.trajectory.load_waypoints().expect("loads");
    for (t, r) in [(0.0, 0.35), (1.0, 0.40), (2.5, 0.30), (4.0, 0.33)] {
        let d = config.trajectory.at(t);
        assert!((d.r_pd[0] - r).abs() < 1e-12, "at {t}: {}", d.r_pd[0]);
    }
    config.run.duration_s = 5.0;
    let run = simulate(&config, "tuned-case1", 1.0, false).expect("runs");
    assert!(run.summary.position_error_rms_m < 0.01, "{:?}", run.summary);

    support::assert_lockstep_equals_sim(&scratch, &config_path, "2", "lockstep along waypoints");
}

#[test]
fn a_bad_waypoint_file_names_the_key_and_the_path() {
    let scratch = Scratch::new(&instance("badwp"));
    let missing = scratch.path("missing.csv").display().to_string();
    let err = Config::from_toml(&config_text(&missing))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("trajectory.waypoints_csv") && err.contains(&missing),
        "{err}"
    );
    let unordered = scratch.write("unordered.csv", "t_s,r_pd_m\n0.0,0.35\n0.0,0.40\n");
    let err = Config::from_toml(&config_text(&unordered))
        .unwrap_err()
        .to_string();
    assert!(err.contains("increase"), "{err}");
}
