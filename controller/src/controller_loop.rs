//! The controller daemon's loop: reads the plant's joint state, runs the
//! control law with its NN, publishes the torque command and the telemetry.
//!
//! Modes:
//!
//! - **lockstep**: no timer. Each cycle waits for the state that answers the
//!   previous command (its `last_command_sequence`), so the pair runs as fast
//!   as the two processes can go and computes exactly what `nncomp sim`
//!   computes. Waiting polls for [`SPIN_NS`], then blocks on the plant's
//!   event; it never spins under SCHED_FIFO for longer than that.
//! - **realtime**: releases on absolute deadlines of `CLOCK_MONOTONIC`, one
//!   per sample period, and uses the newest state that has arrived. A cycle
//!   without a new state is counted stale and publishes nothing (the plant
//!   keeps its last command, and its watchdog takes over if this goes on);
//!   after `lost_after` stale cycles in a row the plant is reported lost.
//!
//! Per cycle nothing is allocated, nothing is locked and nothing is logged;
//! statistics go into preallocated histograms and are logged once per
//! `controller.log_interval_s` of wall time.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector2;
use serde::Serialize;

use nncomp_core::rt::clock::{monotonic_ns, poll_until, Clock, MonotonicClock, SPIN_NS};
use nncomp_core::rt::deadline::{DeadlineCounts, DeadlineSchedule, Staleness, Wakeups};
use nncomp_core::rt::stats::{CycleHistograms, CycleTiming};
use nncomp_core::settings::RunConfig;
use nncomp_core::trajectory::SineTrajectory;
use nncomp_core::transport::{ControllerPorts, Origin, TransportError};
use nncomp_core::wire::{
    command_flags, state_flags, telemetry_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
};

use crate::build::FiveBarLaw;
use crate::control_law::{ControlFault, Measurement};
use crate::phases::{Phase, PhaseChange};
use crate::plausibility::{Implausible, Plausibility};
use crate::settings::{ControllerConfig, Mode, OnPlantLost, OnPlantReturn};
use crate::tracking::{Run, TelemetryIds, Tracker};

/// The controller daemon's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSettings {
    /// Lockstep or real time.
    pub mode: Mode,
    /// Sample period in ns.
    pub period_ns: u64,
    /// Control cycles to run.
    pub cycles: u64,
    /// Start of the error window, s.
    pub window_from_s: f64,
    /// Deadline budget (lateness + execution) in ns.
    pub budget_ns: u64,
    /// Sleep until this long before a deadline, then spin to it (0: off), ns.
    pub spin_margin_ns: u64,
    /// Wake this long before a deadline to warm the caches (0: off), ns.
    pub warm_up_ns: u64,
    /// Stale cycles in a row (real time) after which the plant is lost.
    pub lost_after: u32,
    /// How long a lockstep cycle waits for the plant before it is lost, ns.
    pub lockstep_timeout_ns: u64,
    /// Wall time between two statistics log events, ns.
    pub log_interval_ns: u64,
    /// Keep every sample for a CSV.
    pub record: bool,
    /// Exit or wait when the plant is lost.
    pub on_plant_lost: OnPlantLost,
    /// What a returning plant gets.
    pub on_plant_return: OnPlantReturn,
    /// Bounds of the measurement checks.
    pub plausibility: Plausibility,
    /// Implausible states in a row that stop the run.
    pub implausible_states_to_fault: u32,
}

impl ControllerSettings {
    /// The settings of `c` for a run `run` in `mode`.
    pub fn from_config(
        c: &ControllerConfig,
        run: &RunConfig,
        mode: Mode,
        window_from_s: f64,
        record: bool,
    ) -> Self {
        let period_ns = run.period_ns();
        Self {
            mode,
            period_ns,
            cycles: run.cycle_count(),
            window_from_s,
            budget_ns: if c.budget_us == 0 {
                period_ns
            } else {
                u64::from(c.budget_us) * 1000
            },
            spin_margin_ns: u64::from(c.realtime.spin_margin_us) * 1000,
            warm_up_ns: u64::from(c.warm_up_us) * 1000,
            lost_after: c.lost_after_cycles,
            lockstep_timeout_ns: (c.lockstep_timeout_s * 1e9) as u64,
            log_interval_ns: (c.log_interval_s * 1e9) as u64,
            record,
            on_plant_lost: c.on_plant_lost,
            on_plant_return: c.on_plant_return,
            plausibility: c.plausibility(),
            implausible_states_to_fault: c.implausible_states_to_fault,
        }
    }
}

