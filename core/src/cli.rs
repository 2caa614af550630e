//! What the command lines of both daemons and of the tool share (feature
//! `cli`; a bridge leaves it off): experiment files, logging, the common
//! arguments and the exit summary.
//!
//! # Experiment files
//!
//! One TOML file feeds the simulator, the plant and the controller. It is
//! built in layers: a preset (complete), then optionally a user file on top
//! of it (any subset of keys). Each reader has its own *view* of the file: a
//! struct with the sections it owns typed (`deny_unknown_fields`) and the
//! other side's sections kept as plain tables. [`load_layers`] parses every
//! layer against the view on its own, so that a wrong key is reported with
//! its line in its own file, then merges the layers over the view's
//! [`Default`], so that a key left out anywhere takes the default of the
//! struct that owns it.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::de::DeserializeOwned;
use serde::Serialize;
use tracing_subscriber::EnvFilter;

use crate::settings::{check, ConfigError, RunConfig};

/// The presets shipped with the project: `(name, TOML text)`.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper-case1",
        include_str!("../../presets/paper-case1.toml"),
    ),
    (
        "paper-case2",
        include_str!("../../presets/paper-case2.toml"),
    ),
    (
        "tuned-case1",
        include_str!("../../presets/tuned-case1.toml"),
    ),
    (
        "tuned-case2",
        include_str!("../../presets/tuned-case2.toml"),
    ),
    (
        "robust-case1",
        include_str!("../../presets/robust-case1.toml"),
    ),
    (
        "robust-case2",
        include_str!("../../presets/robust-case2.toml"),
    ),
    (
        "planar3-wall",
        include_str!("../../presets/planar3-wall.toml"),
    ),
    ("ur5-table", include_str!("../../presets/ur5-table.toml")),
];

/// The prefix of `[robot] urdf` that names a robot shipped in the binary
/// ([`ROBOTS`]).
pub const BUILTIN_ROBOT: &str = "builtin:";

/// The robots shipped with the project, `(name, URDF text)`: `[robot]
/// urdf = "builtin:<name>"` reads them (the files of `presets/robots/`).
pub const ROBOTS: &[(&str, &str)] = &[
    ("planar3", include_str!("../../presets/robots/planar3.urdf")),
    ("ur5", include_str!("../../presets/robots/ur5.urdf")),
];

/// The URDF text of built-in robot `name`.
pub fn builtin_robot(name: &str) -> Option<&'static str> {
    ROBOTS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The built-in robots' names, for messages.
pub fn builtin_robot_names() -> String {
    ROBOTS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The TOML text of preset `name`.
pub fn preset_text(name: &str) -> Result<&'static str, ConfigError> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| ConfigError::UnknownPreset {
            name: name.to_owned(),
            known: PRESETS
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Preset `name` with the file at `overlay` (if any) on top, read as view
/// `V` (not yet validated: each view validates its own sections).
pub fn load_layers<V>(name: &str, overlay: Option<&Path>) -> Result<V, ConfigError>
where
    V: Serialize + DeserializeOwned + Default,
{
    let mut layers = vec![Layer {
        text: preset_text(name)?.to_owned(),
        origin: format!("preset `{name}`"),
        dir: None,
    }];
    if let Some(path) = overlay {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: origin.clone(),
            source,
        })?;
        layers.push(Layer {
            text,
            origin,
            dir: Some(path.parent().unwrap_or(Path::new("")).to_owned()),
        });
    }
    merge_layers(&layers)
}

/// Preset `name` with the TOML text `overlay` on top (`origin` names it in
/// errors), read as view `V` (not yet validated).
pub fn load_layers_text<V>(name: &str, overlay: &str, origin: &str) -> Result<V, ConfigError>
where
    V: Serialize + DeserializeOwned + Default,
{
    merge_layers(&[
        Layer {
            text: preset_text(name)?.to_owned(),
            origin: format!("preset `{name}`"),
            dir: None,
        },
        Layer {
            text: overlay.to_owned(),
            origin: origin.to_owned(),
            dir: None,
        },
    ])
}

/// TOML `text` over the defaults, read as view `V` (tests, tools).
pub fn from_toml_text<V>(text: &str) -> Result<V, ConfigError>
where
    V: Serialize + DeserializeOwned + Default,
{
    merge_layers(&[Layer {
        text: text.to_owned(),
        origin: "text".to_owned(),
        dir: None,
    }])
}

/// One layer of an experiment file.
struct Layer {
    /// Its TOML text.
    text: String,
    /// What errors call it.
    origin: String,
    /// The directory of its file, which its relative paths are read from;
    /// `None`: the working directory (presets name their files
    /// `builtin:`).
    dir: Option<PathBuf>,
}

/// The keys that hold a file's path, read relative to the file that names
/// them.
const PATH_KEYS: &[(&str, &str)] = &[("robot", "urdf"), ("trajectory", "waypoints_csv")];

