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
applied anywhere. The torque limit is 50 N m by default, like nncomp-plant's
(--torque-limit; `inf` turns it off): with the joints frozen, the
controller's integral action winds the torque up past 50 N m within about
120 commands, and from then on they are refused. A real bridge writes the
torque to its drives where `handle` says so.

The contract's watchdog (--watchdog-periods, default 3; 0 turns it off)
arms with the first applied command and disarms on a disabled one. When no
command has been applied for that many sample periods of wall time, it trips:
WATCHDOG_TRIPPED is set, the safe torque applies (here: nothing to apply),
and the bridge takes over the clock as a follow-clocked plant does, one
sample per sample period on absolute CLOCK_MONOTONIC deadlines (missed
periods skipped), until a newer valid command comes: an applied one clears
the flag, a disabled one ends the takeover and leaves the flag set. While it
is armed, the bridge polls for commands in 100 us sleeps instead of blocking
on command_ready (a timed wait of 1 ms takes 4-12 ms on these machines).

--break MODE deliberately breaks the contract, for the tests of
`nncomp conform` only (tests/conform.rs); never use it with a controller that
drives anything:

- `no-watchdog`: no watchdog, whatever --watchdog-periods says;
- `apply-nan`: a NaN torque is accepted and "applied" instead of refused (no
  COMMAND_REJECTED); to make that visible, the state of the sample it
  produced reports dq = NaN;
- `no-echo`: last_command_sequence stays 0, so no command is ever answered.
- `no-pairing`: every publisher's commands are judged, as before pairing.

It pairs with one controller (CONTRACT.md "Pairing"): the publisher of the
last applied command; other publishers' commands are ignored and counted
(`commands_foreign`). It releases the pairing on a disabled command and,
more simply than nncomp-plant's runtime (which asks iceoryx2 whether the
paired node is alive), when the watchdog trips. It has no hold stage (the
safe torque comes at the watchdog time; run `nncomp conform` against it with
`--hold-periods 0`).

Stops after --commands N commands received (0: no limit), on SIGTERM or
SIGINT, or after --timeout seconds, then prints one JSON line on stdout:

    {"commands_received": .., "commands_valid": .., "last_sequence": .., ...}

`commands_valid` counts commands whose magic and layout version are right
(disabled ones included); `first_sequence` and `last_sequence` are the
`sequence` of the first and the last such command (0 if none). A controller
numbers its commands from its start time on CLOCK_MONOTONIC in ns, one apart,
so `last_sequence - first_sequence + 1` is the number of commands it sent.
The other keys count each verdict (`commands_applied`, `commands_disabled`,
`commands_rejected_*`), the states published, the watchdog's trips and
safe-torque samples (`watchdog_trips`, `safe_torque_samples`), and the waits
a signal interrupted (`wait_errors`). Diagnostics go to stderr; once its
services are open and its first state is published, it prints a line
starting with "python_bridge: ready" there (start the controller after that
line: a lockstep controller waits only 2 s for the first state).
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

LAYOUT_VERSION = 2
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
SAMPLE_PERIOD_NS = 1_000_000
# While the watchdog is armed, look for commands this often (ns).
POLL_INTERVAL_NS = 100_000

