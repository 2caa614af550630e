#!/usr/bin/env python3
"""A trivial plant written only from docs/CONTRACT.md, in Python.

It stands where `nncomp-plant` (or a bridge to real hardware) stands: it
publishes `nncomp::JointState` on `nncomp/<instance>/joint_state` and reads
`nncomp::TorqueCommand` from `nncomp/<instance>/torque_command`, using the
official iceoryx2 0.10.0 Python bindings (`pip install iceoryx2==0.10.0`).
It implements the whole plant side of the contract and passes
`nncomp conform --instance <name>` with the checker's default options.

There is no physics. The joints stay at q = (1.7174, 3.0663) rad (about the
default start on the wall) with dq = 0 and a contact force of 0 N: a
two-joint plant (joint_count 2, layout version 3), whose force sensor reads
along the normal only (WRENCH_VALID clear, the wrench all 0). The
clocking is the contract's "follow" clocking: every command judged gives
exactly one new sample, whatever the verdict (and once the watchdog has
expired, the bridge's own clock gives one per period, below): a new state,
`sequence` + 1, `time_s` = `sequence` * 0.001, and
`last_command_sequence` = the highest sequence of the commands processed
(applied, disabled, or refused for their values, i.e. non-finite or over the
limit, which sets COMMAND_REJECTED), so that every such command is answered;
stale, too-far-ahead and wrong-layout commands leave it unchanged. While no
command arrives, the last state is republished every 10 ms. The torque
itself is not applied anywhere: a real bridge writes it to its drives in
`Bridge.advance`, which every sample calls.

It is also the project's Python wire module: another bridge imports it and
subclasses `Bridge`, giving it a robot through two hooks, `advance` (one
sample under a torque) and `reading` (the sensors), and keeps everything
else: the layouts, the ports, pairing, validation, the watchdog and its hold
stage, follow clocking (`Bridge.run`) and free-run clocking
(`Bridge.run_free_run`, which this stand-in's command line does not offer).
examples/mujoco_bridge.py, the five-bar in MuJoCo, is one.

Validation. Each command goes through the contract's checks in the
contract's order; the first that fails decides. A refused command's sample
runs the safe torque and its state has COMMAND_REJECTED set:

1. magic and layout version: refused (`commands_rejected_version`), not
   answered (a peer of layout version 2 has other sizes: iceoryx2 refuses
   to connect it to the services before any of its payloads arrives);
2. staleness: the sequence must be above the staleness reference, the
   sequence of the last command applied or disabled by ANY controller since
   this bridge started. The reference is never reset when the controller
   changes, so a signed-off controller's commands cannot be replayed; a
   controller must number its commands above every earlier one's (start at
   CLOCK_MONOTONIC in ns, one apart, as nncomp-controller and
   `nncomp conform` do). Refused (`commands_rejected_stale`), not answered;
   a new publisher whose first command is stale gets a warning (at most one
   a second);
2a. the step bound, MAX_SEQUENCE_STEP = 2**20: while paired, the sequence
   may be at most the reference + 2**20; while unpaired, at most
   max(CLOCK_MONOTONIC now in ns, reference) + 2**20. Refused
   (`commands_rejected_sequence`), not answered, nothing moves: no single
   command can lift the reference (or `last_command_sequence`) out of
   every controller's reach;
2b. the joint count: a command whose joint_count is not this bridge's 2
   is refused (`commands_rejected_joint_count`) whatever its flags, and
   answered (a warning at most once a second names both counts); the
   torque slots at and above joint_count are not read;
3. ENABLE: without it the command is disabled (`commands_disabled`): the
   safe torque for its sample, answered, the staleness reference moves to
   it, the watchdog is disarmed. From the paired controller it is the
   sign-off and unpairs, unless it carries KEEP_PAIRED (0x0004: "the safe
   torque, but I am still in charge", sent by nncomp-controller when a
   cycle asks for the safe torque, e.g. for an implausible state);
4. finiteness, 5. the torque limit (--torque-limit, default 50 N m like
   nncomp-plant's; `inf` turns it off): refused
   (`commands_rejected_nonfinite`, `commands_rejected_limit`), answered.
   Otherwise the command is applied (`commands_applied`). With the joints
   frozen, the controller's integral action winds the torque up past
   50 N m within about 120 commands, and from then on they are refused.

Each sample runs an applied command's torque, the hold stage's torque
(below) or the safe torque (here: nothing to apply), so that, with
`samples` counting every state integrated, samples = commands_applied +
held_cycles + safe_torque_samples.

Pairing (CONTRACT.md "Pairing"). Unpaired at start. While unpaired every
command is judged, and the first APPLIED one pairs the bridge with its
publisher; disabled or refused commands do not pair. While paired, a
command of any other publisher is foreign: not judged, not answered, no
sample, not counted in `commands_received` but in `commands_foreign` (a
line on stderr at most once a second). The pairing ends

- with a disabled command of the paired controller without KEEP_PAIRED
  (its sign-off), or
- when the paired controller is gone: a foreign command arrives, the paired
  controller has sent nothing (of any verdict) for more than
  max(watchdog periods, 3) sample periods, and its iceoryx2 node is no
  longer alive. That look at iceoryx2's node list reads the file system, so
  it is made at most once every LIVENESS_CHECK_INTERVAL_NS (100 ms), however
  much foreign traffic comes: a foreign command that finds it not due is
  just foreign. After unpairing, that foreign command is judged normally
  (and may pair). A controller that hangs but lives keeps the bridge.

The iceoryx2 0.10.0 Python calls for this (the header's fields are
properties, not methods):

- who sent a command: `sample.header.publisher_id.value` (the publisher's
  UniquePublisherId as an int: the pairing's key) and
  `sample.header.node_id.value` (the UniqueNodeId of the publisher's node,
  as an int: what the liveness check looks for), read before
  `sample.delete()`;
- whether that node lives: `iceoryx2.Node.list(iceoryx2.ServiceType.Ipc,
  node.config)`, a list with one `iceoryx2.NodeState.Alive`, `Dead`,
  `Inaccessible` or `Undefined` per node; the controller's node is alive
  if an `Alive` entry `state` has `state[0].id.value` equal to the
  sample's node id (`state[0]` is an AliveNodeView). Then, if a `Dead`
  entry is listed, `node.try_cleanup_dead_nodes()` removes what dead nodes
  left behind, as nncomp-plant does. A failing list
  (`iceoryx2.NodeListFailure`) counts as alive: the bridge stays paired
  rather than guess.

Watchdog and hold stage, in wall time (CLOCK_MONOTONIC). With W =
--watchdog-periods (default 3; 0 turns it off), H = --hold-periods (default
20, like nncomp-plant's `hold_last_periods`; 0 turns the stage off), T the
sample period (1 ms) and t_a the time the last applied command was judged:

- the watchdog is armed when W > 0, a command has been applied, the last
  disabled command (if any) came before the last applied one, and that
  applied command did not carry NO_DEADLINE (0x0008: a lockstep controller
  without a deadline; this bridge is follow-clocked, so it never arms its
  watchdog for one, and a lockstep pair stays deterministic);
- it expires when armed and now - t_a > W T. The bridge then takes over the
  clock as a follow-clocked plant does: one sample at once, then one per
  period on absolute CLOCK_MONOTONIC deadlines (missed periods skipped);
- the hold stage: while now - t_a <= (W + H) T and the last command judged
  was applied, each such sample keeps that command's torque and sets
  TORQUE_HELD (0x0040; clear on every other sample), counted in
  `held_cycles`. It is bounded in wall time, not in samples: a stall
  shortens it;
- the trip: the first sample after (W + H) T, or at expiry when there is
  nothing to hold (the last command judged was refused, or H = 0), sets
  WATCHDOG_TRIPPED (until the next applied command), counts
  `watchdog_trips` and applies the safe torque from then on. The first
  tripped sample comes at most (W + H + 1) T after t_a, plus wake-up
  latency;
- a command applied meanwhile ends the stage or the trip (the commands are
  the clock again); a refused one gets its own safe-torque sample and ends
  the hold (the next sample trips); a disabled one disarms the watchdog (no
  trip; WATCHDOG_TRIPPED, if set, stays until a command is applied); a
  foreign one changes nothing.

With the watchdog off, a controller whose applied commands lack NO_DEADLINE
gets a warning once per pairing (nothing guards a controller with a deadline
that stops). While the watchdog is armed, the bridge polls for commands in
100 us sleeps instead of blocking on command_ready (a timed wait of 1 ms
takes 4-12 ms on these machines).

--break MODE deliberately breaks the contract, for the tests of
`nncomp conform` only (tests/conform.rs); never use it with a controller that
drives anything:

- `no-watchdog`: no watchdog, whatever --watchdog-periods says;
- `no-hold`: no hold stage, whatever --hold-periods says: the watchdog trips
  at the watchdog time;
- `apply-nan`: a NaN torque is accepted and "applied" instead of refused (no
  COMMAND_REJECTED); to make that visible, the state of the sample it
  produced reports dq = NaN;
- `no-echo`: last_command_sequence stays 0, so no command is ever answered;
- `no-pairing`: every publisher's commands are judged, as before pairing;
- `no-sequence-bound`: no check 2a: a command far ahead is applied (and
  then every real command is stale);
- `per-controller-sequences`: the rule before issue 19: the staleness
  reference and last_command_sequence start again from 0 when a
  layout-valid command of another publisher is judged while unpaired, so a
  signed-off controller's command can be replayed.
- `three-joints`: a plant of another robot: its states carry joint_count
  3, and it refuses the five-bar's commands of 2 (check 2b).

Stops after --commands N commands received (0: no limit), on SIGTERM or
SIGINT, or after --timeout seconds, then prints one JSON line on stdout:

    {"commands_received": .., "commands_valid": .., "last_sequence": .., ...}

`commands_valid` counts commands whose magic and layout version are right
(disabled ones included); `first_sequence` and `last_sequence` are the
`sequence` of the first and the last such command (0 if none). A controller
numbers its commands from its start time on CLOCK_MONOTONIC in ns, one apart,
so `last_sequence - first_sequence + 1` is the number of commands it sent.
The other keys count each verdict (`commands_applied`, `commands_disabled`,
`commands_rejected_version`, `_stale`, `_sequence`, `_joint_count`,
`_nonfinite`, `_limit`), the foreign commands (`commands_foreign`), the pairings
(`pairings`) and the looks at the node list (`liveness_checks`), the states
integrated and published (`samples`, `states_published`), the hold stage's
samples (`held_cycles`), the watchdog's trips and the safe-torque samples
(`watchdog_trips`, `safe_torque_samples`), and the waits a signal
interrupted (`wait_errors`). Diagnostics go to stderr; once its services are
open and its first state is published, it prints a line starting with
"python_bridge: ready" there (start the controller after that line: a
lockstep controller waits only 2 s for the first state).
"""

