//! `nncomp conform`: checks a plant-side process (a bridge to hardware in
//! Rust, Python or C++, or `nncomp-plant` itself) against docs/CONTRACT.md
//! by playing the controller against whatever serves an instance.
//!
//! [`run`] opens the controller's ports on the instance, runs every check of
//! [`CHECKS`] in that order and returns a [`Report`]: one [`CheckResult`]
//! per check, passed or failed, with a human-readable detail and the
//! measured figures. The CLI (`nncomp conform`) only parses its arguments
//! and prints the report. docs/CONTRACT.md, "Checking a bridge: nncomp
//! conform", lists what each check sends and what passes.
//!
//! The checks are sequenced so that each starts from a known state: most
//! begin with a *priming* command (a valid command that must be answered,
//! applied, with no flag set). A check that cannot run because an earlier
//! one left no usable state fails, naming the reason; nothing is ever
//! passed silently. Every wait has a time limit, so a silent or dead plant
//! side makes checks fail, never hang.
//!
//! Safety: every valid command has `|tau_i| <=` [`Options::torque_nm`]
//! (0.5 N m by default) and its sign alternates from one command to the
//! next, so the robot barely moves. The only larger values are the
//! deliberately invalid ones: NaN, +inf, and one just over
//! [`Options::torque_limit_nm`], and, last, one valid command at that limit
//! on joint 1 for one sample ([`APPLIES_TORQUE_LIMIT`]). On real hardware, configure the bridge with
//! a low torque limit and pass the same limit here. The run ends with a
//! disabled command (no `ENABLE`, zero torque) on every path: all checks
//! done, a check failed, the stop flag (Ctrl-C) set, or a panic (the
//! session sends it when dropped).

mod answers;
mod idle;
mod pairing;
mod refusals;
mod replay;
mod restart;
mod sender;
mod services;
mod session;
mod stats;
mod traffic;
mod watchdog;

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use serde_json::Value;

use session::Session;

/// Name of the check that the publish-subscribe and event services have
/// the contract's settings.
pub const SERVICES: &str = "services";
/// Name of the check that a live node `nncomp-plant-<instance>` exists.
pub const PLANT_NODE: &str = "plant_node";
/// Name of the check that a first valid joint state arrives.
pub const FIRST_STATE: &str = "first_state";
/// Name of the check that the joint states carry the controller's number
/// of joints (the five-bar: 2).
pub const JOINT_COUNT: &str = "joint_count";
/// Name of the check of the idle plant's clock (republication or free-run
/// period).
pub const IDLE_CLOCK: &str = "idle_clock";
/// Name of the check that valid commands are answered (with the latency).
pub const ANSWERS: &str = "answers";
/// Name of the check that a NaN torque is refused and answered.
pub const REJECTS_NAN: &str = "rejects_nan";
/// Name of the check that an infinite torque is refused and answered.
pub const REJECTS_INF: &str = "rejects_inf";
/// Name of the check that a torque over the limit is refused and answered.
pub const REJECTS_OVER_LIMIT: &str = "rejects_over_limit";
/// Name of the check that stale commands are refused and not answered.
pub const IGNORES_STALE: &str = "ignores_stale";
/// Name of the check that a command more than `MAX_SEQUENCE_STEP` ahead is
/// refused, not answered, and moves nothing (validation check 2a).
pub const SEQUENCE_BOUND: &str = "sequence_bound";
/// Name of the check that a command with a wrong magic is refused and not
/// answered.
pub const IGNORES_WRONG_MAGIC: &str = "ignores_wrong_magic";
/// Name of the check that a command with a wrong layout version is refused
/// and not answered.
pub const IGNORES_WRONG_VERSION: &str = "ignores_wrong_version";
/// Name of the check that a second publisher's command is ignored while the
/// plant is paired with the checker (docs/CONTRACT.md, "Pairing").
pub const IGNORES_FOREIGN_PUBLISHER: &str = "ignores_foreign_publisher";
/// Name of the check that a signed-off controller's command, replayed after
/// another controller's commands, is refused as stale.
pub const REPLAY_AFTER_CONTROLLER_CHANGE: &str = "replay_after_controller_change";
/// Name of the check of the watchdog: trip time, safe torque, clearing.
pub const WATCHDOG: &str = "watchdog";
/// Name of the check that a second publisher's traffic neither feeds the
/// watchdog nor stretches its hold stage nor slows the tripped plant's
/// clock.
pub const WATCHDOG_UNDER_FOREIGN_TRAFFIC: &str = "watchdog_under_foreign_traffic";
/// Name of the check that a disabled command is honoured and disarms the
/// watchdog.
pub const DISABLED_COMMAND: &str = "disabled_command";
/// Name of the check that a command at the controller's torque limit
/// (`--torque-limit`, the controller's `controller.torque_limit_nm`) is
/// applied as it is: a bridge whose own limit is lower would refuse (or
/// clip) the controller's commands in a run.
pub const APPLIES_TORQUE_LIMIT: &str = "applies_torque_limit";
/// Name of the check that a restarted controller (new, higher sequence
/// base, fresh ports) is accepted.
pub const CONTROLLER_RESTART: &str = "controller_restart";

