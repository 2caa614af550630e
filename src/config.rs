//! The TOML configuration: schema, documented defaults, validation and the
//! presets shipped in `presets/`.
//!
//! A configuration is built in layers: a preset (complete), then optionally a
//! user file on top of it (any subset of keys). Every struct rejects unknown
//! keys, every missing key takes the value of [`Default`], and
//! [`Config::validate`] checks every range and names the key and the value
//! that are wrong.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::compensator::{Activation, WeightInit, MAX_HIDDEN, MAX_INPUTS};
use crate::control_law::{NnInput, MAX_TAPS};
use crate::controller_loop::{OnPlantLost, OnPlantReturn};
use crate::model::five_bar::{FiveBarDynamics, FiveBarKinematics};
use crate::plant_loop::{Clocking, OverLimit, SafeTorque};
use crate::rt::setup::RealtimeConfig;
use crate::trajectory::SineTrajectory;

/// The presets shipped with the project: `(name, TOML text)`.
pub const PRESETS: &[(&str, &str)] = &[
    ("paper-case1", include_str!("../presets/paper-case1.toml")),
    ("paper-case2", include_str!("../presets/paper-case2.toml")),
    ("tuned-case1", include_str!("../presets/tuned-case1.toml")),
    ("tuned-case2", include_str!("../presets/tuned-case2.toml")),
];

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// No preset has that name.
    #[error("unknown preset `{name}`; the presets are: {known}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The names that exist, comma-separated.
        known: String,
    },
    /// A file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not match the schema (unknown key,
    /// wrong type, unknown variant); the message shows the key and its line.
    #[error("invalid config {origin}: {message}")]
    Parse {
        /// The preset or file.
        origin: String,
        /// The parser's message, with the offending line.
        message: String,
    },
    /// The error window does not fall inside the run.
    #[error("`--from` = {from} must be in [0, duration = {duration})")]
    Window {
        /// Window start, s.
        from: f64,
        /// Run duration, s.
        duration: f64,
    },
    /// A value is out of its range.
    #[error("invalid config: `{key}` = {value} {expected}")]
    OutOfRange {
        /// Dotted key, e.g. `controller.k_d`.
        key: &'static str,
        /// The value found.
        value: String,
        /// What the range is, e.g. "must be > 0".
        expected: String,
    },
}

/// The whole configuration of a run: one file feeds the simulator, the plant
/// process and the controller process.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Free text: what this configuration is for.
    pub description: String,
    /// Duration and sampling.
    pub run: RunConfig,
    /// Kinematics shared by plant and controller (exactly known).
    pub robot: FiveBarKinematics,
    /// The simulated robot.
    pub plant: PlantConfig,
    /// The control law and its NN.
    pub controller: ControllerConfig,
    /// Desired position and force.
    pub trajectory: SineTrajectory,
}

/// `[run]`: duration, sampling and logging.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Simulated duration in s. Default 12 (the paper's figures). Range
    /// (0, 3600], or `inf`: run until stopped (the daemons and `nncomp run`;
    /// not `nncomp sim`, `--csv` or `--plot`, which keep every sample in
    /// memory allocated before the run).
    pub duration_s: f64,
    /// Sample period `T` of the controller and of the plant's zero-order hold
    /// in s. Default 0.001. Range [1e-5, 0.1].
    pub sample_period_s: f64,
    /// Log filter of the daemons when `RUST_LOG` is not set, in `RUST_LOG`
    /// syntax (`info`, `warn`, `nncomp=debug,iceoryx2=warn`). Default `info`.
    pub log_level: String,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration_s: 12.0,
            sample_period_s: 0.001,
            log_level: "info".to_owned(),
        }
    }
}

