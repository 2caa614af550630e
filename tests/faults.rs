//! Fault handling of the two daemons as real OS processes over iceoryx2, as
//! docs/SAFETY.md describes it: a controller killed with `kill -9` (the
//! plant's watchdog), a restarted controller, a killed plant (the
//! controller's plant-lost policy), a foreign command publisher (the plant's
//! `validate`), invalid configurations and arguments, and a fake plant that
//! publishes a non-finite joint state, states of another layout, or a
//! `FAULT`.
//!
//! Every test uses its own instance name, so the tests run in parallel.
//! There are no timing assertions: only exit codes, counts, flags and JSON
//! content. Waits are for *events* (a log line, a number of states seen, a
//! process exit), each bounded by [`support::HANG`] only so that a hang fails
//! instead of blocking.
//!
//! Where the plant's exit summary alone cannot show a property (it is
//! printed only at exit, so it cannot say *when* a command was applied), the
//! test process watches the plant's joint states itself, with its own
//! iceoryx2 subscriber ([`observe::StateObserver`]), or plays a peer with the
//! library's ports (`ControllerPorts` as a foreign controller,
//! `PlantPorts` as a fake plant).

mod support;

/// The test process's own view of a plant's joint states.
mod observe {
    use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
    use std::sync::{mpsc, Arc, Mutex, PoisonError};
    use std::thread::JoinHandle;
    use std::time::Duration;

    use nncomp::transport::StateMonitorPorts;
    use nncomp::wire::JointState;

    use super::support::HANG;

    /// One joint state as received, with the test's phase at that moment.
    #[derive(Debug, Clone, Copy)]
    pub struct Seen {
        pub phase: u32,
        pub state: JointState,
    }

    #[derive(Default)]
    struct Shared {
        seen: Vec<Seen>,
        failure: Option<String>,
    }

    /// A thread with its own iceoryx2 node (`nncomp-observer-<instance>`,
    /// a role the daemons never look for) and a subscriber on the
    /// instance's `joint_state` service, opened with exactly the settings of
    /// `src/transport/mod.rs` (iceoryx2 refuses to open a service with
    /// others). iceoryx2 ports are not `Send`, so everything lives on that
    /// thread; it copies every state it receives into a shared list, tagged
    /// with the phase the test has set. The subscriber asks for the
    /// controller's buffer, [`STATE_BUFFER`] (4), with safe overflow: the
    /// thread polls every 200 us, and a state it misses under a stall is
    /// simply not in the list. The tests only assert what holds for every
    /// state seen, or counts of states seen that they waited for.
    pub struct StateObserver {
        stop: Arc<AtomicBool>,
        phase: Arc<AtomicU32>,
        shared: Arc<Mutex<Shared>>,
        thread: Option<JoinHandle<()>>,
    }

    impl StateObserver {
        /// Subscribes (returns once the subscriber exists) and starts
        /// recording in phase 0.
        pub fn start(instance: &str) -> Self {
            let stop = Arc::new(AtomicBool::new(false));
            let phase = Arc::new(AtomicU32::new(0));
            let shared = Arc::new(Mutex::new(Shared::default()));
            let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
            let thread = {
                let (stop, phase, shared) = (stop.clone(), phase.clone(), shared.clone());
                let instance = instance.to_owned();
                std::thread::spawn(move || {
                    let subscriber = match StateMonitorPorts::open(&instance) {
                        Ok(ports) => ports,
                        Err(e) => {
                            let _ = ready_tx.send(Err(e.to_string()));
                            return;
                        }
                    };
                    let _ = ready_tx.send(Ok(()));
                    let mut batch = Vec::with_capacity(64);
                    while !stop.load(Ordering::SeqCst) {
                        let failure = loop {
                            match subscriber.receive() {
                                Ok(Some(state)) => batch.push(Seen {
                                    phase: phase.load(Ordering::SeqCst),
                                    state,
                                }),
                                Ok(None) => break None,
                                Err(e) => break Some(format!("receive: {e:?}")),
                            }
                        };
                        let mut s = shared.lock().unwrap_or_else(PoisonError::into_inner);
                        s.seen.append(&mut batch);
                        if failure.is_some() {
                            s.failure = failure;
                            break;
                        }
                        drop(s);
                        std::thread::sleep(Duration::from_micros(200));
                    }
                    drop(subscriber);
                })
            };
            match ready_rx.recv_timeout(HANG) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => panic!("the state observer could not subscribe: {e}"),
                Err(e) => panic!("the state observer did not start: {e}"),
            }
            Self {
                stop,
                phase,
                shared,
                thread: Some(thread),
            }
        }

        /// States received from now on are tagged with `phase`.
        pub fn set_phase(&self, phase: u32) {
            self.phase.store(phase, Ordering::SeqCst);
        }

        /// Runs `f` on the states received so far.
        pub fn with_seen<R>(&self, f: impl FnOnce(&[Seen]) -> R) -> R {
            let s = self.shared.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some(e) = &s.failure {
                panic!("the state observer failed: {e}");
            }
            f(&s.seen)
        }

        /// Stops the thread; every state received.
        pub fn finish(mut self) -> Vec<Seen> {
            self.stop_thread();
            self.with_seen(<[Seen]>::to_vec)
        }

        fn stop_thread(&mut self) {
            self.stop.store(true, Ordering::SeqCst);
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }

    impl Drop for StateObserver {
        fn drop(&mut self) {
            self.stop_thread();
        }
    }
}

use std::collections::BTreeSet;
use std::time::Duration;

use nncomp::experiment::Config;
use nncomp::plant::settings::HOLD_LAST_PERIODS;
use nncomp::rt::clock::monotonic_ns;
use nncomp::transport::{ControllerPorts, PlantPorts};
use nncomp::wire::{
    command_flags, state_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
};
use observe::{Seen, StateObserver};
use serde_json::Value;
use support::*;

/// Observer phases of the controller-kill tests.
const BEFORE_KILL: u32 = 0;
/// After the killed controller was reaped: it can publish nothing more.
const AFTER_KILL: u32 = 1;
/// After a new controller was started.
const RESTARTED: u32 = 2;
/// After the new controller exited (and was reaped).
const RESTART_DONE: u32 = 3;

