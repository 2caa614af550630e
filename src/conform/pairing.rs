//! The [`IGNORES_FOREIGN_PUBLISHER`] check: only the paired controller
//! moves the robot (docs/CONTRACT.md, "Pairing").
//!
//! A second controller (a fresh node and publisher of this process,
//! [`CommandSender`]) opens its ports; right after a priming command (which
//! pairs the plant with the checker's ports, and keeps the checker active),
//! it sends one valid-looking command: small torque, ENABLE, and the
//! sequence the checker would send next (the priming's + 1). Every other
//! check of the plant passes such a command: it is newer than the
//! staleness reference and within `MAX_SEQUENCE_STEP` of it, so only the
//! pairing can make the plant ignore it. For [`WATCH_NS`] no state may
//! answer it (`last_command_sequence` must stay the priming's). Then the
//! checker's own next command, numbered above it (the priming's + 2), must
//! be applied and answered as usual.

use crate::wire::command_flags;

use super::sender::CommandSender;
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
    let intruder = CommandSender::open(&session.opts.instance)
        .map_err(|e| format!("a second controller's ports could not be opened: {e}"))?;
    let (primed, _) = session.prime()?;
    let p = primed.sequence();
    // What the checker would send next: plausible in every respect but its
    // publisher.
    let sequence = session.next_sequence();
    let torque = session.valid_torque();
    let command = Session::raw(sequence, command_flags::ENABLE, torque);
    session
        .send_via(&intruder, command)
        .map_err(|e| e.to_string())?;
    let seen = session
        .watch(WATCH_NS, |seen| {
            seen.iter().any(|r| r.state.last_command_sequence > p)
        })
        .map_err(|e| e.to_string())?;
    drop(intruder);
    if let Some(r) = seen.iter().find(|r| r.state.last_command_sequence > p) {
        return Ok(CheckResult::fail(
            IGNORES_FOREIGN_PUBLISHER,
            format!(
                "a second publisher's command (sequence {sequence}, the priming's + 1) was answered by sample {} (last_command_sequence {}, flags {}): the plant does not pair with one controller",
                r.state.sequence,
                r.state.last_command_sequence,
                r.flag_names()
            ),
        )
        .with("foreign_sequence", sequence));
    }
    // The checker's own next command, above the foreign one.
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
            "a second publisher's valid-looking command (sequence {sequence}, the priming's + 1) was not answered in {} ms ({} states seen, last_command_sequence stayed {p}); the paired checker's next command ({k}) was applied and answered",
            WATCH_NS / 1_000_000,
            seen.len()
        ),
    )
    .with("foreign_sequence", sequence))
}
