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

mod support {
    use std::collections::BTreeMap;
    use std::fs::File;
    use std::os::unix::process::ExitStatusExt;
    use std::path::PathBuf;
    use std::process::{Child, Command, ExitStatus, Stdio};
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::sync::{PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};
    use std::time::{Duration, Instant};

    use serde_json::Value;

    pub const NNCOMP: &str = env!("CARGO_BIN_EXE_nncomp");
    pub const PLANT: &str = env!("CARGO_BIN_EXE_nncomp-plant");
    pub const CONTROLLER: &str = env!("CARGO_BIN_EXE_nncomp-controller");

    /// Upper bound for anything to finish: only there so that a hang fails
    /// the test instead of blocking it forever. Not a timing assertion.
    pub const HANG: Duration = Duration::from_secs(60);

    /// Where iceoryx2 (default configuration) keeps one directory per node.
    pub const ICEORYX2_NODES: &str = "/tmp/iceoryx2/nodes";

    static IPC: RwLock<()> = RwLock::new(());

    /// Taken by tests that may run alongside others.
    pub fn shared() -> RwLockReadGuard<'static, ()> {
        IPC.read().unwrap_or_else(PoisonError::into_inner)
    }

    /// Taken by tests that must run alone (see the file's comment).
    pub fn exclusive() -> RwLockWriteGuard<'static, ()> {
        IPC.write().unwrap_or_else(PoisonError::into_inner)
    }

    /// A unique instance name: test process id, a counter, the clock's
    /// nanoseconds (against pid reuse across runs) and a short label.
    pub fn instance(label: &str) -> String {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let name = format!("t-{}-{n}-{nanos}-{label}", std::process::id());
        assert!(name.len() <= 64, "instance name too long: {name}");
        name
    }

    /// A scratch directory for one test: stdout/stderr files, configs. Kept
    /// when the test fails, removed when it passes.
    pub struct Scratch(PathBuf);

    impl Scratch {
        pub fn new(instance: &str) -> Self {
            let dir = std::env::temp_dir().join(format!("nncomp-two-process-{instance}"));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("create the scratch directory");
            Self(dir)
        }

        pub fn path(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }

        pub fn write(&self, name: &str, text: &str) -> String {
            let path = self.path(name);
            std::fs::write(&path, text).expect("write a scratch file");
            path.display().to_string()
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            if std::thread::panicking() {
                eprintln!("scratch files kept in {}", self.0.display());
            } else {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    /// A child process whose stdout and stderr go to files. Dropping it
    /// stops and reaps the child if it still runs, so a failing test never
    /// leaves a process behind (see [`Proc::put_down`]).
    pub struct Proc {
        label: String,
        graceful: bool,
        child: Child,
        out: PathBuf,
        err: PathBuf,
        status: Option<ExitStatus>,
    }

    impl Proc {
        pub fn spawn(scratch: &Scratch, label: &str, program: &str, args: &[&str]) -> Self {
            let out = scratch.path(&format!("{label}.stdout"));
            let err = scratch.path(&format!("{label}.stderr"));
            let child = Command::new(program)
                .args(args)
                .stdin(Stdio::null())
                .stdout(File::create(&out).expect("create the stdout file"))
                .stderr(File::create(&err).expect("create the stderr file"))
                .spawn()
                .unwrap_or_else(|e| panic!("cannot start {program}: {e}"));
            Self {
                label: label.to_owned(),
                // `nncomp run` has children of its own: stopped by SIGTERM,
                // it stops them; by SIGKILL it would leave them running.
                graceful: program == NNCOMP,
                child,
                out,
                err,
                status: None,
            }
        }

        /// Ends a child that is still running, and reaps it: SIGTERM first
        /// (and a while to act on it) for `nncomp run`, then SIGKILL.
        fn put_down(&mut self) {
            if self.exited() {
                return;
            }
            if self.graceful {
                // SAFETY: kill(2) on our own child, which has not been reaped.
                unsafe { libc::kill(self.pid() as libc::pid_t, libc::SIGTERM) };
                let until = Instant::now() + Duration::from_secs(15);
                while !self.exited() && Instant::now() < until {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            if !self.exited() {
                let _ = self.child.kill();
                if let Ok(status) = self.child.wait() {
                    self.status = Some(status);
                }
            }
        }

        pub fn pid(&self) -> u32 {
            self.child.id()
        }

        /// Whether it has exited (and then it is reaped).
        pub fn exited(&mut self) -> bool {
            if self.status.is_none() {
                if let Ok(Some(status)) = self.child.try_wait() {
                    self.status = Some(status);
                }
            }
            self.status.is_some()
        }

        /// Sends `signal`; never to a reaped child, whose pid may be reused.
        pub fn signal(&mut self, signal: i32) {
            assert!(
                !self.exited(),
                "{} exited before it could be signalled\n{}",
                self.label,
                self.dump()
            );
            // SAFETY: kill(2) on our own child, which has not been reaped.
            let rc = unsafe { libc::kill(self.pid() as libc::pid_t, signal) };
            assert_eq!(rc, 0, "kill({}, {signal}) failed", self.pid());
        }

        /// Waits for the exit (reaping the child). A child still running
        /// after [`HANG`] is killed and the test fails.
        pub fn wait(&mut self) -> ExitStatus {
            let until = Instant::now() + HANG;
            while !self.exited() {
                if Instant::now() > until {
                    self.put_down();
                    panic!(
                        "{} (pid {}) did not exit within {HANG:?}\n{}",
                        self.label,
                        self.pid(),
                        self.dump()
                    );
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            self.status.expect("exited")
        }

        /// Waits and requires exit status `code`.
        pub fn wait_for_code(&mut self, code: i32) {
            let status = self.wait();
            assert_eq!(
                status.code(),
                Some(code),
                "{} ended with {status}, expected status {code}\n{}",
                self.label,
                self.dump()
            );
        }

        /// SIGKILL, then reap: an unreaped zombie still looks alive to
        /// iceoryx2.
        pub fn kill_9_and_reap(&mut self) {
            self.signal(libc::SIGKILL);
            let status = self.wait();
            assert_eq!(status.signal(), Some(libc::SIGKILL), "{}", self.dump());
        }

        pub fn stdout(&self) -> String {
            std::fs::read_to_string(&self.out).unwrap_or_default()
        }

        pub fn stderr(&self) -> String {
            std::fs::read_to_string(&self.err).unwrap_or_default()
        }

        /// The JSON summary line the process printed on stdout (the last
        /// line that is a JSON object).
        pub fn json_line(&self) -> String {
            self.stdout()
                .lines()
                .rev()
                .find(|l| serde_json::from_str::<Value>(l).is_ok_and(|v| v.is_object()))
                .map(str::to_owned)
                .unwrap_or_else(|| panic!("{} printed no JSON object\n{}", self.label, self.dump()))
        }

        pub fn json(&self) -> Value {
            serde_json::from_str(&self.json_line()).expect("parsed once already")
        }

        /// Polls the stderr log until a line satisfies `found`; fails if the
        /// process exits first or after [`HANG`].
        pub fn wait_for_log(&mut self, what: &str, found: impl Fn(&str) -> bool) {
            assert!(
                self.poll_log(HANG, &found),
                "{} did not log {what} within {HANG:?}\n{}",
                self.label,
                self.dump()
            );
        }

        /// Polls the stderr log for up to `limit`; whether a line satisfied
        /// `found`. Fails if the process exits first.
        pub fn poll_log(&mut self, limit: Duration, found: impl Fn(&str) -> bool) -> bool {
            let until = Instant::now() + limit;
            loop {
                if self.stderr().lines().any(&found) {
                    return true;
                }
                assert!(
                    !self.exited(),
                    "{} exited while its log was watched\n{}",
                    self.label,
                    self.dump()
                );
                if Instant::now() > until {
                    return false;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }

        /// Label, pid, status, stdout and the end of stderr, for messages.
        pub fn dump(&self) -> String {
            let err = self.stderr();
            let tail: String = {
                let chars: Vec<char> = err.chars().collect();
                chars[chars.len().saturating_sub(4000)..].iter().collect()
            };
            format!(
                "--- {} (pid {}, {:?}) stdout:\n{}\n--- stderr (end):\n{tail}",
                self.label,
                self.child.id(),
                self.status,
                self.stdout()
            )
        }
    }

    impl Drop for Proc {
        fn drop(&mut self) {
            self.put_down();
        }
    }

    /// Runs a command to its end and requires exit status 0.
    pub fn run_ok(scratch: &Scratch, label: &str, program: &str, args: &[&str]) -> Proc {
        let mut p = Proc::spawn(scratch, label, program, args);
        p.wait_for_code(0);
        p
    }

    /// `nncomp sim --json` with `args`; its JSON line.
    pub fn sim(scratch: &Scratch, label: &str, args: &[&str]) -> String {
        let mut full = vec!["sim", "--json"];
        full.extend_from_slice(args);
        run_ok(scratch, label, NNCOMP, &full).json_line()
    }

    /// A log line of `--log-format json` whose `message` is `message`.
    pub fn log_event(line: &str, message: &str) -> Option<Value> {
        let v: Value = serde_json::from_str(line).ok()?;
        (v["message"] == message).then_some(v)
    }

    /// The plant's log message when its watchdog trips.
    pub const WATCHDOG_TRIP: &str = "no command within the watchdog time: applying the safe torque";

    /// A controller config that logs its timing window every 20 ms of wall
    /// time, so that a test can see that cycles are being computed.
    pub const FAST_LOG: &str = "[controller]\nlog_interval_s = 0.02\n";

    /// Waits until the controller (started with `--config FAST_LOG` and
    /// `--log-format json`) has logged a window with cycles computed.
    pub fn wait_mid_run(controller: &mut Proc) {
        controller.wait_for_log("a timing window with cycles", |line| {
            log_event(line, "controller timing").is_some_and(|v| {
                v["scope"] == "window" && v["cycles"].as_u64().is_some_and(|c| c > 0)
            })
        });
    }

    /// The raw text of each top-level value of a JSON object, so that
    /// numbers can be compared by their exact decimal text (serde_json's
    /// default parser is not guaranteed to round-trip every f64; the std
    /// parser is correctly rounded).
    pub fn top_level_raw(text: &str) -> BTreeMap<String, String> {
        let b = text.trim().as_bytes();
        let text = text.trim();
        let skip_ws = |mut i: usize| {
            while i < b.len() && b[i].is_ascii_whitespace() {
                i += 1;
            }
            i
        };
        // End (exclusive) of the string starting at the quote `b[i]`.
        let string_end = |mut i: usize| {
            i += 1;
            while b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i + 1
        };
        let value_end = |mut i: usize| {
            let mut depth = 0usize;
            loop {
                match b[i] {
                    b'"' => {
                        i = string_end(i);
                        if depth == 0 {
                            return i;
                        }
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' if depth == 0 => return i,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return i + 1;
                        }
                    }
                    b',' if depth == 0 => return i,
                    _ => {}
                }
                i += 1;
            }
        };
        let mut out = BTreeMap::new();
        assert_eq!(b.first(), Some(&b'{'), "not a JSON object: {text}");
        let mut i = skip_ws(1);
        while b[i] != b'}' {
            let key_end = string_end(i);
            let key = text[i + 1..key_end - 1].to_owned();
            i = skip_ws(key_end);
            assert_eq!(b[i], b':', "malformed JSON: {text}");
            let start = skip_ws(i + 1);
            let end = value_end(start);
            out.insert(key, text[start..end].trim().to_owned());
            i = skip_ws(end);
            if b[i] == b',' {
                i = skip_ws(i + 1);
            }
        }
        out
    }

    /// Every key of `sim` (a `nncomp sim --json` line) must be in `other`
    /// with the identical value: equal as `serde_json::Value`, and numbers
    /// bit-equal as f64 read from their exact text.
    pub fn assert_same_tracking(sim: &str, other: &str, what: &str) {
        let sim_v: Value = serde_json::from_str(sim).expect("sim JSON");
        let other_v: Value = serde_json::from_str(other).expect("other JSON");
        let sim_map = sim_v.as_object().expect("sim prints an object");
        let other_map = other_v.as_object().expect("an object");
        for key in ["cycles", "position_error_rms_m", "force_error_rms_n", "nn"] {
            assert!(sim_map.contains_key(key), "sim has no `{key}`: {sim}");
        }
        let sim_raw = top_level_raw(sim);
        let other_raw = top_level_raw(other);
        let mut diffs = Vec::new();
        for (key, value) in sim_map {
            let Some(theirs) = other_map.get(key) else {
                diffs.push(format!("`{key}` missing (sim: {value})"));
                continue;
            };
            if theirs != value {
                diffs.push(format!("`{key}`: sim {value}, here {theirs}"));
                continue;
            }
            if value.is_number() {
                let bits = |raw: Option<&String>| {
                    raw.and_then(|t| t.parse::<f64>().ok())
                        .map(f64::to_bits)
                        .unwrap_or_else(|| panic!("`{key}` is not a number in its text"))
                };
                let (a, b) = (bits(sim_raw.get(key)), bits(other_raw.get(key)));
                if a != b {
                    diffs.push(format!(
                        "`{key}`: sim {} ({a:#018x}), here {} ({b:#018x})",
                        sim_raw[key], other_raw[key]
                    ));
                }
            }
        }
        assert!(
            diffs.is_empty(),
            "{what}: {} key(s) differ from `nncomp sim`:\n  {}\nsim:  {sim}\nhere: {other}",
            diffs.len(),
            diffs.join("\n  ")
        );
    }

    pub fn u64_of(v: &Value, key: &str) -> u64 {
        v[key]
            .as_u64()
            .unwrap_or_else(|| panic!("`{key}` is not an unsigned integer in {v}"))
    }

    /// The iceoryx2 node directories whose `iox2_node.details` names node
    /// `nncomp-<role>-<instance>` of process `pid`.
    pub fn node_dirs(role: &str, instance: &str, pid: u32) -> Vec<PathBuf> {
        let name_line = format!("name = \"nncomp-{role}-{instance}\"");
        let pid_line = format!("process = {pid}");
        let Ok(entries) = std::fs::read_dir(ICEORYX2_NODES) else {
            return Vec::new();
        };
        entries
            .flatten()
            .map(|e| e.path())
            .filter(|dir| {
                let details = std::fs::read_to_string(dir.join("iox2_node.details"));
                details.is_ok_and(|d| {
                    d.lines().any(|l| l.trim() == name_line)
                        && d.lines().any(|l| l.trim() == pid_line)
                })
            })
            .collect()
    }

    /// Any iceoryx2 node of `instance`, of any role and process.
    pub fn any_node_of(instance: &str) -> bool {
        let Ok(entries) = std::fs::read_dir(ICEORYX2_NODES) else {
            return false;
        };
        entries.flatten().any(|e| {
            std::fs::read_to_string(e.path().join("iox2_node.details"))
                .is_ok_and(|d| d.contains(&format!("-{instance}\"")))
        })
    }
}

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
    for (preset, no_nn) in [
        ("tuned-case1", false),
        ("paper-case2", false),
        ("paper-case2", true),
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
        &[
            "--instance",
            name,
            "--lockstep",
            "--duration",
            "3600",
            "--json",
            "--config",
            &config,
            "--log-format",
            "json",
        ],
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

#[test]
fn restart_after_kill_9_of_the_plant_works() {
    let _ipc = exclusive();
    let name = instance("k9-plant");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    let plant_pid = plant.pid();
    plant.kill_9_and_reap();
    assert!(
        !node_dirs("plant", &name, plant_pid).is_empty(),
        "no stale iceoryx2 node of the killed plant under {ICEORYX2_NODES}"
    );
    // The survivor is left to notice on its own (a SIGTERM now would race
    // with the detection and only test the signal path).
    check_plant_lost(&mut controller);
    eprintln!(
        "stale node of the killed plant still present before the restart: {}",
        !node_dirs("plant", &name, plant_pid).is_empty()
    );
    fresh_pair_equals_sim(&scratch, &name);
    assert!(
        node_dirs("plant", &name, plant_pid).is_empty(),
        "the killed plant's node was not cleaned up by the restart"
    );
}

#[test]
fn restart_after_kill_9_of_the_controller_works() {
    let _ipc = exclusive();
    let name = instance("k9-ctrl");
    let scratch = Scratch::new(&name);
    let (mut plant, mut controller) = start_long_pair(&scratch, &name);
    let controller_pid = controller.pid();
    controller.kill_9_and_reap();
    assert!(
        !node_dirs("controller", &name, controller_pid).is_empty(),
        "no stale iceoryx2 node of the killed controller under {ICEORYX2_NODES}"
    );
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
    eprintln!(
        "stale node of the killed controller still present before the restart: {}",
        !node_dirs("controller", &name, controller_pid).is_empty()
    );
    fresh_pair_equals_sim(&scratch, &name);
    assert!(
        node_dirs("controller", &name, controller_pid).is_empty(),
        "the killed controller's node was not cleaned up by the restart"
    );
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
    assert!(!node_dirs("plant", &name, plant_pid).is_empty());
    assert!(!node_dirs("controller", &name, controller_pid).is_empty());
    fresh_pair_equals_sim(&scratch, &name);
    assert!(node_dirs("plant", &name, plant_pid).is_empty());
    assert!(node_dirs("controller", &name, controller_pid).is_empty());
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
    for (text, key, value) in [
        ("[controller]\nk_d = -1.5\n", "controller.k_d", "-1.5"),
        (
            "[run]\nsample_period_s = 0.5\n",
            "run.sample_period_s",
            "0.5",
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

        let mut plant = Proc::spawn(
            &scratch,
            "plant",
            PLANT,
            &["--instance", &name, "--config", &bad, "--json"],
        );
        plant.wait_for_code(2);
        names_key(&plant);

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
        &[
            "--instance",
            &name,
            "--realtime",
            "--duration",
            "60",
            "--json",
            "--config",
            &config,
            "--log-format",
            "json",
        ],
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
