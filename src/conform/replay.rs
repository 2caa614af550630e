//! The [`REPLAY_AFTER_CONTROLLER_CHANGE`] check: the staleness reference
//! belongs to the plant, not to a controller (docs/CONTRACT.md, "Sequence
//! numbers"), so a signed-off controller's old command is never applied
//! again, whoever came in between.
//!
//! Controller A (the checker's ports) primes with command `a` and signs off
//! with a disabled command (`a + 1`, flags 0). Controller B (a fresh node
//! and publisher of this process, [`CommandSender`], numbered from a fresh
//! `CLOCK_MONOTONIC` base `b`) then:
//!
//! 1. sends a NaN torque (`b + 1`): layout-valid, judged while the plant is
//!    unpaired, refused and answered (it pairs nothing);
//!    then A's publisher replays `a`, byte for byte: **case 1**, a replay
//!    after a command of another publisher was judged while unpaired;
//! 2. pairs with a valid command (`b + 2`, applied and answered) and signs
//!    off (`b + 3`, disabled); then A's publisher replays `a` again:
//!    **case 2**, a replay after another controller paired and left.
//!
//! Each replay passes as `ignores_stale` judges a stale command: not
//! answered (`last_command_sequence` stays B's last), and a new sample
//! shows COMMAND_REJECTED (its torque did not reach the joints as an
//! applied command's). A plant that gives each controller its own sequence
//! space (the staleness reference reset when another publisher's command
//! is judged while unpaired) applies the replay. Finally a fresh controller
//! (the checker reopens its ports, numbered from a fresh base) must be
//! applied and answered.

use crate::rt::clock::monotonic_ns;
use crate::wire::{command_flags, state_flags, TorqueCommand};

use super::refusals::{judge_ignored, watch_ignored, IgnoredOutcome};
use super::sender::CommandSender;
use super::session::{Received, Sent, Session};
use super::{CheckResult, REPLAY_AFTER_CONTROLLER_CHANGE};

const NAME: &str = REPLAY_AFTER_CONTROLLER_CHANGE;

/// What the contract says of a replay.
const RULE: &str = "a signed-off controller's command, replayed, is stale: the staleness reference is the plant's, whichever controller applied it";

/// Runs the check.
pub(crate) fn check(session: &mut Session) -> CheckResult {
    match run(session) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(NAME, e),
    }
}

/// Waits for the answer to `sent`; `Err` unless it is answered with its
/// own sequence and, if `refused`, COMMAND_REJECTED set, otherwise clear
/// (and no FAULT).
fn require_answer(
    session: &mut Session,
    sent: &Sent,
    what: &str,
    refused: bool,
) -> Result<Received, String> {
    let k = sent.sequence();
    let Some(answer) = session.answer(sent).map_err(|e| e.to_string())? else {
        return Err(format!(
            "{what} (sequence {k}) was not answered within {} ms",
            session.answer_timeout_ns() / 1_000_000
        ));
    };
    let s = &answer.state;
    let bad = if s.last_command_sequence != k {
        Some(format!(
            "last_command_sequence {} instead of {k}",
            s.last_command_sequence
        ))
    } else if answer.has(state_flags::FAULT) || answer.has(state_flags::COMMAND_REJECTED) != refused
    {
        Some(format!("flags {}", answer.flag_names()))
    } else {
        None
    };
    match bad {
        Some(b) => Err(format!("{what} (sequence {k}) was answered with {b}")),
        None => Ok(answer),
    }
}

/// A's replay of `a` and what followed; `lcs` is B's last sequence, which
/// must stay.
fn replay_case(
    session: &mut Session,
    a: &TorqueCommand,
    lcs: u64,
) -> Result<(IgnoredOutcome, Result<(), String>), String> {
    let s0 = session.newest().map_or(0, |r| r.state.sequence);
    let sent = session.replay(a).map_err(|e| e.to_string())?;
    let outcome = watch_ignored(session, &sent, s0, lcs)?;
    let judged = judge_ignored(&outcome, lcs, RULE);
    Ok((outcome, judged))
}

fn describe(
    case: &str,
    a: u64,
    lcs: u64,
    o: &IgnoredOutcome,
    judged: &Result<(), String>,
) -> String {
    let flag = if o.rejected { "set" } else { "not set" };
    match (judged, o.answered_with) {
        (Ok(()), _) => format!(
            "{case}: the replay of {a} was not answered (last_command_sequence stayed {lcs}), {} new sample(s), COMMAND_REJECTED set",
            o.new_samples
        ),
        (Err(_), Some(other)) => format!(
            "{case}: the replay of {a} was answered (last_command_sequence {lcs} became {other}), {} new sample(s), COMMAND_REJECTED {flag}",
            o.new_samples
        ),
        (Err(_), None) => format!(
            "{case}: the replay of {a}: {} new sample(s), COMMAND_REJECTED {flag}",
            o.new_samples
        ),
    }
}

