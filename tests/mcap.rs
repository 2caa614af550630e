//! MCAP recordings: `nncomp run --lockstep --mcap` (a recorder process
//! beside the two daemons) read back with the `mcap` crate and with the
//! `mcap` Python package, and `nncomp sim --mcap` against `sim --csv`; the
//! standard channels `/joint_states` (`sensor_msgs/msg/JointState`) and
//! `/wrench` (`geometry_msgs/msg/WrenchStamped`) against the joint states,
//! for the five-bar and for the UR5 through both processes. Real
//! processes, own instance names.

mod support;

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;
use support::{instance, run_ok, Scratch, NNCOMP};

/// One decoded message: its log time, its numbers by field name and its
/// strings. A nested field is named by its path (`header.stamp.sec`); an
/// element of an array field `x` is `x[i]`, and a sequence (`T[]`) has its
/// length as `x.len`.
struct Message {
    log_time: u64,
    fields: BTreeMap<String, f64>,
    texts: BTreeMap<String, String>,
}

impl Message {
    /// The elements of the `float64[]` (or fixed array) `name`.
    fn numbers(&self, name: &str, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| self.fields[&format!("{name}[{i}]")])
            .collect()
    }

    /// The elements of the `string[]` `name`.
    fn strings(&self, name: &str) -> Vec<String> {
        let n = self.fields[&format!("{name}.len")] as usize;
        (0..n)
            .map(|i| self.texts[&format!("{name}[{i}]")].clone())
            .collect()
    }
}

/// The types of a schema's `.msg` text (schema encoding `ros2msg`): the
/// message's own, named `package/Type` from the schema name
/// `package/msg/Type`, then each section after a line of 80 `=` that
/// starts `MSG: package/Type`; each as its `(type, name)` fields.
fn types(schema_name: &str, definition: &str) -> BTreeMap<String, Vec<(String, String)>> {
    let separator = format!("\n{}\n", "=".repeat(80));
    let mut out = BTreeMap::new();
    for (k, section) in definition.split(separator.as_str()).enumerate() {
        let mut lines = section.lines();
        let name = if k == 0 {
            schema_name.replacen("/msg/", "/", 1)
        } else {
            let first = lines.next().expect("a section has a first line");
            first
                .strip_prefix("MSG: ")
                .expect("MSG: package/Type")
                .to_owned()
        };
        let fields = lines
            .filter_map(|line| {
                let line = line.split('#').next().unwrap();
                if line.contains('=') {
                    return None; // a constant
                }
                let mut words = line.split_whitespace();
                Some((words.next()?.to_owned(), words.next()?.to_owned()))
            })
            .collect();
        out.insert(name, fields);
    }
    out
}

/// Reads CDR little-endian by the types of a definition (primitives aligned
/// to their size after the 4-byte header; a fixed array has no length, a
/// sequence and a string a `uint32` one, the string's counting its NUL),
/// written from docs/MONITORING.md.
struct Cdr<'a> {
    body: &'a [u8],
    at: usize,
    types: BTreeMap<String, Vec<(String, String)>>,
    message: Message,
}

impl Cdr<'_> {
    fn take(&mut self, size: usize) -> &[u8] {
        self.at = self.at.next_multiple_of(size);
        self.at += size;
        &self.body[self.at - size..self.at]
    }

    fn length(&mut self) -> usize {
        u32::from_le_bytes(self.take(4).try_into().unwrap()) as usize
    }

    fn value(&mut self, ty: &str, package: &str, key: String) {
        let v = match ty {
            "uint16" => f64::from(u16::from_le_bytes(self.take(2).try_into().unwrap())),
            "int32" => f64::from(i32::from_le_bytes(self.take(4).try_into().unwrap())),
            "uint32" => f64::from(u32::from_le_bytes(self.take(4).try_into().unwrap())),
            "uint64" => u64::from_le_bytes(self.take(8).try_into().unwrap()) as f64,
            "float64" => f64::from_le_bytes(self.take(8).try_into().unwrap()),
            "string" => {
                let n = self.length();
                let bytes = &self.body[self.at..self.at + n];
                self.at += n;
                assert_eq!(bytes.last(), Some(&0), "{key}: a string ends in NUL");
                let text = std::str::from_utf8(&bytes[..n - 1]).expect("UTF-8");
                self.message.texts.insert(key, text.to_owned());
                return;
            }
            nested => {
                let full = if nested.contains('/') {
                    nested.to_owned()
                } else {
                    format!("{package}/{nested}")
                };
                return self.walk(&full, &format!("{key}."));
            }
        };
        self.message.fields.insert(key, v);
    }

    fn walk(&mut self, type_name: &str, prefix: &str) {
        let fields = self
            .types
            .get(type_name)
            .unwrap_or_else(|| panic!("{type_name} is not defined in the schema"))
            .clone();
        let package = type_name.split('/').next().unwrap().to_owned();
        for (ty, name) in fields {
            let name = format!("{prefix}{name}");
            match ty.split_once('[') {
                Some((element, count)) => {
                    let n = match count.trim_end_matches(']') {
                        "" => {
                            let n = self.length();
                            self.message.fields.insert(format!("{name}.len"), n as f64);
                            n
                        }
                        fixed => fixed.parse().expect("an array length"),
                    };
                    for i in 0..n {
                        self.value(element, &package, format!("{name}[{i}]"));
                    }
                }
                None => self.value(&ty, &package, name),
            }
        }
    }
}

