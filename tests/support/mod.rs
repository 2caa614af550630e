//! Helpers shared by the integration tests that start the binaries as real
//! OS processes: unique instance names, scratch directories, a guard for a
//! child process (exit codes, its JSON summary, its log), the IPC lock of a
//! test binary, the bit-exact comparison with `nncomp sim`, and the iceoryx2
//! node files of an instance.
//!
//! `tests/support/mod.rs` is not a test crate of its own: each test file
//! that needs it says `mod support;`.

// Every test crate compiles its own copy of this module and uses only part of it.
#![allow(dead_code)]

pub mod conform;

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

/// Upper bound for anything to happen or finish: only there so that a hang
/// fails the test instead of blocking it forever. Not a timing assertion.
pub const HANG: Duration = Duration::from_secs(60);

/// Where iceoryx2 (default configuration) keeps one directory per node.
pub const ICEORYX2_NODES: &str = "/tmp/iceoryx2/nodes";

static IPC: RwLock<()> = RwLock::new(());

/// Taken by tests that may run alongside the others of their test binary.
pub fn shared() -> RwLockReadGuard<'static, ()> {
    IPC.read().unwrap_or_else(PoisonError::into_inner)
}

/// Taken by tests that must run alone in their test binary: iceoryx2
/// removes the files of *every* dead node whenever any node is created or
/// dropped, so a concurrent test could clean up the stale files a test of a
/// `kill -9` wants to find, and concurrent lockstep runs would load the
/// CPUs under a real-time test.
pub fn exclusive() -> RwLockWriteGuard<'static, ()> {
    IPC.write().unwrap_or_else(PoisonError::into_inner)
}

