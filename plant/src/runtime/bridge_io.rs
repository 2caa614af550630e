//! One sample through the bridge, and the state it publishes:
//! docs/CONTRACT.md, "Bridge faults" and "Flags".
//!
//! A transient fault costs one sample of safe torque (counted in
//! `bridge_transient_faults`, flagged `BRIDGE_ERROR`); a failed read is
//! followed at once by one more sample with the safe torque (follow), so
//! that every command is still answered by a state that was really
//! measured. A fatal fault, a non-finite reading, or
//! [`MAX_TRANSIENT_IN_ROW`] transient ones in a row publish the last good
//! state with `FAULT` and stop.

use nncomp_core::rt::clock::monotonic_ns;
use nncomp_core::wire::state_flags;

use super::{PlantRuntime, RuntimeError, Torque};
use crate::bridge::{Bridge, Fault, MAX_TRANSIENT_IN_ROW};

impl<B: Bridge<N>, const N: usize> PlantRuntime<B, N> {
    /// The safe torque for the state of the last reading (the damping uses
    /// `q'` at the start of the sample), plus the bridge's holding torque
    /// against gravity ([`Bridge::holding_torque`]).
    pub(super) fn safe_torque(&self) -> [f64; N] {
        let mut tau = self
            .settings
            .safe_torque
            .torque(self.settings.safe_damping_nm_s, self.last.dq_rad_s);
        for (t, g) in tau.iter_mut().zip(self.bridge.holding_torque()) {
            *t += g;
        }
        tau
    }

    /// Sets the per-sample flags for a sample that runs `torque`.
    fn begin_sample(&mut self, torque: Torque<N>) {
        self.flags &= !(state_flags::BRIDGE_ERROR | state_flags::TORQUE_HELD);
        if matches!(torque, Torque::Held(_)) {
            self.flags |= state_flags::TORQUE_HELD;
        }
    }

    /// One sample in follow clocking: writes `torque`, reads the new state
    /// and publishes it. A failed read is followed at once by one sample
    /// with the safe torque, so that the published state is measured and
    /// answers the command.
    pub(super) fn sample(&mut self, torque: Torque<N>) -> Result<(), RuntimeError> {
        self.begin_sample(torque);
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
    pub(super) fn free_run_sample(&mut self, torque: Torque<N>) -> Result<(), RuntimeError> {
        self.begin_sample(torque);
        self.write(torque)?;
        if self.read()? {
            self.sequence += 1;
            self.publish()
        } else {
            self.safe_next = true;
            Ok(())
        }
    }

    /// Writes `torque` (or the safe torque) to the bridge and counts the
    /// sample's kind. A transient fault writes the safe torque instead.
    fn write(&mut self, torque: Torque<N>) -> Result<(), RuntimeError> {
        let tau = match torque {
            Torque::Command(tau) => tau,
            Torque::Held(tau) => {
                self.counters.held_cycles += 1;
                tau
            }
            Torque::Safe => {
                self.counters.safe_torque_cycles += 1;
                self.safe_torque()
            }
        };
        match self.bridge.write(tau) {
            Ok(()) => Ok(()),
            Err(Fault::Transient(_)) => {
                self.transient()?;
                if !matches!(torque, Torque::Safe) {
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
                self.flags = (self.flags & !(state_flags::IN_CONTACT | state_flags::WRENCH_VALID))
                    | m.flags();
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
    /// caller stops; `run` writes the safe torque and deactivates).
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

    /// Publishes the last good reading with the current flags.
    pub(super) fn publish(&mut self) -> Result<(), RuntimeError> {
        let state = self.last.joint_state(
            self.flags,
            self.sequence,
            self.last_processed,
            monotonic_ns(),
        );
        self.ports.publish(&state)?;
        self.counters.states_published += 1;
        Ok(())
    }
}
