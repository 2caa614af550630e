//! `nncomp identify`: the controller's nominal model from the robot
//! itself. It drives the robot through its bridge along an exciting motion
//! on the surface ([`excitation`]) with the real controller
//! (`nncomp-controller`, the configuration's law without the NN, so with
//! every safety of a run), records the joint states and the commands the
//! plant applied from the instance's services, and fits the model by least
//! squares: the five-bar's four coefficients ([`fit`]), or a URDF arm's
//! base parameters and from them its bodies ([`arm`]). A fit that is
//! ill-conditioned, or whose residual says the model does not describe the
//! device, is refused with the reason.

pub mod arm;
pub mod excitation;
pub mod fit;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde_json::{json, Value};

use crate::experiment::Config;
use crate::launcher::daemon_path;
use crate::settings::RobotModel;
use crate::transport::{Recorded, RecorderPorts};
use crate::wire::{command_flags, state_flags, JointState, TorqueCommand};
use excitation::Multisine;
use fit::{Fit, FitSettings, Sample, PARAMETERS};

/// What to identify, and how hard to drive.
#[derive(Debug, Clone)]
pub struct IdentifyRequest {
    /// The running plant's instance.
    pub instance: String,
    /// Preset the run starts from.
    pub preset: String,
    /// A TOML file layered over it.
    pub config: Option<PathBuf>,
    /// Drive in lockstep (a `follow` plant) instead of real time.
    pub lockstep: bool,
    /// Length of the exciting motion, s.
    pub duration_s: f64,
    /// Largest excursion along the wall from the start, m.
    pub range_m: f64,
    /// Largest speed along the wall, m/s.
    pub max_speed_m_s: f64,
    /// A URDF arm: largest excursion of each tool angle from the start,
    /// rad.
    pub range_rad: f64,
    /// A URDF arm: largest rate of each tool angle, rad/s.
    pub max_rate_rad_s: f64,
    /// Cutoff of the fit's zero-phase filter, Hz.
    pub cutoff_hz: f64,
    /// A scratch directory for the motion's files.
    pub scratch: PathBuf,
}

/// Largest share of the torque along the wall the fit may leave
/// unexplained.
pub const MAX_RESIDUAL: f64 = 0.1;
/// Smallest RMS contact force of a robot on the wall, N.
pub const MIN_FORCE_N: f64 = 0.5;

/// What a run of `nncomp identify` found.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The fit.
    pub fit: Fit,
    /// Why it is not to be used, if it is not.
    pub refused: Option<String>,
    /// Joint states recorded.
    pub states: usize,
    /// Samples in clean stretches (an applied command on both sides).
    pub samples: usize,
    /// Largest torque the nominal model needs for the motion, N m.
    pub nominal_torque_nm: f64,
    /// The motion's bounds.
    pub motion: Multisine,
    /// What was left out of the fit.
    pub unusable: Unusable,
}

impl Identified {
    /// The `--json` object: `nominal` with exactly the
    /// `[controller.nominal]` keys, `standard_error` beside it.
    pub fn to_json(&self, req: &IdentifyRequest) -> Value {
        let table = |v: &[f64; 4]| {
            let mut m = serde_json::Map::new();
            for (k, x) in PARAMETERS.iter().zip(v) {
                m.insert((*k).to_owned(), json!(x));
            }
            Value::Object(m)
        };
        json!({
            "instance": req.instance,
            "preset": req.preset,
            "accepted": self.refused.is_none(),
            "refused": self.refused,
            "nominal": table(&self.fit.theta),
            "standard_error": table(&self.fit.standard_error),
            "residual_relative": self.fit.residual_relative,
            "condition": self.fit.condition,
            "force_residual_rms_n": self.fit.force_residual_rms_n,
            "force_rms_n": self.fit.force_rms_n,
            "rows": self.fit.rows,
        })
        .with(run_facts(
            req,
            self.states,
            self.samples,
            &self.unusable,
            self.nominal_torque_nm,
        ))
    }

