//! `nncomp record`: attaches to a live instance as a separate process and
//! writes what it sees to CSV (the telemetry, as `sim --csv` writes it; a
//! URDF arm's with its numbered columns) and/or MCAP (all four streams). It polls every millisecond with buffers
//! of `MONITOR_BUFFER` samples, and it can never slow the loop: the
//! services overwrite a full buffer's oldest sample (safe overflow), and
//! the recorder counts what it lost from the sequence numbers.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::source::Source;
use super::{ClockMap, Counts, McapRecording, RobotNames};
use crate::report;
use crate::transport::Recorded;
use crate::wire::Checked;
use nncomp_controller::tracking::Record;

/// How often the recorder drains its subscribers.
pub const POLL: Duration = Duration::from_millis(1);

/// What to record, and when to stop.
#[derive(Debug, Clone)]
pub struct LiveRecording {
    /// The instance to attach to.
    pub instance: String,
    /// Telemetry as CSV.
    pub csv: Option<PathBuf>,
    /// All four streams as MCAP.
    pub mcap: Option<PathBuf>,
    /// The robot's joint and tool frame names, for the MCAP file's
    /// standard messages.
    pub robot: RobotNames,
    /// Stop after this long without any sample, once some arrived.
    pub idle_timeout: Duration,
    /// Give up after this long without a first sample (`None`: wait until
    /// stopped).
    pub first_sample_timeout: Option<Duration>,
    /// Where the samples come from (`iceoryx2`, `zenoh`), for the metadata.
    pub transport: &'static str,
}

/// What a recording took.
#[derive(Debug, Clone, Copy, Default)]
pub struct LiveOutcome {
    /// CSV rows written (one per telemetry sample).
    pub csv_rows: u64,
    /// The MCAP file's counts (all zero without one).
    pub counts: Counts,
    /// Samples refused for their magic or layout version.
    pub refused: u64,
}

fn checked(sample: &Recorded) -> bool {
    match sample {
        Recorded::State(s) => s.check().is_ok(),
        Recorded::Command(c) => c.check().is_ok(),
        Recorded::Telemetry(t) => t.check().is_ok(),
        Recorded::Timing(w) => w.check().is_ok(),
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

/// Records `what` from `source` until `stop` is set or the instance has
/// been silent for the idle timeout (a republished joint state is not a
/// sign of life). `ready` is called once the files are open (the source
/// subscribed before: a sample published after it is recorded).
pub fn record(
    what: &LiveRecording,
    source: &mut dyn Source,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> Result<LiveOutcome, String> {
    if what.csv.is_none() && what.mcap.is_none() {
        return Err("nothing to record into: give --csv FILE, --mcap FILE or both".into());
    }
    let mut csv = match &what.csv {
        Some(path) => {
            let file = std::fs::File::create(path).map_err(io(path))?;
            // The header follows the first telemetry sample's shape (the
            // five-bar's, or a URDF arm's numbered columns).
            Some((std::io::BufWriter::new(file), path, false))
        }
        None => None,
    };
    let mut mcap = match &what.mcap {
        Some(path) => {
            let mut m =
                McapRecording::create(path, &what.instance, ClockMap::now(), what.robot.clone())
                    .map_err(|e| e.to_string())?;
            m.note("instance", &what.instance);
            m.note("transport", what.transport);
            Some(m)
        }
        None => None,
    };
    ready();
    let started = Instant::now();
    let mut outcome = LiveOutcome::default();
    let mut last_seen: Option<Instant> = None;
    let mut failure: Option<String> = None;
    // A plant whose controller has gone republishes its last state: that
    // is not activity, or the recorder would never be idle.
    let mut last_state: Option<u64> = None;
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        let mut fresh = 0usize;
        source.drain(&mut |sample| {
            if failure.is_some() {
                return;
            }
            if !checked(&sample) {
                outcome.refused += 1;
                return;
            }
            match &sample {
                Recorded::State(s) if last_state == Some(s.sequence) => {}
                Recorded::State(s) => {
                    last_state = Some(s.sequence);
                    fresh += 1;
                }
                _ => fresh += 1,
            }
            if let (Recorded::Telemetry(t), Some((w, path, headed))) = (&sample, csv.as_mut()) {
                let row = Record::from_telemetry(t);
                let header = (!*headed)
                    .then(|| writeln!(w, "{}", report::records_csv_header(row.joints, row.tasks)));
                *headed = true;
                if let Err(e) = header
                    .unwrap_or(Ok(()))
                    .and_then(|()| report::write_record_row(w, &row))
                {
                    failure = Some(io(path)(e));
                    return;
                }
                outcome.csv_rows += 1;
            }
            if let Some(m) = mcap.as_mut() {
                if let Err(e) = m.record(&sample) {
                    failure = Some(e.to_string());
                }
            }
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        if let Some(m) = mcap.as_mut() {
            // Every command published before the states of this drain has
            // been drained too.
            m.flush_joint_states().map_err(|e| e.to_string())?;
        }
        if fresh > 0 {
            last_seen = Some(Instant::now());
        } else if last_seen.is_some_and(|t| t.elapsed() > what.idle_timeout) {
            break;
        } else if last_seen.is_none()
            && what
                .first_sample_timeout
                .is_some_and(|limit| started.elapsed() > limit)
        {
            return Err(format!(
                "no sample from instance `{}` within {:.1} s (--timeout); `nncomp list` shows \
                 the instances running",
                what.instance,
                started.elapsed().as_secs_f64()
            ));
        }
        if stopping {
            // One last drain happened above, after the stop was seen.
            break;
        }
        std::thread::sleep(POLL);
    }
    if let Some((mut w, path, headed)) = csv {
        if !headed {
            writeln!(w, "{}", report::CSV_HEADER).map_err(io(path))?;
        }
        w.flush().map_err(io(path))?;
    }
    if let Some(mut m) = mcap {
        m.note("refused", outcome.refused);
        outcome.counts = m.finish().map_err(|e| e.to_string())?;
    }
    Ok(outcome)
}