fn decode(schema_name: &str, definition: &str, data: &[u8], log_time: u64) -> Message {
    assert_eq!(&data[..4], &[0, 1, 0, 0], "CDR little-endian header");
    let mut cdr = Cdr {
        body: &data[4..],
        at: 0,
        types: types(schema_name, definition),
        message: Message {
            log_time,
            fields: BTreeMap::new(),
            texts: BTreeMap::new(),
        },
    };
    cdr.walk(&schema_name.replacen("/msg/", "/", 1), "");
    assert_eq!(
        cdr.at,
        cdr.body.len(),
        "{schema_name}: the message has no bytes beyond its fields"
    );
    cdr.message
}

/// Every message of `path` by topic, in file order, and the recording's
/// metadata.
fn read(path: &Path) -> (BTreeMap<String, Vec<Message>>, BTreeMap<String, String>) {
    let bytes = std::fs::read(path).expect("recording exists");
    let mut topics: BTreeMap<String, Vec<Message>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("MCAP header") {
        let m = m.expect("message reads");
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        let expected_schema = match m.channel.topic.as_str() {
            "/joint_states" => "sensor_msgs/msg/JointState",
            "/wrench" => "geometry_msgs/msg/WrenchStamped",
            "/joint_state" => "nncomp/msg/JointState",
            "/torque_command" => "nncomp/msg/TorqueCommand",
            "/telemetry" => "nncomp/msg/Telemetry",
            "/timing" => "nncomp/msg/TimingWindow",
            other => panic!("unexpected topic {other}"),
        };
        assert_eq!(schema.name, expected_schema);
        let definition = std::str::from_utf8(&schema.data).unwrap();
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push(decode(&schema.name, definition, &m.data, m.log_time));
    }
    let summary = mcap::Summary::read(&bytes)
        .expect("summary reads")
        .expect("the file has a summary");
    let mut metadata = BTreeMap::new();
    for index in &summary.metadata_indexes {
        let md = mcap::read::metadata(&bytes, index).expect("metadata reads");
        if md.name == nncomp::recording::METADATA_NAME {
            metadata = md.metadata;
        }
    }
    (topics, metadata)
}

fn increasing(messages: &[Message]) -> bool {
    messages.windows(2).all(|w| w[1].log_time > w[0].log_time)
}

/// The messages of `topic`, none if the file has none.
fn messages<'a>(topics: &'a BTreeMap<String, Vec<Message>>, topic: &str) -> &'a [Message] {
    topics.get(topic).map_or(&[], Vec::as_slice)
}

/// The UR5's movable joints, base to tool (presets/robots/ur5.urdf).
const UR5_JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