/// The number of joints the checker plays the controller for: the
/// controller's configuration, the five-bar's two. Its commands carry it,
/// and [`JOINT_COUNT`] checks the bridge's states against it.
pub const CHECKER_JOINTS: u32 = nncomp_controller::controller_loop::JOINT_COUNT;

/// How a check runs.
#[derive(Clone, Copy)]
enum Runner {
    /// From the probe node, before the controller's ports open.
    Probe,
    /// With the controller's ports.
    Session(fn(&mut Session) -> CheckResult),
}

/// Every check with its function, in the order [`run`] runs them and the
/// report lists them; docs/CONTRACT.md ("Checking a bridge") numbers them
/// in this order from 1. The two probe checks come first, then
/// [`FIRST_STATE`] and [`JOINT_COUNT`], without which nothing else runs.
const TABLE: [(&str, Runner); 20] = [
    (SERVICES, Runner::Probe),
    (PLANT_NODE, Runner::Probe),
    (FIRST_STATE, Runner::Session(|s| s.first_state())),
    (JOINT_COUNT, Runner::Session(|s| s.joint_count())),
    (IDLE_CLOCK, Runner::Session(idle::check)),
    (ANSWERS, Runner::Session(answers::check)),
    (
        REJECTS_NAN,
        Runner::Session(|s| refusals::check_value(s, refusals::ValueFault::Nan)),
    ),
    (
        REJECTS_INF,
        Runner::Session(|s| refusals::check_value(s, refusals::ValueFault::Inf)),
    ),
    (
        REJECTS_OVER_LIMIT,
        Runner::Session(|s| refusals::check_value(s, refusals::ValueFault::OverLimit)),
    ),
    (
        IGNORES_STALE,
        Runner::Session(|s| refusals::check_ignored(s, refusals::Ignored::Stale)),
    ),
    (
        SEQUENCE_BOUND,
        Runner::Session(refusals::check_sequence_bound),
    ),
    (
        IGNORES_WRONG_MAGIC,
        Runner::Session(|s| refusals::check_ignored(s, refusals::Ignored::WrongMagic)),
    ),
    (
        IGNORES_WRONG_VERSION,
        Runner::Session(|s| refusals::check_ignored(s, refusals::Ignored::WrongVersion)),
    ),
    (IGNORES_FOREIGN_PUBLISHER, Runner::Session(pairing::check)),
    (
        REPLAY_AFTER_CONTROLLER_CHANGE,
        Runner::Session(replay::check),
    ),
    (WATCHDOG, Runner::Session(watchdog::check_trip)),
    (
        WATCHDOG_UNDER_FOREIGN_TRAFFIC,
        Runner::Session(traffic::check),
    ),
    (DISABLED_COMMAND, Runner::Session(watchdog::check_disabled)),
    (CONTROLLER_RESTART, Runner::Session(restart::check)),
    (APPLIES_TORQUE_LIMIT, Runner::Session(refusals::check_limit)),
];

