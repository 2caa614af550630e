//! `nncomp`: the command-line tool. `nncomp sim` runs the paper's experiment
//! in one process, `nncomp run` through the two daemons, `nncomp record`
//! and `nncomp plot` watch and draw a running instance.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use nncomp::experiment::{Config, PRESETS};
use nncomp::launcher::{self, RunRequest};
use nncomp::report;
use nncomp::rt::signals;
use nncomp::sim::{self, SimRun};

#[derive(Parser)]
#[command(
    name = "nncomp",
    version,
    about = "On-line NN compensator for a constrained five-bar robot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run plant and controller in one process (sampled-data loop, no transport).
    Sim(SimArgs),
    /// Run the experiment as two processes (nncomp-plant, nncomp-controller) over iceoryx2.
    Run(RunArgs),
    /// Attach to a running instance and write its telemetry as CSV and/or
    /// all its streams as MCAP, until stopped or idle.
    Record(RecordArgs),
    /// Draw the figures from CSV files written by `sim --csv`, `run --csv` or `record`.
    Plot(PlotArgs),
    /// A live view of a running instance in the terminal (q to quit).
    Watch(WatchArgs),
    /// Publish an instance's telemetry, joint states and timing on Zenoh
    /// for other machines: one way, never into the local services (cargo
    /// feature `zenoh`).
    Relay(RelayArgs),
    /// Run a grid of configurations (a sweep file) through the in-process
    /// simulation on all cores, one JSON line per point; resumable, and one
    /// point alone with --index (or SLURM_ARRAY_TASK_ID / JOB_COMPLETION_INDEX).
    Sweep(SweepArgs),
    /// List the presets shipped with the tool.
    Presets,
    /// List the instances on this machine (from iceoryx2's node list): roles, pids, alive or dead.
    List(ListArgs),
    /// Check a plant-side process (a bridge) against docs/CONTRACT.md,
    /// playing the controller: one PASS/FAIL line per check; exit 0 only
    /// if all pass, 1 if any fails, 2 for bad arguments.
    Conform(ConformArgs),
}

#[derive(Args)]
struct SweepArgs {
    /// The sweep file (preset, [set], [grid]; see docs/ROBUSTNESS.md).
    grid: Option<PathBuf>,
    /// JSON-lines output: appended to, points already in it are skipped.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads; default: every core.
    #[arg(long)]
    jobs: Option<usize>,
    /// Run point K alone (a job-array task); its line goes to --out, or
    /// to standard output without it.
    #[arg(long)]
    index: Option<usize>,
    /// Join these pieces of one sweep into --out, one line per point in
    /// index order (with the sweep file as GRID, also report missing points).
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
    /// Print the number of points and exit.
    #[arg(long)]
    count: bool,
}

#[derive(Args)]
struct ConformArgs {
    /// Instance whose plant side to check.
    #[arg(long)]
    instance: String,
    /// Print one JSON object instead of the lines.
    #[arg(long)]
    json: bool,
    /// The plant's watchdog_periods.
    #[arg(long, default_value_t = 3)]
    watchdog_periods: u32,
    /// The plant's hold stage, plant.hold_last_periods (nncomp-plant's
    /// default 20; 0 for a plant side without one): the trip is expected
    /// this many periods after the watchdog time.
    #[arg(long, default_value_t = nncomp::plant::settings::HOLD_LAST_PERIODS)]
    hold_periods: u32,
    /// The plant's torque limit, N m (on real hardware: configure the
    /// bridge with a low limit and pass the same here).
    #[arg(long, default_value_t = 50.0)]
    torque_limit: f64,
    /// |tau_i| of every valid command sent, N m (the sign alternates).
    #[arg(long, default_value_t = 0.5)]
    torque: f64,
    /// The plant's sample period, ms.
    #[arg(long, default_value_t = 1.0)]
    period_ms: f64,
}

#[derive(Args)]
struct RunArgs {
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
}

#[derive(Args)]
struct ListArgs {
    /// Print one JSON array instead of the lines.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    remote: Remote,
}

#[derive(Args)]
struct RecordArgs {
    /// Instance to attach to.
    #[arg(long)]
    instance: String,
    /// Write the telemetry as CSV (the columns of `sim --csv`).
    #[arg(long, required_unless_present = "mcap")]
    csv: Option<PathBuf>,
    /// Write all four streams (joint states, commands, telemetry, timing)
    /// as MCAP (docs/MONITORING.md).
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Print `ready` on standard output once subscribed (for launchers).
    #[arg(long, hide = true)]
    ready: bool,
    #[command(flatten)]
    remote: Remote,
    /// Stop after this many seconds without telemetry (once some arrived).
    #[arg(long, default_value_t = 2.0)]
    idle_timeout: f64,
}

