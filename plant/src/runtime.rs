//! The plant-side runtime: everything that keeps the robot safe, written
//! once for every [`Bridge`] (docs/CONTRACT.md, "Timing rules").
//!
//! Per sample the runtime drains the commands, judges each one
//! ([`validate`]: layout, sequence, enable, finiteness, limit), counts it,
//! runs the watchdog, chooses the torque (the command's or the safe torque),
//! hands it to [`Bridge::write`], takes the new state from [`Bridge::read`]
//! and publishes it with its flags. Nothing here knows whether the bridge is
//! a simulation.
//!
//! Clockings:
//!
//! - **follow** (default): one sample per command received, so the
//!   controller's clock is the only clock. While no command arrives the
//!   plant stands still and republishes its state every
//!   [`REPUBLISH_INTERVAL_NS`]; when the watchdog is on and no command has
//!   arrived for `watchdog_periods` sample periods of wall time, the runtime
//!   takes over the clock and runs samples with the safe torque until
//!   commands resume.
//! - **free-run**: the runtime keeps its own clock at the sample period on
//!   absolute deadlines and writes the newest valid command, as hardware
//!   with its own bus clock does; the watchdog applies the safe torque when
//!   commands stop.
//!
//! Bridge faults ([`Fault`]): a transient one costs one sample of safe
//! torque (counted in `bridge_transient_faults`, flagged `BRIDGE_ERROR`); a
//! failed read is followed at once by one more sample with the safe torque,
//! so that every command is still answered by a state that was really
//! measured. A fatal one, a non-finite reading, or [`MAX_TRANSIENT_IN_ROW`]
//! transient ones in a row publish the last good state with `FAULT` and stop.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use nncomp_core::rt::clock::{monotonic_ns, poll_until, Clock, MonotonicClock, SPIN_NS};
use nncomp_core::rt::deadline::next_deadline_after;
use nncomp_core::transport::{Origin, PlantPorts, TransportError};
use nncomp_core::wire::{
    command_flags, state_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
    MAX_SEQUENCE_STEP,
};

use crate::bridge::{Bridge, BridgeError, Fault, Measured, MAX_TRANSIENT_IN_ROW};
use crate::settings::{Clocking, OverLimit, RuntimeSettings};

/// A follow-mode plant that has nothing to do republishes its state this
/// often, so that a controller that subscribed late still gets it.
pub const REPUBLISH_INTERVAL_NS: u64 = 10_000_000;

/// Bounds of one blocking wait on `command_ready`, ns: iceoryx2's timed
/// wait misbehaves below a microsecond, and a wait never outlasts one
/// republication interval.
const EVENT_WAIT_NS: (u64, u64) = (1_000, REPUBLISH_INTERVAL_NS);

/// What the plant counted; printed as its summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PlantCounters {
    /// Samples run (torque written, state read).
    pub samples: u64,
    /// States published (including republications).
    pub states_published: u64,
    /// Commands received, valid or not.
    pub commands_received: u64,
    /// Commands whose torque reached the joints (clipped ones included).
    pub commands_applied: u64,
    /// Commands clipped to the limit (`over_limit = "clip"`).
    pub commands_clipped: u64,
    /// Refused: a torque was NaN or infinite.
    pub commands_rejected_nonfinite: u64,
    /// Refused: a torque was over the limit.
    pub commands_rejected_limit: u64,
    /// Refused: sequence not newer than the last command applied.
    pub commands_rejected_stale: u64,
    /// Refused: wrong magic or layout version.
    pub commands_rejected_version: u64,
    /// Refused: sequence too far ahead (`wire::MAX_SEQUENCE_STEP`).
    pub commands_rejected_sequence: u64,
    /// Ignored: sent by another publisher than the paired controller's
    /// (not counted in `commands_received`).
    pub commands_foreign: u64,
    /// Times a controller was paired with.
    pub pairings: u64,
    /// Commands without the ENABLE flag (the safe torque was applied).
    pub commands_disabled: u64,
    /// Times the watchdog tripped.
    pub watchdog_trips: u64,
    /// Samples run with the safe torque.
    pub safe_torque_cycles: u64,
    /// Samples of the hold stage: the last applied torque, run by the
    /// runtime on its own after the watchdog time.
    pub held_cycles: u64,
    /// The longest hold stage, samples (how close the run came to a trip).
    pub held_longest: u64,
    /// Transient faults the bridge reported (each cost a safe-torque sample).
    pub bridge_transient_faults: u64,
}

