//! The controller daemon's loop: reads the plant's joint state, runs the
//! control law with its NN, publishes the torque command and the telemetry.
//!
//! Modes:
//!
//! - **lockstep**: no timer. Each cycle waits for the state that answers the
//!   previous command (its `last_command_sequence`), so the pair runs as fast
//!   as the two processes can go and computes exactly what `nncomp sim`
//!   computes. Waiting polls for
//!   [`SPIN_NS`](nncomp_core::rt::clock::SPIN_NS), then blocks on the plant's
//!   event; it never spins under SCHED_FIFO for longer than that.
//! - **realtime**: releases on absolute deadlines of `CLOCK_MONOTONIC`, one
//!   per sample period, and uses the newest state that has arrived. A cycle
//!   without a new state is counted stale and publishes nothing (the plant
//!   keeps its last command, and its watchdog takes over if this goes on);
//!   after `lost_after` stale cycles in a row the plant is reported lost.
//!
//! The two modes are policies around one control cycle, as ros2_control's
//! `read; update; write` sits inside a separate timing policy. Each part is
//! a module:
//!
//! ```text
//! inbox        intake: drain the joint states; wrong layout, foreign, faulted, old; pairing
//! lockstep     no timer: wait for the answer to the last command; a plant on its own clock
//! realtime     absolute deadlines, warm-up and spin; stale cycles, deadline misses
//! cycle        one cycle: measure, law, publish, account
//! supervision  the plant lost (exit or wait), implausible states, the safe command
//! stats        counters, histograms of the run and of the window, round trips, the timing event
//! ```
//!
//! Per cycle nothing is allocated, nothing is locked and nothing is logged;
//! statistics go into preallocated histograms and are logged once per
//! `controller.log_interval_s` of wall time. Rare events (a deadline miss,
//! a plant on its own clock) warn at most once a second; the NN's freeze
//! and each change of contact phase are logged once.

mod cycle;
#[cfg(test)]
mod fixtures;
mod inbox;
mod lockstep;
mod realtime;
mod stats;
mod supervision;

use std::sync::atomic::AtomicBool;

use nncomp_core::rt::clock::{monotonic_ns, Clock, MonotonicClock};
use nncomp_core::rt::deadline::{DeadlineCounts, DeadlineSchedule};
use nncomp_core::rt::stats::CycleTiming;
use nncomp_core::settings::RunConfig;
use nncomp_core::transport::{ControllerPorts, Origin, TransportError};
use nncomp_core::wire::{command_flags, JointState, WireError};

use crate::control_law::ControlFault;
use crate::cycle_law::CycleLaw;
use crate::plausibility::Implausible;
use crate::settings::Mode;
use crate::tracking::{Run, Tracker};

pub use crate::settings::ControllerSettings;
pub use stats::ControllerCounters;

use stats::{Histograms, RoundTrips, Throttle, WARN_INTERVAL_NS};

/// The five-bar's joint count, the paper's controller's. A loop's own is
/// its law's ([`CycleLaw::JOINTS`]): a joint state of another
/// `joint_count` is refused (counted in `states_rejected_joint_count`,
/// warned about naming both counts), and every command carries it.
pub const JOINT_COUNT: u32 = 2;

/// The target of every log event of the loop, whichever module says it:
/// the one it has always logged under, which `RUST_LOG` directives name.
const LOG_TARGET: &str = module_path!();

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
    /// Too many commands in a row refused by the plant.
    #[error(
        "the plant refused {count} commands in a row (COMMAND_REJECTED, {total} in all; the last \
         asked for up to {last_torque_nm:.3} N m, within controller.torque_limit_nm = \
         {limit_nm} N m): the plant's torque limit is probably lower than the controller's; set \
         controller.torque_limit_nm to the plant's (plant.torque_limit_nm, or the bridge's), \
         docs/BRIDGE.md"
    )]
    Refused {
        /// How many in a row.
        count: u32,
        /// How many in the run.
        total: u64,
        /// The largest `|tau_i|` of the last command refused, N m.
        last_torque_nm: f64,
        /// The controller's torque limit, N m.
        limit_nm: f64,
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
    /// What the loop counted: cycles, states refused, misses, losses.
    pub counters: ControllerCounters,
}

/// The controller daemon around the law `L` of any robot (chosen once at
/// load: the five-bar's, a URDF arm's), generic over its clock so that the
/// deadline accounting can be driven by a fake clock in tests.
pub struct ControllerLoop<L: CycleLaw, C: Clock = MonotonicClock> {
    run: RunConfig,
    clock: C,
    /// The law with its desired motion.
    law: L,
    /// The law's copy that the warm-up runs; its results are thrown away.
    scratch_law: L,
    /// The last cycle's joint state, for the warm-up.
    last_used_state: Option<JointState>,
    ports: ControllerPorts,
    settings: ControllerSettings,
    tracker: Tracker,
    counters: ControllerCounters,
    /// Timing of the whole run and of the current log window.
    histograms: Histograms,
    /// Stamps of recent commands, for the round trip.
    round_trips: RoundTrips,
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
    /// The plant's `time_s` of the first state used (at the start, and
    /// after the plant came back): the law's time origin, so that the
    /// desired motion starts at its beginning whatever the plant's clock
    /// reads (docs/CONTRACT.md, "The controller's time").
    time_origin_s: f64,
    command_sequence: u64,
    /// The first sequence this controller sends: a state's
    /// `last_command_sequence` below it answers another controller.
    first_command_sequence: u64,
    /// The highest `last_command_sequence` of a state taken in: each
    /// command's answer (applied or refused) is counted once.
    last_answered: u64,
    /// Refused commands in a row, and those not yet in a (rate-limited)
    /// warning.
    refused_in_row: u32,
    refusals_unreported: u64,
    refusal_warning: Throttle,
    /// The largest `|tau_i|` of the last enabled command, N m.
    last_torque_nm: f64,
    /// The hint about deadline misses on a shared machine was logged.
    miss_hint_given: bool,
    /// The statistics log event, once per `log_interval_ns`.
    log_due: Throttle,
    /// Misses not yet reported by a (rate-limited) warning.
    misses_unreported: u64,
    /// The NN's freeze has been logged.
    nn_freeze_reported: bool,
    miss_warning: Throttle,
    /// `NO_DEADLINE` in lockstep (the plant must not take the clock), 0 in
    /// real time.
    deadline_flag: u16,
    own_clock_warning: Throttle,
    /// The last joint state refused for its joint count, for the warning
    /// and for the reason of a lost plant.
    joint_count_refusal: Option<WireError>,
    joint_count_warning: Throttle,
}

