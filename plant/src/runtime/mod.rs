//! The plant-side runtime: everything that keeps the robot safe, written
//! once for every [`Bridge`] (docs/CONTRACT.md, "Timing rules"). Each rule
//! is a module beside its section of the page:
//!
//! ```text
//! pairing     one controller at a time                    "Pairing"
//! validation  the verdict on one command                  "Command validation"
//! watchdog    watchdog and hold stage, in wall time       "Watchdog"
//! clocking    follow and free-run: who owns the clock     "Plant, follow clocking", "Plant, free-run clocking"
//! bridge_io   write, read, publish; bridge faults         "Bridge faults"
//! counters    the summary
//! ```
//!
//! Per sample the runtime drains the commands, admits each one (pairing),
//! judges it ([`validate`]: layout, sequence, enable, finiteness, limit),
//! counts it, runs the watchdog, chooses the torque (the command's, the
//! held one or the safe torque), hands it to [`Bridge::write`], takes the
//! new state from [`Bridge::read`] and publishes it with its flags. Nothing
//! here knows whether the bridge is a simulation, nor how many joints it
//! has: the runtime is generic over the joint count `N` of its
//! [`Bridge<N>`] (the five-bar's 2 by default), on fixed-size arrays.

mod bridge_io;
mod clocking;
mod counters;
pub mod pairing;
pub mod validation;
pub mod watchdog;

use std::sync::atomic::AtomicBool;

use nncomp_core::rt::clock::MonotonicClock;
use nncomp_core::transport::{LivenessProbe, Origin, PlantPorts, TransportError};
use nncomp_core::wire::{command_flags, state_flags, TorqueCommand};

use crate::bridge::{wire_joint_count, Bridge, BridgeError, Fault, Measured};
use crate::settings::{Clocking, RuntimeSettings};

pub use clocking::REPUBLISH_INTERVAL_NS;
pub use counters::PlantCounters;
pub use pairing::{Admission, Answer, Liveness, Pairing, LIVENESS_CHECK_INTERVAL_NS};
pub use validation::{validate, SequenceWindow, Torque, Verdict};
pub use watchdog::{Silence, Watchdog};

/// Warnings about an unusual sender are logged at most this often, ns.
const WARN_INTERVAL_NS: u64 = 1_000_000_000;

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

/// The plant-side runtime around bridge `B` of `N` joints (see the module
/// docs); `N` is 1 to [`MAX_JOINTS`](nncomp_core::wire::MAX_JOINTS) and
/// defaults to the five-bar's 2.
pub struct PlantRuntime<B: Bridge<N>, const N: usize = 2> {
    bridge: B,
    ports: PlantPorts,
    settings: RuntimeSettings,
    counters: PlantCounters,
    /// The last good reading: what is published.
    last: Measured<N>,
    /// Sequence of the last state published.
    sequence: u64,
    /// The staleness reference: the sequence of the last command applied
    /// or disabled in the plant's life, whichever controller sent it, so a
    /// command once applied is never processed again.
    reference: u64,
    /// Highest sequence of a command processed in the plant's life
    /// (applied, disabled, or refused for its values): the state's
    /// `last_command_sequence`; it never decreases.
    last_processed: u64,
    /// Flags of the last sample (watchdog, rejection, saturation, hold,
    /// bridge, contact).
    flags: u16,
    /// Free-run: the torque of the last verdict, held until the next one.
    held: Torque<N>,
    watchdog: Watchdog<N>,
    pairing: Pairing<Origin>,
    /// Answers whether a silent paired controller's node is alive, from a
    /// thread of its own.
    probe: LivenessProbe,
    /// The newest foreign command while a question about the paired
    /// controller is out: judged if the answer is "gone" (a restarted
    /// lockstep controller sends its first command once and waits).
    candidate: Option<(TorqueCommand, Origin)>,
    /// Transient faults in a row.
    transient_in_row: u32,
    /// Free-run: the next sample must use the safe torque (a read failed).
    safe_next: bool,
    /// Foreign commands not yet reported, and when the last report was.
    foreign_unreported: u64,
    last_foreign_report_ns: u64,
    /// When an unpaired sender's stale command was last warned about.
    last_stale_warning_ns: Option<u64>,
    /// When a command of another joint count was last warned about.
    last_joint_count_warning_ns: Option<u64>,
    /// Commands refused for their values (over the limit, not finite) not
    /// yet reported, and when the last report was.
    refusals_unreported: u64,
    last_refusal_warning_ns: Option<u64>,
}