/// The torque of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Torque {
    /// A command's torque, N m (validated).
    Command([f64; 2]),
    /// The safe torque (`plant.safe_torque`).
    Safe,
}

/// The verdict on one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Apply this torque.
    Apply {
        /// N m, within the limit.
        torque_nm: [f64; 2],
        /// It was clipped to the limit.
        clipped: bool,
    },
    /// Apply the safe torque: the command asks for it.
    Disabled,
    /// Wrong magic or layout version.
    RejectVersion,
    /// Sequence not newer than the last applied.
    RejectStale,
    /// Sequence too far ahead of the last applied ([`MAX_SEQUENCE_STEP`]).
    RejectSequence,
    /// NaN or infinite torque.
    RejectNonFinite,
    /// Over the limit.
    RejectLimit,
}

/// The sequences a command may carry: `above < sequence <= at_most`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SequenceWindow {
    /// The staleness reference: the last applied (or disabled) sequence.
    pub above: u64,
    /// The largest sequence accepted.
    pub at_most: u64,
}

impl SequenceWindow {
    /// The window of a paired controller whose last applied command was
    /// `last_applied`.
    pub fn paired(last_applied: u64) -> Self {
        Self {
            above: last_applied,
            at_most: last_applied.saturating_add(MAX_SEQUENCE_STEP),
        }
    }

    /// The window of a command that may start a pairing at `now_ns`
    /// (`CLOCK_MONOTONIC`), when the sender's last applied was `last_applied`
    /// (0 for a sender not seen before).
    pub fn unpaired(last_applied: u64, now_ns: u64) -> Self {
        Self {
            above: last_applied,
            at_most: now_ns.max(last_applied).saturating_add(MAX_SEQUENCE_STEP),
        }
    }
}

/// Validates `cmd` against the sequence window and the limits. The layout
/// is checked first, since nothing else in a foreign layout can be
/// trusted; then the sequence; then the values.
pub fn validate(
    cmd: &TorqueCommand,
    window: SequenceWindow,
    settings: &RuntimeSettings,
) -> Verdict {
    if cmd.check().is_err() {
        return Verdict::RejectVersion;
    }
    if cmd.sequence <= window.above {
        return Verdict::RejectStale;
    }
    if cmd.sequence > window.at_most {
        return Verdict::RejectSequence;
    }
    if cmd.flags & command_flags::ENABLE == 0 {
        return Verdict::Disabled;
    }
    let tau = cmd.torque_nm;
    if tau.iter().any(|t| !t.is_finite()) {
        return Verdict::RejectNonFinite;
    }
    let limit = settings.torque_limit_nm;
    if tau.iter().any(|t| t.abs() > limit) {
        return match settings.over_limit {
            OverLimit::Reject => Verdict::RejectLimit,
            OverLimit::Clip => Verdict::Apply {
                torque_nm: tau.map(|t| t.clamp(-limit, limit)),
                clipped: true,
            },
        };
    }
    Verdict::Apply {
        torque_nm: tau,
        clipped: false,
    }
}

/// Why the plant stopped on its own.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A lifecycle step of the bridge failed.
    #[error(transparent)]
    Lifecycle(#[from] BridgeError),
    /// The bridge failed for good; the last state was published with FAULT.
    #[error("{fault} (at t = {time_s} s)")]
    Bridge {
        /// What the bridge (or the runtime's check of its reading) said.
        fault: Fault,
        /// Time of the last good reading, s.
        time_s: f64,
    },
}

