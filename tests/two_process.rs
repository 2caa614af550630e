//! The two daemons as real OS processes over iceoryx2: `nncomp run`, the
//! daemons started directly, two instances at once, `kill -9` and restart, a
//! lost plant, bad configuration and SIGTERM.
//!
//! Every test uses its own instance name, so the tests run in parallel. There
//! are no timing assertions: only exit codes, counts and JSON content. The
//! tests that kill a daemon with SIGKILL (and look for the stale iceoryx2
//! files it leaves) and the real-time ones take [`support::exclusive`]; all
//! others take [`support::shared`]. iceoryx2 removes the files of *every*
//! dead node whenever any node is created or dropped, so a concurrent test
//! could otherwise clean up the stale files a restart test wants to find,
//! and concurrent lockstep runs would load the CPUs under a real-time test.

mod support;

use serde_json::Value;
use support::*;

/// The `run` JSON beyond the tracking numbers: identification, timing and
/// the plant's counters, checked for what lockstep promises.
fn check_lockstep_run_summary(run: &Value) {
    assert_eq!(run["mode"], "lockstep", "{run}");
    let instance = run["instance"].as_str().expect("instance is a string");
    assert!(!instance.is_empty());
    let plant_pid = u64_of(run, "plant_pid");
    let controller_pid = u64_of(run, "controller_pid");
    assert!(plant_pid > 0 && controller_pid > 0 && plant_pid != controller_pid);
    assert!(
        run["wall_time_s"].as_f64().is_some_and(|t| t >= 0.0),
        "{run}"
    );
    assert_eq!(run["error"], Value::Null, "{run}");
    assert_eq!(u64_of(run, "plant_lost_events"), 0);
    let cycles = u64_of(run, "cycles");
    assert!(cycles > 0, "{run}");

    let timing = &run["timing"];
    for quantity in [
        "wake_lateness_us",
        "execution_us",
        "state_age_us",
        "round_trip_us",
        "period_us",
    ] {
        let q = &timing[quantity];
        for p in ["p50", "p99", "p999", "max"] {
            assert!(q[p].is_number(), "timing.{quantity}.{p} missing in {run}");
        }
        u64_of(q, "count");
    }
    for counter in ["deadline_misses", "skipped_periods", "stale_states"] {
        u64_of(timing, counter);
    }
    // Lockstep has no deadlines and never goes without a state.
    assert_eq!(u64_of(&timing["wake_lateness_us"], "count"), 0, "{run}");
    assert_eq!(u64_of(&timing["period_us"], "count"), 0, "{run}");
    assert_eq!(u64_of(timing, "skipped_periods"), 0, "{run}");
    assert_eq!(u64_of(timing, "stale_states"), 0, "{run}");
    // Every cycle is measured; every state after the first answers the
    // previous command, so each but the first cycle has a round trip.
    assert_eq!(u64_of(&timing["execution_us"], "count"), cycles, "{run}");
    assert_eq!(u64_of(&timing["state_age_us"], "count"), cycles, "{run}");
    assert_eq!(
        u64_of(&timing["round_trip_us"], "count"),
        cycles - 1,
        "{run}"
    );

    let plant = &run["plant"];
    assert!(plant.is_object(), "no plant summary in {run}");
    assert_eq!(plant["role"], "plant");
    assert_eq!(plant["instance"], instance);
    assert_eq!(u64_of(plant, "pid"), plant_pid);
    assert_eq!(plant["error"], Value::Null, "{run}");
    assert_eq!(u64_of(plant, "commands_applied"), cycles, "{run}");
    for rejected in [
        "commands_rejected_nonfinite",
        "commands_rejected_limit",
        "commands_rejected_stale",
        "commands_rejected_version",
        "watchdog_trips",
    ] {
        assert_eq!(u64_of(plant, rejected), 0, "plant.{rejected} in {run}");
    }
}