/// The standard channels against nncomp's own: one `/joint_states`
/// message per `/joint_state` one, at its log time and stamped with it, no
/// frame, the joints `names` with the state's positions and velocities,
/// and the effort of the command the state answers (`last_command_sequence`)
/// when the file has it, else none; one `/wrench` message per state with
/// `WRENCH_VALID`, at its log time, in `frame`, with its wrench. Returns
/// how many `/joint_states` messages have an effort.
fn check_standard_channels(
    topics: &BTreeMap<String, Vec<Message>>,
    names: &[&str],
    frame: &str,
) -> usize {
    let states = messages(topics, "/joint_state");
    let joint_states = messages(topics, "/joint_states");
    assert_eq!(
        joint_states.len(),
        states.len(),
        "one /joint_states per state"
    );
    let torques: BTreeMap<u64, &Message> = messages(topics, "/torque_command")
        .iter()
        .map(|c| (c.fields["sequence"] as u64, c))
        .collect();
    let stamp_ns = |m: &Message| {
        m.fields["header.stamp.sec"] as u64 * 1_000_000_000
            + m.fields["header.stamp.nanosec"] as u64
    };
    let n = names.len();
    let mut with_effort = 0;
    for (s, j) in states.iter().zip(joint_states) {
        assert_eq!(s.fields["joint_count"], n as f64);
        assert_eq!(j.log_time, s.log_time);
        assert_eq!(
            stamp_ns(j),
            j.log_time,
            "the header's stamp is the log time"
        );
        assert_eq!(j.texts["header.frame_id"], "");
        assert_eq!(j.strings("name"), names);
        assert_eq!(j.fields["position.len"], n as f64);
        assert_eq!(j.numbers("position", n), s.numbers("q_rad", n));
        assert_eq!(j.fields["velocity.len"], n as f64);
        assert_eq!(j.numbers("velocity", n), s.numbers("dq_rad_s", n));
        let answered = torques
            .get(&(s.fields["last_command_sequence"] as u64))
            .filter(|c| c.fields["joint_count"] == n as f64);
        match answered {
            Some(c) => {
                assert_eq!(j.fields["effort.len"], n as f64);
                assert_eq!(j.numbers("effort", n), c.numbers("torque_nm", n));
                with_effort += 1;
            }
            None => assert_eq!(j.fields["effort.len"], 0.0),
        }
    }
    let measured: Vec<&Message> = states
        .iter()
        .filter(|s| s.fields["flags"] as u16 & 0x80 != 0)
        .collect();
    let wrenches = messages(topics, "/wrench");
    assert_eq!(
        wrenches.len(),
        measured.len(),
        "one /wrench per WRENCH_VALID state"
    );
    for (s, w) in measured.into_iter().zip(wrenches) {
        assert_eq!(w.log_time, s.log_time);
        assert_eq!(stamp_ns(w), w.log_time);
        assert_eq!(w.texts["header.frame_id"], frame);
        let got: Vec<f64> = [
            "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
        ]
        .iter()
        .map(|k| w.fields[&format!("wrench.{k}")])
        .collect();
        assert_eq!(got, s.numbers("wrench", 6));
    }
    with_effort
}

/// The Python reader's JSON of `path` (`tests/python/read_mcap.py`).
fn python_read(path: &Path) -> Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_mcap.py");
    let out = std::process::Command::new("python3")
        .args([script, path.to_str().unwrap()])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "the Python reader failed (python3 -m pip install mcap==1.6.0 mcap-ros2-support==0.6.0): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// The Python reader's `/joint_states` and `/wrench` against the file's
/// `/joint_state`, every `step`-th message.
fn check_python_standard(
    py: &Value,
    topics: &BTreeMap<String, Vec<Message>>,
    names: &[&str],
    frame: &str,
    step: usize,
) {
    let states = messages(topics, "/joint_state");
    let js = &py["topics"]["/joint_states"];
    assert_eq!(js["schema"], "sensor_msgs/msg/JointState");
    assert_eq!(js["count"].as_u64(), Some(states.len() as u64));
    assert_eq!(js["increasing"], true);
    let n = names.len();
    for (k, s) in states.iter().enumerate().step_by(step) {
        let f = &js["fields"];
        assert_eq!(f["name"][k], serde_json::json!(names), "message {k}");
        let position: Vec<f64> = (0..n)
            .map(|i| f["position"][k][i].as_f64().unwrap())
            .collect();
        assert_eq!(position, s.numbers("q_rad", n), "message {k}");
        assert_eq!(f["stamp_ns"][k].as_u64(), Some(s.log_time), "message {k}");
    }
    let measured: Vec<&Message> = states
        .iter()
        .filter(|s| s.fields["flags"] as u16 & 0x80 != 0)
        .collect();
    if measured.is_empty() {
        assert_eq!(py["topics"]["/wrench"], Value::Null, "no /wrench messages");
        return;
    }
    let w = &py["topics"]["/wrench"];
    assert_eq!(w["schema"], "geometry_msgs/msg/WrenchStamped");
    assert_eq!(w["count"].as_u64(), Some(measured.len() as u64));
    for (k, s) in measured.iter().enumerate().step_by(step) {
        assert_eq!(w["fields"]["frame_id"][k], frame);
        for (i, v) in s.numbers("wrench", 6).into_iter().enumerate() {
            let got = if i < 3 {
                &w["fields"]["force"][k][i]
            } else {
                &w["fields"]["torque"][k][i - 3]
            };
            assert_eq!(got.as_f64(), Some(v), "message {k}, component {i}");
        }
    }
}

