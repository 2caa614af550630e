//! Recordings of an instance's four streams as MCAP files (`nncomp record
//! --mcap`, `nncomp sim --mcap`, `nncomp run --mcap`): one channel per
//! stream, ROS 2 message definitions and CDR payloads ([`cdr`]), log time =
//! the sample's `CLOCK_MONOTONIC` stamp mapped once to wall time; and two
//! channels in the standard ROS 2 types: each joint state as a
//! `sensor_msgs/msg/JointState` with the robot's joint names
//! ([`RobotNames`]) and the torque of the command it answers, and each
//! measured wrench as a `geometry_msgs/msg/WrenchStamped`. What the
//! recorder missed (the gaps in the sequence numbers) is counted and written
//! into the file's metadata. docs/MONITORING.md tells how to open one.

pub mod cdr;
pub mod live;
pub mod sim;
pub mod source;

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use serde::Serialize;

use crate::experiment::{Config, ConfigError};
use crate::settings::RobotModel;
use crate::transport::{Recorded, MONITOR_BUFFER};
use crate::wire::{state_flags, JointState, TorqueCommand, MAX_JOINTS, MAX_SEQUENCE_STEP};
use cdr::{Cdr, STANDARD, STREAMS};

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

    /// The wall time of a sample stamped `stamp_ns`: its log time.
    pub fn wall_ns(&self, stamp_ns: u64) -> u64 {
        stamp_ns.saturating_add(self.offset_ns)
    }
}

/// The names the standard messages give the robot's parts: the joints of
/// `sensor_msgs/msg/JointState` and the `frame_id` of the wrench.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotNames {
    /// The joints, base to tool. Empty: not known (a recorder told no
    /// configuration), each state's joints are named `joint1`, `joint2` ...
    /// up to its `joint_count`.
    pub joints: Vec<String>,
    /// The tool frame, in which the wrench is given.
    pub tool_frame: String,
}

impl RobotNames {
    /// The frame of the wrench when the robot has no tool link of its own
    /// (the five-bar, or a robot not known).
    pub const TOOL: &'static str = "tool";

    /// A robot not known: joints named from the joint count.
    pub fn unknown() -> Self {
        Self {
            joints: Vec::new(),
            tool_frame: Self::TOOL.to_owned(),
        }
    }

    /// The robot of `config`: the five-bar's two actuated joints are
    /// `joint1` and `joint2` (`q1`, `q2` of the paper), its tool frame
    /// `tool` (the end effector, with the base frame's axes); a URDF
    /// arm's joints are the movable joints of its chain, base to tool, as
    /// the URDF names them, its tool frame `[robot] tool_link`. Set-up
    /// only: a URDF is read.
    pub fn of(config: &Config) -> Result<Self, ConfigError> {
        Ok(match config.robot.model {
            RobotModel::FiveBar => Self {
                joints: generic_joint_names(2),
                tool_frame: Self::TOOL.to_owned(),
            },
            RobotModel::Urdf => Self {
                joints: crate::arm_loop::urdf_joint_names(&config.robot)?,
                tool_frame: config.robot.tool_link.clone(),
            },
        })
    }
}

/// `joint1` .. `joint<n>`.
pub fn generic_joint_names(n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("joint{k}")).collect()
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
    /// `/joint_states` messages written: one per joint state written.
    pub joint_states: u64,
    /// Of those, the ones with an effort (the recorder had the command the
    /// state answers).
    pub joint_states_effort: u64,
    /// Of those, the ones whose joint count was not the configured robot's:
    /// their joints are named `joint1` ... instead.
    pub joint_names_mismatched: u64,
    /// `/wrench` messages written: one per joint state with `WRENCH_VALID`.
    pub wrench: u64,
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

/// Channel index of `/joint_states` (after the four streams).
const JOINT_STATES: usize = 4;
/// Channel index of `/wrench`.
const WRENCH: usize = 5;

/// The commands kept for the effort of the joint states still to come:
/// more than a drain brings (a full subscriber buffer).
const COMMAND_WINDOW: usize = 2 * MONITOR_BUFFER;

