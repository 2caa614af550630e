//! `nncomp`: the command-line tool. `nncomp sim` runs the paper's experiment
//! in one process, `nncomp run` through the two daemons; `nncomp record`,
//! `watch` and `relay` watch a running instance, `nncomp plot` draws a
//! recorded one. The commands' arguments and handlers are in `cmd/`.

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cmd::conform::{conform, ConformArgs};
use cmd::experiment::{plot, run_sim, run_two_process, PlotArgs, RunArgs, SimArgs};
use cmd::identify::{identify, IdentifyArgs};
use cmd::model::{model, ModelArgs};
use cmd::monitor::{list, record, relay, watch, ListArgs, RecordArgs, RelayArgs, WatchArgs};
use cmd::sweep::{sweep, SweepArgs};
use cmd::Failure;
use nncomp::experiment::{Config, PRESETS};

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
    /// A URDF robot's model at a joint state: mass matrix, C q' + g, g, tool
    /// pose, the tool point's Jacobian and J' q', in the base frame
    /// (docs/ROBOTS.md); exit 2 for bad arguments or a URDF that gives no model.
    Model(ModelArgs),
    /// Fit the five-bar's nominal model ([controller.nominal]) from a
    /// running plant or bridge: an exciting motion on the wall, least
    /// squares, the fit with its standard errors (docs/BRIDGE.md); exit 1
    /// if refused, 2 for bad arguments.
    Identify(IdentifyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Conform(args) => return conform(&args),
        Command::Model(args) => return model(&args),
        Command::Identify(args) => return identify(&args),
        Command::Sim(args) => run_sim(&args),
        Command::Run(args) => run_two_process(&args),
        Command::Record(args) => record(&args).map_err(Failure::from),
        Command::Plot(args) => plot(&args).map_err(Failure::from),
        Command::Watch(args) => watch(&args).map_err(Failure::from),
        Command::Relay(args) => relay(&args).map_err(Failure::from),
        Command::List(args) => list(&args).map_err(Failure::from),
        Command::Sweep(args) => sweep(&args).map_err(Failure::from),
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
    // One rule for every program (README): 2 for bad arguments or
    // configuration, 1 for a run that failed.
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(message)) => {
            eprintln!("nncomp: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Fault(message)) => {
            eprintln!("nncomp: {message}");
            ExitCode::FAILURE
        }
    }
}
