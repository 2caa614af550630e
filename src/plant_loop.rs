//! The plant daemon's loop: validates every command, integrates the plant
//! and publishes its joint state (docs/CONTRACT.md, "Timing rules").
//!
//! Clockings:
//!
//! - **follow** (default): one sample is integrated per command received,
//!   so the controller's clock is the only clock. While no command arrives the
//!   plant stands still and republishes its state every
//!   [`REPUBLISH_INTERVAL_NS`]; when the watchdog is on and no command has
//!   arrived for `watchdog_periods` sample periods of wall time, the plant
//!   takes over the clock and integrates with the safe torque until commands
//!   resume.
//! - **free-run**: the plant keeps its own clock at the sample period on
//!   absolute deadlines and integrates the newest valid command, as hardware
//!   with its own bus clock does; the watchdog applies the safe torque when
//!   commands stop.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::rt::clock::{monotonic_ns, poll_until, Clock, MonotonicClock};
use crate::setup::FiveBarPlant;
use crate::transport::{PlantPorts, TransportError};
use crate::wire::{command_flags, state_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION};

/// A follow-mode plant that has nothing to do republishes its state this
/// often, so that a controller that subscribed late still gets it.
pub const REPUBLISH_INTERVAL_NS: u64 = 10_000_000;

/// How long a waiting plant spins (polling) before it polls in short
/// sleeps: long enough to catch a lockstep controller's answer without a
/// wake-up, short enough to leave the CPU to others in real time.
pub const SPIN_NS: u64 = 50_000;

/// Who owns the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clocking {
    /// One sample per command received.
    #[default]
    Follow,
    /// The plant's own clock at the sample period.
    FreeRun,
}

/// What the plant applies when it has no valid command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeTorque {
    /// Zero torque.
    Zero,
    /// Joint damping `tau = -D q'`.
    #[default]
    Damping,
}

/// What happens to a command over the torque limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverLimit {
    /// Refuse it and apply the safe torque.
    #[default]
    Reject,
    /// Clip each joint to the limit and flag `TORQUE_SATURATED`.
    Clip,
}

/// The plant daemon's settings (the `[plant]` section).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantLoopSettings {
    /// Who owns the clock.
    pub clocking: Clocking,
    /// Sample period in ns.
    pub period_ns: u64,
    /// `|tau_i|` allowed, N m.
    pub torque_limit_nm: f64,
    /// Reject or clip.
    pub over_limit: OverLimit,
    /// Safe torque kind.
    pub safe_torque: SafeTorque,
    /// `D` of the damping safe torque, N m s/rad.
    pub safe_damping_nm_s: f64,
    /// Sample periods without a command before the watchdog trips (0: off).
    pub watchdog_periods: u32,
}

/// What the plant counted; printed as its summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PlantCounters {
    /// Samples integrated.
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
    /// Commands without the ENABLE flag (the safe torque was applied).
    pub commands_disabled: u64,
    /// Times the watchdog tripped.
    pub watchdog_trips: u64,
    /// Samples integrated with the safe torque.
    pub safe_torque_cycles: u64,
}

/// The verdict on one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Apply this torque (`true`: it was clipped).
    Apply([f64; 2], bool),
    /// Apply the safe torque: the command asks for it.
    Disabled,
    /// Wrong magic or layout version.
    RejectVersion,
    /// Sequence not newer than the last applied.
    RejectStale,
    /// NaN or infinite torque.
    RejectNonFinite,
    /// Over the limit.
    RejectLimit,
}

/// Validates `cmd` against the last applied sequence and the limits. The
/// layout is checked first, since nothing else in a foreign layout can be
/// trusted; then the sequence; then the values.
pub fn validate(cmd: &TorqueCommand, last_applied: u64, settings: &PlantLoopSettings) -> Verdict {
    if cmd.check().is_err() {
        return Verdict::RejectVersion;
    }
    if cmd.sequence <= last_applied {
        return Verdict::RejectStale;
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
            OverLimit::Clip => Verdict::Apply(tau.map(|t| t.clamp(-limit, limit)), true),
        };
    }
    Verdict::Apply(tau, false)
}

/// Why the plant stopped on its own.
#[derive(Debug, thiserror::Error)]
pub enum PlantLoopError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The plant integration failed; the last state was published with FAULT.
    #[error("plant fault: {0}")]
    Plant(#[from] crate::plant::PlantFault),
}