import argparse
import ctypes
import json
import math
import os
import signal
import sys
import time

import iceoryx2 as iox2

# ---------------------------------------------------------------------------
# The wire contract (docs/CONTRACT.md)
# ---------------------------------------------------------------------------

LAYOUT_VERSION = 3
# Slots of every per-joint array; joint_count says how many count.
MAX_JOINTS = 8
# This stand-in's joints (a five-bar's two).
JOINT_COUNT = 2
SERVICE_PREFIX = "nncomp"
MAX_INSTANCE_LEN = 64

# Magic numbers: four ASCII bytes in memory, read as a little-endian u32.
JOINT_STATE_MAGIC = int.from_bytes(b"NNJS", "little")  # 0x534A4E4E
TORQUE_COMMAND_MAGIC = int.from_bytes(b"NNTC", "little")  # 0x43544E4E
TELEMETRY_MAGIC = int.from_bytes(b"NNTM", "little")  # 0x4D544E4E

# JointState.flags
STATE_IN_CONTACT = 1 << 0
STATE_WATCHDOG_TRIPPED = 1 << 1
STATE_COMMAND_REJECTED = 1 << 2
STATE_TORQUE_SATURATED = 1 << 3
STATE_FAULT = 1 << 4
STATE_BRIDGE_ERROR = 1 << 5
STATE_TORQUE_HELD = 1 << 6
STATE_WRENCH_VALID = 1 << 7