#[test]
fn lockstep_run_equals_sim_to_the_last_bit() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("equal"));
    // Every five-bar preset (the URDF ones: tests/arm_two_process.rs).
    for (preset, no_nn) in [
        ("tuned-case1", false),
        ("tuned-case2", false),
        ("paper-case1", false),
        ("paper-case2", false),
        ("paper-case2", true),
        ("robust-case1", false),
        ("robust-case2", false),
    ] {
        let mut args = vec!["--preset", preset, "--duration", "2", "--from", "1"];
        if no_nn {
            args.push("--no-nn");
        }
        let label = format!("{preset}{}", if no_nn { "-no-nn" } else { "" });
        let expected = sim(&scratch, &format!("sim-{label}"), &args);
        let mut run_args = vec!["run", "--lockstep", "--json"];
        run_args.extend_from_slice(&args);
        let run = run_ok(&scratch, &format!("run-{label}"), NNCOMP, &run_args);
        let line = run.json_line();
        assert_same_tracking(&expected, &line, &format!("nncomp run --lockstep {label}"));
        let summary = run.json();
        assert_eq!(u64_of(&summary, "cycles"), 2000);
        assert_eq!(summary["nn"], !no_nn);
        check_lockstep_run_summary(&summary);
    }
}

#[test]
fn realtime_run_completes_with_statistics() {
    let _ipc = exclusive();
    let scratch = Scratch::new(&instance("realtime"));
    let run = run_ok(
        &scratch,
        "run-realtime",
        NNCOMP,
        &["run", "--realtime", "--json", "--duration", "2"],
    );
    let v = run.json();
    assert_eq!(v["mode"], "realtime", "{v}");
    assert_eq!(v["error"], Value::Null, "{v}");
    let cycles = u64_of(&v, "cycles");
    assert_eq!(cycles, 2000, "{v}");
    let timing = &v["timing"];
    for quantity in ["execution_us", "wake_lateness_us", "period_us"] {
        assert!(
            u64_of(&timing[quantity], "count") > 0,
            "timing.{quantity}.count in {v}"
        );
    }
    let plant = &v["plant"];
    assert!(u64_of(plant, "samples") >= cycles, "{v}");
    assert!(u64_of(plant, "commands_applied") <= cycles, "{v}");
    assert_eq!(plant["error"], Value::Null, "{v}");
}

#[test]
fn realtime_run_with_warm_up_splits_execution_into_phases() {
    let _ipc = exclusive();
    let scratch = Scratch::new(&instance("warm-up"));
    let config = scratch.write("warm.toml", "[controller]\nwarm_up_us = 50\n");
    let run = run_ok(
        &scratch,
        "run-warm-up",
        NNCOMP,
        &[
            "run",
            "--realtime",
            "--json",
            "--duration",
            "2",
            "--config",
            &config,
        ],
    );
    let v = run.json();
    assert_eq!(v["error"], Value::Null, "{v}");
    let cycles = u64_of(&v, "cycles");
    assert_eq!(cycles, 2000, "{v}");
    let timing = &v["timing"];
    // Every cycle but the first has a measurement to warm up with; a plant
    // slow to answer can leave a few cycles without a new state.
    let warm_ups = u64_of(timing, "warm_ups");
    let stale = u64_of(timing, "stale_states");
    assert!(
        warm_ups + 1 >= cycles && warm_ups <= cycles + stale,
        "warm_ups {warm_ups} for {cycles} cycles: {v}"
    );
    let executions = u64_of(&timing["execution_us"], "count");
    for phase in ["receive_us", "law_us", "publish_us"] {
        assert_eq!(
            u64_of(&timing["execution_phases"][phase], "count"),
            executions,
            "timing.execution_phases.{phase} in {v}"
        );
    }
    // The warm-up runs a scratch copy and leaves the law alone. The plant
    // follows the commands, so unless its watchdog stepped in (a stall of
    // the machine), the tracking equals the simulation's to the last bit.
    let expected = sim(&scratch, "sim-2s", &["--duration", "2"]);
    if u64_of(&v["plant"], "safe_torque_cycles") == 0 {
        assert_same_tracking(&expected, &run.json_line(), "realtime run with warm-up");
    } else {
        let sim_v: Value = serde_json::from_str(&expected).expect("sim JSON");
        let (a, b) = (
            sim_v["position_error_rms_m"].as_f64().expect("sim rms"),
            v["position_error_rms_m"].as_f64().expect("rms"),
        );
        assert!((a - b).abs() <= 0.2 * a, "RMS {b} m against sim {a} m: {v}");
    }
}