/// The plant daemon.
pub struct PlantLoop {
    plant: FiveBarPlant,
    ports: PlantPorts,
    settings: PlantLoopSettings,
    counters: PlantCounters,
    sequence: u64,
    /// Sequence of the last command applied (or disabled): the staleness
    /// reference.
    last_applied: u64,
    /// Highest sequence of a command processed, applied or refused for its
    /// values (what the state reports as `last_command_sequence`, so that a
    /// refused command is answered too).
    last_processed: u64,
    /// Flags of the last sample (watchdog, rejection, saturation).
    flags: u16,
    /// Torque held for free-run, and whether it is the safe torque.
    held: Option<[f64; 2]>,
    /// Monotonic time of the last command received.
    last_command_ns: u64,
    watchdog_tripped: bool,
    /// The last command asked for the safe torque (a controller signing
    /// off): the watchdog has nothing to guard until the next enabled one.
    safe_requested: bool,
}

impl PlantLoop {
    /// A plant loop on `ports`, starting from the plant's current state.
    pub fn new(plant: FiveBarPlant, ports: PlantPorts, settings: PlantLoopSettings) -> Self {
        Self {
            plant,
            ports,
            settings,
            counters: PlantCounters::default(),
            sequence: 0,
            last_applied: 0,
            last_processed: 0,
            flags: state_flags::IN_CONTACT,
            held: None,
            last_command_ns: monotonic_ns(),
            watchdog_tripped: false,
            safe_requested: false,
        }
    }

    /// What the plant counted so far.
    pub fn counters(&self) -> &PlantCounters {
        &self.counters
    }

    /// Runs until `stop` is set. Returns an error after a plant fault (the
    /// fault state has been published) or a transport failure.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<(), PlantLoopError> {
        self.publish()?;
        match self.settings.clocking {
            Clocking::Follow => self.run_follow(stop),
            Clocking::FreeRun => self.run_free(stop, &MonotonicClock),
        }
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

    fn run_follow(&mut self, stop: &AtomicBool) -> Result<(), PlantLoopError> {
        let clock = MonotonicClock;
        let period = self.settings.period_ns;
        let mut last_publish_ns = clock.now_ns();
        let mut next_own_tick_ns = 0;
        while !stop.load(Ordering::Relaxed) {
            if let Some(cmd) = self.ports.receive()? {
                let torque = self.judge(&cmd, clock.now_ns());
                self.integrate(torque)?;
                last_publish_ns = clock.now_ns();
                continue;
            }
            let now = clock.now_ns();
            if self.watchdog_expired(now) {
                // The controller is gone: take over the clock with the safe
                // torque, on absolute deadlines, until commands resume.
                if !self.watchdog_tripped {
                    self.trip_watchdog();
                    next_own_tick_ns = now;
                }
                if now >= next_own_tick_ns {
                    self.integrate(None)?;
                    last_publish_ns = now;
                    next_own_tick_ns += period;
                    if next_own_tick_ns <= now {
                        // Missed whole periods are skipped, not caught up.
                        next_own_tick_ns = now + period - (now - next_own_tick_ns) % period;
                    }
                }
                self.wait_for_command(0, next_own_tick_ns)?;
                continue;
            }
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
    fn wait_for_command(&self, spin_ns: u64, deadline_ns: u64) -> Result<(), PlantLoopError> {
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
                left.clamp(1_000, 10_000_000),
            ))?;
        Ok(())
    }

