//! Draws the figures of docs/REALISM.md from in-process runs of the
//! `robust-case1` preset: the contact transient and the torque around the
//! switch (with and without the bumpless transfer), the force with and
//! without the controller's low-pass, and an approach, contact, loss and
//! re-contact when the force command steps to 0 N and back.
//!
//! ```text
//! cargo run --release --example realism_figures [-- OUT_DIR]   (default docs/figures/realism)
//! ```

use std::path::PathBuf;

use nalgebra::Vector1;
use nncomp::controller::filters::{low_pass_gain, LowPass};
use nncomp::experiment::Config;
use nncomp::report::{plot_lines, Series, PALETTE};
use nncomp::sim::{simulate, Sample};
use nncomp::trajectory::ForceProfile;

fn run(config: &Config) -> Vec<Sample> {
    simulate(config, "robust-case1", 0.0, true)
        .expect("robust-case1 runs")
        .samples
}

fn window(samples: &[Sample], from: f64, to: f64, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    samples
        .iter()
        .filter(|s| s.t >= from && s.t <= to)
        .map(|s| (s.t, f(s)))
        .collect()
}

fn main() -> std::io::Result<()> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("docs/figures/realism"), PathBuf::from);
    std::fs::create_dir_all(&out)?;
    let base = Config::preset("robust-case1").expect("preset");
    let samples = run(&base);
    let mut no_transfer = base.clone();
    no_transfer.controller.contact.transfer_s = 0.0;
    let abrupt = run(&no_transfer);
    let switch = samples
        .iter()
        .find(|s| s.phase != nncomp::wire::phase::APPROACH)
        .map_or(0.5, |s| s.t);
    let (from, to) = (switch - 0.05, switch + 0.25);
    let phase_scale = 4.0;

    plot_lines(
        &out.join("contact_transient.svg"),
        &format!("robust-case1: approach from 5 mm, contact at {switch:.3} s"),
        "force [N]",
        &[
            Series {
                label: "measured force",
                color: PALETTE[0],
                points: window(&samples, from, to, |s| s.lambda),
            },
            Series {
                label: "commanded force",
                color: PALETTE[1],
                points: window(&samples, from, to, |s| s.lambda_d),
            },
            Series {
                label: "phase x 4 (1 approach, 2 transfer, 3 contact)",
                color: PALETTE[2],
                points: window(&samples, from, to, |s| f64::from(s.phase) * phase_scale),
            },
        ],
    )?;
    plot_lines(
        &out.join("switch_torque.svg"),
        "robust-case1: joint torques around the switch",
        "u [N m]",
        &[
            Series {
                label: "u1, 0.1 s transfer",
                color: PALETTE[0],
                points: window(&samples, from, to, |s| s.u1),
            },
            Series {
                label: "u2, 0.1 s transfer",
                color: PALETTE[1],
                points: window(&samples, from, to, |s| s.u2),
            },
            Series {
                label: "u1, no transfer",
                color: PALETTE[2],
                points: window(&abrupt, from, to, |s| s.u1),
            },
            Series {
                label: "u2, no transfer",
                color: PALETTE[3],
                points: window(&abrupt, from, to, |s| s.u2),
            },
        ],
    )?;

    // The controller's force low-pass, applied to the same measurements
    // with the same code and gain as in the law.
    let gain = low_pass_gain(
        base.controller.filters.force_cutoff_hz,
        base.run.sample_period_s,
    )
    .expect("robust-case1 filters the force");
    let mut filter = LowPass::<1>::new(gain);
    let filtered: Vec<(f64, f64)> = samples
        .iter()
        .map(|s| (s.t, filter.apply(&Vector1::new(s.lambda))[0]))
        .collect();
    plot_lines(
        &out.join("force_filter.svg"),
        &format!(
            "robust-case1 in contact: force sensor (sigma 0.05 N) and its {} Hz low-pass",
            base.controller.filters.force_cutoff_hz
        ),
        "force [N]",
        &[
            Series {
                label: "measured",
                color: PALETTE[0],
                points: window(&samples, 6.0, 6.5, |s| s.lambda),
            },
            Series {
                label: "low-passed (what the law uses)",
                color: PALETTE[1],
                points: filtered
                    .iter()
                    .copied()
                    .filter(|(t, _)| (6.0..=6.5).contains(t))
                    .collect(),
            },
        ],
    )?;

    let mut steps = base.clone();
    steps.trajectory.force_profile = ForceProfile::Steps;
    steps.trajectory.force_steps = vec![[4.0, 0.0], [6.0, 10.0]];
    let steps = run(&steps);
    plot_lines(
        &out.join("loss_and_recontact.svg"),
        "robust-case1: 0 N commanded at 4 s, 10 N again at 6 s",
        "force [N]",
        &[
            Series {
                label: "measured force",
                color: PALETTE[0],
                points: window(&steps, 3.5, 7.0, |s| s.lambda),
            },
            Series {
                label: "commanded force",
                color: PALETTE[1],
                points: window(&steps, 3.5, 7.0, |s| s.lambda_d),
            },
            Series {
                label: "phase x 4 (1 approach, 2 transfer, 3 contact)",
                color: PALETTE[2],
                points: window(&steps, 3.5, 7.0, |s| f64::from(s.phase) * phase_scale),
            },
        ],
    )?;
    println!("figures written to {}", out.display());
    Ok(())
}