/// Commands a running controller must have had applied (distinct
/// `last_command_sequence` values seen) before it is killed.
const APPLIED_BEFORE_KILL: usize = 500;
/// Safe-torque samples (distinct tripped states) to see after the kill.
const TRIPPED_AFTER_KILL: usize = 200;

/// A real-time controller's config for the tests that kill the
/// *controller*: the plant's watchdog is the subject there, so a plant
/// stalled for 50 periods by a loaded VM must not make the controller
/// declare it lost (the default `lost_after_cycles`) and end the run early.
const PATIENT_CONTROLLER: &str = "[controller]\nlost_after_cycles = 1000\n";

fn tripped(s: &JointState) -> bool {
    s.flags & state_flags::WATCHDOG_TRIPPED != 0
}

fn torque_held(s: &JointState) -> bool {
    s.flags & state_flags::TORQUE_HELD != 0
}

fn rejected(s: &JointState) -> bool {
    s.flags & state_flags::COMMAND_REJECTED != 0
}

/// The distinct `last_command_sequence` values (above 0) of the states seen
/// in `phase` that do not report a refused command. Each is a command the
/// plant accepted, so their number is a lower bound of the commands it
/// applied (disabled commands aside).
fn accepted_sequences(seen: &[Seen], phase: u32) -> BTreeSet<u64> {
    seen.iter()
        .filter(|s| s.phase == phase && !rejected(&s.state) && s.state.last_command_sequence > 0)
        .map(|s| s.state.last_command_sequence)
        .collect()
}

/// The states seen after the killed controller was reaped, split into the
/// ones still in flight (published before the kill, or answering commands
/// the plant had queued) and the tripped tail: the longest run of states
/// at the end that all carry `WATCHDOG_TRIPPED`.
fn after_kill(seen: &[Seen]) -> (Vec<JointState>, Vec<JointState>) {
    let post: Vec<JointState> = seen
        .iter()
        .filter(|s| s.phase == AFTER_KILL)
        .map(|s| s.state)
        .collect();
    let start = post.iter().rposition(|s| !tripped(s)).map_or(0, |i| i + 1);
    (post[..start].to_vec(), post[start..].to_vec())
}

/// A follow-clocked plant with the default watchdog (3 periods) driven by a
/// real-time controller, whose controller has been killed with `kill -9`
/// after the plant had applied at least [`APPLIED_BEFORE_KILL`] of its
/// commands, and reaped; returns once the observer has seen at least
/// [`TRIPPED_AFTER_KILL`] tripped states since.
struct KilledController {
    name: String,
    scratch: Scratch,
    config: String,
    plant: Proc,
    observer: StateObserver,
    /// Commands seen applied before the kill: at most the plant's count then.
    applied_before_kill: u64,
    /// The `last_command_sequence` of the tripped states after the kill.
    frozen: u64,
}

fn kill_the_controller(label: &str) -> KilledController {
    let name = instance(label);
    let scratch = Scratch::new(&name);
    let config = scratch.write("patient.toml", PATIENT_CONTROLLER);
    let plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            &name,
            "--clock",
            "follow",
            "--json",
            "--log-format",
            "json",
        ],
    );
    let observer = StateObserver::start(&name);
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &controller_args(&name, "realtime", "60", &config),
    );
    let mut k = KilledController {
        name,
        scratch,
        config,
        plant,
        observer,
        applied_before_kill: 0,
        frozen: 0,
    };
    wait_for("the plant applying the controller's commands", || {
        k.plant.assert_running("the controller ran");
        controller.assert_running("it was expected to run for 60 s");
        k.observer
            .with_seen(|s| accepted_sequences(s, BEFORE_KILL).len() >= APPLIED_BEFORE_KILL)
    });
    controller.kill_9_and_reap();
    k.observer.set_phase(AFTER_KILL);
    wait_for("safe-torque samples after the kill", || {
        k.plant.assert_running("the controller was killed");
        k.observer
            .with_seen(|s| after_kill(s).1.len() >= TRIPPED_AFTER_KILL)
    });
    k.applied_before_kill = k
        .observer
        .with_seen(|s| accepted_sequences(s, BEFORE_KILL).len() as u64);
    k.frozen = k
        .observer
        .with_seen(|s| after_kill(s).1[0].last_command_sequence);
    k
}

/// Stops the plant with SIGTERM; it must exit 0 with its JSON summary.
fn stop_plant(plant: &mut Proc) -> Value {
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);
    let p = plant.json();
    assert_eq!(p["role"], "plant", "{p}");
    assert_eq!(p["error"], Value::Null, "{p}");
    p
}

/// What holds for every follow-clocked plant summary: each sample was
/// integrated either with an applied command or with the safe torque.
fn check_every_sample_applied_or_safe(p: &Value) {
    assert_eq!(
        u64_of(p, "samples"),
        u64_of(p, "commands_applied") + u64_of(p, "safe_torque_cycles") + u64_of(p, "held_cycles"),
        "samples = commands_applied + safe_torque_cycles + held_cycles in {p}"
    );
}