/// Rewrites the relative paths of `table` (its [`PATH_KEYS`]) to paths
/// from `dir`; `builtin:` names stay.
fn resolve_paths(table: &mut toml::Table, dir: &Path) {
    for (section, key) in PATH_KEYS {
        let Some(toml::Value::Table(t)) = table.get_mut(*section) else {
            continue;
        };
        if let Some(toml::Value::String(path)) = t.get_mut(*key) {
            if !path.is_empty() && !path.starts_with(BUILTIN_ROBOT) && Path::new(path).is_relative()
            {
                *path = dir.join(&*path).display().to_string();
            }
        }
    }
}

fn merge_layers<V>(layers: &[Layer]) -> Result<V, ConfigError>
where
    V: Serialize + DeserializeOwned + Default,
{
    let mut merged = toml::Table::try_from(V::default()).expect("the default view serialises");
    for layer in layers {
        let parse_error = |message: String| ConfigError::Parse {
            origin: layer.origin.clone(),
            message,
        };
        toml::from_str::<V>(&layer.text).map_err(|e| parse_error(e.to_string()))?;
        let mut table = layer
            .text
            .parse::<toml::Table>()
            .map_err(|e| parse_error(e.to_string()))?;
        if let Some(dir) = &layer.dir {
            resolve_paths(&mut table, dir);
        }
        merge(&mut merged, table);
    }
    toml::Value::Table(merged)
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            origin: "after layering".into(),
            message: e.to_string(),
        })
}

/// Overwrites `base` with `top`, table by table.
fn merge(base: &mut toml::Table, top: toml::Table) {
    for (key, value) in top {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// Checks `run.log_level` as a `RUST_LOG` filter.
pub fn validate_log_level(run: &RunConfig) -> Result<(), ConfigError> {
    check(
        "run.log_level",
        format!("\"{}\"", run.log_level),
        EnvFilter::try_new(&run.log_level).is_ok(),
        "is not a log filter (e.g. \"info\", \"nncomp=debug\")",
    )
}

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Arguments both daemons take.
#[derive(Debug, Clone, clap::Args)]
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

/// Sends `tracing` (and iceoryx2's log, through its `tracing` feature) to
/// stderr in the chosen format, coloured only on a terminal
/// ([`log_colour`]); `RUST_LOG` picks the level, else `level`
/// (`run.log_level` of the config).
pub fn init_logging(format: LogFormat, level: &str) {
    let filter = EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(level))
        .unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(log_colour(format, std::io::stderr().is_terminal()));
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().flatten_event(true).try_init(),
    };
}

/// Whether log lines carry ANSI colour: only text lines, and only to a
/// terminal (a pipe, a file, journald or a log collector gets plain
/// text; `NO_COLOR` is honoured by the subscriber on top of this).
pub fn log_colour(format: LogFormat, stderr_is_terminal: bool) -> bool {
    format == LogFormat::Text && stderr_is_terminal
}

/// Prints `summary` as one JSON line, or the text `table` makes.
pub fn print_summary<T: Serialize>(summary: &T, json: bool, table: impl FnOnce() -> String) {
    if json {
        match serde_json::to_string(summary) {
            Ok(line) => println!("{line}"),
            Err(e) => eprintln!("cannot encode the summary: {e}"),
        }
    } else {
        print!("{}", table());
    }
}

/// Prints `who: message` on stderr and returns exit status `code`.
pub fn fail(code: u8, who: &str, message: &str) -> ExitCode {
    eprintln!("{who}: {message}");
    ExitCode::from(code)
}

/// The real-time settings in force (a summary's `realtime` object) in one
/// line, e.g. `FIFO 80, CPUs [1], mlockall, cpu_dma_latency 0`, with what
/// the system refused.
pub fn realtime_text(r: &serde_json::Value) -> String {
    let mut parts = Vec::new();
    match r.get("fifo_priority").and_then(serde_json::Value::as_u64) {
        Some(p) => parts.push(format!("FIFO {p}")),
        None => parts.push("SCHED_OTHER".to_owned()),
    }
    if let Some(cpus) = r
        .get("cpu_affinity")
        .and_then(serde_json::Value::as_array)
        .filter(|a| !a.is_empty())
    {
        parts.push(format!("CPUs {}", serde_json::Value::Array(cpus.clone())));
    }
    if r.get("mlockall") == Some(&serde_json::Value::Bool(true)) {
        parts.push("mlockall".to_owned());
    }
    if r.get("cpu_dma_latency_zero") == Some(&serde_json::Value::Bool(true)) {
        parts.push("cpu_dma_latency 0".to_owned());
    }
    if let Some(m) = r
        .get("spin_margin_us")
        .and_then(serde_json::Value::as_u64)
        .filter(|&m| m > 0)
    {
        parts.push(format!("spin {m} us"));
    }
    let mut text = parts.join(", ");
    if let Some(refused) = r
        .get("refused")
        .and_then(serde_json::Value::as_array)
        .filter(|a| !a.is_empty())
    {
        let reasons: Vec<&str> = refused.iter().filter_map(|x| x.as_str()).collect();
        text.push_str(&format!("; refused: {}", reasons.join("; ")));
    }
    text
}