#[test]
fn two_instances_run_at_once_without_cross_talk() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("two-runs"));
    let presets = ["tuned-case1", "tuned-case2"];
    let args = |preset| ["--preset", preset, "--duration", "2", "--from", "1"];
    // Both runs start before either is waited for.
    let mut runs: Vec<Proc> = presets
        .iter()
        .map(|p| {
            let mut full = vec!["run", "--lockstep", "--json"];
            full.extend_from_slice(&args(p));
            Proc::spawn(&scratch, &format!("run-{p}"), NNCOMP, &full)
        })
        .collect();
    for run in &mut runs {
        run.wait_for_code(0);
    }
    let mut instances = Vec::new();
    for (preset, run) in presets.iter().zip(&runs) {
        let expected = sim(&scratch, &format!("sim-{preset}"), &args(preset));
        assert_same_tracking(&expected, &run.json_line(), &format!("concurrent {preset}"));
        let v = run.json();
        assert_eq!(v["preset"], *preset);
        check_lockstep_run_summary(&v);
        instances.push(v["instance"].as_str().expect("instance").to_owned());
    }
    assert_ne!(instances[0], instances[1]);
}

#[test]
fn two_instances_of_the_daemons_run_at_once_without_cross_talk() {
    let _ipc = shared();
    let names = [instance("pair-a"), instance("pair-b")];
    let scratch = Scratch::new(&names[0]);
    let presets = ["tuned-case1", "tuned-case2"];
    let args = |preset| ["--preset", preset, "--duration", "2", "--from", "1"];
    let mut plants = Vec::new();
    let mut controllers = Vec::new();
    for (name, preset) in names.iter().zip(presets) {
        plants.push(Proc::spawn(
            &scratch,
            &format!("plant-{preset}"),
            PLANT,
            &[
                "--instance",
                name,
                "--preset",
                preset,
                "--no-watchdog",
                "--json",
            ],
        ));
    }
    for (name, preset) in names.iter().zip(presets) {
        let mut full = vec!["--instance", name, "--lockstep", "--json"];
        full.extend_from_slice(&args(preset));
        controllers.push(Proc::spawn(
            &scratch,
            &format!("controller-{preset}"),
            CONTROLLER,
            &full,
        ));
    }
    for c in &mut controllers {
        c.wait_for_code(0);
    }
    for p in &mut plants {
        p.signal(libc::SIGTERM);
        p.wait_for_code(0);
    }
    for i in 0..2 {
        let expected = sim(&scratch, &format!("sim-{}", presets[i]), &args(presets[i]));
        assert_same_tracking(
            &expected,
            &controllers[i].json_line(),
            &format!("daemons {} on {}", presets[i], names[i]),
        );
        let c = controllers[i].json();
        let p = plants[i].json();
        assert_eq!(c["instance"], names[i].as_str());
        assert_eq!(p["instance"], names[i].as_str());
        assert_eq!(c["error"], Value::Null);
        assert_eq!(p["error"], Value::Null);
        // A command of the other instance would show up in these counts.
        let cycles = u64_of(&c, "cycles");
        assert_eq!(u64_of(&p, "commands_applied"), cycles, "{p}");
        assert!(u64_of(&p, "commands_received") <= cycles + 1, "{p}");
        assert!(u64_of(&p, "samples") <= cycles + 1, "{p}");
    }
}

