//! The [`SERVICES`] and [`PLANT_NODE`] checks: the services exist with the
//! contract's settings, and a live node `nncomp-plant-<instance>` serves
//! them.
//!
//! A probe node (`nncomp-conform-<instance>`) opens, without creating, each
//! publish-subscribe service with the contract's settings set explicitly,
//! as the transport does, so that iceoryx2 refuses a service whose settings
//! are below them and the refusal names the setting; then it compares the
//! settings the service was created with to the contract's table exactly
//! (iceoryx2 accepts more than asked for; the contract says "exactly"). The
//! event services must carry iceoryx2's default settings. The services are
//! seen as whoever created them: start the plant side alone on a fresh
//! instance to check its own settings.

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::static_config::publish_subscribe::StaticConfig;

use super::{CheckResult, Options, PLANT_NODE, SERVICES};
use crate::transport::{
    Svc, COMMAND_HISTORY, MAX_COMMAND_PUBLISHERS, MAX_STATE_PUBLISHERS, MAX_SUBSCRIBERS,
    MAX_TELEMETRY_PUBLISHERS, MONITOR_BUFFER, SAFE_OVERFLOW, STATE_HISTORY, TELEMETRY_HISTORY,
};
use crate::wire::{self, JointState, Telemetry, TorqueCommand};

/// The refusal of a service that does not exist.
const DOES_NOT_EXIST: &str = "does not exist";

/// The two results of the probe.
pub(crate) struct Probe {
    pub services: CheckResult,
    pub plant_node: CheckResult,
}

/// One publish-subscribe service's settings (docs/CONTRACT.md, "Quality of
/// service").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Qos {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub subscriber_max_buffer_size: usize,
    pub history_size: usize,
    pub safe_overflow: bool,
}

/// The contract's settings of `joint_state`.
pub(crate) const STATE_QOS: Qos = Qos {
    max_publishers: MAX_STATE_PUBLISHERS,
    max_subscribers: MAX_SUBSCRIBERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: STATE_HISTORY,
    safe_overflow: SAFE_OVERFLOW,
};

/// The contract's settings of `torque_command`.
pub(crate) const COMMAND_QOS: Qos = Qos {
    max_publishers: MAX_COMMAND_PUBLISHERS,
    max_subscribers: MAX_SUBSCRIBERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: COMMAND_HISTORY,
    safe_overflow: SAFE_OVERFLOW,
};

/// The contract's settings of `telemetry`.
pub(crate) const TELEMETRY_QOS: Qos = Qos {
    max_publishers: MAX_TELEMETRY_PUBLISHERS,
    max_subscribers: MAX_SUBSCRIBERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: TELEMETRY_HISTORY,
    safe_overflow: SAFE_OVERFLOW,
};

impl Qos {
    fn of(config: &StaticConfig) -> Self {
        Self {
            max_publishers: config.max_publishers(),
            max_subscribers: config.max_subscribers(),
            subscriber_max_buffer_size: config.subscriber_max_buffer_size(),
            history_size: config.history_size(),
            safe_overflow: config.has_safe_overflow(),
        }
    }
}

/// The settings in which `found` differs from `contract`, named as the
/// contract's table names them: `setting found (contract wanted)`.
pub(crate) fn qos_differences(found: &Qos, contract: &Qos) -> Vec<String> {
    let mut out = Vec::new();
    let mut compare = |name: &str, f: String, c: String| {
        if f != c {
            out.push(format!("{name} {f} (contract: {c})"));
        }
    };
    compare(
        "max_publishers",
        found.max_publishers.to_string(),
        contract.max_publishers.to_string(),
    );
    compare(
        "max_subscribers",
        found.max_subscribers.to_string(),
        contract.max_subscribers.to_string(),
    );
    compare(
        "subscriber_max_buffer_size",
        found.subscriber_max_buffer_size.to_string(),
        contract.subscriber_max_buffer_size.to_string(),
    );
    compare(
        "history_size",
        found.history_size.to_string(),
        contract.history_size.to_string(),
    );
    compare(
        "enable_safe_overflow",
        found.safe_overflow.to_string(),
        contract.safe_overflow.to_string(),
    );
    out
}

