//! `nncomp list`, `record`, `watch` and `relay`: finding and watching a
//! running instance, here or (feature `zenoh`) from another machine.

use std::path::PathBuf;

use clap::Args;

use nncomp::rt::signals;

#[derive(Args)]
pub(crate) struct ListArgs {
    /// Print one JSON array instead of the lines.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    remote: Remote,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("output").required(true).multiple(true).args(["csv", "mcap"])))]
pub(crate) struct RecordArgs {
    /// Instance to attach to.
    #[arg(long)]
    instance: String,
    /// Write the telemetry as CSV (the columns of `sim --csv`).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write all four streams (joint states, commands, telemetry, timing)
    /// as MCAP, with the joint states and wrenches also as standard ROS 2
    /// messages (docs/MONITORING.md).
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// The preset the instance runs (see `nncomp presets`), for the MCAP
    /// file's joint and tool frame names; without it and `--config`, the
    /// joints are named `joint1` .. from each state's joint count.
    #[arg(long)]
    preset: Option<String>,
    /// TOML file layered over the preset (default tuned-case1), as for
    /// `nncomp sim`: the instance's configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print `ready` on standard output once subscribed (for launchers).
    #[arg(long, hide = true)]
    ready: bool,
    #[command(flatten)]
    remote: Remote,
    /// Stop after this many seconds without telemetry (once some arrived).
    #[arg(long, default_value_t = 2.0)]
    idle_timeout: f64,
    /// Give up, with exit status 1, after this many seconds without a
    /// first sample (default: wait until stopped).
    #[arg(long)]
    timeout: Option<f64>,
}

#[derive(Args)]
pub(crate) struct WatchArgs {
    /// Instance to watch (see `nncomp list`).
    #[arg(long)]
    instance: String,
    #[command(flatten)]
    remote: Remote,
}

/// Reading an instance through a relay on another machine.
#[derive(Args, Clone)]
pub(crate) struct Remote {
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
pub(crate) struct RelayArgs {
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
pub(crate) fn list(args: &ListArgs) -> Result<(), String> {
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

pub(crate) fn record(args: &RecordArgs) -> Result<(), String> {
    use nncomp::recording::live::{self, LiveRecording};
    use nncomp::recording::RobotNames;
    let robot = if args.preset.is_some() || args.config.is_some() {
        let preset = args.preset.as_deref().unwrap_or("tuned-case1");
        let config = nncomp::experiment::Config::layered(preset, args.config.as_deref())
            .map_err(|e| e.to_string())?;
        RobotNames::of(&config).map_err(|e| e.to_string())?
    } else {
        RobotNames::unknown()
    };
    let stop = signals::install()?;
    let what = LiveRecording {
        instance: args.instance.clone(),
        csv: args.csv.clone(),
        mcap: args.mcap.clone(),
        robot,
        idle_timeout: std::time::Duration::from_secs_f64(args.idle_timeout.max(0.0)),
        first_sample_timeout: match args.timeout {
            Some(t) if t.is_finite() && t > 0.0 => Some(std::time::Duration::from_secs_f64(t)),
            Some(t) => {
                return Err(format!(
                    "--timeout {t}: must be a positive number of seconds"
                ))
            }
            None => None,
        },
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
    let running = if args.remote.zenoh {
        String::new()
    } else {
        let names: Vec<String> = nncomp::list::instances()
            .into_iter()
            .filter(|i| i.nodes.iter().any(|n| n.alive))
            .map(|i| i.instance)
            .collect();
        match (names.contains(&args.instance), names.is_empty()) {
            (true, _) => String::new(),
            (false, true) => "; no instance is running on this machine".to_owned(),
            (false, false) => format!("; running: {}", names.join(", ")),
        }
    };
    let limit = args
        .timeout
        .map_or("until stopped".to_owned(), |t| format!("up to {t} s"));
    let outcome = live::record(&what, source.as_mut(), &stop, || {
        eprintln!(
            "recording instance `{}` into {} (Ctrl-C to stop): waiting for its first sample, \
             {limit}{running}",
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
        if c.joint_names_mismatched > 0 {
            eprintln!(
                "warning: {} joint states did not have the configured robot's joint count; their joints are named joint1 ...",
                c.joint_names_mismatched
            );
        }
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

pub(crate) fn watch(args: &WatchArgs) -> Result<(), String> {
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
pub(crate) fn relay(args: &RelayArgs) -> Result<(), String> {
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
pub(crate) fn relay(_args: &RelayArgs) -> Result<(), String> {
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
