//! The four streams as ROS 2 messages of nncomp's own, and the joint
//! state and the wrench once more in the standard ROS 2 types
//! (`sensor_msgs/msg/JointState`, `geometry_msgs/msg/WrenchStamped`): their
//! `.msg` definitions (MCAP schema encoding `ros2msg`) and their CDR
//! encoding (message encoding `cdr`, little-endian, XCDR1 plain: each
//! primitive aligned to its own size, counted from after the 4-byte
//! encapsulation header; fixed arrays without a length; a string is its
//! length as `uint32` counting the terminating NUL, its bytes and the NUL;
//! a sequence `T[]` is its element count as `uint32`, then the elements).
//! docs/MONITORING.md explains why this encoding.
//!
//! Each definition and its encoder sit side by side and list the fields in
//! the same order; the tests decode every message back by its definition.
//! A standard type's definition is the text a ROS 2 MCAP file carries: the
//! message's own fields, then each type it uses, after a line of 80 `=`
//! and `MSG: package/Type`.

use crate::wire::{JointState, Telemetry, TimingPercentiles, TimingWindow, TorqueCommand};

/// A CDR little-endian message under construction. The buffer is reused
/// from message to message.
#[derive(Debug, Default)]
pub struct Cdr {
    buf: Vec<u8>,
}

/// The encapsulation header: representation CDR_LE, options 0.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