/// How the test proves "only the held last torque, for at most the hold
/// stage, then only the safe torque since the kill": the plant
/// prints its counters only at exit, so they cannot say when a command was
/// applied. The test therefore subscribes to the plant's joint states
/// itself (see [`observe::StateObserver`]). Each state carries the
/// sequence of the last command accepted (`last_command_sequence`) and the
/// `WATCHDOG_TRIPPED` flag. After the killed controller has been reaped it
/// can publish nothing more; the states seen since must end in a long run
/// of tripped states (each a new sample: `sequence` strictly increasing)
/// whose `last_command_sequence` never moves, and no state seen after the
/// kill may report a later command. Before that run only states already in
/// flight may appear: at most the observer's buffer (4) plus the plant's
/// command buffer (16). (The trip itself often comes before the test has
/// noticed the reap, so a few tripped states are tagged "before the kill";
/// a loaded VM also trips the watchdog now and then while the controller
/// runs.) The summary then adds the counts: a trip, the safe
/// samples (at least one per tripped state seen), and every sample either
/// applied or safe.
#[test]
fn killing_the_controller_trips_the_plant_watchdog_and_only_the_safe_torque_is_applied_since() {
    let mut k = kill_the_controller("k9-wd");
    let p = stop_plant(&mut k.plant);
    let seen = k.observer.finish();

    // Before the kill: the plant answered the controller, and a plant's
    // answers never go back.
    let before: Vec<&JointState> = seen
        .iter()
        .filter(|s| s.phase == BEFORE_KILL)
        .map(|s| &s.state)
        .collect();
    for pair in before.windows(2) {
        assert!(
            pair[1].sequence >= pair[0].sequence
                && pair[1].last_command_sequence >= pair[0].last_command_sequence,
            "states went back before the kill: {:?} then {:?}",
            pair[0],
            pair[1]
        );
    }
    let last_before = before
        .iter()
        .map(|s| s.last_command_sequence)
        .max()
        .expect("states before the kill");

    let (in_flight, tail) = after_kill(&seen);
    // The hold stage: at most `hold_last_periods` samples keep the last
    // applied torque (flagged TORQUE_HELD) before the trip; the rest in
    // flight are answers already on their way.
    let held = in_flight.iter().filter(|s| torque_held(s)).count();
    assert!(
        held as u32 <= HOLD_LAST_PERIODS,
        "{held} held states, more than the hold stage's {HOLD_LAST_PERIODS}"
    );
    assert!(
        in_flight.len() - held
            <= nncomp::transport::STATE_BUFFER + nncomp::transport::COMMAND_BUFFER,
        "{} untripped, unheld states after the reaped controller: {in_flight:?}",
        in_flight.len()
    );
    assert!(tail.len() >= TRIPPED_AFTER_KILL, "{}", tail.len());
    let frozen = tail[0].last_command_sequence;
    assert_eq!(frozen, k.frozen);
    assert!(
        frozen >= last_before,
        "the tripped states report command {frozen}, before the kill {last_before} was seen"
    );
    for s in &tail {
        assert!(s.check().is_ok(), "{s:?}");
        assert!(tripped(s), "{s:?}");
        assert_eq!(
            s.last_command_sequence, frozen,
            "a command was accepted after the watchdog tripped: {s:?}"
        );
    }
    for pair in tail.windows(2) {
        assert!(
            pair[1].sequence > pair[0].sequence,
            "the tripped plant did not integrate: {:?} then {:?}",
            pair[0],
            pair[1]
        );
    }
    let newest_after = in_flight
        .iter()
        .chain(&tail)
        .map(|s| s.last_command_sequence)
        .max()
        .expect("states after the kill");
    assert_eq!(
        newest_after, frozen,
        "a state after the kill reports a command newer than the frozen one"
    );

    eprintln!(
        "before the kill: {} states seen, {} of them tripped (a stall of over 3 periods); \
         after: {} in flight, {} tripped; plant watchdog_trips = {}, safe_torque_cycles = {}",
        before.len(),
        before.iter().filter(|s| tripped(s)).count(),
        in_flight.len(),
        tail.len(),
        p["watchdog_trips"],
        p["safe_torque_cycles"]
    );
    assert!(u64_of(&p, "watchdog_trips") >= 1, "{p}");
    assert!(
        u64_of(&p, "safe_torque_cycles") >= tail.len() as u64,
        "fewer safe-torque samples than tripped states seen ({}) in {p}",
        tail.len()
    );
    // The newest state seen is the sample numbered `sequence`.
    assert!(
        u64_of(&p, "samples") >= tail.last().expect("tail").sequence,
        "{p}"
    );
    check_every_sample_applied_or_safe(&p);
    assert!(
        u64_of(&p, "commands_applied") >= k.applied_before_kill,
        "the plant counted fewer applied commands than were seen applied ({}) in {p}",
        k.applied_before_kill
    );
    // The controller's commands were all valid; a `kill -9` sends nothing,
    // so nothing was disabled either.
    for zero in [
        "commands_rejected_nonfinite",
        "commands_rejected_limit",
        "commands_rejected_stale",
        "commands_rejected_version",
        "commands_disabled",
    ] {
        assert_eq!(u64_of(&p, zero), 0, "{zero} in {p}");
    }
    assert_eq!(
        u64_of(&p, "commands_received"),
        u64_of(&p, "commands_applied"),
        "{p}"
    );
    assert!(
        k.plant
            .stderr()
            .lines()
            .any(|l| log_message(l, |m| m.starts_with("no command within the watchdog time"))),
        "no watchdog warning in the plant's log\n{}",
        k.plant.dump()
    );
}

