//! `nncomp sweep`: a grid of configurations through the in-process
//! simulation, one JSON line per point.
//!
//! A sweep file names the preset every point starts from, keys set at
//! every point, and the axes of the grid (a dotted key and its values);
//! the points are the product of the axes, numbered in the axes' sorted
//! key order with the last axis varying fastest:
//!
//! ```toml
//! preset = "robust-case1"          # default "tuned-case1"; an axis "preset" overrides it
//! window_from_s = 30.0             # start of the error window; default 0
//! [set]                            # layered over the preset at every point
//! run.duration_s = 60.0
//! [grid]                           # the axes
//! "trajectory.frequency_hz" = [0.1, 0.25, 0.5, 1.0]
//! "controller.nn.enabled" = [true, false]
//! ```
//!
//! Each line is `{"sweep": ID, "index": K, "point": {key: value, ...},
//! "summary": {...}}` (or `"refused": "..."` instead of the summary when
//! the configuration was refused at load, naming the key: a bad value, or
//! a path the pre-flight refuses; or `"error": "..."` when the run stopped
//! early), where `ID` identifies the sweep file's content, so
//! that lines of another sweep are never mixed in. A point's line depends
//! only on the file and the point, so any subset of points, in any order,
//! on any machine, gives the same lines bit for bit.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, BufRead, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

use serde::Deserialize;
use serde_json::Value;

use crate::experiment::Config;
use crate::sim::simulate;

/// The parsed sweep file.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Preset of every point (unless the grid has a `preset` axis).
    pub preset: String,
    /// Start of the error window, s.
    pub window_from_s: f64,
    /// Keys layered over the preset at every point.
    pub set: toml::Table,
    /// The axes, sorted by key: each a dotted key and its values.
    pub axes: Vec<(String, Vec<toml::Value>)>,
    /// Identifies the file's content (FNV-1a of its canonical form, hex).
    pub id: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    #[serde(default = "default_preset")]
    preset: String,
    #[serde(default)]
    window_from_s: f64,
    #[serde(default)]
    set: toml::Table,
    grid: BTreeMap<String, Vec<toml::Value>>,
}

fn default_preset() -> String {
    "tuned-case1".to_owned()
}

/// FNV-1a, 64 bit: a stable identifier of a text (not a security hash).
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Sweep {
    /// Parses a sweep file's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, String> {
        let file: SweepFile =
            toml::from_str(text).map_err(|e| format!("sweep file {origin}: {e}"))?;
        if file.grid.is_empty() {
            return Err(format!("sweep file {origin}: [grid] has no axis"));
        }
        for (key, values) in &file.grid {
            if values.is_empty() {
                return Err(format!(
                    "sweep file {origin}: grid axis `{key}` has no value"
                ));
            }
            if key.is_empty() || key.split('.').any(str::is_empty) {
                return Err(format!(
                    "sweep file {origin}: grid axis `{key}` is not a dotted key"
                ));
            }
        }
        let axes: Vec<(String, Vec<toml::Value>)> = file.grid.into_iter().collect();
        let canonical = serde_json::json!({
            "preset": file.preset,
            "window_from_s": file.window_from_s,
            "set": file.set,
            "axes": axes,
        })
        .to_string();
        Ok(Self {
            preset: file.preset,
            window_from_s: file.window_from_s,
            set: file.set,
            axes,
            id: format!("{:016x}", fnv1a(&canonical)),
        })
    }

    /// Reads and parses the sweep file at `path`.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Number of points: the product of the axes' lengths.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|(_, v)| v.len()).product()
    }

    /// Whether the grid is empty (it never is once parsed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `index`: each axis's key and value (the last axis fastest).
    pub fn point(&self, index: usize) -> Vec<(&str, &toml::Value)> {
        let mut rest = index;
        let mut out = Vec::with_capacity(self.axes.len());
        for (key, values) in self.axes.iter().rev() {
            out.push((key.as_str(), &values[rest % values.len()]));
            rest /= values.len();
        }
        out.reverse();
        out
    }

    /// The configuration of point `index` and its preset, loaded and
    /// checked as the point would run it (the pre-flight included), or
    /// why it is refused, naming the key. Runs nothing.
    pub fn point_config(&self, index: usize) -> Result<(String, Config), String> {
        let mut preset = self.preset.clone();
        let mut overlay = self.set.clone();
        for (key, value) in self.point(index) {
            if key == "preset" {
                match value.as_str() {
                    Some(p) => preset = p.to_owned(),
                    None => return Err(format!("axis `preset`: {value} is not a preset name")),
                }
            } else {
                insert_dotted(&mut overlay, key, value.clone());
            }
        }
        let text = toml::to_string(&overlay).map_err(|e| e.to_string())?;
        let config = Config::layered_text(&preset, &text, &format!("sweep point {index}"))
            .map_err(|e| e.to_string())?;
        config
            .run
            .check_window(self.window_from_s)
            .map_err(|e| e.to_string())?;
        config
            .run
            .require_finite_duration("a sweep point")
            .map_err(|e| e.to_string())?;
        config
            .require_five_bar("in a sweep")
            .map_err(|e| e.to_string())?;
        Ok((preset, config))
    }

    /// Runs point `index` and returns its JSON line (without the newline).
    /// A point the configuration refuses (a bad value, or the pre-flight:
    /// a path off the surface, too near a singularity, too far from the
    /// start, over the torque limit) never runs: its line says `refused`,
    /// and only a run that stopped early says `error`.
    pub fn run_point(&self, index: usize) -> String {
        let point = self.point(index);
        let outcome = match self.point_config(index) {
            Err(e) => Outcome::Refused(e),
            Ok((preset, config)) => match simulate(&config, &preset, self.window_from_s, false) {
                Ok(run) => Outcome::Summary(
                    serde_json::to_value(run.summary).expect("a summary serialises"),
                ),
                Err(e) => Outcome::Stopped(e.to_string()),
            },
        };
        self.line(index, &point, outcome)
    }

    fn line(&self, index: usize, point: &[(&str, &toml::Value)], outcome: Outcome) -> String {
        let point: serde_json::Map<String, Value> = point
            .iter()
            .map(|(k, v)| {
                (
                    (*k).to_owned(),
                    serde_json::to_value(v).expect("TOML values serialise"),
                )
            })
            .collect();
        let mut line = serde_json::json!({ "sweep": self.id, "index": index, "point": point });
        match outcome {
            Outcome::Summary(summary) => line["summary"] = summary,
            Outcome::Refused(e) => line["refused"] = Value::String(e),
            Outcome::Stopped(e) => line["error"] = Value::String(e),
        }
        line.to_string()
    }
}

