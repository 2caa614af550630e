//! The refusal checks. Each starts with a priming command (a known state:
//! answered, applied, no flags), then sends one bad command.
//!
//! - Refused for its values ([`REJECTS_NAN`], [`REJECTS_INF`],
//!   [`REJECTS_OVER_LIMIT`]): the answering state must have
//!   `last_command_sequence` equal to the bad command's sequence (processed,
//!   so answered) and COMMAND_REJECTED, and must not show the torque
//!   applied: no FAULT, the state not turned non-finite, and for the
//!   over-limit torque, the velocity change over the answering sample far
//!   from what that torque causes (measured against the plant's response to
//!   the valid commands of the answers check).
//! - Refused and not answered ([`IGNORES_STALE`], [`IGNORES_WRONG_MAGIC`],
//!   [`IGNORES_WRONG_VERSION`]): a new sample must show COMMAND_REJECTED
//!   and `last_command_sequence` must stay that of the priming command.
//! - [`SEQUENCE_BOUND`] (validation check 2a): a valid command more than
//!   [`MAX_SEQUENCE_STEP`] ahead of the priming is refused and not answered
//!   like the above, and moves nothing: the priming's + 1 is applied and
//!   answered after it.

use super::session::{Abort, Received, Sent, Session};
use super::stats::{equivalent_torque, finite, sub};
use super::{
    CheckResult, APPLIES_TORQUE_LIMIT, IGNORES_STALE, IGNORES_WRONG_MAGIC, IGNORES_WRONG_VERSION,
    REJECTS_INF, REJECTS_NAN, REJECTS_OVER_LIMIT, SEQUENCE_BOUND,
};
use crate::wire::{
    command_flags, state_flags, Checked, JointState, TorqueCommand, LAYOUT_VERSION,
    MAX_SEQUENCE_STEP,
};

/// A command refused for its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ValueFault {
    /// NaN on joint 2 (joint 1 has a valid small torque).
    Nan,
    /// +inf on joint 1 (joint 2 has a valid small torque).
    Inf,
    /// Just over the limit on both joints, along (1, 1).
    OverLimit,
}

impl ValueFault {
    fn name(self) -> &'static str {
        match self {
            Self::Nan => REJECTS_NAN,
            Self::Inf => REJECTS_INF,
            Self::OverLimit => REJECTS_OVER_LIMIT,
        }
    }
}

/// A command refused and not answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ignored {
    /// Sequence equal to the last applied, then one below it.
    Stale,
    /// `JointState`'s magic instead of `TorqueCommand`'s.
    WrongMagic,
    /// Layout version `LAYOUT_VERSION + 1` (4).
    WrongVersion,
}

impl Ignored {
    fn name(self) -> &'static str {
        match self {
            Self::Stale => IGNORES_STALE,
            Self::WrongMagic => IGNORES_WRONG_MAGIC,
            Self::WrongVersion => IGNORES_WRONG_VERSION,
        }
    }
}

/// Whether the torque of a refused command shows in the state after it;
/// `Some(reason)` if it does.
pub(crate) fn applied_anyway(
    fault: ValueFault,
    before: Option<&Received>,
    answer: &Received,
    response: Option<[f64; 2]>,
    over_limit_nm: f64,
) -> (Option<String>, Option<f64>) {
    if answer.has(state_flags::FAULT) {
        return (
            Some("the plant set FAULT: it tried to apply the torque".into()),
            None,
        );
    }
    let before_finite = before.is_some_and(Received::finite);
    if before_finite && !answer.finite() {
        return (
            Some("the state became non-finite: the torque was applied".into()),
            None,
        );
    }
    if fault != ValueFault::OverLimit {
        return (None, None);
    }
    let (Some(before), Some(r)) = (before, response) else {
        return (None, None);
    };
    let delta = sub(answer.dq(), before.dq());
    if !finite(delta) {
        return (None, None);
    }
    let equivalent = equivalent_torque(delta, r);
    if equivalent > 0.5 * over_limit_nm {
        (
            Some(format!(
                "the velocity changed as under {equivalent:.2} N m along the command: the refused torque was applied anyway"
            )),
            Some(equivalent),
        )
    } else {
        (None, Some(equivalent))
    }
}

