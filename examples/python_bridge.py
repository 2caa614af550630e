#!/usr/bin/env python3
"""A trivial plant written only from docs/CONTRACT.md, in Python.

It stands where `nncomp-plant` (or a bridge to real hardware) stands: it
publishes `nncomp::JointState` on `nncomp/<instance>/joint_state` and reads
`nncomp::TorqueCommand` from `nncomp/<instance>/torque_command`, using the
official iceoryx2 0.10.0 Python bindings (`pip install iceoryx2==0.10.0`).

There is no physics. The joints stay at q = (1.7174, 3.0663) rad (about the
default start on the wall) with dq = 0 and a contact force of 0 N. The
clocking is the contract's "follow" clocking: every command received gives
exactly one new state, `sequence` + 1, `time_s` = `sequence` * 0.001, and
`last_command_sequence` = the highest sequence of the commands processed
(applied, disabled, or refused for their values, i.e. non-finite or over the
limit, which sets COMMAND_REJECTED), so that every such command is answered;
stale and wrong-layout commands leave it unchanged. Staleness is judged
against the last command applied or disabled. While no command arrives, the
last state is republished every 10 ms.

Each command goes through the contract's checks in the contract's order
(layout, staleness, ENABLE, finiteness, limit). The torque itself is not
applied anywhere, so by default there is no torque limit (--torque-limit sets
one): with the joints frozen, the controller's integral action winds the
torque up past nncomp-plant's 50 N m within about 120 commands. A real bridge
writes the torque to its drives where `handle` says so, keeps a limit, and
also needs the watchdog described in the contract, which this stand-in leaves
out.

Stops after --commands N commands received (0: no limit), on SIGTERM or
SIGINT, or after --timeout seconds, then prints one JSON line on stdout:

    {"commands_received": .., "commands_valid": .., "last_sequence": .., ...}

`commands_valid` counts commands whose magic and layout version are right
(disabled ones included); `first_sequence` and `last_sequence` are the
`sequence` of the first and the last such command (0 if none). A controller
numbers its commands from its start time on CLOCK_MONOTONIC in ns, one apart,
so `last_sequence - first_sequence + 1` is the number of commands it sent.
The other keys count each verdict (`commands_applied`, `commands_disabled`,
`commands_rejected_*`), the states published, and the waits a signal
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

LAYOUT_VERSION = 1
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

# TorqueCommand.flags
COMMAND_ENABLE = 1 << 0
COMMAND_NN_ACTIVE = 1 << 1

# Follow clocking: republish the last state this often while idle.
REPUBLISH_INTERVAL_NS = 10_000_000
SAMPLE_PERIOD_S = 0.001

# The fixed configuration this stand-in reports, rad.
Q_RAD = (1.7174, 3.0663)

DEBUG = bool(os.environ.get("PYTHON_BRIDGE_DEBUG"))

F64x2 = ctypes.c_double * 2


class JointState(ctypes.Structure):
    """Plant to controller, 80 bytes, alignment 8."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("sequence", ctypes.c_uint64),
        ("last_command_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("time_s", ctypes.c_double),
        ("q_rad", F64x2),
        ("dq_rad_s", F64x2),
        ("contact_force_n", ctypes.c_double),
    ]

    @staticmethod
    def type_name():
        return "nncomp::JointState"


