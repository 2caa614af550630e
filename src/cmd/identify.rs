//! `nncomp identify`: the nominal model (the five-bar's coefficients, a
//! URDF arm's bodies) fitted from a running plant or bridge (docs/BRIDGE.md, "Is your device the model?").

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use nncomp::identify::{identify as run_identification, IdentifyError, IdentifyRequest};
use nncomp::rt::signals;

#[derive(Args)]
pub(crate) struct IdentifyArgs {
    /// Instance of the running plant (nncomp-plant or a bridge).
    #[arg(long)]
    instance: String,
    /// Preset the controller's run starts from.
    #[arg(long, default_value = "tuned-case1")]
    preset: String,
    /// TOML file layered over the preset.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Drive in lockstep (a plant with `clock = "follow"`) instead of in
    /// real time.
    #[arg(long)]
    lockstep: bool,
    /// Length of the exciting motion, s.
    #[arg(long, default_value_t = 12.0)]
    duration: f64,
    /// Largest excursion along the wall from the start, m.
    #[arg(long, default_value_t = 0.12)]
    range_m: f64,
    /// Largest speed along the wall, m/s.
    #[arg(long, default_value_t = 0.3)]
    max_speed: f64,
    /// A URDF arm: largest excursion of each tool angle from the start,
    /// rad (0 holds the orientation).
    #[arg(long, default_value_t = 0.3)]
    range_rad: f64,
    /// A URDF arm: largest rate of each tool angle, rad/s.
    #[arg(long, default_value_t = 0.8)]
    max_rate: f64,
    /// Cutoff of the zero-phase filter on angles and torques, Hz.
    #[arg(long, default_value_t = 10.0)]
    cutoff_hz: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Write the `[controller.nominal]` snippet (a URDF arm's
    /// `[controller.nominal_links]`) to this file (only when the fit is
    /// accepted).
    #[arg(long)]
    toml: Option<PathBuf>,
}

/// Exit 0 with an accepted fit, 1 for a refused fit or a failed run, 2 for
/// bad arguments or configuration.
pub(crate) fn identify(args: &IdentifyArgs) -> ExitCode {
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => {
            eprintln!("nncomp identify: {e}");
            return ExitCode::FAILURE;
        }
    };
    let req = IdentifyRequest {
        instance: args.instance.clone(),
        preset: args.preset.clone(),
        config: args.config.clone(),
        lockstep: args.lockstep,
        duration_s: args.duration,
        range_m: args.range_m,
        max_speed_m_s: args.max_speed,
        range_rad: args.range_rad,
        max_rate_rad_s: args.max_rate,
        cutoff_hz: args.cutoff_hz,
        scratch: std::env::temp_dir().join(format!("nncomp-identify-{}", std::process::id())),
    };
    let outcome = run_identification(&req, &stop);
    let _ = std::fs::remove_dir_all(&req.scratch);
    let found = match outcome {
        Ok(found) => found,
        Err(e) => {
            eprintln!("nncomp identify: {e}");
            return match e {
                IdentifyError::Setup(_) => ExitCode::from(2),
                IdentifyError::Run(_) => ExitCode::FAILURE,
            };
        }
    };
    if args.json {
        println!("{}", found.to_json(&req));
    } else {
        print!("{}", found.to_toml(&req));
        println!("{}", found.summary());
    }
    match found.refused() {
        Some(reason) => {
            eprintln!("nncomp identify: refused: {reason}");
            ExitCode::FAILURE
        }
        None => {
            if let Some(path) = &args.toml {
                if let Err(e) = std::fs::write(path, found.to_toml(&req)) {
                    eprintln!("nncomp identify: {}: {e}", path.display());
                    return ExitCode::FAILURE;
                }
            }
            ExitCode::SUCCESS
        }
    }
}