/// What an iceoryx2 refusal to open a publish-subscribe service with the
/// contract's settings means, naming the setting.
pub(crate) fn pubsub_refusal(e: &PublishSubscribeOpenError, contract: &Qos) -> String {
    use PublishSubscribeOpenError as E;
    match e {
        E::DoesNotExist => DOES_NOT_EXIST.into(),
        E::IncompatibleTypes => {
            "payload type differs (type name, size or alignment, or a user header)".into()
        }
        E::IncompatibleMessagingPattern => "is not a publish-subscribe service".into(),
        E::DoesNotSupportRequestedAmountOfPublishers => format!(
            "max_publishers below the contract's {}",
            contract.max_publishers
        ),
        E::DoesNotSupportRequestedAmountOfSubscribers => format!(
            "max_subscribers below the contract's {}",
            contract.max_subscribers
        ),
        E::DoesNotSupportRequestedMinBufferSize => format!(
            "subscriber_max_buffer_size below the contract's {}",
            contract.subscriber_max_buffer_size
        ),
        E::DoesNotSupportRequestedMinHistorySize => format!(
            "history_size below the contract's {}",
            contract.history_size
        ),
        E::IncompatibleOverflowBehavior => "enable_safe_overflow is not true".into(),
        other => format!("cannot be opened: {other:?}"),
    }
}