/// Runs one value-refusal check.
pub(crate) fn check_value(session: &mut Session, fault: ValueFault) -> CheckResult {
    let name = fault.name();
    match run_value(session, fault) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(name, e),
    }
}

fn run_value(session: &mut Session, fault: ValueFault) -> Result<CheckResult, String> {
    let name = fault.name();
    session.prime()?;
    let small = session.valid_torque()[0];
    let over = session.opts.over_limit_nm();
    let torque = match fault {
        ValueFault::Nan => [small, f64::NAN],
        ValueFault::Inf => [f64::INFINITY, small],
        ValueFault::OverLimit => [over, over],
    };
    let command = session.enabled(torque);
    let sent = session.send(command).map_err(|e| e.to_string())?;
    let k = sent.sequence();
    let asked = format!("torque [{}, {}] N m", torque[0], torque[1]);
    let Some(answer) = session.answer(&sent).map_err(|e| e.to_string())? else {
        let stayed = session.newest().map_or("no state".into(), |r| {
            r.state.last_command_sequence.to_string()
        });
        return Ok(CheckResult::fail(
            name,
            format!(
                "{asked} (sequence {k}) not answered within {} ms: last_command_sequence stayed {stayed}; a command refused for its values is processed and answered",
                session.answer_timeout_ns() / 1_000_000
            ),
        ));
    };
    let before = answer
        .state
        .sequence
        .checked_sub(1)
        .and_then(|p| session.with_sequence(p));
    let (applied, equivalent) =
        applied_anyway(fault, before.as_ref(), &answer, session.response, over);
    let mut problems = Vec::new();
    if answer.state.last_command_sequence != k {
        problems.push(format!(
            "answered with last_command_sequence {} instead of {k}",
            answer.state.last_command_sequence
        ));
    }
    if !answer.has(state_flags::COMMAND_REJECTED) {
        let mut p = "COMMAND_REJECTED not set".to_owned();
        if answer.has(state_flags::TORQUE_SATURATED) {
            p.push_str(" (TORQUE_SATURATED instead: the plant clips; the checker expects over_limit = reject)");
        }
        problems.push(p);
    }
    if let Some(reason) = &applied {
        problems.push(reason.clone());
    }
    let effect = match (fault, equivalent) {
        (ValueFault::OverLimit, Some(e)) => format!("; velocity change as under {e:.3} N m"),
        (ValueFault::OverLimit, None) => {
            "; whether it was applied cannot be told from the state".into()
        }
        _ => String::new(),
    };
    let detail = format!(
        "{asked} (sequence {k}): answered by sample {} with flags {}{effect}",
        answer.state.sequence,
        answer.flag_names()
    );
    let mut result = if problems.is_empty() {
        CheckResult::pass(name, format!("refused and answered: {detail}"))
    } else {
        CheckResult::fail(name, format!("{}: {detail}", problems.join("; ")))
    }
    .with(
        "latency_us",
        answer.at_ns.saturating_sub(sent.send_ns) as f64 / 1e3,
    );
    if let Some(e) = equivalent {
        result = result.with("equivalent_torque_nm", e);
    }
    Ok(result)
}

/// [`APPLIES_TORQUE_LIMIT`]: after a priming command, one command at the
/// controller's torque limit on joint 1 (a small torque on joint 2) must
/// be answered without COMMAND_REJECTED and without TORQUE_SATURATED: a
/// bridge whose own limit is below the controller's fails, naming both.
/// A priming command follows at once, so the limit acts for one sample.
pub(crate) fn check_limit(session: &mut Session) -> CheckResult {
    let name = APPLIES_TORQUE_LIMIT;
    let run = |session: &mut Session| -> Result<CheckResult, String> {
        session.prime()?;
        let limit = session.opts.torque_limit_nm;
        let small = session.valid_torque()[1];
        let torque = [limit, small];
        let command = session.enabled(torque);
        let sent = session.send(command).map_err(|e| e.to_string())?;
        let k = sent.sequence();
        let asked = format!(
            "torque [{}, {}] N m, at the controller's torque limit (--torque-limit, \
             controller.torque_limit_nm = {limit} N m)",
            torque[0], torque[1]
        );
        let answer = session.answer(&sent).map_err(|e| e.to_string())?;
        // Back to a small torque at once, whatever the answer.
        let _ = session.prime();
        let Some(answer) = answer else {
            return Ok(CheckResult::fail(
                name,
                format!("{asked} (sequence {k}) not answered"),
            ));
        };
        let detail = format!(
            "{asked} (sequence {k}): answered by sample {} with flags {}",
            answer.state.sequence,
            answer.flag_names()
        );
        let why = if answer.has(state_flags::COMMAND_REJECTED) {
            Some("refused (COMMAND_REJECTED)")
        } else if answer.has(state_flags::TORQUE_SATURATED) {
            Some("clipped (TORQUE_SATURATED)")
        } else {
            None
        };
        Ok(match why {
            None => CheckResult::pass(name, format!("applied: {detail}")),
            Some(what) => CheckResult::fail(
                name,
                format!(
                    "{what}: the plant's torque limit is below the controller's {limit} N m; \
                     every larger command of a run would be {what}. Set the bridge's limit \
                     (plant.torque_limit_nm) to the controller's, or the controller's \
                     controller.torque_limit_nm (and --torque-limit) to the bridge's: {detail}"
                ),
            ),
        }
        .with("torque_limit_nm", limit))
    };
    run(session).unwrap_or_else(|e| CheckResult::fail(name, e))
}

