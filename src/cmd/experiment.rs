//! `nncomp sim`, `nncomp run` and `nncomp plot`: the experiment in one
//! process or two, and its figures.

use std::path::PathBuf;

use clap::Args;

use nncomp::experiment::Config;
use nncomp::launcher::{self, RunRequest};
use nncomp::report;
use nncomp::rt::signals;
use nncomp::settings::RobotModel;
use nncomp::sim::{self, SimRun};

use super::Failure;

#[derive(Args)]
pub(crate) struct RunArgs {
    #[command(flatten)]
    exp: ExperimentArgs,
    /// No timer: each cycle waits for the plant's answer (as fast as possible).
    #[arg(long, conflicts_with = "realtime")]
    lockstep: bool,
    /// 1 ms absolute deadlines (the default).
    #[arg(long)]
    realtime: bool,
    /// Write the figures (SVG) into this directory; makes a second run with
    /// the NN toggled, in the same mode, for the comparison.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Instance name (services `nncomp/<instance>/...`), so that monitors
    /// can find the run; default a fresh `run-<pid>-<ns>`.
    #[arg(long)]
    instance: Option<String>,
    /// Run this bridge command in place of nncomp-plant (through `sh -c`;
    /// `--instance`, `--preset` and `--config` are appended), e.g.
    /// "python3 examples/python_bridge.py". docs/BRIDGE.md.
    #[arg(long, value_name = "COMMAND")]
    bridge: Option<String>,
    /// Seconds the bridge may take to publish its first joint state.
    #[arg(long, default_value_t = 10.0, requires = "bridge")]
    bridge_timeout: f64,
}

#[derive(Args)]
pub(crate) struct PlotArgs {
    /// CSV of the run with the NN.
    #[arg(long)]
    csv: PathBuf,
    /// CSV of the run without the NN, drawn alongside.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Directory for the SVG files.
    #[arg(long)]
    out: PathBuf,
    /// Title prefix of the figures.
    #[arg(long, default_value = "nncomp")]
    title: String,
    /// Draw only from this time on, s (the axes follow the window: `--from
    /// 6` shows the steady error, which the -10 N of t = 0 hides).
    #[arg(long, default_value_t = 0.0)]
    from: f64,
}

/// What `sim` and `run` share.
#[derive(Args)]
pub(crate) struct ExperimentArgs {
    /// Preset to start from (see `nncomp presets`).
    #[arg(long, default_value = "tuned-case1")]
    preset: String,
    /// TOML file layered over the preset (any subset of keys).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run without the NN compensator.
    #[arg(long)]
    no_nn: bool,
    /// Simulated duration in s (overrides `run.duration_s`); `inf` (`nncomp
    /// run` only) runs until stopped.
    #[arg(long)]
    duration: Option<f64>,
    /// Start of the window the errors are summarised over, in s.
    #[arg(long, default_value_t = 0.0)]
    from: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Write the time series to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the joint states, commands, telemetry and (`run` only) timing
    /// events to this MCAP file, the joint states and measured wrenches
    /// also as `sensor_msgs/JointState` and `geometry_msgs/WrenchStamped`
    /// (docs/MONITORING.md).
    #[arg(long)]
    mcap: Option<PathBuf>,
}

impl ExperimentArgs {
    /// The experiment; a bad one (its pre-flight included) is a usage
    /// failure (exit status 2). The pre-flight's warnings are printed.
    fn config(&self) -> Result<Config, Failure> {
        let config = Config::experiment(
            &self.preset,
            self.config.as_deref(),
            self.duration,
            self.no_nn,
            self.from,
        )
        .map_err(|e| Failure::Usage(e.to_string()))?;
        for warning in config.preflight_warnings() {
            eprintln!("nncomp: warning: {warning}");
        }
        Ok(config)
    }
}

