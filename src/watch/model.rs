//! What `nncomp watch` shows, computed from the samples it receives: the
//! latest telemetry, the position and force errors over the last second of
//! the run's time (RMS and a sparkline), the controller's last timing
//! window, and counts from the plant's state flags. No terminal here, so
//! it is tested on its own.

use std::collections::VecDeque;

use crate::transport::Recorded;
use crate::wire::{state_flags, telemetry_flags, JointState, Telemetry, TimingWindow};

/// The span of run time the RMS and the sparklines cover, s.
pub const WINDOW_S: f64 = 1.0;
/// Bars of a sparkline.
pub const SPARK_BARS: usize = 48;

/// Counts from the plant's joint states (its flags), since the view started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantCounts {
    /// New states seen (republications not counted).
    pub states: u64,
    /// Times `WATCHDOG_TRIPPED` went from clear to set.
    pub watchdog_trips: u64,
    /// States reporting a refused command.
    pub commands_rejected: u64,
    /// States reporting a clipped torque.
    pub torque_saturated: u64,
    /// States reporting a held torque (the hold stage).
    pub torque_held: u64,
    /// States reporting a transient bridge fault.
    pub bridge_errors: u64,
    /// Whether the last state reported contact.
    pub in_contact: bool,
    /// Whether a state carried `FAULT`.
    pub fault: bool,
}

/// The view's state.
#[derive(Debug, Clone, Default)]
pub struct Dashboard {
    /// The newest telemetry sample.
    pub telemetry: Option<Telemetry>,
    /// The newest timing window.
    pub timing: Option<TimingWindow>,
    /// The timing window before it (its counts are the run's totals, so
    /// the last window's own are the difference).
    previous_timing: Option<TimingWindow>,
    /// The newest joint state.
    pub state: Option<JointState>,
    /// Plant counts.
    pub plant: PlantCounts,
    /// Telemetry samples received.
    pub samples: u64,
    /// Telemetry samples flagged `DEADLINE_MISSED`.
    pub deadline_missed: u64,
    /// `(time_s, e_p, force error)` of the last [`WINDOW_S`] of run time.
    recent: VecDeque<(f64, f64, f64)>,
}

/// Root mean square of `values`; 0 for none.
fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

impl Dashboard {
    /// Takes one sample.
    pub fn add(&mut self, sample: &Recorded) {
        match sample {
            Recorded::Telemetry(t) => self.add_telemetry(t),
            Recorded::Timing(w) => {
                // A restarted controller counts from 0 again.
                let restarted = self.timing.is_some_and(|last| w.cycles < last.cycles);
                self.previous_timing = if restarted { None } else { self.timing };
                self.timing = Some(*w);
            }
            Recorded::State(s) => self.add_state(s),
            Recorded::Command(_) => {}
        }
    }

    fn add_telemetry(&mut self, t: &Telemetry) {
        self.samples += 1;
        if t.flags & telemetry_flags::DEADLINE_MISSED != 0 {
            self.deadline_missed += 1;
        }
        if self
            .telemetry
            .is_some_and(|last| t.time_s + 1e-9 < last.time_s)
        {
            // The run restarted (a new controller): forget the old window.
            self.recent.clear();
        }
        self.telemetry = Some(*t);
        // The first free task coordinate: the five-bar's position along the wall.
        self.recent.push_back((t.time_s, t.e_p[0], t.force_error_n));
        while self
            .recent
            .front()
            .is_some_and(|&(time, _, _)| time < t.time_s - WINDOW_S)
        {
            self.recent.pop_front();
        }
    }

    fn add_state(&mut self, s: &JointState) {
        let last = self.state;
        if last.is_some_and(|l| l.sequence == s.sequence) {
            return;
        }
        let p = &mut self.plant;
        p.states += 1;
        let was_tripped = last.is_some_and(|l| l.flags & state_flags::WATCHDOG_TRIPPED != 0);
        if s.flags & state_flags::WATCHDOG_TRIPPED != 0 && !was_tripped {
            p.watchdog_trips += 1;
        }
        let count = |bit: u16| u64::from(s.flags & bit != 0);
        p.commands_rejected += count(state_flags::COMMAND_REJECTED);
        p.torque_saturated += count(state_flags::TORQUE_SATURATED);
        p.torque_held += count(state_flags::TORQUE_HELD);
        p.bridge_errors += count(state_flags::BRIDGE_ERROR);
        p.in_contact = s.flags & state_flags::IN_CONTACT != 0;
        p.fault |= s.flags & state_flags::FAULT != 0;
        self.state = Some(*s);
    }

    /// The last timing window's own counts (deadline misses, skipped
    /// periods, stale states): the newest window's run totals less those
    /// of the window before it. `None` until two windows have come (the
    /// first one seen carries the totals of the run so far:
    /// [`Self::timing`]).
    pub fn window_counts(&self) -> Option<(u64, u64, u64)> {
        let (w, p) = (self.timing?, self.previous_timing?);
        Some((
            w.deadline_misses.saturating_sub(p.deadline_misses),
            w.skipped_periods.saturating_sub(p.skipped_periods),
            w.states_stale.saturating_sub(p.states_stale),
        ))
    }

    /// RMS of the position error over the last [`WINDOW_S`], m.
    pub fn position_rms(&self) -> f64 {
        rms(self.recent.iter().map(|r| r.1))
    }

    /// RMS of the force error over the last [`WINDOW_S`], N.
    pub fn force_rms(&self) -> f64 {
        rms(self.recent.iter().map(|r| r.2))
    }