/// `[plant]`: the true robot and its integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// RK4 steps per sample. Default 10. Range [1, 1000].
    pub substeps: u32,
    /// Initial position along the wall `r_p(0)` in m, at rest. Default 0.35.
    /// Must be reachable on the wall.
    pub initial_position_m: f64,
    /// True dynamics, eq. (43). Default the paper's robot with Coriolis
    /// coefficient 0.467; 0.476 is the printed eq. (44).
    pub dynamics: FiveBarDynamics,
    /// Who owns the clock in the plant daemon: `follow` (default) or `free-run`.
    pub clock: Clocking,
    /// Largest `|tau_i|` a command may ask for, N m. Default 50. Range > 0.
    pub torque_limit_nm: f64,
    /// A command over the limit is `reject`ed (default) or `clip`ped.
    pub over_limit: OverLimit,
    /// What the plant applies without a valid command: `damping` (default) or `zero`.
    pub safe_torque: SafeTorque,
    /// `D` of the damping safe torque `-D q'`, N m s/rad. Default 2. Range >= 0.
    pub safe_damping_nm_s: f64,
    /// Sample periods without a command before the watchdog applies the
    /// safe torque; 0 turns it off. Default 3. Range [0, 100000].
    pub watchdog_periods: u32,
    /// Real-time set-up of the plant process.
    pub realtime: RealtimeConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            substeps: 10,
            initial_position_m: 0.35,
            dynamics: FiveBarDynamics::PAPER,
            clock: Clocking::Follow,
            torque_limit_nm: 50.0,
            over_limit: OverLimit::Reject,
            safe_torque: SafeTorque::Damping,
            safe_damping_nm_s: 2.0,
            watchdog_periods: 3,
            realtime: RealtimeConfig::default(),
        }
    }
}

/// `[controller]`: gains of eqs. (26)-(28) and the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// `Lambda1` in 1/s. Default 30 (paper). Range > 0.
    pub lambda1: f64,
    /// `Lambda2` in m/(N s^2). Default 1 (paper). Range >= 0.
    pub lambda2: f64,
    /// `K_D` of the damping term. Default 1 (the paper's implicit gain). Range > 0.
    pub k_d: f64,
    /// `K_F` of `r2 = lambda_d - K_F e_f` in 1/s. Default 0 (plain reading).
    /// Range [0, 1/T): above `1/T` the integral force loop is unstable.
    pub k_f: f64,
    /// Nominal dynamics `M^`, `C^`, `g^`. Default Case 1, eqs. (49)-(51).
    pub nominal: FiveBarDynamics,
    /// The NN compensator.
    pub nn: NnConfig,
    /// Real-time mode: stale cycles in a row after which the plant is lost.
    /// Default 50. Range [1, 100000].
    pub lost_after_cycles: u32,
    /// Lockstep mode: how long to wait for the plant's answer before it is
    /// lost, s. Default 2. Range (0, 600].
    pub lockstep_timeout_s: f64,
    /// Wall time between two statistics log events, s. Default 1. Range (0, 3600].
    pub log_interval_s: f64,
    /// Deadline budget (wake-up lateness + execution) in us; 0 means one
    /// sample period. Default 0.
    pub budget_us: u32,
    /// Cache warm-up, us before each deadline; 0 = off. The controller wakes
    /// this long before the deadline, runs the law once on the last state in
    /// a scratch copy and touches the transport's ports, then waits for the
    /// deadline (sleeping, or spinning its last `realtime.spin_margin_us`),
    /// so that the cycle itself finds code and data in the caches
    /// (docs/PERFORMANCE.md measures it: execution p99 about halved on the
    /// project's VMs). Default 50. Range [0, 500].
    pub warm_up_us: u32,
    /// When the plant is lost: `exit` (status 1, default) or `wait` for it.
    pub on_plant_lost: OnPlantLost,
    /// When a lost plant returns: `reset` the integrators and the NN
    /// (default) or `keep-weights` of the NN.
    pub on_plant_return: OnPlantReturn,
    /// The controller stops (safe torque, exit 1) when `|e_p|` exceeds this,
    /// m. Default 0.5 (the literal presets stay below 0.33 in 12 s). Range > 0.
    pub max_position_error_m: f64,
    /// ... or when `|det [J; P]|` falls below this (near a singularity),
    /// m^2. Default 0.02 (the paper's workspace stays above 0.2). Range >= 0.
    pub min_jacobian_det: f64,
    /// Real-time set-up of the controller process.
    pub realtime: RealtimeConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            lambda1: 30.0,
            lambda2: 1.0,
            k_d: 1.0,
            k_f: 0.0,
            nominal: FiveBarDynamics::NOMINAL_CASE1,
            nn: NnConfig::default(),
            lost_after_cycles: 50,
            lockstep_timeout_s: 2.0,
            log_interval_s: 1.0,
            budget_us: 0,
            warm_up_us: 50,
            on_plant_lost: OnPlantLost::Exit,
            on_plant_return: OnPlantReturn::Reset,
            max_position_error_m: 0.5,
            min_jacobian_det: 0.02,
            realtime: RealtimeConfig::default(),
        }
    }
}