#[derive(Args)]
pub(crate) struct SimArgs {
    #[command(flatten)]
    exp: ExperimentArgs,
    /// Write the figures (SVG) into this directory; runs with and without the NN.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub(crate) fn run_sim(args: &SimArgs) -> Result<(), Failure> {
    let config = args.exp.config()?;
    config
        .run
        .require_finite_duration("`nncomp sim`, which has no other end")
        .map_err(|e| Failure::Usage(e.to_string()))?;
    if config.robot.model == RobotModel::Urdf {
        return Ok(run_sim_urdf(&config, args)?);
    }
    let record = args.exp.csv.is_some() || args.plot.is_some();
    let run = match &args.exp.mcap {
        None => sim::simulate(&config, &args.exp.preset, args.exp.from, record)
            .map_err(|e| e.to_string())?,
        Some(path) => sim_recorded(&config, args, record, path)?,
    };
    if let Some(path) = &args.exp.csv {
        report::write_csv(path, &run.samples)
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        plot_both(&config, args, &run, dir)?;
    }
    if args.exp.json {
        println!(
            "{}",
            serde_json::to_string(&run.summary).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", report::summary_table(&run.summary));
    }
    Ok(())
}

/// `nncomp sim` for a URDF arm: one run, its summary (a table, or one
/// JSON object with `--json`).
fn run_sim_urdf(config: &Config, args: &SimArgs) -> Result<(), String> {
    use nncomp::arm_loop::simulate_urdf_recorded;
    if args.exp.mcap.is_some() {
        config
            .require_five_bar("with `nncomp sim --mcap`")
            .map_err(|e| e.to_string())?;
    }
    let (preset, from) = (&args.exp.preset, args.exp.from);
    let record = args.exp.csv.is_some() || args.plot.is_some();
    let (run, records) = simulate_urdf_recorded(config, preset, from, record)?;
    if let Some(path) = &args.exp.csv {
        report::write_records_csv(path, &records)
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        let mut other = config.clone();
        other.controller.nn.enabled = !config.controller.nn.enabled;
        let (_, other_records) = simulate_urdf_recorded(&other, preset, from, true)?;
        let (with_nn, without_nn) = if config.controller.nn.enabled {
            (&records, &other_records)
        } else {
            (&other_records, &records)
        };
        for p in
            report::plot_figures(dir, preset, with_nn, without_nn).map_err(|e| e.to_string())?
        {
            eprintln!("wrote {}", p.display());
        }
    }
    if args.exp.json {
        println!(
            "{}",
            serde_json::to_string(&run).map_err(|e| e.to_string())?
        );
    } else {
        let s = &run.summary;
        println!(
            "URDF arm ({} joints: {}), NN {}, {} cycles; over [{}, {}] s:",
            run.joints.len(),
            run.joints.join(", "),
            if run.nn { "on" } else { "off" },
            s.cycles,
            run.window_from_s,
            run.duration_s
        );
        println!(
            "  position error RMS   {:.4} mm",
            s.position_error_rms_m * 1e3
        );
        println!("  task error RMS       {:.6} (m and rad)", s.task_error_rms);
        println!("  force error RMS      {:.4} N", s.force_error_rms_n);
        println!("  smallest force       {:.4} N", s.force_min_n);
        println!("  largest |torque|     {:.3} N m", s.torque_max_nm);
    }
    Ok(())
}

/// `nncomp sim --mcap`: the run, written to the MCAP file as it goes.
fn sim_recorded(
    config: &Config,
    args: &SimArgs,
    record: bool,
    path: &std::path::Path,
) -> Result<SimRun, String> {
    use nncomp::recording::{self, ClockMap, McapRecording, RobotNames};
    let source = format!("sim:{}", args.exp.preset);
    let robot = RobotNames::of(config).map_err(|e| e.to_string())?;
    let mut mcap = McapRecording::create(
        path,
        &source,
        ClockMap::starting_at(recording::wall_ns()),
        robot,
    )
    .map_err(|e| e.to_string())?;
    let mut failure = None;
    let nn = config.controller.nn.enabled;
    let run = sim::simulate_observed(config, &args.exp.preset, args.exp.from, record, |o| {
        for sample in recording::sim::streams(o, nn) {
            if let (Err(e), None) = (mcap.record(&sample), &failure) {
                failure = Some(e.to_string());
            }
        }
    })
    .map_err(|e| e.to_string())?;
    if let Some(e) = failure {
        return Err(e);
    }
    let counts = mcap.finish().map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {} samples of each stream to {}",
        counts.telemetry.written,
        path.display()
    );
    Ok(run)
}

