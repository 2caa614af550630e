//! The [`CONTROLLER_RESTART`] check: a restarted controller is accepted.
//!
//! The checker signs off as nncomp-controller does when it stops (a disabled
//! command), closes its ports, opens fresh ones (a new node, publisher and
//! subscriber) and numbers its commands from a fresh `CLOCK_MONOTONIC` base,
//! as a restarted nncomp-controller does. Its first [`COMMANDS`] valid
//! commands must each be answered with their sequence, without
//! COMMAND_REJECTED (in particular not refused as stale), WATCHDOG_TRIPPED
//! or FAULT.

use super::session::Session;
use super::{CheckResult, CONTROLLER_RESTART};

/// Valid commands sent by the restarted controller.
pub(crate) const COMMANDS: usize = 10;

/// Runs the check.
pub(crate) fn check(session: &mut Session) -> CheckResult {
    match run(session) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(CONTROLLER_RESTART, e),
    }
}

fn run(session: &mut Session) -> Result<CheckResult, String> {
    session.prime()?;
    let sign_off = session.disabled();
    let sent = session.send(sign_off).map_err(|e| e.to_string())?;
    let signed_off = session.answer(&sent).map_err(|e| e.to_string())?.is_some();
    let (old, base) = session
        .reopen()
        .map_err(|e| format!("the controller's ports could not be reopened: {e}"))?;
    for i in 0..COMMANDS {
        let command = session.valid();
        let sent = session.send(command).map_err(|e| e.to_string())?;
        let k = sent.sequence();
        let Some(answer) = session.answer(&sent).map_err(|e| e.to_string())? else {
            return Ok(CheckResult::fail(
                CONTROLLER_RESTART,
                format!(
                    "after the restart (old last sequence {old}, new base {base}) command {} (sequence {k}) was not answered within {} ms",
                    i + 1,
                    session.answer_timeout_ns() / 1_000_000
                ),
            ));
        };
        if let Some(problem) = session.answer_problem(&answer, k) {
            return Ok(CheckResult::fail(
                CONTROLLER_RESTART,
                format!(
                    "after the restart (old last sequence {old}, new base {base}) command {} (sequence {k}) was answered with {problem}",
                    i + 1,
                ),
            ));
        }
    }
    Ok(CheckResult::pass(
        CONTROLLER_RESTART,
        format!(
            "fresh ports, sequence base {base} (old last {old}, {} ahead): {COMMANDS} of {COMMANDS} commands applied and answered; the old ports signed off with a disabled command ({})",
            base - old,
            if signed_off { "answered" } else { "not answered" }
        ),
    )
    .with("old_last_sequence", old)
    .with("new_base", base))
}