/// What the controller counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ControllerCounters {
    /// Control cycles computed (commands published).
    pub cycles: u64,
    /// Joint states received.
    pub states_received: u64,
    /// Cycles without a new state (real time).
    pub states_stale: u64,
    /// States refused: wrong magic or layout version.
    pub states_rejected_version: u64,
    /// Cycles whose lateness plus execution exceeded the budget.
    pub deadline_misses: u64,
    /// Whole periods skipped after an overrun.
    pub skipped_periods: u64,
    /// Times the plant was declared lost.
    pub plant_lost_events: u64,
    /// Own commands the plant reported refused (`COMMAND_REJECTED`).
    pub commands_refused: u64,
    /// Cycles that a warm-up ran before (`controller.warm_up_us`).
    pub warm_ups: u64,
    /// States from another publisher than the paired plant's (ignored).
    pub states_foreign: u64,
    /// States not used: off the wall, too fast, or back in time (a
    /// disabled command, the safe torque, went out instead).
    pub states_rejected_implausible: u64,
    /// States used that carried `BRIDGE_ERROR` (a transient fault of the
    /// plant's bridge, answered with a safe-torque sample).
    pub plant_bridge_faults: u64,
    /// Lockstep: samples the plant ran on its own clock between two cycles
    /// (its `sequence` jumped, or the state was held or tripped). Not 0
    /// means the run was not deterministic: the plant ignores
    /// `NO_DEADLINE` (an older or a free-run plant) and its watchdog took
    /// the clock.
    pub plant_own_clock_samples: u64,
}

/// Why the controller stopped on its own.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The law could not compute a torque; the safe command was sent.
    #[error("control fault: {0}")]
    Control(#[from] ControlFault),
    /// No answer from the plant.
    #[error("plant lost: {0}")]
    PlantLost(String),
    /// Too many implausible states in a row.
    #[error("{count} implausible joint states in a row; the last: {why}")]
    Implausible {
        /// How many in a row.
        count: u32,
        /// What was wrong with the last one.
        why: Implausible,
    },
    /// The plant reported a fault.
    #[error("the plant reports a fault (state {sequence})")]
    PlantFault {
        /// Sequence of the faulted state.
        sequence: u64,
    },
}

/// The controller's results: tracking summary, samples, timing, counters.
#[derive(Debug, Clone)]
pub struct ControllerReport {
    /// Tracking summary and samples (as `nncomp sim` gives them).
    pub run: Run,
    /// Timing percentiles over the whole run.
    pub timing: CycleTiming,
    /// Counters.
    pub counters: ControllerCounters,
}

/// Recent commands' stamps, to measure the round trip when a state reports
/// one of them applied.
#[derive(Debug, Clone, Copy, Default)]
struct SentStamps {
    ring: [(u64, u64); 16],
}

impl SentStamps {
    fn remember(&mut self, sequence: u64, stamp_ns: u64) {
        self.ring[(sequence % 16) as usize] = (sequence, stamp_ns);
    }

    fn stamp_of(&self, sequence: u64) -> Option<u64> {
        let (s, t) = self.ring[(sequence % 16) as usize];
        (s == sequence && sequence != 0).then_some(t)
    }
}

/// The controller daemon, generic over its clock so that the deadline
/// accounting can be driven by a fake clock in tests.
pub struct ControllerLoop<C: Clock = MonotonicClock> {
    run: RunConfig,
    trajectory: SineTrajectory,
    clock: C,
    law: FiveBarLaw,
    /// The law's copy that the warm-up runs; its results are thrown away.
    scratch_law: FiveBarLaw,
    /// The last cycle's measurement, for the warm-up.
    last_measurement: Option<Measurement<2, 1>>,
    ports: ControllerPorts,
    settings: ControllerSettings,
    tracker: Tracker,
    counters: ControllerCounters,
    whole: CycleHistograms,
    window: CycleHistograms,
    sent: SentStamps,
    /// Deadline accounting; `None` until the first state arrived.
    schedule: Option<DeadlineSchedule>,
    /// Counts of the schedules before the current one (a plant came back).
    counted_before: DeadlineCounts,
    previous_release_ns: Option<u64>,
    pending: Option<JointState>,
    last_state_sequence: Option<u64>,
    /// Accept any state as the next one (at start, and after the plant was
    /// lost): a restarted plant counts its states from 0 again.
    awaiting_first_state: bool,
    /// The plant's publisher, once paired: states of others are ignored.
    plant: Option<Origin>,
    /// Implausible states in a row, and the time of the last state used.
    implausible_in_row: u32,
    last_used_time_s: Option<f64>,
    command_sequence: u64,
    round_trip_seen: u64,
    last_log_ns: u64,
    /// Misses not yet reported by a (rate-limited) warning.
    misses_unreported: u64,
    /// The NN's freeze has been logged.
    nn_freeze_reported: bool,
    last_miss_warning_ns: Option<u64>,
    /// `NO_DEADLINE` in lockstep (the plant must not take the clock), 0 in
    /// real time.
    deadline_flag: u16,
    last_own_clock_warning_ns: Option<u64>,
}

