//! The [`WATCHDOG_UNDER_FOREIGN_TRAFFIC`] check: a second publisher's
//! commands neither feed the watchdog nor stretch the hold stage nor slow
//! the plant's own clock (docs/CONTRACT.md, "Watchdog" and "Pairing").
//!
//! Each try: a priming command (which pairs the plant with the checker),
//! then the checker's controller goes silent (its node alive, its ports
//! open) while a second publisher of this process ([`CommandSender`]) sends
//! valid-looking commands at [`FOREIGN_PERIOD_NS`] (1 kHz), numbered as the
//! checker would number its next ones (the priming's + 1, + 2, ...), for
//! [`traffic_ns`] after the priming. Judged:
//!
//! - no state answers a foreign command (`last_command_sequence` stays the
//!   priming's) and none clears WATCHDOG_TRIPPED once set;
//! - the first WATCHDOG_TRIPPED state comes at most `watchdog + hold + 1`
//!   periods (plus one period for the plant's
//!   wake-up) after the state answering the priming (their `stamp_ns`, as
//!   the watchdog check measures): the hold stage is bounded in wall time;
//!   and not before `watchdog + hold - 1` periods: a foreign command
//!   changes nothing, so it does not end the hold stage early either;
//! - while tripped, the plant's own clock keeps at least [`MIN_KEPT`] of its
//!   periods: the `sequence` advance from the first tripped state to the
//!   newest state seen during the traffic, against the periods between
//!   their stamps (free-run and follow both tick at the period then);
//! - the checker's next own command, numbered above the foreign ones, is
//!   applied and clears the trip.
//!
//! The timing is judged on the median of [`TRIES`] tries (the machines are
//! noisy VMs); a foreign command answered, a trip cleared by one, or a try
//! without a trip fails the check whatever the median. A try whose
//! priming answer or first tripped state the checker did not see (it fell
//! behind by more than its subscriber's 4 states) measures nothing and is
//! made again, at most [`MAX_DISCARDED`] times.

use crate::rt::clock::monotonic_ns;
use crate::wire::{command_flags, state_flags};

use super::sender::CommandSender;
use super::session::{Received, Session};
use super::stats::median;
use super::watchdog::trip_window_ns;
use super::{CheckResult, WATCHDOG_UNDER_FOREIGN_TRAFFIC};

const NAME: &str = WATCHDOG_UNDER_FOREIGN_TRAFFIC;

/// Tries judged.
pub(crate) const TRIES: usize = 3;
/// Tries discarded at most before the check gives up.
const MAX_DISCARDED: usize = 3;
/// The foreign publisher's period, ns.
pub(crate) const FOREIGN_PERIOD_NS: u64 = 1_000_000;
/// Share of the periods the tripped plant's clock must keep.
pub(crate) const MIN_KEPT: f64 = 0.9;
/// Spin while watching, ns.
const SPIN_NS: u64 = 50_000;

/// How long the foreign traffic lasts after the priming, ns: 300 ms, or
/// the trip bound plus 100 periods if longer.
pub(crate) fn traffic_ns(trip_periods: u32, period_ns: u64) -> u64 {
    300_000_000u64.max((u64::from(trip_periods) + 101) * period_ns)
}

/// The share of periods kept from `first` (the first tripped state) to
/// `last`: the `sequence` advance over the periods between their stamps;
/// `None` if less than one period lies between them.
pub(crate) fn kept_share(first: (u64, u64), last: (u64, u64), period_ns: u64) -> Option<f64> {
    let (s0, t0) = first;
    let (s1, t1) = last;
    let periods = (t1.saturating_sub(t0) as f64 / period_ns as f64).round();
    (periods >= 1.0).then(|| s1.saturating_sub(s0) as f64 / periods)
}