#[derive(Args)]
struct WatchArgs {
    /// Instance to watch (see `nncomp list`).
    #[arg(long)]
    instance: String,
    #[command(flatten)]
    remote: Remote,
}

/// Reading an instance through a relay on another machine.
#[derive(Args, Clone)]
struct Remote {
    /// Read the instance from Zenoh (a `nncomp relay`), not from this
    /// machine's shared memory (cargo feature `zenoh`).
    #[arg(long)]
    zenoh: bool,
    /// The relay's Zenoh endpoint, e.g. tcp/192.168.1.20:7447 (default:
    /// Zenoh's own discovery).
    #[arg(long, requires = "zenoh")]
    endpoint: Option<String>,
}

#[derive(Args)]
struct RelayArgs {
    /// Instance to relay.
    #[arg(long)]
    instance: String,
    /// Publish on Zenoh (the only transport; the flag says so explicitly).
    #[arg(long)]
    zenoh: bool,
    /// Listen on this Zenoh endpoint, e.g. tcp/0.0.0.0:7447 (default:
    /// Zenoh's own discovery).
    #[arg(long)]
    endpoint: Option<String>,
    /// Telemetry and joint states per second of run time, or `full` for
    /// every sample.
    #[arg(long, default_value = "100")]
    rate: String,
}

#[derive(Args)]
struct PlotArgs {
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
}

/// What `sim` and `run` share.
#[derive(Args)]
struct ExperimentArgs {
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
    /// events to this MCAP file (docs/MONITORING.md).
    #[arg(long)]
    mcap: Option<PathBuf>,
}