    /// The TOML snippet for `[controller.nominal]`, to layer over a preset.
    pub fn to_toml(&self, req: &IdentifyRequest) -> String {
        let f = &self.fit;
        let mut text = format!(
            "# nncomp identify --instance {} (preset {}): {} s along the wall, {} rows;\n\
             # residual {:.2}% of the torque along the wall, condition number {:.1}.\n\
             # Standard errors:",
            req.instance,
            req.preset,
            req.duration_s,
            f.rows,
            100.0 * f.residual_relative,
            f.condition
        );
        for (k, e) in PARAMETERS.iter().zip(&f.standard_error) {
            text.push_str(&format!(" {k} {e:.2e}"));
        }
        text.push_str(" kg m^2.\n[controller.nominal]\n");
        for (k, x) in PARAMETERS.iter().zip(&f.theta) {
            text.push_str(&format!("{k} = {x:.6}\n"));
        }
        text
    }
}

/// What every `--json` object of `nncomp identify` says of the run: the
/// samples and why some were left out, the motion's bounds, the nominal
/// model's torque peak.
fn run_facts(
    req: &IdentifyRequest,
    states: usize,
    samples: usize,
    unusable: &Unusable,
    nominal_torque_nm: f64,
) -> Value {
    json!({
        "states": states,
        "samples": samples,
        "samples_refused": unusable.refused,
        "samples_not_as_sent": unusable.not_as_sent,
        "samples_unmatched": unusable.unmatched,
        "duration_s": req.duration_s,
        "range_m": req.range_m,
        "max_speed_m_s": req.max_speed_m_s,
        "nominal_torque_peak_nm": nominal_torque_nm,
    })
}

/// One JSON object with the keys of another added.
trait With {
    /// `self` with `other`'s keys.
    fn with(self, other: Value) -> Value;
}

impl With for Value {
    fn with(mut self, other: Value) -> Value {
        if let (Some(map), Value::Object(more)) = (self.as_object_mut(), other) {
            map.extend(more);
        }
        self
    }
}

/// The configuration the controller runs for the identification: the
/// user's, with the motion's waypoints, no NN, and the motion's length.
fn drive_config(config: &Config, csv: &Path, duration_s: f64) -> Config {
    let mut c = config.clone();
    c.trajectory.waypoints_csv = Some(csv.display().to_string());
    c.trajectory.waypoints = None;
    // The waypoints replace the sine (a circle takes none).
    c.trajectory.path = crate::trajectory::PathShape::Sine;
    c.controller.nn.enabled = false;
    c.run.duration_s = duration_s;
    c
}

/// Why `nncomp identify` fitted nothing.
#[derive(Debug, Clone, PartialEq)]
pub enum IdentifyError {
    /// The configuration or the requested motion is not usable (exit 2).
    Setup(String),
    /// The run or the fit failed (exit 1).
    Run(String),
}

impl std::fmt::Display for IdentifyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Setup(e) | Self::Run(e) => f.write_str(e),
        }
    }
}

/// What a run of `nncomp identify` found: the five-bar's coefficients or
/// a URDF arm's bodies.
#[derive(Debug, Clone)]
pub enum Found {
    /// `[controller.nominal]`.
    FiveBar(Identified),
    /// `[controller.nominal_links]`.
    Arm(arm::ArmIdentified),
}

impl Found {
    /// The `--json` object.
    pub fn to_json(&self, req: &IdentifyRequest) -> Value {
        match self {
            Self::FiveBar(f) => f.to_json(req),
            Self::Arm(f) => f.to_json(req),
        }
    }

    /// The TOML snippet.
    pub fn to_toml(&self, req: &IdentifyRequest) -> String {
        match self {
            Self::FiveBar(f) => f.to_toml(req),
            Self::Arm(f) => f.to_toml(req),
        }
    }

