//! Timing statistics of a loop, kept in preallocated HDR histograms
//! (`hdrhistogram` records without allocating once created): one set for the
//! whole run and one for the current logging window.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Largest value a histogram holds, in ns (100 s); larger values are clamped.
const HIGHEST_NS: u64 = 100_000_000_000;

/// Percentiles of one quantity, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest value seen.
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

/// A histogram of durations in ns with 3 significant digits from 1 ns to
/// 100 s.
#[derive(Debug, Clone)]
pub struct DurationHistogram(Histogram<u64>);

impl Default for DurationHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl DurationHistogram {
    /// Allocates the buckets (the only allocation it ever makes).
    pub fn new() -> Self {
        Self(Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid histogram bounds"))
    }

    /// Records one duration. Real-time safe: no allocation.
    pub fn record_ns(&mut self, ns: u64) {
        self.0.saturating_record(ns.clamp(1, HIGHEST_NS));
    }

    /// Empties the histogram without freeing it.
    pub fn reset(&mut self) {
        self.0.reset();
    }

    /// Number of values recorded.
    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// p50, p99, p99.9 and max in us (zeros when empty).
    pub fn percentiles(&self) -> Percentiles {
        if self.0.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            p50: us(self.0.value_at_quantile(0.5)),
            p99: us(self.0.value_at_quantile(0.99)),
            p999: us(self.0.value_at_quantile(0.999)),
            max: us(self.0.max()),
            count: self.0.len(),
        }
    }
}

/// The five timed quantities of a control cycle, and the three phases the
/// execution time splits into.
#[derive(Debug, Clone, Default)]
pub struct CycleHistograms {
    /// Release time minus deadline.
    pub wake_lateness: DurationHistogram,
    /// Release to command published.
    pub execution: DurationHistogram,
    /// Plant's stamp of the state to the controller's read of it.
    pub state_age: DurationHistogram,
    /// Command's stamp to the read of the first state reporting it applied.
    pub round_trip: DurationHistogram,
    /// Release to release.
    pub period: DurationHistogram,
    /// Execution, phase 1: release to the newest state in hand (draining the
    /// subscriber).
    pub phase_receive: DurationHistogram,
    /// Execution, phase 2: state in hand to torque computed (the law, eqs.
    /// 24-41, and the trajectory).
    pub phase_law: DurationHistogram,
    /// Execution, phase 3: torque computed to command published (loan, copy,
    /// send and the plant's wake-up event).
    pub phase_publish: DurationHistogram,
}

impl CycleHistograms {
    /// Empties all of them.
    pub fn reset(&mut self) {
        self.wake_lateness.reset();
        self.execution.reset();
        self.state_age.reset();
        self.round_trip.reset();
        self.period.reset();
        self.phase_receive.reset();
        self.phase_law.reset();
        self.phase_publish.reset();
    }

    /// Their percentiles, for the summary.
    pub fn summary(&self) -> CycleTiming {
        CycleTiming {
            wake_lateness_us: self.wake_lateness.percentiles(),
            execution_us: self.execution.percentiles(),
            state_age_us: self.state_age.percentiles(),
            round_trip_us: self.round_trip.percentiles(),
            period_us: self.period.percentiles(),
            execution_phases: ExecutionPhases {
                receive_us: self.phase_receive.percentiles(),
                law_us: self.phase_law.percentiles(),
                publish_us: self.phase_publish.percentiles(),
            },
        }
    }
}

/// Percentiles of the execution's three phases, in us: where a slow cycle
/// spent its time. Their sum per cycle is the execution time, but their
/// percentiles do not add up.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecutionPhases {
    /// See [`CycleHistograms::phase_receive`].
    pub receive_us: Percentiles,
    /// See [`CycleHistograms::phase_law`].
    pub law_us: Percentiles,
    /// See [`CycleHistograms::phase_publish`].
    pub publish_us: Percentiles,
}

/// Percentiles of the five quantities and the execution's phases, in us.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CycleTiming {
    /// See [`CycleHistograms::wake_lateness`].
    pub wake_lateness_us: Percentiles,
    /// See [`CycleHistograms::execution`].
    pub execution_us: Percentiles,
    /// See [`CycleHistograms::state_age`].
    pub state_age_us: Percentiles,
    /// See [`CycleHistograms::round_trip`].
    pub round_trip_us: Percentiles,
    /// See [`CycleHistograms::period`].
    pub period_us: Percentiles,
    /// The execution split into its phases (absent from summaries written
    /// before it existed).
    #[serde(default)]
    pub execution_phases: ExecutionPhases,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_match_a_sorted_reference_within_the_resolution() {
        // A deterministic pseudo-random spread over six decades.
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut values = Vec::new();
        let mut h = DurationHistogram::new();
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = 1 + (x % 1000) * 10u64.pow((x >> 40) as u32 % 6);
            values.push(v);
            h.record_ns(v);
        }
        values.sort_unstable();
        let p = h.percentiles();
        for (q, got_us) in [(0.5, p.p50), (0.99, p.p99), (0.999, p.p999), (1.0, p.max)] {
            let rank = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
            let want = values[rank - 1] as f64 / 1000.0;
            assert!(
                (got_us - want).abs() <= want * 1e-3 + 1e-3,
                "q = {q}: histogram {got_us} us, sorted {want} us"
            );
        }
        assert_eq!(p.count, 20_000);
    }

    #[test]
    fn reset_empties_and_keeps_working() {
        let mut h = DurationHistogram::new();
        h.record_ns(5_000);
        h.reset();
        assert_eq!(h.count(), 0);
        assert_eq!(h.percentiles(), Percentiles::default());
        h.record_ns(7_000);
        let max = h.percentiles().max;
        assert!((max - 7.0).abs() <= 7.0e-3, "{max}");
    }
}