/// What happened after a command that must not be answered.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct IgnoredOutcome {
    /// States received after the command.
    pub states: usize,
    /// Of those, new samples (`sequence` above the priming answer's).
    pub new_samples: usize,
    /// Whether the newest new sample has COMMAND_REJECTED.
    pub rejected: bool,
    /// A `last_command_sequence` other than the priming command's, if any
    /// state showed one.
    pub answered_with: Option<u64>,
}

/// Judges an outcome; `Err` says what is wrong. `primed` is the
/// `last_command_sequence` that must stay; `rule` what the contract says of
/// the command (for the message).
pub(crate) fn judge_ignored(o: &IgnoredOutcome, primed: u64, rule: &str) -> Result<(), String> {
    if let Some(lcs) = o.answered_with {
        return Err(format!(
            "answered: last_command_sequence became {lcs} (was {primed}); {rule}"
        ));
    }
    if o.new_samples == 0 {
        return Err(format!(
            "no new sample after it ({} republication(s)): follow clocking integrates one sample per command, free-run one per period",
            o.states
        ));
    }
    if !o.rejected {
        return Err("COMMAND_REJECTED not set".into());
    }
    Ok(())
}

/// What the contract says of a stale or foreign-layout command.
const NOT_ANSWERED: &str = "a stale or foreign-layout command must not change it";

/// Watches what follows `sent`, a command that must not be answered,
/// until two new samples (`sequence` above `s0`, the newest before it)
/// stamped after it came (a free-run plant judges it by the second at the
/// latest) or the window ends. `lcs` is the `last_command_sequence` that
/// must stay.
pub(crate) fn watch_ignored(
    session: &mut Session,
    sent: &Sent,
    s0: u64,
    lcs: u64,
) -> Result<IgnoredOutcome, String> {
    let window = 50_000_000u64.max(20 * session.opts.period_ns);
    let send_ns = sent.send_ns;
    let seen = session
        .watch(window, |seen| {
            seen.iter()
                .filter(|r| r.state.sequence > s0 && r.state.stamp_ns > send_ns)
                .count()
                >= 2
        })
        .map_err(|e: Abort| e.to_string())?;
    let new: Vec<&Received> = seen.iter().filter(|r| r.state.sequence > s0).collect();
    Ok(IgnoredOutcome {
        states: seen.len(),
        new_samples: new.len(),
        rejected: new
            .last()
            .is_some_and(|r| r.has(state_flags::COMMAND_REJECTED)),
        answered_with: seen
            .iter()
            .map(|r| r.state.last_command_sequence)
            .find(|&other| other != lcs),
    })
}

/// Primes, sends `make(session, primed)` and watches it
/// ([`watch_ignored`]).
fn ignored_case(
    session: &mut Session,
    make: impl FnOnce(&mut Session, &Sent) -> TorqueCommand,
) -> Result<(TorqueCommand, u64, IgnoredOutcome), String> {
    let (primed, answer) = session.prime()?;
    let command = make(session, &primed);
    let k = primed.sequence();
    let sent = session.send(command).map_err(|e| e.to_string())?;
    let outcome = watch_ignored(session, &sent, answer.state.sequence, k)?;
    Ok((command, k, outcome))
}

