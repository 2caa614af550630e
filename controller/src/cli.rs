//! The `nncomp-controller` command line (feature `cli`): arguments, the
//! controller's view of an experiment file, logging, signals, building the
//! loop, and the exit summary.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use serde::{Deserialize, Serialize};

use nncomp_core::arm_setup::{check_arm, with_arm, ArmVisitor};
use nncomp_core::cli::{self as shared, fail, print_summary, CommonArgs};
use nncomp_core::model::chain::ChainDescription;
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::model::five_bar::FiveBarKinematics;
use nncomp_core::model::surface::SurfaceConfig;
use nncomp_core::rt::process::{self, RealtimeInForce};
use nncomp_core::rt::signals;
use nncomp_core::rt::stats::CycleTiming;
use nncomp_core::settings::{robot_kinematics, ConfigError, RobotConfig, RobotModel, RunConfig};
use nncomp_core::trajectory::{ForceProfile, SineTrajectory};
use nncomp_core::transport::ControllerPorts;
use nncomp_core::wire;

use crate::build;
use crate::controller_loop::{
    ControllerCounters, ControllerError, ControllerLoop, ControllerReport, ControllerSettings,
};
use crate::plausibility::{PenetrationLimit, Plausibility};
use crate::preflight::{self, PlantSide, Preflight};
use crate::report;
use crate::settings::{ControllerConfig, Mode};
use crate::tracking::Summary;

