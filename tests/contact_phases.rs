//! Contact phases (`[controller.contact]`) against the compliant wall of
//! the `robust-case*` presets: the robot starts 5 mm off the wall,
//! approaches it, switches to the law without a torque jump and holds
//! contact to the end; a force command stepped to 0 N loses contact, and
//! stepped back regains it; `on_loss = "safe"` releases for good; an
//! approach that finds no wall stops. Through the two processes the phase
//! reaches telemetry and the log, and the run equals the simulation.

mod support;

use nncomp::controller::control_law::ControlFault;
use nncomp::experiment::Config;
use nncomp::sim::{simulate, Sample, SimError};
use nncomp::trajectory::ForceProfile;
use nncomp::wire::phase;
use support::{instance, log_message, run_ok, shared, Proc, Scratch, CONTROLLER, PLANT};

/// The largest per-joint change of the commanded torque from sample `k - 1` to `k`.
fn step(samples: &[Sample], k: usize) -> f64 {
    let (a, b) = (&samples[k - 1], &samples[k]);
    (b.u1 - a.u1).abs().max((b.u2 - a.u2).abs())
}

fn is_law(code: u32) -> bool {
    code == phase::TRANSFER || code == phase::CONTACT
}

/// The first sample of the law (the switch), if contact was made.
fn switch_index(samples: &[Sample]) -> Option<usize> {
    samples.iter().position(|s| is_law(s.phase))
}

#[test]
fn robust_presets_make_contact_from_5_mm_and_hold_it_without_a_torque_jump() {
    for preset in ["robust-case1", "robust-case2"] {
        for nn in [true, false] {
            let mut config = Config::preset(preset).expect("preset");
            config.controller.nn.enabled = nn;
            assert_eq!(
                config.plant.initial_gap_m, 0.005,
                "{preset} starts 5 mm off"
            );
            let run = simulate(&config, preset, 6.0, true).expect("the run completes");
            let s = &run.samples;
            assert_eq!(s.len(), 12_000);
            assert_eq!(s[0].phase, phase::APPROACH, "{preset}: starts approaching");
            let sw = switch_index(s).unwrap_or_else(|| panic!("{preset}: no contact made"));
            // Held to the end: every sample from the switch on is the law's.
            let left = s[sw..].iter().filter(|x| !is_law(x.phase)).count();
            assert_eq!(
                left, 0,
                "{preset} (nn {nn}): {left} samples off the law after the switch at {} s",
                s[sw].t
            );
            assert_eq!(s.last().unwrap().phase, phase::CONTACT);
            assert_eq!(run.summary.contacts_made, 1);
            assert_eq!(run.summary.contacts_lost, 0);
            // In contact at the end: the measured force near the command.
            assert!(
                (s.last().unwrap().lambda - 10.0).abs() < 2.0,
                "{preset}: {} N at the end",
                s.last().unwrap().lambda
            );
            // Peak force under 3x the command.
            let lambda_d = config.trajectory.force_n;
            assert!(
                run.summary.force_peak_n < 3.0 * lambda_d,
                "{preset} (nn {nn}): peak {} N against {lambda_d} N commanded",
                run.summary.force_peak_n
            );
            // Around the switch (50 ms before it to 50 ms after the transfer)
            // the torque steps no more than twice the largest step elsewhere.
            let transfer =
                (config.controller.contact.transfer_s / config.run.sample_period_s) as usize;
            let around = sw.saturating_sub(50)..(sw + transfer + 50).min(s.len());
            let near = around.clone().map(|k| step(s, k)).fold(0.0, f64::max);
            let elsewhere = (1..s.len())
                .filter(|k| !around.contains(k))
                .map(|k| step(s, k))
                .fold(0.0, f64::max);
            eprintln!(
                "{preset} (nn {nn}): contact at {:.3} s, peak {:.2} N, largest torque step around the switch {near:.3} N m, elsewhere {elsewhere:.3} N m; position error rms [6, 12] s {:.3} mm, force error rms {:.3} N",
                s[sw].t,
                run.summary.force_peak_n,
                run.summary.position_error_rms_m * 1e3,
                run.summary.force_error_rms_n
            );
            assert!(
                near <= 2.0 * elsewhere,
                "{preset} (nn {nn}): a torque step of {near} N m at the switch against {elsewhere} N m elsewhere"
            );
        }
    }
}