/// The plant-side runtime around bridge `B` (see the module docs).
pub struct PlantRuntime<B: Bridge> {
    bridge: B,
    ports: PlantPorts,
    settings: RuntimeSettings,
    counters: PlantCounters,
    /// The last good reading: what is published.
    last: Measured,
    sequence: u64,
    /// Sequence of the last command applied (or disabled): the staleness
    /// reference.
    last_applied: u64,
    /// Highest sequence of a command processed, applied or refused for its
    /// values (what the state reports as `last_command_sequence`, so that a
    /// refused command is answered too).
    last_processed: u64,
    /// Flags of the last sample (watchdog, rejection, saturation, bridge).
    flags: u16,
    /// Torque held for free-run.
    held: Torque,
    /// Monotonic time of the last command received.
    last_command_ns: u64,
    watchdog_tripped: bool,
    /// The last command asked for the safe torque (a controller signing
    /// off): the watchdog has nothing to guard until the next enabled one.
    safe_requested: bool,
    /// Transient faults in a row.
    transient_in_row: u32,
    /// The torque of the last command judged, if it was applied: what the
    /// hold stage keeps.
    last_applied_torque: Option<[f64; 2]>,
    /// Samples of the hold stage in the current silence.
    held_in_silence: u32,
    /// The sender whose sequences `last_applied` and `last_processed`
    /// count, and whether the plant is paired with it.
    owner: Option<Origin>,
    paired: bool,
    /// Monotonic time of the owner's last command, of any verdict.
    last_owner_command_ns: u64,
    /// Earliest time of the next liveness check of a silent owner.
    next_liveness_check_ns: u64,
    /// Foreign commands not yet reported, and when the last report was.
    foreign_unreported: u64,
    last_foreign_report_ns: u64,
    /// The next sample must use the safe torque (a read failed in free-run).
    safe_next: bool,
}

impl<B: Bridge> PlantRuntime<B> {
    /// Configures and activates `bridge` and takes its first reading, the
    /// initial state. Not real-time.
    pub fn new(
        mut bridge: B,
        ports: PlantPorts,
        settings: RuntimeSettings,
    ) -> Result<Self, RuntimeError> {
        bridge.configure()?;
        bridge.activate()?;
        let last = match bridge.read() {
            Ok(m) if m.is_finite() => m,
            Ok(_) => {
                return Err(RuntimeError::Bridge {
                    fault: Fault::Fatal("the first reading is not finite"),
                    time_s: 0.0,
                })
            }
            Err(fault) => return Err(RuntimeError::Bridge { fault, time_s: 0.0 }),
        };
        Ok(Self {
            bridge,
            ports,
            settings,
            counters: PlantCounters::default(),
            last,
            sequence: 0,
            last_applied: 0,
            last_processed: 0,
            flags: if last.in_contact {
                state_flags::IN_CONTACT
            } else {
                0
            },
            held: Torque::Safe,
            last_command_ns: monotonic_ns(),
            watchdog_tripped: false,
            safe_requested: false,
            transient_in_row: 0,
            last_applied_torque: None,
            held_in_silence: 0,
            safe_next: false,
            owner: None,
            paired: false,
            last_owner_command_ns: 0,
            next_liveness_check_ns: 0,
            foreign_unreported: 0,
            last_foreign_report_ns: 0,
        })
    }

    /// What the plant counted so far.
    pub fn counters(&self) -> &PlantCounters {
        &self.counters
    }

    /// The last good reading (the state published last).
    pub fn last_reading(&self) -> &Measured {
        &self.last
    }

    /// The bridge.
    pub fn bridge(&self) -> &B {
        &self.bridge
    }