/// Runs one not-answered check.
pub(crate) fn check_ignored(session: &mut Session, kind: Ignored) -> CheckResult {
    let name = kind.name();
    match run_ignored(session, kind) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(name, e),
    }
}

fn run_ignored(session: &mut Session, kind: Ignored) -> Result<CheckResult, String> {
    let name = kind.name();
    type Make = fn(&mut Session, &Sent) -> TorqueCommand;
    let cases: Vec<(String, Make)> = match kind {
        Ignored::Stale => vec![
            ("sequence equal to the last applied".into(), |s, primed| {
                let t = s.valid_torque();
                Session::raw(primed.sequence(), primed.command.flags, t)
            }),
            ("sequence below the last applied".into(), |s, primed| {
                let t = s.valid_torque();
                Session::raw(primed.sequence() - 1, primed.command.flags, t)
            }),
        ],
        Ignored::WrongMagic => vec![("JointState's magic".into(), |s, _| {
            let mut c = s.valid();
            c.magic = JointState::MAGIC;
            c
        })],
        Ignored::WrongVersion => vec![(
            format!(
                "layout version {} (this page's is {LAYOUT_VERSION})",
                LAYOUT_VERSION + 1
            ),
            |s, _| {
                let mut c = s.valid();
                c.layout_version = LAYOUT_VERSION + 1;
                c
            },
        )],
    };
    let mut parts = Vec::new();
    let mut failures = Vec::new();
    for (what, make) in cases {
        let (command, primed, outcome) = ignored_case(session, make)?;
        let seen = format!(
            "{what} (sequence {}): {} new sample(s), COMMAND_REJECTED {}, last_command_sequence stayed {primed}",
            command.sequence,
            outcome.new_samples,
            if outcome.rejected { "set" } else { "not set" },
        );
        match judge_ignored(&outcome, primed, NOT_ANSWERED) {
            Ok(()) => parts.push(seen),
            Err(e) => failures.push(format!("{what} (sequence {}): {e}", command.sequence)),
        }
    }
    Ok(if failures.is_empty() {
        CheckResult::pass(name, format!("refused, not answered: {}", parts.join("; ")))
    } else {
        CheckResult::fail(name, failures.join("; "))
    })
}

/// Runs the [`SEQUENCE_BOUND`] check.
pub(crate) fn check_sequence_bound(session: &mut Session) -> CheckResult {
    match run_sequence_bound(session) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(SEQUENCE_BOUND, e),
    }
}