#[test]
fn the_transfer_is_what_makes_the_switch_bumpless() {
    // Without the transfer the law's first torque replaces the approach's at
    // once: the step at the switch is the jump the transfer removes.
    let mut steps = Vec::new();
    for transfer_s in [0.1, 0.0] {
        let mut config = Config::preset("robust-case1").expect("preset");
        config.controller.contact.transfer_s = transfer_s;
        let run = simulate(&config, "robust-case1", 0.0, true).expect("runs");
        let sw = switch_index(&run.samples).expect("contact");
        steps.push(step(&run.samples, sw));
    }
    eprintln!(
        "torque step at the switch: {:.4} N m with a 0.1 s transfer, {:.4} N m without",
        steps[0], steps[1]
    );
    assert!(
        steps[1] > 3.0 * steps[0],
        "the transfer should remove the jump at the switch: {steps:?}"
    );
}

#[test]
fn a_force_command_to_zero_and_back_loses_and_regains_contact() {
    let mut config = Config::preset("robust-case1").expect("preset");
    config.trajectory.force_profile = ForceProfile::Steps;
    config.trajectory.force_steps = vec![[4.0, 0.0], [6.0, 10.0]];
    config.validate().expect("valid");
    let run = simulate(&config, "robust-case1", 0.0, true).expect("runs");
    let s = &run.samples;
    let at = |t: f64| &s[(t / config.run.sample_period_s).round() as usize];
    assert!(is_law(at(3.9).phase), "in contact before the step");
    // Lost after the command went to 0 N, and held off (approach) until 6 s.
    let lost = s
        .iter()
        .position(|x| x.t > 4.0 && x.phase == phase::APPROACH)
        .expect("contact lost after 0 N was commanded");
    assert!(s[lost].t < 5.0, "lost at {} s", s[lost].t);
    assert!(s[lost..]
        .iter()
        .take_while(|x| x.t < 6.0)
        .all(|x| x.phase == phase::APPROACH));
    // Regained after 10 N came back, and held to the end.
    let regained = s[lost..]
        .iter()
        .position(|x| is_law(x.phase))
        .map(|k| &s[lost + k])
        .expect("contact regained");
    assert!(
        regained.t > 6.0 && regained.t < 7.0,
        "regained at {} s",
        regained.t
    );
    assert!(s
        .iter()
        .filter(|x| x.t > regained.t)
        .all(|x| is_law(x.phase)));
    assert_eq!(run.summary.contacts_lost, 1);
    assert_eq!(run.summary.contacts_made, 2);
    assert!((s.last().unwrap().lambda - 10.0).abs() < 2.0);
    eprintln!(
        "lost at {:.3} s, regained at {:.3} s; peak {:.2} N",
        s[lost].t, regained.t, run.summary.force_peak_n
    );
}

#[test]
fn on_loss_safe_releases_for_good() {
    let mut config = Config::preset("robust-case1").expect("preset");
    config.trajectory.force_profile = ForceProfile::Steps;
    config.trajectory.force_steps = vec![[4.0, 0.0], [6.0, 10.0]];
    config.controller.contact.on_loss = nncomp::controller::phases::OnContactLoss::Safe;
    let run = simulate(&config, "robust-case1", 0.0, true).expect("runs");
    let s = &run.samples;
    let released = s
        .iter()
        .position(|x| x.phase == phase::RELEASED)
        .expect("released after the loss");
    assert!(s[released].t > 4.0 && s[released].t < 5.0);
    assert!(
        s[released..].iter().all(|x| x.phase == phase::RELEASED),
        "released to the end"
    );
    // The law's torque is not sent (the plant's safe torque runs instead).
    assert!(s[released..].iter().all(|x| x.u1 == 0.0 && x.u2 == 0.0));
    // Off the wall at the end: the noisy force sensor reads 0 N on average.
    let last_second = &s[s.len() - 1000..];
    let mean = last_second.iter().map(|x| x.lambda).sum::<f64>() / 1000.0;
    assert!(
        mean.abs() < 0.02,
        "off the wall at the end: {mean} N on average"
    );
}