impl<B: Bridge<N>, const N: usize> PlantRuntime<B, N> {
    /// Configures and activates `bridge` and takes its first reading, the
    /// initial state. Not real-time. A joint count `N` outside 1 to
    /// [`MAX_JOINTS`](nncomp_core::wire::MAX_JOINTS) does not compile
    /// ([`wire_joint_count`]).
    pub fn new(
        mut bridge: B,
        ports: PlantPorts,
        settings: RuntimeSettings,
    ) -> Result<Self, RuntimeError> {
        // Instantiated for N here: N outside 1..=MAX_JOINTS fails the build.
        wire_joint_count::<N>();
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
        let silent_ns = u64::from(settings.watchdog_periods.max(3)) * settings.period_ns;
        let probe = ports.liveness_probe()?;
        Ok(Self {
            bridge,
            ports,
            probe,
            candidate: None,
            watchdog: Watchdog::new(&settings),
            pairing: Pairing::new(silent_ns),
            settings,
            counters: PlantCounters::default(),
            last,
            sequence: 0,
            reference: 0,
            last_processed: 0,
            flags: last.flags(),
            held: Torque::Safe,
            transient_in_row: 0,
            safe_next: false,
            foreign_unreported: 0,
            last_foreign_report_ns: 0,
            last_stale_warning_ns: None,
            last_joint_count_warning_ns: None,
            refusals_unreported: 0,
            last_refusal_warning_ns: None,
        })
    }

    /// What the plant counted so far.
    pub fn counters(&self) -> &PlantCounters {
        &self.counters
    }

