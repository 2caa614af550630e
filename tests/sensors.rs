//! The simulated sensors (`[plant.sensors]`): seeded, so the same seed
//! gives the same run to the last bit; off, they are the true state; and a
//! lockstep run through both processes reads them exactly as `nncomp sim`.

mod support;

use nncomp::experiment::Config;
use nncomp::sim::simulate;
use support::{instance, shared, Scratch};

/// Every sensor on: force noise, bias and resolution, 2^17-count encoders
/// and differenced velocity.
const ALL_ON: &str = "[plant.sensors]\nseed = 7\nforce_noise_sigma_n = 0.05\nforce_bias_n = 0.02\nforce_resolution_n = 0.003125\nencoder_counts_per_rev = 131072\nvelocity = \"differenced\"\n";

fn summary_json(config: &Config) -> String {
    let run = simulate(config, "tuned-case1", 0.0, false).expect("runs");
    serde_json::to_string(&run.summary).expect("JSON")
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_another() {
    let mut config = Config::from_toml(ALL_ON).expect("valid");
    config.run.duration_s = 2.0;
    let a = summary_json(&config);
    let b = summary_json(&config);
    assert_eq!(a, b, "the same seed, the same run to the last digit");
    config.plant.sensors.seed = 8;
    let c = summary_json(&config);
    assert_ne!(a, c, "another seed, another run");
}

#[test]
fn sensors_off_read_the_true_state_bit_for_bit() {
    let off = "[plant.sensors]\nforce_noise_sigma_n = 0.0\nforce_resolution_n = 0.0\nencoder_counts_per_rev = 0\nvelocity = \"exact\"\n";
    let mut with_keys = Config::from_toml(off).expect("valid");
    let mut default = Config::default();
    with_keys.run.duration_s = 2.0;
    default.run.duration_s = 2.0;
    default.controller = with_keys.controller.clone();
    assert_eq!(summary_json(&with_keys), summary_json(&default));
}

#[test]
fn a_lockstep_run_reads_the_sensors_as_the_simulation_does() {
    let _ipc = shared();
    let name = instance("sensors");
    let scratch = Scratch::new(&name);
    let config = scratch.write("sensors.toml", ALL_ON);
    support::assert_lockstep_equals_sim(&scratch, &config, "2", "lockstep with every sensor on");
}