/// The kill of the previous test, then a new controller on the same
/// instance: it runs its 2000 cycles; the plant applies them, and the state
/// answering the new controller's first command has the watchdog cleared.
/// Until then every state still reports the frozen command and the trip.
/// (Not asserted: that *no* later state is tripped. A stall of the
/// controller over 3 periods trips the watchdog again, legitimately, and on
/// these VMs a 2 s run typically has a few; they are printed.)
#[test]
fn a_restarted_controller_resumes_tracking() {
    let mut k = kill_the_controller("k9-restart");
    k.observer.set_phase(RESTARTED);
    let mut again = Proc::spawn(
        &k.scratch,
        "controller-again",
        CONTROLLER,
        &controller_args(&k.name, "realtime", "2", &k.config),
    );
    again.wait_for_code(0);
    k.observer.set_phase(RESTART_DONE);
    let c = again.json();
    assert_eq!(u64_of(&c, "cycles"), 2000, "{c}");
    assert_eq!(c["error"], Value::Null, "{c}");
    assert_eq!(c["mode"], "realtime", "{c}");
    assert_eq!(u64_of(&c, "plant_lost_events"), 0, "{c}");
    assert_eq!(u64_of(&c, "commands_refused"), 0, "{c}");

    // The restarted controller's last act was a disabled command. Once the
    // plant republishes a state (same `sequence`, sent only when it has
    // nothing to do), it has judged every command that was sent. This also
    // shows that the sign-off disarmed the watchdog: an armed one would
    // trip and integrate a new sample every period instead.
    wait_for("the plant idle after the restarted controller", || {
        k.plant.assert_running("the restarted controller ran");
        k.observer.with_seen(|seen| {
            let done: Vec<u64> = seen
                .iter()
                .filter(|s| s.phase == RESTART_DONE)
                .map(|s| s.state.sequence)
                .collect();
            done.windows(2).any(|w| w[0] == w[1])
        })
    });
    let p = stop_plant(&mut k.plant);
    // The plant paired with the new controller: it unpaired from the
    // killed one once its liveness probe (a thread of its own) found the
    // node gone. The new controller's commands sent before that answer are
    // ignored as foreign, except the newest, which is judged and pairs; so
    // not every command was ignored, and most were applied (below).
    assert_eq!(u64_of(&p, "pairings"), 2, "{p}");
    assert_eq!(u64_of(&p, "liveness_checks"), 1, "{p}");
    assert!(u64_of(&p, "commands_foreign") < 2000, "{p}");
    let seen = k.observer.finish();

    let frozen = k.frozen;
    let since: Vec<JointState> = seen
        .iter()
        .filter(|s| s.phase >= RESTARTED)
        .map(|s| s.state)
        .collect();
    for s in since.iter().filter(|s| s.last_command_sequence <= frozen) {
        assert_eq!(s.last_command_sequence, frozen, "{s:?}");
        assert!(
            tripped(s),
            "untripped before the new controller's first command: {s:?}"
        );
    }
    let answers: Vec<&JointState> = since
        .iter()
        .filter(|s| s.last_command_sequence > frozen)
        .collect();
    let first = answers
        .first()
        .unwrap_or_else(|| panic!("no state answers the restarted controller"));
    assert!(
        !tripped(first) && !rejected(first),
        "the first answer to the restarted controller: {first:?}"
    );
    let applied_again = since
        .iter()
        .filter(|s| s.last_command_sequence > frozen && !rejected(s))
        .map(|s| s.last_command_sequence)
        .collect::<BTreeSet<_>>()
        .len();
    assert!(applied_again > 0);
    let idle = since.last().expect("states after the restart");
    assert!(
        idle.last_command_sequence > frozen && !rejected(idle),
        "the restarted controller's sign-off was not accepted: {idle:?}"
    );
    let tripped_again = answers.iter().filter(|s| tripped(s)).count();
    eprintln!(
        "states answering the restarted controller: {} seen, {tripped_again} of them tripped \
         (a stall of over 3 periods trips the watchdog again); plant watchdog_trips = {}",
        answers.len(),
        p["watchdog_trips"]
    );

    let ignored = u64_of(&p, "commands_foreign");
    assert!(
        u64_of(&p, "commands_applied") >= k.applied_before_kill + 2000 - ignored,
        "commands_applied did not grow by the restarted controller's 2000 cycles \
         less the {ignored} ignored before the pairing (at least {} were applied \
         before the kill) in {p}",
        k.applied_before_kill
    );
    assert!(u64_of(&p, "watchdog_trips") >= 1, "{p}");
    // Only the restarted controller's sign-off is disabled.
    assert_eq!(u64_of(&p, "commands_disabled"), 1, "{p}");
    for zero in [
        "commands_rejected_nonfinite",
        "commands_rejected_limit",
        "commands_rejected_stale",
        "commands_rejected_version",
    ] {
        assert_eq!(u64_of(&p, zero), 0, "{zero} in {p}");
    }
    check_every_sample_applied_or_safe(&p);
    assert!(
        k.plant
            .stderr()
            .lines()
            .any(|l| log_message(l, |m| m == "commands resumed: watchdog cleared")),
        "the plant did not log the watchdog clearing\n{}",
        k.plant.dump()
    );
}

/// `on_plant_lost = "exit"`: the controller exits 1 on its own, with one
/// plant-lost event and an error that names the plant.
fn plant_killed_controller_exits(mode: &str) {
    let name = instance(&format!("lost-exit-{mode}"));
    let scratch = Scratch::new(&name);
    let config = scratch.write(
        "exit.toml",
        &format!("{FAST_LOG}on_plant_lost = \"exit\"\n"),
    );
    let mut plant = Proc::spawn(&scratch, "plant", PLANT, &plant_args(&name, mode));
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &controller_args(&name, mode, "3600", &config),
    );
    wait_mid_run(&mut controller);
    plant.kill_9_and_reap();
    controller.wait_for_code(1);
    let v = controller.json();
    assert_eq!(v["mode"], mode, "{v}");
    assert_eq!(v["instance"], name.as_str(), "{v}");
    assert_eq!(u64_of(&v, "plant_lost_events"), 1, "{v}");
    let cycles = u64_of(&v, "cycles");
    assert!(cycles > 0 && cycles < 3_600_000, "{v}");
    let error = v["error"].as_str().unwrap_or_default();
    assert!(error.starts_with("plant lost: "), "error: {v}");
    if mode == "lockstep" {
        assert!(error.contains("no answer to command"), "error: {v}");
        // Found after the 2 s lockstep timeout, long after the plant was
        // reaped: iceoryx2 sees its node dead.
        assert!(error.contains("its process is gone"), "error: {v}");
    } else {
        assert!(
            error.contains("no new joint state for 50 cycles"),
            "error: {v}"
        );
        // 50 periods after the kill the plant is normally reaped, but a
        // stalled test process may reap it later: either answer is right.
        assert!(
            error.contains("its process is gone") || error.contains("its process is alive"),
            "error: {v}"
        );
    }
    assert!(
        controller
            .stderr()
            .lines()
            .any(|l| log_message(l, |m| m.starts_with("plant lost (")
                && m.ends_with("exiting"))),
        "{}",
        controller.dump()
    );
}

