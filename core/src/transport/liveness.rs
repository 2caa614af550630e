//! "Is this node alive?", answered off the real-time thread.
//!
//! iceoryx2 tells whether a node lives only through its node list
//! (`Node::list`), which reads a directory and each node's files: on these
//! machines about 0.3 ms per node, 5-8 ms with a few dozen nodes around. A
//! plant that read it on its own thread whenever a foreign publisher sent
//! lost periods of its safety clock (benches/foreign_traffic.rs). So the
//! read runs on a thread of its own: the real-time side only stores a
//! question and loads the answer, a few atomics, no lock, no allocation,
//! no system call.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;

use super::{Origin, Svc};

/// How often the probe's thread looks for a question.
const POLL: Duration = Duration::from_millis(1);

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    /// Number of the last question asked (0: none yet).
    asked: AtomicU64,
    /// Number of the last question answered.
    answered: AtomicU64,
    /// The node asked about, as two halves of its `u128` id.
    node_hi: AtomicU64,
    node_lo: AtomicU64,
    /// The answer to question `answered`.
    alive: AtomicBool,
}

/// A question about one node's liveness, answered by a background thread.
pub struct LivenessProbe {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl LivenessProbe {
    /// Starts the probe's thread, which reads the node lists of `config`.
    /// Not real-time (spawns a thread).
    pub fn spawn(config: &Config) -> std::io::Result<Self> {
        let shared = Arc::new(Shared::default());
        let config = config.clone();
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("nncomp-liveness".into())
            .spawn(move || answer_questions(&theirs, &config))?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Asks whether the node that sent as `origin` is alive; the number of
    /// the question, or `None` while the previous one is unanswered.
    /// Real-time safe: stores three atomics.
    pub fn ask(&self, origin: &Origin) -> Option<u64> {
        let s = &self.shared;
        let asked = s.asked.load(Ordering::Relaxed);
        if s.answered.load(Ordering::Acquire) != asked {
            return None;
        }
        let id = origin.node.value();
        s.node_hi.store((id >> 64) as u64, Ordering::Relaxed);
        s.node_lo.store(id as u64, Ordering::Relaxed);
        s.asked.store(asked + 1, Ordering::Release);
        Some(asked + 1)
    }

    /// The answer to question `question`: `Some(alive)` once it came.
    /// Real-time safe: loads two atomics.
    pub fn answer(&self, question: u64) -> Option<bool> {
        let s = &self.shared;
        (s.answered.load(Ordering::Acquire) == question).then(|| s.alive.load(Ordering::Relaxed))
    }
}

impl Drop for LivenessProbe {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The probe's thread: answers each question by one read of the node list
/// (a list that cannot be read counts the node as alive, so that a failed
/// read never unpairs a plant).
fn answer_questions(s: &Shared, config: &Config) {
    while !s.stop.load(Ordering::Relaxed) {
        let asked = s.asked.load(Ordering::Acquire);
        if asked == s.answered.load(Ordering::Relaxed) {
            std::thread::sleep(POLL);
            continue;
        }
        let id = (u128::from(s.node_hi.load(Ordering::Relaxed)) << 64)
            | u128::from(s.node_lo.load(Ordering::Relaxed));
        let mut alive = false;
        let listed = Node::<Svc>::list(config, |state| {
            if let NodeState::Alive(view) = &state {
                if view.id().value() == id {
                    alive = true;
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        });
        s.alive.store(alive || listed.is_err(), Ordering::Relaxed);
        s.answered.store(asked, Ordering::Release);
    }
}