    /// The last good reading (the state published last).
    pub fn last_reading(&self) -> &Measured<N> {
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

    /// Pairing, then validation and counting of one command received at
    /// `now_ns`: the torque to apply, or `None` for a foreign command
    /// (ignored: not answered, no sample).
    fn judge(&mut self, cmd: &TorqueCommand, origin: Origin, now_ns: u64) -> Option<Torque<N>> {
        let counters = &mut self.counters;
        let admission = self.pairing.admit(origin, now_ns, &mut self.probe, || {
            counters.liveness_checks += 1
        });
        match admission {
            Admission::Foreign => {
                self.note_foreign(now_ns);
                self.candidate = Some((*cmd, origin));
                None
            }
            Admission::Judge => Some(self.judge_admitted(cmd, origin, now_ns)),
        }
    }

    /// Looks for the liveness probe's answer about a silent paired
    /// controller. When its node is gone the plant unpairs and judges the
    /// newest foreign command received meanwhile: the torque of its
    /// sample, if there is one. Real-time safe (atomics only).
    fn after_liveness_answer(&mut self, now_ns: u64) -> Option<Torque<N>> {
        match self.pairing.poll(&self.probe) {
            Answer::None => None,
            Answer::Alive => {
                self.candidate = None;
                None
            }
            Answer::Gone => {
                tracing::warn!(
                    last_command_sequence = self.last_processed,
                    "the paired controller's node is gone: unpaired, the next controller may pair"
                );
                let (cmd, origin) = self.candidate.take()?;
                // Counted as foreign when it came; it is judged after all.
                self.counters.commands_foreign = self.counters.commands_foreign.saturating_sub(1);
                Some(self.judge_admitted(&cmd, origin, now_ns))
            }
        }
    }

    /// Validates and counts a command of the paired controller (or of any
    /// sender while unpaired); returns the torque of its sample.
    fn judge_admitted(&mut self, cmd: &TorqueCommand, origin: Origin, now_ns: u64) -> Torque<N> {
        self.counters.commands_received += 1;
        let paired = self.pairing.paired().is_some();
        let window = if paired {
            SequenceWindow::paired(self.reference)
        } else {
            SequenceWindow::unpaired(self.reference, now_ns)
        };
        let verdict = validate::<N>(cmd, window, &self.settings);
        self.flags &= !(state_flags::COMMAND_REJECTED | state_flags::TORQUE_SATURATED);
        if verdict.is_processed() {
            self.last_processed = self.last_processed.max(cmd.sequence);
        }
        let c = &mut self.counters;
        match verdict {
            Verdict::Apply { torque_nm, clipped } => {
                if !paired {
                    self.pair(cmd, origin, now_ns);
                }
                let c = &mut self.counters;
                c.commands_applied += 1;
                if clipped {
                    c.commands_clipped += 1;
                    self.flags |= state_flags::TORQUE_SATURATED;
                }
                self.reference = cmd.sequence;
                let no_deadline = cmd.flags & command_flags::NO_DEADLINE != 0;
                if self.watchdog.applied(now_ns, torque_nm, no_deadline) {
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
                self.reference = cmd.sequence;
                self.watchdog.disabled();
                // The controller signs off (the next one may pair), unless
                // it asks for the safe torque and stays in charge.
                if paired && cmd.flags & command_flags::KEEP_PAIRED == 0 {
                    self.pairing.release();
                }
                return Torque::Safe;
            }
            Verdict::RejectVersion => c.commands_rejected_version += 1,
            Verdict::RejectStale => {
                c.commands_rejected_stale += 1;
                if !paired {
                    self.warn_unpaired_stale(cmd.sequence, now_ns);
                }
            }
            Verdict::RejectSequence => c.commands_rejected_sequence += 1,
            Verdict::RejectJointCount => {
                c.commands_rejected_joint_count += 1;
                self.warn_joint_count(cmd.joint_count, now_ns);
            }
            Verdict::RejectNonFinite => {
                c.commands_rejected_nonfinite += 1;
                self.warn_refused(cmd, now_ns);
            }
            Verdict::RejectLimit => {
                c.commands_rejected_limit += 1;
                self.warn_refused(cmd, now_ns);
            }
        }
        self.watchdog.refused();
        self.flags |= state_flags::COMMAND_REJECTED;
        Torque::Safe
    }

    /// Pairs with the sender of `cmd`, whose command was applied, and warns
    /// about a mismatch of deadlines between the two sides.
    fn pair(&mut self, cmd: &TorqueCommand, origin: Origin, now_ns: u64) {
        self.pairing.pair(origin, now_ns);
        self.counters.pairings += 1;
        tracing::info!(
            command_sequence = cmd.sequence,
            "paired with a controller: commands of other publishers are ignored"
        );
        let no_deadline = cmd.flags & command_flags::NO_DEADLINE != 0;
        if no_deadline && self.settings.clocking == Clocking::FreeRun {
            tracing::warn!(
                "a lockstep controller (NO_DEADLINE) drives a free-run plant: \
                 the plant keeps its own clock and watchdog, and the run is not deterministic"
            );
        } else if !no_deadline && self.settings.watchdog_periods == 0 {
            tracing::warn!(
                "the watchdog is off (plant.watchdog_periods = 0) but the controller has a \
                 deadline: nothing guards the joints if it stops"
            );
        }
    }

    /// Counts a foreign command; warns at most once a second with the count.
    fn note_foreign(&mut self, now_ns: u64) {
        self.counters.commands_foreign += 1;
        self.foreign_unreported += 1;
        if now_ns.saturating_sub(self.last_foreign_report_ns) >= WARN_INTERVAL_NS {
            tracing::warn!(
                commands = self.foreign_unreported,
                total = self.counters.commands_foreign,
                "ignored commands from a publisher other than the paired controller"
            );
            self.foreign_unreported = 0;
            self.last_foreign_report_ns = now_ns;
        }
    }

    /// A controller that numbers its commands from a low start after
    /// another controller ran would be refused silently: say why.
    fn warn_unpaired_stale(&mut self, sequence: u64, now_ns: u64) {
        let due = self
            .last_stale_warning_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= WARN_INTERVAL_NS);
        if due {
            self.last_stale_warning_ns = Some(now_ns);
            tracing::warn!(
                command_sequence = sequence,
                staleness_reference = self.reference,
                "refused as stale: a command must be numbered above every command this plant \
                 has applied (start at CLOCK_MONOTONIC ns, docs/CONTRACT.md \"Sequence numbers\")"
            );
        }
    }

    /// A command refused for its values (over `torque_limit_nm`, or not
    /// finite): the first is logged at once, then at most one warning a
    /// second with the count since the last one. Formats only when it logs.
    fn warn_refused(&mut self, cmd: &TorqueCommand, now_ns: u64) {
        self.refusals_unreported += 1;
        let due = self
            .last_refusal_warning_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= WARN_INTERVAL_NS);
        if due {
            self.last_refusal_warning_ns = Some(now_ns);
            let largest_nm = cmd.torque_nm[..N].iter().fold(0.0_f64, |m, t| {
                if t.is_finite() {
                    m.max(t.abs())
                } else {
                    f64::INFINITY
                }
            });
            let c = &self.counters;
            tracing::warn!(
                command_sequence = cmd.sequence,
                refused = self.refusals_unreported,
                over_limit_total = c.commands_rejected_limit,
                not_finite_total = c.commands_rejected_nonfinite,
                largest_nm,
                torque_limit_nm = self.settings.torque_limit_nm,
                "refused a command over the torque limit or not finite: the safe torque is \
                 applied (this warning folds in every refusal since the last one; a controller \
                 whose controller.torque_limit_nm is above this plant's limit is refused often)"
            );
            self.refusals_unreported = 0;
        }
    }