fn open_pubsub<T>(node: &Node<Svc>, name: &str, qos: &Qos) -> Result<Qos, String>
where
    T: core::fmt::Debug + ZeroCopySend + 'static,
{
    let service_name = ServiceName::new(name).map_err(|e| format!("{e:?}"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .history_size(qos.history_size)
        .enable_safe_overflow(qos.safe_overflow)
        .open()
        .map(|factory| Qos::of(factory.static_config()))
        .map_err(|e| pubsub_refusal(&e, qos))
}

/// `None` if the event service does not exist (the contract makes them
/// optional for a bridge); otherwise its differences from iceoryx2's
/// defaults, or the refusal.
fn open_event(node: &Node<Svc>, name: &str) -> Option<Result<Vec<String>, String>> {
    let service_name = match ServiceName::new(name) {
        Ok(n) => n,
        Err(e) => return Some(Err(format!("{e:?}"))),
    };
    let factory = match node.service_builder(&service_name).event().open() {
        Ok(f) => f,
        Err(EventOpenError::DoesNotExist) => return None,
        Err(EventOpenError::IncompatibleMessagingPattern) => {
            return Some(Err("is not an event service".into()))
        }
        Err(e) => return Some(Err(format!("cannot be opened: {e:?}"))),
    };
    let found = factory.static_config();
    let defaults = &node.config().defaults.event;
    let mut out = Vec::new();
    let mut compare = |what: &str, f: String, d: String| {
        if f != d {
            out.push(format!("{what} {f} (iceoryx2's default: {d})"));
        }
    };
    compare(
        "max_notifiers",
        found.max_notifiers().to_string(),
        defaults.max_notifiers.to_string(),
    );
    compare(
        "max_listeners",
        found.max_listeners().to_string(),
        defaults.max_listeners.to_string(),
    );
    compare(
        "max_nodes",
        found.max_nodes().to_string(),
        defaults.max_nodes.to_string(),
    );
    compare(
        "event_id_max_value",
        found.event_id_max_value().to_string(),
        defaults.event_id_max_value.to_string(),
    );
    compare(
        "deadline",
        format!("{:?}", found.deadline()),
        format!("{:?}", defaults.deadline),
    );
    let id = |e: Option<EventId>| format!("{:?}", e.map(|e| e.as_value()));
    compare(
        "notifier_created_event",
        id(found.notifier_created_event()),
        format!("{:?}", defaults.notifier_created_event),
    );
    compare(
        "notifier_dropped_event",
        id(found.notifier_dropped_event()),
        format!("{:?}", defaults.notifier_dropped_event),
    );
    compare(
        "notifier_dead_event",
        id(found.notifier_dead_event()),
        format!("{:?}", defaults.notifier_dead_event),
    );
    Some(Ok(out))
}

/// Whether a live node named `name` exists.
fn node_alive(node: &Node<Svc>, name: &str) -> bool {
    let mut alive = false;
    let _ = Node::<Svc>::list(node.config(), |state| {
        if let NodeState::Alive(view) = &state {
            if view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == name)
            {
                alive = true;
            }
        }
        CallbackProgression::Continue
    });
    alive
}

/// Runs both checks with a probe node of its own.
pub(crate) fn probe(opts: &Options) -> Probe {
    let instance = &opts.instance;
    let node = NodeName::new(&format!("nncomp-conform-{instance}"))
        .map_err(|e| format!("{e:?}"))
        .and_then(|name| {
            NodeBuilder::new()
                .name(&name)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Svc>()
                .map_err(|e| format!("{e:?}"))
        });
    let node = match node {
        Ok(node) => node,
        Err(e) => {
            let why = format!("not run: no iceoryx2 node could be created: {e}");
            return Probe {
                services: CheckResult::fail(SERVICES, why.clone()),
                plant_node: CheckResult::fail(PLANT_NODE, why),
            };
        }
    };
    Probe {
        services: services(&node, instance),
        plant_node: plant_node(&node, instance),
    }
}

fn services(node: &Node<Svc>, instance: &str) -> CheckResult {
    let names = match wire::service_names(instance) {
        Ok(n) => n,
        Err(e) => return CheckResult::fail(SERVICES, e),
    };
    let mut problems = Vec::new();
    let mut judge = |service: &str, opened: Result<Qos, String>, contract: &Qos| match opened {
        Ok(found) => {
            let diffs = qos_differences(&found, contract);
            if !diffs.is_empty() {
                problems.push(format!("{service}: {}", diffs.join(", ")));
            }
        }
        Err(e) => problems.push(format!("{service}: {e}")),
    };
    judge(
        "joint_state",
        open_pubsub::<JointState>(node, &names.joint_state, &STATE_QOS),
        &STATE_QOS,
    );
    judge(
        "torque_command",
        open_pubsub::<TorqueCommand>(node, &names.torque_command, &COMMAND_QOS),
        &COMMAND_QOS,
    );
    // A plant that opens telemetry only to make it exist does not keep it
    // unless it holds the port factory (nncomp-plant drops it, so the
    // service is gone again at once). Absent is harmless: the controller
    // creates it with the contract's settings. Present, it must have them.
    let mut absent = Vec::new();
    match open_pubsub::<Telemetry>(node, &names.telemetry, &TELEMETRY_QOS) {
        Err(e) if e == DOES_NOT_EXIST => absent.push("telemetry"),
        opened => judge("telemetry", opened, &TELEMETRY_QOS),
    }
    for event in ["command_ready", "state_ready"] {
        let name = format!("{}/{instance}/{event}", wire::SERVICE_PREFIX);
        match open_event(node, &name) {
            None => absent.push(event),
            Some(Ok(diffs)) if diffs.is_empty() => {}
            Some(Ok(diffs)) => problems.push(format!("{event}: {}", diffs.join(", "))),
            Some(Err(e)) => problems.push(format!("{event}: {e}")),
        }
    }
    let present: Vec<&str> = [
        "joint_state",
        "torque_command",
        "telemetry",
        "command_ready",
        "state_ready",
    ]
    .into_iter()
    .filter(|s| !absent.contains(s))
    .collect();
    let absent_text = if absent.is_empty() {
        String::new()
    } else {
        format!(
            "; not present, which is harmless: {} (the controller creates them)",
            absent.join(", ")
        )
    };
    if problems.is_empty() {
        CheckResult::pass(
            SERVICES,
            format!(
                "{} with the contract's settings (events: iceoryx2's defaults){absent_text}",
                present.join(", ")
            ),
        )
    } else {
        CheckResult::fail(SERVICES, problems.join("; "))
    }
    .with("problems", problems.len())
}

fn plant_node(node: &Node<Svc>, instance: &str) -> CheckResult {
    let plant = format!("nncomp-plant-{instance}");
    let controller = format!("nncomp-controller-{instance}");
    let plant_alive = node_alive(node, &plant);
    let controller_alive = node_alive(node, &controller);
    match (plant_alive, controller_alive) {
        (true, false) => CheckResult::pass(PLANT_NODE, format!("live node {plant}")),
        (false, _) => CheckResult::fail(
            PLANT_NODE,
            format!("no live node {plant} (the controller looks for it to tell a gone plant from a silent one)"),
        ),
        (true, true) => CheckResult::fail(
            PLANT_NODE,
            format!("live node {plant}, but also a live {controller}: stop that controller, its commands would mix with the checker's"),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_settings_have_no_differences() {
        assert!(qos_differences(&STATE_QOS, &STATE_QOS).is_empty());
    }

    #[test]
    fn a_difference_names_the_setting_and_both_values() {
        let found = Qos {
            subscriber_max_buffer_size: 32,
            safe_overflow: false,
            ..COMMAND_QOS
        };
        let d = qos_differences(&found, &COMMAND_QOS);
        assert_eq!(
            d,
            [
                "subscriber_max_buffer_size 32 (contract: 4096)",
                "enable_safe_overflow false (contract: true)"
            ]
        );
    }

    #[test]
    fn a_refusal_names_the_setting() {
        let r = pubsub_refusal(
            &PublishSubscribeOpenError::DoesNotSupportRequestedMinHistorySize,
            &STATE_QOS,
        );
        assert_eq!(r, "history_size below the contract's 1");
        let r = pubsub_refusal(
            &PublishSubscribeOpenError::DoesNotSupportRequestedAmountOfPublishers,
            &COMMAND_QOS,
        );
        assert_eq!(r, "max_publishers below the contract's 4");
    }
}