    /// Why the fit is not to be used, if it is not.
    pub fn refused(&self) -> Option<&str> {
        match self {
            Self::FiveBar(f) => f.refused.as_deref(),
            Self::Arm(f) => f.refused.as_deref(),
        }
    }

    /// One line for the terminal after the snippet.
    pub fn summary(&self) -> String {
        match self {
            Self::FiveBar(f) => format!(
                "# force check: predicted - measured {:.3} N RMS of {:.3} N",
                f.fit.force_residual_rms_n, f.fit.force_rms_n
            ),
            Self::Arm(f) => f.summary(),
        }
    }
}

/// Checks the request's bounds against `config`.
fn check_request(req: &IdentifyRequest, config: &Config) -> Result<(), IdentifyError> {
    for (name, value, ok) in [
        (
            "--duration",
            req.duration_s,
            req.duration_s >= 4.0 && req.duration_s <= 600.0,
        ),
        (
            "--range-m",
            req.range_m,
            req.range_m > 0.0 && req.range_m <= 0.5,
        ),
        (
            "--max-speed",
            req.max_speed_m_s,
            req.max_speed_m_s > 0.0 && req.max_speed_m_s <= 2.0,
        ),
        (
            "--range-rad",
            req.range_rad,
            req.range_rad >= 0.0 && req.range_rad <= 1.0,
        ),
        (
            "--max-rate",
            req.max_rate_rad_s,
            req.max_rate_rad_s > 0.0 && req.max_rate_rad_s <= 5.0,
        ),
        (
            "--cutoff-hz",
            req.cutoff_hz,
            req.cutoff_hz > 0.0 && req.cutoff_hz < 0.25 / config.run.sample_period_s,
        ),
    ] {
        if !ok {
            return Err(IdentifyError::Setup(format!(
                "{name} = {value} is out of range (--duration [4, 600] s, --range-m (0, 0.5] m, \
                 --max-speed (0, 2] m/s, --range-rad [0, 1] rad, --max-rate (0, 5] rad/s, \
                 --cutoff-hz (0, 1/(4T)))"
            )));
        }
    }
    Ok(())
}

/// Runs the identification against the plant of `req.instance`: the
/// five-bar's coefficients, or a URDF arm's bodies ([`arm`]).
pub fn identify(req: &IdentifyRequest, stop: &AtomicBool) -> Result<Found, IdentifyError> {
    let config = Config::layered(&req.preset, req.config.as_deref())
        .map_err(|e| IdentifyError::Setup(e.to_string()))?;
    check_request(req, &config)?;
    match config.robot.model {
        RobotModel::FiveBar => identify_five_bar(req, &config, stop).map(Found::FiveBar),
        RobotModel::Urdf => arm::identify_arm(req, &config, stop).map(Found::Arm),
    }
}

/// Writes the motion's waypoints into the scratch directory; gives the
/// run's configuration (the user's, the waypoints, no NN, the motion's
/// length) and the waypoints' path.
fn write_motion(
    req: &IdentifyRequest,
    config: &Config,
    waypoints: &str,
) -> Result<(Config, PathBuf), IdentifyError> {
    let run = |e: String| IdentifyError::Run(e);
    std::fs::create_dir_all(&req.scratch)
        .map_err(|e| run(format!("{}: {e}", req.scratch.display())))?;
    let csv = req.scratch.join("identify-motion.csv");
    std::fs::write(&csv, waypoints).map_err(|e| run(format!("{}: {e}", csv.display())))?;
    Ok((drive_config(config, &csv, req.duration_s), csv))
}