class TorqueCommand(ctypes.Structure):
    """Controller to plant, 48 bytes, alignment 8."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("sequence", ctypes.c_uint64),
        ("state_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("torque_nm", F64x2),
    ]

    @staticmethod
    def type_name():
        return "nncomp::TorqueCommand"


class Telemetry(ctypes.Structure):
    """Controller to monitors, 144 bytes, alignment 8."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("layout_version", ctypes.c_uint16),
        ("flags", ctypes.c_uint16),
        ("command_sequence", ctypes.c_uint64),
        ("state_sequence", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("time_s", ctypes.c_double),
        ("r_p_m", ctypes.c_double),
        ("r_pd_m", ctypes.c_double),
        ("lambda_n", ctypes.c_double),
        ("lambda_d_n", ctypes.c_double),
        ("e_p_m", ctypes.c_double),
        ("force_error_n", ctypes.c_double),
        ("s_m_s", ctypes.c_double),
        ("v_nm", F64x2),
        ("u_nm", F64x2),
        ("nn_weight_norm", ctypes.c_double),
        ("wake_lateness_ns", ctypes.c_uint32),
        ("execution_ns", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return "nncomp::Telemetry"


# Size, alignment and field offsets from the contract's tables.
EXPECTED_LAYOUT = {
    JointState: (80, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "sequence": 8,
        "last_command_sequence": 16, "stamp_ns": 24, "time_s": 32,
        "q_rad": 40, "dq_rad_s": 56, "contact_force_n": 72,
    }),
    TorqueCommand: (48, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "sequence": 8,
        "state_sequence": 16, "stamp_ns": 24, "torque_nm": 32,
    }),
    Telemetry: (144, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "command_sequence": 8,
        "state_sequence": 16, "stamp_ns": 24, "time_s": 32, "r_p_m": 40,
        "r_pd_m": 48, "lambda_n": 56, "lambda_d_n": 64, "e_p_m": 72,
        "force_error_n": 80, "s_m_s": 88, "v_nm": 96, "u_nm": 112,
        "nn_weight_norm": 128, "wake_lateness_ns": 136, "execution_ns": 140,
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
# iceoryx2 ports, with exactly the settings of src/transport/mod.rs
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

    state_service = pubsub(names["joint_state"], JointState, 2, 4, 1)
    command_service = pubsub(names["torque_command"], TorqueCommand, 4, 16, 0)
    # Not used here; opened like the Rust plant does, so that the service
    # exists with the contract's settings whoever comes first.
    telemetry_service = pubsub(names["telemetry"], Telemetry, 2, 1000, 0)

    ports = {
        "node": node,
        "services": (state_service, command_service, telemetry_service),
        "state": state_service.publisher_builder().create(),
        "commands": command_service.subscriber_builder().create(),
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


class Bridge:
    def __init__(self, ports, torque_limit_nm):
        self.ports = ports
        self.torque_limit_nm = torque_limit_nm
        self.sequence = 0  # of the last state published
        # Sequence of the last command applied or disabled: the staleness
        # reference.
        self.last_applied = 0
        # Highest sequence of a command processed (applied, disabled, or
        # refused for its values): what the state reports as
        # last_command_sequence, so that a refused command is answered too.
        self.last_processed = 0
        self.flags = STATE_IN_CONTACT
        self.counts = {
            "commands_received": 0,
            "commands_valid": 0,
            "last_sequence": 0,
            "first_sequence": 0,
            "commands_applied": 0,
            "commands_disabled": 0,
            "commands_rejected_version": 0,
            "commands_rejected_stale": 0,
            "commands_rejected_nonfinite": 0,
            "commands_rejected_limit": 0,
            "states_published": 0,
            "wait_errors": 0,
        }

    def publish(self):
        state = JointState()
        state.magic = JOINT_STATE_MAGIC
        state.layout_version = LAYOUT_VERSION
        state.flags = self.flags
        state.sequence = self.sequence
        state.last_command_sequence = self.last_processed
        state.stamp_ns = monotonic_ns()
        state.time_s = self.sequence * SAMPLE_PERIOD_S
        state.q_rad[0], state.q_rad[1] = Q_RAD
        state.dq_rad_s[0], state.dq_rad_s[1] = 0.0, 0.0
        state.contact_force_n = 0.0
        self.ports["state"].send_copy(state)
        # Wakes a controller that blocks on state_ready; one that polls does
        # not need it.
        self.ports["state_ready"].notify()
        self.counts["states_published"] += 1

    def validate(self, cmd):
        """The contract's order: layout, staleness, ENABLE, finiteness, limit."""
        if cmd.magic != TORQUE_COMMAND_MAGIC or cmd.layout_version != LAYOUT_VERSION:
            return "rejected_version"
        if cmd.sequence <= self.last_applied:
            return "rejected_stale"
        if not cmd.flags & COMMAND_ENABLE:
            return "disabled"
        tau = (cmd.torque_nm[0], cmd.torque_nm[1])
        if not all(math.isfinite(t) for t in tau):
            return "rejected_nonfinite"
        if any(abs(t) > self.torque_limit_nm for t in tau):
            return "rejected_limit"
        return "applied"

    def handle(self, cmd):
        c = self.counts
        c["commands_received"] += 1
        verdict = self.validate(cmd)
        if verdict != "rejected_version":
            c["commands_valid"] += 1
            c["last_sequence"] = cmd.sequence
            if c["first_sequence"] == 0:
                c["first_sequence"] = cmd.sequence
        c["commands_" + verdict] += 1
        self.flags &= ~(STATE_COMMAND_REJECTED | STATE_TORQUE_SATURATED)
        if verdict == "disabled":
            # The controller sends one of these when it stops.
            print(f"python_bridge: command {cmd.sequence} disabled: safe torque",
                  file=sys.stderr, flush=True)
        if verdict in ("applied", "disabled"):
            # A real plant applies cmd.torque_nm ("applied") or its safe
            # torque ("disabled") for one sample period here.
            self.last_applied = cmd.sequence
        else:
            # Refused: the safe torque for this sample; the state says so.
            self.flags |= STATE_COMMAND_REJECTED
        if verdict in ("applied", "disabled", "rejected_nonfinite", "rejected_limit"):
            # Processed: the next state answers it (last_command_sequence).
            # A stale or foreign-layout command is not answered.
            self.last_processed = max(self.last_processed, cmd.sequence)
        # Follow clocking: one new state per command received, whatever the
        # verdict.
        self.sequence += 1
        self.publish()

    def receive(self):
        sample = self.ports["commands"].receive()
        if sample is None:
            return None
        cmd = TorqueCommand()
        ctypes.memmove(ctypes.byref(cmd), sample.payload_ptr, ctypes.sizeof(cmd))
        # Give the sample back at once: a subscriber may hold only a few.
        sample.delete()
        return cmd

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
                print(f"python_bridge: timed_wait: {e!r}", file=sys.stderr, flush=True)

    def run(self, max_commands, stop, deadline_ns):
        self.publish()
        print(f"python_bridge: ready, pid {os.getpid()}", file=sys.stderr, flush=True)
        last_publish_ns = monotonic_ns()
        while not stop["now"]:
            if max_commands and self.counts["commands_received"] >= max_commands:
                break
            cmd = self.receive()
            if cmd is not None:
                self.handle(cmd)
                last_publish_ns = monotonic_ns()
                continue
            now = monotonic_ns()
            if deadline_ns and now >= deadline_ns:
                print("python_bridge: --timeout reached", file=sys.stderr, flush=True)
                break
            if now - last_publish_ns >= REPUBLISH_INTERVAL_NS:
                self.publish()
                last_publish_ns = now
            # Block on the controller's wake-up, but never past the next
            # republication: a command that came without a notification is
            # still picked up within a few ms.
            until_republish = REPUBLISH_INTERVAL_NS - (now - last_publish_ns)
            self.wait_for_command(max(1, min(1_000_000, until_republish)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", required=True, help="services are nncomp/<instance>/...")
    parser.add_argument("--commands", type=int, default=0,
                        help="stop after this many commands received (0: no limit)")
    parser.add_argument("--timeout", type=float, default=0.0,
                        help="stop after this many seconds (0: no limit)")
    parser.add_argument("--torque-limit", type=float, default=math.inf,
                        help="|tau_i| accepted, N m (default: no limit, since this stand-in "
                        "drives nothing; nncomp-plant's default is 50)")
    args = parser.parse_args()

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
    bridge = Bridge(ports, args.torque_limit)
    try:
        bridge.run(args.commands, stop, deadline_ns)
    finally:
        close_ports(ports)
    print(json.dumps(bridge.counts), flush=True)


if __name__ == "__main__":
    main()