impl ExperimentArgs {
    fn config(&self) -> Result<Config, String> {
        Config::experiment(
            &self.preset,
            self.config.as_deref(),
            self.duration,
            self.no_nn,
            self.from,
        )
        .map_err(|e| e.to_string())
    }
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    exp: ExperimentArgs,
    /// Write the figures (SVG) into this directory; runs with and without the NN.
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Conform(args) => return conform(&args),
        Command::Sim(args) => run_sim(&args),
        Command::Run(args) => run_two_process(&args),
        Command::Record(args) => record(&args),
        Command::Plot(args) => plot(&args),
        Command::Watch(args) => watch(&args),
        Command::Relay(args) => relay(&args),
        Command::List(args) => list(&args),
        Command::Sweep(args) => sweep(&args),
        Command::Presets => {
            for (name, _) in PRESETS {
                let description = Config::preset(name)
                    .map(|c| c.description)
                    .unwrap_or_default();
                println!("{name:<12} {description}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("nncomp: {message}");
            ExitCode::FAILURE
        }
    }
}

fn sweep(args: &SweepArgs) -> Result<(), String> {
    use nncomp::sweep::{self, Sweep};
    use std::io::IsTerminal;
    let grid = args.grid.as_deref().map(Sweep::load).transpose()?;
    if !args.merge.is_empty() {
        let out = args.out.as_deref().ok_or("--merge needs --out")?;
        let inputs: Vec<&std::path::Path> = args.merge.iter().map(PathBuf::as_path).collect();
        let (lines, missing) = sweep::merge(&inputs, out, grid.as_ref().map(Sweep::len))?;
        eprintln!("merged {lines} points into {}", out.display());
        if !missing.is_empty() {
            return Err(format!("{} points missing: {missing:?}", missing.len()));
        }
        return Ok(());
    }
    let grid = grid.ok_or("a sweep file is needed (nncomp sweep GRID.toml --out OUT.jsonl)")?;
    if args.count {
        println!("{}", grid.len());
        return Ok(());
    }
    let index = match args.index {
        Some(k) => Some(k),
        None => sweep::array_index()?,
    };
    if let Some(k) = index {
        if k >= grid.len() {
            return Err(format!(
                "point {k} does not exist: the grid has {} points (0 to {})",
                grid.len(),
                grid.len() - 1
            ));
        }
        let line = grid.run_point(k);
        match &args.out {
            Some(path) => {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                writeln!(f, "{line}").map_err(|e| format!("{}: {e}", path.display()))?;
            }
            None => println!("{line}"),
        }
        return Ok(());
    }
    let out = args.out.as_deref().ok_or("a whole sweep needs --out")?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let stop = signals::install()?;
    let started = std::time::Instant::now();
    let p = sweep::run_all(&grid, out, jobs, &stop, std::io::stderr().is_terminal())?;
    eprintln!(
        "sweep: {} of {} points run, {} were done before, {:.1} s on {jobs} threads, into {}",
        p.ran,
        p.total,
        p.skipped,
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if p.skipped + p.ran < p.total {
        return Err(format!(
            "interrupted: {} points left (run the same command again to resume)",
            p.total - p.skipped - p.ran
        ));
    }
    Ok(())
}

fn list(args: &ListArgs) -> Result<(), String> {
    if args.remote.zenoh {
        return list_zenoh(args);
    }
    let entries = nncomp::list::instances();
    if args.json {
        let line = serde_json::to_string(&entries).map_err(|e| e.to_string())?;
        println!("{line}");
    } else {
        print!("{}", nncomp::list::text(&entries));
    }
    Ok(())
}

fn run_sim(args: &SimArgs) -> Result<(), String> {
    let config = args.exp.config()?;
    config
        .run
        .require_finite_duration("`nncomp sim`, which has no other end")
        .map_err(|e| e.to_string())?;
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

/// `nncomp sim --mcap`: the run, written to the MCAP file as it goes.
fn sim_recorded(
    config: &Config,
    args: &SimArgs,
    record: bool,
    path: &std::path::Path,
) -> Result<SimRun, String> {
    use nncomp::recording::{self, ClockMap, McapRecording};
    let source = format!("sim:{}", args.exp.preset);
    let mut mcap =
        McapRecording::create(path, &source, ClockMap::starting_at(recording::wall_ns()))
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
        (&run.samples, &other_run.samples)
    } else {
        (&other_run.samples, &run.samples)
    };
    let paths = report::plot_figures(dir, &args.exp.preset, with_nn, without_nn)
        .map_err(|e| e.to_string())?;
    for p in paths {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

fn run_two_process(args: &RunArgs) -> Result<(), String> {
    // Fail on a bad config here, before any process starts.
    let config = args.exp.config()?;
    if args.exp.csv.is_some() || args.plot.is_some() {
        config
            .run
            .require_finite_duration(
                "--csv and --plot: they keep every sample, in memory allocated before the run",
            )
            .map_err(|e| e.to_string())?;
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
    };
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
        return Err(outcome.failures.join("; "));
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
            return Err(format!("comparison run: {}", other.failures.join("; ")));
        }
        let first_csv = request.csv.as_ref().unwrap_or(first);
        let (with_nn, without_nn) = if args.exp.no_nn {
            (second, first_csv)
        } else {
            (first_csv, second)
        };
        draw(dir, &args.exp.preset, with_nn, Some(without_nn))?;
    }
    Ok(())
}

fn record(args: &RecordArgs) -> Result<(), String> {
    use nncomp::recording::live::{self, LiveRecording};
    let stop = signals::install()?;
    let what = LiveRecording {
        instance: args.instance.clone(),
        csv: args.csv.clone(),
        mcap: args.mcap.clone(),
        idle_timeout: std::time::Duration::from_secs_f64(args.idle_timeout.max(0.0)),
        transport: if args.remote.zenoh {
            "zenoh"
        } else {
            "iceoryx2"
        },
    };
    let into: Vec<String> = [&args.csv, &args.mcap]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    let mut source = open_source(&args.instance, &args.remote)?;
    let outcome = live::record(&what, source.as_mut(), &stop, || {
        eprintln!(
            "recording {} into {} (Ctrl-C to stop)",
            args.instance,
            into.join(" and ")
        );
        if args.ready {
            println!("ready");
        }
    })?;
    if args.ready {
        let line = serde_json::json!({
            "csv_rows": outcome.csv_rows,
            "refused": outcome.refused,
            "mcap": outcome.counts,
        });
        println!("{line}");
    }
    if let Some(path) = &args.csv {
        eprintln!("wrote {} rows to {}", outcome.csv_rows, path.display());
    }
    if let Some(path) = &args.mcap {
        let c = &outcome.counts;
        eprintln!(
            "wrote {} joint states, {} commands, {} telemetry samples, {} timing events to {}; missed {} (joint states {}, commands {}, telemetry {})",
            c.joint_state.written,
            c.torque_command.written,
            c.telemetry.written,
            c.timing.written,
            path.display(),
            c.missed(),
            c.joint_state.missed,
            c.torque_command.missed,
            c.telemetry.missed
        );
    }
    Ok(())
}

/// Where `record` and `watch` read from: this machine's services, or a
/// relay's Zenoh keys.
fn open_source(
    instance: &str,
    remote: &Remote,
) -> Result<Box<dyn nncomp::recording::source::Source>, String> {
    if remote.zenoh {
        return zenoh_source(instance, remote.endpoint.as_deref());
    }
    let ports = nncomp::transport::RecorderPorts::open(instance).map_err(|e| e.to_string())?;
    Ok(Box::new(ports))
}

#[cfg(feature = "zenoh")]
fn zenoh_source(
    instance: &str,
    endpoint: Option<&str>,
) -> Result<Box<dyn nncomp::recording::source::Source>, String> {
    Ok(Box::new(nncomp::relay::ZenohSource::open(
        instance, endpoint,
    )?))
}

#[cfg(not(feature = "zenoh"))]
fn zenoh_source(
    _instance: &str,
    _endpoint: Option<&str>,
) -> Result<Box<dyn nncomp::recording::source::Source>, String> {
    Err(NO_ZENOH.into())
}

#[cfg(not(feature = "zenoh"))]
const NO_ZENOH: &str =
    "this nncomp was built without Zenoh: cargo build --release --features zenoh";

fn watch(args: &WatchArgs) -> Result<(), String> {
    let stop = signals::install()?;
    let mut source = if args.remote.zenoh {
        zenoh_source(&args.instance, args.remote.endpoint.as_deref())?
    } else {
        let ports = nncomp::transport::RecorderPorts::open_as(&args.instance, "watch")
            .map_err(|e| e.to_string())?;
        Box::new(ports)
    };
    nncomp::watch::run(&args.instance, source.as_mut(), &stop)
}

#[cfg(feature = "zenoh")]
fn relay(args: &RelayArgs) -> Result<(), String> {
    if !args.zenoh {
        return Err("say where to: nncomp relay --instance NAME --zenoh".into());
    }
    let rate = match args.rate.as_str() {
        "full" => None,
        r => match r.parse::<f64>() {
            Ok(hz) if hz.is_finite() && hz > 0.0 => Some(hz),
            _ => return Err(format!("--rate {r}: a rate in Hz above 0, or `full`")),
        },
    };
    let stop = signals::install()?;
    let counts = nncomp::relay::relay(
        &args.instance,
        args.endpoint.as_deref(),
        rate,
        &stop,
        || {
            eprintln!(
                "relaying {} to Zenoh nncomp/{}/... at {} (Ctrl-C to stop)",
                args.instance,
                args.instance,
                rate.map_or("full rate".to_owned(), |r| format!("{r} Hz"))
            );
        },
    )?;
    eprintln!(
        "relayed {} telemetry samples, {} joint states, {} timing events ({} bytes); skipped {}",
        counts.telemetry, counts.joint_state, counts.timing, counts.bytes, counts.skipped
    );
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn relay(_args: &RelayArgs) -> Result<(), String> {
    Err(NO_ZENOH.into())
}

#[cfg(feature = "zenoh")]
fn list_zenoh(args: &ListArgs) -> Result<(), String> {
    let names = nncomp::relay::instances(
        args.remote.endpoint.as_deref(),
        std::time::Duration::from_millis(500),
    )?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&names).map_err(|e| e.to_string())?
        );
    } else {
        for n in &names {
            println!("{n}");
        }
    }
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn list_zenoh(_args: &ListArgs) -> Result<(), String> {
    Err(NO_ZENOH.into())
}

/// `nncomp conform`: parses, runs the checks, prints.
fn conform(args: &ConformArgs) -> ExitCode {
    use nncomp::conform::{self, Options};
    let options = match Options::new(
        &args.instance,
        args.watchdog_periods,
        args.torque_limit,
        args.torque,
        args.period_ms,
    ) {
        Ok(o) => o.with_hold_periods(args.hold_periods),
        Err(e) => {
            eprintln!("nncomp conform: {e}");
            return ExitCode::from(2);
        }
    };
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => {
            eprintln!("nncomp conform: {e}");
            return ExitCode::FAILURE;
        }
    };
    let report = conform::run(&options, &stop);
    if args.json {
        println!("{}", report.json());
    } else {
        print!("{}", report.text());
    }
    eprintln!("{}", report.summary_line());
    if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn plot(args: &PlotArgs) -> Result<(), String> {
    draw(&args.out, &args.title, &args.csv, args.baseline.as_deref())
}

fn draw(
    dir: &std::path::Path,
    title: &str,
    with_nn: &std::path::Path,
    without_nn: Option<&std::path::Path>,
) -> Result<(), String> {
    let a = report::read_csv(with_nn).map_err(|e| e.to_string())?;
    let b = match without_nn {
        Some(p) => report::read_csv(p).map_err(|e| e.to_string())?,
        None => Vec::new(),
    };
    for p in report::plot_figures(dir, title, &a, &b).map_err(|e| e.to_string())? {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