    /// A controller configured for another robot is refused on every
    /// command: say why, at most once a second.
    fn warn_joint_count(&mut self, joint_count: u32, now_ns: u64) {
        let due = self
            .last_joint_count_warning_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= WARN_INTERVAL_NS);
        if due {
            self.last_joint_count_warning_ns = Some(now_ns);
            let plant_joint_count = wire_joint_count::<N>();
            tracing::warn!(
                command_joint_count = joint_count,
                plant_joint_count,
                total = self.counters.commands_rejected_joint_count,
                "refused a command for {joint_count} joints: this plant has {plant_joint_count} \
                 (docs/CONTRACT.md \"Command validation\")"
            );
        }
    }

    /// The torque of a sample at `now_ns` after the watchdog time: the
    /// hold stage's, then (tripping once) the safe torque.
    fn silence_torque(&mut self, now_ns: u64) -> Torque<N> {
        match self.watchdog.silence(now_ns) {
            Silence::Hold(tau) => {
                self.counters.held_longest = self
                    .counters
                    .held_longest
                    .max(self.watchdog.held_in_stage());
                Torque::Held(tau)
            }
            Silence::Trip => {
                self.counters.watchdog_trips += 1;
                self.flags |= state_flags::WATCHDOG_TRIPPED;
                tracing::warn!(
                    watchdog_periods = self.settings.watchdog_periods,
                    hold_last_periods = self.settings.hold_last_periods,
                    held_samples = self.watchdog.held_in_stage(),
                    last_command_sequence = self.last_processed,
                    "no command within the watchdog time: applying the safe torque"
                );
                Torque::Safe
            }
            Silence::Safe => Torque::Safe,
        }
    }
}