/// `[controller.nn]`: the compensator of eqs. (32), (38)-(41).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NnConfig {
    /// Run with the NN. Default true (`--no-nn` turns it off).
    pub enabled: bool,
    /// Input features. Default `delay-line` (the paper's).
    pub input: NnInput,
    /// Delay-line taps. Default 3. Range [1, 6].
    pub taps: usize,
    /// Hidden units `n_H`. Default 6. Range [1, 32].
    pub hidden: usize,
    /// Outputs: must equal the number of joints, 2.
    pub outputs: usize,
    /// Hidden activation: `sigmoid` (default) or `tanh`.
    pub activation: Activation,
    /// `uniform` (default, the paper's) or `zero-output`.
    pub init: WeightInit,
    /// Half-width of the uniform initial weights. Default 0.5. Range >= 0.
    pub init_range: f64,
    /// Seed of the initial weights. Default 1.
    pub seed: u64,
    /// `Gamma1 = gamma1 I` in 1/s, applied as a continuous-time gain (each
    /// sample adds `T` times the rate). Default 0.04 (paper). Range >= 0.
    pub gamma1: f64,
    /// `Gamma2 = gamma2 I` in 1/s. Default 0.04 (paper). Range >= 0.
    pub gamma2: f64,
    /// Project the output onto the motion subspace. Default false.
    pub project_output: bool,
    /// Weight norm past which the NN freezes (output zero). Default 1000. Range > 0.
    pub weight_norm_bound: f64,
}

impl Default for NnConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            input: NnInput::DelayLine,
            taps: 3,
            hidden: 6,
            outputs: 2,
            activation: Activation::Sigmoid,
            init: WeightInit::Uniform,
            init_range: 0.5,
            seed: 1,
            gamma1: 0.04,
            gamma2: 0.04,
            project_output: false,
            weight_norm_bound: 1000.0,
        }
    }
}