/// The telemetry rows of a CSV, as the messages' fields name them.
fn csv_rows(path: &Path) -> Vec<nncomp::sim::Sample> {
    nncomp::report::read_csv(path).expect("CSV reads back")
}

#[test]
fn a_lockstep_run_recorded_to_mcap_has_every_cycle_and_the_csv_values() {
    let _guard = support::shared();
    let name = instance("mcap-run");
    let scratch = Scratch::new(&name);
    let file = scratch.path("run.mcap");
    let csv = scratch.path("run.csv");
    let run = run_ok(
        &scratch,
        "run",
        NNCOMP,
        &[
            "run",
            "--lockstep",
            "--duration",
            "2",
            "--instance",
            &name,
            "--json",
            "--mcap",
            file.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    let summary = run.json();
    let cycles = summary["cycles"].as_u64().expect("cycles");
    assert_eq!(cycles, 2000);
    let (topics, metadata) = read(&file);

    // One message per cycle on each stream: the telemetry of every cycle;
    // the commands of every cycle plus the final disabled one; the plant's
    // first state, its answer to each command and to the final one.
    let telemetry = &topics["/telemetry"];
    let commands = &topics["/torque_command"];
    let states = &topics["/joint_state"];
    assert_eq!(telemetry.len() as u64, cycles);
    assert_eq!(commands.len() as u64, cycles + 1);
    assert_eq!(states.len() as u64, cycles + 2);
    for (k, s) in states.iter().enumerate() {
        assert_eq!(s.fields["sequence"], k as f64, "states in sequence");
    }
    for m in [telemetry, commands, states] {
        assert!(increasing(m), "log times increase on each stream");
    }
    // The controller's whole-run timing event, with its cycle count.
    let timing = &topics["/timing"];
    assert_eq!(timing.last().unwrap().fields["cycles"], cycles as f64);
    assert_eq!(timing.last().unwrap().fields["flags"], 1.0);
    // Log time is the stamp mapped to wall time: within a day of now.
    let now = nncomp::recording::wall_ns();
    assert!(telemetry[0].log_time < now && now - telemetry[0].log_time < 86_400_000_000_000);
    assert_eq!(metadata["telemetry.missed"], "0");
    assert_eq!(metadata["joint_state.missed"], "0");
    assert_eq!(metadata["torque_command.missed"], "0");
    assert_eq!(metadata["source"], name);
    assert_eq!(summary["recording"]["mcap"]["telemetry"]["written"], 2000);

    // The values are the run's CSV, bit for bit.
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), telemetry.len());
    for (row, m) in rows.iter().zip(telemetry) {
        let f = &m.fields;
        assert_eq!(row.t, f["time_s"]);
        assert_eq!(row.r_p, f["r_p[0]"]);
        assert_eq!(row.lambda, f["lambda_n"]);
        assert_eq!(row.force_error, f["force_error_n"]);
        assert_eq!(row.u1, f["u_nm[0]"]);
        assert_eq!(row.u2, f["u_nm[1]"]);
        assert_eq!(f64::from(row.phase), f["phase"]);
    }
    // Each command carries the torque its cycle's telemetry reports, and
    // each state the force the next cycle read.
    for (c, t) in commands.iter().zip(telemetry) {
        assert_eq!(c.fields["torque_nm[0]"], t.fields["u_nm[0]"]);
        assert_eq!(c.fields["sequence"], t.fields["command_sequence"]);
    }
    for (s, t) in states.iter().zip(telemetry) {
        assert_eq!(s.fields["contact_force_n"], t.fields["lambda_n"]);
        assert_eq!(s.fields["time_s"], t.fields["time_s"]);
    }
    // Layout version 3: two joints, the rest of the slots 0, and the sim
    // plant's wrench (WRENCH_VALID): the wall's force lambda n, n = +x.
    for s in states {
        let f = &s.fields;
        assert_eq!(f["joint_count"], 2.0);
        assert_eq!(f["q_rad[2]"], 0.0);
        assert_eq!(f["flags"] as u16 & 0x80, 0x80, "WRENCH_VALID");
        assert_eq!(f["wrench[0]"], f["contact_force_n"]);
        assert_eq!(f["wrench[1]"], 0.0);
        assert_eq!(f["wrench[5]"], 0.0);
    }

    // The standard channels: the five-bar's joints `joint1`, `joint2`;
    // every state but the first (which answers no command) has the torque
    // of the command it answers as its effort; the wrench in frame `tool`,
    // its force x the contact force.
    let with_effort = check_standard_channels(&topics, &["joint1", "joint2"], "tool");
    assert_eq!(with_effort, states.len() - 1);
    for (s, w) in states.iter().zip(&topics["/wrench"]) {
        assert_eq!(w.fields["wrench.force.x"], s.fields["contact_force_n"]);
    }
    assert_eq!(metadata["joint_names"], "joint1,joint2");
    assert_eq!(metadata["tool_frame"], "tool");
    assert_eq!(metadata["joint_states.written"], states.len().to_string());
    assert_eq!(metadata["wrench.written"], states.len().to_string());
    assert_eq!(metadata["joint_states.names_mismatched"], "0");

    // A second reader that shares no code with this one: the `mcap` and
    // `mcap-ros2-support` packages from PyPI (README's test command
    // installs them).
    let py = python_read(&file);
    check_python_standard(&py, &topics, &["joint1", "joint2"], "tool", 97);
    let count = |topic: &str| py["topics"][topic]["count"].as_u64();
    assert_eq!(count("/telemetry"), Some(cycles));
    assert_eq!(count("/torque_command"), Some(cycles + 1));
    assert_eq!(count("/joint_state"), Some(cycles + 2));
    for topic in ["/telemetry", "/torque_command", "/joint_state"] {
        assert_eq!(py["topics"][topic]["increasing"], true, "{topic}");
    }
    assert_eq!(py["topics"]["/telemetry"]["schema"], "nncomp/msg/Telemetry");
    let py_u = &py["topics"]["/telemetry"]["fields"]["u_nm"];
    let py_t = &py["topics"]["/telemetry"]["fields"]["time_s"];
    for (k, row) in rows.iter().enumerate().step_by(97) {
        assert_eq!(py_t[k].as_f64(), Some(row.t));
        assert_eq!(py_u[k][0].as_f64(), Some(row.u1));
        assert_eq!(py_u[k][1].as_f64(), Some(row.u2));
    }
    let py_q = &py["topics"]["/joint_state"]["fields"]["q_rad"];
    assert_eq!(py_q[10][1].as_f64(), Some(states[10].fields["q_rad[1]"]));
    assert_eq!(
        py["metadata"][nncomp::recording::METADATA_NAME]["telemetry.written"],
        "2000"
    );
}