# TorqueCommand.flags
COMMAND_ENABLE = 1 << 0
COMMAND_NN_ACTIVE = 1 << 1
COMMAND_KEEP_PAIRED = 1 << 2
COMMAND_NO_DEADLINE = 1 << 3

# Check 2a: how far above the staleness reference (or, unpaired, above the
# clock) a command's sequence may be.
MAX_SEQUENCE_STEP = 1 << 20

# Follow clocking: republish the last state this often while idle.
REPUBLISH_INTERVAL_NS = 10_000_000
# The sample period T of this stand-in (a Bridge takes its own: period_ns).
SAMPLE_PERIOD_NS = 1_000_000
# While the watchdog is armed, look for commands this often (ns).
POLL_INTERVAL_NS = 100_000
# The paired controller must have been silent this many sample periods at
# least (or the watchdog periods, if more) before a foreign command makes
# the bridge look at whether its node still lives.
MIN_SILENT_PERIODS = 3
# At most one look at iceoryx2's node list per this interval (ns).
LIVENESS_CHECK_INTERVAL_NS = 100_000_000
# Rate limit of the warnings about foreign and stale commands (ns).
WARNING_INTERVAL_NS = 1_000_000_000

# --break modes: deliberate contract violations for tests/conform.rs.
BREAK_MODES = ("no-watchdog", "no-hold", "apply-nan", "no-echo", "no-pairing",
               "no-sequence-bound", "per-controller-sequences", "three-joints")

# The fixed configuration this stand-in reports, rad.
Q_RAD = (1.7174, 3.0663)

DEBUG = bool(os.environ.get("PYTHON_BRIDGE_DEBUG"))

Joints = ctypes.c_double * MAX_JOINTS
Wrench = ctypes.c_double * 6


class JointState(ctypes.Structure):
    """Plant to controller, 232 bytes, alignment 8. Slots at and above
    joint_count are 0; wrench (force N, moment N m, tool frame) only with
    STATE_WRENCH_VALID."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("sequence", ctypes.c_uint64),
        ("last_command_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("time_s", ctypes.c_double),
        ("joint_count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("q_rad", Joints),
        ("dq_rad_s", Joints),
        ("contact_force_n", ctypes.c_double),
        ("wrench", Wrench),
    ]

    @staticmethod
    def type_name():
        return "nncomp::JointState"


class TorqueCommand(ctypes.Structure):
    """Controller to plant, 104 bytes, alignment 8."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("sequence", ctypes.c_uint64),
        ("state_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("joint_count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("torque_nm", Joints),
    ]

    @staticmethod
    def type_name():
        return "nncomp::TorqueCommand"


class Telemetry(ctypes.Structure):
    """Controller to monitors, 480 bytes, alignment 8. Per-joint slots count
    up to joint_count, per-task-coordinate ones (r_p, r_pd, e_p, s) up to
    task_count."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("command_sequence", ctypes.c_uint64),
        ("state_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("time_s", ctypes.c_double),
        ("joint_count", ctypes.c_uint32),
        ("task_count", ctypes.c_uint32),
        ("r_p", Joints),
        ("r_pd", Joints),
        ("e_p", Joints),
        ("s", Joints),
        ("lambda_n", ctypes.c_double),
        ("lambda_d_n", ctypes.c_double),
        ("force_error_n", ctypes.c_double),
        ("v_nm", Joints),
        ("u_nm", Joints),
        ("nn_weight_norm", ctypes.c_double),
        ("wake_lateness_ns", ctypes.c_uint32),
        ("execution_ns", ctypes.c_uint32),
        ("phase", ctypes.c_uint32),
        ("contacts_lost", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return "nncomp::Telemetry"


# Size, alignment and field offsets from the contract's tables.
EXPECTED_LAYOUT = {
    JointState: (232, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "sequence": 8,
        "last_command_sequence": 16, "stamp_ns": 24, "time_s": 32,
        "joint_count": 40, "reserved": 44, "q_rad": 48, "dq_rad_s": 112,
        "contact_force_n": 176, "wrench": 184,
    }),
    TorqueCommand: (104, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "sequence": 8,
        "state_sequence": 16, "stamp_ns": 24, "joint_count": 32,
        "reserved": 36, "torque_nm": 40,
    }),
    Telemetry: (480, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "command_sequence": 8,
        "state_sequence": 16, "stamp_ns": 24, "time_s": 32, "joint_count": 40,
        "task_count": 44, "r_p": 48, "r_pd": 112, "e_p": 176, "s": 240,
        "lambda_n": 304, "lambda_d_n": 312, "force_error_n": 320,
        "v_nm": 328, "u_nm": 392, "nn_weight_norm": 456,
        "wake_lateness_ns": 464, "execution_ns": 468, "phase": 472,
        "contacts_lost": 476,
    }),
}


def check_layouts():
    """Refuses to start unless every structure has the contract's layout."""
    problems = []
    if sys.byteorder != "little":
        problems.append("the contract's magic numbers assume a little-endian host")
    for struct, (size, align, offsets) in EXPECTED_LAYOUT.items():
        name = struct.type_name()
        if ctypes.sizeof(struct) != size:
            problems.append(f"{name}: size {ctypes.sizeof(struct)}, contract says {size}")
        if ctypes.alignment(struct) != align:
            problems.append(
                f"{name}: alignment {ctypes.alignment(struct)}, contract says {align}")
        for field, offset in offsets.items():
            found = getattr(struct, field).offset
            if found != offset:
                problems.append(f"{name}.{field}: offset {found}, contract says {offset}")
    if problems:
        raise SystemExit("python_bridge: layout mismatch:\n  " + "\n  ".join(problems))