/// One try.
#[derive(Debug, Clone, PartialEq, Default)]
struct Try {
    /// The checker missed the priming answer or the first tripped state.
    discarded: bool,
    /// Trip time from the priming answer's stamp, ns; `None`: no trip.
    trip_ns: Option<u64>,
    /// States with TORQUE_HELD seen before the trip.
    held_seen: usize,
    /// Share of periods kept while tripped.
    kept: Option<f64>,
    /// Sequence advance and periods of that share.
    ticks: u64,
    periods: f64,
    /// Foreign commands sent, and the longest gap between two, ns.
    foreign_sent: u64,
    foreign_gap_ns: u64,
    /// Hard failures: a foreign command answered, the trip cleared without
    /// the checker's command, the checker's command not applied.
    problems: Vec<String>,
}

/// Runs the check.
pub(crate) fn check(session: &mut Session) -> CheckResult {
    match run(session) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(NAME, e),
    }
}

fn one_try(session: &mut Session, foreign: &CommandSender) -> Result<Try, String> {
    let opts = session.opts.clone();
    let period = opts.period_ns;
    let (primed, answer) = session.prime()?;
    let p = primed.sequence();
    let known = session.provably_first(&answer, p);
    // Everything after the priming answer: kept from the wait, then drained.
    let mut states: Vec<Received> = session.kept_after(answer.state.sequence);
    let end = primed.send_ns + traffic_ns(opts.trip_periods(), period);
    let mut next_send = monotonic_ns();
    let mut sequence = p;
    let mut sent = 0u64;
    let mut last_sent_ns = 0u64;
    let mut gap = 0u64;
    let mut sign = 1.0;
    loop {
        if session.interrupted() {
            return Err("interrupted by a signal".into());
        }
        let now = monotonic_ns();
        if now >= end {
            break;
        }
        if now >= next_send {
            sequence += 1;
            let t = sign * opts.torque_nm;
            sign = -sign;
            let mut command = Session::raw(sequence, command_flags::ENABLE, [t, t]);
            command.stamp_ns = now;
            command.state_sequence = states
                .last()
                .map_or(answer.state.sequence, |r| r.state.sequence);
            foreign.publish(&command)?;
            if sent > 0 {
                gap = gap.max(now - last_sent_ns);
            }
            sent += 1;
            last_sent_ns = now;
            next_send += FOREIGN_PERIOD_NS;
            if next_send <= now {
                // Missed sends are skipped, not caught up.
                next_send = now + FOREIGN_PERIOD_NS;
            }
        }
        states.extend(session.drain().map_err(|e| e.to_string())?);
        session
            .pause(SPIN_NS, next_send.min(end))
            .map_err(|e| e.to_string())?;
    }
    states.extend(session.drain().map_err(|e| e.to_string())?);
    // The checker's own commands go above every foreign one from now on.
    session.skip_past(sequence);
    let mut t = Try {
        foreign_sent: sent,
        foreign_gap_ns: gap,
        ..Try::default()
    };
    if let Some(r) = states.iter().find(|r| r.state.last_command_sequence != p) {
        t.problems.push(format!(
            "a foreign command was answered: sample {} has last_command_sequence {} (the priming's is {p})",
            r.state.sequence, r.state.last_command_sequence
        ));
    }
    let tripped_at = states
        .iter()
        .position(|r| r.has(state_flags::WATCHDOG_TRIPPED));
    if let Some(i) = tripped_at {
        let tripped = states[i];
        // The sample before it must have been seen, untripped (or be the
        // priming answer itself).
        let before = tripped.state.sequence.checked_sub(1);
        let first_seen = before.is_some_and(|b| {
            (b == answer.state.sequence && !answer.has(state_flags::WATCHDOG_TRIPPED))
                || states[..i].iter().any(|r| r.state.sequence == b)
        });
        if !known || !first_seen {
            return finish(
                session,
                Try {
                    discarded: true,
                    ..t
                },
            );
        }
        t.trip_ns = Some(tripped.state.stamp_ns.saturating_sub(answer.state.stamp_ns));
        t.held_seen = states[..i]
            .iter()
            .filter(|r| r.has(state_flags::TORQUE_HELD))
            .count();
        if let Some(r) = states[i..]
            .iter()
            .find(|r| !r.has(state_flags::WATCHDOG_TRIPPED))
        {
            t.problems.push(format!(
                "WATCHDOG_TRIPPED cleared without a command of the checker (sample {}, flags {})",
                r.state.sequence,
                r.flag_names()
            ));
        }
        let last = states[states.len() - 1];
        t.ticks = last.state.sequence.saturating_sub(tripped.state.sequence);
        t.periods = (last.state.stamp_ns.saturating_sub(tripped.state.stamp_ns) as f64
            / period as f64)
            .round();
        t.kept = kept_share(
            (tripped.state.sequence, tripped.state.stamp_ns),
            (last.state.sequence, last.state.stamp_ns),
            period,
        );
    } else if !known {
        return finish(
            session,
            Try {
                discarded: true,
                ..t
            },
        );
    }
    finish(session, t)
}