/// The names of [`TABLE`].
const fn names<const N: usize>(table: &[(&'static str, Runner); N]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = table[i].0;
        i += 1;
    }
    out
}

/// Every check, in the order [`run`] runs them (check `n` of
/// docs/CONTRACT.md is `CHECKS[n - 1]`).
pub const CHECKS: [&str; TABLE.len()] = names(&TABLE);

/// Commands of the [`ANSWERS`] check.
pub const ANSWER_COMMANDS: usize = 1000;

/// Median republication interval accepted from an idle follow-clocked
/// plant, ns. The contract says 10 ms (`REPUBLISH_INTERVAL_NS`); nncomp-plant
/// measures about 16 ms on kernels with HZ 250, because its wait on
/// `command_ready` is an iceoryx2 timed wait rounded up to scheduler ticks
/// (a known erratum of the contract's "10.0 to 10.1 ms").
pub const REPUBLISH_LIMIT_NS: u64 = 25_000_000;

/// Relative tolerance on a free-run plant's median sample period.
pub const PERIOD_TOLERANCE: f64 = 0.1;

/// What the checker needs to know about the plant side it checks.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Instance to check: services `nncomp/<instance>/...`.
    pub instance: String,
    /// The plant's `watchdog_periods` (the contract's default is 3).
    pub watchdog_periods: u32,
    /// The torque limit `|tau_i|` the controller keeps to, N m
    /// (`controller.torque_limit_nm`; the contract's default is 50), which
    /// the plant's must equal: a command at it must be applied
    /// ([`APPLIES_TORQUE_LIMIT`]), one just over it refused
    /// ([`REJECTS_OVER_LIMIT`]).
    pub torque_limit_nm: f64,
    /// `|tau_i|` of every valid command the checker sends, N m.
    pub torque_nm: f64,
    /// The plant's sample period, ns.
    pub period_ns: u64,
    /// The plant's hold stage (`plant.hold_last_periods`): periods of the
    /// last torque between the watchdog time and the trip; 0 for a plant
    /// without one.
    pub hold_periods: u32,
}

impl Options {
    /// Validated options; `Err` names the bad argument.
    pub fn new(
        instance: &str,
        watchdog_periods: u32,
        torque_limit_nm: f64,
        torque_nm: f64,
        period_ms: f64,
    ) -> Result<Self, String> {
        crate::wire::service_names(instance)?;
        if watchdog_periods == 0 {
            return Err(
                "--watchdog-periods must be at least 1: the checker checks the watchdog".into(),
            );
        }
        if !(torque_limit_nm.is_finite() && torque_limit_nm > 0.0) {
            return Err(format!(
                "--torque-limit {torque_limit_nm}: must be finite and > 0"
            ));
        }
        if !(torque_nm.is_finite() && torque_nm > 0.0 && torque_nm <= torque_limit_nm) {
            return Err(format!(
                "--torque {torque_nm}: must be > 0 and at most --torque-limit ({torque_limit_nm})"
            ));
        }
        if !(period_ms.is_finite() && (0.01..=1000.0).contains(&period_ms)) {
            return Err(format!(
                "--period-ms {period_ms}: must be within 0.01 to 1000"
            ));
        }
        Ok(Self {
            instance: instance.to_owned(),
            watchdog_periods,
            torque_limit_nm,
            torque_nm,
            period_ns: (period_ms * 1e6).round() as u64,
            hold_periods: 0,
        })
    }

    /// The same options for a plant with a hold stage of `periods`.
    pub fn with_hold_periods(self, periods: u32) -> Self {
        Self {
            hold_periods: periods,
            ..self
        }
    }

    /// Periods from the last command to the trip: the watchdog time plus
    /// the hold stage.
    pub fn trip_periods(&self) -> u32 {
        self.watchdog_periods + self.hold_periods
    }

    /// The time to the trip, `trip_periods x period`, ns.
    pub fn watchdog_ns(&self) -> u64 {
        u64::from(self.trip_periods()) * self.period_ns
    }

    /// The torque of the over-limit command: just over the limit (by 0.1 %,
    /// at least 0.001 N m).
    pub fn over_limit_nm(&self) -> f64 {
        self.torque_limit_nm + (self.torque_limit_nm * 1e-3).max(1e-3)
    }
}

/// The clocking the [`IDLE_CLOCK`] check found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clocking {
    /// Not found (the check failed or did not run).
    #[default]
    Unknown,
    /// Idle, the sequence stands still: one sample per command.
    Follow,
    /// The sequence advances by itself at the sample period.
    FreeRun,
}

impl Clocking {
    /// The name used in the report.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Unknown => "unknown",
            Self::Follow => "follow",
            Self::FreeRun => "free-run",
        }
    }
}

/// The outcome of one check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckResult {
    /// One of [`CHECKS`].
    pub name: &'static str,
    /// Whether the plant side did what the contract says.
    pub passed: bool,
    /// What was measured, and on a failure, what went wrong.
    pub detail: String,
    /// The measured figures by name (units in the names: `_ms`, `_us`,
    /// `_nm`, ...).
    pub figures: BTreeMap<&'static str, Value>,
}

impl CheckResult {
    /// A passed check.
    pub fn pass(name: &'static str, detail: impl Into<String>) -> Self {
        Self {
            name,
            passed: true,
            detail: detail.into(),
            figures: BTreeMap::new(),
        }
    }