impl Config {
    /// The preset called `name`, validated.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        Self::layered(name, None)
    }

    /// Preset `name` with the file at `overlay` (if any) on top, validated.
    pub fn layered(name: &str, overlay: Option<&Path>) -> Result<Self, ConfigError> {
        let text = preset_text(name)?;
        let mut merged = defaults_table();
        merge(&mut merged, parse_table(text, &format!("preset `{name}`"))?);
        if let Some(path) = overlay {
            let origin = path.display().to_string();
            let user = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
                path: origin.clone(),
                source,
            })?;
            merge(&mut merged, parse_table(&user, &origin)?);
        }
        let config: Config =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::Parse {
                    origin: "after layering".into(),
                    message: e.to_string(),
                })?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration of one experiment run from the command line:
    /// preset `name` with `overlay` on top, then the command-line overrides
    /// (`--duration`, `--no-nn`), validated together with the error window
    /// start `window_from_s`. `nncomp sim`, `nncomp run` and
    /// `nncomp-controller` all load through here.
    pub fn experiment(
        name: &str,
        overlay: Option<&Path>,
        duration_s: Option<f64>,
        no_nn: bool,
        window_from_s: f64,
    ) -> Result<Self, ConfigError> {
        let mut config = Self::layered(name, overlay)?;
        if let Some(d) = duration_s {
            config.run.duration_s = d;
        }
        if no_nn {
            config.controller.nn.enabled = false;
        }
        config.validate()?;
        if !(window_from_s >= 0.0 && window_from_s < config.run.duration_s) {
            return Err(ConfigError::Window {
                from: window_from_s,
                duration: config.run.duration_s,
            });
        }
        Ok(config)
    }

    /// Refuses a run until stopped (`run.duration_s = inf`) where it cannot
    /// be: `nncomp sim` (which runs to its duration), `--csv` and `--plot`
    /// (which keep every sample, in memory allocated before the run).
    /// `for_what` completes "must be finite for ...".
    pub fn require_finite_duration(&self, for_what: &str) -> Result<(), ConfigError> {
        let d = self.run.duration_s;
        if d.is_finite() {
            return Ok(());
        }
        Err(ConfigError::OutOfRange {
            key: "run.duration_s",
            value: d.to_string(),
            expected: format!("must be finite for {for_what}"),
        })
    }

    /// Parses one complete TOML text (missing keys take their defaults) and
    /// validates it.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let mut merged = defaults_table();
        merge(&mut merged, parse_table(text, "text")?);
        let config: Config =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::Parse {
                    origin: "text".into(),
                    message: e.to_string(),
                })?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every range; the first violation is returned with its key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let run = &self.run;
        check(
            "run.duration_s",
            run.duration_s,
            run.duration_s > 0.0 && (run.duration_s <= 3600.0 || run.duration_s == f64::INFINITY),
            "must be in (0, 3600], or inf to run until stopped",
        )?;
        check(
            "run.sample_period_s",
            run.sample_period_s,
            (1e-5..=0.1).contains(&run.sample_period_s),
            "must be in [1e-5, 0.1]",
        )?;

        let filter_ok = tracing_subscriber::EnvFilter::try_new(&run.log_level).is_ok();
        check(
            "run.log_level",
            format!("\"{}\"", run.log_level),
            filter_ok,
            "is not a log filter (e.g. \"info\", \"nncomp=debug\")",
        )?;

        let robot = &self.robot;
        check(
            "robot.link1_m",
            robot.link1_m,
            robot.link1_m > 0.0,
            "must be > 0",
        )?;
        check(
            "robot.link2_m",
            robot.link2_m,
            robot.link2_m > 0.0,
            "must be > 0",
        )?;
        check(
            "robot.wall_x_m",
            robot.wall_x_m,
            robot.wall_x_m.is_finite(),
            "must be finite",
        )?;

        let plant = &self.plant;
        check(
            "plant.substeps",
            plant.substeps,
            (1..=1000).contains(&plant.substeps),
            "must be in [1, 1000]",
        )?;
        check_dynamics("plant.dynamics", &plant.dynamics)?;
        let reachable = crate::setup::initial_configuration(self).is_some();
        check(
            "plant.initial_position_m",
            plant.initial_position_m,
            reachable,
            "is not reachable on the wall (or singular)",
        )?;

        check(
            "plant.torque_limit_nm",
            plant.torque_limit_nm,
            plant.torque_limit_nm > 0.0 && plant.torque_limit_nm.is_finite(),
            "must be > 0",
        )?;
        check(
            "plant.safe_damping_nm_s",
            plant.safe_damping_nm_s,
            plant.safe_damping_nm_s >= 0.0 && plant.safe_damping_nm_s.is_finite(),
            "must be >= 0",
        )?;
        check(
            "plant.watchdog_periods",
            plant.watchdog_periods,
            plant.watchdog_periods <= 100_000,
            "must be in [0, 100000]",
        )?;
        check_realtime("plant.realtime", &plant.realtime)?;

        let c = &self.controller;
        check_realtime("controller.realtime", &c.realtime)?;
        check(
            "controller.warm_up_us",
            c.warm_up_us,
            c.warm_up_us <= 500,
            "must be in [0, 500]",
        )?;
        check(
            "controller.max_position_error_m",
            c.max_position_error_m,
            c.max_position_error_m > 0.0,
            "must be > 0",
        )?;
        check(
            "controller.min_jacobian_det",
            c.min_jacobian_det,
            c.min_jacobian_det >= 0.0 && c.min_jacobian_det.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.lost_after_cycles",
            c.lost_after_cycles,
            (1..=100_000).contains(&c.lost_after_cycles),
            "must be in [1, 100000]",
        )?;
        check(
            "controller.lockstep_timeout_s",
            c.lockstep_timeout_s,
            c.lockstep_timeout_s > 0.0 && c.lockstep_timeout_s <= 600.0,
            "must be in (0, 600]",
        )?;
        check(
            "controller.log_interval_s",
            c.log_interval_s,
            c.log_interval_s > 0.0 && c.log_interval_s <= 3600.0,
            "must be in (0, 3600]",
        )?;
        check(
            "controller.lambda1",
            c.lambda1,
            c.lambda1 > 0.0,
            "must be > 0",
        )?;
        check(
            "controller.lambda2",
            c.lambda2,
            c.lambda2 >= 0.0,
            "must be >= 0",
        )?;
        check("controller.k_d", c.k_d, c.k_d > 0.0, "must be > 0")?;
        let k_f_max = 1.0 / run.sample_period_s;
        check(
            "controller.k_f",
            c.k_f,
            c.k_f >= 0.0 && c.k_f < k_f_max,
            &format!("must be in [0, 1/T = {k_f_max})"),
        )?;
        check_dynamics("controller.nominal", &c.nominal)?;

        let nn = &c.nn;
        check(
            "controller.nn.taps",
            nn.taps,
            (1..=MAX_TAPS).contains(&nn.taps),
            &format!("must be in [1, {MAX_TAPS}]"),
        )?;
        check(
            "controller.nn.hidden",
            nn.hidden,
            (1..=MAX_HIDDEN).contains(&nn.hidden),
            &format!("must be in [1, {MAX_HIDDEN}]"),
        )?;
        check(
            "controller.nn.outputs",
            nn.outputs,
            nn.outputs == 2,
            "must be 2 (one per joint)",
        )?;
        let inputs = crate::setup::nn_wiring(self).input_count(1);
        check(
            "controller.nn.taps",
            nn.taps,
            inputs <= MAX_INPUTS,
            &format!("gives more than {MAX_INPUTS} inputs"),
        )?;
        check(
            "controller.nn.init_range",
            nn.init_range,
            nn.init_range >= 0.0 && nn.init_range.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.gamma1",
            nn.gamma1,
            nn.gamma1 >= 0.0 && nn.gamma1.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.gamma2",
            nn.gamma2,
            nn.gamma2 >= 0.0 && nn.gamma2.is_finite(),
            "must be >= 0",
        )?;
        check(
            "controller.nn.weight_norm_bound",
            nn.weight_norm_bound,
            nn.weight_norm_bound > 0.0,
            "must be > 0",
        )?;

        let t = &self.trajectory;
        check(
            "trajectory.offset_m",
            t.offset_m,
            t.offset_m.is_finite(),
            "must be finite",
        )?;
        check(
            "trajectory.amplitude_m",
            t.amplitude_m,
            t.amplitude_m >= 0.0 && t.amplitude_m.is_finite(),
            "must be >= 0",
        )?;
        check(
            "trajectory.frequency_hz",
            t.frequency_hz,
            t.frequency_hz >= 0.0 && t.frequency_hz < 0.5 / run.sample_period_s,
            "must be in [0, Nyquist)",
        )?;
        check(
            "trajectory.force_n",
            t.force_n,
            t.force_n.is_finite(),
            "must be finite",
        )?;
        Ok(())
    }
}