#[test]
fn sim_writes_the_same_samples_to_mcap_as_to_csv() {
    let _guard = support::shared();
    let name = instance("mcap-sim");
    let scratch = Scratch::new(&name);
    let file = scratch.path("sim.mcap");
    let csv = scratch.path("sim.csv");
    support::sim(
        &scratch,
        "sim",
        &[
            "--duration",
            "1.5",
            "--mcap",
            file.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    let (topics, metadata) = read(&file);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 1500);
    for topic in ["/telemetry", "/torque_command", "/joint_state"] {
        assert_eq!(topics[topic].len(), 1500, "{topic}");
    }
    assert!(
        !topics.contains_key("/timing"),
        "a simulation has no timing"
    );
    assert_eq!(metadata["source"], "sim:tuned-case1");
    for ((row, t), c) in rows
        .iter()
        .zip(&topics["/telemetry"])
        .zip(&topics["/torque_command"])
    {
        assert_eq!(row.t, t.fields["time_s"]);
        assert_eq!(row.e_p, t.fields["e_p[0]"]);
        assert_eq!(row.u1, c.fields["torque_nm[0]"]);
        assert_eq!(row.u2, c.fields["torque_nm[1]"]);
    }
    // Samples at the same time share a log time; each stream increases.
    assert!(increasing(&topics["/joint_state"]));
    assert_eq!(
        topics["/joint_state"][7].log_time,
        topics["/telemetry"][7].log_time
    );
    // State k answers command k (from state k - 1): all but the first have
    // an effort; the simulated five-bar measures its wrench throughout.
    let with_effort = check_standard_channels(&topics, &["joint1", "joint2"], "tool");
    assert_eq!(with_effort, 1499);
    assert_eq!(topics["/wrench"].len(), 1500);
    for (s, w) in topics["/joint_state"].iter().zip(&topics["/wrench"]) {
        assert_eq!(w.fields["wrench.force.x"], s.fields["contact_force_n"]);
    }
}

/// `nncomp run --lockstep --preset ur5-table --mcap` (its recorder told
/// the preset): the six UR5 joints by name on `/joint_states`, their
/// positions the joint state's six; the default sensor measures the normal
/// force only, so there is no `/wrench`. With `[plant.sensors]
/// force_sensor = "six-axis"` every state has one, in the tool link
/// `tool0`: on the frictionless table its force is `lambda n`, so its
/// length is the contact force.
#[test]
fn a_ur5_run_recorded_to_mcap_names_its_six_joints_and_its_wrench_frame() {
    let _guard = support::shared();
    let name = instance("mcap-ur5");
    let scratch = Scratch::new(&name);
    let six_axis = scratch.write(
        "six-axis.toml",
        "[plant.sensors]\nforce_sensor = \"six-axis\"\n",
    );
    for (label, overlay) in [("normal", None), ("six-axis", Some(six_axis.as_str()))] {
        let file = scratch.path(&format!("ur5-{label}.mcap"));
        let run_instance = format!("{name}-{label}");
        let mut args = vec![
            "run",
            "--lockstep",
            "--preset",
            "ur5-table",
            "--duration",
            "0.5",
            "--instance",
            &run_instance,
            "--json",
            "--mcap",
            file.to_str().unwrap(),
        ];
        if let Some(path) = overlay {
            args.extend(["--config", path]);
        }
        let run = run_ok(&scratch, &format!("run-{label}"), NNCOMP, &args);
        assert_eq!(run.json()["cycles"], 500, "{label}");
        let (topics, metadata) = read(&file);
        let states = &topics["/joint_state"];
        assert_eq!(states.len(), 502, "{label}");
        assert_eq!(metadata["joint_names"], UR5_JOINTS.join(","));
        assert_eq!(metadata["tool_frame"], "tool0");
        assert_eq!(metadata["joint_state.missed"], "0");
        let with_effort = check_standard_channels(&topics, &UR5_JOINTS, "tool0");
        assert_eq!(with_effort, states.len() - 1, "{label}");
        // The positions are the state's, and they move.
        let first = topics["/joint_states"][1].numbers("position", 6);
        let last = topics["/joint_states"]
            .last()
            .unwrap()
            .numbers("position", 6);
        assert_ne!(first, last, "{label}: the arm moves");
        let wrenches = messages(&topics, "/wrench");
        match overlay {
            None => assert!(wrenches.is_empty(), "the normal sensor has no wrench"),
            Some(_) => {
                assert_eq!(wrenches.len(), states.len());
                for (s, w) in states.iter().zip(wrenches) {
                    let f = [
                        w.fields["wrench.force.x"],
                        w.fields["wrench.force.y"],
                        w.fields["wrench.force.z"],
                    ];
                    let norm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let lambda = s.fields["contact_force_n"];
                    // The wrench is R^T lambda n: |F| = |lambda| (lambda < 0
                    // on the rigid table after the sign-off, where the safe
                    // torque holds the arm against gravity and lifts a
                    // little).
                    assert!(
                        (norm - lambda.abs()).abs() <= 1e-9 * lambda.abs().max(1.0),
                        "|F| = {norm}, lambda = {lambda}"
                    );
                }
            }
        }
        let py = python_read(&file);
        check_python_standard(&py, &topics, &UR5_JOINTS, "tool0", 23);
    }
}