    /// A failed check.
    pub fn fail(name: &'static str, detail: impl Into<String>) -> Self {
        Self {
            passed: false,
            ..Self::pass(name, detail)
        }
    }

    /// Passed or failed by `passed`.
    pub fn judged(name: &'static str, passed: bool, detail: impl Into<String>) -> Self {
        Self {
            passed,
            ..Self::pass(name, detail)
        }
    }

    /// A check that could not run, failed with the reason.
    pub fn not_run(name: &'static str, reason: &str) -> Self {
        Self::fail(name, format!("not run: {reason}"))
    }

    /// Adds a figure.
    pub fn with(mut self, figure: &'static str, value: impl Into<Value>) -> Self {
        self.figures.insert(figure, value.into());
        self
    }

    /// One line: `PASS` or `FAIL`, the name, the detail.
    pub fn line(&self) -> String {
        format!(
            "{} {:<22} {}",
            if self.passed { "PASS" } else { "FAIL" },
            self.name,
            self.detail
        )
    }
}

/// The disabled command the run ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FinalCommand {
    /// Its sequence (0: none could be sent, the ports never opened).
    pub sequence: u64,
    /// Whether a state answered it in time.
    pub answered: bool,
}

/// Everything a run found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The instance checked.
    pub instance: String,
    /// Whether every check passed.
    pub passed: bool,
    /// The clocking found by [`IDLE_CLOCK`].
    pub clocking: Clocking,
    /// One result per entry of [`CHECKS`], in that order.
    pub checks: Vec<CheckResult>,
    /// The disabled command sent last.
    pub final_command: FinalCommand,
}

impl Report {
    /// One line per check.
    pub fn text(&self) -> String {
        self.checks.iter().map(|c| c.line() + "\n").collect()
    }

    /// One line for the end: how many checks passed.
    pub fn summary_line(&self) -> String {
        let passed = self.checks.iter().filter(|c| c.passed).count();
        let failed: Vec<&str> = self
            .checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.name)
            .collect();
        let end = if self.final_command.sequence == 0 {
            "no command sent".to_owned()
        } else {
            format!(
                "ended with disabled command {} ({})",
                self.final_command.sequence,
                if self.final_command.answered {
                    "answered"
                } else {
                    "not answered"
                }
            )
        };
        if failed.is_empty() {
            format!(
                "conform {}: all {passed} checks passed ({} clocking); {end}",
                self.instance,
                self.clocking.as_str()
            )
        } else {
            format!(
                "conform {}: {passed} of {} checks passed, failed: {}; {end}",
                self.instance,
                self.checks.len(),
                failed.join(", ")
            )
        }
    }

    /// The report as one JSON object.
    pub fn json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

/// Runs every check of [`CHECKS`] against the plant side serving
/// `options.instance`, until done or until `stop` is set (then the
/// remaining checks fail as interrupted). Ends with a disabled command.
pub fn run(options: &Options, stop: &AtomicBool) -> Report {
    let mut checks: Vec<CheckResult> = Vec::with_capacity(CHECKS.len());
    let probe = services::probe(options);
    checks.push(probe.services);
    checks.push(probe.plant_node);
    let node_found = checks[1].passed;

    let mut session = match Session::open(options, stop) {
        Ok(session) => session,
        Err(e) => {
            let reason = format!("the controller's ports could not be opened: {e}");
            fill_not_run(&mut checks, &reason);
            return report(options, checks, Clocking::Unknown, None);
        }
    };

    for (name, runner) in &TABLE[checks.len()..] {
        let Runner::Session(check) = runner else {
            unreachable!("the probe checks come first");
        };
        if session.interrupted() {
            fill_not_run(&mut checks, "interrupted by a signal");
            break;
        }
        let result = check(&mut session);
        debug_assert_eq!(result.name, *name);
        let failed = !result.passed;
        checks.push(result);
        if failed && *name == FIRST_STATE {
            fill_not_run(&mut checks, "no usable joint state (first_state failed)");
            break;
        }
        if failed && *name == JOINT_COUNT {
            fill_not_run(
                &mut checks,
                "the bridge has another number of joints than the controller (joint_count failed)",
            );
            break;
        }
        if failed && node_found && !session.plant_alive() {
            let reason = format!(
                "the plant side is gone (no live node nncomp-plant-{})",
                options.instance
            );
            fill_not_run(&mut checks, &reason);
            break;
        }
    }
    let clocking = session.clocking;
    let last = session.finish();
    report(options, checks, clocking, Some(last))
}