impl Cdr {
    /// Starts a new message in the reused buffer.
    fn begin(&mut self) -> &mut Self {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_LE);
        self
    }

    fn align(&mut self, size: usize) {
        while !(self.buf.len() - CDR_LE.len()).is_multiple_of(size) {
            self.buf.push(0);
        }
    }

    fn u16(&mut self, v: u16) -> &mut Self {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn u64(&mut self, v: u64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    fn f64s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.f64(*x);
        }
        self
    }

    /// A `string`: its length with the NUL, its bytes, the NUL.
    fn string(&mut self, v: &str) -> &mut Self {
        self.u32(v.len() as u32 + 1);
        self.buf.extend_from_slice(v.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `string[]`.
    fn strings<S: AsRef<str>>(&mut self, v: &[S]) -> &mut Self {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
        self
    }

    /// A `float64[]`.
    fn f64_sequence(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32).f64s(v)
    }

    /// A `std_msgs/Header`: `stamp` (a `builtin_interfaces/Time` of
    /// `wall_ns`, ns since the Unix epoch) and `frame_id`.
    fn header(&mut self, wall_ns: u64, frame_id: &str) -> &mut Self {
        let (sec, nanosec) = ros_time(wall_ns);
        self.i32(sec).u32(nanosec).string(frame_id)
    }

    fn percentiles(&mut self, p: &TimingPercentiles) -> &mut Self {
        self.f64s(&[p.p50_us, p.p99_us, p.p999_us, p.max_us])
    }

    /// The finished message.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    /// Encodes a joint state as [`JOINT_STATE`].
    pub fn joint_state(&mut self, s: &JointState) -> &[u8] {
        self.begin()
            .u16(s.flags)
            .u64(s.sequence)
            .u64(s.last_command_sequence)
            .u64(s.stamp_ns)
            .f64(s.time_s)
            .u32(s.joint_count)
            .f64s(&s.q_rad)
            .f64s(&s.dq_rad_s)
            .f64(s.contact_force_n)
            .f64s(&s.wrench);
        self.bytes()
    }

    /// Encodes a joint state as [`JOINT_STATES`]: stamped `wall_ns`, the
    /// joints `names` (as many as the state's `joint_count`), their
    /// positions and velocities, and `effort` (empty, or one per joint).
    pub fn joint_states<S: AsRef<str>>(
        &mut self,
        s: &JointState,
        wall_ns: u64,
        names: &[S],
        effort: &[f64],
    ) -> &[u8] {
        let n = names.len();
        self.begin()
            .header(wall_ns, "")
            .strings(names)
            .f64_sequence(&s.q_rad[..n])
            .f64_sequence(&s.dq_rad_s[..n])
            .f64_sequence(effort);
        self.bytes()
    }

    /// Encodes a joint state's wrench as [`WRENCH_STAMPED`]: stamped
    /// `wall_ns`, in the tool frame `frame_id`.
    pub fn wrench_stamped(&mut self, s: &JointState, wall_ns: u64, frame_id: &str) -> &[u8] {
        self.begin().header(wall_ns, frame_id).f64s(&s.wrench);
        self.bytes()
    }

    /// Encodes a torque command as [`TORQUE_COMMAND`].
    pub fn torque_command(&mut self, c: &TorqueCommand) -> &[u8] {
        self.begin()
            .u16(c.flags)
            .u64(c.sequence)
            .u64(c.state_sequence)
            .u64(c.stamp_ns)
            .u32(c.joint_count)
            .f64s(&c.torque_nm);
        self.bytes()
    }

    /// Encodes a telemetry sample as [`TELEMETRY`].
    pub fn telemetry(&mut self, t: &Telemetry) -> &[u8] {
        self.begin()
            .u16(t.flags)
            .u64(t.command_sequence)
            .u64(t.state_sequence)
            .u64(t.stamp_ns)
            .f64(t.time_s)
            .u32(t.joint_count)
            .u32(t.task_count)
            .f64s(&t.r_p)
            .f64s(&t.r_pd)
            .f64s(&t.e_p)
            .f64s(&t.s)
            .f64(t.lambda_n)
            .f64(t.lambda_d_n)
            .f64(t.force_error_n)
            .f64s(&t.v_nm)
            .f64s(&t.u_nm)
            .f64(t.nn_weight_norm)
            .u32(t.wake_lateness_ns)
            .u32(t.execution_ns)
            .u32(t.phase)
            .u32(t.contacts_lost);
        self.bytes()
    }

    /// Encodes a timing window as [`TIMING`].
    pub fn timing(&mut self, w: &TimingWindow) -> &[u8] {
        self.begin()
            .u16(w.flags)
            .u64(w.cycles)
            .u64(w.stamp_ns)
            .f64(w.time_s)
            .percentiles(&w.wake_lateness)
            .percentiles(&w.execution)
            .percentiles(&w.state_age)
            .percentiles(&w.round_trip)
            .percentiles(&w.period)
            .u64(w.deadline_misses)
            .u64(w.skipped_periods)
            .u64(w.states_stale);
        self.bytes()
    }
}

/// `builtin_interfaces/Time` of `wall_ns` (ns since the Unix epoch):
/// whole seconds and the nanoseconds past them. The seconds are an `int32`,
/// as in ROS 2: they saturate in January 2038.
pub fn ros_time(wall_ns: u64) -> (i32, u32) {
    let sec = i32::try_from(wall_ns / 1_000_000_000).unwrap_or(i32::MAX);
    (sec, (wall_ns % 1_000_000_000) as u32)
}

/// One stream of a recording: its MCAP topic and its ROS 2 message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageType {
    /// MCAP channel topic.
    pub topic: &'static str,
    /// ROS 2 type name (the MCAP schema name).
    pub name: &'static str,
    /// The `.msg` definition (the MCAP schema data).
    pub definition: &'static str,
}