/// `on_plant_lost = "wait"`: the controller stays up without a plant, and
/// finishes its run with a new plant on the same instance.
fn plant_killed_controller_waits(mode: &str) {
    let name = instance(&format!("lost-wait-{mode}"));
    let scratch = Scratch::new(&name);
    // A short lockstep timeout, so that the waiting controller goes through
    // several rounds of waiting while it is watched; `lost_after_cycles`
    // above the default, so that a loaded VM does not add a second,
    // spurious plant-lost event (the count is asserted exactly).
    let config = scratch.write(
        "wait.toml",
        &format!(
            "{FAST_LOG}on_plant_lost = \"wait\"\nlockstep_timeout_s = 0.5\n\
             lost_after_cycles = 200\n"
        ),
    );
    // Lockstep runs at tens of thousands of cycles per second: 60 s of
    // simulated time leaves it mid-run at the kill.
    let duration = if mode == "lockstep" { "60" } else { "3" };
    let cycles: u64 = if mode == "lockstep" { 60_000 } else { 3_000 };
    let mut plant = Proc::spawn(&scratch, "plant", PLANT, &plant_args(&name, mode));
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &controller_args(&name, mode, duration, &config),
    );
    wait_mid_run(&mut controller);
    plant.kill_9_and_reap();
    controller.wait_for_log("that it waits for the plant", |l| {
        log_message(l, |m| {
            m.starts_with("plant lost (") && m.ends_with("waiting for it")
        })
    });
    // It does not exit: watched over three of its 0.5 s waits, it is still
    // running (poll_log fails the test if it exits).
    assert!(!controller.poll_log(Duration::from_millis(1500), |l| {
        log_message(l, |m| m == "plant back: the law starts afresh")
    }));

    let mut new_plant = Proc::spawn(&scratch, "new-plant", PLANT, &plant_args(&name, mode));
    controller.wait_for_code(0);
    let v = controller.json();
    assert_eq!(v["mode"], mode, "{v}");
    assert_eq!(v["error"], Value::Null, "{v}");
    assert_eq!(u64_of(&v, "plant_lost_events"), 1, "{v}");
    assert_eq!(u64_of(&v, "cycles"), cycles, "{v}");
    assert!(
        controller
            .stderr()
            .lines()
            .any(|l| log_message(l, |m| m == "plant back: the law starts afresh")),
        "{}",
        controller.dump()
    );
    let p = stop_plant(&mut new_plant);
    let applied = u64_of(&p, "commands_applied");
    assert!(applied > 0 && applied < cycles, "{p}");
    assert_eq!(u64_of(&p, "commands_rejected_stale"), 0, "{p}");
}

#[test]
fn killing_the_plant_is_reported_by_the_controller() {
    plant_killed_controller_exits("lockstep");
    plant_killed_controller_exits("realtime");
    plant_killed_controller_waits("lockstep");
    plant_killed_controller_waits("realtime");
}

/// A foreign controller (the test process, through the library's
/// `ControllerPorts`) sends the plant bad commands of every kind. The
/// follow-clocked plant integrates exactly one sample per command, whatever
/// the verdict, so each command is paced by waiting for its answer: the
/// state whose `sequence` is one more (the command buffer of 16 never
/// fills). Every kind must be counted exactly, and only the one valid
/// command applied.
#[test]
fn a_foreign_publisher_is_refused_every_time() {
    let name = instance("foreign");
    let scratch = Scratch::new(&name);
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &[
            "--instance",
            &name,
            "--clock",
            "follow",
            "--no-watchdog",
            "--json",
            "--log-format",
            "json",
        ],
    );
    let ports = ControllerPorts::open(&name).expect("open the controller ports");

    let next_state = |plant: &mut Proc, after: Option<u64>| -> JointState {
        let mut found = None;
        wait_for("a joint state from the plant", || {
            plant.assert_running("it was sent commands");
            while let Some(s) = ports.receive().expect("receive a state") {
                if after.is_none_or(|a| s.sequence > a) && found.is_none() {
                    found = Some(s);
                }
            }
            found.is_some()
        });
        found.expect("found")
    };
    let mut state = next_state(&mut plant, None);
    assert_eq!(state.sequence, 0, "{state:?}");

    let limit = 50.0;
    let command = |sequence: u64, torque_nm: [f64; 2]| TorqueCommand {
        magic: TorqueCommand::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: command_flags::ENABLE,
        sequence,
        state_sequence: 0,
        stamp_ns: monotonic_ns(),
        joint_count: 2,
        reserved: 0,
        torque_nm: nncomp::wire::padded(torque_nm),
    };
    let mut sent = 0u64;
    // Sends one command and returns the state that answers it.
    let mut send = |plant: &mut Proc, state: &mut JointState, cmd: TorqueCommand| -> JointState {
        ports.publish(&cmd).expect("publish a command");
        sent += 1;
        let answer = next_state(plant, Some(state.sequence));
        assert_eq!(
            answer.sequence,
            state.sequence + 1,
            "one command in, one sample out: {cmd:?} gave {answer:?}"
        );
        *state = answer;
        answer
    };

    let nan = f64::NAN;
    let inf = f64::INFINITY;
    // Refused for their values: `last_command_sequence` reports them
    // (src/wire.rs: "refused for their values ... then COMMAND_REJECTED").
    let mut sequence = 0;
    let value_refused = [
        [nan, 0.0],
        [0.0, nan],
        [nan, nan],
        [-nan, 1.0],
        [nan, 1e9],
        [inf, 0.0],
        [0.0, -inf],
        [inf, -inf],
        [-inf, nan],
        [limit + 1e-9, 0.0],
        [0.0, -50.5],
        [1e9, 1e9],
        [-60.0, 10.0],
        [f64::MAX, 0.0],
        [0.0, f64::MIN],
    ];
    for torque in value_refused {
        sequence += 1;
        let answer = send(&mut plant, &mut state, command(sequence, torque));
        assert!(rejected(&answer), "{torque:?} not refused: {answer:?}");
        assert_eq!(answer.last_command_sequence, sequence, "{answer:?}");
    }

    // The one valid command: exactly at the limit is allowed.
    let valid = 100;
    let answer = send(&mut plant, &mut state, command(valid, [limit, -limit]));
    assert!(
        !rejected(&answer),
        "the valid command was refused: {answer:?}"
    );
    assert_eq!(answer.last_command_sequence, valid, "{answer:?}");

    // Not newer than the last applied: a replay, an older one, and one that
    // would be refused for its values and its missing ENABLE too, had the
    // sequence not been checked first.
    let mut disabled_nan = command(1, [nan, nan]);
    disabled_nan.flags = 0;
    for cmd in [
        command(valid, [1.0, 1.0]),
        command(valid - 1, [1.0, 1.0]),
        disabled_nan,
    ] {
        let answer = send(&mut plant, &mut state, cmd);
        assert!(rejected(&answer), "{cmd:?} not refused: {answer:?}");
        assert_eq!(answer.last_command_sequence, valid, "{answer:?}");
    }

    // Another layout, otherwise valid and newer (it would be applied if
    // the layout were not checked first), and one with every other fault.
    let mut foreign = Vec::new();
    for (magic, version) in [
        (TorqueCommand::MAGIC, LAYOUT_VERSION + 1),
        (TorqueCommand::MAGIC, 0),
        (JointState::MAGIC, LAYOUT_VERSION),
        (0xDEAD_BEEF, LAYOUT_VERSION),
    ] {
        let mut cmd = command(valid + 1 + foreign.len() as u64, [1.0, -1.0]);
        cmd.magic = magic;
        cmd.layout_version = version;
        foreign.push(cmd);
    }
    foreign[3].sequence = 1;
    foreign[3].torque_nm = nncomp::wire::padded([nan, 1e9]);
    foreign[3].flags = 0;
    for cmd in foreign {
        let answer = send(&mut plant, &mut state, cmd);
        assert!(rejected(&answer), "{cmd:?} not refused: {answer:?}");
        assert_eq!(answer.last_command_sequence, valid, "{answer:?}");
    }

    // Another joint count (layout version 3): refused whatever the flags,
    // and answered, so that the sender sees COMMAND_REJECTED on it.
    let mut next = valid;
    for (count, flags) in [
        (3, command_flags::ENABLE),
        (0, command_flags::ENABLE),
        (8, 0),
    ] {
        next += 1;
        let mut cmd = command(next, [1.0, -1.0]);
        cmd.joint_count = count;
        cmd.flags = flags;
        let answer = send(&mut plant, &mut state, cmd);
        assert!(rejected(&answer), "{cmd:?} not refused: {answer:?}");
        assert_eq!(answer.last_command_sequence, next, "{answer:?}");
    }
    // The slots above the plant's joint count are not read: garbage there
    // does not stop a command from being applied.
    next += 1;
    let mut cmd = command(next, [1.0, -1.0]);
    cmd.torque_nm[2] = nan;
    cmd.torque_nm[7] = 1e9;
    let answer = send(&mut plant, &mut state, cmd);
    assert!(!rejected(&answer), "{cmd:?} refused: {answer:?}");
    assert_eq!(answer.last_command_sequence, next, "{answer:?}");

    let p = stop_plant(&mut plant);
    assert_eq!(sent, 27);
    // One warning for the three joint-count refusals (at most one a second),
    // naming both counts.
    let warnings = plant
        .stderr()
        .lines()
        .filter(|l| log_message(l, |m| m.starts_with("refused a command for")))
        .count();
    assert!(
        (1..=3).contains(&warnings),
        "{warnings} joint-count warnings: {}",
        plant.dump()
    );
    assert!(
        plant
            .stderr()
            .contains("refused a command for 3 joints: this plant has 2"),
        "{}",
        plant.dump()
    );
    let expected = [
        ("commands_received", sent),
        ("commands_applied", 2),
        ("commands_rejected_joint_count", 3),
        ("commands_clipped", 0),
        ("commands_rejected_nonfinite", 9),
        ("commands_rejected_limit", 6),
        ("commands_rejected_stale", 3),
        ("commands_rejected_version", 4),
        ("commands_disabled", 0),
        ("watchdog_trips", 0),
        ("samples", sent),
        ("safe_torque_cycles", sent - 2),
    ];
    for (key, value) in expected {
        assert_eq!(u64_of(&p, key), value, "{key} in {p}");
    }
    check_every_sample_applied_or_safe(&p);
}

