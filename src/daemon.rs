//! What the two daemon binaries do, so that their `main`s stay a few lines:
//! arguments, logging, signals, building the loop from the config, and the
//! exit summary.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use serde::Serialize;
use tracing_subscriber::EnvFilter;

use crate::config::Config;
use crate::controller_loop::{ControllerCounters, ControllerLoop, ControllerSettings, Mode};
use crate::plant_loop::{Clocking, PlantCounters, PlantLoop, PlantLoopSettings};
use crate::rt::setup::{self as rt_setup, RealtimeInForce};
use crate::rt::signals;
use crate::rt::stats::CycleTiming;
use crate::sim::Summary;
use crate::transport::{ControllerPorts, PlantPorts};
use crate::{report, setup};

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Arguments both daemons take.
#[derive(Debug, Clone, Args)]
pub struct CommonArgs {
    /// Instance name: services are `nncomp/<instance>/...`.
    #[arg(long)]
    pub instance: String,
    /// Preset to start from.
    #[arg(long, default_value = "tuned-case1")]
    pub preset: String,
    /// TOML file layered over the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the exit summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Log format on stderr (level from RUST_LOG, default `info`).
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// `nncomp-plant` arguments.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "nncomp-plant",
    version,
    about = "The plant process: integrates the constrained five-bar and publishes its joint state"
)]
pub struct PlantArgs {
    #[command(flatten)]
    /// Shared arguments.
    pub common: CommonArgs,
    /// Who owns the clock (overrides `plant.clock`).
    #[arg(long, value_enum)]
    pub clock: Option<ClockArg>,
    /// Turn the command watchdog off (lockstep runs, where the controller
    /// has no deadline).
    #[arg(long)]
    pub no_watchdog: bool,
}

/// `--clock` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// One sample per command received.
    Follow,
    /// The plant's own clock.
    FreeRun,
}

/// `nncomp-controller` arguments.
#[derive(Debug, Clone, clap::Parser)]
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

/// Sends `tracing` (and iceoryx2's log, through its `tracing` feature) to
/// stderr in the chosen format; `RUST_LOG` picks the level, else
/// `run.log_level` of the config (`level`).
pub fn init_logging(format: LogFormat, level: &str) {
    let filter = EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(level))
        .unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().flatten_event(true).try_init(),
    };
}

fn load(common: &CommonArgs) -> Result<Config, String> {
    crate::wire::service_names(&common.instance)?;
    Config::layered(&common.preset, common.config.as_deref()).map_err(|e| e.to_string())
}

/// The plant's exit summary.
#[derive(Debug, Serialize)]
pub struct PlantSummary {
    /// Always "plant".
    pub role: &'static str,
    /// Instance name.
    pub instance: String,
    /// Clocking used.
    pub clock: Clocking,
    /// Process id.
    pub pid: u32,
    /// What it counted.
    #[serde(flatten)]
    pub counters: PlantCounters,
    /// Simulation time reached, s.
    pub time_s: f64,
    /// Real-time settings actually in force.
    pub realtime: RealtimeInForce,
    /// Why it stopped, if not by a signal.
    pub error: Option<String>,
}

/// `nncomp-plant`: runs until SIGINT/SIGTERM; exit 0 after a clean stop,
/// 1 after a fault, 2 for bad arguments or configuration.
pub fn plant_main(args: PlantArgs) -> ExitCode {
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => return fail(2, "nncomp-plant", &e),
    };
    let config = match load(&args.common) {
        Ok(c) => c,
        Err(e) => return fail(2, "nncomp-plant", &e),
    };
    init_logging(args.common.log_format, &config.run.log_level);
    let p = &config.plant;
    let settings = PlantLoopSettings {
        clocking: match args.clock {
            Some(ClockArg::Follow) => Clocking::Follow,
            Some(ClockArg::FreeRun) => Clocking::FreeRun,
            None => p.clock,
        },
        period_ns: (config.run.sample_period_s * 1e9).round() as u64,
        torque_limit_nm: p.torque_limit_nm,
        over_limit: p.over_limit,
        safe_torque: p.safe_torque,
        safe_damping_nm_s: p.safe_damping_nm_s,
        watchdog_periods: if args.no_watchdog {
            0
        } else {
            p.watchdog_periods
        },
    };
    let ports = match PlantPorts::open(&args.common.instance) {
        Ok(p) => p,
        Err(e) => return fail(1, "nncomp-plant", &e.to_string()),
    };
    let realtime = rt_setup::apply(&config.plant.realtime);
    tracing::info!(instance = %args.common.instance, clock = ?settings.clocking, "plant running");
    let mut plant_loop = PlantLoop::new(setup::plant(&config), ports, settings);
    let result = plant_loop.run(&stop);
    let summary = PlantSummary {
        role: "plant",
        instance: args.common.instance.clone(),
        clock: settings.clocking,
        pid: std::process::id(),
        counters: *plant_loop.counters(),
        time_s: plant_loop.counters().samples as f64 * config.run.sample_period_s,
        realtime,
        error: result.as_ref().err().map(|e| e.to_string()),
    };
    print_summary(&summary, args.common.json, || {
        let realtime = serde_json::to_value(&summary.realtime).unwrap_or_default();
        format!(
            "{}realtime               {}\n",
            plant_table(&summary),
            report::realtime_text(&realtime)
        )
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "plant stopped on a fault");
            ExitCode::from(1)
        }
    }
}

