//! The [`IDLE_CLOCK`] check: what an idle plant side publishes, before the
//! checker commands anything.
//!
//! A follow-clocked plant stands still (its `sequence` does not move) and
//! republishes its state every 10 ms (the contract; [`REPUBLISH_LIMIT_NS`]
//! is the accepted median). A free-run plant's `sequence` advances by one
//! per sample period by itself; then the median interval between
//! consecutive samples must match `--period-ms` within
//! [`PERIOD_TOLERANCE`]. The clocking found decides the trip window of the
//! watchdog check.

use super::session::{Received, Session};
use super::stats::median;
use super::{CheckResult, Clocking, IDLE_CLOCK, PERIOD_TOLERANCE, REPUBLISH_LIMIT_NS};

/// How long the idle plant is watched, ns (at least; 50 periods if longer).
const IDLE_WINDOW_NS: u64 = 300_000_000;

/// A free-run plant advances at least this share of the periods of the
/// window (periods lost to stalls of a busy machine are skipped by the
/// plant, not caught up).
const FREE_RUN_MIN_SHARE: f64 = 0.25;

/// One state seen while idle: its `sequence` and `stamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Seen {
    pub sequence: u64,
    pub stamp_ns: u64,
}

/// Judges the states of an idle window of `window_ns` from a plant of
/// sample period `period_ns`: the clocking found and the result.
pub(crate) fn classify(seen: &[Seen], window_ns: u64, period_ns: u64) -> (Clocking, CheckResult) {
    let ms = |ns: f64| ns / 1e6;
    let window_ms = window_ns / 1_000_000;
    if seen.len() < 2 {
        return (
            Clocking::Unknown,
            CheckResult::fail(
                IDLE_CLOCK,
                format!(
                    "{} state(s) in {window_ms} ms without commands: an idle follow plant republishes every 10 ms, a free-run one publishes every period",
                    seen.len()
                ),
            )
            .with("states", seen.len()),
        );
    }
    let first = seen[0];
    let last = seen[seen.len() - 1];
    let advance = last.sequence.saturating_sub(first.sequence);
    let expected = window_ns as f64 / period_ns as f64;
    let intervals = |only_consecutive: bool| -> Vec<f64> {
        seen.windows(2)
            .filter(|w| !only_consecutive || w[1].sequence == w[0].sequence + 1)
            .map(|w| w[1].stamp_ns.saturating_sub(w[0].stamp_ns) as f64)
            .collect()
    };
    if advance == 0 {
        let iv = intervals(false);
        let med = median(&iv).unwrap_or(f64::INFINITY);
        let max = iv.iter().copied().fold(0.0, f64::max);
        let passed = med <= REPUBLISH_LIMIT_NS as f64;
        let detail = format!(
            "follow clocking: idle, republished every {:.1} ms (median of {}, max {:.1} ms; contract 10 ms, accepted <= {} ms)",
            ms(med),
            iv.len(),
            ms(max),
            REPUBLISH_LIMIT_NS / 1_000_000
        );
        let result = CheckResult::judged(IDLE_CLOCK, passed, detail)
            .with("clocking", Clocking::Follow.as_str())
            .with("republish_median_ms", ms(med))
            .with("republish_max_ms", ms(max))
            .with("states", seen.len());
        return (Clocking::Follow, result);
    }
    if advance as f64 >= FREE_RUN_MIN_SHARE * expected {
        let iv = intervals(true);
        let med = median(&iv).unwrap_or(f64::INFINITY);
        let period = period_ns as f64;
        let passed = (med - period).abs() <= PERIOD_TOLERANCE * period;
        let detail = format!(
            "free-run clocking: sequence advanced {advance} times in {window_ms} ms; sample period {:.3} ms (median of {}; --period-ms {:.3}, accepted within {:.0} %)",
            ms(med),
            iv.len(),
            ms(period),
            PERIOD_TOLERANCE * 100.0
        );
        let result = CheckResult::judged(IDLE_CLOCK, passed, detail)
            .with("clocking", Clocking::FreeRun.as_str())
            .with("period_median_ms", ms(med))
            .with("samples", advance);
        return (Clocking::FreeRun, result);
    }
    (
        Clocking::Unknown,
        CheckResult::fail(
            IDLE_CLOCK,
            format!(
                "sequence advanced {advance} times in {window_ms} ms without commands: neither follow (0) nor free-run (about {expected:.0})"
            ),
        )
        .with("samples", advance),
    )
}

/// Watches the idle plant and judges it; records the clocking found.
pub(crate) fn check(session: &mut Session) -> CheckResult {
    let window = IDLE_WINDOW_NS.max(50 * session.opts.period_ns);
    let seen: Vec<Received> = match session.watch(window, |_| false) {
        Ok(seen) => seen,
        Err(e) => return CheckResult::fail(IDLE_CLOCK, e.to_string()),
    };
    let seen: Vec<Seen> = seen
        .iter()
        .map(|r| Seen {
            sequence: r.state.sequence,
            stamp_ns: r.state.stamp_ns,
        })
        .collect();
    let (clocking, result) = classify(&seen, window, session.opts.period_ns);
    session.clocking = clocking;
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn states(n: u64, every_ns: u64, advance: u64) -> Vec<Seen> {
        (0..n)
            .map(|i| Seen {
                sequence: 7 + i * advance,
                stamp_ns: 1_000 * MS + i * every_ns,
            })
            .collect()
    }

    #[test]
    fn a_republishing_plant_is_follow_and_judged_on_its_median() {
        let (c, r) = classify(&states(18, 16 * MS, 0), 300 * MS, MS);
        assert_eq!(c, Clocking::Follow);
        assert!(r.passed, "{}", r.detail);
        assert_eq!(r.figures["republish_median_ms"], 16.0);
        let (c, r) = classify(&states(10, 30 * MS, 0), 300 * MS, MS);
        assert_eq!(c, Clocking::Follow);
        assert!(!r.passed);
    }

    #[test]
    fn a_ticking_plant_is_free_run_and_judged_on_its_period() {
        let (c, r) = classify(&states(300, MS, 1), 300 * MS, MS);
        assert_eq!(c, Clocking::FreeRun);
        assert!(r.passed, "{}", r.detail);
        let (_, r) = classify(&states(150, 2 * MS, 1), 300 * MS, MS);
        assert!(!r.passed, "a 2 ms period is not --period-ms 1");
    }

    #[test]
    fn silence_or_a_slow_drift_is_neither() {
        let (c, r) = classify(&states(1, MS, 0), 300 * MS, MS);
        assert_eq!(c, Clocking::Unknown);
        assert!(!r.passed);
        let (c, r) = classify(&states(10, 30 * MS, 1), 300 * MS, MS);
        assert_eq!(c, Clocking::Unknown);
        assert!(!r.passed);
    }
}