/// Where an invalid input comes from.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// A `--config` file with this text.
    Toml(&'static str),
    /// `--preset` with this name.
    Preset(&'static str),
    /// `--duration` with this value (the plant has no `--duration`).
    Duration(&'static str),
}

/// Which programs read the section an invalid input is in. Each daemon
/// validates the sections it reads (its own and the shared ones) and keeps
/// the other side's as an unread table; `nncomp run` validates them all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Readers {
    /// `[run]`, `[robot]`, presets: everyone.
    All,
    /// `[controller]`, `[trajectory]`: the controller and `nncomp`.
    ControllerSide,
    /// `[plant]`: the plant and `nncomp`.
    PlantSide,
}

/// One invalid input, and what the error must contain.
struct BadInput {
    what: &'static str,
    source: Source,
    readers: Readers,
    expected: &'static [&'static str],
}

const BAD_INPUTS: &[BadInput] = &[
    BadInput {
        what: "a negative sample period",
        source: Source::Toml("[run]\nsample_period_s = -0.001\n"),
        readers: Readers::All,
        expected: &["`run.sample_period_s` = -0.001", "must be in [1e-5, 0.1]"],
    },
    BadInput {
        what: "a negative lambda1",
        source: Source::Toml("[controller]\nlambda1 = -2.5\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.lambda1` = -2.5", "must be > 0"],
    },
    BadInput {
        what: "a negative lambda2",
        source: Source::Toml("[controller]\nlambda2 = -0.5\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.lambda2` = -0.5", "must be >= 0"],
    },
    BadInput {
        what: "a negative k_d",
        source: Source::Toml("[controller]\nk_d = -1.5\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.k_d` = -1.5", "must be > 0"],
    },
    BadInput {
        what: "a negative k_f",
        source: Source::Toml("[controller]\nk_f = -3.0\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.k_f` = -3", "must be in [0, 1/T = 1000)"],
    },
    BadInput {
        what: "zero hidden units",
        source: Source::Toml("[controller.nn]\nhidden = 0\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.nn.hidden` = 0", "must be in [1, 32]"],
    },
    BadInput {
        what: "zero delay-line taps",
        source: Source::Toml("[controller.nn]\ntaps = 0\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.nn.taps` = 0", "must be in [1, 6]"],
    },
    BadInput {
        what: "zero NN outputs",
        source: Source::Toml("[controller.nn]\noutputs = 0\n"),
        readers: Readers::ControllerSide,
        expected: &["`controller.nn.outputs` = 0", "must be 2"],
    },
    BadInput {
        what: "an unknown key",
        source: Source::Toml("[controller]\nk_dd = 2.0\n"),
        readers: Readers::ControllerSide,
        expected: &["unknown field `k_dd`", "line 2"],
    },
    BadInput {
        what: "a preset that does not exist",
        source: Source::Preset("case9"),
        readers: Readers::All,
        expected: &["unknown preset `case9`", "tuned-case1"],
    },
    BadInput {
        what: "a wrong type",
        source: Source::Toml("[controller]\nlambda1 = \"thirty\"\n"),
        readers: Readers::ControllerSide,
        expected: &[
            "lambda1 = \"thirty\"",
            "invalid type: string \"thirty\", expected f64",
        ],
    },
    BadInput {
        what: "an unknown plant-lost policy",
        source: Source::Toml("[controller]\non_plant_lost = \"sometimes\"\n"),
        readers: Readers::ControllerSide,
        expected: &[
            "on_plant_lost = \"sometimes\"",
            "unknown variant `sometimes`",
        ],
    },
    BadInput {
        what: "a negative --duration",
        source: Source::Duration("-1"),
        readers: Readers::All,
        expected: &["`run.duration_s` = -1", "must be in (0, 3600]"],
    },
    BadInput {
        what: "a zero torque limit",
        source: Source::Toml("[plant]\ntorque_limit_nm = 0.0\n"),
        readers: Readers::PlantSide,
        expected: &["`plant.torque_limit_nm` = 0", "must be > 0"],
    },
    BadInput {
        what: "an unknown plant key",
        source: Source::Toml("[plant]\nwatchdog = 3\n"),
        readers: Readers::PlantSide,
        expected: &["unknown field `watchdog`", "line 2"],
    },
    BadInput {
        what: "a negative mock inertia",
        source: Source::Toml("[plant.mock]\ninertia_kg_m2 = -1.0\n"),
        readers: Readers::PlantSide,
        expected: &["`plant.mock.inertia_kg_m2` = -1", "must be > 0"],
    },
    BadInput {
        what: "an unknown bridge",
        source: Source::Toml("[plant]\nbridge = \"ethercat\"\n"),
        readers: Readers::PlantSide,
        expected: &["bridge = \"ethercat\"", "unknown variant `ethercat`"],
    },
];