fn plant_table(s: &PlantSummary) -> String {
    let c = &s.counters;
    format!(
        "plant {} ({:?}): {} samples, {:.3} s; commands: {} received, {} applied, rejected {} non-finite, {} over limit, {} stale, {} wrong layout; {} watchdog trips, {} safe-torque samples{}\n",
        s.instance,
        s.clock,
        c.samples,
        s.time_s,
        c.commands_received,
        c.commands_applied,
        c.commands_rejected_nonfinite,
        c.commands_rejected_limit,
        c.commands_rejected_stale,
        c.commands_rejected_version,
        c.watchdog_trips,
        c.safe_torque_cycles,
        s.error.as_ref().map(|e| format!("; stopped: {e}")).unwrap_or_default()
    )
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

/// `nncomp-controller`: runs the configured duration (`inf`: until a
/// signal; a signal also stops a finite one early) and exits 0; 1 after a
/// fault or a lost plant, 2 for bad input.
pub fn controller_main(args: ControllerArgs) -> ExitCode {
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => return fail(2, "nncomp-controller", &e),
    };
    let c = &args.common;
    if let Err(e) = crate::wire::service_names(&c.instance) {
        return fail(2, "nncomp-controller", &e);
    }
    let config = match Config::experiment(
        &c.preset,
        c.config.as_deref(),
        args.duration,
        args.no_nn,
        args.from,
    ) {
        Ok(config) => config,
        Err(e) => return fail(2, "nncomp-controller", &e.to_string()),
    };
    if args.csv.is_some() {
        if let Err(e) = config.require_finite_duration(
            "--csv: it keeps every sample, in memory allocated before the run",
        ) {
            return fail(2, "nncomp-controller", &e.to_string());
        }
    }
    init_logging(args.common.log_format, &config.run.log_level);
    let mode = if args.lockstep {
        Mode::Lockstep
    } else {
        Mode::Realtime
    };
    let ports = match ControllerPorts::open(&args.common.instance) {
        Ok(p) => p,
        Err(e) => return fail(1, "nncomp-controller", &e.to_string()),
    };
    let settings = ControllerSettings::from_config(&config, mode, args.from, args.csv.is_some());
    let realtime = rt_setup::apply(&config.controller.realtime);
    tracing::info!(instance = %args.common.instance, mode = ?mode, cycles = settings.cycles, "controller running");
    let controller = ControllerLoop::new(&config, setup::control_law(&config), ports, settings);
    let (report, result) = controller.run(&stop, &args.common.preset);
    if let Err(e) = &result {
        tracing::error!(error = %e, "controller stopped early; the safe command was sent");
    }
    if let Some(path) = &args.csv {
        if let Err(e) = report::write_csv(path, &report.run.samples) {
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

fn print_summary<T: Serialize>(summary: &T, json: bool, table: impl FnOnce() -> String) {
    if json {
        match serde_json::to_string(summary) {
            Ok(line) => println!("{line}"),
            Err(e) => eprintln!("cannot encode the summary: {e}"),
        }
    } else {
        print!("{}", table());
    }
}

fn fail(code: u8, who: &str, message: &str) -> ExitCode {
    eprintln!("{who}: {message}");
    ExitCode::from(code)
}
