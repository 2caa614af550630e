//! `nncomp run`: starts `nncomp-plant` and `nncomp-controller` as two OS
//! processes under a fresh instance name, watches both, and merges their
//! summaries. If either dies, the other is stopped and the report says which
//! one and why.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

/// What to run.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Preset name.
    pub preset: String,
    /// Config file layered over the preset.
    pub config: Option<PathBuf>,
    /// Without the NN.
    pub no_nn: bool,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Duration override, s.
    pub duration: Option<f64>,
    /// Error window start, s.
    pub from: f64,
    /// CSV written by the controller.
    pub csv: Option<PathBuf>,
    /// Instance name; a fresh one when `None`.
    pub instance: Option<String>,
    /// MCAP file written by a recorder process (`nncomp record --mcap`)
    /// started before the daemons and stopped after them.
    pub mcap: Option<PathBuf>,
    /// A bridge command run in place of `nncomp-plant` ([`BridgeCommand`]).
    pub bridge: Option<BridgeCommand>,
}

/// A plant-side bridge of the user's, run by `nncomp run --bridge CMD` in
/// place of `nncomp-plant`: `sh -c 'exec CMD "$@"'` with the arguments
/// `--instance NAME --preset NAME [--config FILE]` appended, so that the
/// command may be a program with arguments of its own
/// (`python3 examples/mujoco_bridge.py --contact stiff`). It must publish
/// a joint state within `timeout`; at the end it gets SIGTERM and 5 s to
/// exit (then SIGKILL). Its last line of JSON on stdout, if any, is the
/// plant's summary.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeCommand {
    /// The command line, as the shell reads it.
    pub command: String,
    /// How long it may take to publish its first joint state.
    pub timeout: Duration,
}

/// The directory holding the daemons: the one of the running executable.
pub fn daemon_dir() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate nncomp itself: {e}"))?;
    exe.parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| "nncomp has no parent directory".to_owned())
}

/// The path of daemon `name` next to `nncomp`, checked to exist. All three
/// binaries are one package, so every `cargo build` builds them together.
pub fn daemon_path(name: &str) -> Result<PathBuf, String> {
    let path = daemon_dir()?.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "{} not found; build all three binaries with `cargo build --release`",
            path.display()
        ))
    }
}

/// A fresh instance name: `run-<pid>-<ns>`.
pub fn fresh_instance() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("run-{}-{nanos}", std::process::id())
}

struct Daemon {
    child: Child,
    stdout: Option<std::thread::JoinHandle<String>>,
}

impl Daemon {
    fn spawn(program: &Path, args: &[String]) -> Result<Self, String> {
        Self::start(
            Command::new(program).args(args),
            &program.display().to_string(),
        )
    }

    /// `bridge` with `args` appended, through the shell (see
    /// [`BridgeCommand`]); `exec` makes the bridge itself the child, so
    /// that signals reach it.
    fn spawn_bridge(bridge: &BridgeCommand, args: &[String]) -> Result<Self, String> {
        let mut command = Command::new("sh");
        command
            .arg("-c")
            .arg(format!("exec {} \"$@\"", bridge.command))
            .arg("nncomp-bridge")
            .args(args);
        Self::start(&mut command, &format!("the bridge `{}`", bridge.command))
    }

    fn start(command: &mut Command, what: &str) -> Result<Self, String> {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start {what}: {e}"))?;
        let mut out = child.stdout.take().expect("stdout is piped");
        let stdout = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = out.read_to_string(&mut text);
            text
        });
        Ok(Self {
            child,
            stdout: Some(stdout),
        })
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on our own child's pid; it has not been reaped yet
        // when this is called (callers check `try_wait` first or wait after).
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, signal);
        }
    }

    /// Waits up to `timeout`, then kills.
    fn finish(&mut self, timeout: Duration) -> ExitStatus {
        let until = Instant::now() + timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return status,
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                _ => {
                    let _ = self.child.kill();
                    return self.child.wait().expect("child can be waited for");
                }
            }
        }
    }

    fn summary(&mut self) -> Option<Value> {
        let text = self.stdout.take()?.join().ok()?;
        text.lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok())
    }
}

/// The outcome of a run: the merged JSON summary, and whether both daemons
/// exited cleanly.
pub struct RunOutcome {
    /// Controller summary plus `mode`, `instance`, `plant_pid`,
    /// `controller_pid`, `wall_time_s`, and the plant's summary under `plant`.
    pub summary: Value,
    /// Problems, one line each (empty after a clean run).
    pub failures: Vec<String>,
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => "ended".to_owned(),
    }
}

