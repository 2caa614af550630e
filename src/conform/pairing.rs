//! The [`IGNORES_FOREIGN_PUBLISHER`] check: only the paired controller
//! moves the robot (docs/CONTRACT.md, "Pairing").
//!
//! A second controller (a fresh node and publisher of this process) opens
//! its ports; right after a priming command (which pairs the plant with the
//! checker's ports, and keeps the checker active), it sends one
//! valid-looking command: small torque, ENABLE, a
//! sequence above the checker's. For [`WATCH_NS`] no state may answer it
//! (`last_command_sequence` must stay below its sequence). Then the
//! checker's own next command must be applied and answered as usual.

use crate::rt::clock::monotonic_ns;
use crate::transport::ControllerPorts;
use crate::wire::command_flags;

use super::session::Session;
use super::{CheckResult, IGNORES_FOREIGN_PUBLISHER};

/// How long the foreign command is watched for an answer, ns: many times
/// the plants' answer latency, well inside their watchdog's hold stage.
pub(crate) const WATCH_NS: u64 = 10_000_000;

/// Runs the check.
pub(crate) fn check(session: &mut Session) -> CheckResult {
    match run(session) {
        Ok(result) => result,
        Err(e) => CheckResult::fail(IGNORES_FOREIGN_PUBLISHER, e),
    }
}

fn run(session: &mut Session) -> Result<CheckResult, String> {
    // The second controller's ports first (opening takes milliseconds),
    // so that its command follows the priming command at once, while the
    // paired checker is active (well inside the watchdog time).
    let intruder = ControllerPorts::open(&session.opts.instance)
        .map_err(|e| format!("a second controller's ports could not be opened: {e}"))?;
    session.prime()?;
    // Above every sequence the checker has used, as a restarted or a
    // second controller would number its commands.
    let sequence = monotonic_ns().max(session.next_sequence() + 1_000);
    let mut command =
        super::session::Session::raw(sequence, command_flags::ENABLE, session.valid_torque());
    command.stamp_ns = monotonic_ns();
    intruder
        .publish(&command)
        .map_err(|e| format!("the second controller could not publish: {e}"))?;
    let seen = session
        .watch(WATCH_NS, |seen| {
            seen.iter()
                .any(|r| r.state.last_command_sequence >= sequence)
        })
        .map_err(|e| e.to_string())?;
    drop(intruder);
    if let Some(r) = seen
        .iter()
        .find(|r| r.state.last_command_sequence >= sequence)
    {
        return Ok(CheckResult::fail(
            IGNORES_FOREIGN_PUBLISHER,
            format!(
                "a second publisher's command (sequence {sequence}) was answered by sample {} (flags {}): the plant does not pair with one controller",
                r.state.sequence,
                r.flag_names()
            ),
        ));
    }
    let own = session.valid();
    let sent = session.send(own).map_err(|e| e.to_string())?;
    let k = sent.sequence();
    let Some(answer) = session.answer(&sent).map_err(|e| e.to_string())? else {
        return Ok(CheckResult::fail(
            IGNORES_FOREIGN_PUBLISHER,
            format!(
                "after the second publisher's command, the checker's own command {k} was not answered within {} ms",
                session.answer_timeout_ns() / 1_000_000
            ),
        ));
    };
    if let Some(problem) = session.answer_problem(&answer, k) {
        return Ok(CheckResult::fail(
            IGNORES_FOREIGN_PUBLISHER,
            format!("after the second publisher's command, the checker's own command {k} was answered with {problem}"),
        ));
    }
    Ok(CheckResult::pass(
        IGNORES_FOREIGN_PUBLISHER,
        format!(
            "a second publisher's valid-looking command (sequence {sequence}) was not answered in {} ms ({} states seen); the paired checker's next command was applied and answered",
            WATCH_NS / 1_000_000,
            seen.len()
        ),
    ))
}
