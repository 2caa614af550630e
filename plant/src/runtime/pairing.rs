//! One controller at a time: docs/CONTRACT.md, "Pairing". The state of the
//! pairing and the rule that decides whether a command is judged at all;
//! generic over the sender's identity so that it is tested without
//! iceoryx2.

/// Reads of iceoryx2's node list (to see whether a silent paired
/// controller is gone) are at least this far apart, ns. The read touches
/// the file system and takes a good part of a millisecond, so a foreign
/// publisher must not be able to trigger it at its own rate: at one read
/// per 20 ms the plant's own clock keeps its periods (benches/foreign_traffic.rs).
pub const LIVENESS_CHECK_INTERVAL_NS: u64 = 20_000_000;

/// Whether a command is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// From the paired controller, or from anyone while unpaired.
    Judge,
    /// From another publisher while paired: ignored.
    Foreign,
    /// From another publisher, but the paired controller was silent and
    /// its node is gone: unpaired, and this command is judged.
    JudgeAfterUnpairing,
}

/// The pairing of a plant (see the module docs).
#[derive(Debug, Clone)]
pub struct Pairing<O> {
    paired: Option<O>,
    /// When the paired controller's last command (of any verdict) arrived.
    last_paired_command_ns: u64,
    /// Silence after which the paired controller's node is checked:
    /// `max(watchdog_periods, 3)` periods.
    silent_ns: u64,
    next_liveness_check_ns: u64,
}

impl<O: Copy + Eq> Pairing<O> {
    /// Unpaired; a paired controller counts as silent after `silent_ns`.
    pub fn new(silent_ns: u64) -> Self {
        Self {
            paired: None,
            last_paired_command_ns: 0,
            silent_ns,
            next_liveness_check_ns: 0,
        }
    }

    /// The paired controller, if any.
    pub fn paired(&self) -> Option<O> {
        self.paired
    }

    /// Decides on a command of `origin` received at `now_ns`. A command of
    /// another publisher while paired asks `alive` (the node-list read)
    /// only when the paired controller has been silent for `silent_ns` and
    /// no check was made in the last [`LIVENESS_CHECK_INTERVAL_NS`];
    /// `checked` is called for each such read.
    pub fn admit(
        &mut self,
        origin: O,
        now_ns: u64,
        alive: impl FnOnce(&O) -> bool,
        checked: impl FnOnce(),
    ) -> Admission {
        let Some(paired) = self.paired else {
            return Admission::Judge;
        };
        if paired == origin {
            self.last_paired_command_ns = now_ns;
            return Admission::Judge;
        }
        let silent = now_ns.saturating_sub(self.last_paired_command_ns) > self.silent_ns;
        if !silent || now_ns < self.next_liveness_check_ns {
            return Admission::Foreign;
        }
        self.next_liveness_check_ns = now_ns.saturating_add(LIVENESS_CHECK_INTERVAL_NS);
        checked();
        if alive(&paired) {
            return Admission::Foreign;
        }
        self.paired = None;
        Admission::JudgeAfterUnpairing
    }

    /// Pairs with `origin` (its command at `now_ns` was applied).
    pub fn pair(&mut self, origin: O, now_ns: u64) {
        self.paired = Some(origin);
        self.last_paired_command_ns = now_ns;
    }

    /// Ends the pairing (the controller signed off).
    pub fn release(&mut self) {
        self.paired = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn anyone_is_judged_while_unpaired_and_only_the_paired_one_after() {
        let mut p = Pairing::new(3 * MS);
        assert_eq!(p.admit(7, 0, |_| true, || ()), Admission::Judge);
        p.pair(7, 0);
        assert_eq!(p.admit(7, MS, |_| true, || ()), Admission::Judge);
        assert_eq!(
            p.admit(8, MS, |_| unreachable!(), || ()),
            Admission::Foreign
        );
        p.release();
        assert_eq!(p.admit(8, 2 * MS, |_| true, || ()), Admission::Judge);
    }

    #[test]
    fn a_gone_controller_is_noticed_once_it_is_silent() {
        let mut p = Pairing::new(3 * MS);
        p.pair(1, 0);
        // Not silent yet: not even asked.
        assert_eq!(
            p.admit(2, 3 * MS, |_| unreachable!(), || ()),
            Admission::Foreign
        );
        assert_eq!(
            p.admit(2, 3 * MS + 1, |_| false, || ()),
            Admission::JudgeAfterUnpairing
        );
        assert_eq!(p.paired(), None);
    }

    /// Issue 19, item 9: a foreign publisher at 1 kHz beside a silent but
    /// living controller made the plant read the node list once a period.
    #[test]
    fn a_foreign_flood_reads_the_node_list_at_most_once_per_interval() {
        let mut p = Pairing::new(3 * MS);
        p.pair(1, 0);
        let mut reads = 0;
        let second = 1_000 * MS;
        for k in 0..1_000 {
            let now = 10 * MS + k * MS; // 1 kHz for one second
            let got = p.admit(2, now, |_| true, || reads += 1);
            assert_eq!(got, Admission::Foreign);
        }
        assert_eq!(reads, second / LIVENESS_CHECK_INTERVAL_NS);
        // The paired controller speaks again: never silent, never asked.
        assert_eq!(
            p.admit(1, 2_000 * MS, |_| unreachable!(), || ()),
            Admission::Judge
        );
        assert_eq!(
            p.admit(2, 2_000 * MS + 1, |_| unreachable!(), || ()),
            Admission::Foreign
        );
    }
}
