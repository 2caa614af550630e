//! One controller at a time: docs/CONTRACT.md, "Pairing". The state of the
//! pairing and the rule that decides whether a command is judged at all;
//! generic over the sender's identity and the liveness probe, so that it
//! is tested without iceoryx2.

use nncomp_core::transport::{LivenessProbe, Origin};

/// Questions about a silent paired controller's node are at least this far
/// apart, ns. They are answered off the real-time thread
/// ([`LivenessProbe`]), and the bound keeps that thread's node-list reads
/// (milliseconds each on a machine with many nodes) to a few per second
/// under a flood of foreign commands.
pub const LIVENESS_CHECK_INTERVAL_NS: u64 = 100_000_000;

/// Asks whether a sender's node is alive without waiting for the answer.
pub trait Liveness<O> {
    /// Asks about `origin`'s node; the question's number, or `None` while
    /// an earlier question is unanswered.
    fn ask(&mut self, origin: &O) -> Option<u64>;
    /// The answer to `question`, once it came.
    fn answer(&self, question: u64) -> Option<bool>;
}

impl Liveness<Origin> for LivenessProbe {
    fn ask(&mut self, origin: &Origin) -> Option<u64> {
        LivenessProbe::ask(self, origin)
    }

    fn answer(&self, question: u64) -> Option<bool> {
        LivenessProbe::answer(self, question)
    }
}

/// Whether a command is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// From the paired controller, or from anyone while unpaired.
    Judge,
    /// From another publisher while paired: ignored.
    Foreign,
}

/// What an answer about the paired controller said.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// No answer (yet), or no question out.
    None,
    /// Its node is alive: still paired.
    Alive,
    /// Its node is gone: unpaired now.
    Gone,
}

/// The pairing of a plant (see the module docs).
#[derive(Debug, Clone)]
pub struct Pairing<O> {
    paired: Option<O>,
    /// When the paired controller's last command (of any verdict) arrived.
    last_paired_command_ns: u64,
    /// Silence after which the paired controller's node is asked about:
    /// `max(watchdog_periods, 3)` periods.
    silent_ns: u64,
    next_question_ns: u64,
    question: Option<u64>,
}

impl<O: Copy + Eq> Pairing<O> {
    /// Unpaired; a paired controller counts as silent after `silent_ns`.
    pub fn new(silent_ns: u64) -> Self {
        Self {
            paired: None,
            last_paired_command_ns: 0,
            silent_ns,
            next_question_ns: 0,
            question: None,
        }
    }

    /// The paired controller, if any.
    pub fn paired(&self) -> Option<O> {
        self.paired
    }

    /// Decides on a command of `origin` received at `now_ns`. A command of
    /// another publisher while paired is foreign; when the paired
    /// controller has been silent for `silent_ns`, it also asks `probe`
    /// (at most once per [`LIVENESS_CHECK_INTERVAL_NS`], one question at a
    /// time) whether the paired node is alive, calling `asked` when it
    /// does. The answer comes later, through [`Self::poll`].
    pub fn admit(
        &mut self,
        origin: O,
        now_ns: u64,
        probe: &mut impl Liveness<O>,
        asked: impl FnOnce(),
    ) -> Admission {
        let Some(paired) = self.paired else {
            return Admission::Judge;
        };
        if paired == origin {
            self.last_paired_command_ns = now_ns;
            return Admission::Judge;
        }
        let silent = now_ns.saturating_sub(self.last_paired_command_ns) > self.silent_ns;
        if silent && self.question.is_none() && now_ns >= self.next_question_ns {
            if let Some(question) = probe.ask(&paired) {
                self.question = Some(question);
                self.next_question_ns = now_ns.saturating_add(LIVENESS_CHECK_INTERVAL_NS);
                asked();
            }
        }
        Admission::Foreign
    }

    /// Looks for the answer to an open question: [`Answer::Gone`] unpairs.
    /// Real-time safe.
    pub fn poll(&mut self, probe: &impl Liveness<O>) -> Answer {
        let Some(question) = self.question else {
            return Answer::None;
        };
        match probe.answer(question) {
            None => Answer::None,
            Some(true) => {
                self.question = None;
                Answer::Alive
            }
            Some(false) => {
                self.question = None;
                self.paired = None;
                Answer::Gone
            }
        }
    }