/// The figures compare the loop with and without the NN, so the other run is
/// made here with the same configuration.
fn plot_both(
    config: &Config,
    args: &SimArgs,
    run: &SimRun,
    dir: &std::path::Path,
) -> Result<(), String> {
    let mut other = config.clone();
    other.controller.nn.enabled = !config.controller.nn.enabled;
    let other_run =
        sim::simulate(&other, &args.exp.preset, args.exp.from, true).map_err(|e| e.to_string())?;
    let (with_nn, without_nn) = if config.controller.nn.enabled {
        (&run.records, &other_run.records)
    } else {
        (&other_run.records, &run.records)
    };
    let paths = report::plot_figures(dir, &args.exp.preset, with_nn, without_nn)
        .map_err(|e| e.to_string())?;
    for p in paths {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

pub(crate) fn run_two_process(args: &RunArgs) -> Result<(), Failure> {
    // Fail on a bad config here, before any process starts.
    let config = args.exp.config()?;
    if args.exp.csv.is_some() || args.plot.is_some() {
        config
            .run
            .require_finite_duration(
                "--csv and --plot: they keep every sample, in memory allocated before the run",
            )
            .map_err(|e| Failure::Usage(e.to_string()))?;
    }
    let stop = signals::install()?;
    let scratch = args.plot.as_ref().map(|dir| {
        let _ = std::fs::create_dir_all(dir);
        (dir.join("run.csv"), dir.join("run-toggled.csv"))
    });
    let request = RunRequest {
        preset: args.exp.preset.clone(),
        config: args.exp.config.clone(),
        no_nn: args.exp.no_nn,
        lockstep: args.lockstep,
        duration: args.exp.duration,
        from: args.exp.from,
        csv: args
            .exp
            .csv
            .clone()
            .or_else(|| scratch.as_ref().map(|s| s.0.clone())),
        instance: args.instance.clone(),
        mcap: args.exp.mcap.clone(),
        bridge: args.bridge.clone().map(|command| launcher::BridgeCommand {
            command,
            timeout: std::time::Duration::from_secs_f64(args.bridge_timeout),
        }),
    };
    if !(args.bridge_timeout.is_finite() && args.bridge_timeout > 0.0) {
        return Err(Failure::Usage(format!(
            "--bridge-timeout {}: must be a positive number of seconds",
            args.bridge_timeout
        )));
    }
    if let Some(name) = &request.instance {
        nncomp::wire::service_names(name)?;
    }
    let outcome = launcher::run(&request, &stop)?;
    if args.exp.json {
        println!("{}", outcome.summary);
    } else {
        print!("{}", report::run_table(&outcome.summary));
    }
    if !outcome.failures.is_empty() {
        return Err(Failure::Fault(outcome.failures.join("; ")));
    }
    if let (Some(dir), Some((first, second))) = (&args.plot, &scratch) {
        let toggled = RunRequest {
            no_nn: !args.exp.no_nn,
            csv: Some(second.clone()),
            mcap: None,
            ..request
        };
        let other = launcher::run(&toggled, &stop)?;
        if !other.failures.is_empty() {
            return Err(Failure::Fault(format!(
                "comparison run: {}",
                other.failures.join("; ")
            )));
        }
        let first_csv = request.csv.as_ref().unwrap_or(first);
        let (with_nn, without_nn) = if args.exp.no_nn {
            (second, first_csv)
        } else {
            (first_csv, second)
        };
        draw(dir, &args.exp.preset, with_nn, Some(without_nn), 0.0)?;
    }
    Ok(())
}

pub(crate) fn plot(args: &PlotArgs) -> Result<(), String> {
    if !args.from.is_finite() || args.from < 0.0 {
        return Err(format!("--from {}: must be a time >= 0 s", args.from));
    }
    draw(
        &args.out,
        &args.title,
        &args.csv,
        args.baseline.as_deref(),
        args.from,
    )
}

/// Draws the figures of the records from `from_s` on (the axes are fitted
/// to what is drawn).
fn draw(
    dir: &std::path::Path,
    title: &str,
    with_nn: &std::path::Path,
    without_nn: Option<&std::path::Path>,
    from_s: f64,
) -> Result<(), String> {
    let mut a = report::read_records_csv(with_nn).map_err(|e| e.to_string())?;
    let mut b = match without_nn {
        Some(p) => report::read_records_csv(p).map_err(|e| e.to_string())?,
        None => Vec::new(),
    };
    a.retain(|r| r.t >= from_s);
    b.retain(|r| r.t >= from_s);
    if a.is_empty() {
        return Err(format!(
            "{}: no sample from t = {from_s} s on (--from)",
            with_nn.display()
        ));
    }
    for p in report::plot_figures(dir, title, &a, &b).map_err(|e| e.to_string())? {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