/// A fresh plant and controller on `name`: a 1 s lockstep run that must
/// end cleanly and equal `nncomp sim --duration 1` exactly.
fn fresh_pair_equals_sim(scratch: &Scratch, name: &str) {
    let args = [
        "--preset",
        "tuned-case1",
        "--duration",
        "1",
        "--from",
        "0.5",
    ];
    let mut plant = Proc::spawn(
        scratch,
        "fresh-plant",
        PLANT,
        &["--instance", name, "--no-watchdog", "--json"],
    );
    let mut full = vec!["--instance", name, "--lockstep", "--json"];
    full.extend_from_slice(&args);
    let mut controller = Proc::spawn(scratch, "fresh-controller", CONTROLLER, &full);
    controller.wait_for_code(0);
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let expected = sim(scratch, "fresh-sim", &args);
    assert_same_tracking(&expected, &controller.json_line(), "restarted pair");
    let c = controller.json();
    assert_eq!(c["error"], Value::Null, "{c}");
    assert_eq!(u64_of(&c, "cycles"), 1000);
    assert_eq!(u64_of(&c, "plant_lost_events"), 0);
    let p = plant.json();
    assert_eq!(u64_of(&p, "commands_applied"), 1000, "{p}");
    assert_eq!(p["error"], Value::Null, "{p}");
}

/// A plant and a long lockstep controller on `name`, already computing.
fn start_long_pair(scratch: &Scratch, name: &str) -> (Proc, Proc) {
    start_long_pair_in(scratch, name, "lockstep")
}

/// [`start_long_pair`] with the controller in `mode` (`lockstep` or
/// `realtime`).
fn start_long_pair_in(scratch: &Scratch, name: &str, mode: &str) -> (Proc, Proc) {
    let config = scratch.write("fast-log.toml", FAST_LOG);
    let plant = Proc::spawn(
        scratch,
        "plant",
        PLANT,
        &["--instance", name, "--json", "--log-format", "json"],
    );
    let mut controller = Proc::spawn(
        scratch,
        "controller",
        CONTROLLER,
        &controller_args(name, mode, "3600", &config),
    );
    wait_mid_run(&mut controller);
    (plant, controller)
}

/// The controller's promise after losing a lockstep plant: status 1 on its
/// own, one plant-lost event, an error naming the plant.
fn check_plant_lost(controller: &mut Proc) {
    controller.wait_for_code(1);
    let v = controller.json();
    assert_eq!(u64_of(&v, "plant_lost_events"), 1, "{v}");
    let error = v["error"].as_str().unwrap_or_default();
    assert!(error.contains("plant lost"), "error: {v}");
    // The plant was killed and reaped: iceoryx2 sees its node as dead.
    assert!(error.contains("its process is gone"), "error: {v}");
    assert_eq!(v["mode"], "lockstep");
    let cycles = u64_of(&v, "cycles");
    assert!(cycles > 0 && cycles < 3_600_000, "{v}");
}

/// The iceoryx2 node of the `role` daemon killed as `pid` is still there:
/// a process killed with `kill -9` cannot remove it.
fn assert_stale_node(role: &str, name: &str, pid: u32) {
    assert!(
        !node_dirs(role, name, pid).is_empty(),
        "no stale iceoryx2 node of the killed {role} under {ICEORYX2_NODES}"
    );
}

/// A restart after `kill -9`: a fresh pair on `name` equals `nncomp sim`
/// ([`fresh_pair_equals_sim`]), and starting it removed the stale node of
/// each killed daemon in `killed` (role, pid).
fn restart_cleans_up(scratch: &Scratch, name: &str, killed: &[(&str, u32)]) {
    for &(role, pid) in killed {
        eprintln!(
            "stale node of the killed {role} still present before the restart: {}",
            !node_dirs(role, name, pid).is_empty()
        );
    }
    fresh_pair_equals_sim(scratch, name);
    for &(role, pid) in killed {
        assert!(
            node_dirs(role, name, pid).is_empty(),
            "the killed {role}'s node was not cleaned up by the restart"
        );
    }
}