# --break modes: deliberate contract violations for tests/conform.rs.
BREAK_MODES = ("no-watchdog", "apply-nan", "no-echo", "no-pairing")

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
    """Controller to monitors, 152 bytes, alignment 8."""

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
        ("phase", ctypes.c_uint32),
        ("contacts_lost", ctypes.c_uint32),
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
    Telemetry: (152, 8, {
        "magic": 0, "layout_version": 4, "flags": 6, "command_sequence": 8,
        "state_sequence": 16, "stamp_ns": 24, "time_s": 32, "r_p_m": 40,
        "r_pd_m": 48, "lambda_n": 56, "lambda_d_n": 64, "e_p_m": 72,
        "force_error_n": 80, "s_m_s": 88, "v_nm": 96, "u_nm": 112,
        "nn_weight_norm": 128, "wake_lateness_ns": 136, "execution_ns": 140,
        "phase": 144, "contacts_lost": 148,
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


class Bridge:
    def __init__(self, ports, torque_limit_nm, watchdog_periods=3, breakage=None):
        self.ports = ports
        self.torque_limit_nm = torque_limit_nm
        self.breakage = breakage
        if breakage == "no-watchdog":
            watchdog_periods = 0
        self.watchdog_ns = watchdog_periods * SAMPLE_PERIOD_NS
        # Armed by an applied command, disarmed by a disabled one.
        self.armed = False
        self.last_applied_ns = 0
        self.tripped = False
        # The torque of the sample being published: the command's if it was
        # applied, None for the safe torque.
        self.torque = None
        self.sequence = 0  # of the last state published
        # Sequence of the last command applied or disabled: the staleness
        # reference.
        self.last_applied = 0
        # Highest sequence of a command processed (applied, disabled, or
        # refused for its values): what the state reports as
        # last_command_sequence, so that a refused command is answered too.
        self.last_processed = 0
        self.flags = STATE_IN_CONTACT
        # Pairing (CONTRACT.md "Pairing"): the publisher id of the controller
        # whose command was applied last; others are ignored while set.
        self.paired = None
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
            "commands_rejected_nonfinite": 0,
            "commands_rejected_limit": 0,
            "states_published": 0,
            "watchdog_trips": 0,
            "safe_torque_samples": 0,
            "wait_errors": 0,
        }

    def publish(self):
        state = JointState()
        state.magic = JOINT_STATE_MAGIC
        state.layout_version = LAYOUT_VERSION
        state.flags = self.flags
        state.sequence = self.sequence
        # --break no-echo: never answers.
        state.last_command_sequence = 0 if self.breakage == "no-echo" else self.last_processed
        state.stamp_ns = monotonic_ns()
        state.time_s = self.sequence * SAMPLE_PERIOD_S
        state.q_rad[0], state.q_rad[1] = Q_RAD
        # No physics: the joints are at rest, unless a NaN torque was
        # "applied" (--break apply-nan), which the state shows as dq = NaN.
        nan = self.torque is not None and any(math.isnan(t) for t in self.torque)
        dq = math.nan if nan else 0.0
        state.dq_rad_s[0], state.dq_rad_s[1] = dq, dq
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
        # --break apply-nan lets NaN through (and NaN is never over a limit).
        let_nan = self.breakage == "apply-nan"
        if not all(math.isfinite(t) or (let_nan and math.isnan(t)) for t in tau):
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
        if verdict == "applied":
            self.torque = (cmd.torque_nm[0], cmd.torque_nm[1])
            # Feeds, arms and clears the watchdog.
            self.armed = True
            self.last_applied_ns = monotonic_ns()
            if self.tripped:
                self.tripped = False
                self.flags &= ~STATE_WATCHDOG_TRIPPED
                print(f"python_bridge: command {cmd.sequence} applied: watchdog cleared",
                      file=sys.stderr, flush=True)
        else:
            self.torque = None
            c["safe_torque_samples"] += 1
        if verdict == "disabled":
            # Disarms the watchdog (and ends a takeover); WATCHDOG_TRIPPED
            # stays set until a command is applied again.
            self.armed = False
        if verdict in ("applied", "disabled", "rejected_nonfinite", "rejected_limit"):
            # Processed: the next state answers it (last_command_sequence).
            # A stale or foreign-layout command is not answered.
            self.last_processed = max(self.last_processed, cmd.sequence)
        # Follow clocking: one new state per command received, whatever the
        # verdict.
        self.sequence += 1
        self.publish()
        return verdict

    def watchdog_expired(self, now_ns):
        """Armed, and no command applied for more than the watchdog time."""
        return (self.watchdog_ns > 0 and self.armed
                and now_ns - self.last_applied_ns > self.watchdog_ns)

    def trip(self):
        # Simpler than nncomp-plant's runtime, which asks iceoryx2 whether
        # the paired node is alive: a controller silent past the watchdog
        # time is released, so that a restarted one can pair.
        self.paired = None
        self.tripped = True
        self.flags |= STATE_WATCHDOG_TRIPPED
        self.counts["watchdog_trips"] += 1
        print("python_bridge: no command within the watchdog time: safe torque, own clock",
              file=sys.stderr, flush=True)

    def safe_sample(self):
        """One sample of the plant's own clock with the safe torque."""
        self.torque = None
        self.counts["safe_torque_samples"] += 1
        self.sequence += 1
        self.publish()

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
        # Who sent it: iceoryx2's sample header names the publisher.
        origin = sample.header.publisher_id.value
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
                print(f"python_bridge: timed_wait: {e!r}", file=sys.stderr, flush=True)

    def run(self, max_commands, stop, deadline_ns):
        self.publish()
        print(f"python_bridge: ready, pid {os.getpid()}", file=sys.stderr, flush=True)
        last_publish_ns = monotonic_ns()
        next_tick_ns = 0
        while not stop["now"]:
            if max_commands and self.counts["commands_received"] >= max_commands:
                break
            got = self.receive()
            if got is not None:
                cmd, origin = got
                if (self.breakage != "no-pairing" and self.paired is not None
                        and origin != self.paired):
                    # Another controller's command while paired: ignored
                    # entirely (no sample, no answer), only counted.
                    self.counts["commands_foreign"] += 1
                    continue
                verdict = self.handle(cmd)
                if verdict == "applied":
                    self.paired = origin
                elif verdict == "disabled":
                    self.paired = None
                last_publish_ns = monotonic_ns()
                continue
            now = monotonic_ns()
            if deadline_ns and now >= deadline_ns:
                print("python_bridge: --timeout reached", file=sys.stderr, flush=True)
                break
            if self.watchdog_expired(now):
                # Take over the clock: one safe-torque sample at once, then
                # one per period on absolute deadlines, until a newer valid
                # command comes.
                if not self.tripped:
                    self.trip()
                    next_tick_ns = now
                if now >= next_tick_ns:
                    self.safe_sample()
                    last_publish_ns = now
                    next_tick_ns += SAMPLE_PERIOD_NS
                    if next_tick_ns <= now:
                        # Missed whole periods are skipped, not caught up.
                        next_tick_ns = now + SAMPLE_PERIOD_NS - (now - next_tick_ns) % SAMPLE_PERIOD_NS
                self.poll_for_command(next_tick_ns)
                continue
            if now - last_publish_ns >= REPUBLISH_INTERVAL_NS:
                self.publish()
                last_publish_ns = now
            until_republish = REPUBLISH_INTERVAL_NS - (now - last_publish_ns)
            if self.watchdog_ns > 0 and self.armed:
                # A deadline is at stake: poll until the watchdog could
                # trip or a republication is due.
                watchdog_at = self.last_applied_ns + self.watchdog_ns + 1
                self.poll_for_command(min(watchdog_at, now + until_republish))
            else:
                # Block on the controller's wake-up, but never past the next
                # republication: a command that came without a notification
                # is still picked up within a few ms.
                self.wait_for_command(max(1, min(1_000_000, until_republish)))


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
                        "trips (default 3; 0: off)")
    parser.add_argument("--break", dest="breakage", choices=BREAK_MODES, default=None,
                        help="TEST ONLY: break the contract on purpose, for the tests of "
                        "`nncomp conform` (see the module docstring)")
    args = parser.parse_args()
    if args.watchdog_periods < 0:
        parser.error("--watchdog-periods must be >= 0")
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
    bridge = Bridge(ports, args.torque_limit, args.watchdog_periods, args.breakage)
    if args.breakage:
        print(f"python_bridge: --break {args.breakage}: this bridge breaks the contract on purpose",
              file=sys.stderr, flush=True)
    try:
        bridge.run(args.commands, stop, deadline_ns)
    finally:
        close_ports(ports)
    print(json.dumps(bridge.counts), flush=True)


if __name__ == "__main__":
    main()