impl<L: CycleLaw> ControllerLoop<L, MonotonicClock> {
    /// A controller loop on `CLOCK_MONOTONIC` for run `run` under `law`
    /// (with its desired motion); allocates everything it will ever need.
    pub fn new(
        run: &RunConfig,
        law: L,
        ports: ControllerPorts,
        settings: ControllerSettings,
    ) -> Self {
        Self::with_clock(run, law, ports, settings, MonotonicClock)
    }
}

impl<L: CycleLaw, C: Clock> ControllerLoop<L, C> {
    /// A controller loop on `clock`.
    pub fn with_clock(
        run: &RunConfig,
        law: L,
        ports: ControllerPorts,
        settings: ControllerSettings,
        clock: C,
    ) -> Self {
        let now = clock.now_ns();
        let settings_mode = settings.mode;
        // Command sequences start at the monotonic clock, in ns, so that
        // a restarted controller continues above its predecessor and the
        // plant does not refuse its commands as stale (docs/CONTRACT.md).
        let command_sequence = monotonic_ns();
        Self {
            run: run.clone(),
            clock,
            tracker: law.tracker(
                settings.window_from_s,
                run.sample_period_s,
                settings.cycles,
                settings.record,
            ),
            scratch_law: law.clone(),
            law,
            last_used_state: None,
            ports,
            log_due: Throttle::since(settings.log_interval_ns, now),
            settings,
            counters: ControllerCounters::default(),
            histograms: Histograms::default(),
            round_trips: RoundTrips::default(),
            schedule: None,
            counted_before: DeadlineCounts::default(),
            previous_release_ns: None,
            pending: None,
            last_state_sequence: None,
            awaiting_first_state: true,
            plant: None,
            implausible_in_row: 0,
            last_used_time_s: None,
            time_origin_s: 0.0,
            command_sequence,
            first_command_sequence: command_sequence + 1,
            last_answered: 0,
            refused_in_row: 0,
            refusals_unreported: 0,
            refusal_warning: Throttle::new(WARN_INTERVAL_NS),
            last_torque_nm: 0.0,
            miss_hint_given: false,
            misses_unreported: 0,
            nn_freeze_reported: false,
            miss_warning: Throttle::new(WARN_INTERVAL_NS),
            deadline_flag: match settings_mode {
                Mode::Lockstep => command_flags::NO_DEADLINE,
                Mode::Realtime => 0,
            },
            own_clock_warning: Throttle::new(WARN_INTERVAL_NS),
            joint_count_refusal: None,
            joint_count_warning: Throttle::new(WARN_INTERVAL_NS),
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
                tracing::error!(
                    target: LOG_TARGET,
                    error = %e,
                    "no contact made: the run ends with an error"
                );
                ControllerError::from(e)
            })
        });
        let report = ControllerReport {
            timing: self.histograms.whole().summary(),
            counters: self.counters,
            run: self
                .tracker
                .finish(preset, &self.run, self.counters.cycles, &self.law.tally()),
        };
        (report, result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::{ControllerConfig, OnPlantLost, OnPlantReturn};

    #[test]
    fn the_loop_s_settings_are_the_config_s_keys_in_ns() {
        let mut c = ControllerConfig {
            lost_after_cycles: 7,
            lockstep_timeout_s: 1.5,
            log_interval_s: 0.25,
            warm_up_us: 40,
            on_plant_lost: OnPlantLost::Wait,
            on_plant_return: OnPlantReturn::KeepWeights,
            implausible_states_to_fault: 3,
            ..ControllerConfig::default()
        };
        c.realtime.spin_margin_us = 20;
        let run = RunConfig {
            duration_s: 2.0,
            sample_period_s: 0.0005,
            ..RunConfig::default()
        };
        let s = ControllerSettings::from_config(&c, &run, Mode::Lockstep, 0.5, true);
        assert_eq!(s.mode, Mode::Lockstep);
        assert_eq!((s.period_ns, s.cycles), (500_000, 4000));
        assert_eq!(s.budget_ns, 500_000, "budget 0: the period");
        assert_eq!((s.spin_margin_ns, s.warm_up_ns), (20_000, 40_000));
        assert_eq!(s.lost_after, 7);
        assert_eq!(s.lockstep_timeout_ns, 1_500_000_000);
        assert_eq!(s.log_interval_ns, 250_000_000);
        assert_eq!((s.window_from_s, s.record), (0.5, true));
        assert_eq!(s.on_plant_lost, OnPlantLost::Wait);
        assert_eq!(s.on_plant_return, OnPlantReturn::KeepWeights);
        assert_eq!(s.plausibility, c.plausibility());
        assert_eq!(s.implausible_states_to_fault, 3);
        c.budget_us = 800;
        let s = ControllerSettings::from_config(&c, &run, Mode::Realtime, 0.0, false);
        assert_eq!(s.budget_ns, 800_000);
    }
}