#[test]
fn restart_after_kill_9_of_the_plant_works() {
    let _ipc = exclusive();
    let name = instance("k9-plant");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    let plant_pid = plant.pid();
    plant.kill_9_and_reap();
    assert_stale_node("plant", &name, plant_pid);
    // The survivor is left to notice on its own (a SIGTERM now would race
    // with the detection and only test the signal path).
    check_plant_lost(&mut controller);
    restart_cleans_up(&scratch, &name, &[("plant", plant_pid)]);
}

#[test]
fn restart_after_kill_9_of_the_controller_works() {
    let _ipc = exclusive();
    let name = instance("k9-ctrl");
    let scratch = Scratch::new(&name);
    // A real-time controller: it has a deadline, so the plant's watchdog
    // guards it (a lockstep one has none, see the next test).
    let (mut plant, mut controller) = start_long_pair_in(&scratch, &name, "realtime");
    let controller_pid = controller.pid();
    controller.kill_9_and_reap();
    assert_stale_node("controller", &name, controller_pid);
    // Commands stop: the plant's watchdog takes over with the safe torque.
    plant.wait_for_log("the watchdog trip", |line| {
        log_event(line, WATCHDOG_TRIP).is_some()
    });
    plant.signal(libc::SIGTERM);
    let status = plant.wait();
    eprintln!("surviving plant after SIGTERM: {status}");
    let p = plant.json();
    assert!(u64_of(&p, "watchdog_trips") >= 1, "{p}");
    assert!(u64_of(&p, "safe_torque_cycles") >= 1, "{p}");
    assert!(u64_of(&p, "commands_applied") > 0, "{p}");
    restart_cleans_up(&scratch, &name, &[("controller", controller_pid)]);
}

/// A lockstep controller's commands carry `NO_DEADLINE`: the follow
/// plant's watchdog (on, by default) is not armed for them, so after a
/// `kill -9` the plant stands still and republishes instead of taking the
/// clock, whatever time passes (docs/CONTRACT.md, "Watchdog"); a new
/// controller then pairs and runs.
#[test]
fn killing_a_lockstep_controller_leaves_a_follow_plant_standing() {
    let _ipc = exclusive();
    let name = instance("k9-lock");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    controller.kill_9_and_reap();
    std::thread::sleep(std::time::Duration::from_millis(200));
    let config = scratch.write("fast-log-2.toml", FAST_LOG);
    let mut next = Proc::spawn(
        &scratch,
        "controller-2",
        CONTROLLER,
        &controller_args(&name, "lockstep", "0.5", &config),
    );
    next.wait_for_code(0);
    assert_eq!(u64_of(&next.json(), "cycles"), 500, "{}", next.dump());
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let p = plant.json();
    for key in ["watchdog_trips", "held_cycles"] {
        assert_eq!(u64_of(&p, key), 0, "{key}: {p}");
    }
    assert_eq!(u64_of(&p, "pairings"), 2, "{p}");
}

#[test]
fn restart_after_kill_9_of_both_daemons_works() {
    let _ipc = exclusive();
    let name = instance("k9-both");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    let (plant_pid, controller_pid) = (plant.pid(), controller.pid());
    controller.kill_9_and_reap();
    plant.kill_9_and_reap();
    // Nobody survived to clean up: both nodes are stale.
    assert_stale_node("plant", &name, plant_pid);
    assert_stale_node("controller", &name, controller_pid);
    restart_cleans_up(
        &scratch,
        &name,
        &[("plant", plant_pid), ("controller", controller_pid)],
    );
}

#[test]
fn controller_reports_a_lost_plant() {
    let _ipc = shared();
    let name = instance("lost");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    plant.kill_9_and_reap();
    check_plant_lost(&mut controller);
    let v = controller.json();
    assert_eq!(v["instance"], name.as_str());
}

