//! Recordings of an instance's four streams as MCAP files (`nncomp record
//! --mcap`, `nncomp sim --mcap`, `nncomp run --mcap`): one channel per
//! stream, ROS 2 message definitions and CDR payloads ([`cdr`]), log time =
//! the sample's `CLOCK_MONOTONIC` stamp mapped once to wall time. What the
//! recorder missed (the gaps in the sequence numbers) is counted and written
//! into the file's metadata. docs/MONITORING.md tells how to open one.

pub mod cdr;
pub mod live;
pub mod sim;
pub mod source;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use serde::Serialize;

use crate::transport::Recorded;
use crate::wire::MAX_SEQUENCE_STEP;
use cdr::{Cdr, STREAMS};

/// Name of the metadata record that carries the recorder's counts.
pub const METADATA_NAME: &str = "nncomp.recording";

/// How the samples' stamps map to wall time: `log_time = stamp_ns + offset_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ClockMap {
    /// `CLOCK_REALTIME - CLOCK_MONOTONIC`, read once at the start, in ns.
    pub offset_ns: u64,
}

impl ClockMap {
    /// Reads both clocks now (the mapping of a live recording).
    pub fn now() -> Self {
        let wall = wall_ns();
        let mono = crate::rt::clock::monotonic_ns();
        Self {
            offset_ns: wall.saturating_sub(mono),
        }
    }

    /// A simulation's stamps are its own time in ns from 0: mapped to start
    /// at `start_wall_ns`.
    pub fn starting_at(start_wall_ns: u64) -> Self {
        Self {
            offset_ns: start_wall_ns,
        }
    }
}

/// Wall-clock time now, ns since the Unix epoch.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// What one stream delivered, and what it did not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StreamCount {
    /// Samples written to the file.
    pub written: u64,
    /// Sequence numbers skipped: samples the recorder lost (its buffer
    /// overflowed) or that were never sent.
    pub missed: u64,
    /// Samples with the sequence of the one before (a plant republishing
    /// its state while idle): counted, not written.
    pub repeated: u64,
    /// Jumps back, or forward by more than `MAX_SEQUENCE_STEP`: a restarted
    /// peer (not counted as missed).
    pub restarts: u64,
}

/// The counts of a whole recording, per stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// `joint_state`.
    pub joint_state: StreamCount,
    /// `torque_command`.
    pub torque_command: StreamCount,
    /// `telemetry` (by `command_sequence`).
    pub telemetry: StreamCount,
    /// `timing` (no sequence: nothing is ever counted missed).
    pub timing: StreamCount,
}

impl Counts {
    /// Sequence gaps over all streams.
    pub fn missed(&self) -> u64 {
        self.joint_state.missed + self.torque_command.missed + self.telemetry.missed
    }
}

/// The last sequence seen on one stream.
#[derive(Debug, Clone, Copy, Default)]
struct Sequence(Option<u64>);

impl Sequence {
    /// Counts `seq` into `count`; whether the sample is to be written.
    fn note(&mut self, seq: u64, count: &mut StreamCount) -> bool {
        if let Some(last) = self.0 {
            if seq == last {
                count.repeated += 1;
                return false;
            }
            if seq > last && seq - last <= MAX_SEQUENCE_STEP {
                count.missed += seq - last - 1;
            } else {
                count.restarts += 1;
            }
        }
        self.0 = Some(seq);
        count.written += 1;
        true
    }
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// Creating or writing the file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The MCAP writer refused.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// What the writer said.
        source: mcap::McapError,
    },
}

/// An MCAP file being written.
pub struct McapRecording<W: Write + Seek = BufWriter<File>> {
    writer: mcap::Writer<W>,
    path: String,
    channels: [u16; 4],
    cdr: Cdr,
    clock: ClockMap,
    counts: Counts,
    sequences: [Sequence; 3],
    metadata: BTreeMap<String, String>,
}

impl McapRecording<BufWriter<File>> {
    /// Creates `path` (replacing it) for a recording of `source` (an
    /// instance name, or `sim:<preset>`).
    pub fn create(path: &Path, source: &str, clock: ClockMap) -> Result<Self, RecordingError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: shown.clone(),
            source,
        })?;
        Self::new(
            BufWriter::with_capacity(1 << 20, file),
            shown,
            source,
            clock,
        )
    }
}