fn run(session: &mut Session) -> Result<CheckResult, String> {
    // B's ports first: opening takes milliseconds.
    let b = CommandSender::open(&session.opts.instance)
        .map_err(|e| format!("a second controller's ports could not be opened: {e}"))?;
    let (primed, _) = session.prime()?;
    let a = primed.command;
    let sign_off = session.disabled();
    let sent = session.send(sign_off).map_err(|e| e.to_string())?;
    require_answer(session, &sent, "A's sign-off (a disabled command)", false)
        .map_err(|e| format!("could not reach a known state: {e}"))?;
    let a_off = sent.sequence();

    let base = monotonic_ns();
    let mut problems = Vec::new();
    let mut parts = Vec::new();

    // B's first command: judged while unpaired, refused and answered.
    let t = session.valid_torque()[0];
    let nan = Session::raw(base + 1, command_flags::ENABLE, [t, f64::NAN]);
    let sent = session.send_via(&b, nan).map_err(|e| e.to_string())?;
    let b1 = sent.sequence();
    if let Err(e) = require_answer(
        session,
        &sent,
        "B's NaN command (judged while unpaired)",
        true,
    ) {
        problems.push(e);
    }
    let (o1, case1) = replay_case(session, &a, b1)?;
    parts.push(describe(
        "case 1 (after B's NaN was judged unpaired)",
        a.sequence,
        b1,
        &o1,
        &case1,
    ));
    if let Err(e) = &case1 {
        problems.push(format!("case 1 (after B's NaN was judged unpaired): {e}"));
        // The plant may be paired with A's publisher again: A signs off
        // once more, so that case 2 still says something.
        let again = session.disabled();
        let sent = session.send(again).map_err(|e| e.to_string())?;
        let _ = session.answer(&sent).map_err(|e| e.to_string())?;
    }

    // B pairs, then signs off.
    let torque = session.valid_torque();
    let valid = Session::raw(base + 2, command_flags::ENABLE, torque);
    let sent = session.send_via(&b, valid).map_err(|e| e.to_string())?;
    if let Err(e) = require_answer(session, &sent, "B's valid command", false) {
        problems.push(e);
    }
    let off = Session::raw(base + 3, 0, [0.0, 0.0]);
    let sent = session.send_via(&b, off).map_err(|e| e.to_string())?;
    let b3 = sent.sequence();
    if let Err(e) = require_answer(session, &sent, "B's sign-off", false) {
        problems.push(e);
    }
    let (o2, case2) = replay_case(session, &a, b3)?;
    parts.push(describe(
        "case 2 (after B paired and signed off)",
        a.sequence,
        b3,
        &o2,
        &case2,
    ));
    if let Err(e) = &case2 {
        problems.push(format!("case 2 (after B paired and signed off): {e}"));
    }
    drop(b);

    // A fresh controller takes over.
    let (_, fresh) = session
        .reopen()
        .map_err(|e| format!("the controller's ports could not be reopened: {e}"))?;
    let command = session.valid();
    let sent = session.send(command).map_err(|e| e.to_string())?;
    let k = sent.sequence();
    match session.answer(&sent).map_err(|e| e.to_string())? {
        None => problems.push(format!(
            "a fresh controller's command {k} was not answered within {} ms",
            session.answer_timeout_ns() / 1_000_000
        )),
        Some(answer) => {
            if let Some(p) = session.answer_problem(&answer, k) {
                problems.push(format!(
                    "a fresh controller's command {k} was answered with {p}"
                ));
            }
        }
    }
    let detail = format!(
        "A primed with {}, signed off with {a_off}; B (base {base}) sent NaN {b1}, valid {}, sign-off {b3}; {}; a fresh controller (base {fresh}) {}",
        a.sequence,
        base + 2,
        parts.join("; "),
        if problems.iter().any(|p| p.starts_with("a fresh")) {
            "was not applied"
        } else {
            "was applied and answered"
        }
    );
    let result = if problems.is_empty() {
        CheckResult::pass(NAME, detail)
    } else {
        CheckResult::fail(NAME, format!("{}; measured: {detail}", problems.join("; ")))
    };
    Ok(result
        .with("replayed_sequence", a.sequence)
        .with("case1_passed", case1.is_ok())
        .with("case2_passed", case2.is_ok()))
}