/// A recorder process (`nncomp record --mcap FILE --ready`, told the run's
/// preset and configuration for the names of the joints), subscribed
/// before it is returned.
struct Recorder {
    child: Child,
    rest: std::thread::JoinHandle<String>,
}

impl Recorder {
    fn start(instance: &str, mcap: &Path, req: &RunRequest) -> Result<Self, String> {
        use std::io::BufRead;
        let program = daemon_path("nncomp")?;
        let mut command = Command::new(&program);
        command
            .args(["record", "--instance", instance, "--ready"])
            .args(["--preset", &req.preset]);
        if let Some(c) = &req.config {
            command.arg("--config").arg(c);
        }
        let mut child = command
            .arg("--mcap")
            .arg(mcap)
            // Stopped by SIGTERM after the run, never for being idle.
            .args(["--idle-timeout", "1e9"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start the recorder {}: {e}", program.display()))?;
        let mut out = std::io::BufReader::new(child.stdout.take().expect("stdout is piped"));
        let mut line = String::new();
        let _ = out.read_line(&mut line);
        if line.trim() != "ready" {
            let status = child.wait().map_err(|e| e.to_string())?;
            return Err(format!(
                "the recorder did not start: it {}",
                describe(status)
            ));
        }
        let rest = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = out.read_to_string(&mut text);
            text
        });
        Ok(Self { child, rest })
    }

    /// Stops it (it drains once more and closes the file); its JSON line.
    fn stop(mut self) -> Result<Value, String> {
        // SAFETY: kill(2) on our own child, not yet reaped.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        let status = self.child.wait().map_err(|e| e.to_string())?;
        let text = self.rest.join().unwrap_or_default();
        if !status.success() {
            return Err(format!("the recorder {}", describe(status)));
        }
        Ok(text
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok())
            .unwrap_or(Value::Null))
    }
}

/// Runs plant and controller to the end of the configured duration, with
/// a recorder beside them when `req.mcap` is set. `stop` (set by
/// SIGINT/SIGTERM) is forwarded: the daemons get SIGTERM and stop cleanly.
pub fn run(req: &RunRequest, stop: &std::sync::atomic::AtomicBool) -> Result<RunOutcome, String> {
    let instance = req.instance.clone().unwrap_or_else(fresh_instance);
    let Some(mcap) = &req.mcap else {
        return run_daemons(req, &instance, stop);
    };
    let recorder = Recorder::start(&instance, mcap, req)?;
    let outcome = run_daemons(req, &instance, stop);
    let recording = recorder.stop();
    let mut outcome = outcome?;
    match recording {
        Ok(counts) => {
            if let Value::Object(map) = &mut outcome.summary {
                map.insert("recording".into(), counts);
            }
        }
        Err(e) => outcome.failures.push(e),
    }
    Ok(outcome)
}

