//! The `nncomp-plant` command line (feature `cli`): arguments, the plant's
//! view of an experiment file, logging, signals, the bridge chosen by
//! `--bridge` or `plant.bridge`, and the exit summary.

use std::process::ExitCode;

use clap::Parser;
use serde::{Deserialize, Serialize};

use nncomp_core::arm_setup::{with_arm, ArmVisitor};
use nncomp_core::cli::{self as shared, CommonArgs};
use nncomp_core::model::chain::ChainDescription;
use nncomp_core::model::constrained_arm::ConstrainedArm;
use nncomp_core::model::five_bar::FiveBarKinematics;
use nncomp_core::model::surface::SurfaceConfig;
use nncomp_core::rt::process::{self, RealtimeInForce};
use nncomp_core::rt::signals;
use nncomp_core::settings::{robot_kinematics, ConfigError, RobotConfig, RobotModel, RunConfig};
use nncomp_core::transport::PlantPorts;
use nncomp_core::wire;

use crate::bridge::Bridge;
use crate::mock::MockBridge;
use crate::runtime::{PlantCounters, PlantRuntime, RuntimeError};
use crate::settings::{BridgeKind, Clocking, PlantConfig};
use crate::sim::arm::ArmSim;
use crate::sim::{self, SimBridge};

/// `nncomp-plant` arguments.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "nncomp-plant",
    version,
    about = "The plant process: runs a bridge (the simulated five-bar by default) behind the safety runtime and publishes its joint state"
)]
pub struct PlantArgs {
    #[command(flatten)]
    /// Shared arguments.
    pub common: CommonArgs,
    /// Who owns the clock (overrides `plant.clock`).
    #[arg(long, value_enum)]
    pub clock: Option<ClockArg>,
    /// Which bridge (overrides `plant.bridge`).
    #[arg(long, value_enum)]
    pub bridge: Option<BridgeArg>,
    /// Turn the command watchdog off (lockstep runs, where the controller
    /// has no deadline).
    #[arg(long)]
    pub no_watchdog: bool,
}

/// `--clock` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockArg {
    /// One sample per command received.
    Follow,
    /// The plant's own clock.
    FreeRun,
}

/// `--bridge` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BridgeArg {
    /// The simulated five-bar on the wall.
    Sim,
    /// The mirror bridge with the faults of `[plant.mock]`.
    Mock,
}

/// The plant's view of an experiment file: its own sections typed, the
/// controller's kept as plain tables.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantFile {
    /// Free text.
    pub description: String,
    /// `[run]`.
    pub run: RunConfig,
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[surface]`.
    pub surface: SurfaceConfig,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`: the other side's, not read here.
    pub controller: toml::Table,
    /// `[trajectory]`: the controller's, not read here.
    pub trajectory: toml::Table,
}

impl PlantFile {
    /// The kinematics of `[robot]` against `[surface]` (validated at load).
    pub fn kinematics(&self) -> FiveBarKinematics {
        robot_kinematics(&self.robot, &self.surface).expect("validated at load")
    }

    /// Preset `name` with `overlay` on top, the plant's sections validated.
    pub fn load(name: &str, overlay: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        let file: Self = shared::load_layers(name, overlay)?;
        file.run.validate()?;
        shared::validate_log_level(&file.run)?;
        match file.robot.model {
            RobotModel::FiveBar => {
                let robot = robot_kinematics(&file.robot, &file.surface)?;
                file.plant.validate(&file.run, &robot)?;
            }
            RobotModel::Urdf => {
                file.plant.validate_for_arm(&file.run)?;
                let (built, _) = with_arm(
                    &file.robot,
                    &file.surface,
                    ArmSimOf {
                        plant: &file.plant,
                        run: &file.run,
                        serve: None,
                    },
                )?;
                built.map_err(|e| ConfigError::OutOfRange {
                    key: "robot.home_q_rad",
                    value: format!("{:?}", file.robot.home_q_rad),
                    expected: format!("gives no start: {e}"),
                })?;
            }
        }
        Ok(file)
    }
}

/// The plant's exit summary.
#[derive(Debug, Serialize)]
pub struct PlantSummary {
    /// Always "plant".
    pub role: &'static str,
    /// Instance name.
    pub instance: String,
    /// Which bridge ran.
    pub bridge: &'static str,
    /// Clocking used.
    pub clock: Clocking,
    /// Process id.
    pub pid: u32,
    /// What it counted.
    #[serde(flatten)]
    pub counters: PlantCounters,
    /// Time of the last state, s.
    pub time_s: f64,
    /// Real-time settings actually in force.
    pub realtime: RealtimeInForce,
    /// Why it stopped, if not by a signal.
    pub error: Option<String>,
}

/// `nncomp-plant` with the process's arguments.
pub fn main() -> ExitCode {
    plant_main(PlantArgs::parse())
}