/// What became of one point.
enum Outcome {
    /// It ran to its end: the summary.
    Summary(Value),
    /// The configuration was refused at load (never ran): why, naming the
    /// key.
    Refused(String),
    /// It ran and stopped early (a guard, a fault): why.
    Stopped(String),
}

/// Puts `value` at the dotted `key` of `table`, creating tables on the way.
fn insert_dotted(table: &mut toml::Table, key: &str, value: toml::Value) {
    let mut parts = key.split('.').peekable();
    let mut here = table;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            here.insert(part.to_owned(), value);
            return;
        }
        let entry = here
            .entry(part.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        here = entry.as_table_mut().expect("a table");
    }
}

/// The indices already in the output file `path` for sweep `id` (lines of
/// another sweep are an error; a torn last line is ignored and ended).
pub fn done_indices(path: &Path, id: &str) -> Result<BTreeSet<usize>, String> {
    let mut done = BTreeSet::new();
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(done),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    for (n, line) in io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| format!("{}: {e}", path.display()))?;
        let Ok(v) = serde_json::from_str::<Value>(&line) else {
            continue; // a line torn by an interruption: its point runs again
        };
        if v["sweep"].as_str() != Some(id) {
            return Err(format!(
                "{}:{}: a line of another sweep ({}); use another output file",
                path.display(),
                n + 1,
                v["sweep"]
            ));
        }
        if let Some(k) = v["index"].as_u64() {
            done.insert(k as usize);
        }
    }
    Ok(done)
}

/// Opens `path` for appending, ending a torn last line first.
fn open_append(path: &Path) -> Result<std::fs::File, String> {
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.last().is_some_and(|b| *b != b'\n') {
        writeln!(file).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(file)
}

/// What a sweep did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Points in the grid.
    pub total: usize,
    /// Points found already done in the output.
    pub skipped: usize,
    /// Points run now.
    pub ran: usize,
}