/// `nncomp/msg/JointState`, from service `joint_state`.
pub const JOINT_STATE: MessageType = MessageType {
    topic: "/joint_state",
    name: "nncomp/msg/JointState",
    definition: "\
# Joint state, plant to controller (docs/CONTRACT.md, JointState, layout 3).
uint16 flags                  # state flags: 1 in contact, 2 watchdog tripped, 4 command rejected, 8 torque saturated, 16 fault, 32 bridge error, 64 torque held, 128 wrench valid
uint64 sequence               # increases by 1 per sample
uint64 last_command_sequence  # highest command sequence processed
uint64 stamp_ns               # CLOCK_MONOTONIC at publication
float64 time_s                # plant time
uint32 joint_count            # joints of the plant (the five-bar: 2); slots above are 0
float64[8] q_rad              # joint positions (q1, q2 for the five-bar), rad or m
float64[8] dq_rad_s           # joint velocities, rad/s or m/s
float64 contact_force_n       # measured contact force, positive pressing
float64[6] wrench             # surface on tool, tool frame: force N x y z, moment N m x y z (flags 128)
",
};

/// `nncomp/msg/TorqueCommand`, from service `torque_command`.
pub const TORQUE_COMMAND: MessageType = MessageType {
    topic: "/torque_command",
    name: "nncomp/msg/TorqueCommand",
    definition: "\
# Torque command, controller to plant (docs/CONTRACT.md, TorqueCommand, layout 3).
uint16 flags                  # 1 enable, 2 NN active, 4 keep paired, 8 no deadline
uint64 sequence
uint64 state_sequence         # the joint state it was computed from
uint64 stamp_ns               # CLOCK_MONOTONIC at publication
uint32 joint_count            # joints commanded (the five-bar: 2); slots above are 0
float64[8] torque_nm          # joint torques (tau1, tau2 for the five-bar), N m or N
",
};

/// `nncomp/msg/Telemetry`, from service `telemetry`.
pub const TELEMETRY: MessageType = MessageType {
    topic: "/telemetry",
    name: "nncomp/msg/Telemetry",
    definition: "\
# Per-cycle telemetry of the controller (docs/CONTRACT.md, Telemetry, layout 3).
uint16 flags                  # 1 NN active, 2 NN frozen, 4 deadline missed
uint64 command_sequence
uint64 state_sequence
uint64 stamp_ns               # CLOCK_MONOTONIC at publication
float64 time_s
uint32 joint_count            # slots of v_nm, u_nm (the five-bar: 2)
uint32 task_count             # slots of r_p, r_pd, e_p, s (the five-bar: 1, along the wall)
float64[8] r_p                # free task coordinates, m (rad for orientations)
float64[8] r_pd               # desired
float64[8] e_p                # position error r_p - r_pd
float64[8] s                  # filtered error s, m/s (rad/s)
float64 lambda_n              # measured contact force
float64 lambda_d_n            # desired contact force
float64 force_error_n         # lambda - lambda_d
float64[8] v_nm               # NN output, N m (N)
float64[8] u_nm               # torque command, N m (N)
float64 nn_weight_norm
uint32 wake_lateness_ns
uint32 execution_ns
uint32 phase                  # 1 approach, 2 transfer, 3 contact, 4 released
uint32 contacts_lost
",
};

/// `nncomp/msg/TimingWindow`, from service `timing`.
pub const TIMING: MessageType = MessageType {
    topic: "/timing",
    name: "nncomp/msg/TimingWindow",
    definition: "\
# The controller's timing statistics of one window (about 1 s), or of the
# whole run when flags has bit 1 (docs/CONTRACT.md, TimingWindow).
uint16 flags
uint64 cycles                 # control cycles since the start
uint64 stamp_ns               # CLOCK_MONOTONIC at publication
float64 time_s                # time of the last state used
float64 wake_lateness_p50_us
float64 wake_lateness_p99_us
float64 wake_lateness_p999_us
float64 wake_lateness_max_us
float64 execution_p50_us
float64 execution_p99_us
float64 execution_p999_us
float64 execution_max_us
float64 state_age_p50_us
float64 state_age_p99_us
float64 state_age_p999_us
float64 state_age_max_us
float64 round_trip_p50_us
float64 round_trip_p99_us
float64 round_trip_p999_us
float64 round_trip_max_us
float64 period_p50_us
float64 period_p99_us
float64 period_p999_us
float64 period_max_us
uint64 deadline_misses
uint64 skipped_periods
uint64 states_stale
",
};