/// The TOML text of preset `name`.
pub fn preset_text(name: &str) -> Result<&'static str, ConfigError> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| ConfigError::UnknownPreset {
            name: name.to_owned(),
            known: PRESETS
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// [`Config::default`] as a TOML table: the bottom layer, so that a key left
/// out anywhere takes the default of the struct that owns it (the nominal
/// model's default is Case 1, not the true robot).
fn defaults_table() -> toml::Table {
    toml::Table::try_from(Config::default()).expect("the default config serialises")
}

/// Parses `text` as a table and checks it against the schema on its own, so
/// that a wrong key or type is reported with its line in its own file.
fn parse_table(text: &str, origin: &str) -> Result<toml::Table, ConfigError> {
    let parse_error = |message: String| ConfigError::Parse {
        origin: origin.to_owned(),
        message,
    };
    toml::from_str::<Config>(text).map_err(|e| parse_error(e.to_string()))?;
    text.parse::<toml::Table>()
        .map_err(|e| parse_error(e.to_string()))
}

/// Overwrites `base` with `top`, table by table.
fn merge(base: &mut toml::Table, top: toml::Table) {
    for (key, value) in top {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

fn check<T: fmt::Display>(
    key: &'static str,
    value: T,
    ok: bool,
    expected: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key,
            value: value.to_string(),
            expected: expected.to_owned(),
        })
    }
}