    /// The window's `|value|` in [`SPARK_BARS`] bins of equal run time,
    /// each the bin's largest, scaled by `scale` (to integer units).
    fn spark(&self, value: impl Fn(&(f64, f64, f64)) -> f64, scale: f64) -> Vec<u64> {
        let mut bars = vec![0u64; SPARK_BARS];
        let Some(&(newest, _, _)) = self.recent.back() else {
            return bars;
        };
        let start = newest - WINDOW_S;
        for r in &self.recent {
            let k = (((r.0 - start) / WINDOW_S) * SPARK_BARS as f64) as usize;
            let v = (value(r).abs() * scale).round() as u64;
            let bar = &mut bars[k.min(SPARK_BARS - 1)];
            *bar = (*bar).max(v);
        }
        bars
    }

    /// Sparkline of `|e_p|` in um.
    pub fn position_spark(&self) -> Vec<u64> {
        self.spark(|r| r.1, 1e6)
    }

    /// Sparkline of `|force error|` in mN.
    pub fn force_spark(&self) -> Vec<u64> {
        self.spark(|r| r.2, 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{Checked, LAYOUT_VERSION, MAX_JOINTS};

    fn telemetry(t: f64, e_p: f64, f: f64) -> Telemetry {
        Telemetry {
            magic: Telemetry::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags: 0,
            command_sequence: (t * 1000.0) as u64 + 1,
            state_sequence: (t * 1000.0) as u64,
            stamp_ns: 0,
            time_s: t,
            joint_count: 2,
            task_count: 1,
            r_p: [0.0; MAX_JOINTS],
            r_pd: [0.0; MAX_JOINTS],
            e_p: crate::wire::padded([e_p]),
            s: [0.0; MAX_JOINTS],
            lambda_n: 0.0,
            lambda_d_n: 0.0,
            force_error_n: f,
            v_nm: [0.0; MAX_JOINTS],
            u_nm: [0.0; MAX_JOINTS],
            nn_weight_norm: 0.0,
            wake_lateness_ns: 0,
            execution_ns: 0,
            phase: 3,
            contacts_lost: 0,
        }
    }

    fn state(sequence: u64, flags: u16) -> JointState {
        JointState {
            magic: JointState::MAGIC,
            layout_version: LAYOUT_VERSION,
            flags,
            sequence,
            last_command_sequence: 0,
            stamp_ns: 0,
            time_s: 0.0,
            joint_count: 2,
            reserved: 0,
            q_rad: crate::wire::padded([0.0; 2]),
            dq_rad_s: crate::wire::padded([0.0; 2]),
            contact_force_n: 0.0,
            wrench: [0.0; 6],
        }
    }

    #[test]
    fn the_rms_covers_the_last_second_of_run_time_only() {
        let mut d = Dashboard::default();
        // 2 s at 1 kHz: 1 mm error in the first second, 2 mm in the second.
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let e = if t < 1.0 { 1e-3 } else { 2e-3 };
            d.add(&Recorded::Telemetry(telemetry(t, e, -0.5)));
        }
        assert!(
            (d.position_rms() - 2e-3).abs() < 1e-12,
            "{}",
            d.position_rms()
        );
        assert!((d.force_rms() - 0.5).abs() < 1e-12);
        let spark = d.position_spark();
        assert_eq!(spark.len(), SPARK_BARS);
        assert!(spark.iter().all(|&b| b == 2000), "{spark:?}");
        assert_eq!(d.samples, 2000);
    }

    #[test]
    fn a_restarted_run_starts_a_new_window() {
        let mut d = Dashboard::default();
        for k in 0..500 {
            d.add(&Recorded::Telemetry(telemetry(
                5.0 + k as f64 * 1e-3,
                1e-3,
                0.0,
            )));
        }
        d.add(&Recorded::Telemetry(telemetry(0.0, 3e-3, 0.0)));
        assert!((d.position_rms() - 3e-3).abs() < 1e-15);
    }

    #[test]
    fn the_last_window_s_misses_are_its_own_not_the_run_s_total() {
        let window = |misses: u64, stale: u64, time_s: f64| TimingWindow {
            magic: 0,
            layout_version: 0,
            flags: 0,
            cycles: (time_s * 1000.0) as u64,
            stamp_ns: 0,
            time_s,
            wake_lateness: Default::default(),
            execution: Default::default(),
            state_age: Default::default(),
            round_trip: Default::default(),
            period: Default::default(),
            deadline_misses: misses,
            skipped_periods: misses / 2,
            states_stale: stale,
        };
        let mut d = Dashboard::default();
        d.add(&Recorded::Timing(window(40, 7, 1.0)));
        assert_eq!(d.window_counts(), None, "one window: only the run's totals");
        d.add(&Recorded::Timing(window(43, 7, 2.0)));
        assert_eq!(d.window_counts(), Some((3, 1, 0)));
        d.add(&Recorded::Timing(window(43, 9, 3.0)));
        assert_eq!(d.window_counts(), Some((0, 0, 2)));
        // A new controller counts from 0.
        d.add(&Recorded::Timing(window(1, 0, 1.0)));
        assert_eq!(d.window_counts(), None);
    }

    #[test]
    fn plant_counts_come_from_new_states_only() {
        let mut d = Dashboard::default();
        let w = state_flags::WATCHDOG_TRIPPED;
        for (seq, flags) in [
            (0, 0),
            (1, w),
            (1, w),
            (2, w),
            (3, 0),
            (4, w | state_flags::IN_CONTACT),
        ] {
            d.add(&Recorded::State(state(seq, flags)));
        }
        assert_eq!(d.plant.states, 5, "the republished state 1 counts once");
        assert_eq!(d.plant.watchdog_trips, 2, "two rising edges");
        assert!(d.plant.in_contact);
        assert!(!d.plant.fault);
    }
}