/// The four streams in channel order.
pub const STREAMS: [MessageType; 4] = [JOINT_STATE, TORQUE_COMMAND, TELEMETRY, TIMING];

/// The line between a definition and the next type it uses.
macro_rules! next_type {
    () => {
        "\n================================================================================\n"
    };
}

/// `std_msgs/Header` and the `builtin_interfaces/Time` inside it, as they
/// follow a definition that uses a header.
macro_rules! header_definitions {
    () => {
        concat!(
            next_type!(),
            "MSG: std_msgs/Header\n",
            "# Standard metadata: when the data was taken, and in which frame.\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            next_type!(),
            "MSG: builtin_interfaces/Time\n",
            "# Seconds and nanoseconds since the Unix epoch.\n",
            "int32 sec\n",
            "uint32 nanosec\n",
        )
    };
}

/// `sensor_msgs/msg/JointState`: the joint state again, with the robot's
/// joint names, for tools that know the standard type (a URDF's joints
/// are matched by name).
pub const JOINT_STATES: MessageType = MessageType {
    topic: "/joint_states",
    name: "sensor_msgs/msg/JointState",
    definition: concat!(
        "# The state of a set of joints: name[i] has position[i], velocity[i]\n",
        "# and effort[i]; an empty array means not given.\n",
        "std_msgs/Header header\n",
        "\n",
        "string[] name\n",
        "float64[] position\n",
        "float64[] velocity\n",
        "float64[] effort\n",
        header_definitions!(),
    ),
};

/// `geometry_msgs/msg/WrenchStamped`: the joint state's wrench (only with
/// `WRENCH_VALID`), in the tool frame.
pub const WRENCH_STAMPED: MessageType = MessageType {
    topic: "/wrench",
    name: "geometry_msgs/msg/WrenchStamped",
    definition: concat!(
        "# A wrench with its frame and time.\n",
        "std_msgs/Header header\n",
        "Wrench wrench\n",
        next_type!(),
        "MSG: geometry_msgs/Wrench\n",
        "# Force and torque in free space.\n",
        "Vector3  force\n",
        "Vector3  torque\n",
        next_type!(),
        "MSG: geometry_msgs/Vector3\n",
        "# A vector in free space.\n",
        "float64 x\n",
        "float64 y\n",
        "float64 z\n",
        header_definitions!(),
    ),
};