fn run_daemons(
    req: &RunRequest,
    instance: &str,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<RunOutcome, String> {
    let plant_bin = daemon_path("nncomp-plant")?;
    let controller_bin = daemon_path("nncomp-controller")?;
    let instance = instance.to_owned();
    let mut common = vec![
        "--instance".to_owned(),
        instance.clone(),
        "--preset".to_owned(),
        req.preset.clone(),
        "--json".to_owned(),
    ];
    if let Some(c) = &req.config {
        common.push("--config".to_owned());
        common.push(c.display().to_string());
    }
    let mut plant_args = common.clone();
    if req.lockstep {
        // Without a deadline on the controller, a wall-clock watchdog would
        // only measure how busy the machine is.
        plant_args.push("--no-watchdog".to_owned());
    }
    let mut controller_args = common;
    controller_args.push(
        if req.lockstep {
            "--lockstep"
        } else {
            "--realtime"
        }
        .to_owned(),
    );
    if req.no_nn {
        controller_args.push("--no-nn".to_owned());
    }
    if let Some(d) = req.duration {
        controller_args.push("--duration".to_owned());
        controller_args.push(d.to_string());
    }
    controller_args.push("--from".to_owned());
    controller_args.push(req.from.to_string());
    if let Some(csv) = &req.csv {
        controller_args.push("--csv".to_owned());
        controller_args.push(csv.display().to_string());
    }

    let started = Instant::now();
    let (mut plant, plant_name) = match &req.bridge {
        None => (Daemon::spawn(&plant_bin, &plant_args)?, "plant".to_owned()),
        Some(bridge) => {
            let mut args = plant_args;
            // The bridge takes the identification only: its options are
            // its own (nncomp-plant's --json and --no-watchdog are not).
            args.retain(|a| a != "--json" && a != "--no-watchdog");
            let mut daemon = Daemon::spawn_bridge(bridge, &args)?;
            wait_for_first_state(&mut daemon, bridge, &instance)?;
            (daemon, format!("bridge `{}`", bridge.command))
        }
    };
    let mut controller = match Daemon::spawn(&controller_bin, &controller_args) {
        Ok(c) => c,
        Err(e) => {
            plant.signal(libc::SIGTERM);
            plant.finish(Duration::from_secs(2));
            return Err(e);
        }
    };
    let (plant_pid, controller_pid) = (plant.pid(), controller.pid());
    let mut failures = Vec::new();
    let mut forwarded = false;
    // Watch both: the controller ends the run; the plant must not end first.
    let controller_status = loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed) && !forwarded {
            forwarded = true;
            controller.signal(libc::SIGTERM);
        }
        if let Ok(Some(status)) = controller.child.try_wait() {
            break status;
        }
        if let Ok(Some(status)) = plant.child.try_wait() {
            failures.push(format!(
                "{plant_name} (pid {plant_pid}) {} before the controller finished",
                describe(status)
            ));
            controller.signal(libc::SIGTERM);
            let status = controller.finish(Duration::from_secs(5));
            plant.stdout.take();
            let summary = merge(
                controller.summary(),
                None,
                &instance,
                plant_pid,
                controller_pid,
                started,
                req.lockstep,
            );
            failures.push(format!(
                "controller (pid {controller_pid}) was stopped and {}",
                describe(status)
            ));
            return Ok(RunOutcome { summary, failures });
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    if !controller_status.success() {
        failures.push(format!(
            "controller (pid {controller_pid}) {}",
            describe(controller_status)
        ));
    }
    plant.signal(libc::SIGTERM);
    let plant_status = plant.finish(Duration::from_secs(5));
    if !plant_status.success() {
        failures.push(format!(
            "{plant_name} (pid {plant_pid}) {}",
            describe(plant_status)
        ));
    }
    let plant_summary = plant.summary();
    let summary = merge(
        controller.summary(),
        plant_summary,
        &instance,
        plant_pid,
        controller_pid,
        started,
        req.lockstep,
    );
    if let Some(Value::String(e)) = summary.get("error") {
        failures.push(format!("controller: {e}"));
    }
    Ok(RunOutcome { summary, failures })
}

/// Waits until `bridge` (running as `daemon`) publishes a joint state on
/// `instance`, at most its timeout; a bridge that exits first, or stays
/// silent, is an error naming the command (the silent one is stopped).
fn wait_for_first_state(
    daemon: &mut Daemon,
    bridge: &BridgeCommand,
    instance: &str,
) -> Result<(), String> {
    let ports = crate::transport::StateMonitorPorts::open(instance).map_err(|e| e.to_string())?;
    let until = Instant::now() + bridge.timeout;
    loop {
        if let Ok(Some(status)) = daemon.child.try_wait() {
            return Err(format!(
                "the bridge `{}` {} before it published a joint state on instance {instance}",
                bridge.command,
                describe(status)
            ));
        }
        if ports.receive().map_err(|e| e.to_string())?.is_some() {
            return Ok(());
        }
        if Instant::now() >= until {
            daemon.signal(libc::SIGTERM);
            let status = daemon.finish(Duration::from_secs(2));
            return Err(format!(
                "the bridge `{}` published no joint state on instance {instance} within {} s \
                 (stopped: it {})",
                bridge.command,
                bridge.timeout.as_secs_f64(),
                describe(status)
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn merge(
    controller: Option<Value>,
    plant: Option<Value>,
    instance: &str,
    plant_pid: u32,
    controller_pid: u32,
    started: Instant,
    lockstep: bool,
) -> Value {
    let mut out = match controller {
        Some(Value::Object(map)) => map,
        _ => Map::new(),
    };
    out.insert(
        "mode".into(),
        Value::from(if lockstep { "lockstep" } else { "realtime" }),
    );
    out.insert("instance".into(), Value::from(instance));
    out.insert("plant_pid".into(), Value::from(plant_pid));
    out.insert("controller_pid".into(), Value::from(controller_pid));
    out.insert(
        "wall_time_s".into(),
        Value::from(started.elapsed().as_secs_f64()),
    );
    out.insert("plant".into(), plant.unwrap_or(Value::Null));
    Value::Object(out)
}