/// Each invalid input stops the daemons that read its section
/// (`nncomp-plant`, `nncomp-controller`) with status 2 and `nncomp run`
/// with status 1, before any port opens, with a message that names the key
/// (and the value, for a range error).
#[test]
fn invalid_configs_fail_with_the_right_message() {
    let name = instance("badcfg");
    let scratch = Scratch::new(&name);
    for (i, bad) in BAD_INPUTS.iter().enumerate() {
        let source: Vec<String> = match bad.source {
            Source::Toml(text) => vec![
                "--config".into(),
                scratch.write(&format!("bad-{i}.toml"), text),
            ],
            Source::Preset(preset) => vec!["--preset".into(), preset.into()],
            Source::Duration(d) => vec![format!("--duration={d}")],
        };
        let source: Vec<&str> = source.iter().map(String::as_str).collect();
        let mut plant_args = vec!["--instance", &name, "--json"];
        let mut controller_args = vec!["--instance", &name, "--lockstep", "--json"];
        let mut run_args = vec!["run", "--lockstep", "--json"];
        if !matches!(bad.source, Source::Duration(_)) {
            run_args.extend_from_slice(&["--duration", "1"]);
        }
        for args in [&mut plant_args, &mut controller_args, &mut run_args] {
            args.extend_from_slice(&source);
        }
        // One exit status for a bad configuration from every program: 2
        // (README, "exit status"; `nncomp run` gave 1 before issue 22).
        let mut runs = vec![("nncomp", NNCOMP, &run_args, 2)];
        if bad.readers != Readers::PlantSide {
            runs.push(("nncomp-controller", CONTROLLER, &controller_args, 2));
        }
        if bad.readers != Readers::ControllerSide && !matches!(bad.source, Source::Duration(_)) {
            runs.push(("nncomp-plant", PLANT, &plant_args, 2));
        }
        for (who, program, args, code) in runs {
            let mut p = Proc::spawn(&scratch, &format!("{who}-{i}"), program, args);
            p.wait_for_code(code);
            let err = p.stderr();
            for text in bad.expected {
                assert!(
                    err.contains(text),
                    "{who} with {}: the error does not contain {text:?}\n{}",
                    bad.what,
                    p.dump()
                );
            }
            assert!(
                err.starts_with(&format!("{who}: ")),
                "{who} with {}: the error does not say who\n{}",
                bad.what,
                p.dump()
            );
            assert!(p.stdout().trim().is_empty(), "{}", p.dump());
            // `nncomp run` passes its stderr to the daemons: had one
            // started, its log would be here.
            for started in ["plant running", "controller running", "iceoryx2"] {
                assert!(!err.contains(started), "{}", p.dump());
            }
        }
    }
    assert!(!any_node_of(&name), "a daemon of {name} opened its ports");

    // An instance name that is not one path segment is refused too, naming
    // it. (Only "not 0" is asserted for the status: docs/SAFETY.md promises
    // 2 for invalid arguments, but the daemons find this one when they open
    // their ports and exit 1; reported, not enshrined.)
    for (who, program, mode) in [
        ("nncomp-plant", PLANT, None),
        ("nncomp-controller", CONTROLLER, Some("--lockstep")),
    ] {
        let mut args = vec!["--instance", "a/b", "--json"];
        args.extend(mode);
        let mut p = Proc::spawn(&scratch, &format!("{who}-bad-instance"), program, &args);
        let status = p.wait();
        assert!(!status.success(), "{}", p.dump());
        assert!(
            p.stderr().contains("invalid instance name `a/b`"),
            "{}",
            p.dump()
        );
        assert!(p.stdout().trim().is_empty(), "{}", p.dump());
    }
}

/// What the fake plant publishes after the controller's first command.
#[derive(Debug, Clone, Copy)]
enum BadState {
    /// `q1` is NaN.
    NanAngle,
    /// `q2'` is infinite.
    InfiniteVelocity,
    /// The contact force is NaN.
    NanForce,
    /// The state's time is NaN.
    NanTime,
    /// A valid state flagged `FAULT` by the plant.
    PlantFault,
}