fn check_realtime(prefix: &'static str, r: &RealtimeConfig) -> Result<(), ConfigError> {
    let (prio, margin) = if prefix == "plant.realtime" {
        (
            "plant.realtime.fifo_priority",
            "plant.realtime.spin_margin_us",
        )
    } else {
        (
            "controller.realtime.fifo_priority",
            "controller.realtime.spin_margin_us",
        )
    };
    check(
        prio,
        r.fifo_priority,
        r.fifo_priority <= 99,
        "must be in [0, 99]",
    )?;
    check(
        margin,
        r.spin_margin_us,
        r.spin_margin_us <= 500,
        "must be in [0, 500]",
    )
}

fn check_dynamics(prefix: &'static str, d: &FiveBarDynamics) -> Result<(), ConfigError> {
    let (k11, k22, k12, kc) = match prefix {
        "plant.dynamics" => (
            "plant.dynamics.m11",
            "plant.dynamics.m22",
            "plant.dynamics.m12",
            "plant.dynamics.coriolis",
        ),
        _ => (
            "controller.nominal.m11",
            "controller.nominal.m22",
            "controller.nominal.m12",
            "controller.nominal.coriolis",
        ),
    };
    check(k11, d.m11, d.m11 > 0.0 && d.m11.is_finite(), "must be > 0")?;
    check(k22, d.m22, d.m22 > 0.0 && d.m22.is_finite(), "must be > 0")?;
    let bound = (d.m11 * d.m22).sqrt();
    check(
        k12,
        d.m12,
        d.m12.abs() < bound,
        &format!("must satisfy |m12| < sqrt(m11 m22) = {bound:.4} (M positive definite)"),
    )?;
    check(kc, d.coriolis, d.coriolis.is_finite(), "must be finite")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_loads_and_validates() {
        for (name, _) in PRESETS {
            Config::preset(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn unknown_preset_names_the_choices() {
        let err = Config::preset("case9").unwrap_err().to_string();
        assert!(
            err.contains("case9") && err.contains("tuned-case1"),
            "{err}"
        );
    }

    #[test]
    fn unknown_key_is_named() {
        let err = Config::from_toml("[controller]\nk_dd = 2.0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("k_dd"), "{err}");
    }

    #[test]
    fn out_of_range_value_names_key_and_value() {
        let err = Config::from_toml("[controller]\nk_d = -3.5\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("controller.k_d") && err.contains("-3.5"),
            "{err}"
        );
        let err = Config::from_toml("[controller.nn]\nhidden = 0\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("controller.nn.hidden") && err.contains('0'),
            "{err}"
        );
        let err = Config::from_toml("[run]\nsample_period_s = -0.001\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.sample_period_s") && err.contains("-0.001"),
            "{err}"
        );
    }

    #[test]
    fn daemon_settings_are_range_checked_too() {
        for (text, key) in [
            ("[plant]\ntorque_limit_nm = 0.0\n", "plant.torque_limit_nm"),
            ("[plant]\nclock = \"sometimes\"\n", "sometimes"),
            (
                "[controller]\nlost_after_cycles = 0\n",
                "controller.lost_after_cycles",
            ),
            (
                "[controller.realtime]\nfifo_priority = 120\n",
                "controller.realtime.fifo_priority",
            ),
            (
                "[plant.realtime]\nspin_margin_us = 900\n",
                "plant.realtime.spin_margin_us",
            ),
            ("[controller]\nwarm_up_us = 800\n", "controller.warm_up_us"),
        ] {
            let err = Config::from_toml(text).unwrap_err().to_string();
            assert!(err.contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn wrong_type_shows_the_offending_line() {
        let err = Config::from_toml("[controller]\nlambda1 = \"thirty\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("lambda1") && err.contains("thirty"), "{err}");
    }

    #[test]
    fn a_partial_nominal_table_keeps_the_other_nominal_defaults() {
        let c = Config::from_toml("[controller.nominal]\nm11 = 2.0\n").expect("valid");
        assert_eq!(c.controller.nominal.m11, 2.0);
        assert_eq!(c.controller.nominal.m22, 0.5);
        assert_eq!(c.plant.dynamics.m22, 1.439);
    }

    #[test]
    fn a_user_file_is_layered_over_the_preset() {
        let dir = std::env::temp_dir().join(format!("nncomp-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("overlay.toml");
        std::fs::write(&path, "[plant.dynamics]\ncoriolis = 0.476\n").unwrap();
        let c = Config::layered("tuned-case2", Some(&path)).expect("valid");
        assert_eq!(c.plant.dynamics.coriolis, 0.476);
        assert_eq!(c.plant.dynamics.m11, 1.747);
        assert_eq!(c.controller.nominal.m12, 0.0, "Case 2 nominal kept");
        assert_eq!(c.controller.k_f, 100.0, "tuned gain kept");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_infinite_duration_runs_until_stopped_but_records_nothing() {
        let c = Config::from_toml("[run]\nduration_s = inf\n").expect("inf is valid");
        assert_eq!(crate::sim::cycle_count(&c), u64::MAX);
        let err = c.require_finite_duration("--csv").unwrap_err().to_string();
        assert!(
            err.contains("run.duration_s") && err.contains("inf"),
            "{err}"
        );
        assert!(err.contains("--csv"), "{err}");
        for text in ["[run]\nduration_s = nan\n", "[run]\nduration_s = 3601.0\n"] {
            let err = Config::from_toml(text).unwrap_err().to_string();
            assert!(err.contains("run.duration_s"), "{text}: {err}");
        }
        Config::default()
            .require_finite_duration("--csv")
            .expect("12 s is finite");
    }

    #[test]
    fn the_deploy_example_is_a_valid_overlay() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/example.toml");
        let c = Config::layered("tuned-case1", Some(&path)).expect("deploy/example.toml");
        assert_eq!(c.controller.warm_up_us, 50);
        assert_eq!(
            c.run.duration_s,
            f64::INFINITY,
            "a service runs until stopped"
        );
        assert_eq!(c.controller.realtime.fifo_priority, 80);
        assert_eq!(c.plant.realtime.cpu_affinity, vec![0]);
    }

    #[test]
    fn defaults_are_the_paper_values() {
        let c = Config::default();
        assert_eq!(c.plant.dynamics.coriolis, 0.467);
        assert_eq!((c.controller.lambda1, c.controller.lambda2), (30.0, 1.0));
        assert_eq!((c.controller.nn.gamma1, c.controller.nn.hidden), (0.04, 6));
        c.validate().expect("defaults are valid");
    }
}