    /// Pairs with `origin` (its command at `now_ns` was applied).
    pub fn pair(&mut self, origin: O, now_ns: u64) {
        self.paired = Some(origin);
        self.last_paired_command_ns = now_ns;
        self.question = None;
    }

    /// Ends the pairing (the controller signed off).
    pub fn release(&mut self) {
        self.paired = None;
        self.question = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A probe whose answers the test gives: `alive` for every question,
    /// answered only once `answered` is set.
    #[derive(Default)]
    struct Fake {
        asked: u64,
        answered: bool,
        alive: bool,
    }

    impl Liveness<u32> for Fake {
        fn ask(&mut self, _: &u32) -> Option<u64> {
            self.asked += 1;
            self.answered = false;
            Some(self.asked)
        }
        fn answer(&self, question: u64) -> Option<bool> {
            (self.answered && question == self.asked).then_some(self.alive)
        }
    }

    #[test]
    fn anyone_is_judged_while_unpaired_and_only_the_paired_one_after() {
        let mut p = Pairing::new(3 * MS);
        let mut probe = Fake::default();
        assert_eq!(p.admit(7, 0, &mut probe, || ()), Admission::Judge);
        p.pair(7, 0);
        assert_eq!(p.admit(7, MS, &mut probe, || ()), Admission::Judge);
        assert_eq!(p.admit(8, MS, &mut probe, || ()), Admission::Foreign);
        assert_eq!(
            probe.asked, 0,
            "asked about a controller that is not silent"
        );
        p.release();
        assert_eq!(p.admit(8, 2 * MS, &mut probe, || ()), Admission::Judge);
    }

    #[test]
    fn a_gone_controller_is_noticed_once_it_is_silent_and_the_answer_came() {
        let mut p = Pairing::new(3 * MS);
        let mut probe = Fake::default();
        p.pair(1, 0);
        assert_eq!(p.admit(2, 3 * MS, &mut probe, || ()), Admission::Foreign);
        assert_eq!(probe.asked, 0, "not silent yet");
        assert_eq!(
            p.admit(2, 3 * MS + 1, &mut probe, || ()),
            Admission::Foreign
        );
        assert_eq!(probe.asked, 1);
        assert_eq!(p.poll(&probe), Answer::None, "no answer yet");
        assert_eq!(p.paired(), Some(1));
        probe.answered = true;
        assert_eq!(p.poll(&probe), Answer::Gone);
        assert_eq!(p.paired(), None);
        assert_eq!(p.admit(2, 4 * MS, &mut probe, || ()), Admission::Judge);
    }

    /// Issue 19, item 9: a foreign publisher at 1 kHz beside a silent but
    /// living controller made the plant read the node list once a period,
    /// on its own thread. Now it asks at most once per interval, and only
    /// asks: the read is the probe's.
    #[test]
    fn a_foreign_flood_asks_at_most_once_per_interval() {
        let mut p = Pairing::new(3 * MS);
        let mut probe = Fake {
            alive: true,
            ..Fake::default()
        };
        p.pair(1, 0);
        let mut asked = 0;
        for k in 0..1_000 {
            let now = 10 * MS + k * MS; // 1 kHz for one second
            assert_eq!(
                p.admit(2, now, &mut probe, || asked += 1),
                Admission::Foreign
            );
            probe.answered = true; // answered within the period
            assert_ne!(p.poll(&probe), Answer::Gone);
        }
        assert_eq!(asked, 1_000 * MS / LIVENESS_CHECK_INTERVAL_NS);
        assert_eq!(p.paired(), Some(1));
        // The paired controller speaks again: never silent, never asked.
        let before = probe.asked;
        assert_eq!(p.admit(1, 2_000 * MS, &mut probe, || ()), Admission::Judge);
        assert_eq!(
            p.admit(2, 2_000 * MS + 1, &mut probe, || ()),
            Admission::Foreign
        );
        assert_eq!(probe.asked, before);
    }
}