/// Runs `nncomp-controller` on `drive` against the plant of
/// `req.instance`, recording the joint states and the commands from the
/// instance's services; fails when the run stops early.
fn drive(
    req: &IdentifyRequest,
    config: &Config,
    drive: &Config,
    stop: &AtomicBool,
) -> Result<(Vec<JointState>, Vec<TorqueCommand>), IdentifyError> {
    let run = |e: String| IdentifyError::Run(e);
    let overlay = req.scratch.join("identify.toml");
    let text = toml::to_string(drive).map_err(|e| run(format!("the run's configuration: {e}")))?;
    std::fs::write(&overlay, text).map_err(|e| run(format!("{}: {e}", overlay.display())))?;

    let ports =
        RecorderPorts::open_as(&req.instance, "identify").map_err(|e| run(e.to_string()))?;
    let capacity = (req.duration_s / config.run.sample_period_s) as usize + 1024;
    let mut states: Vec<JointState> = Vec::with_capacity(capacity);
    let mut commands: Vec<TorqueCommand> = Vec::with_capacity(capacity);
    let mut sink = |r: Recorded| match r {
        Recorded::State(s) => states.push(s),
        Recorded::Command(c) => commands.push(c),
        Recorded::Telemetry(_) | Recorded::Timing(_) => {}
    };

    let controller = daemon_path("nncomp-controller").map_err(run)?;
    let mut child = Command::new(&controller)
        .args(["--instance", &req.instance, "--preset", &req.preset])
        .arg("--config")
        .arg(&overlay)
        .arg(if req.lockstep {
            "--lockstep"
        } else {
            "--realtime"
        })
        .args(["--no-nn", "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| run(format!("cannot start {}: {e}", controller.display())))?;
    let mut forwarded = false;
    let status = loop {
        ports.drain(&mut sink).map_err(|e| run(e.to_string()))?;
        if stop.load(Ordering::Relaxed) && !forwarded {
            forwarded = true;
            // SAFETY: kill(2) on our own child's pid, which it still is
            // (not yet reaped).
            unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        }
        if let Some(status) = child.try_wait().map_err(|e| run(e.to_string()))? {
            break status;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    for _ in 0..20 {
        ports.drain(&mut sink).map_err(|e| run(e.to_string()))?;
        std::thread::sleep(Duration::from_millis(2));
    }
    if !status.success() {
        return Err(run(format!(
            "the identification run stopped early: nncomp-controller exited with {status} \
             after {} joint states (its error is above); nothing was fitted",
            states.len()
        )));
    }
    Ok((states, commands))
}

/// The five-bar's identification.
fn identify_five_bar(
    req: &IdentifyRequest,
    config: &Config,
    stop: &AtomicBool,
) -> Result<Identified, IdentifyError> {
    let setup = |e: String| IdentifyError::Setup(e);
    let run = |e: String| IdentifyError::Run(e);
    let kinematics = config.kinematics();
    let motion = Multisine::bounded(
        config.plant.initial_position_m,
        req.range_m,
        req.max_speed_m_s,
    );
    let nominal_torque_nm = excitation::check(
        &motion,
        req.duration_s,
        &kinematics,
        &config.controller.nominal,
        config.trajectory.force_n,
        config.plant.torque_limit_nm,
    )
    .map_err(|e| setup(e.to_string()))?;
    let (drive_config, _) = write_motion(req, config, &motion.waypoints_csv(req.duration_s + 1.0))?;
    let (states, commands) = drive(req, config, &drive_config, stop)?;
    let (segments, unusable) = segments(&states, &commands);
    let samples = segments.iter().map(Vec::len).sum();
    let settings = FitSettings {
        period_s: config.run.sample_period_s,
        cutoff_hz: req.cutoff_hz,
        margin: (0.5 / config.run.sample_period_s) as usize,
    };
    let fit = fit::fit(&segments, &kinematics, &settings).map_err(|e| {
        run(format!(
            "{e}; of {} joint states: {}",
            states.len(),
            unusable.describe()
        ))
    })?;
    let refused = verdict(&fit);
    Ok(Identified {
        fit,
        refused,
        states: states.len(),
        samples,
        nominal_torque_nm,
        motion,
        unusable,
    })
}

/// Why a fit does not describe the device, if it does not.
pub fn verdict(fit: &Fit) -> Option<String> {
    let [m11, m22, m12, _] = fit.theta;
    if fit.force_rms_n < MIN_FORCE_N {
        return Some(format!(
            "the device read {:.3} N of contact force (RMS) while the controller pressed on the \
             wall: it is not a constrained five-bar on this wall (or its force sensor is not \
             connected)",
            fit.force_rms_n
        ));
    }
    if fit.residual_relative > MAX_RESIDUAL {
        return Some(format!(
            "the five-bar's model leaves {:.1}% of the torque along the wall unexplained (at most \
             {:.0}%): the device is not a five-bar of this kind (joint friction, another linkage, \
             a joint-space model?)",
            100.0 * fit.residual_relative,
            100.0 * MAX_RESIDUAL
        ));
    }
    if !(m11 > 0.0 && m22 > 0.0 && m12 * m12 < m11 * m22) {
        return Some(format!(
            "the fit's inertia is not positive definite (m11 = {m11:.4}, m22 = {m22:.4}, m12 = \
             {m12:.4}: needs m11, m22 > 0 and m12^2 < m11 m22)"
        ));
    }
    None
}

/// Why recorded samples were left out of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Unusable {
    /// The next state said the plant refused the command (non-finite,
    /// over its torque limit, stale): it applied its safe torque.
    pub refused: usize,
    /// The plant clipped the torque, held the last one or tripped its
    /// watchdog, or the bridge reported a fault.
    pub not_as_sent: usize,
    /// The command the plant applied was not recorded or was disabled,
    /// or a state is missing (lost by the recorder).
    pub unmatched: usize,
}

impl Unusable {
    /// One line for a refusal.
    pub fn describe(&self) -> String {
        format!(
            "{} refused by the plant (COMMAND_REJECTED: over its torque limit, non-finite or \
             stale), {} not applied as sent (clipped, held, watchdog, bridge fault), {} without \
             a matching command or next state",
            self.refused, self.not_as_sent, self.unmatched
        )
    }
}

/// The clean stretches of a recording: consecutive joint states, each
/// next one saying the plant applied an enabled command unclipped (the
/// one of its `last_command_sequence`: computed from this state, or in
/// free-run the last one again when the next was late, which the plant
/// keeps applying); the torque of a sample is that command's. Also what
/// was left out, and why.
pub fn segments(states: &[JointState], commands: &[TorqueCommand]) -> (Vec<Vec<Sample>>, Unusable) {
    let torque: HashMap<u64, &TorqueCommand> = commands.iter().map(|c| (c.sequence, c)).collect();
    let mut by_sequence: Vec<&JointState> = states.iter().collect();
    by_sequence.sort_by_key(|s| s.sequence);
    by_sequence.dedup_by_key(|s| s.sequence);
    let not_as_sent = state_flags::WATCHDOG_TRIPPED
        | state_flags::TORQUE_SATURATED
        | state_flags::FAULT
        | state_flags::BRIDGE_ERROR
        | state_flags::TORQUE_HELD;
    let mut out = Vec::new();
    let mut unusable = Unusable::default();
    let mut current: Vec<Sample> = Vec::new();
    for pair in by_sequence.windows(2) {
        let (now, next) = (pair[0], pair[1]);
        let applied = torque
            .get(&next.last_command_sequence)
            .filter(|c| c.flags & command_flags::ENABLE != 0);
        let usable = if next.flags & state_flags::COMMAND_REJECTED != 0 {
            unusable.refused += 1;
            None
        } else if next.flags & not_as_sent != 0 {
            unusable.not_as_sent += 1;
            None
        } else if next.sequence != now.sequence + 1 || applied.is_none() {
            unusable.unmatched += 1;
            None
        } else {
            applied
        };
        match usable {
            Some(c) => current.push(Sample {
                t_s: now.time_s,
                q: now.q_rad,
                tau: c.torque_nm,
                lambda: now.contact_force_n,
            }),
            None => {
                if !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    (out, unusable)
}
