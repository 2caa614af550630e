//! A second controller inside the checker's process: its own iceoryx2 node
//! and command publisher (and a notifier on `command_ready`, so that a
//! plant side blocking on it wakes at once), and nothing else. The checks
//! of pairing, replays and foreign traffic send with it; the checker's
//! [`Session`](super::session::Session) receives the states.
//!
//! It opens no telemetry or timing publisher: those services allow two
//! publishers, and the checker's own ports already hold one of each.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

use super::services::COMMAND_QOS;
use crate::transport::Svc;
use crate::wire::{self, TorqueCommand, COMMAND_READY_EVENT, SERVICE_PREFIX};

/// Another publisher on the instance's `torque_command` service.
pub(crate) struct CommandSender {
    publisher: Publisher<Svc, TorqueCommand, ()>,
    notifier: Notifier<Svc>,
    // Declared last, so dropped after the ports.
    _node: Node<Svc>,
}

impl CommandSender {
    /// Opens a fresh node `nncomp-controller-<instance>` (the name a
    /// controller's node has) and its ports on existing services.
    pub fn open(instance: &str) -> Result<Self, String> {
        let names = wire::service_names(instance)?;
        let name = format!("nncomp-controller-{instance}");
        let node = NodeBuilder::new()
            .name(&NodeName::new(&name).map_err(|e| format!("node name {name}: {e:?}"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| format!("node {name}: {e:?}"))?;
        let q = COMMAND_QOS;
        let service = node
            .service_builder(
                &ServiceName::new(&names.torque_command).map_err(|e| format!("{e:?}"))?,
            )
            .publish_subscribe::<TorqueCommand>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .history_size(q.history_size)
            .enable_safe_overflow(q.safe_overflow)
            .open()
            .map_err(|e| format!("{}: {e:?}", names.torque_command))?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| format!("publisher on {}: {e:?}", names.torque_command))?;
        let event = format!("{SERVICE_PREFIX}/{instance}/{COMMAND_READY_EVENT}");
        let notifier = node
            .service_builder(&ServiceName::new(&event).map_err(|e| format!("{e:?}"))?)
            .event()
            .open_or_create()
            .map_err(|e| format!("{event}: {e:?}"))?
            .notifier_builder()
            .create()
            .map_err(|e| format!("notifier on {event}: {e:?}"))?;
        Ok(Self {
            publisher,
            notifier,
            _node: node,
        })
    }

    /// Publishes `command` as it is (the caller stamps it) and notifies
    /// `command_ready`.
    pub fn publish(&self, command: &TorqueCommand) -> Result<(), String> {
        self.publisher
            .send_copy(*command)
            .map_err(|e| format!("a second controller could not publish: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| format!("a second controller could not notify: {e:?}"))?;
        Ok(())
    }
}