/// Runs every point of `sweep` not yet in `out` on `jobs` threads,
/// appending each line as it finishes (so an interrupted sweep keeps what
/// it did); stops starting points once `stop` is set. With `progress`, a
/// bar on standard error.
pub fn run_all(
    sweep: &Sweep,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: bool,
) -> Result<Progress, String> {
    let done = done_indices(out, &sweep.id)?;
    let pending: Vec<usize> = (0..sweep.len()).filter(|k| !done.contains(k)).collect();
    let mut file = open_append(out)?;
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<String>();
    let total = sweep.len();
    let skipped = done.len();
    let mut ran = 0;
    std::thread::scope(|scope| -> Result<(), String> {
        for _ in 0..jobs.max(1) {
            let tx = tx.clone();
            let (next, pending) = (&next, &pending);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(&k) = pending.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    if tx.send(sweep.run_point(k)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for line in rx {
            writeln!(file, "{line}")
                .and_then(|()| file.flush())
                .map_err(|e| format!("{}: {e}", out.display()))?;
            ran += 1;
            if progress {
                draw_bar(skipped + ran, total, skipped);
            }
        }
        Ok(())
    })?;
    if progress {
        eprintln!();
    }
    Ok(Progress {
        total,
        skipped,
        ran,
    })
}

fn draw_bar(done: usize, total: usize, skipped: usize) {
    const WIDTH: usize = 40;
    let filled = done * WIDTH / total.max(1);
    eprint!(
        "\rsweep [{}{}] {done}/{total} points ({skipped} were done before)",
        "#".repeat(filled),
        "-".repeat(WIDTH - filled)
    );
    let _ = io::stderr().flush();
}

/// The point index of a job array, if this process is one task of it:
/// `SLURM_ARRAY_TASK_ID` (Slurm) or `JOB_COMPLETION_INDEX` (Kubernetes
/// Indexed Job).
pub fn array_index() -> Result<Option<usize>, String> {
    for var in ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"] {
        if let Ok(text) = std::env::var(var) {
            return text
                .trim()
                .parse()
                .map(Some)
                .map_err(|_| format!("{var} = {text:?} is not a point index"));
        }
    }
    Ok(None)
}

/// Joins the lines of `inputs` (pieces of one sweep) into `out`, one line
/// per index in index order; returns the number of lines and the indices
/// of `total` that no piece has.
pub fn merge(
    inputs: &[&Path],
    out: &Path,
    total: Option<usize>,
) -> Result<(usize, Vec<usize>), String> {
    let mut lines: BTreeMap<usize, String> = BTreeMap::new();
    let mut id: Option<String> = None;
    for path in inputs {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        for (n, line) in text.lines().enumerate() {
            let Ok(v) = serde_json::from_str::<Value>(line) else {
                continue;
            };
            let this = v["sweep"].as_str().unwrap_or_default().to_owned();
            match &id {
                None => id = Some(this),
                Some(first) if *first != this => {
                    return Err(format!(
                        "{}:{}: a line of another sweep ({this}, not {first})",
                        path.display(),
                        n + 1
                    ))
                }
                Some(_) => {}
            }
            if let Some(k) = v["index"].as_u64() {
                lines.entry(k as usize).or_insert_with(|| line.to_owned());
            }
        }
    }
    let mut file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    for line in lines.values() {
        writeln!(file, "{line}").map_err(|e| format!("{}: {e}", out.display()))?;
    }
    let missing = total.map_or_else(Vec::new, |n| {
        (0..n).filter(|k| !lines.contains_key(k)).collect()
    });
    Ok((lines.len(), missing))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "preset = \"tuned-case1\"\n[set]\nrun.duration_s = 0.05\n[grid]\n\"trajectory.frequency_hz\" = [0.1, 0.25, 0.5]\n\"controller.nn.enabled\" = [true, false]\n";

    #[test]
    fn points_are_the_product_with_the_last_axis_fastest() {
        let s = Sweep::parse(FILE, "test").unwrap();
        assert_eq!(s.len(), 6);
        // Axes in sorted key order: controller.nn.enabled, then trajectory.frequency_hz.
        let p = s.point(1);
        assert_eq!(p[0].0, "controller.nn.enabled");
        assert_eq!(p[0].1.as_bool(), Some(true));
        assert_eq!(p[1].1.as_float(), Some(0.25));
        let p = s.point(5);
        assert_eq!(
            (p[0].1.as_bool(), p[1].1.as_float()),
            (Some(false), Some(0.5))
        );
    }

    #[test]
    fn a_point_runs_with_its_keys_and_an_invalid_one_says_why() {
        let s = Sweep::parse(FILE, "test").unwrap();
        let v: Value = serde_json::from_str(&s.run_point(3)).unwrap();
        assert_eq!(v["index"], 3);
        assert_eq!(v["summary"]["nn"], false);
        assert_eq!(v["summary"]["cycles"], 50);
        let bad = Sweep::parse("[grid]\n\"controller.lambda1\" = [-1.0]\n", "test").unwrap();
        let v: Value = serde_json::from_str(&bad.run_point(0)).unwrap();
        let e = v["refused"].as_str().unwrap();
        assert!(e.contains("controller.lambda1") && e.contains("-1"), "{e}");
        assert!(v.get("error").is_none() && v.get("summary").is_none());
    }

    #[test]
    fn the_sweep_id_changes_with_the_file() {
        let a = Sweep::parse(FILE, "a").unwrap();
        let b = Sweep::parse(&FILE.replace("0.05", "0.06"), "b").unwrap();
        assert_ne!(a.id, b.id);
        assert_eq!(a.id, Sweep::parse(FILE, "c").unwrap().id);
    }

    #[test]
    fn the_shipped_envelope_sweeps_load() {
        for case in ["1", "2"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("sweeps/envelope-case{case}.toml"));
            let s = Sweep::load(&path).unwrap();
            assert_eq!(s.len(), 48, "6 nominal models x 4 frequencies x NN on/off");
            assert_eq!(s.preset, format!("robust-case{case}"));
        }
    }

    #[test]
    fn bad_sweep_files_are_named() {
        assert!(Sweep::parse("[grid]\n", "f")
            .unwrap_err()
            .contains("no axis"));
        assert!(Sweep::parse("[grid]\n\"a.b\" = []\n", "f")
            .unwrap_err()
            .contains("`a.b` has no value"));
        assert!(Sweep::parse("pressets = 1\n[grid]\n\"a\" = [1]\n", "f")
            .unwrap_err()
            .contains("pressets"));
    }
}