impl ControllerLoop<MonotonicClock> {
    /// A controller loop on `CLOCK_MONOTONIC` for run `run` along
    /// `trajectory`; allocates everything it will ever need.
    pub fn new(
        run: &RunConfig,
        trajectory: SineTrajectory,
        law: FiveBarLaw,
        ports: ControllerPorts,
        settings: ControllerSettings,
    ) -> Self {
        Self::with_clock(run, trajectory, law, ports, settings, MonotonicClock)
    }
}

impl<C: Clock> ControllerLoop<C> {
    /// A controller loop on `clock`.
    pub fn with_clock(
        run: &RunConfig,
        trajectory: SineTrajectory,
        law: FiveBarLaw,
        ports: ControllerPorts,
        settings: ControllerSettings,
        clock: C,
    ) -> Self {
        let now = clock.now_ns();
        let settings_mode = settings.mode;
        Self {
            run: run.clone(),
            trajectory,
            clock,
            scratch_law: law.clone(),
            law,
            last_measurement: None,
            ports,
            tracker: Tracker::new(
                settings.window_from_s,
                run.sample_period_s,
                settings.cycles,
                settings.record,
            ),
            settings,
            counters: ControllerCounters::default(),
            whole: CycleHistograms::default(),
            window: CycleHistograms::default(),
            sent: SentStamps::default(),
            schedule: None,
            counted_before: DeadlineCounts::default(),
            previous_release_ns: None,
            pending: None,
            last_state_sequence: None,
            awaiting_first_state: true,
            plant: None,
            implausible_in_row: 0,
            last_used_time_s: None,
            // Command sequences start at the monotonic clock, in ns, so that
            // a restarted controller continues above its predecessor and the
            // plant does not refuse its commands as stale (docs/CONTRACT.md).
            command_sequence: monotonic_ns(),
            round_trip_seen: 0,
            last_log_ns: now,
            misses_unreported: 0,
            nn_freeze_reported: false,
            last_miss_warning_ns: None,
            deadline_flag: match settings_mode {
                Mode::Lockstep => command_flags::NO_DEADLINE,
                Mode::Realtime => 0,
            },
            last_own_clock_warning_ns: None,
        }
    }

    /// What the loop counted so far.
    pub fn counters(&self) -> &ControllerCounters {
        &self.counters
    }

    /// Runs the configured number of cycles, or until `stop`. On the way
    /// out (also after an error) it publishes one disabled command, so that
    /// the plant applies its safe torque.
    pub fn run(
        mut self,
        stop: &AtomicBool,
        preset: &str,
    ) -> (ControllerReport, Result<(), ControllerError>) {
        let result = self.run_cycles(stop, self.settings.cycles);
        self.finish(preset, result)
    }

    /// Runs until `until_cycles` cycles have been computed in all (capped at
    /// the configured number), or until `stop`. Can be called again to go
    /// on; the per-cycle path allocates nothing.
    pub fn run_cycles(
        &mut self,
        stop: &AtomicBool,
        until_cycles: u64,
    ) -> Result<(), ControllerError> {
        let until = until_cycles.min(self.settings.cycles);
        match self.settings.mode {
            Mode::Lockstep => self.run_lockstep(stop, until),
            Mode::Realtime => self.run_realtime(stop, until),
        }
    }

    /// Sends the safe command, logs the whole run's statistics and returns
    /// the report together with `result`.
    pub fn finish(
        mut self,
        preset: &str,
        result: Result<(), ControllerError>,
    ) -> (ControllerReport, Result<(), ControllerError>) {
        self.command_safe();
        self.log_window(true);
        // With the contact phases on, a run that completed its cycles
        // without ever making contact fails (one stopped early by a signal
        // is a clean stop, whatever it reached).
        let completed = self.counters.cycles >= self.settings.cycles;
        let result = result.and_then(|()| {
            if !completed {
                return Ok(());
            }
            self.law.check_contact_made().map_err(|e| {
                tracing::error!(error = %e, "no contact made: the run ends with an error");
                ControllerError::from(e)
            })
        });
        let report = ControllerReport {
            timing: self.whole.summary(),
            counters: self.counters,
            run: self
                .tracker
                .finish(preset, &self.run, self.counters.cycles, &self.law),
        };
        (report, result)
    }