/// Ends a try: the checker's own next command must be applied and answered
/// (it clears the trip).
fn finish(session: &mut Session, mut t: Try) -> Result<Try, String> {
    let command = session.valid();
    let sent = session.send(command).map_err(|e| e.to_string())?;
    let k = sent.sequence();
    match session.answer(&sent).map_err(|e| e.to_string())? {
        None => t.problems.push(format!(
            "the checker's command {k} after the traffic was not answered"
        )),
        Some(a) => {
            if let Some(p) = session.answer_problem(&a, k) {
                t.problems.push(format!(
                    "the checker's command {k} after the traffic was answered with {p}"
                ));
            }
        }
    }
    Ok(t)
}

fn run(session: &mut Session) -> Result<CheckResult, String> {
    let opts = session.opts.clone();
    let foreign = CommandSender::open(&opts.instance)
        .map_err(|e| format!("a second controller's ports could not be opened: {e}"))?;
    let mut tries = Vec::with_capacity(TRIES);
    let mut discarded = 0;
    while tries.len() < TRIES && discarded < MAX_DISCARDED {
        let t = one_try(session, &foreign)?;
        if t.discarded {
            discarded += 1;
        } else {
            tries.push(t);
        }
    }
    drop(foreign);
    if tries.is_empty() {
        return Ok(CheckResult::fail(
            NAME,
            format!("{discarded} tries discarded: the checker fell behind every time and missed the priming answer or the first tripped sample (is the machine overloaded?)"),
        ));
    }
    let ms = |ns: f64| ns / 1e6;
    let period = opts.period_ns;
    let (earliest, bound) = trip_window_ns(opts.trip_periods(), period);
    let trips: Vec<f64> = tries
        .iter()
        .map(|t| t.trip_ns.map_or(f64::INFINITY, |n| n as f64))
        .collect();
    let med = median(&trips).unwrap_or(f64::INFINITY);
    let kept: Vec<f64> = tries.iter().map(|t| t.kept.unwrap_or(0.0)).collect();
    let kept_med = median(&kept).unwrap_or(0.0);
    let mut problems = Vec::new();
    for (i, t) in tries.iter().enumerate() {
        if t.trip_ns.is_none() {
            problems.push(format!(
                "try {}: no WATCHDOG_TRIPPED within {:.0} ms of silence under foreign traffic (do foreign commands feed the watchdog?)",
                i + 1,
                ms(traffic_ns(opts.trip_periods(), period) as f64)
            ));
        }
        for p in &t.problems {
            problems.push(format!("try {}: {p}", i + 1));
        }
    }
    if med.is_finite() && med > bound as f64 {
        problems.push(format!(
            "median trip {:.2} ms after the priming answer, later than {:.2} ms (watchdog {} + hold {} + 1 periods of {:.3} ms, plus one period of wake-up): the hold stage is not bounded in wall time",
            ms(med),
            ms(bound as f64),
            opts.watchdog_periods,
            opts.hold_periods,
            ms(period as f64)
        ));
    }
    if med < earliest as f64 {
        problems.push(format!(
            "median trip {:.2} ms after the priming answer, before {:.2} ms (watchdog {} + hold {} - 1 periods): the hold stage ended early (a foreign command changes nothing)",
            ms(med),
            ms(earliest as f64),
            opts.watchdog_periods,
            opts.hold_periods,
        ));
    }
    let slow_clock = med.is_finite() && kept_med < MIN_KEPT;
    if slow_clock {
        problems.push(format!(
            "while tripped under foreign traffic the plant kept {:.0} % of its periods (median; at least {:.0} %): foreign commands slow its clock",
            kept_med * 100.0,
            MIN_KEPT * 100.0
        ));
    }
    let shown = |f: &dyn Fn(&Try) -> String| -> String {
        tries.iter().map(f).collect::<Vec<_>>().join(", ")
    };
    let detail = format!(
        "tripped {} ms after the priming answer (median {}; accepted {:.2} to {:.2} ms: watchdog {} + hold {} - 1 to + 1 periods of {:.3} ms, + one period of wake-up), {} held state(s) seen before; while tripped kept {} of the periods (median {:.1} %); foreign commands sent {} at 1 kHz (longest gap {} ms), none answered{}; {} clocking",
        shown(&|t| t.trip_ns.map_or("none".into(), |n| format!("{:.2}", ms(n as f64)))),
        if med.is_finite() { format!("{:.2} ms", ms(med)) } else { "never".into() },
        ms(earliest as f64),
        ms(bound as f64),
        opts.watchdog_periods,
        opts.hold_periods,
        ms(period as f64),
        shown(&|t| t.held_seen.to_string()),
        shown(&|t| format!("{}/{:.0}", t.ticks, t.periods)),
        kept_med * 100.0,
        shown(&|t| t.foreign_sent.to_string()),
        shown(&|t| format!("{:.1}", ms(t.foreign_gap_ns as f64))),
        if discarded > 0 {
            format!(" ({discarded} more tries discarded: the checker fell behind)")
        } else {
            String::new()
        },
        session.clocking.as_str()
    );
    let result = if problems.is_empty() {
        CheckResult::pass(NAME, detail)
    } else {
        CheckResult::fail(NAME, format!("{}; measured: {detail}", problems.join("; ")))
    };
    let json_ms =
        |v: Option<u64>| v.map_or(serde_json::Value::Null, |n| serde_json::json!(ms(n as f64)));
    Ok(result
        .with(
            "trip_ms",
            tries.iter().map(|t| json_ms(t.trip_ns)).collect::<Vec<_>>(),
        )
        .with(
            "trip_median_ms",
            if med.is_finite() {
                serde_json::json!(ms(med))
            } else {
                serde_json::Value::Null
            },
        )
        .with(
            "trip_window_ms",
            vec![ms(earliest as f64), ms(bound as f64)],
        )
        .with(
            "kept",
            tries
                .iter()
                .map(|t| {
                    t.kept
                        .map_or(serde_json::Value::Null, |k| serde_json::json!(k))
                })
                .collect::<Vec<_>>(),
        )
        .with("kept_median", kept_med)
        // Whether the clock's share is the check's only problem: every
        // other condition (no foreign command answered, every try tripped
        // within the window, the checker's command cleared it) held.
        .with("slow_clock_only", slow_clock && problems.len() == 1)
        .with(
            "foreign_sent",
            tries.iter().map(|t| t.foreign_sent).collect::<Vec<_>>(),
        )
        .with("discarded", discarded))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_traffic_lasts_300_ms_or_the_trip_bound_and_100_periods() {
        assert_eq!(traffic_ns(23, 1_000_000), 300_000_000);
        assert_eq!(traffic_ns(23, 10_000_000), 1_240_000_000);
    }

    #[test]
    fn the_kept_share_is_the_sequence_advance_per_period() {
        const MS: u64 = 1_000_000;
        assert_eq!(kept_share((10, 0), (287, 277 * MS), MS), Some(1.0));
        let half = kept_share((10, 0), (148, 276 * MS + MS / 3), MS).unwrap();
        assert!((half - 0.5).abs() < 1e-9, "{half}");
        assert_eq!(kept_share((10, 0), (10, MS / 3), MS), None);
    }
}