#[test]
fn a_bad_config_stops_before_anything_starts() {
    let _ipc = shared();
    let name = instance("badcfg");
    let scratch = Scratch::new(&name);
    // (text, key, value, read by the plant, read by the controller): each
    // daemon validates the sections it reads; `nncomp run` all of them.
    for (text, key, value, plant_reads, controller_reads) in [
        (
            "[controller]\nk_d = -1.5\n",
            "controller.k_d",
            "-1.5",
            false,
            true,
        ),
        (
            "[plant]\nsafe_damping_nm_s = -2.0\n",
            "plant.safe_damping_nm_s",
            "-2",
            true,
            false,
        ),
        (
            "[run]\nsample_period_s = 0.5\n",
            "run.sample_period_s",
            "0.5",
            true,
            true,
        ),
    ] {
        let bad = scratch.write("bad.toml", text);
        let names_key = |p: &Proc| {
            let err = p.stderr();
            assert!(
                err.contains(&format!("`{key}` = {value}")),
                "the error does not name `{key}` = {value}\n{}",
                p.dump()
            );
        };

        let mut run = Proc::spawn(
            &scratch,
            "run",
            NNCOMP,
            &[
                "run",
                "--lockstep",
                "--json",
                "--duration",
                "1",
                "--config",
                &bad,
            ],
        );
        let status = run.wait();
        assert!(!status.success(), "{}", run.dump());
        names_key(&run);
        assert!(run.stdout().trim().is_empty(), "{}", run.dump());
        // The daemons inherit nncomp's stderr: had one started, its log
        // would be here.
        for started in ["plant running", "controller running", "iceoryx2"] {
            assert!(!run.stderr().contains(started), "{}", run.dump());
        }

        if plant_reads {
            let mut plant = Proc::spawn(
                &scratch,
                "plant",
                PLANT,
                &["--instance", &name, "--config", &bad, "--json"],
            );
            plant.wait_for_code(2);
            names_key(&plant);
        }
        if !controller_reads {
            assert!(!any_node_of(&name), "a daemon of {name} opened its ports");
            continue;
        }
        let mut controller = Proc::spawn(
            &scratch,
            "controller",
            CONTROLLER,
            &[
                "--instance",
                &name,
                "--lockstep",
                "--config",
                &bad,
                "--json",
            ],
        );
        controller.wait_for_code(2);
        names_key(&controller);
        assert!(!any_node_of(&name), "a daemon of {name} opened its ports");
    }
}

#[test]
fn sigterm_stops_both_daemons_cleanly() {
    let _ipc = exclusive();
    let name = instance("sigterm");
    let scratch = Scratch::new(&name);
    let config = scratch.write("fast-log.toml", FAST_LOG);
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &["--instance", &name, "--json", "--log-format", "json"],
    );
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &controller_args(&name, "realtime", "60", &config),
    );
    wait_mid_run(&mut controller);
    controller.signal(libc::SIGTERM);
    controller.wait_for_code(0);
    let c = controller.json();
    let cycles = u64_of(&c, "cycles");
    assert!(cycles > 0 && cycles < 60_000, "{c}");
    assert_eq!(c["mode"], "realtime");
    assert_eq!(c["error"], Value::Null, "{c}");

    // The controller's last act was a disabled command, published before it
    // exited; the plant takes it within microseconds of the wake-up. The
    // pause only keeps a stalled plant from being stopped before it has
    // read it (nothing else shows that it has; no time is asserted).
    std::thread::sleep(std::time::Duration::from_millis(200));
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let p = plant.json();
    assert_eq!(p["error"], Value::Null, "{p}");
    assert!(u64_of(&p, "commands_disabled") >= 1, "{p}");
    assert!(u64_of(&p, "safe_torque_cycles") >= 1, "{p}");
    assert!(u64_of(&p, "commands_applied") <= cycles, "{p}");
    assert!(u64_of(&p, "commands_applied") > 0, "{p}");
}