fn run_sequence_bound(session: &mut Session) -> Result<CheckResult, String> {
    let (primed, answer) = session.prime()?;
    let p = primed.sequence();
    // Valid in every respect (layout, newer than the reference, ENABLE, a
    // small torque) but one step too far ahead of the paired controller's
    // last applied sequence.
    let far = p + MAX_SEQUENCE_STEP + 1;
    let torque = session.valid_torque();
    let command = Session::raw(far, command_flags::ENABLE, torque);
    let sent = session.send(command).map_err(|e| e.to_string())?;
    let outcome = watch_ignored(session, &sent, answer.state.sequence, p)?;
    let rule = format!(
        "a command more than MAX_SEQUENCE_STEP ({MAX_SEQUENCE_STEP}) above the last applied is refused and not answered (validation check 2a)"
    );
    let judged = judge_ignored(&outcome, p, &rule);
    if judged.is_err() {
        // The plant may have taken it as its staleness reference: number
        // the next commands above it, so that later checks can still run.
        session.skip_past(far);
    }
    // Nothing moved: the priming's + 1 (after a failure: the far one's + 1)
    // is applied and answered.
    let next = session.valid();
    let next_sent = session.send(next).map_err(|e| e.to_string())?;
    let k = next_sent.sequence();
    let after = match session.answer(&next_sent).map_err(|e| e.to_string())? {
        None => Err(format!(
            "the valid command {k} after it was not answered within {} ms{}",
            session.answer_timeout_ns() / 1_000_000,
            if k == p + 1 {
                " (the far-ahead command moved the staleness reference?)"
            } else {
                ""
            }
        )),
        Some(a) => match session.answer_problem(&a, k) {
            Some(problem) => Err(format!(
                "the valid command {k} after it was answered with {problem}"
            )),
            None => Ok(()),
        },
    };
    let seen = format!(
        "sequence {far} (the priming's {p} + {MAX_SEQUENCE_STEP} + 1): {} new sample(s), COMMAND_REJECTED {}",
        outcome.new_samples,
        if outcome.rejected { "set" } else { "not set" },
    );
    let result = match (judged, after) {
        (Ok(()), Ok(())) => CheckResult::pass(
            SEQUENCE_BOUND,
            format!(
                "refused, not answered: {seen}, last_command_sequence stayed {p}; then {k} (the priming's + 1) was applied and answered"
            ),
        ),
        (judged, after) => {
            let problems: Vec<String> = [judged.err(), after.err()].into_iter().flatten().collect();
            CheckResult::fail(SEQUENCE_BOUND, format!("{}; {seen}", problems.join("; ")))
        }
    };
    Ok(result
        .with("far_sequence", far)
        .with("step", MAX_SEQUENCE_STEP + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(sequence: u64, dq: [f64; 2], flags: u16) -> Received {
        Received {
            state: JointState {
                magic: JointState::MAGIC,
                layout_version: LAYOUT_VERSION,
                flags,
                sequence,
                last_command_sequence: 9,
                stamp_ns: 0,
                time_s: 0.0,
                joint_count: 2,
                reserved: 0,
                q_rad: crate::wire::padded([1.7, 3.0]),
                dq_rad_s: crate::wire::padded(dq),
                contact_force_n: 0.0,
                wrench: [0.0; 6],
            },
            at_ns: 0,
        }
    }

    #[test]
    fn a_torque_that_moved_the_joints_was_applied() {
        let r = Some([6e-4, 2e-4]);
        let before = state(1, [0.0, 0.0], 0);
        let moved = state(2, [50.0 * 6e-4, 50.0 * 2e-4], state_flags::COMMAND_REJECTED);
        let (why, eq) = applied_anyway(ValueFault::OverLimit, Some(&before), &moved, r, 50.05);
        assert!(why.is_some());
        assert!((eq.unwrap() - 50.0).abs() < 1e-6);
        let damped = state(2, [-1e-7, 0.0], state_flags::COMMAND_REJECTED);
        let (why, _) = applied_anyway(ValueFault::OverLimit, Some(&before), &damped, r, 50.05);
        assert_eq!(why, None);
    }

    #[test]
    fn a_non_finite_state_or_a_fault_shows_an_applied_nan() {
        let before = state(1, [0.0, 0.0], 0);
        let nan = state(2, [0.0, f64::NAN], 0);
        assert!(
            applied_anyway(ValueFault::Nan, Some(&before), &nan, None, 50.0)
                .0
                .is_some()
        );
        let fault = state(2, [0.0, 0.0], state_flags::FAULT);
        assert!(
            applied_anyway(ValueFault::Inf, Some(&before), &fault, None, 50.0)
                .0
                .is_some()
        );
        let fine = state(2, [0.0, 0.0], state_flags::COMMAND_REJECTED);
        assert!(
            applied_anyway(ValueFault::Nan, Some(&before), &fine, None, 50.0)
                .0
                .is_none()
        );
        // Non-finite before already: it cannot be told.
        assert!(
            applied_anyway(ValueFault::Nan, Some(&nan), &nan, None, 50.0)
                .0
                .is_none()
        );
    }

    #[test]
    fn an_ignored_command_must_be_refused_in_a_new_sample_and_not_answered() {
        let good = IgnoredOutcome {
            states: 3,
            new_samples: 2,
            rejected: true,
            answered_with: None,
        };
        assert_eq!(judge_ignored(&good, 9, NOT_ANSWERED), Ok(()));
        let answered = IgnoredOutcome {
            answered_with: Some(10),
            ..good.clone()
        };
        assert!(judge_ignored(&answered, 9, NOT_ANSWERED)
            .unwrap_err()
            .contains("became 10"));
        let silent = IgnoredOutcome {
            new_samples: 0,
            ..good.clone()
        };
        assert!(judge_ignored(&silent, 9, NOT_ANSWERED).is_err());
        let unflagged = IgnoredOutcome {
            rejected: false,
            ..good
        };
        assert!(judge_ignored(&unflagged, 9, NOT_ANSWERED)
            .unwrap_err()
            .contains("COMMAND_REJECTED"));
    }
}