    fn run_lockstep(&mut self, stop: &AtomicBool, until: u64) -> Result<(), ControllerError> {
        while self.counters.cycles < until && !stop.load(Ordering::Relaxed) {
            let previous = self.last_state_sequence;
            let Some(state) = self.answer_or_lost(stop)? else {
                return Ok(());
            };
            let start = self.clock.now_ns();
            self.note_own_clock(previous, &state, start);
            self.cycle(&state, start, None)?;
        }
        Ok(())
    }

    /// [`Self::wait_for_answer`], and when the plant is lost meanwhile, what
    /// the `on_plant_lost` policy makes of it; `None` when stopped.
    fn answer_or_lost(&mut self, stop: &AtomicBool) -> Result<Option<JointState>, ControllerError> {
        let since = self.clock.now_ns();
        match self.wait_for_answer(since, stop) {
            Err(ControllerError::PlantLost(why)) => self.plant_lost(why, stop),
            other => other,
        }
    }

    /// The newest state that answers the last command (any state before the
    /// first command), waiting for it; `None` when stopped.
    fn wait_for_answer(
        &mut self,
        since_ns: u64,
        stop: &AtomicBool,
    ) -> Result<Option<JointState>, ControllerError> {
        loop {
            if let Some(state) = self.newest_state()? {
                if self.awaiting_first_state || state.last_command_sequence >= self.command_sequence
                {
                    self.awaiting_first_state = false;
                    return Ok(Some(state));
                }
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let waited = self.clock.now_ns().saturating_sub(since_ns);
            if waited > self.settings.lockstep_timeout_ns {
                if !self.awaiting_first_state {
                    self.counters.plant_lost_events += 1;
                }
                let why = if self.awaiting_first_state {
                    format!("no joint state within {:.1} s", waited as f64 / 1e9)
                } else {
                    format!(
                        "no answer to command {} within {:.1} s",
                        self.command_sequence,
                        waited as f64 / 1e9
                    )
                };
                return Err(ControllerError::PlantLost(why));
            }
            // Spin first; then block on the plant's `state_ready` event (it
            // wakes at once on a publication) for up to 1 ms, and look again
            // at the stop flag and the timeout.
            let spin = SPIN_NS.saturating_sub(waited);
            let mut failure = None;
            let ready = poll_until(spin, monotonic_ns() + spin, || {
                match self.ports.has_state() {
                    Ok(ready) => ready,
                    Err(e) => {
                        failure = Some(e);
                        true
                    }
                }
            });
            if let Some(e) = failure {
                return Err(e.into());
            }
            if !ready {
                self.ports
                    .wait_for_state(std::time::Duration::from_millis(1))?;
            }
        }
    }

    /// Drains the subscriber; the newest valid state newer than the last one
    /// used, if any. Faulted states end the run.
    fn newest_state(&mut self) -> Result<Option<JointState>, ControllerError> {
        let mut newest: Option<(JointState, Origin)> = None;
        while let Some((state, origin)) = self.ports.receive_with_origin()? {
            self.counters.states_received += 1;
            if state.check().is_err() {
                self.counters.states_rejected_version += 1;
                continue;
            }
            if self.plant.is_some_and(|plant| plant != origin) {
                // Another publisher on the joint states: not our plant.
                self.counters.states_foreign += 1;
                continue;
            }
            if state.flags & nncomp_core::wire::state_flags::FAULT != 0 {
                // The final safe command names the faulted state, as it
                // names a state the law refused.
                self.last_state_sequence = Some(state.sequence);
                return Err(ControllerError::PlantFault {
                    sequence: state.sequence,
                });
            }
            let fresh = self.awaiting_first_state
                || self
                    .last_state_sequence
                    .is_none_or(|last| state.sequence > last);
            if fresh && newest.is_none_or(|(n, _)| state.sequence > n.sequence) {
                newest = Some((state, origin));
            }
        }
        Ok(newest.map(|(state, origin)| {
            // The first state used pairs the controller with its plant.
            self.plant.get_or_insert(origin);
            state
        }))
    }

    fn run_realtime(&mut self, stop: &AtomicBool, until: u64) -> Result<(), ControllerError> {
        if self.schedule.is_none() {
            // Wait (without a deadline) for the plant's first state, then
            // start the clock from there.
            let Some(first) = self.answer_or_lost(stop)? else {
                return Ok(());
            };
            self.start_schedule(first);
        }
        while self.counters.cycles < until && !stop.load(Ordering::Relaxed) {
            let Some(mut schedule) = self.schedule else {
                break;
            };
            let deadline = schedule.deadline_ns();
            self.sleep_until(deadline);
            let release = self.clock.now_ns();
            let lateness = schedule.released(release);
            if let Some(prev) = self.previous_release_ns {
                self.record(|h| h.period.record_ns(release.saturating_sub(prev)));
            }
            self.previous_release_ns = Some(release);
            let state = match self.pending.take() {
                Some(s) => Some(s),
                None => self.newest_state()?,
            };
            let lost = match state {
                Some(state) => {
                    schedule.fresh();
                    self.cycle(&state, release, Some(lateness))?;
                    None
                }
                None => match schedule.stale() {
                    Staleness::Tolerated => None,
                    Staleness::Lost(n) => Some(n),
                },
            };
            let now = self.clock.now_ns();
            let execution = now.saturating_sub(release);
            if schedule.finished(lateness, execution, now) {
                self.note_miss(lateness, execution);
            }
            let counts = schedule.counts();
            self.counters.states_stale = self.counted_before.stale + counts.stale;
            self.counters.skipped_periods =
                self.counted_before.skipped_periods + counts.skipped_periods;
            self.schedule = Some(schedule);
            if let Some(n) = lost {
                self.counters.plant_lost_events += 1;
                let why = format!("no new joint state for {n} cycles");
                match self.plant_lost(why, stop)? {
                    Some(state) => {
                        // Start the clock again from the plant's return; the
                        // counts of the old schedule carry over.
                        self.counted_before = DeadlineCounts {
                            stale: self.counters.states_stale,
                            skipped_periods: self.counters.skipped_periods,
                            ..DeadlineCounts::default()
                        };
                        self.start_schedule(state);
                    }
                    None => return Ok(()),
                }
            }
        }
        Ok(())
    }

    /// The plant is lost: command the safe torque, then exit (returns the
    /// error) or wait for a plant to publish again (returns its first state;
    /// `None` if stopped meanwhile). Not real-time: the loop has stopped.
    fn plant_lost(
        &mut self,
        why: String,
        stop: &AtomicBool,
    ) -> Result<Option<JointState>, ControllerError> {
        self.command_safe();
        let alive =
            nncomp_core::transport::peer_alive(self.ports.node(), "plant", self.ports.instance());
        let process = if alive {
            "its process is alive"
        } else {
            "its process is gone"
        };
        if self.settings.on_plant_lost == OnPlantLost::Exit {
            tracing::error!(reason = %why, "plant lost ({process}): safe torque commanded, exiting");
            return Err(ControllerError::PlantLost(format!("{why}; {process}")));
        }
        tracing::warn!(reason = %why, "plant lost ({process}): safe torque commanded, waiting for it");
        self.awaiting_first_state = true;
        // A returning (or new) plant pairs afresh, and its time starts
        // again from 0.
        self.plant = None;
        self.last_used_time_s = None;
        self.implausible_in_row = 0;
        self.last_state_sequence = None;
        loop {
            let since = self.clock.now_ns();
            match self.wait_for_answer(since, stop) {
                Ok(Some(state)) => {
                    let keep = self.settings.on_plant_return == OnPlantReturn::KeepWeights;
                    self.law.reset(keep);
                    tracing::info!(
                        state_sequence = state.sequence,
                        nn_weights_kept = keep,
                        "plant back: the law starts afresh"
                    );
                    return Ok(Some(state));
                }
                Ok(None) => return Ok(None),
                Err(ControllerError::PlantLost(_)) => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// Starts a deadline schedule now, with `first` as the first cycle's state.
    fn start_schedule(&mut self, first: JointState) {
        self.pending = Some(first);
        let s = &self.settings;
        self.schedule = Some(DeadlineSchedule::new(
            self.clock.now_ns(),
            s.period_ns,
            s.budget_ns,
            s.lost_after,
        ));
        self.previous_release_ns = None;
    }

    /// Waits for `deadline` ([`Wakeups`]): with a warm-up, first sleeps to
    /// its time and warms the caches; then sleeps to the deadline, or with a
    /// spin margin to `deadline - margin` and spins the rest (the wake-up
    /// itself costs tens of us on virtual machines).
    fn sleep_until(&mut self, deadline: u64) {
        let s = &self.settings;
        let wakeups = Wakeups::before(deadline, s.warm_up_ns, s.spin_margin_ns);
        if let Some(at) = wakeups.warm_up_at_ns {
            self.clock.sleep_until_ns(at);
            self.warm_up();
        }
        self.clock.sleep_until_ns(wakeups.sleep_to_ns);
        while self.clock.now_ns() < deadline {
            std::hint::spin_loop();
        }
    }

    /// Touches what the next cycle will touch, so that it finds it in the
    /// caches: after a 1 ms sleep the law alone runs 1.6-2x slower at the
    /// median and 4-7x at p99 than back to back (benches/jitter.rs). Runs
    /// the law on the last measurement in a scratch copy (no effect on the
    /// real law) and lets the ports touch their queues without taking or
    /// sending anything. Allocation-free.
    fn warm_up(&mut self) {
        self.ports.warm_up();
        if let Some(meas) = self.last_measurement {
            self.scratch_law.clone_from(&self.law);
            let desired = self.trajectory.at(meas.t_s + self.run.sample_period_s);
            let _ = std::hint::black_box(self.scratch_law.update(&meas, &desired));
            self.counters.warm_ups += 1;
        }
    }

    /// Counts a deadline miss; warns at most once per second, saying how
    /// many misses the warning folds in.
    fn note_miss(&mut self, lateness_ns: u64, execution_ns: u64) {
        self.counters.deadline_misses += 1;
        self.misses_unreported += 1;
        let now = self.clock.now_ns();
        let due = self
            .last_miss_warning_ns
            .is_none_or(|t| now.saturating_sub(t) >= 1_000_000_000);
        if due {
            tracing::warn!(
                misses = self.misses_unreported,
                total_misses = self.counters.deadline_misses,
                lateness_us = lateness_ns as f64 / 1e3,
                execution_us = execution_ns as f64 / 1e3,
                budget_us = self.settings.budget_ns as f64 / 1e3,
                "deadline missed (this warning folds in every miss since the last one)"
            );
            self.misses_unreported = 0;
            self.last_miss_warning_ns = Some(now);
        }
    }

    fn record(&mut self, f: impl Fn(&mut CycleHistograms)) {
        f(&mut self.whole);
        f(&mut self.window);
    }

    /// One control cycle from `state`: law, command, telemetry, statistics.
    /// `lateness_ns` is `None` in lockstep, where there is no deadline.
    fn cycle(
        &mut self,
        state: &JointState,
        release_ns: u64,
        lateness: Option<u64>,
    ) -> Result<(), ControllerError> {
        let lateness_ns = lateness.unwrap_or(0);
        let in_hand_ns = self.clock.now_ns();
        let read_ns = monotonic_ns();
        self.last_state_sequence = Some(state.sequence);
        if state.flags & nncomp_core::wire::state_flags::COMMAND_REJECTED != 0
            && state.last_command_sequence == self.command_sequence
        {
            // The plant refused the last command and applied its safe torque.
            self.counters.commands_refused += 1;
        }
        // The plant clipped the last torque: hold the force integral
        // (anti-windup, when the law's shaping is on).
        self.law
            .note_saturated(state.flags & nncomp_core::wire::state_flags::TORQUE_SATURATED != 0);
        if state.flags & nncomp_core::wire::state_flags::BRIDGE_ERROR != 0 {
            // The plant's bridge had a transient fault before this state.
            self.counters.plant_bridge_faults += 1;
        }
        let q = Vector2::new(state.q_rad[0], state.q_rad[1]);
        if let Some(why) = self.settings.plausibility.check(
            self.law.constraint_error_m(&q),
            state.dq_rad_s,
            state.time_s,
            self.last_used_time_s,
        ) {
            return self.reject_implausible(why);
        }
        self.implausible_in_row = 0;
        self.last_used_time_s = Some(state.time_s);
        let age = read_ns.saturating_sub(state.stamp_ns);
        let round_trip = (state.last_command_sequence > self.round_trip_seen)
            .then(|| self.sent.stamp_of(state.last_command_sequence))
            .flatten()
            .map(|stamp| read_ns.saturating_sub(stamp));
        if round_trip.is_some() {
            self.round_trip_seen = state.last_command_sequence;
        }
        let meas = Measurement {
            t_s: state.time_s,
            q,
            dq: Vector2::new(state.dq_rad_s[0], state.dq_rad_s[1]),
            lambda: nalgebra::Vector1::new(state.contact_force_n),
        };
        let desired = self.trajectory.at(state.time_s);
        self.last_measurement = Some(meas);
        let out = self.law.update(&meas, &desired)?;
        let computed_ns = self.clock.now_ns();
        self.command_sequence += 1;
        let stamp_ns = monotonic_ns();
        let nn_active = self.law.compensator().is_some() && self.law.nn_frozen().is_none();
        if let (Some(reason), false) = (self.law.nn_frozen(), self.nn_freeze_reported) {
            self.nn_freeze_reported = true;
            tracing::warn!(
                reason = ?reason,
                weight_norm = self.law.nn_weight_norm(),
                t_s = state.time_s,
                "NN frozen: its output is zero from now on; the model-based law goes on"
            );
        }
        if let Some(change) = self.law.take_phase_change() {
            log_phase_change(&change);
        }
        // Released (contact lost, `on_loss = "safe"`): a disabled command,
        // the plant's safe torque, from a controller still in charge.
        let enable = if out.phase == Phase::Released {
            command_flags::KEEP_PAIRED
        } else {
            command_flags::ENABLE
        };
        let command = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: enable
                | self.deadline_flag
                | if nn_active {
                    command_flags::NN_ACTIVE
                } else {
                    0
                },
            sequence: self.command_sequence,
            state_sequence: state.sequence,
            stamp_ns,
            torque_nm: [out.u[0], out.u[1]],
        };
        self.ports.publish(&command)?;
        let published_ns = self.clock.now_ns();
        self.sent.remember(command.sequence, stamp_ns);
        let execution = published_ns.saturating_sub(release_ns);
        let sample = self
            .tracker
            .add(state.time_s, &desired, state.contact_force_n, &out);
        // Flagged here from the execution so far; counted by the schedule
        // once the cycle is over. Lockstep cycles have no deadline.
        let missed = lateness.is_some() && lateness_ns + execution > self.settings.budget_ns;
        let mut flags = 0;
        if nn_active {
            flags |= telemetry_flags::NN_ACTIVE;
        }
        if self.law.nn_frozen().is_some() {
            flags |= telemetry_flags::NN_FROZEN;
        }
        if missed {
            flags |= telemetry_flags::DEADLINE_MISSED;
        }
        // The sample's time and phase are the state's and the law's.
        let telemetry = sample.telemetry(&TelemetryIds {
            flags,
            command_sequence: command.sequence,
            state_sequence: state.sequence,
            stamp_ns: monotonic_ns(),
            nn_weight_norm: self.law.nn_weight_norm(),
            wake_lateness_ns: lateness_ns,
            execution_ns: execution,
            contacts_lost: self.law.phases().map_or(0, |p| p.contacts_lost()),
        });
        self.ports.publish_telemetry(&telemetry)?;
        self.counters.cycles += 1;
        self.record(|h| {
            if lateness.is_some() {
                h.wake_lateness.record_ns(lateness_ns);
            }
            h.execution.record_ns(execution);
            h.state_age.record_ns(age);
            h.phase_receive
                .record_ns(in_hand_ns.saturating_sub(release_ns));
            h.phase_law
                .record_ns(computed_ns.saturating_sub(in_hand_ns));
            h.phase_publish
                .record_ns(published_ns.saturating_sub(computed_ns));
        });
        if let Some(rt) = round_trip {
            self.record(|h| h.round_trip.record_ns(rt));
        }
        let now = self.clock.now_ns();
        if now.saturating_sub(self.last_log_ns) >= self.settings.log_interval_ns {
            self.last_log_ns = now;
            self.log_window(false);
        }
        Ok(())
    }

    /// One structured event with the window's statistics (or, at the end,
    /// the whole run's). The only logging the loop does.
    fn log_window(&mut self, whole_run: bool) {
        let h = if whole_run { &self.whole } else { &self.window };
        let t = h.summary();
        let c = &self.counters;
        tracing::info!(
            scope = if whole_run { "run" } else { "window" },
            cycles = c.cycles,
            wake_lateness_p50_us = t.wake_lateness_us.p50,
            wake_lateness_p99_us = t.wake_lateness_us.p99,
            wake_lateness_p999_us = t.wake_lateness_us.p999,
            wake_lateness_max_us = t.wake_lateness_us.max,
            execution_p50_us = t.execution_us.p50,
            execution_p99_us = t.execution_us.p99,
            execution_p999_us = t.execution_us.p999,
            execution_max_us = t.execution_us.max,
            exec_receive_p99_us = t.execution_phases.receive_us.p99,
            exec_law_p99_us = t.execution_phases.law_us.p99,
            exec_publish_p99_us = t.execution_phases.publish_us.p99,
            state_age_p50_us = t.state_age_us.p50,
            round_trip_p50_us = t.round_trip_us.p50,
            round_trip_p99_us = t.round_trip_us.p99,
            period_p99_us = t.period_us.p99,
            period_max_us = t.period_us.max,
            deadline_misses = c.deadline_misses,
            skipped_periods = c.skipped_periods,
            states_stale = c.states_stale,
            "controller timing"
        );
        let timing = timing_window(&t, c, whole_run, self.last_used_time_s.unwrap_or(0.0));
        if let Err(e) = self.ports.publish_timing(&timing) {
            tracing::warn!(error = %e, "could not publish the timing statistics");
        }
        self.window.reset();
    }

    /// Lockstep: counts and reports the samples the plant ran on its own
    /// between the state used before (`previous`) and `state` (a jump of
    /// its `sequence`, or a held or tripped state): the plant took the
    /// clock, so the run is no longer deterministic. Warns at most once a
    /// second. Allocation-free.
    fn note_own_clock(&mut self, previous: Option<u64>, state: &JointState, now_ns: u64) {
        let jumped = previous.map_or(0, |p| state.sequence.saturating_sub(p + 1));
        let took_clock = state.has(state_flags::TORQUE_HELD | state_flags::WATCHDOG_TRIPPED);
        if jumped == 0 && !took_clock {
            return;
        }
        self.counters.plant_own_clock_samples += jumped.max(1);
        let due = self
            .last_own_clock_warning_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= 1_000_000_000);
        if due {
            self.last_own_clock_warning_ns = Some(now_ns);
            tracing::warn!(
                state_sequence = state.sequence,
                samples = self.counters.plant_own_clock_samples,
                "the plant stepped on its own clock between two lockstep cycles: this run is \
                 not deterministic (a plant that ignores NO_DEADLINE, or a free-run plant)"
            );
        }
    }

    /// Publishes one command without ENABLE: the plant applies its safe torque.
    /// A state that is not plausible is not used: the cycle commands the
    /// safe torque instead (a disabled command, which the plant answers so
    /// that a lockstep run goes on), counts it, and stops the run after
    /// `implausible_states_to_fault` in a row. Allocation-free.
    fn reject_implausible(&mut self, why: Implausible) -> Result<(), ControllerError> {
        self.counters.states_rejected_implausible += 1;
        self.implausible_in_row += 1;
        if self.implausible_in_row >= self.settings.implausible_states_to_fault {
            return Err(ControllerError::Implausible {
                count: self.implausible_in_row,
                why,
            });
        }
        // The safe torque for this cycle; the controller stays paired.
        self.publish_disabled(command_flags::KEEP_PAIRED | self.deadline_flag);
        self.counters.cycles += 1;
        Ok(())
    }

    /// The sign-off: a disabled command without `KEEP_PAIRED`, after which
    /// the plant applies its safe torque and may pair with another
    /// controller.
    fn command_safe(&mut self) {
        self.publish_disabled(0);
    }

    /// Publishes one disabled command with `flags` (no ENABLE).
    fn publish_disabled(&mut self, flags: u16) {
        self.command_sequence += 1;
        let command = TorqueCommand {
            magic: TorqueCommand::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence: self.command_sequence,
            state_sequence: self.last_state_sequence.unwrap_or(0),
            stamp_ns: monotonic_ns(),
            torque_nm: [0.0; 2],
        };
        if let Err(e) = self.ports.publish(&command) {
            tracing::error!(error = %e, "could not publish the final safe command");
        }
    }
}

/// Says a change of contact phase in the log: a lost contact as a warning,
/// the rest as information.
/// The wire form of one `controller timing` event (service `timing`).
fn timing_window(
    t: &nncomp_core::rt::stats::CycleTiming,
    c: &ControllerCounters,
    whole_run: bool,
    time_s: f64,
) -> nncomp_core::wire::TimingWindow {
    use nncomp_core::wire::{timing_flags, TimingPercentiles, TimingWindow};
    let p = |q: &nncomp_core::rt::stats::Percentiles| TimingPercentiles {
        p50_us: q.p50,
        p99_us: q.p99,
        p999_us: q.p999,
        max_us: q.max,
    };
    TimingWindow {
        magic: TimingWindow::MAGIC,
        layout_version: LAYOUT_VERSION,
        flags: if whole_run {
            timing_flags::WHOLE_RUN
        } else {
            0
        },
        cycles: c.cycles,
        stamp_ns: monotonic_ns(),
        time_s,
        wake_lateness: p(&t.wake_lateness_us),
        execution: p(&t.execution_us),
        state_age: p(&t.state_age_us),
        round_trip: p(&t.round_trip_us),
        period: p(&t.period_us),
        deadline_misses: c.deadline_misses,
        skipped_periods: c.skipped_periods,
        states_stale: c.states_stale,
    }
}

fn log_phase_change(change: &PhaseChange) {
    let (from, to) = (change.from, change.to);
    match (from, to) {
        (Phase::Transfer | Phase::Contact, Phase::Approach | Phase::Released) => tracing::warn!(
            from = ?from,
            to = ?to,
            t_s = change.t_s,
            force_n = change.force_n,
            "contact lost"
        ),
        _ => tracing::info!(
            from = ?from,
            to = ?to,
            t_s = change.t_s,
            force_n = change.force_n,
            "contact phase"
        ),
    }
}
