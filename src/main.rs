//! `nncomp`: the command-line tool. `nncomp sim` runs the paper's experiment
//! in one process.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use nncomp::config::{Config, PRESETS};
use nncomp::report;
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
    /// List the presets shipped with the tool.
    Presets,
}

#[derive(Args)]
struct SimArgs {
    /// Preset to start from (see `nncomp presets`).
    #[arg(long, default_value = "tuned-case1")]
    preset: String,
    /// TOML file layered over the preset (any subset of keys).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run without the NN compensator.
    #[arg(long)]
    no_nn: bool,
    /// Simulated duration in s (overrides `run.duration_s`).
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
    /// Write the figures (SVG) into this directory; runs with and without the NN.
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => run_sim(&args),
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

fn run_sim(args: &SimArgs) -> Result<(), String> {
    let mut config =
        Config::layered(&args.preset, args.config.as_deref()).map_err(|e| e.to_string())?;
    if let Some(duration) = args.duration {
        config.run.duration_s = duration;
    }
    if args.no_nn {
        config.controller.nn.enabled = false;
    }
    config
        .validate()
        .map_err(|e| format!("{e} (from --duration?)"))?;
    if !(args.from >= 0.0 && args.from < config.run.duration_s) {
        return Err(format!(
            "`--from` = {} must be in [0, duration = {})",
            args.from, config.run.duration_s
        ));
    }
    let record = args.csv.is_some() || args.plot.is_some();
    let run = sim::simulate(&config, &args.preset, args.from, record).map_err(|e| e.to_string())?;
    if let Some(path) = &args.csv {
        report::write_csv(path, &run.samples)
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        plot_both(&config, args, &run, dir)?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&run.summary).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", report::summary_table(&run.summary));
    }
    Ok(())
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
        sim::simulate(&other, &args.preset, args.from, true).map_err(|e| e.to_string())?;
    let (with_nn, without_nn) = if config.controller.nn.enabled {
        (&run.samples, &other_run.samples)
    } else {
        (&other_run.samples, &run.samples)
    };
    let paths =
        report::plot_figures(dir, &args.preset, with_nn, without_nn).map_err(|e| e.to_string())?;
    for p in paths {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