    /// Runs until `stop` is set, then writes the safe torque and deactivates
    /// the bridge. Returns an error after a bridge fault (the fault state has
    /// been published) or a transport failure.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<(), RuntimeError> {
        let result = self.publish().and_then(|()| match self.settings.clocking {
            Clocking::Follow => self.run_follow(stop),
            Clocking::FreeRun => self.run_free(stop, &MonotonicClock),
        });
        let safe = self.safe_torque();
        let _ = self.bridge.write(safe);
        let deactivated = self.bridge.deactivate();
        result?;
        deactivated.map_err(RuntimeError::from)
    }

    fn watchdog_armed(&self) -> bool {
        self.settings.watchdog_periods > 0 && self.last_applied > 0 && !self.safe_requested
    }

    /// The watchdog arms with the first command accepted (before it, the
    /// plant is at rest in follow clocking and holds the safe torque in
    /// free-run) and disarms on a disabled command, after which the plant
    /// already applies the safe torque.
    fn watchdog_expired(&self, now_ns: u64) -> bool {
        let periods = u64::from(self.settings.watchdog_periods);
        self.watchdog_armed()
            && now_ns.saturating_sub(self.last_command_ns) > periods * self.settings.period_ns
    }

    fn run_follow(&mut self, stop: &AtomicBool) -> Result<(), RuntimeError> {
        let clock = MonotonicClock;
        let period = self.settings.period_ns;
        let mut last_publish_ns = clock.now_ns();
        let mut next_own_tick_ns = 0;
        let mut own_clock = false;
        while !stop.load(Ordering::Relaxed) {
            if let Some((cmd, origin)) = self.ports.receive_with_origin()? {
                // A foreign command is not answered and takes no sample.
                if let Some(torque) = self.judge(&cmd, origin, clock.now_ns()) {
                    self.sample(torque)?;
                    last_publish_ns = clock.now_ns();
                }
                continue;
            }
            let now = clock.now_ns();
            if self.watchdog_expired(now) {
                // The controller is late or gone: take over the clock, on
                // absolute deadlines, holding the last torque for the hold
                // stage, then with the safe torque, until commands resume.
                if !own_clock {
                    own_clock = true;
                    next_own_tick_ns = now;
                }
                if now >= next_own_tick_ns {
                    let torque = self.silence_torque();
                    self.sample(torque)?;
                    last_publish_ns = now;
                    next_own_tick_ns = next_deadline_after(next_own_tick_ns + period, now, period);
                }
                self.wait_for_command(0, next_own_tick_ns)?;
                continue;
            }
            own_clock = false;
            if now.saturating_sub(last_publish_ns) >= REPUBLISH_INTERVAL_NS {
                self.publish()?;
                last_publish_ns = now;
            }
            // Until a command arrives, the watchdog could trip, or the state
            // is due for republication, whichever comes first.
            let watchdog_ns = if self.watchdog_armed() {
                self.last_command_ns + u64::from(self.settings.watchdog_periods) * period + 1
            } else {
                u64::MAX
            };
            let until = watchdog_ns.min(last_publish_ns + REPUBLISH_INTERVAL_NS);
            self.wait_for_command(SPIN_NS, until)?;
        }
        Ok(())
    }

    /// Waits for a command until `deadline_ns`: spins for `spin_ns`; then,
    /// while the watchdog is armed, polls in short `clock_nanosleep` steps
    /// (its deadline must hold to a fraction of a period, and iceoryx2's
    /// timed waits are coarse); otherwise blocks on the controller's
    /// `command_ready` event, which wakes it as soon as a command is sent.
    fn wait_for_command(&self, spin_ns: u64, deadline_ns: u64) -> Result<(), RuntimeError> {
        let mut failure = None;
        let mut ready = || match self.ports.has_command() {
            Ok(ready) => ready,
            Err(e) => {
                failure = Some(e);
                true
            }
        };
        let spin_until = monotonic_ns().saturating_add(spin_ns).min(deadline_ns);
        if poll_until(spin_ns, spin_until, &mut ready) {
            return failure.map_or(Ok(()), |e| Err(e.into()));
        }
        if self.watchdog_armed() {
            poll_until(0, deadline_ns, &mut ready);
            return failure.map_or(Ok(()), |e| Err(e.into()));
        }
        let left = deadline_ns.saturating_sub(monotonic_ns());
        self.ports
            .wait_for_command(std::time::Duration::from_nanos(
                left.clamp(EVENT_WAIT_NS.0, EVENT_WAIT_NS.1),
            ))?;
        Ok(())
    }

    fn run_free<C: Clock>(&mut self, stop: &AtomicBool, clock: &C) -> Result<(), RuntimeError> {
        let period = self.settings.period_ns;
        let mut deadline = clock.now_ns() + period;
        while !stop.load(Ordering::Relaxed) {
            clock.sleep_until_ns(deadline);
            let now = clock.now_ns();
            while let Some((cmd, origin)) = self.ports.receive_with_origin()? {
                if let Some(torque) = self.judge(&cmd, origin, now) {
                    self.held = torque;
                }
            }
            let torque = if self.safe_next {
                Torque::Safe
            } else if self.watchdog_expired(now) {
                self.silence_torque()
            } else {
                self.held
            };
            self.safe_next = false;
            self.free_run_sample(torque)?;
            deadline = next_deadline_after(deadline + period, now, period);
        }
        Ok(())
    }

    /// The torque of a sample after the watchdog time without a command:
    /// the last applied torque for up to `hold_last_periods` samples (the
    /// hold stage, as libfranka reuses the last torque for a lost packet),
    /// then the safe torque, tripping the watchdog. If the last command
    /// judged was not applied, there is nothing to hold.
    fn silence_torque(&mut self) -> Torque {
        if !self.watchdog_tripped {
            let hold = self
                .last_applied_torque
                .filter(|_| self.held_in_silence < self.settings.hold_last_periods);
            if let Some(tau) = hold {
                self.held_in_silence += 1;
                self.counters.held_cycles += 1;
                self.counters.held_longest = self
                    .counters
                    .held_longest
                    .max(u64::from(self.held_in_silence));
                self.flags |= state_flags::TORQUE_HELD;
                return Torque::Command(tau);
            }
            self.flags &= !state_flags::TORQUE_HELD;
            self.trip_watchdog();
        }
        Torque::Safe
    }

    fn trip_watchdog(&mut self) {
        self.watchdog_tripped = true;
        self.counters.watchdog_trips += 1;
        self.flags |= state_flags::WATCHDOG_TRIPPED;
        tracing::warn!(
            watchdog_periods = self.settings.watchdog_periods,
            last_command_sequence = self.last_processed,
            "no command within the watchdog time: applying the safe torque"
        );
    }

    /// Sample periods of silence after which the paired controller's node
    /// is checked for liveness when another publisher sends.
    fn silent_ns(&self) -> u64 {
        u64::from(self.settings.watchdog_periods.max(3)) * self.settings.period_ns
    }

    /// A command from another publisher than the paired one: unpairs if the
    /// paired controller has been silent and its node is gone (checked at
    /// most once a period; it reads the node list), so that a restarted
    /// controller takes over.
    fn paired_controller_gone(&mut self, now_ns: u64) -> bool {
        let silent = now_ns.saturating_sub(self.last_owner_command_ns) > self.silent_ns();
        if !silent || now_ns < self.next_liveness_check_ns {
            return false;
        }
        self.next_liveness_check_ns = now_ns + self.settings.period_ns;
        let Some(owner) = self.owner else {
            return true;
        };
        if self.ports.origin_alive(&owner) {
            return false;
        }
        self.paired = false;
        tracing::warn!(
            last_command_sequence = self.last_processed,
            "the paired controller's node is gone: unpaired, the next controller may pair"
        );
        true
    }

    /// Counts a foreign command; warns at most once a second with the count.
    fn note_foreign(&mut self, now_ns: u64) {
        self.counters.commands_foreign += 1;
        self.foreign_unreported += 1;
        if now_ns.saturating_sub(self.last_foreign_report_ns) >= 1_000_000_000 {
            tracing::warn!(
                commands = self.foreign_unreported,
                total = self.counters.commands_foreign,
                "ignored commands from a publisher other than the paired controller"
            );
            self.foreign_unreported = 0;
            self.last_foreign_report_ns = now_ns;
        }
    }

    /// Pairing, then validation and counting of one command; the torque to
    /// apply, or `None` for a foreign command (ignored: not answered, no
    /// sample).
    fn judge(&mut self, cmd: &TorqueCommand, origin: Origin, now_ns: u64) -> Option<Torque> {
        if self.paired && self.owner != Some(origin) && !self.paired_controller_gone(now_ns) {
            self.note_foreign(now_ns);
            return None;
        }
        Some(self.judge_own(cmd, origin, now_ns))
    }

    /// Validates and counts a command of the paired controller (or of any
    /// sender while unpaired); returns the torque to apply.
    fn judge_own(&mut self, cmd: &TorqueCommand, origin: Origin, now_ns: u64) -> Torque {
        self.counters.commands_received += 1;
        if !self.paired && self.owner != Some(origin) && cmd.check().is_ok() {
            // Another sender's sequences: its own staleness reference and
            // answers, starting afresh.
            self.owner = Some(origin);
            self.last_applied = 0;
            self.last_processed = 0;
        }
        if self.owner == Some(origin) {
            self.last_owner_command_ns = now_ns;
        }
        let window = if self.paired {
            SequenceWindow::paired(self.last_applied)
        } else {
            SequenceWindow::unpaired(self.last_applied, now_ns)
        };
        let verdict = validate(cmd, window, &self.settings);
        self.flags &= !(state_flags::COMMAND_REJECTED | state_flags::TORQUE_SATURATED);
        // Only an applied command leaves a torque for the hold stage.
        self.last_applied_torque = None;
        let c = &mut self.counters;
        match verdict {
            Verdict::Apply { torque_nm, clipped } => {
                if !self.paired {
                    self.paired = true;
                    c.pairings += 1;
                    tracing::info!(
                        command_sequence = cmd.sequence,
                        "paired with a controller: commands of other publishers are ignored"
                    );
                }
                c.commands_applied += 1;
                if clipped {
                    c.commands_clipped += 1;
                    self.flags |= state_flags::TORQUE_SATURATED;
                }
                self.last_applied = cmd.sequence;
                self.last_processed = self.last_processed.max(cmd.sequence);
                self.last_command_ns = now_ns;
                self.safe_requested = false;
                self.last_applied_torque = Some(torque_nm);
                self.held_in_silence = 0;
                self.flags &= !state_flags::TORQUE_HELD;
                if self.watchdog_tripped {
                    self.watchdog_tripped = false;
                    self.flags &= !state_flags::WATCHDOG_TRIPPED;
                    tracing::info!(
                        command_sequence = cmd.sequence,
                        "commands resumed: watchdog cleared"
                    );
                }
                return Torque::Command(torque_nm);
            }
            Verdict::Disabled => {
                c.commands_disabled += 1;
                self.last_applied = cmd.sequence;
                self.last_processed = self.last_processed.max(cmd.sequence);
                self.last_command_ns = now_ns;
                self.safe_requested = true;
                // The controller signs off: the next one may pair.
                self.paired = false;
                return Torque::Safe;
            }
            Verdict::RejectVersion => c.commands_rejected_version += 1,
            Verdict::RejectStale => c.commands_rejected_stale += 1,
            Verdict::RejectSequence => c.commands_rejected_sequence += 1,
            Verdict::RejectNonFinite => c.commands_rejected_nonfinite += 1,
            Verdict::RejectLimit => c.commands_rejected_limit += 1,
        }
        if matches!(verdict, Verdict::RejectNonFinite | Verdict::RejectLimit) {
            self.last_processed = self.last_processed.max(cmd.sequence);
        }
        self.flags |= state_flags::COMMAND_REJECTED;
        Torque::Safe
    }

    /// The safe torque for the state of the last reading (the damping uses
    /// `q'` at the start of the sample).
    fn safe_torque(&self) -> [f64; 2] {
        self.settings
            .safe_torque
            .torque(self.settings.safe_damping_nm_s, self.last.dq_rad_s)
    }

    /// One sample in follow clocking: writes `torque`, reads the new state
    /// and publishes it. A failed read is followed at once by one sample
    /// with the safe torque, so that the published state is measured and
    /// answers the command.
    fn sample(&mut self, torque: Torque) -> Result<(), RuntimeError> {
        self.flags &= !state_flags::BRIDGE_ERROR;
        let mut torque = torque;
        loop {
            self.write(torque)?;
            if self.read()? {
                break;
            }
            torque = Torque::Safe;
        }
        self.sequence += 1;
        self.publish()
    }

    /// One period in free-run clocking: as [`Self::sample`], except that a
    /// failed read publishes nothing this period and makes the next period
    /// use the safe torque.
    fn free_run_sample(&mut self, torque: Torque) -> Result<(), RuntimeError> {
        self.flags &= !state_flags::BRIDGE_ERROR;
        self.write(torque)?;
        if self.read()? {
            self.sequence += 1;
            self.publish()
        } else {
            self.safe_next = true;
            Ok(())
        }
    }

    /// Writes `torque` (or the safe torque) to the bridge. A transient
    /// fault writes the safe torque instead.
    fn write(&mut self, torque: Torque) -> Result<(), RuntimeError> {
        let tau = match torque {
            Torque::Command(tau) => tau,
            Torque::Safe => {
                self.counters.safe_torque_cycles += 1;
                self.safe_torque()
            }
        };
        match self.bridge.write(tau) {
            Ok(()) => Ok(()),
            Err(Fault::Transient(_)) => {
                self.transient()?;
                if matches!(torque, Torque::Command(_)) {
                    self.counters.safe_torque_cycles += 1;
                }
                match self.bridge.write(self.safe_torque()) {
                    Ok(()) => Ok(()),
                    Err(Fault::Transient(_)) => self.transient(),
                    Err(fault) => Err(self.fatal(fault)),
                }
            }
            Err(fault) => Err(self.fatal(fault)),
        }
    }

    /// Reads the bridge: `true` with a new good reading, `false` after a
    /// transient fault (counted).
    fn read(&mut self) -> Result<bool, RuntimeError> {
        match self.bridge.read() {
            Ok(m) if m.is_finite() => {
                self.last = m;
                self.counters.samples += 1;
                self.transient_in_row = 0;
                self.flags = (self.flags & !state_flags::IN_CONTACT)
                    | if m.in_contact {
                        state_flags::IN_CONTACT
                    } else {
                        0
                    };
                Ok(true)
            }
            Ok(_) => Err(self.fatal(Fault::Fatal("the bridge read a non-finite state"))),
            Err(Fault::Transient(_)) => {
                self.counters.samples += 1;
                self.transient()?;
                Ok(false)
            }
            Err(fault) => Err(self.fatal(fault)),
        }
    }

    /// Counts a transient fault; too many in a row are fatal.
    fn transient(&mut self) -> Result<(), RuntimeError> {
        self.counters.bridge_transient_faults += 1;
        self.flags |= state_flags::BRIDGE_ERROR;
        self.transient_in_row += 1;
        if self.transient_in_row >= MAX_TRANSIENT_IN_ROW {
            return Err(self.fatal(Fault::Fatal(
                "too many transient faults in a row (bridge::MAX_TRANSIENT_IN_ROW)",
            )));
        }
        Ok(())
    }

    /// Publishes the last good state with FAULT and returns the error (the
    /// caller stops; [`Self::run`] writes the safe torque and deactivates).
    fn fatal(&mut self, fault: Fault) -> RuntimeError {
        self.flags |= state_flags::FAULT;
        if let Err(e) = self.publish() {
            return e;
        }
        RuntimeError::Bridge {
            fault,
            time_s: self.last.time_s,
        }
    }

    fn publish(&mut self) -> Result<(), RuntimeError> {
        let m = &self.last;
        let state = JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: self.flags,
            sequence: self.sequence,
            last_command_sequence: self.last_processed,
            stamp_ns: monotonic_ns(),
            time_s: m.time_s,
            q_rad: m.q_rad,
            dq_rad_s: m.dq_rad_s,
            contact_force_n: m.contact_force_n,
        };
        self.ports.publish(&state)?;
        self.counters.states_published += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::SafeTorque;

    fn settings(over_limit: OverLimit) -> RuntimeSettings {
        RuntimeSettings {
            clocking: Clocking::Follow,
            period_ns: 1_000_000,
            torque_limit_nm: 50.0,
            over_limit,
            safe_torque: SafeTorque::Zero,
            safe_damping_nm_s: 0.0,
            watchdog_periods: 3,
            hold_last_periods: 0,
        }
    }

    fn command(sequence: u64, torque_nm: [f64; 2]) -> TorqueCommand {
        TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: command_flags::ENABLE,
            sequence,
            state_sequence: 0,
            stamp_ns: 0,
            torque_nm,
        }
    }

    #[test]
    fn each_kind_of_bad_command_gets_its_own_verdict() {
        let s = settings(OverLimit::Reject);
        assert_eq!(
            validate(&command(5, [1.0, -2.0]), SequenceWindow::paired(4), &s),
            Verdict::Apply {
                torque_nm: [1.0, -2.0],
                clipped: false
            }
        );
        assert_eq!(
            validate(&command(4, [1.0, 2.0]), SequenceWindow::paired(4), &s),
            Verdict::RejectStale
        );
        assert_eq!(
            validate(&command(5, [f64::NAN, 0.0]), SequenceWindow::paired(4), &s),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate(
                &command(5, [0.0, f64::INFINITY]),
                SequenceWindow::paired(4),
                &s
            ),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate(&command(5, [0.0, 50.1]), SequenceWindow::paired(4), &s),
            Verdict::RejectLimit
        );
        let mut foreign = command(5, [0.0, 0.0]);
        foreign.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(
            validate(&foreign, SequenceWindow::paired(4), &s),
            Verdict::RejectVersion
        );
        let mut off = command(5, [9.0, 9.0]);
        off.flags = 0;
        assert_eq!(
            validate(&off, SequenceWindow::paired(4), &s),
            Verdict::Disabled
        );
    }

    /// Regression: a command with sequence 2^64 - 1 was applied and made
    /// every later command stale until the plant restarted.
    #[test]
    fn a_sequence_far_ahead_is_refused_not_taken_as_the_new_base() {
        let s = settings(OverLimit::Reject);
        let window = SequenceWindow::paired(1_000);
        assert_eq!(
            validate(&command(u64::MAX, [0.0; 2]), window, &s),
            Verdict::RejectSequence
        );
        assert_eq!(
            validate(
                &command(1_000 + MAX_SEQUENCE_STEP + 1, [0.0; 2]),
                window,
                &s
            ),
            Verdict::RejectSequence
        );
        assert!(matches!(
            validate(&command(1_000 + MAX_SEQUENCE_STEP, [0.0; 2]), window, &s),
            Verdict::Apply { .. }
        ));
        // A NaN command far ahead is refused for its sequence, so it cannot
        // move `last_command_sequence` either.
        assert_eq!(
            validate(&command(u64::MAX, [f64::NAN, 0.0]), window, &s),
            Verdict::RejectSequence
        );
        // The first command of a pairing: at most MAX_SEQUENCE_STEP above
        // the clock (controllers start at CLOCK_MONOTONIC ns), or any small
        // start such as 1.
        let fresh = SequenceWindow::unpaired(0, 5_000_000_000);
        assert_eq!(
            validate(&command(u64::MAX, [0.0; 2]), fresh, &s),
            Verdict::RejectSequence
        );
        assert!(matches!(
            validate(&command(1, [0.0; 2]), fresh, &s),
            Verdict::Apply { .. }
        ));
        assert!(matches!(
            validate(&command(5_000_000_001, [0.0; 2]), fresh, &s),
            Verdict::Apply { .. }
        ));
    }

    #[test]
    fn clipping_keeps_the_sign_and_flags_it() {
        let s = settings(OverLimit::Clip);
        assert_eq!(
            validate(&command(1, [-80.0, 10.0]), SequenceWindow::paired(0), &s),
            Verdict::Apply {
                torque_nm: [-50.0, 10.0],
                clipped: true
            }
        );
    }
}