/// The joint states kept waiting for their command at most.
const PENDING_LIMIT: usize = 2 * MONITOR_BUFFER;

/// An MCAP file being written.
pub struct McapRecording<W: Write + Seek = BufWriter<File>> {
    writer: mcap::Writer<W>,
    path: String,
    channels: [u16; 6],
    cdr: Cdr,
    clock: ClockMap,
    counts: Counts,
    sequences: [Sequence; 3],
    metadata: BTreeMap<String, String>,
    robot: RobotNames,
    /// `joint1` .. `joint8`, for states whose joints have no names.
    generic_names: Vec<String>,
    /// The latest commands, by increasing sequence.
    commands: VecDeque<TorqueCommand>,
    /// Joint states written to `/joint_state` whose `/joint_states`
    /// message waits for the command they answer, in order.
    pending: VecDeque<JointState>,
}

impl McapRecording<BufWriter<File>> {
    /// Creates `path` (replacing it) for a recording of `source` (an
    /// instance name, or `sim:<preset>`), whose parts are named `robot`.
    pub fn create(
        path: &Path,
        source: &str,
        clock: ClockMap,
        robot: RobotNames,
    ) -> Result<Self, RecordingError> {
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
            robot,
        )
    }
}

impl<W: Write + Seek> McapRecording<W> {
    /// A recording into `w`; `path` only names it in errors.
    pub fn new(
        w: W,
        path: String,
        source: &str,
        clock: ClockMap,
        robot: RobotNames,
    ) -> Result<Self, RecordingError> {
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
        let mut channels = [0u16; 6];
        for (k, stream) in STREAMS.iter().chain(STANDARD.iter()).enumerate() {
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
        metadata.insert(
            "joint_names".to_owned(),
            if robot.joints.is_empty() {
                "joint1..jointN (N = joint_count)".to_owned()
            } else {
                robot.joints.join(",")
            },
        );
        metadata.insert("tool_frame".to_owned(), robot.tool_frame.clone());
        Ok(Self {
            writer,
            path,
            channels,
            cdr: Cdr::default(),
            clock,
            counts: Counts::default(),
            sequences: [Sequence::default(); 3],
            metadata,
            robot,
            generic_names: generic_joint_names(MAX_JOINTS),
            commands: VecDeque::with_capacity(COMMAND_WINDOW),
            pending: VecDeque::with_capacity(PENDING_LIMIT),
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

    /// Writes one sample (a repeated joint state is only counted). A joint
    /// state's `/wrench` message is written with it, its `/joint_states`
    /// message once the command it answers (`last_command_sequence`) is
    /// recorded or known to be missing.
    pub fn record(&mut self, sample: &Recorded) -> Result<(), RecordingError> {
        let (k, sequence, stamp_ns) = match sample {
            Recorded::State(s) => {
                if !self.sequences[0].note(s.sequence, &mut self.counts.joint_state) {
                    return Ok(());
                }
                self.cdr.joint_state(s);
                self.write(0, s.sequence, s.stamp_ns)?;
                if s.has(state_flags::WRENCH_VALID) {
                    let wall = self.clock.wall_ns(s.stamp_ns);
                    self.cdr.wrench_stamped(s, wall, &self.robot.tool_frame);
                    self.write(WRENCH, s.sequence, s.stamp_ns)?;
                    self.counts.wrench += 1;
                }
                self.pending.push_back(*s);
                return self.write_joint_states(false);
            }
            Recorded::Command(c) => {
                if !self.sequences[1].note(c.sequence, &mut self.counts.torque_command) {
                    return Ok(());
                }
                self.cdr.torque_command(c);
                self.write(1, c.sequence, c.stamp_ns)?;
                if self
                    .commands
                    .back()
                    .is_some_and(|b| b.sequence >= c.sequence)
                {
                    // A restarted controller: its sequences start afresh.
                    self.commands.clear();
                }
                if self.commands.len() == COMMAND_WINDOW {
                    self.commands.pop_front();
                }
                self.commands.push_back(*c);
                return self.write_joint_states(false);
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
        self.write(k, sequence, stamp_ns)
    }

    /// Writes the joint states still waiting for their command, without an
    /// effort. A live recorder calls it after each drain of all four
    /// services: a state is published after the command it answers, so
    /// that command, unless lost, came in the same drain or before.
    pub fn flush_joint_states(&mut self) -> Result<(), RecordingError> {
        self.write_joint_states(true)
    }

    /// Writes the `/joint_states` messages of the pending states, in order,
    /// up to the first whose command may still come (all of them with
    /// `flush`). The effort is the torque of the command the state answers
    /// (`last_command_sequence`) if it was recorded and has the state's
    /// joint count; otherwise empty.
    fn write_joint_states(&mut self, flush: bool) -> Result<(), RecordingError> {
        while let Some(&s) = self.pending.front() {
            let wanted = s.last_command_sequence;
            let command = self
                .commands
                .binary_search_by_key(&wanted, |c| c.sequence)
                .ok()
                .map(|i| self.commands[i]);
            let past = wanted == 0 || self.commands.back().is_some_and(|c| c.sequence > wanted);
            if command.is_none() && !(flush || past || self.pending.len() > PENDING_LIMIT) {
                break;
            }
            self.pending.pop_front();
            // Commands before this one are answered: no later state needs
            // them (`last_command_sequence` never decreases).
            while self.commands.front().is_some_and(|c| c.sequence < wanted) {
                self.commands.pop_front();
            }
            let n = (s.joint_count as usize).min(MAX_JOINTS);
            let names: &[String] = if self.robot.joints.len() == n {
                &self.robot.joints
            } else {
                if !self.robot.joints.is_empty() {
                    self.counts.joint_names_mismatched += 1;
                }
                &self.generic_names[..n]
            };
            let effort: &[f64] = match &command {
                Some(c) if c.joint_count == s.joint_count => &c.torque_nm[..n],
                _ => &[],
            };
            if !effort.is_empty() {
                self.counts.joint_states_effort += 1;
            }
            let wall = self.clock.wall_ns(s.stamp_ns);
            self.cdr.joint_states(&s, wall, names, effort);
            self.write(JOINT_STATES, s.sequence, s.stamp_ns)?;
            self.counts.joint_states += 1;
        }
        Ok(())
    }

    /// Writes the message in the buffer to channel `k`, logged at the wall
    /// time of `stamp_ns`.
    fn write(&mut self, k: usize, sequence: u64, stamp_ns: u64) -> Result<(), RecordingError> {
        let time = self.clock.wall_ns(stamp_ns);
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
        self.flush_joint_states()?;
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
        for (key, n) in [
            ("joint_states.written", counts.joint_states),
            ("joint_states.with_effort", counts.joint_states_effort),
            (
                "joint_states.names_mismatched",
                counts.joint_names_mismatched,
            ),
            ("wrench.written", counts.wrench),
        ] {
            self.metadata.insert(key.to_owned(), n.to_string());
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
    use crate::wire::{padded, Checked, LAYOUT_VERSION};

    fn state(sequence: u64, answers: u64, joint_count: u32) -> JointState {
        JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: 0,
            sequence,
            last_command_sequence: answers,
            stamp_ns: sequence * 1_000_000,
            time_s: sequence as f64 * 1e-3,
            joint_count,
            reserved: 0,
            q_rad: padded([0.5, 1.5, 2.5]),
            dq_rad_s: padded([-1.0, -2.0, -3.0]),
            contact_force_n: 10.0,
            wrench: [0.0; 6],
        }
    }

    fn command(sequence: u64, joint_count: u32) -> TorqueCommand {
        TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: 1,
            sequence,
            state_sequence: sequence - 1,
            stamp_ns: sequence * 1_000_000 - 1,
            joint_count,
            reserved: 0,
            torque_nm: padded([sequence as f64, -(sequence as f64)]),
        }
    }

    #[test]
    fn a_joint_state_takes_the_torque_of_the_command_it_answers_or_none() {
        let mut file = Vec::new();
        let robot = RobotNames {
            joints: vec!["a".into(), "b".into()],
            tool_frame: "t".into(),
        };
        let clock = ClockMap::starting_at(5_000_000_000);
        let mut m = McapRecording::new(
            std::io::Cursor::new(&mut file),
            "memory".into(),
            "test",
            clock,
            robot,
        )
        .unwrap();
        let mut expected: Vec<(JointState, Vec<&str>, Vec<f64>)> = Vec::new();
        // The first state answers no command: written at once, no effort.
        m.record(&Recorded::State(state(1, 0, 2))).unwrap();
        expected.push((state(1, 0, 2), vec!["a", "b"], vec![]));
        assert_eq!(m.counts().joint_states, 1);
        m.record(&Recorded::Command(command(1, 2))).unwrap();
        m.record(&Recorded::State(state(2, 1, 2))).unwrap();
        expected.push((state(2, 1, 2), vec!["a", "b"], vec![1.0, -1.0]));
        // A state drained before its command waits for it ...
        m.record(&Recorded::State(state(3, 2, 2))).unwrap();
        assert_eq!(m.counts().joint_states, 2);
        m.record(&Recorded::Command(command(2, 2))).unwrap();
        expected.push((state(3, 2, 2), vec!["a", "b"], vec![2.0, -2.0]));
        assert_eq!(m.counts().joint_states, 3);
        // ... until the end of the drain says it was lost.
        m.record(&Recorded::State(state(4, 3, 2))).unwrap();
        m.flush_joint_states().unwrap();
        expected.push((state(4, 3, 2), vec!["a", "b"], vec![]));
        // Three joints against a robot of two: named by the count, and the
        // command of two joints is no effort for them.
        m.record(&Recorded::State(state(5, 4, 3))).unwrap();
        m.record(&Recorded::Command(command(4, 2))).unwrap();
        expected.push((state(5, 4, 3), vec!["joint1", "joint2", "joint3"], vec![]));
        let counts = m.finish().unwrap();
        assert_eq!(
            (
                counts.joint_states,
                counts.joint_states_effort,
                counts.joint_names_mismatched,
                counts.wrench
            ),
            (5, 2, 1, 0)
        );
        let written: Vec<Vec<u8>> = mcap::MessageStream::new(&file)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == "/joint_states")
            .map(|m| {
                assert_eq!(
                    m.channel.schema.as_ref().unwrap().name,
                    "sensor_msgs/msg/JointState"
                );
                m.data.into_owned()
            })
            .collect();
        assert_eq!(written.len(), expected.len());
        let mut cdr = Cdr::default();
        for (k, (s, names, effort)) in expected.iter().enumerate() {
            let bytes = cdr.joint_states(s, clock.wall_ns(s.stamp_ns), names, effort);
            assert_eq!(written[k], bytes, "message {k}");
        }
    }

    #[test]
    fn a_robot_not_known_has_its_joints_named_from_the_count() {
        let mut file = Vec::new();
        let clock = ClockMap::starting_at(0);
        let mut m = McapRecording::new(
            std::io::Cursor::new(&mut file),
            "memory".into(),
            "test",
            clock,
            RobotNames::unknown(),
        )
        .unwrap();
        let s = JointState {
            flags: state_flags::WRENCH_VALID,
            wrench: [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
            ..state(1, 0, 3)
        };
        m.record(&Recorded::State(s)).unwrap();
        let counts = m.finish().unwrap();
        assert_eq!(
            (
                counts.joint_states,
                counts.joint_names_mismatched,
                counts.wrench
            ),
            (1, 0, 1)
        );
        let by_topic: BTreeMap<String, Vec<u8>> = mcap::MessageStream::new(&file)
            .unwrap()
            .map(|m| m.unwrap())
            .map(|m| (m.channel.topic.clone(), m.data.into_owned()))
            .collect();
        let mut cdr = Cdr::default();
        let names = ["joint1", "joint2", "joint3"];
        assert_eq!(
            by_topic["/joint_states"],
            cdr.joint_states(&s, 1_000_000, &names, &[])
        );
        assert_eq!(
            by_topic["/wrench"],
            cdr.wrench_stamped(&s, 1_000_000, "tool")
        );
    }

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