impl<W: Write + Seek> McapRecording<W> {
    /// A recording into `w`; `path` only names it in errors.
    pub fn new(w: W, path: String, source: &str, clock: ClockMap) -> Result<Self, RecordingError> {
        let mcap_err = |p: &str| {
            let p = p.to_owned();
            move |source| RecordingError::Mcap { path: p, source }
        };
        // No compression: the zstd and lz4 C libraries are not built (a
        // recording of 12 s at 1 kHz is about 2 MB).
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .library(concat!("nncomp ", env!("CARGO_PKG_VERSION")))
            .create(w)
            .map_err(mcap_err(&path))?;
        let mut channels = [0u16; 4];
        for (k, stream) in STREAMS.iter().enumerate() {
            let schema = writer
                .add_schema(stream.name, "ros2msg", stream.definition.as_bytes())
                .map_err(mcap_err(&path))?;
            channels[k] = writer
                .add_channel(schema, stream.topic, "cdr", &BTreeMap::new())
                .map_err(mcap_err(&path))?;
        }
        let mut metadata = BTreeMap::new();
        metadata.insert("source".to_owned(), source.to_owned());
        metadata.insert("clock_offset_ns".to_owned(), clock.offset_ns.to_string());
        metadata.insert("started_wall_ns".to_owned(), wall_ns().to_string());
        Ok(Self {
            writer,
            path,
            channels,
            cdr: Cdr::default(),
            clock,
            counts: Counts::default(),
            sequences: [Sequence::default(); 3],
            metadata,
        })
    }

    /// The counts so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// Adds `key = value` to the metadata written at the end.
    pub fn note(&mut self, key: &str, value: impl ToString) {
        self.metadata.insert(key.to_owned(), value.to_string());
    }

    /// Writes one sample (a repeated joint state is only counted).
    pub fn record(&mut self, sample: &Recorded) -> Result<(), RecordingError> {
        let (k, sequence, stamp_ns) = match sample {
            Recorded::State(s) => {
                if !self.sequences[0].note(s.sequence, &mut self.counts.joint_state) {
                    return Ok(());
                }
                self.cdr.joint_state(s);
                (0, s.sequence, s.stamp_ns)
            }
            Recorded::Command(c) => {
                if !self.sequences[1].note(c.sequence, &mut self.counts.torque_command) {
                    return Ok(());
                }
                self.cdr.torque_command(c);
                (1, c.sequence, c.stamp_ns)
            }
            Recorded::Telemetry(t) => {
                if !self.sequences[2].note(t.command_sequence, &mut self.counts.telemetry) {
                    return Ok(());
                }
                self.cdr.telemetry(t);
                (2, t.command_sequence, t.stamp_ns)
            }
            Recorded::Timing(w) => {
                self.counts.timing.written += 1;
                self.cdr.timing(w);
                (3, self.counts.timing.written, w.stamp_ns)
            }
        };
        let time = stamp_ns.saturating_add(self.clock.offset_ns);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[k],
            // MCAP's sequence is 32 bits: the low half of ours.
            sequence: sequence as u32,
            log_time: time,
            publish_time: time,
        };
        self.writer
            .write_to_known_channel(&header, self.cdr.bytes())
            .map_err(|source| RecordingError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes the metadata (the counts among it) and the summary, and
    /// closes the file; returns the counts.
    pub fn finish(mut self) -> Result<Counts, RecordingError> {
        let counts = self.counts;
        for (name, c) in [
            ("joint_state", counts.joint_state),
            ("torque_command", counts.torque_command),
            ("telemetry", counts.telemetry),
            ("timing", counts.timing),
        ] {
            self.metadata
                .insert(format!("{name}.written"), c.written.to_string());
            self.metadata
                .insert(format!("{name}.missed"), c.missed.to_string());
            self.metadata
                .insert(format!("{name}.repeated"), c.repeated.to_string());
            self.metadata
                .insert(format!("{name}.restarts"), c.restarts.to_string());
        }
        let path = self.path.clone();
        let mcap_err = |source| RecordingError::Mcap {
            path: path.clone(),
            source,
        };
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: METADATA_NAME.to_owned(),
                metadata: std::mem::take(&mut self.metadata),
            })
            .map_err(mcap_err)?;
        self.writer.finish().map_err(mcap_err)?;
        let mut inner = self.writer.into_inner();
        inner.flush().map_err(|source| RecordingError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_repeats_and_restarts_are_told_apart() {
        let mut s = Sequence::default();
        let mut c = StreamCount::default();
        for seq in [10, 11, 11, 14, 15] {
            s.note(seq, &mut c);
        }
        assert_eq!((c.written, c.missed, c.repeated, c.restarts), (4, 2, 1, 0));
        // A restarted controller starts far above (or below) the last.
        s.note(15 + MAX_SEQUENCE_STEP + 1, &mut c);
        s.note(3, &mut c);
        assert_eq!((c.written, c.missed, c.restarts), (6, 2, 2));
    }
}