def service_names(instance):
    """`nncomp/<instance>/<service>` for the five services."""
    ok = (
        0 < len(instance) <= MAX_INSTANCE_LEN
        and all(c.isascii() and (c.isalnum() or c in "_-") for c in instance)
    )
    if not ok:
        raise SystemExit(
            f"python_bridge: invalid instance name {instance!r}: use 1 to "
            f"{MAX_INSTANCE_LEN} characters of A-Z a-z 0-9 _ -")
    return {
        s: f"{SERVICE_PREFIX}/{instance}/{s}"
        for s in ("joint_state", "torque_command", "telemetry", "command_ready", "state_ready")
    }


def monotonic_ns():
    """CLOCK_MONOTONIC in ns, the clock of every stamp_ns."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


# ---------------------------------------------------------------------------
# iceoryx2 ports, with exactly the settings of core/src/transport/mod.rs
# ---------------------------------------------------------------------------


def open_ports(instance):
    names = service_names(instance)
    # The process owns SIGTERM/SIGINT (see main); iceoryx2 must not install
    # its own handler.
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(f"nncomp-plant-{instance}"))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )

    def pubsub(name, payload, max_publishers, buffer_size, history):
        return (
            node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .max_publishers(max_publishers)
            .max_subscribers(16)
            .subscriber_max_buffer_size(buffer_size)
            .history_size(history)
            .enable_safe_overflow(True)
            .open_or_create()
        )

    def event(name):
        return node.service_builder(iox2.ServiceName.new(name)).event().open_or_create()

    # subscriber_max_buffer_size is 4096 on all three (room for a
    # recorder); this plant's own command subscriber asks for 16.
    state_service = pubsub(names["joint_state"], JointState, 2, 4096, 1)
    command_service = pubsub(names["torque_command"], TorqueCommand, 4, 4096, 0)
    # Not used here; opened like the Rust plant does, so that the service
    # exists with the contract's settings whoever comes first.
    telemetry_service = pubsub(names["telemetry"], Telemetry, 2, 4096, 1000)

    ports = {
        "node": node,
        "services": (state_service, command_service, telemetry_service),
        "state": state_service.publisher_builder().create(),
        "commands": command_service.subscriber_builder().buffer_size(16).create(),
        "state_ready": event(names["state_ready"]).notifier_builder().create(),
        "command_ready": event(names["command_ready"]).listener_builder().create(),
    }
    return ports


def close_ports(ports):
    """Releases the ports before the node goes."""
    for key in ("command_ready", "state_ready", "commands", "state"):
        ports.pop(key).delete()
    ports.clear()


# ---------------------------------------------------------------------------
# The plant
# ---------------------------------------------------------------------------


def log(message, name="python_bridge"):
    print(f"{name}: {message}", file=sys.stderr, flush=True)


class Bridge:
    """The plant side of the contract: pairing, validation, the watchdog
    and its hold stage, follow clocking (`run`) and free-run clocking
    (`run_free_run`). What a sample does to a robot is left to two hooks,
    so that another bridge can import this module and reuse all of it
    (examples/mujoco_bridge.py does):

    - `advance(torque)`: run one sample period with `torque` (a tuple of
      joint_count floats), or with the bridge's safe torque when `torque`
      is None. Here: nothing moves.
    - `reading()`: what the sensors read at the current sample instant, as
      (q, dq, contact_force_n, wrench or None, in_contact). It is called
      for every publication, republications included, so a bridge whose
      sensors have memory (noise, differenced velocity) reads them in
      `advance` and returns that reading here.

    `name` prefixes every log line."""

    name = "python_bridge"

    def __init__(self, ports, torque_limit_nm, watchdog_periods=3, hold_periods=20,
                 breakage=None, period_ns=SAMPLE_PERIOD_NS, clock="follow",
                 joint_count=JOINT_COUNT):
        if clock not in ("follow", "free-run"):
            raise ValueError(f"clock must be follow or free-run, not {clock!r}")
        if not 1 <= joint_count <= MAX_JOINTS:
            raise ValueError(f"joint_count must be in [1, {MAX_JOINTS}], not {joint_count!r}")
        self.ports = ports
        # The sample period T, ns, and the clocking (which decides whether
        # NO_DEADLINE disarms the watchdog).
        self.period_ns = period_ns
        self.period_s = period_ns / 1e9
        self.free_run = clock == "free-run"
        self.torque_limit_nm = torque_limit_nm
        self.breakage = breakage
        if breakage == "no-watchdog":
            watchdog_periods = 0
        if breakage == "no-hold":
            hold_periods = 0
        self.watchdog_periods = watchdog_periods
        # The robot's joints: what the states carry and the commands must
        # say (2, the five-bar's, unless a subclass has another robot).
        # --break three-joints: a plant of another robot, whose states say 3
        # joints and which refuses the five-bar's commands of 2.
        self.joint_count = 3 if breakage == "three-joints" else joint_count
        # Wall time after the last applied command at which the watchdog
        # expires, and at which the hold stage ends, ns.
        self.watchdog_ns = watchdog_periods * period_ns
        self.hold_end_ns = (watchdog_periods + hold_periods) * period_ns
        # What arms the watchdog: a command applied, no disabled command
        # since, and (follow clocking) the last applied one without
        # NO_DEADLINE.
        self.applied_once = False
        self.disarmed = False
        self.no_deadline = False
        # When the last applied command was judged (CLOCK_MONOTONIC ns).
        self.last_applied_ns = 0
        # The torque of the last command judged if it was applied, else None:
        # what the hold stage keeps.
        self.hold_torque = None
        self.tripped = False
        # The torque of the sample being published: the command's (or the
        # held one), None for the safe torque.
        self.torque = None
        self.sequence = 0  # of the last state published
        # The staleness reference: the sequence of the last command applied
        # or disabled, by any controller, since this bridge started.
        self.reference = 0
        # Highest sequence of a command processed (applied, disabled, or
        # refused for its values): what the state reports as
        # last_command_sequence, so that a refused command is answered too.
        # It never decreases.
        self.last_processed = 0
        # The flags of the next state; IN_CONTACT and WRENCH_VALID come from
        # reading() at each publication.
        self.flags = 0
        # Pairing (CONTRACT.md "Pairing"): (publisher id, node id) of the
        # paired controller, or None; when it last sent a command of any
        # verdict; the earliest time of the next look at the node list.
        self.paired = None
        self.last_paired_command_ns = 0
        self.next_liveness_check_ns = 0
        # Warnings: once per pairing for a deadline nothing guards; at most
        # once a second for foreign commands (with their count) and for a new
        # publisher's stale first command.
        self.deadline_warning_due = False
        self.foreign_unreported = 0
        self.last_foreign_warning_ns = -WARNING_INTERVAL_NS
        self.last_stale_warning_ns = -WARNING_INTERVAL_NS
        self.last_joint_count_warning_ns = -WARNING_INTERVAL_NS
        # The publisher of the last command judged.
        self.last_judged_publisher = None
        self.counts = {
            "commands_foreign": 0,
            "commands_received": 0,
            "commands_valid": 0,
            "last_sequence": 0,
            "first_sequence": 0,
            "commands_applied": 0,
            "commands_disabled": 0,
            "commands_rejected_version": 0,
            "commands_rejected_stale": 0,
            "commands_rejected_sequence": 0,
            "commands_rejected_joint_count": 0,
            "commands_rejected_nonfinite": 0,
            "commands_rejected_limit": 0,
            "pairings": 0,
            "liveness_checks": 0,
            "samples": 0,
            "states_published": 0,
            "held_cycles": 0,
            "watchdog_trips": 0,
            "safe_torque_samples": 0,
            "wait_errors": 0,
        }

    def log(self, message):
        log(message, self.name)

    def reading(self):
        """The sensors now: (q, dq, contact_force_n, wrench or None,
        in_contact). No physics here: the joints are at rest at Q_RAD, in
        contact, 0 N along the normal only (no wrench), unless a NaN torque
        was "applied" (--break apply-nan), which the state shows as
        dq = NaN."""
        nan = self.torque is not None and any(math.isnan(t) for t in self.torque)
        dq = math.nan if nan else 0.0
        return Q_RAD, (dq, dq), 0.0, None, True

    def advance(self, torque):
        """Runs one sample period with `torque` (None: the safe torque).
        A real plant writes it to its drives here; this one has none."""

    def publish(self):
        q, dq, force_n, wrench, in_contact = self.reading()
        state = JointState()
        state.magic = JOINT_STATE_MAGIC
        state.layout_version = LAYOUT_VERSION
        flags = self.flags & ~(STATE_IN_CONTACT | STATE_WRENCH_VALID)
        if in_contact:
            flags |= STATE_IN_CONTACT
        state.sequence = self.sequence
        # --break no-echo: never answers.
        state.last_command_sequence = 0 if self.breakage == "no-echo" else self.last_processed
        state.stamp_ns = monotonic_ns()
        state.time_s = self.sequence * self.period_s
        # ctypes zeroes the slots above joint_count, and the wrench unless
        # one is measured (then WRENCH_VALID).
        state.joint_count = self.joint_count
        for i, value in enumerate(q):
            state.q_rad[i] = value
        for i, value in enumerate(dq):
            state.dq_rad_s[i] = value
        state.contact_force_n = force_n
        if wrench is not None:
            flags |= STATE_WRENCH_VALID
            for i, value in enumerate(wrench):
                state.wrench[i] = value
        state.flags = flags
        self.ports["state"].send_copy(state)
        # Wakes a controller that blocks on state_ready; one that polls does
        # not need it.
        self.ports["state_ready"].notify()
        self.counts["states_published"] += 1

    def integrate(self):
        """One sample with self.torque (advance), then its state."""
        self.counts["samples"] += 1
        if self.torque is None:
            self.counts["safe_torque_samples"] += 1
        self.advance(self.torque)
        self.sequence += 1
        self.publish()

    def validate(self, cmd, now_ns):
        """The contract's order: layout, staleness, step bound, joint count,
        ENABLE, finiteness, limit (of the first joint_count slots only)."""
        if cmd.magic != TORQUE_COMMAND_MAGIC or cmd.layout_version != LAYOUT_VERSION:
            return "rejected_version"
        if cmd.sequence <= self.reference:
            return "rejected_stale"
        # Check 2a. Paired, the controller's own numbers go on from the
        # reference; unpaired, a new controller starts from CLOCK_MONOTONIC
        # ns (or from any small number above the reference). --break
        # no-pairing judges every publisher as if unpaired.
        paired = self.paired is not None and self.breakage != "no-pairing"
        base = self.reference if paired else max(now_ns, self.reference)
        if self.breakage != "no-sequence-bound" and cmd.sequence > base + MAX_SEQUENCE_STEP:
            return "rejected_sequence"
        if cmd.joint_count != self.joint_count:
            self.warn_joint_count(cmd.joint_count, now_ns)
            return "rejected_joint_count"
        if not cmd.flags & COMMAND_ENABLE:
            return "disabled"
        tau = tuple(cmd.torque_nm[:self.joint_count])
        # --break apply-nan lets NaN through (and NaN is never over a limit).
        let_nan = self.breakage == "apply-nan"
        if not all(math.isfinite(t) or (let_nan and math.isnan(t)) for t in tau):
            return "rejected_nonfinite"
        if any(abs(t) > self.torque_limit_nm for t in tau):
            return "rejected_limit"
        return "applied"

    def dispatch(self, cmd, origin, now_ns, sample=True):
        """Pairing first: a foreign command is only counted (unless the
        paired controller turns out to be gone); any other is judged, and
        with `sample` (follow clocking) its sample is run. Returns the
        verdict, None for a foreign command."""
        publisher = origin[0]
        if self.paired is not None and publisher != self.paired[0]:
            if self.breakage != "no-pairing" and not self.paired_controller_gone(now_ns):
                self.note_foreign(now_ns)
                return None
        if self.paired is not None and publisher == self.paired[0]:
            self.last_paired_command_ns = now_ns
        verdict = self.judge(cmd, origin, now_ns)
        if sample:
            # Follow clocking: one new state per command judged, whatever
            # the verdict.
            self.integrate()
        return verdict

    def judge(self, cmd, origin, now_ns):
        """Judges one command and counts it; sets the torque of the samples
        that follow (self.torque) and the flags."""
        if (self.breakage == "per-controller-sequences" and self.paired is None
                and origin[0] != self.last_judged_publisher
                and cmd.magic == TORQUE_COMMAND_MAGIC
                and cmd.layout_version == LAYOUT_VERSION):
            # --break per-controller-sequences: each sender its own sequence
            # space (the replay hazard this bridge otherwise avoids).
            self.reference = 0
            self.last_processed = 0
        c = self.counts
        c["commands_received"] += 1
        verdict = self.validate(cmd, now_ns)
        if verdict != "rejected_version":
            c["commands_valid"] += 1
            c["last_sequence"] = cmd.sequence
            if c["first_sequence"] == 0:
                c["first_sequence"] = cmd.sequence
        c["commands_" + verdict] += 1
        # Recomputed with every command; TORQUE_HELD with every sample.
        self.flags &= ~(STATE_COMMAND_REJECTED | STATE_TORQUE_SATURATED | STATE_TORQUE_HELD)
        if verdict in ("applied", "disabled"):
            self.reference = cmd.sequence
        else:
            # Refused: the safe torque for this sample; the state says so.
            self.flags |= STATE_COMMAND_REJECTED
        if verdict == "applied":
            # A real plant applies cmd.torque_nm for one sample period here.
            self.torque = tuple(cmd.torque_nm[:self.joint_count])
            self.hold_torque = self.torque
            # Feeds, arms (unless NO_DEADLINE) and clears the watchdog.
            self.applied_once = True
            self.disarmed = False
            self.no_deadline = bool(cmd.flags & COMMAND_NO_DEADLINE)
            self.last_applied_ns = now_ns
            if self.tripped:
                self.tripped = False
                self.flags &= ~STATE_WATCHDOG_TRIPPED
                self.log(f"command {cmd.sequence} applied: watchdog cleared")
            if self.paired is None:
                self.pair(origin, cmd.sequence, now_ns)
            if self.deadline_warning_due:
                if self.watchdog_ns == 0 and not self.no_deadline:
                    self.deadline_warning_due = False
                    self.log("warning: the watchdog is off but the controller has a deadline "
                             "(its commands lack NO_DEADLINE): nothing guards a controller "
                             "that stops")
                elif self.free_run and self.no_deadline:
                    self.deadline_warning_due = False
                    self.log("warning: a lockstep controller (NO_DEADLINE) on a free-run "
                             "plant: the run is not deterministic, and the watchdog stays "
                             "armed")
        else:
            # The safe torque ("disabled", or refused); nothing to hold.
            self.torque = None
            self.hold_torque = None
        if verdict == "disabled":
            # Disarms the watchdog (and ends a takeover); WATCHDOG_TRIPPED
            # stays set until a command is applied again.
            self.disarmed = True
            keep = bool(cmd.flags & COMMAND_KEEP_PAIRED)
            if keep:
                self.log(f"command {cmd.sequence} disabled (KEEP_PAIRED): safe torque, "
                         "still paired")
            else:
                # The controller signs off: the next one may pair.
                if self.paired is not None and origin[0] == self.paired[0]:
                    self.paired = None
                self.log(f"command {cmd.sequence} disabled: safe torque")
        if verdict in ("applied", "disabled", "rejected_joint_count", "rejected_nonfinite",
                       "rejected_limit"):
            # Processed: the next state answers it (last_command_sequence).
            # A stale, too-far-ahead or foreign-layout command is not
            # answered.
            self.last_processed = max(self.last_processed, cmd.sequence)
        if verdict == "rejected_stale" and origin[0] != self.last_judged_publisher:
            self.warn_stale(cmd.sequence, now_ns)
        self.last_judged_publisher = origin[0]
        return verdict

    def pair(self, origin, sequence, now_ns):
        self.paired = origin
        self.last_paired_command_ns = now_ns
        self.deadline_warning_due = True
        self.counts["pairings"] += 1
        self.log(f"paired with publisher {origin[0]:#x} (command {sequence}): "
                 "commands of other publishers are ignored")

    def note_foreign(self, now_ns):
        """Counts a foreign command; a line at most once a second."""
        self.counts["commands_foreign"] += 1
        self.foreign_unreported += 1
        if now_ns - self.last_foreign_warning_ns >= WARNING_INTERVAL_NS:
            self.log(f"warning: ignored {self.foreign_unreported} command(s) from a "
                     f"publisher other than the paired controller "
                     f"({self.counts['commands_foreign']} in all)")
            self.foreign_unreported = 0
            self.last_foreign_warning_ns = now_ns

    def warn_stale(self, sequence, now_ns):
        if now_ns - self.last_stale_warning_ns >= WARNING_INTERVAL_NS:
            self.last_stale_warning_ns = now_ns
            self.log(f"warning: a new publisher's command {sequence} is stale (at or "
                     f"below {self.reference}): number commands from CLOCK_MONOTONIC ns")

    def warn_joint_count(self, joint_count, now_ns):
        if now_ns - self.last_joint_count_warning_ns >= WARNING_INTERVAL_NS:
            self.last_joint_count_warning_ns = now_ns
            self.log(f"warning: refused a command for {joint_count} joints: this bridge "
                     f"has {self.joint_count}")

    def paired_controller_gone(self, now_ns):
        """A foreign command came: unpairs if the paired controller has been
        silent for more than max(W, 3) periods and its node is no longer
        alive. The node list is read at most once per
        LIVENESS_CHECK_INTERVAL_NS, so that no foreign traffic can slow the
        clock."""
        silent_ns = max(self.watchdog_periods, MIN_SILENT_PERIODS) * self.period_ns
        if now_ns - self.last_paired_command_ns <= silent_ns:
            return False
        if now_ns < self.next_liveness_check_ns:
            return False
        self.next_liveness_check_ns = now_ns + LIVENESS_CHECK_INTERVAL_NS
        self.counts["liveness_checks"] += 1
        if self.node_alive(self.paired[1]):
            return False
        self.log("the paired controller's node is gone: unpaired, the next controller may pair")
        self.paired = None
        return True

    def node_alive(self, node_id):
        """Whether iceoryx2 lists the node `node_id` (an int, from
        sample.header.node_id.value) as alive. Reads the file system."""
        node = self.ports["node"]
        try:
            states = iox2.Node.list(iox2.ServiceType.Ipc, node.config)
        except iox2.NodeListFailure as e:
            # Cannot tell: stay paired rather than let another controller in.
            self.log(f"the node list could not be read ({e!r}): still paired")
            return True
        # An entry is NodeState.Alive/Dead/Inaccessible/Undefined; its [0]
        # is the node's view, whose id is its UniqueNodeId.
        alive = any(isinstance(s, iox2.NodeState.Alive) and s[0].id.value == node_id
                    for s in states)
        if any(isinstance(s, iox2.NodeState.Dead) for s in states):
            # As nncomp-plant does: what dead nodes left behind goes now
            # (only when there are some: it costs as much as the list).
            node.try_cleanup_dead_nodes()
        return alive

    def watchdog_armed(self):
        # A free-run plant keeps its own clock, so NO_DEADLINE does not
        # disarm it.
        return (self.watchdog_ns > 0 and self.applied_once and not self.disarmed
                and (self.free_run or not self.no_deadline))

    def watchdog_expired(self, now_ns):
        """Armed, and no command applied for more than the watchdog time."""
        return self.watchdog_armed() and now_ns - self.last_applied_ns > self.watchdog_ns

    def silence_sample(self, now_ns):
        """One sample of the bridge's own clock after the watchdog expired:
        the hold stage's (the last applied torque, TORQUE_HELD) while the
        last command judged was applied and the watchdog time plus the hold
        stage has not passed in wall time; else the safe torque, tripping
        the watchdog on the first such sample."""
        if not self.tripped:
            if (self.hold_torque is not None
                    and now_ns - self.last_applied_ns <= self.hold_end_ns):
                if not self.flags & STATE_TORQUE_HELD:
                    self.log("no command within the watchdog time: holding the last torque")
                # A real plant applies self.hold_torque again here.
                self.torque = self.hold_torque
                self.flags |= STATE_TORQUE_HELD
                self.counts["held_cycles"] += 1
                self.integrate()
                return
            self.trip(now_ns)
        # A real plant applies its safe torque here.
        self.torque = None
        self.flags &= ~STATE_TORQUE_HELD
        self.integrate()

    def trip(self, now_ns):
        self.tripped = True
        self.flags |= STATE_WATCHDOG_TRIPPED
        self.counts["watchdog_trips"] += 1
        silent_ms = (now_ns - self.last_applied_ns) / 1e6
        self.log(f"no command applied for {silent_ms:.1f} ms: watchdog tripped, safe torque, "
                 "own clock")

    def poll_for_command(self, until_ns):
        """Polls the subscriber until a command waits or until_ns: 100 us
        sleeps (time.sleep is clock_nanosleep on CLOCK_MONOTONIC), the last
        one ending at until_ns. Keeps the watchdog deadline to a fraction of
        a period, which an iceoryx2 timed wait would not."""
        while True:
            if self.ports["commands"].has_samples():
                return
            now = monotonic_ns()
            if now >= until_ns:
                return
            time.sleep(min(POLL_INTERVAL_NS, until_ns - now) / 1e9)

    def receive(self):
        sample = self.ports["commands"].receive()
        if sample is None:
            return None
        cmd = TorqueCommand()
        ctypes.memmove(ctypes.byref(cmd), sample.payload_ptr, ctypes.sizeof(cmd))
        # Who sent it: iceoryx2's sample header names the publisher (the
        # pairing's key) and its node (for the liveness check). Both are
        # properties; .value is the id as an int.
        header = sample.header
        origin = (header.publisher_id.value, header.node_id.value)
        # Give the sample back at once: a subscriber may hold only a few.
        sample.delete()
        return cmd, origin

    def wait_for_command(self, timeout_ns):
        # iceoryx2 0.10 implements the timeout with SO_RCVTIMEO, which has
        # microsecond resolution (and the kernel rounds it up to a scheduler
        # tick): a timeout under 1 us becomes 0, which means "no timeout" and
        # blocks until the next notification. Never pass less than 1 us.
        timeout = iox2.Duration.from_nanos(max(timeout_ns, 1_000))
        try:
            self.ports["command_ready"].timed_wait(timeout)
        except iox2.ListenerWaitError as e:
            # A signal interrupts the wait (EINTR); the caller checks its stop
            # flag. Anything else is worth a line.
            self.counts["wait_errors"] += 1
            if DEBUG:
                self.log(f"timed_wait: {e!r}")

    def run(self, max_commands, stop, deadline_ns):
        self.publish()
        self.log(f"ready, pid {os.getpid()}")
        last_publish_ns = monotonic_ns()
        own_clock = False
        next_tick_ns = 0
        while not stop["now"]:
            if max_commands and self.counts["commands_received"] >= max_commands:
                break
            got = self.receive()
            if got is not None:
                cmd, origin = got
                if self.dispatch(cmd, origin, monotonic_ns()) is not None:
                    last_publish_ns = monotonic_ns()
            now = monotonic_ns()
            if deadline_ns and now >= deadline_ns:
                self.log("--timeout reached")
                break
            if self.watchdog_expired(now):
                # Take over the clock: one sample at once, then one per
                # period on absolute deadlines (held, then safe), until a
                # newer valid command comes. Checked after every command
                # too, so that no stream of foreign or refused commands
                # can hold the clock up.
                if not own_clock:
                    own_clock = True
                    next_tick_ns = now
                if now >= next_tick_ns:
                    self.silence_sample(now)
                    last_publish_ns = now
                    next_tick_ns = next_tick_after(next_tick_ns, now, self.period_ns)
                if got is None:
                    self.poll_for_command(next_tick_ns)
                continue
            own_clock = False
            if got is not None:
                # Drain the commands waiting before anything else.
                continue
            if now - last_publish_ns >= REPUBLISH_INTERVAL_NS:
                self.publish()
                last_publish_ns = now
            until_republish = REPUBLISH_INTERVAL_NS - (now - last_publish_ns)
            if self.watchdog_armed():
                # A deadline is at stake: poll until the watchdog could
                # expire or a republication is due.
                watchdog_at = self.last_applied_ns + self.watchdog_ns + 1
                self.poll_for_command(min(watchdog_at, now + until_republish))
            else:
                # Block on the controller's wake-up, but never past the next
                # republication: a command that came without a notification
                # is still picked up within a few ms.
                self.wait_for_command(max(1, min(1_000_000, until_republish)))

    def run_free_run(self, max_commands, stop, deadline_ns):
        """Free-run clocking (CONTRACT.md "Plant, free-run clocking"): the
        bridge's own clock, one sample per period on absolute
        CLOCK_MONOTONIC deadlines (whole missed periods skipped). At each
        tick it judges every command received since the last one, oldest
        first, then runs the sample with the torque of the last verdict
        (the safe torque before the first command), or the watchdog's
        (hold stage, then the safe torque), and publishes its state, which
        answers the commands judged at that tick. command_ready is not
        waited on."""
        self.publish()
        self.log(f"ready, pid {os.getpid()} (free-run clocking)")
        next_tick_ns = monotonic_ns() + self.period_ns
        while not stop["now"]:
            if max_commands and self.counts["commands_received"] >= max_commands:
                break
            now = monotonic_ns()
            if deadline_ns and now >= deadline_ns:
                self.log("--timeout reached")
                break
            if now < next_tick_ns:
                # time.sleep is clock_nanosleep on CLOCK_MONOTONIC; a signal
                # ends it early, and the loop sleeps again to the same tick.
                time.sleep((next_tick_ns - now) / 1e9)
                continue
            while True:
                got = self.receive()
                if got is None:
                    break
                self.dispatch(got[0], got[1], now, sample=False)
            if self.watchdog_expired(now):
                self.silence_sample(now)
            else:
                self.integrate()
            next_tick_ns = next_tick_after(next_tick_ns, monotonic_ns(), self.period_ns)


def next_tick_after(tick_ns, now_ns, period_ns):
    """The tick after `tick_ns`; if that one has passed by `now_ns`, the
    first one of the same grid after now (missed periods are skipped, not
    caught up)."""
    tick_ns += period_ns
    if tick_ns <= now_ns:
        tick_ns = now_ns + period_ns - (now_ns - tick_ns) % period_ns
    return tick_ns


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", required=True, help="services are nncomp/<instance>/...")
    parser.add_argument("--commands", type=int, default=0,
                        help="stop after this many commands received (0: no limit)")
    parser.add_argument("--timeout", type=float, default=0.0,
                        help="stop after this many seconds (0: no limit)")
    parser.add_argument("--torque-limit", type=float, default=50.0,
                        help="|tau_i| accepted, N m (default 50, nncomp-plant's; inf: no limit)")
    parser.add_argument("--watchdog-periods", type=int, default=3,
                        help="sample periods without an applied command before the watchdog "
                        "expires (default 3; 0: off)")
    parser.add_argument("--hold-periods", type=int, default=20,
                        help="sample periods after the watchdog time during which the last "
                        "applied torque is held (TORQUE_HELD) before the safe torque "
                        "(default 20; 0: off)")
    parser.add_argument("--break", dest="breakage", choices=BREAK_MODES, default=None,
                        help="TEST ONLY: break the contract on purpose, for the tests of "
                        "`nncomp conform` (see the module docstring)")
    args = parser.parse_args()
    if args.watchdog_periods < 0:
        parser.error("--watchdog-periods must be >= 0")
    if args.hold_periods < 0:
        parser.error("--hold-periods must be >= 0")
    if math.isnan(args.torque_limit) or args.torque_limit <= 0:
        parser.error("--torque-limit must be > 0")

    check_layouts()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)

    stop = {"now": False}

    def on_signal(signum, _frame):
        stop["now"] = True

    # Installed before the node exists; the node is built with iceoryx2's
    # signal handling disabled, so these stay the only handlers.
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    deadline_ns = monotonic_ns() + int(args.timeout * 1e9) if args.timeout > 0 else 0
    ports = open_ports(args.instance)
    bridge = Bridge(ports, args.torque_limit, args.watchdog_periods, args.hold_periods,
                    args.breakage)
    if args.breakage:
        log(f"--break {args.breakage}: this bridge breaks the contract on purpose")
    try:
        bridge.run(args.commands, stop, deadline_ns)
    finally:
        close_ports(ports)
    print(json.dumps(bridge.counts), flush=True)


if __name__ == "__main__":
    main()