/// `nncomp-controller` arguments.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "nncomp-controller",
    version,
    about = "The controller process: runs the NN-compensated control law every sample"
)]
pub struct ControllerArgs {
    #[command(flatten)]
    /// Shared arguments.
    pub common: CommonArgs,
    /// Wait for each answer instead of keeping time (tests, faster than real time).
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Keep time on absolute 1 ms deadlines (the default).
    #[arg(long)]
    pub realtime: bool,
    /// Run without the NN.
    #[arg(long)]
    pub no_nn: bool,
    /// Simulated duration in s (overrides `run.duration_s`); `inf` runs until
    /// stopped.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Start of the error window in s.
    #[arg(long, default_value_t = 0.0)]
    pub from: f64,
    /// Write the time series to this CSV file at exit.
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// The controller's view of an experiment file: its own sections typed,
/// the plant's kept as a plain table.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerFile {
    /// Free text.
    pub description: String,
    /// `[run]`.
    pub run: RunConfig,
    /// `[robot]`: the kinematics, known exactly.
    pub robot: RobotConfig,
    /// `[surface]`: what it presses on, known exactly.
    pub surface: SurfaceConfig,
    /// `[plant]`: the other side's, not read here (the controller never
    /// sees the true dynamics).
    pub plant: toml::Table,
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[trajectory]`.
    pub trajectory: SineTrajectory,
    /// The pre-flight's torque warnings (`crate::preflight::check_torque`),
    /// logged once logging is set up.
    #[serde(skip)]
    pub preflight_warnings: Vec<String>,
}

impl ControllerFile {
    /// The kinematics of `[robot]` against `[surface]` (validated at load).
    pub fn kinematics(&self) -> FiveBarKinematics {
        robot_kinematics(&self.robot, &self.surface).expect("validated at load")
    }

    /// The measurement checks of the run: `[controller]`'s bounds, and on a
    /// compliant `[plant.contact]` (unless `controller.max_penetration_m`
    /// is set) the penetration limit derived from its stiffness at the
    /// largest commanded force (`crate::plausibility`). The controller reads
    /// only these keys of the plant's section, which describe the wall
    /// the experiment presses on, not the robot's dynamics.
    pub fn plausibility(&self) -> Plausibility {
        let mut p = self.controller.plausibility();
        if p.penetration.is_none() {
            p.penetration = compliant_wall(&self.plant).map(|(stiffness, exponent)| {
                PenetrationLimit::derived(stiffness, exponent, largest_force_n(&self.trajectory))
            });
        }
        p
    }

    /// Preset `name` with `overlay` on top and the command line's overrides
    /// (`--duration`, `--no-nn`), the controller's sections validated
    /// together with the error window start `window_from_s`.
    pub fn experiment(
        name: &str,
        overlay: Option<&Path>,
        duration_s: Option<f64>,
        no_nn: bool,
        window_from_s: f64,
    ) -> Result<Self, ConfigError> {
        let mut file: Self = shared::load_layers(name, overlay)?;
        file.trajectory.load_waypoints()?;
        if let Some(d) = duration_s {
            file.run.duration_s = d;
        }
        if no_nn {
            file.controller.nn.enabled = false;
        }
        file.run.validate()?;
        shared::validate_log_level(&file.run)?;
        match file.robot.model {
            RobotModel::FiveBar => {
                robot_kinematics(&file.robot, &file.surface)?;
                file.trajectory.require_line()?;
                file.controller.validate(&file.run)?;
            }
            RobotModel::Urdf => {
                let joints = check_arm(&file.robot, &file.surface, &file.trajectory)?.len();
                file.controller.validate_for_joints(&file.run, joints)?;
            }
        }
        file.trajectory.validate(file.run.sample_period_s)?;
        file.run.check_window(window_from_s)?;
        file.preflight_warnings = file.preflight()?.warnings;
        Ok(file)
    }

    /// What the pre-flight reads of the plant's section (the keys that
    /// describe where the robot starts and what it accepts, not its
    /// dynamics), with the plant's documented defaults for missing keys:
    /// `initial_position_m` (0.35), `torque_limit_nm` (50),
    /// `initial_gap_m` (0).
    pub fn plant_side(&self) -> PlantSide {
        let number = |key: &str, default: f64| {
            self.plant.get(key).map_or(default, |v| {
                v.as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .unwrap_or(default)
            })
        };
        PlantSide {
            initial_position_m: number("initial_position_m", 0.35),
            torque_limit_nm: number("torque_limit_nm", 50.0),
            off_surface: number("initial_gap_m", 0.0) > 0.0,
        }
    }

    /// The pre-flight of `crate::preflight`, on the five-bar or the URDF
    /// arm: the same walk `nncomp sim` and `nncomp run` make. Set-up only.
    pub fn preflight(&self) -> Result<Preflight, ConfigError> {
        match self.robot.model {
            RobotModel::FiveBar => preflight::five_bar(
                &self.controller,
                &self.kinematics(),
                &self.run,
                &self.trajectory,
                &self.plant_side(),
            ),
            RobotModel::Urdf => preflight_urdf(
                &self.robot,
                &self.surface,
                &self.controller,
                &self.run,
                &self.trajectory,
                &self.plant_side(),
            ),
        }
    }
}

/// `(stiffness_n_per_m, exponent)` of a compliant `[plant.contact]`, with
/// the plant's documented defaults for missing keys (1e5 N/m, exponent 1;
/// Kelvin-Voigt is linear); `None` for the rigid wall (the default model).
fn compliant_wall(plant: &toml::Table) -> Option<(f64, f64)> {
    let contact = plant.get("contact")?.as_table()?;
    if contact.get("model").and_then(toml::Value::as_str) != Some("compliant") {
        return None;
    }
    let number = |key: &str, default: f64| {
        contact.get(key).map_or(default, |v| {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .unwrap_or(default)
        })
    };
    let linear = contact.get("damping").and_then(toml::Value::as_str) == Some("kelvin-voigt");
    let exponent = if linear { 1.0 } else { number("exponent", 1.0) };
    Some((number("stiffness_n_per_m", 1e5), exponent))
}

/// The largest force the trajectory commands, N: `force_n`, a sine's crest,
/// the largest step.
fn largest_force_n(t: &SineTrajectory) -> f64 {
    let mut f = t.force_n;
    match t.force_profile {
        ForceProfile::Sine => f += t.force_amplitude_n.abs(),
        ForceProfile::Steps => {
            f = t.force_steps.iter().fold(f, |m, s| m.max(s[1]));
        }
        ForceProfile::Constant | ForceProfile::Ramp => {}
    }
    f
}

/// `nncomp-controller` with the process's arguments.
pub fn main() -> ExitCode {
    controller_main(ControllerArgs::parse())
}

/// The controller's exit summary: the `nncomp sim` keys plus its own.
#[derive(Debug, Serialize)]
pub struct ControllerSummary {
    /// Tracking numbers, as `nncomp sim` prints them.
    #[serde(flatten)]
    pub tracking: Summary,
    /// `lockstep` or `realtime`.
    pub mode: Mode,
    /// Instance name.
    pub instance: String,
    /// Process id.
    pub controller_pid: u32,
    /// Timing percentiles and counts.
    pub timing: TimingSummary,
    /// Cycles without a new state.
    pub states_stale: u64,
    /// Times the plant was declared lost.
    pub plant_lost_events: u64,
    /// Own commands the plant reported refused.
    pub commands_refused: u64,
    /// Joint states ignored for a wrong magic or layout version.
    pub states_rejected_version: u64,
    /// Joint states ignored for a joint count other than the controller's.
    pub states_rejected_joint_count: u64,
    /// States used that reported a transient fault of the plant's bridge.
    pub plant_bridge_faults: u64,
    /// States ignored: from another publisher than the paired plant's.
    pub states_foreign: u64,
    /// States not used for being implausible (off the wall, too fast, back
    /// in time).
    pub states_rejected_implausible: u64,
    /// Lockstep: samples the plant ran on its own clock between cycles (0
    /// in a deterministic run; see `ControllerCounters`).
    pub plant_own_clock_samples: u64,
    /// Real-time settings actually in force.
    pub realtime: RealtimeInForce,
    /// Why it stopped early, if it did.
    pub error: Option<String>,
}

/// The `timing` object of the summaries.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TimingSummary {
    /// Percentiles.
    #[serde(flatten)]
    pub percentiles: CycleTiming,
    /// Cycles over budget.
    pub deadline_misses: u64,
    /// Whole periods skipped.
    pub skipped_periods: u64,
    /// Cycles without a new state.
    pub stale_states: u64,
    /// Cycles that a cache warm-up ran before (`controller.warm_up_us`).
    pub warm_ups: u64,
}

impl TimingSummary {
    fn new(timing: CycleTiming, c: &ControllerCounters) -> Self {
        Self {
            percentiles: timing,
            deadline_misses: c.deadline_misses,
            skipped_periods: c.skipped_periods,
            stale_states: c.states_stale,
            warm_ups: c.warm_ups,
        }
    }
}

/// The controller of a URDF arm, built at its joint count and run.
struct RunArm<'a> {
    config: &'a ControllerFile,
    ports: ControllerPorts,
    settings: ControllerSettings,
    stop: &'a std::sync::atomic::AtomicBool,
    preset: &'a str,
}

impl ArmVisitor for RunArm<'_> {
    type Output = Result<(ControllerReport, Result<(), ControllerError>), String>;
    fn visit<const N: usize, const P: usize>(
        self,
        arm: ConstrainedArm<N, P>,
        description: &ChainDescription,
    ) -> Self::Output {
        let c = self.config;
        let nominal = c
            .controller
            .nominal_chain(description)
            .map_err(|e| e.to_string())?;
        let law = build::arm_cycle(&c.controller, &nominal, arm, &c.run, &c.trajectory)
            .map_err(|e| e.to_string())?;
        let controller = ControllerLoop::new(&c.run, law, self.ports, self.settings);
        Ok(controller.run(self.stop, self.preset))
    }
}

/// `nncomp-controller`: runs the configured duration (`inf`: until a
/// signal; a signal also stops a finite one early) and exits 0; 1 after a
/// fault or a lost plant, 2 for bad input.
pub fn controller_main(args: ControllerArgs) -> ExitCode {
    const WHO: &str = "nncomp-controller";
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => return fail(2, WHO, &e),
    };
    let c = &args.common;
    if let Err(e) = wire::service_names(&c.instance) {
        return fail(2, WHO, &e);
    }
    let config = match ControllerFile::experiment(
        &c.preset,
        c.config.as_deref(),
        args.duration,
        args.no_nn,
        args.from,
    ) {
        Ok(config) => config,
        Err(e) => return fail(2, WHO, &e.to_string()),
    };
    if args.csv.is_some() {
        if let Err(e) = config.run.require_finite_duration(
            "--csv: it keeps every sample, in memory allocated before the run",
        ) {
            return fail(2, WHO, &e.to_string());
        }
    }
    shared::init_logging(args.common.log_format, &config.run.log_level);
    for warning in &config.preflight_warnings {
        tracing::warn!("{warning}");
    }
    let mode = if args.lockstep {
        Mode::Lockstep
    } else {
        Mode::Realtime
    };
    let ports = match ControllerPorts::open(&args.common.instance) {
        Ok(p) => p,
        Err(e) => return fail(1, WHO, &e.to_string()),
    };
    let mut settings = ControllerSettings::from_config(
        &config.controller,
        &config.run,
        mode,
        args.from,
        args.csv.is_some(),
    );
    settings.plausibility = config.plausibility();
    let realtime = process::apply(&config.controller.realtime);
    tracing::info!(instance = %args.common.instance, mode = ?mode, cycles = settings.cycles, "controller running");
    let preset = &args.common.preset;
    let (report, result) = match config.robot.model {
        RobotModel::FiveBar => {
            let law = build::five_bar_cycle(
                &config.controller,
                &config.kinematics(),
                &config.run,
                &config.trajectory,
            );
            ControllerLoop::new(&config.run, law, ports, settings).run(&stop, preset)
        }
        RobotModel::Urdf => {
            let run_arm = RunArm {
                config: &config,
                ports,
                settings,
                stop: &stop,
                preset,
            };
            match with_arm(&config.robot, &config.surface, run_arm) {
                Ok((Ok(ran), _)) => ran,
                Ok((Err(e), _)) => return fail(2, WHO, &e),
                Err(e) => return fail(2, WHO, &e.to_string()),
            }
        }
    };
    if let Err(e) = &result {
        tracing::error!(error = %e, "controller stopped early; the safe command was sent");
    }
    if let Some(path) = &args.csv {
        if let Err(e) = report::write_records_csv(path, &report.run.records) {
            tracing::error!(path = %path.display(), error = %e, "cannot write the CSV");
        }
    }
    let summary = ControllerSummary {
        tracking: report.run.summary.clone(),
        mode,
        instance: args.common.instance.clone(),
        controller_pid: std::process::id(),
        timing: TimingSummary::new(report.timing, &report.counters),
        states_stale: report.counters.states_stale,
        plant_lost_events: report.counters.plant_lost_events,
        commands_refused: report.counters.commands_refused,
        states_rejected_version: report.counters.states_rejected_version,
        states_rejected_joint_count: report.counters.states_rejected_joint_count,
        plant_bridge_faults: report.counters.plant_bridge_faults,
        states_foreign: report.counters.states_foreign,
        states_rejected_implausible: report.counters.states_rejected_implausible,
        plant_own_clock_samples: report.counters.plant_own_clock_samples,
        realtime,
        error: result.as_ref().err().map(|e| e.to_string()),
    };
    print_summary(&summary, args.common.json, || {
        // The same table as `nncomp run`'s, without the plant's part.
        serde_json::to_value(&summary)
            .map(|v| report::run_table(&v))
            .unwrap_or_default()
    });
    if result.is_ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// The pre-flight of a `[robot] model = "urdf"` experiment
/// (`crate::preflight::arm`): the arm of `robot` on `surface` at its joint
/// count, with the nominal model the controller builds from it (the
/// URDF's inertia times `controller.nominal_inertia_scale`, the bodies of
/// `controller.nominal_links` in place). The
/// controller daemon and `nncomp sim`/`run` both call it. Set-up only.
pub fn preflight_urdf(
    robot: &RobotConfig,
    surface: &SurfaceConfig,
    controller: &ControllerConfig,
    run: &RunConfig,
    trajectory: &SineTrajectory,
    plant: &PlantSide,
) -> Result<Preflight, ConfigError> {
    /// Walks the path on the arm.
    struct Walk<'a> {
        controller: &'a ControllerConfig,
        run: &'a RunConfig,
        trajectory: &'a SineTrajectory,
        plant: &'a PlantSide,
    }
    impl ArmVisitor for Walk<'_> {
        type Output = Result<Preflight, ConfigError>;
        fn visit<const N: usize, const P: usize>(
            self,
            arm: ConstrainedArm<N, P>,
            description: &ChainDescription,
        ) -> Self::Output {
            preflight::arm(
                self.controller,
                &self.controller.nominal_chain(description)?,
                arm,
                self.run,
                self.trajectory,
                self.plant,
            )
        }
    }
    let walk = Walk {
        controller,
        run,
        trajectory,
        plant,
    };
    with_arm(robot, surface, walk)?.0
}
