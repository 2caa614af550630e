//! `nncomp conform`: checks a plant side against docs/CONTRACT.md.

use std::process::ExitCode;

use clap::Args;

use nncomp::rt::signals;

#[derive(Args)]
pub(crate) struct ConformArgs {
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
    /// The controller's torque limit, N m (controller.torque_limit_nm),
    /// which the bridge's must equal: a command at it must be applied, one
    /// just over it refused (on real hardware: configure both low for the
    /// first runs).
    #[arg(long, default_value_t = 50.0)]
    torque_limit: f64,
    /// |tau_i| of every valid command sent, N m (the sign alternates).
    #[arg(long, default_value_t = 0.5)]
    torque: f64,
    /// The plant's sample period, ms.
    #[arg(long, default_value_t = 1.0)]
    period_ms: f64,
}

/// `nncomp conform`: parses, runs the checks, prints.
pub(crate) fn conform(args: &ConformArgs) -> ExitCode {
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