#[test]
fn an_approach_that_finds_no_wall_stops() {
    let mut config = Config::preset("robust-case1").expect("preset");
    config.plant.initial_gap_m = 0.03;
    config.controller.contact.max_travel_m = 0.02;
    config.controller.contact.approach_speed_m_s = 0.01;
    config.controller.max_constraint_error_m = 0.05;
    match simulate(&config, "robust-case1", 0.0, false) {
        Err(SimError::Control(ControlFault::NoContact { travel_m, t_s })) => {
            assert!(travel_m > 0.02 && travel_m < 0.0201, "{travel_m}");
            assert!((t_s - 2.0).abs() < 0.01, "0.02 m at 0.01 m/s: {t_s} s");
        }
        other => panic!("expected NoContact, got {other:?}"),
    }
}

#[test]
fn a_bad_contact_key_is_named() {
    let err = Config::from_toml("[controller.contact]\nloss_force_n = 2.0\n")
        .and_then(|c| c.validate().map(|()| c))
        .expect_err("loss force above the contact force");
    let text = err.to_string();
    assert!(
        text.contains("controller.contact.loss_force_n") && text.contains('2'),
        "{text}"
    );
}

#[test]
fn lockstep_with_phases_equals_the_simulation_and_reports_the_loss() {
    let _guard = shared();
    let scratch = Scratch::new(&instance("phases"));
    let config = scratch.write(
        "zero-and-back.toml",
        &nncomp_core::cli::preset_text("robust-case1")
            .unwrap()
            .replacen(
                "force_profile = \"constant\"",
                "force_profile = \"steps\"",
                1,
            )
            .replacen(
                "force_steps = []",
                "force_steps = [[4.0, 0.0], [6.0, 10.0]]",
                1,
            ),
    );
    support::assert_lockstep_equals_sim(&scratch, &config, "8", "robust-case1, 0 N and back");
    // Released: the disabled commands' safe torque is the plant's, in both.
    let text = std::fs::read_to_string(&config).unwrap();
    let safe = scratch.write(
        "zero-and-safe.toml",
        &text.replacen("on_loss = \"approach\"", "on_loss = \"safe\"", 1),
    );
    assert_ne!(text, std::fs::read_to_string(&safe).unwrap());
    support::assert_lockstep_equals_sim(&scratch, &safe, "8", "robust-case1, 0 N, released");

    // The phase in the telemetry (recorded by `nncomp record`) and the log,
    // in real time (1 kHz) so that the recorder keeps up with every sample
    // (a monitor reads with safe overflow).
    let name = instance("phases-rec");
    let csv_path = scratch.path("live.csv");
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            &name,
            "--config",
            &config,
            "--no-watchdog",
            "--json",
        ],
    );
    let mut recorder = support::start_recorder(&scratch, &name, &csv_path);
    let controller = run_ok(
        &scratch,
        "controller",
        CONTROLLER,
        &[
            "--instance",
            &name,
            "--config",
            &config,
            "--duration",
            "8",
            "--log-format",
            "json",
            "--json",
        ],
    );
    recorder.wait_for_code(0);
    plant.signal(libc::SIGTERM);
    plant.wait();
    let log = controller.stderr();
    assert!(
        log.lines().any(|l| log_message(l, |m| m == "contact lost")),
        "no `contact lost` in the log:\n{log}"
    );
    assert!(
        log.lines()
            .any(|l| log_message(l, |m| m == "contact phase")),
        "no `contact phase` in the log:\n{log}"
    );
    let summary = controller.json();
    assert_eq!(summary["contacts_lost"], 1, "{summary}");
    assert_eq!(summary["contacts_made"], 2, "{summary}");
    let rows = nncomp::report::read_csv(&csv_path).expect("CSV reads back");
    assert!(
        rows.windows(2).all(|w| w[1].t > w[0].t),
        "rows in time order"
    );
    let phases: Vec<u32> = rows.iter().map(|r| r.phase).collect();
    assert_eq!(phases[0], phase::APPROACH);
    let first_law = phases
        .iter()
        .position(|p| is_law(*p))
        .expect("contact in telemetry");
    let lost = phases[first_law..]
        .iter()
        .position(|p| *p == phase::APPROACH)
        .map(|k| k + first_law)
        .expect("the loss in telemetry");
    assert!(
        rows[lost].t > 4.0 && rows[lost].t < 5.0,
        "lost at {} s",
        rows[lost].t
    );
    assert!(
        phases[lost..].iter().any(|p| is_law(*p)),
        "regained in telemetry"
    );
    assert_eq!(*phases.last().unwrap(), phase::CONTACT);
}