    fn run_free<C: Clock>(&mut self, stop: &AtomicBool, clock: &C) -> Result<(), PlantLoopError> {
        let period = self.settings.period_ns;
        let mut deadline = clock.now_ns() + period;
        while !stop.load(Ordering::Relaxed) {
            clock.sleep_until_ns(deadline);
            let now = clock.now_ns();
            while let Some(cmd) = self.ports.receive()? {
                let torque = self.judge(&cmd, now);
                self.held = torque;
            }
            if self.watchdog_expired(now) && !self.watchdog_tripped {
                self.trip_watchdog();
            }
            let torque = if self.watchdog_tripped {
                None
            } else {
                self.held
            };
            self.integrate(torque)?;
            deadline += period;
            if deadline <= now {
                // Missed whole periods are skipped, not caught up in a burst.
                deadline = now + period - (now - deadline) % period;
            }
        }
        Ok(())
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

    /// Validates and counts one command; returns the torque to apply
    /// (`None`: the safe torque).
    fn judge(&mut self, cmd: &TorqueCommand, now_ns: u64) -> Option<[f64; 2]> {
        self.counters.commands_received += 1;
        let verdict = validate(cmd, self.last_applied, &self.settings);
        self.flags &= !(state_flags::COMMAND_REJECTED | state_flags::TORQUE_SATURATED);
        let c = &mut self.counters;
        match verdict {
            Verdict::Apply(tau, clipped) => {
                c.commands_applied += 1;
                if clipped {
                    c.commands_clipped += 1;
                    self.flags |= state_flags::TORQUE_SATURATED;
                }
                self.last_applied = cmd.sequence;
                self.last_processed = self.last_processed.max(cmd.sequence);
                self.last_command_ns = now_ns;
                self.safe_requested = false;
                if self.watchdog_tripped {
                    self.watchdog_tripped = false;
                    self.flags &= !state_flags::WATCHDOG_TRIPPED;
                    tracing::info!(
                        command_sequence = cmd.sequence,
                        "commands resumed: watchdog cleared"
                    );
                }
                return Some(tau);
            }
            Verdict::Disabled => {
                c.commands_disabled += 1;
                self.last_applied = cmd.sequence;
                self.last_processed = self.last_processed.max(cmd.sequence);
                self.last_command_ns = now_ns;
                self.safe_requested = true;
                return None;
            }
            Verdict::RejectVersion => c.commands_rejected_version += 1,
            Verdict::RejectStale => c.commands_rejected_stale += 1,
            Verdict::RejectNonFinite => c.commands_rejected_nonfinite += 1,
            Verdict::RejectLimit => c.commands_rejected_limit += 1,
        }
        if matches!(verdict, Verdict::RejectNonFinite | Verdict::RejectLimit) {
            self.last_processed = self.last_processed.max(cmd.sequence);
        }
        self.flags |= state_flags::COMMAND_REJECTED;
        None
    }

    fn safe_torque(&self) -> Vector2<f64> {
        match self.settings.safe_torque {
            SafeTorque::Zero => Vector2::zeros(),
            SafeTorque::Damping => -self.plant.state().dq * self.settings.safe_damping_nm_s,
        }
    }

    /// Integrates one sample under `torque` (`None`: the safe torque) and
    /// publishes the new state. On a plant fault, publishes the old state
    /// with FAULT and returns the fault.
    fn integrate(&mut self, torque: Option<[f64; 2]>) -> Result<(), PlantLoopError> {
        let u = match torque {
            Some(tau) => Vector2::new(tau[0], tau[1]),
            None => {
                self.counters.safe_torque_cycles += 1;
                self.safe_torque()
            }
        };
        if let Err(fault) = self.plant.step(&u) {
            self.flags |= state_flags::FAULT;
            self.publish()?;
            return Err(fault.into());
        }
        self.counters.samples += 1;
        self.sequence += 1;
        self.publish()
    }

    fn publish(&mut self) -> Result<(), PlantLoopError> {
        let s = self.plant.state();
        let state = JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: self.flags,
            sequence: self.sequence,
            last_command_sequence: self.last_processed,
            stamp_ns: monotonic_ns(),
            time_s: s.t_s,
            q_rad: [s.q[0], s.q[1]],
            dq_rad_s: [s.dq[0], s.dq[1]],
            contact_force_n: s.lambda[0],
        };
        self.ports.publish(&state)?;
        self.counters.states_published += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(over_limit: OverLimit) -> PlantLoopSettings {
        PlantLoopSettings {
            clocking: Clocking::Follow,
            period_ns: 1_000_000,
            torque_limit_nm: 50.0,
            over_limit,
            safe_torque: SafeTorque::Zero,
            safe_damping_nm_s: 0.0,
            watchdog_periods: 3,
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
            validate(&command(5, [1.0, -2.0]), 4, &s),
            Verdict::Apply([1.0, -2.0], false)
        );
        assert_eq!(
            validate(&command(4, [1.0, 2.0]), 4, &s),
            Verdict::RejectStale
        );
        assert_eq!(
            validate(&command(5, [f64::NAN, 0.0]), 4, &s),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate(&command(5, [0.0, f64::INFINITY]), 4, &s),
            Verdict::RejectNonFinite
        );
        assert_eq!(
            validate(&command(5, [0.0, 50.1]), 4, &s),
            Verdict::RejectLimit
        );
        let mut foreign = command(5, [0.0, 0.0]);
        foreign.layout_version = LAYOUT_VERSION + 1;
        assert_eq!(validate(&foreign, 4, &s), Verdict::RejectVersion);
        let mut off = command(5, [9.0, 9.0]);
        off.flags = 0;
        assert_eq!(validate(&off, 4, &s), Verdict::Disabled);
    }

    #[test]
    fn clipping_keeps_the_sign_and_flags_it() {
        let s = settings(OverLimit::Clip);
        assert_eq!(
            validate(&command(1, [-80.0, 10.0]), 0, &s),
            Verdict::Apply([-50.0, 10.0], true)
        );
    }
}