/// A unique instance name: the test crate's name, test process id, a
/// counter, the clock's nanoseconds (against pid reuse across runs) and a
/// short label.
pub fn instance(label: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let name = format!(
        "{}-{}-{n}-{nanos}-{label}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    );
    assert!(name.len() <= 64, "instance name too long: {name}");
    name
}

/// A scratch directory for one test: stdout/stderr files, configs. Kept
/// when the test fails, removed when it passes.
pub struct Scratch(PathBuf);

impl Scratch {
    /// `nncomp-<instance>` in the temporary directory, created empty.
    pub fn new(instance: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("nncomp-{instance}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the scratch directory");
        Self(dir)
    }

    /// The path of file `name` in the directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes file `name`; its path, as an argument for a command line.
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

/// A child process whose stdout and stderr go to files. Dropping it stops
/// and reaps the child if it still runs, so a failing test never leaves a
/// process behind (see [`Proc::put_down`]).
pub struct Proc {
    label: String,
    graceful: bool,
    child: Child,
    out: PathBuf,
    err: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Starts `program` with `args`; its output goes to `<label>.stdout`
    /// and `<label>.stderr` in `scratch`.
    pub fn spawn(scratch: &Scratch, label: &str, program: &str, args: &[&str]) -> Self {
        Self::start(scratch, label, Command::new(program).args(args))
    }

    /// Like [`Proc::spawn`], for a command set up further by the caller
    /// (its environment, say); stdin, stdout and stderr are set here.
    pub fn start(scratch: &Scratch, label: &str, command: &mut Command) -> Self {
        let program = command.get_program().to_string_lossy().into_owned();
        let out = scratch.path(&format!("{label}.stdout"));
        let err = scratch.path(&format!("{label}.stderr"));
        let child = command
            .stdin(Stdio::null())
            .stdout(File::create(&out).expect("create the stdout file"))
            .stderr(File::create(&err).expect("create the stderr file"))
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"));
        Self {
            label: label.to_owned(),
            // `nncomp run` has children of its own: stopped by SIGTERM, it
            // stops them; by SIGKILL it would leave them running.
            graceful: program == NNCOMP,
            child,
            out,
            err,
            status: None,
        }
    }

    /// Ends a child that is still running, and reaps it: SIGTERM first (and
    /// a while to act on it) for `nncomp`, then SIGKILL (by its pid).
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

    /// Fails the test if the process has already exited.
    pub fn assert_running(&mut self, while_what: &str) {
        assert!(
            !self.exited(),
            "{} exited while {while_what}\n{}",
            self.label,
            self.dump()
        );
    }

    /// Sends `signal`; never to a reaped child, whose pid may be reused.
    pub fn signal(&mut self, signal: i32) {
        self.assert_running("it was about to be signalled");
        // SAFETY: kill(2) on our own child, which has not been reaped.
        let rc = unsafe { libc::kill(self.pid() as libc::pid_t, signal) };
        assert_eq!(rc, 0, "kill({}, {signal}) failed", self.pid());
    }

    /// Waits for the exit (reaping the child). A child still running after
    /// [`HANG`] is killed and the test fails.
    pub fn wait(&mut self) -> ExitStatus {
        self.wait_within(HANG)
    }

    /// [`Self::wait`] with another limit than [`HANG`], for a long run.
    pub fn wait_within(&mut self, limit: Duration) -> ExitStatus {
        let until = Instant::now() + limit;
        while !self.exited() {
            if Instant::now() > until {
                self.put_down();
                panic!(
                    "{} (pid {}) did not exit within {limit:?}\n{}",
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

    /// SIGKILL, then reap: an unreaped zombie still looks alive to iceoryx2.
    pub fn kill_9_and_reap(&mut self) {
        self.signal(libc::SIGKILL);
        let status = self.wait();
        assert_eq!(status.signal(), Some(libc::SIGKILL), "{}", self.dump());
    }

    /// Everything it has written on stdout so far.
    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }

    /// Everything it has written on stderr (its log) so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.err).unwrap_or_default()
    }

    /// The JSON summary line the process printed on stdout (the last line
    /// that is a JSON object), as printed.
    pub fn json_line(&self) -> String {
        self.stdout()
            .lines()
            .rev()
            .find(|l| serde_json::from_str::<Value>(l).is_ok_and(|v| v.is_object()))
            .map(str::to_owned)
            .unwrap_or_else(|| panic!("{} printed no JSON object\n{}", self.label, self.dump()))
    }

    /// The JSON summary the process printed on stdout, parsed.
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
            self.assert_running("its log was watched");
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

/// Starts `nncomp record --instance NAME --csv CSV --idle-timeout 1` and
/// waits until its subscriber exists (it says so), so that it sees the
/// run's samples from the start (a late one would start with the last 1000
/// samples, tests/monitoring.rs).
pub fn start_recorder(scratch: &Scratch, instance: &str, csv: &std::path::Path) -> Proc {
    let mut recorder = Proc::spawn(
        scratch,
        "recorder",
        NNCOMP,
        &[
            "record",
            "--instance",
            instance,
            "--csv",
            csv.to_str().expect("utf-8 path"),
            "--idle-timeout",
            "1",
        ],
    );
    recorder.wait_for_log("the recorder subscribed", |line| {
        line.starts_with("recording ")
    });
    recorder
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

/// A log line of `--log-format json` whose `message` satisfies `is`; the
/// whole line, parsed.
pub fn log_record(line: &str, is: impl Fn(&str) -> bool) -> Option<Value> {
    let v: Value = serde_json::from_str(line).ok()?;
    v["message"].as_str().is_some_and(is).then_some(v)
}

/// Whether `line` is a log line of `--log-format json` whose `message`
/// satisfies `is`.
pub fn log_message(line: &str, is: impl Fn(&str) -> bool) -> bool {
    log_record(line, is).is_some()
}

/// A log line of `--log-format json` whose `message` is `message`.
pub fn log_event(line: &str, message: &str) -> Option<Value> {
    log_record(line, |m| m == message)
}

/// The plant's log message when its watchdog trips.
pub const WATCHDOG_TRIP: &str = "no command within the watchdog time: applying the safe torque";

/// A controller config that logs its timing window every 20 ms of wall
/// time, so that a test can see that cycles are being computed. It ends
/// in the `[controller]` table: more keys of that table may follow.
pub const FAST_LOG: &str = "[controller]\nlog_interval_s = 0.02\n";

/// Waits until the controller (started with a config beginning with
/// [`FAST_LOG`], and `--log-format json`) has logged a window with cycles
/// computed.
pub fn wait_mid_run(controller: &mut Proc) {
    controller.wait_for_log("a timing window with cycles", |line| {
        log_event(line, "controller timing")
            .is_some_and(|v| v["scope"] == "window" && v["cycles"].as_u64().is_some_and(|c| c > 0))
    });
}

/// Plant arguments for a controller in `mode`: without a deadline on the
/// controller, lockstep runs turn the watchdog off (as `nncomp run` does).
pub fn plant_args<'a>(name: &'a str, mode: &str) -> Vec<&'a str> {
    let mut args = vec!["--instance", name, "--json", "--log-format", "json"];
    if mode == "lockstep" {
        args.push("--no-watchdog");
    }
    args
}

/// Controller arguments for `mode` (`lockstep` or `realtime`) on `name`,
/// `duration` s with the config file `config`, a JSON summary and JSON
/// logs.
pub fn controller_args<'a>(
    name: &'a str,
    mode: &'a str,
    duration: &'a str,
    config: &'a str,
) -> Vec<&'a str> {
    let flag = if mode == "lockstep" {
        "--lockstep"
    } else {
        "--realtime"
    };
    vec![
        "--instance",
        name,
        flag,
        "--duration",
        duration,
        "--json",
        "--config",
        config,
        "--log-format",
        "json",
    ]
}

/// Calls `done` every few ms until it returns true; fails after [`HANG`].
pub fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let until = Instant::now() + HANG;
    while !done() {
        assert!(
            Instant::now() < until,
            "{what} did not happen within {HANG:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Watches the joint states of instance `id` (as a monitor) until its
/// clock passes `seconds`; the largest change of any joint angle from the
/// first state seen to the last, rad, and the last state's time, s.
pub fn joints_moved_until(id: &str, seconds: f64) -> (f64, f64) {
    let monitor = nncomp::transport::StateMonitorPorts::open(id).expect("monitor ports");
    let mut first: Option<[f64; 8]> = None;
    let (mut last, mut time_s) = ([0.0; 8], 0.0);
    wait_for(&format!("the plant's clock to pass {seconds} s"), || {
        while let Ok(Some(s)) = monitor.receive() {
            first.get_or_insert(s.q_rad);
            last = s.q_rad;
            time_s = s.time_s;
        }
        time_s >= seconds
    });
    let first = first.expect("states");
    let moved = first
        .iter()
        .zip(&last)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (moved, time_s)
}

/// The raw text of each top-level value of a JSON object, so that numbers
/// can be compared by their exact decimal text (serde_json's default parser
/// is not guaranteed to round-trip every f64; the std parser is correctly
/// rounded).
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

/// The unsigned integer `key` of the JSON object `v`; fails the test if it
/// is missing or not one.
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
                d.lines().any(|l| l.trim() == name_line) && d.lines().any(|l| l.trim() == pid_line)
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

/// The Python package version the contract was checked against.
pub const ICEORYX2_PY_VERSION: &str = "0.10.0";

/// Whether the Python side is available; panics with what to install when
/// it is not, unless `NNCOMP_SKIP_PYTHON_BRIDGE=1`.
pub fn python_ready(test: &str) -> bool {
    if std::env::var("NNCOMP_SKIP_PYTHON_BRIDGE").as_deref() == Ok("1") {
        eprintln!("{test}: skipped (NNCOMP_SKIP_PYTHON_BRIDGE=1)");
        return false;
    }
    let probe = Command::new("python3")
        .args([
            "-c",
            "import iceoryx2, importlib.metadata as m; print(m.version('iceoryx2'))",
        ])
        .output();
    let problem = match probe {
        Err(e) => format!("cannot run python3: {e}"),
        Ok(out) if !out.status.success() => format!(
            "`python3 -c \"import iceoryx2\"` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Ok(out) => {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_owned();
            if version == ICEORYX2_PY_VERSION {
                return true;
            }
            format!("python3 has iceoryx2 {version}, the contract is checked against {ICEORYX2_PY_VERSION}")
        }
    };
    panic!(
        "{test}: {problem}. Run `python3 -m pip install iceoryx2=={ICEORYX2_PY_VERSION}` \
         (or set NNCOMP_SKIP_PYTHON_BRIDGE=1 to skip this test)"
    );
}

/// The `mujoco` Python package version the MuJoCo bridge was checked
/// against (the pip line of README.md and .ci/run).
pub const MUJOCO_PY_VERSION: &str = "4.1.0";

/// Whether examples/mujoco_bridge.py can run: the Python side of
/// [`python_ready`] (which panics without iceoryx2), and the `mujoco`
/// package. Without `mujoco` the test is skipped with the reason printed;
/// another version than [`MUJOCO_PY_VERSION`] runs, with a note.
pub fn mujoco_ready(test: &str) -> bool {
    if !python_ready(test) {
        return false;
    }
    let probe = Command::new("python3")
        .args(["-c", "import mujoco; print(mujoco.__version__)"])
        .output();
    match probe {
        Ok(out) if out.status.success() => {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_owned();
            if version != MUJOCO_PY_VERSION {
                eprintln!(
                    "{test}: python3 has mujoco {version}, the bridge was checked against \
                     {MUJOCO_PY_VERSION}; running anyway"
                );
            }
            true
        }
        Ok(out) => {
            eprintln!(
                "{test}: skipped: `python3 -c \"import mujoco\"` failed ({}). Run \
                 `python3 -m pip install mujoco=={MUJOCO_PY_VERSION}` to run it",
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .last()
                    .unwrap_or("no message")
            );
            false
        }
        Err(e) => {
            eprintln!("{test}: skipped: cannot run python3: {e}");
            false
        }
    }
}

/// Runs `nncomp sim` and `nncomp run --lockstep` with the config file
/// `config` for `duration` s and checks that they compute the same numbers
/// to the last bit.
pub fn assert_lockstep_equals_sim(scratch: &Scratch, config: &str, duration: &str, what: &str) {
    let reference = sim(
        scratch,
        "sim",
        &["--config", config, "--duration", duration],
    );
    let run = run_ok(
        scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--lockstep",
            "--config",
            config,
            "--duration",
            duration,
            "--json",
        ],
    );
    assert_same_tracking(&reference, &run.json_line(), what);
}