/// `nncomp-plant`: runs until SIGINT/SIGTERM; exit 0 after a clean stop,
/// 1 after a fault, 2 for bad arguments or configuration.
pub fn plant_main(args: PlantArgs) -> ExitCode {
    const WHO: &str = "nncomp-plant";
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => return shared::fail(2, WHO, &e),
    };
    let c = &args.common;
    if let Err(e) = wire::service_names(&c.instance) {
        return shared::fail(2, WHO, &e);
    }
    let file = match PlantFile::load(&c.preset, c.config.as_deref()) {
        Ok(f) => f,
        Err(e) => return shared::fail(2, WHO, &e.to_string()),
    };
    shared::init_logging(c.log_format, &file.run.log_level);
    let mut settings = file.plant.runtime_settings(&file.run);
    settings.clocking = match args.clock {
        Some(ClockArg::Follow) => Clocking::Follow,
        Some(ClockArg::FreeRun) => Clocking::FreeRun,
        None => file.plant.clock,
    };
    if args.no_watchdog {
        settings.watchdog_periods = 0;
    }
    let kind = match args.bridge {
        Some(BridgeArg::Sim) => BridgeKind::Sim,
        Some(BridgeArg::Mock) => BridgeKind::Mock,
        None => file.plant.bridge,
    };
    let ports = match PlantPorts::open(&c.instance) {
        Ok(p) => p,
        Err(e) => return shared::fail(1, WHO, &e.to_string()),
    };
    let realtime = process::apply(&file.plant.realtime);
    let p = &file.plant;
    let outcome = match (kind, file.robot.model) {
        (BridgeKind::Sim, RobotModel::Urdf) => {
            let serving = ArmSimOf {
                plant: p,
                run: &file.run,
                serve: Some(Serving {
                    ports,
                    settings,
                    stop: &stop,
                }),
            };
            match with_arm(&file.robot, &file.surface, serving) {
                Ok((Ok(outcome), _)) => outcome.expect("served"),
                Ok((Err(e), _)) => return shared::fail(2, WHO, &e),
                Err(e) => return shared::fail(2, WHO, &e.to_string()),
            }
        }
        (BridgeKind::Mock, RobotModel::Urdf) => return shared::fail(
            2,
            WHO,
            "--bridge mock mirrors the five-bar's two joints; a URDF arm runs on the sim bridge",
        ),
        (BridgeKind::Sim, RobotModel::FiveBar) => serve(
            SimBridge::new(sim::plant(&p.sim_params(), &file.kinematics(), &file.run)),
            ports,
            settings,
            &stop,
        ),
        (BridgeKind::Mock, RobotModel::FiveBar) => {
            let q0 = sim::initial_configuration(&file.kinematics(), p.initial_position_m)
                .expect("validated config has a reachable start");
            serve(
                MockBridge::new(p.mock, file.run.sample_period_s, [q0[0], q0[1]]),
                ports,
                settings,
                &stop,
            )
        }
    };
    let summary = PlantSummary {
        role: "plant",
        instance: c.instance.clone(),
        bridge: outcome.bridge,
        clock: settings.clocking,
        pid: std::process::id(),
        counters: outcome.counters,
        time_s: outcome.time_s,
        realtime,
        error: outcome.result.as_ref().err().map(|e| e.to_string()),
    };
    shared::print_summary(&summary, c.json, || {
        let realtime = serde_json::to_value(&summary.realtime).unwrap_or_default();
        format!(
            "{}realtime               {}\n",
            plant_table(&summary),
            shared::realtime_text(&realtime)
        )
    });
    match outcome.result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "plant stopped on a fault");
            ExitCode::from(1)
        }
    }
}

/// What one run of the runtime left.
struct Outcome {
    bridge: &'static str,
    counters: PlantCounters,
    time_s: f64,
    result: Result<(), RuntimeError>,
}

/// What serving a bridge takes besides the bridge.
struct Serving<'a> {
    ports: PlantPorts,
    settings: crate::settings::RuntimeSettings,
    stop: &'a std::sync::atomic::AtomicBool,
}

/// A URDF arm's simulated plant of `[plant]`, built at its joint count and
/// served until stopped (or, without `serve`, only built: the check at
/// load).
struct ArmSimOf<'a> {
    plant: &'a PlantConfig,
    run: &'a RunConfig,
    serve: Option<Serving<'a>>,
}

impl ArmVisitor for ArmSimOf<'_> {
    type Output = Result<Option<Outcome>, String>;
    fn visit<const N: usize, const P: usize>(
        self,
        arm: ConstrainedArm<N, P>,
        _description: &ChainDescription,
    ) -> Self::Output {
        let bridge = ArmSim::new(arm, &self.plant.arm_params(), self.run.sample_period_s)
            .map_err(|e| e.to_string())?;
        Ok(self
            .serve
            .map(|s| serve(bridge, s.ports, s.settings, s.stop)))
    }
}

/// Runs `bridge` behind the runtime until `stop`.
fn serve<B: Bridge<N>, const N: usize>(
    bridge: B,
    ports: PlantPorts,
    settings: crate::settings::RuntimeSettings,
    stop: &std::sync::atomic::AtomicBool,
) -> Outcome {
    let name = bridge.name();
    let mut runtime = match PlantRuntime::new(bridge, ports, settings) {
        Ok(r) => r,
        Err(e) => {
            return Outcome {
                bridge: name,
                counters: PlantCounters::default(),
                time_s: 0.0,
                result: Err(e),
            }
        }
    };
    tracing::info!(bridge = name, clock = ?settings.clocking, "plant running");
    let result = runtime.run(stop);
    Outcome {
        bridge: name,
        counters: *runtime.counters(),
        time_s: runtime.last_reading().time_s,
        result,
    }
}

fn plant_table(s: &PlantSummary) -> String {
    let c = &s.counters;
    format!(
        "plant {} ({}, {:?}): {} samples, {:.3} s; commands: {} received, {} applied, rejected {} non-finite, {} over limit, {} stale, {} wrong layout, {} wrong joint count; {} watchdog trips, {} safe-torque samples, {} bridge faults{}\n",
        s.instance,
        s.bridge,
        s.clock,
        c.samples,
        s.time_s,
        c.commands_received,
        c.commands_applied,
        c.commands_rejected_nonfinite,
        c.commands_rejected_limit,
        c.commands_rejected_stale,
        c.commands_rejected_version,
        c.commands_rejected_joint_count,
        c.watchdog_trips,
        c.safe_torque_cycles,
        c.bridge_transient_faults,
        s.error.as_ref().map(|e| format!("; stopped: {e}")).unwrap_or_default()
    )
}