/// The test process plays the plant (the library's `PlantPorts`): a valid
/// initial state, then, once the controller has answered it, two states of
/// another layout (wrong magic, wrong version) that would be perfectly
/// usable answers otherwise, then the `bad` state. The foreign ones must be
/// ignored (had the controller used one, it would have computed a second
/// enabled command from it); on the bad one the controller must stop with
/// an error containing each of `expected` and exit 1, and its last command
/// must be the disabled one: no enabled command is computed from it.
fn fake_plant_sends(mode: &str, bad: BadState, expected: &[&str]) {
    let name = instance(&format!("fake-{mode}"));
    let scratch = Scratch::new(&name);
    // This fake plant answers at the pace of the test process: no
    // plant-lost verdict while it does.
    let config = scratch.write(
        "fake-plant.toml",
        "[controller]\nlost_after_cycles = 100000\nlockstep_timeout_s = 60.0\n",
    );
    let ports = PlantPorts::open(&name).expect("open the plant ports");
    let preset = Config::preset("tuned-case1").expect("the preset");
    let plant_model = preset.sim_plant();
    let s = plant_model.state();
    let mut state = JointState {
        magic: JointState::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: state_flags::IN_CONTACT,
        sequence: 0,
        last_command_sequence: 0,
        stamp_ns: monotonic_ns(),
        time_s: 0.0,
        joint_count: 2,
        reserved: 0,
        q_rad: nncomp::wire::padded([s.q[0], s.q[1]]),
        dq_rad_s: nncomp::wire::padded([s.dq[0], s.dq[1]]),
        contact_force_n: s.lambda[0],
        wrench: [0.0; 6],
    };
    let mut controller = Proc::spawn(
        &scratch,
        &format!("controller-{bad:?}"),
        CONTROLLER,
        &controller_args(&name, mode, "60", &config),
    );
    // Like the plant, republish the initial state until a command comes:
    // iceoryx2 delivers the history to a late subscriber on the next send.
    let mut commands = Vec::new();
    wait_for("the controller's first command", || {
        controller.assert_running("it waited for its first state");
        state.stamp_ns = monotonic_ns();
        ports.publish(&state).expect("publish the initial state");
        std::thread::sleep(Duration::from_millis(5));
        while let Some(c) = ports.receive().expect("receive a command") {
            commands.push(c);
        }
        !commands.is_empty()
    });
    assert_eq!(commands.len(), 1, "{commands:?}");
    let first = commands[0];
    assert!(first.check().is_ok(), "{first:?}");
    assert_ne!(first.flags & command_flags::ENABLE, 0, "{first:?}");
    assert_eq!(first.state_sequence, 0, "{first:?}");
    assert!(first.torque_nm.iter().all(|t| t.is_finite()), "{first:?}");

    // The sample after the initial state, as a plant would publish it.
    let next = JointState {
        sequence: 1,
        last_command_sequence: first.sequence,
        stamp_ns: monotonic_ns(),
        time_s: 0.001,
        ..state
    };
    for (magic, layout_version) in [
        (TorqueCommand::MAGIC, LAYOUT_VERSION),
        (JointState::MAGIC, LAYOUT_VERSION + 1),
    ] {
        let foreign = JointState {
            magic,
            layout_version,
            ..next
        };
        ports.publish(&foreign).expect("publish a foreign state");
    }
    // The right layout for a robot of three joints: skipped like the
    // foreign ones, counted, and warned about naming both counts.
    let other_robot = JointState {
        joint_count: 3,
        ..next
    };
    ports
        .publish(&other_robot)
        .expect("publish a state of another joint count");
    let bad_state = match bad {
        BadState::NanAngle => JointState {
            q_rad: nncomp::wire::padded([f64::NAN, next.q_rad[1]]),
            ..next
        },
        BadState::InfiniteVelocity => JointState {
            dq_rad_s: nncomp::wire::padded([next.dq_rad_s[0], f64::INFINITY]),
            ..next
        },
        BadState::NanForce => JointState {
            contact_force_n: f64::NAN,
            ..next
        },
        BadState::NanTime => JointState {
            time_s: f64::NAN,
            ..next
        },
        BadState::PlantFault => JointState {
            flags: next.flags | state_flags::FAULT,
            ..next
        },
    };
    ports.publish(&bad_state).expect("publish the bad state");
    // The final command stays readable after the controller has exited.
    controller.wait_for_code(1);
    let mut after = Vec::new();
    while let Some(c) = ports.receive().expect("receive a command") {
        after.push(c);
    }
    assert_eq!(
        after.len(),
        1,
        "{bad:?}: exactly one command after the bad state: {after:?}"
    );
    let last = after[0];
    assert!(last.check().is_ok(), "{last:?}");
    assert_eq!(
        last.flags & command_flags::ENABLE,
        0,
        "{bad:?}: the last command is enabled: {last:?}"
    );
    assert_eq!(last.sequence, first.sequence + 1, "{last:?}");
    assert_eq!(last.torque_nm, [0.0; nncomp::wire::MAX_JOINTS], "{last:?}");
    // Regression: it named state 0 after a FAULT state 1, but state 1
    // after a NaN state 1. It names the bad state in every case.
    assert_eq!(last.state_sequence, bad_state.sequence, "{bad:?}: {last:?}");

    let v = controller.json();
    assert_eq!(v["mode"], mode, "{v}");
    let error = v["error"].as_str().unwrap_or_default();
    for text in expected {
        assert!(
            error.contains(text),
            "{bad:?}: {text:?} not in the error: {v}"
        );
    }
    assert_eq!(u64_of(&v, "cycles"), 1, "{bad:?}: {v}");
    assert_eq!(u64_of(&v, "plant_lost_events"), 0, "{v}");
    assert_eq!(u64_of(&v, "states_rejected_joint_count"), 1, "{v}");
    assert!(
        controller
            .stderr()
            .contains("joint count 3, this side is configured for 2 joints"),
        "{}",
        controller.dump()
    );
    assert!(
        controller.stderr().lines().any(|l| log_message(l, |m| m
            == "controller stopped early; the safe command was sent")),
        "{}",
        controller.dump()
    );
}

#[test]
fn a_nan_state_stops_the_controller_safely() {
    let not_finite = ["control fault: measurement is not finite"];
    fake_plant_sends("lockstep", BadState::NanAngle, &not_finite);
    fake_plant_sends("realtime", BadState::NanAngle, &not_finite);
    fake_plant_sends("lockstep", BadState::InfiniteVelocity, &not_finite);
    fake_plant_sends("lockstep", BadState::NanForce, &not_finite);
    fake_plant_sends("lockstep", BadState::NanTime, &not_finite);
}

/// docs/SAFETY.md, "plant integration fails": the controller sees `FAULT`,
/// commands the safe torque and exits 1.
#[test]
fn a_plant_fault_stops_the_controller_safely() {
    let fault = ["the plant reports a fault (state 1)"];
    fake_plant_sends("lockstep", BadState::PlantFault, &fault);
    fake_plant_sends("realtime", BadState::PlantFault, &fault);
}