/// Appends the checks not yet in `checks` as not run, for `reason`.
fn fill_not_run(checks: &mut Vec<CheckResult>, reason: &str) {
    for name in &CHECKS[checks.len()..] {
        checks.push(CheckResult::not_run(name, reason));
    }
}

fn report(
    options: &Options,
    checks: Vec<CheckResult>,
    clocking: Clocking,
    last: Option<FinalCommand>,
) -> Report {
    Report {
        instance: options.instance.clone(),
        passed: checks.iter().all(|c| c.passed),
        clocking,
        checks,
        final_command: last.unwrap_or(FinalCommand {
            sequence: 0,
            answered: false,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_refuse_what_cannot_be_checked() {
        assert!(Options::new("lab1", 3, 50.0, 0.5, 1.0).is_ok());
        assert!(Options::new("a/b", 3, 50.0, 0.5, 1.0).is_err());
        assert!(Options::new("lab1", 0, 50.0, 0.5, 1.0).is_err());
        assert!(Options::new("lab1", 3, f64::NAN, 0.5, 1.0).is_err());
        assert!(Options::new("lab1", 3, 1.0, 2.0, 1.0).is_err());
        assert!(Options::new("lab1", 3, 50.0, 0.0, 1.0).is_err());
        assert!(Options::new("lab1", 3, 50.0, 0.5, 0.0).is_err());
    }

    #[test]
    fn the_over_limit_torque_is_just_over() {
        let o = Options::new("lab1", 3, 50.0, 0.5, 1.0).unwrap();
        assert!(o.over_limit_nm() > 50.0 && o.over_limit_nm() < 50.1);
        let low = Options::new("lab1", 3, 1.0, 0.5, 1.0).unwrap();
        assert!(low.over_limit_nm() > 1.0 && low.over_limit_nm() <= 1.001 + 1e-12);
        assert_eq!(o.watchdog_ns(), 3_000_000);
    }

    #[test]
    fn missing_checks_fail_with_the_reason() {
        let mut checks = vec![CheckResult::pass(SERVICES, "ok")];
        fill_not_run(&mut checks, "no plant");
        assert_eq!(checks.len(), CHECKS.len());
        for (c, name) in checks.iter().zip(CHECKS) {
            assert_eq!(c.name, name);
        }
        assert!(checks[1..]
            .iter()
            .all(|c| !c.passed && c.detail.contains("no plant")));
    }

    #[test]
    fn the_probe_checks_come_first_then_first_state() {
        assert!(matches!(TABLE[0], (SERVICES, Runner::Probe)));
        assert!(matches!(TABLE[1], (PLANT_NODE, Runner::Probe)));
        assert_eq!(TABLE[2].0, FIRST_STATE);
        assert_eq!(TABLE[3].0, JOINT_COUNT);
        assert!(TABLE[2..]
            .iter()
            .all(|(_, r)| matches!(r, Runner::Session(_))));
        let mut unique = CHECKS.to_vec();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), CHECKS.len());
    }

    /// docs/CONTRACT.md's table of the checks numbers them 1, 2, ... in
    /// the order of [`CHECKS`].
    #[test]
    fn the_contract_numbers_the_checks_in_the_order_they_run() {
        let page = include_str!("../../docs/CONTRACT.md");
        let section = page
            .split("## Checking a bridge: `nncomp conform`")
            .nth(1)
            .expect("the conform section");
        // The table whose header is `| # | check | ...`, to its end.
        let rows: Vec<(String, String)> = section
            .lines()
            .skip_while(|l| !l.starts_with("| # | check |"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                let name = cells[2].trim_matches('`');
                (cells[1].to_owned(), name.to_owned())
            })
            .collect();
        let expected: Vec<(String, String)> = CHECKS
            .iter()
            .enumerate()
            .map(|(i, n)| ((i + 1).to_string(), (*n).to_owned()))
            .collect();
        assert_eq!(rows, expected);
    }

    #[test]
    fn a_line_says_pass_or_fail_and_the_name() {
        let c = CheckResult::fail(WATCHDOG, "never tripped").with("trip_ms", 1.5);
        assert!(c.line().starts_with("FAIL watchdog "));
        assert!(c.line().ends_with("never tripped"));
        let json = serde_json::to_value(&c).unwrap();
        assert_eq!(json["name"], "watchdog");
        assert_eq!(json["passed"], false);
        assert_eq!(json["figures"]["trip_ms"], 1.5);
    }
}