/// The standard types, in channel order after [`STREAMS`].
pub const STANDARD: [MessageType; 2] = [JOINT_STATES, WRENCH_STAMPED];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Checked;

    /// A decoder written from the definition text alone: walks the fields,
    /// aligning each primitive, and returns them as f64 in order.
    fn decode(definition: &str, bytes: &[u8]) -> Vec<f64> {
        assert_eq!(&bytes[..4], &CDR_LE);
        let body = &bytes[4..];
        let mut at = 0usize;
        let mut out = Vec::new();
        for line in definition.lines() {
            let line = line.split('#').next().unwrap().trim();
            if line.is_empty() {
                continue;
            }
            let ty = line.split_whitespace().next().unwrap();
            let (base, count) = match ty.split_once('[') {
                Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().unwrap()),
                None => (ty, 1),
            };
            let size = match base {
                "uint16" => 2,
                "uint32" => 4,
                "uint64" | "float64" => 8,
                other => panic!("type {other} not expected"),
            };
            for _ in 0..count {
                at = at.next_multiple_of(size);
                let b = &body[at..at + size];
                out.push(match base {
                    "uint16" => f64::from(u16::from_le_bytes([b[0], b[1]])),
                    "uint32" => f64::from(u32::from_le_bytes(b.try_into().unwrap())),
                    "uint64" => u64::from_le_bytes(b.try_into().unwrap()) as f64,
                    _ => f64::from_le_bytes(b.try_into().unwrap()),
                });
                at += size;
            }
        }
        assert_eq!(at, body.len(), "every byte is a field");
        out
    }

    #[test]
    fn each_message_decodes_by_its_own_definition() {
        let mut cdr = Cdr::default();
        let s = JointState {
            magic: JointState::MAGIC,
            layout_version: 3,
            flags: 5,
            sequence: 7,
            last_command_sequence: 6,
            stamp_ns: 123,
            time_s: 0.25,
            joint_count: 2,
            reserved: 0,
            q_rad: crate::wire::padded([1.5, -0.5]),
            dq_rad_s: crate::wire::padded([0.125, 2.0]),
            contact_force_n: 10.5,
            wrench: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        let pad = |v: &[f64]| {
            let mut slots = v.to_vec();
            slots.resize(8, 0.0);
            slots
        };
        let expected: Vec<f64> = [5.0, 7.0, 6.0, 123.0, 0.25, 2.0]
            .into_iter()
            .chain(pad(&[1.5, -0.5]))
            .chain(pad(&[0.125, 2.0]))
            .chain([10.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
            .collect();
        assert_eq!(
            decode(JOINT_STATE.definition, cdr.joint_state(&s)),
            expected
        );
        let c = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: 3,
            flags: 3,
            sequence: 9,
            state_sequence: 8,
            stamp_ns: 44,
            joint_count: 2,
            reserved: 0,
            torque_nm: crate::wire::padded([0.75, -1.25]),
        };
        let expected: Vec<f64> = [3.0, 9.0, 8.0, 44.0, 2.0]
            .into_iter()
            .chain(pad(&[0.75, -1.25]))
            .collect();
        assert_eq!(
            decode(TORQUE_COMMAND.definition, cdr.torque_command(&c)),
            expected
        );
        let t = Telemetry {
            magic: Telemetry::MAGIC,
            layout_version: 3,
            flags: 1,
            command_sequence: 2,
            state_sequence: 3,
            stamp_ns: 4,
            time_s: 5.0,
            joint_count: 2,
            task_count: 1,
            r_p: crate::wire::padded([6.0]),
            r_pd: crate::wire::padded([7.0]),
            e_p: crate::wire::padded([8.0]),
            s: crate::wire::padded([9.0]),
            lambda_n: 10.0,
            lambda_d_n: 11.0,
            force_error_n: 12.0,
            v_nm: crate::wire::padded([13.0, 14.0]),
            u_nm: crate::wire::padded([15.0, 16.0]),
            nn_weight_norm: 17.0,
            wake_lateness_ns: 18,
            execution_ns: 19,
            phase: 3,
            contacts_lost: 21,
        };
        let expected: Vec<f64> = [1.0, 2.0, 3.0, 4.0, 5.0, 2.0, 1.0]
            .into_iter()
            .chain(pad(&[6.0]))
            .chain(pad(&[7.0]))
            .chain(pad(&[8.0]))
            .chain(pad(&[9.0]))
            .chain([10.0, 11.0, 12.0])
            .chain(pad(&[13.0, 14.0]))
            .chain(pad(&[15.0, 16.0]))
            .chain([17.0, 18.0, 19.0, 3.0, 21.0])
            .collect();
        assert_eq!(decode(TELEMETRY.definition, cdr.telemetry(&t)), expected);
        let p = |k: f64| TimingPercentiles {
            p50_us: k,
            p99_us: k + 0.1,
            p999_us: k + 0.2,
            max_us: k + 0.3,
        };
        let w = TimingWindow {
            magic: TimingWindow::MAGIC,
            layout_version: 3,
            flags: 1,
            cycles: 1000,
            stamp_ns: 99,
            time_s: 1.0,
            wake_lateness: p(1.0),
            execution: p(2.0),
            state_age: p(3.0),
            round_trip: p(4.0),
            period: p(5.0),
            deadline_misses: 6,
            skipped_periods: 7,
            states_stale: 8,
        };
        let got = decode(TIMING.definition, cdr.timing(&w));
        assert_eq!(got.len(), 4 + 20 + 3);
        assert_eq!(&got[..4], &[1.0, 1000.0, 99.0, 1.0]);
        assert_eq!(got[8], 2.0);
        assert!((got[9] - 2.1).abs() < 1e-15);
        assert_eq!(&got[24..], &[6.0, 7.0, 8.0]);
    }

    /// A value of a standard message, in field order: a number, a string,
    /// or the length of the sequence whose elements follow.
    #[derive(Debug, Clone, PartialEq)]
    enum Value {
        Number(f64),
        Text(String),
        Length(usize),
    }

    /// The types of a ROS 2 MCAP definition text: the message's own
    /// (`package/Type`, named from the schema name `package/msg/Type`)
    /// and each `MSG:` section, as lists of `(type, name)`.
    fn types(name: &str, definition: &str) -> Vec<(String, Vec<(String, String)>)> {
        let separator = format!("\n{}\n", "=".repeat(80));
        let mut out = Vec::new();
        for (k, block) in definition.split(separator.as_str()).enumerate() {
            let mut lines = block.lines();
            let type_name = if k == 0 {
                name.replace("/msg/", "/")
            } else {
                let first = lines.next().unwrap();
                first
                    .strip_prefix("MSG: ")
                    .expect("a section names its type")
                    .to_owned()
            };
            let fields = lines
                .filter_map(|l| {
                    let mut w = l.split('#').next().unwrap().split_whitespace();
                    Some((w.next()?.to_owned(), w.next()?.to_owned()))
                })
                .collect();
            out.push((type_name, fields));
        }
        out
    }

    /// A CDR reader of the standard messages, from their definition text.
    struct Reader<'a> {
        body: &'a [u8],
        at: usize,
        types: Vec<(String, Vec<(String, String)>)>,
        out: Vec<Value>,
    }

    impl Reader<'_> {
        fn take(&mut self, size: usize) -> &[u8] {
            self.at = self.at.next_multiple_of(size);
            self.at += size;
            &self.body[self.at - size..self.at]
        }

        fn u32(&mut self) -> u32 {
            u32::from_le_bytes(self.take(4).try_into().unwrap())
        }

        fn one(&mut self, ty: &str, package: &str) {
            let v = match ty {
                "float64" => Value::Number(f64::from_le_bytes(self.take(8).try_into().unwrap())),
                "int32" => Value::Number(f64::from(i32::from_le_bytes(
                    self.take(4).try_into().unwrap(),
                ))),
                "uint32" => Value::Number(f64::from(self.u32())),
                "string" => {
                    let n = self.u32() as usize;
                    let bytes = &self.body[self.at..self.at + n];
                    self.at += n;
                    assert_eq!(bytes.last(), Some(&0), "a string ends in NUL");
                    Value::Text(std::str::from_utf8(&bytes[..n - 1]).unwrap().to_owned())
                }
                nested => {
                    let full = if nested.contains('/') {
                        nested.to_owned()
                    } else {
                        format!("{package}/{nested}")
                    };
                    return self.message(&full);
                }
            };
            self.out.push(v);
        }

        fn message(&mut self, type_name: &str) {
            let (_, fields) = self
                .types
                .iter()
                .find(|(n, _)| n == type_name)
                .unwrap_or_else(|| panic!("{type_name} is defined in the text"))
                .clone();
            let package = type_name.split('/').next().unwrap().to_owned();
            for (ty, _) in fields {
                match ty.strip_suffix("[]") {
                    Some(element) => {
                        let n = self.u32() as usize;
                        self.out.push(Value::Length(n));
                        for _ in 0..n {
                            self.one(element, &package);
                        }
                    }
                    None => self.one(&ty, &package),
                }
            }
        }
    }

    fn decode_standard(t: &MessageType, bytes: &[u8]) -> Vec<Value> {
        assert_eq!(&bytes[..4], &CDR_LE);
        let mut r = Reader {
            body: &bytes[4..],
            at: 0,
            types: types(t.name, t.definition),
            out: Vec::new(),
        };
        r.message(&t.name.replace("/msg/", "/"));
        assert_eq!(r.at, r.body.len(), "every byte is a field");
        r.out
    }

    #[test]
    fn the_standard_messages_decode_by_their_definitions() {
        use Value::{Length, Number, Text};
        let s = JointState {
            magic: JointState::MAGIC,
            layout_version: 3,
            flags: 128,
            sequence: 7,
            last_command_sequence: 6,
            stamp_ns: 123,
            time_s: 0.25,
            joint_count: 3,
            reserved: 0,
            q_rad: crate::wire::padded([1.5, -0.5, 0.25]),
            dq_rad_s: crate::wire::padded([0.125, 2.0, -4.0]),
            contact_force_n: 10.5,
            wrench: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        let wall_ns = 1_700_000_000_123_456_789;
        let mut cdr = Cdr::default();
        let header = |frame: &str| {
            vec![
                Number(1_700_000_000.0),
                Number(123_456_789.0),
                Text(frame.to_owned()),
            ]
        };
        let names = ["a", "bc", "def"];
        let got = decode_standard(
            &JOINT_STATES,
            cdr.joint_states(&s, wall_ns, &names, &[0.5, 0.75, -1.0]),
        );
        let mut expected = header("");
        expected.extend([
            Length(3),
            Text("a".into()),
            Text("bc".into()),
            Text("def".into()),
        ]);
        expected.extend([Length(3), Number(1.5), Number(-0.5), Number(0.25)]);
        expected.extend([Length(3), Number(0.125), Number(2.0), Number(-4.0)]);
        expected.extend([Length(3), Number(0.5), Number(0.75), Number(-1.0)]);
        assert_eq!(got, expected);
        // Without an effort, and a frame name whose length makes the
        // doubles after it need padding.
        let got = decode_standard(
            &JOINT_STATES,
            cdr.joint_states(&s, wall_ns, &names[..1], &[]),
        );
        assert_eq!(
            got[3..],
            [
                Length(1),
                Text("a".into()),
                Length(1),
                Number(1.5),
                Length(1),
                Number(0.125),
                Length(0)
            ]
        );
        let got = decode_standard(&WRENCH_STAMPED, cdr.wrench_stamped(&s, wall_ns, "tool0"));
        let mut expected = header("tool0");
        expected.extend((1..=6).map(|k| Number(f64::from(k))));
        assert_eq!(got, expected);
        // The bytes a ROS 2 reader expects: the header's stamp and frame,
        // then the force padded to 8 bytes (12 + 6 = 18, up to 24).
        let bytes = cdr.wrench_stamped(&s, wall_ns, "tool0").to_vec();
        assert_eq!(&bytes[4 + 12..4 + 18], b"tool0\0");
        assert_eq!(&bytes[4 + 24..4 + 32], &1.0f64.to_le_bytes());
        assert_eq!(bytes.len(), 4 + 24 + 48);
    }

    #[test]
    fn the_standard_definitions_name_every_type_they_use() {
        for t in STANDARD {
            let defined: Vec<String> = types(t.name, t.definition)
                .into_iter()
                .map(|(n, _)| n)
                .collect();
            assert!(
                defined.contains(&"std_msgs/Header".to_owned()),
                "{}",
                t.name
            );
            assert!(
                defined.contains(&"builtin_interfaces/Time".to_owned()),
                "{}",
                t.name
            );
        }
        assert_eq!(ros_time(1_999_999_999), (1, 999_999_999));
        assert_eq!(ros_time(u64::MAX).0, i32::MAX);
    }
}