#[test]
fn a_controller_with_an_infinite_duration_runs_until_stopped() {
    let _ipc = exclusive();
    let name = instance("forever");
    let scratch = Scratch::new(&name);
    let config = scratch.write("fast-log.toml", FAST_LOG);
    // Recording needs a finite run: refused before anything starts.
    let mut args = controller_args(&name, "realtime", "inf", &config);
    let csv = scratch.path("forever.csv").display().to_string();
    args.extend_from_slice(&["--csv", &csv]);
    let mut refused = Proc::spawn(&scratch, "controller-csv", CONTROLLER, &args);
    refused.wait_for_code(2);
    let stderr = refused.stderr();
    assert!(
        stderr.contains("run.duration_s") && stderr.contains("inf"),
        "{stderr}"
    );

    let mut plant = Proc::spawn(&scratch, "plant", PLANT, &plant_args(&name, "realtime"));
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &controller_args(&name, "realtime", "inf", &config),
    );
    wait_mid_run(&mut controller);
    controller.signal(libc::SIGTERM);
    controller.wait_for_code(0);
    let c = controller.json();
    assert_eq!(c["error"], Value::Null, "{c}");
    let cycles = u64_of(&c, "cycles");
    assert!(cycles > 0, "{c}");
    // The timing events: windows while running, one for the whole run at
    // the end, each with its statistics as structured fields.
    let events: Vec<Value> = controller
        .stderr()
        .lines()
        .filter_map(|line| log_event(line, "controller timing"))
        .collect();
    let scopes = |scope: &str| events.iter().filter(|e| e["scope"] == scope).count();
    assert!(scopes("window") >= 1, "{events:?}");
    assert_eq!(scopes("run"), 1, "{events:?}");
    let last = events.last().expect("a timing event");
    assert_eq!(last["scope"], "run", "the whole run's event comes last");
    assert_eq!(last["cycles"].as_u64(), Some(cycles), "{last}");
    // The fields README.md lists for log collectors.
    for field in [
        "cycles",
        "wake_lateness_p50_us",
        "wake_lateness_p99_us",
        "wake_lateness_p999_us",
        "wake_lateness_max_us",
        "execution_p50_us",
        "execution_p99_us",
        "execution_p999_us",
        "execution_max_us",
        "exec_receive_p99_us",
        "exec_law_p99_us",
        "exec_publish_p99_us",
        "state_age_p50_us",
        "round_trip_p50_us",
        "round_trip_p99_us",
        "period_p99_us",
        "period_max_us",
        "deadline_misses",
        "skipped_periods",
        "states_stale",
    ] {
        assert!(
            events.iter().all(|e| e[field].is_number()),
            "`{field}` missing from a timing event: {events:?}"
        );
    }
    // The summary says how long it ran, not `inf` (JSON has no infinity).
    assert_eq!(c["duration_s"].as_f64(), Some(cycles as f64 * 1e-3), "{c}");
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
}

#[test]
fn nncomp_run_with_an_infinite_duration_stops_cleanly_on_sigterm() {
    let _ipc = exclusive();
    let scratch = Scratch::new(&instance("run-forever"));
    let mut run = Proc::spawn(
        &scratch,
        "run-forever",
        NNCOMP,
        &["run", "--realtime", "--json", "--duration", "inf"],
    );
    // The daemons' logs come through `nncomp run`'s stderr.
    run.wait_for_log("a timing window", |line| {
        line.contains("controller timing") && line.contains("window")
    });
    run.signal(libc::SIGTERM);
    run.wait_for_code(0);
    let v = run.json();
    assert_eq!(v["error"], Value::Null, "{v}");
    let cycles = u64_of(&v, "cycles");
    assert!(cycles > 0, "{v}");
    assert_eq!(v["duration_s"].as_f64(), Some(cycles as f64 * 1e-3), "{v}");
    assert_eq!(v["plant"]["error"], Value::Null, "{v}");
}
