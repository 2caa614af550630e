//! iceoryx2 ports for the three roles: the plant (or a hardware bridge), the
//! controller and a monitor. Only payloads cross this layer; the physics stays
//! outside.
//!
//! Each role owns one iceoryx2 node, built with iceoryx2's own signal
//! handling disabled (the daemons own SIGINT/SIGTERM through `ctrlc`).
//! Creating a node also removes the resources of nodes whose processes died
//! (iceoryx2's default), which is how a restarted daemon replaces one killed
//! with `kill -9`.
//!
//! All ports use [`Svc`] ([`rt_service::RtIpc`]), which is iceoryx2's `ipc`
//! service with the per-sample `Rc` taken from a preallocated pool; on the
//! wire it is `ipc::Service`.
//!
//! Besides the three publish-subscribe services of [`crate::wire`], two event
//! services wake a waiting peer: `.../command_ready` (controller to plant) and
//! `.../state_ready` (plant to controller). Both are optional for a bridge:
//! a peer that polls never needs them.

use std::time::Duration;

use iceoryx2::identifiers::{UniqueNodeId, UniquePublisherId};
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::wire::{self, JointState, ServiceNames, Telemetry, TimingWindow, TorqueCommand};

mod liveness;
pub mod rt_service;

pub use liveness::LivenessProbe;

/// The service flavour every port of this project uses: `ipc::Service`
/// with pooled sample state, so that publishing allocates nothing.
pub type Svc = rt_service::RtIpc;

/// Buffer of the controller's joint-state subscriber: a controller that fell
/// behind reads the newest of at most this many states (older ones are
/// overwritten).
pub const STATE_BUFFER: usize = 4;
/// Buffer of the plant's command subscriber. It holds every command of a
/// burst so that the plant can validate and count each one.
pub const COMMAND_BUFFER: usize = 16;
/// Buffer of a telemetry subscriber such as `nncomp watch`: about 1 s at
/// 1 kHz, a little more than [`TELEMETRY_HISTORY`], so that the sample that
/// delivers a late subscriber's history does not overwrite its oldest entry.
pub const TELEMETRY_BUFFER: usize = 1024;
/// `subscriber_max_buffer_size` of the joint-state, command and telemetry
/// services, and the buffer of a recorder's subscribers on them: room for
/// 4 ms at the 1 MHz-ish rate of a lockstep run, 4 s at 1 kHz, so that a
/// recorder polling every millisecond keeps every sample. The loop's own
/// subscribers ask for their smaller buffers above.
pub const MONITOR_BUFFER: usize = 4096;
/// `subscriber_max_buffer_size` of the timing service (one event a second).
pub const TIMING_BUFFER: usize = 16;
/// Publishers allowed on the timing service: the controller and a
/// restarted one.
pub const MAX_TIMING_PUBLISHERS: usize = 2;
/// History of the timing service: a monitor that subscribes late gets the
/// last window at once with the next one.
pub const TIMING_HISTORY: usize = 1;
/// Publishers allowed on the command service: the controller, a restarted
/// controller whose predecessor is not yet cleaned up, and tools.
pub const MAX_COMMAND_PUBLISHERS: usize = 4;
/// Publishers allowed on the joint-state service.
pub const MAX_STATE_PUBLISHERS: usize = 2;
/// Publishers allowed on the telemetry service: the controller and a
/// restarted one.
pub const MAX_TELEMETRY_PUBLISHERS: usize = 2;
/// Subscribers allowed on each service (monitors included).
pub const MAX_SUBSCRIBERS: usize = 16;
/// History of the joint-state service: a late subscriber gets the last state.
pub const STATE_HISTORY: usize = 1;
/// History of the command service: none (an old command must never be
/// delivered to a plant that starts later).
pub const COMMAND_HISTORY: usize = 0;
/// History of the telemetry service: a monitor that subscribes late starts
/// with the last second at 1 kHz (iceoryx2 delivers it with the
/// publisher's next sample). It costs shared memory: the publisher's pool
/// holds this many samples more (144 B each plus iceoryx2's header, about
/// 150 KiB) on top of its subscribers' buffers.
pub const TELEMETRY_HISTORY: usize = 1000;
/// Every publish-subscribe service overwrites the oldest sample of a full
/// subscriber queue rather than blocking the publisher.
pub const SAFE_OVERFLOW: bool = true;

/// Why a port could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// Creating the node, a service or a port failed (at start-up).
    #[error("iceoryx2 setup of {what} failed: {detail}")]
    Setup {
        /// Which node, service or port.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// Sending a sample failed.
    #[error("iceoryx2 send failed: {0:?}")]
    Send(SendError),
    /// Receiving a sample failed.
    #[error("iceoryx2 receive failed: {0:?}")]
    Receive(ReceiveError),
    /// Notifying or waiting on an event failed.
    #[error("iceoryx2 event failed")]
    Event,
    /// Checking a subscriber's connections failed.
    #[error("iceoryx2 connection failed: {0:?}")]
    Connection(iceoryx2::port::update_connections::ConnectionFailure),
}

fn setup<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> TransportError {
    let what = what.into();
    move |e| TransportError::Setup {
        what,
        detail: format!("{e:?}"),
    }
}

/// iceoryx2 looks for its config file (`config/iceoryx2.toml`, then the
/// user's, then the system's) when the first node is created, and warns
/// "No config file was loaded, a config with default values will be used"
/// when there is none, which is the usual case: every process of every run
/// printed it. The lookup is made here once, before the first node, with
/// iceoryx2's log level at `Error` for that call only: a config file is
/// still found and used, its absence is no longer a warning. (So is a file
/// found but unreadable, which iceoryx2 skips as before: its warning about
/// it is lost too, the price of not patching iceoryx2.)
fn look_up_iceoryx2_config() {
    let _ = iceoryx2_config();
}

/// iceoryx2's global config, looked up as `node` does (without the "No
/// config file was loaded" warning): for code that lists nodes without
/// creating one (`nncomp list`).
pub fn iceoryx2_config() -> &'static iceoryx2::config::Config {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        use iceoryx2::prelude::{set_log_level, LogLevel};
        let level = match iceoryx2_log::get_log_level() {
            0 => LogLevel::Trace,
            1 => LogLevel::Debug,
            2 => LogLevel::Info,
            3 => LogLevel::Warn,
            4 => LogLevel::Error,
            _ => LogLevel::Fatal,
        };
        set_log_level(LogLevel::Error);
        let _ = iceoryx2::config::Config::global_config();
        set_log_level(level);
    });
    iceoryx2::config::Config::global_config()
}

/// A node of the given role (`plant`, `controller`, `monitor`) of instance
/// `instance`, with iceoryx2's signal handling off.
fn node(role: &str, instance: &str) -> Result<Node<Svc>, TransportError> {
    look_up_iceoryx2_config();
    let name = format!("nncomp-{role}-{instance}");
    let node_name = NodeName::new(&name).map_err(setup(format!("node name {name}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(setup(format!("node {name}")))
}

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(setup(format!("service name {name}")))
}

type PubSubService<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>;

/// The quality of service of one publish-subscribe service (docs/CONTRACT.md
/// lists the same numbers); every service has safe overflow.
struct Qos {
    max_publishers: usize,
    subscriber_max_buffer_size: usize,
    history_size: usize,
}

const STATE_QOS: Qos = Qos {
    max_publishers: MAX_STATE_PUBLISHERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: STATE_HISTORY,
};

const COMMAND_QOS: Qos = Qos {
    max_publishers: MAX_COMMAND_PUBLISHERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: COMMAND_HISTORY,
};

const TELEMETRY_QOS: Qos = Qos {
    max_publishers: MAX_TELEMETRY_PUBLISHERS,
    subscriber_max_buffer_size: MONITOR_BUFFER,
    history_size: TELEMETRY_HISTORY,
};

const TIMING_QOS: Qos = Qos {
    max_publishers: MAX_TIMING_PUBLISHERS,
    subscriber_max_buffer_size: TIMING_BUFFER,
    history_size: TIMING_HISTORY,
};

/// Opens (or creates) the publish-subscribe service `name` of payload `T`.
fn pubsub_service<T>(
    node: &Node<Svc>,
    name: &str,
    qos: &Qos,
) -> Result<PubSubService<T>, TransportError>
where
    T: core::fmt::Debug + ZeroCopySend + 'static,
{
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .history_size(qos.history_size)
        .enable_safe_overflow(SAFE_OVERFLOW)
        .open_or_create()
        .map_err(setup(name.to_owned()))
}

fn state_service(
    node: &Node<Svc>,
    names: &ServiceNames,
) -> Result<PubSubService<JointState>, TransportError> {
    pubsub_service(node, &names.joint_state, &STATE_QOS)
}

fn command_service(
    node: &Node<Svc>,
    names: &ServiceNames,
) -> Result<PubSubService<TorqueCommand>, TransportError> {
    pubsub_service(node, &names.torque_command, &COMMAND_QOS)
}

fn telemetry_service(
    node: &Node<Svc>,
    names: &ServiceNames,
) -> Result<PubSubService<Telemetry>, TransportError> {
    pubsub_service(node, &names.telemetry, &TELEMETRY_QOS)
}

fn timing_service(
    node: &Node<Svc>,
    names: &ServiceNames,
) -> Result<PubSubService<TimingWindow>, TransportError> {
    pubsub_service(node, &names.timing, &TIMING_QOS)
}

type EventService = iceoryx2::service::port_factory::event::PortFactory<Svc>;

fn event_service(node: &Node<Svc>, name: &str) -> Result<EventService, TransportError> {
    node.service_builder(&service_name(name)?)
        .event()
        .open_or_create()
        .map_err(setup(name.to_owned()))
}

fn notifier(node: &Node<Svc>, name: &str) -> Result<Notifier<Svc>, TransportError> {
    event_service(node, name)?
        .notifier_builder()
        .create()
        .map_err(setup(format!("notifier on {name}")))
}

fn listener(node: &Node<Svc>, name: &str) -> Result<Listener<Svc>, TransportError> {
    event_service(node, name)?
        .listener_builder()
        .create()
        .map_err(setup(format!("listener on {name}")))
}

fn command_ready_name(instance: &str) -> String {
    format!(
        "{}/{instance}/{}",
        wire::SERVICE_PREFIX,
        wire::COMMAND_READY_EVENT
    )
}

fn state_ready_name(instance: &str) -> String {
    format!(
        "{}/{instance}/{}",
        wire::SERVICE_PREFIX,
        wire::STATE_READY_EVENT
    )
}

/// Drains `listener` without blocking, or waits up to `timeout` for one
/// notification. Returns whether anything arrived. A wait interrupted by a
/// signal is "nothing arrived": the caller's loop then sees its stop flag.
///
/// iceoryx2 0.10's timed waits are coarse on these machines (a 1 ms wait
/// took 4-12 ms, and one under 1 us blocked until the next notification),
/// so the daemons' loops use [`Duration::ZERO`] polls plus
/// `clock_nanosleep` for their timing, never this timeout.
fn wait_event(listener: &Listener<Svc>, timeout: Duration) -> Result<bool, TransportError> {
    let n = if timeout.is_zero() {
        listener.try_wait(|_| {})
    } else {
        listener.timed_wait(|_| {}, timeout.max(Duration::from_micros(1)))
    };
    match n {
        Ok(n) => Ok(n > 0),
        Err(ListenerWaitError::InterruptSignal) => Ok(false),
        Err(_) => Err(TransportError::Event),
    }
}

/// Who sent a sample: the iceoryx2 publisher and the node that owns it, as
/// every sample's header carries them. The plant pairs with one
/// controller's publisher, the controller with one plant's
/// (docs/CONTRACT.md, "Pairing").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origin {
    publisher: UniquePublisherId,
    node: UniqueNodeId,
}

impl Origin {
    fn of<T: core::fmt::Debug + ZeroCopySend>(
        sample: &iceoryx2::sample::Sample<Svc, T, ()>,
    ) -> Self {
        Self {
            publisher: sample.origin(),
            node: sample.header().node_id(),
        }
    }
}

/// The plant's side: publishes joint states, receives commands.
pub struct PlantPorts {
    state: Publisher<Svc, JointState, ()>,
    commands: Subscriber<Svc, TorqueCommand, ()>,
    state_ready: Notifier<Svc>,
    command_ready: Listener<Svc>,
    _telemetry: PubSubService<Telemetry>,
    // Declared last, so dropped after the ports.
    node: Node<Svc>,
}

impl PlantPorts {
    /// Opens (or creates) the services of `instance` for the plant role.
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        let names = wire::service_names(instance).map_err(|detail| TransportError::Setup {
            what: "instance name".into(),
            detail,
        })?;
        let node = node("plant", instance)?;
        let state = state_service(&node, &names)?
            .publisher_builder()
            .create()
            .map_err(setup(format!("publisher on {}", names.joint_state)))?;
        let commands = command_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(COMMAND_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.torque_command)))?;
        // Telemetry is the controller's; holding the service here makes sure
        // it exists with this contract's settings for as long as the plant
        // runs (a dropped handle would let iceoryx2 remove it at once).
        let telemetry = telemetry_service(&node, &names)?;
        let state_ready = notifier(&node, &state_ready_name(instance))?;
        let command_ready = listener(&node, &command_ready_name(instance))?;
        Ok(Self {
            state,
            commands,
            state_ready,
            command_ready,
            _telemetry: telemetry,
            node,
        })
    }

    /// Publishes a joint state and wakes a waiting controller.
    pub fn publish(&self, state: &JointState) -> Result<(), TransportError> {
        self.state.send_copy(*state).map_err(TransportError::Send)?;
        self.state_ready
            .notify()
            .map_err(|_| TransportError::Event)?;
        Ok(())
    }

    /// The next received command, oldest first, if any.
    pub fn receive(&self) -> Result<Option<TorqueCommand>, TransportError> {
        Ok(self.receive_with_origin()?.map(|(command, _)| command))
    }

    /// The next received command with its sender, oldest first, if any.
    pub fn receive_with_origin(&self) -> Result<Option<(TorqueCommand, Origin)>, TransportError> {
        Ok(self
            .commands
            .receive()
            .map_err(TransportError::Receive)?
            .map(|sample| (*sample, Origin::of(&sample))))
    }

    /// A probe that tells whether the node of an [`Origin`] is alive, from
    /// a background thread (see [`LivenessProbe`]). Not real-time: start it
    /// at start-up.
    pub fn liveness_probe(&self) -> Result<LivenessProbe, TransportError> {
        LivenessProbe::spawn(self.node.config()).map_err(|e| TransportError::Setup {
            what: "the liveness probe's thread".into(),
            detail: e.to_string(),
        })
    }

    /// Waits up to `timeout` for a controller's wake-up (zero: only drains).
    pub fn wait_for_command(&self, timeout: Duration) -> Result<bool, TransportError> {
        wait_event(&self.command_ready, timeout)
    }

    /// Whether a command is waiting, without taking it (non-blocking).
    pub fn has_command(&self) -> Result<bool, TransportError> {
        self.commands
            .has_samples()
            .map_err(TransportError::Connection)
    }

    /// The iceoryx2 node of this role.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }
}

/// The controller's side: receives joint states, publishes commands and
/// telemetry.
pub struct ControllerPorts {
    states: Subscriber<Svc, JointState, ()>,
    command: Publisher<Svc, TorqueCommand, ()>,
    telemetry: Publisher<Svc, Telemetry, ()>,
    timing: Publisher<Svc, TimingWindow, ()>,
    command_ready: Notifier<Svc>,
    state_ready: Listener<Svc>,
    instance: String,
    node: Node<Svc>,
}

impl ControllerPorts {
    /// Opens (or creates) the services of `instance` for the controller role.
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        let names = wire::service_names(instance).map_err(|detail| TransportError::Setup {
            what: "instance name".into(),
            detail,
        })?;
        let node = node("controller", instance)?;
        let states = state_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(STATE_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.joint_state)))?;
        let command = command_service(&node, &names)?
            .publisher_builder()
            .create()
            .map_err(setup(format!("publisher on {}", names.torque_command)))?;
        let telemetry = telemetry_service(&node, &names)?
            .publisher_builder()
            .create()
            .map_err(setup(format!("publisher on {}", names.telemetry)))?;
        let timing = timing_service(&node, &names)?
            .publisher_builder()
            .create()
            .map_err(setup(format!("publisher on {}", names.timing)))?;
        let state_ready = listener(&node, &state_ready_name(instance))?;
        let command_ready = notifier(&node, &command_ready_name(instance))?;
        Ok(Self {
            states,
            command,
            telemetry,
            timing,
            command_ready,
            state_ready,
            instance: instance.to_owned(),
            node,
        })
    }

    /// The instance these ports serve.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The next received joint state, oldest first, if any.
    pub fn receive(&self) -> Result<Option<JointState>, TransportError> {
        Ok(self.receive_with_origin()?.map(|(state, _)| state))
    }

    /// The next received joint state with its sender, oldest first, if any.
    pub fn receive_with_origin(&self) -> Result<Option<(JointState, Origin)>, TransportError> {
        Ok(self
            .states
            .receive()
            .map_err(TransportError::Receive)?
            .map(|sample| (*sample, Origin::of(&sample))))
    }

    /// Publishes a command and wakes a waiting plant.
    pub fn publish(&self, command: &TorqueCommand) -> Result<(), TransportError> {
        self.command
            .send_copy(*command)
            .map_err(TransportError::Send)?;
        self.command_ready
            .notify()
            .map_err(|_| TransportError::Event)?;
        Ok(())
    }

    /// Touches the state queue and the command pool without taking or
    /// sending anything, so that the next cycle finds them in the caches
    /// (the controller's warm-up). Errors are ignored: the cycle itself
    /// reports them.
    pub fn warm_up(&self) {
        let _ = self.states.has_samples();
        // A loan given back unsent returns the chunk to the pool.
        drop(self.command.loan_uninit());
    }

    /// Publishes one telemetry sample. Subscribers that fall behind lose the
    /// oldest samples (safe overflow): a monitor can never block the loop.
    pub fn publish_telemetry(&self, telemetry: &Telemetry) -> Result<(), TransportError> {
        self.telemetry
            .send_copy(*telemetry)
            .map(|_| ())
            .map_err(TransportError::Send)
    }

    /// Publishes the timing statistics of a window (once a second), with
    /// safe overflow like the telemetry.
    pub fn publish_timing(&self, timing: &TimingWindow) -> Result<(), TransportError> {
        self.timing
            .send_copy(*timing)
            .map(|_| ())
            .map_err(TransportError::Send)
    }

    /// Waits up to `timeout` for a plant's wake-up (zero: only drains).
    pub fn wait_for_state(&self, timeout: Duration) -> Result<bool, TransportError> {
        wait_event(&self.state_ready, timeout)
    }

    /// Whether a joint state is waiting, without taking it (non-blocking).
    pub fn has_state(&self) -> Result<bool, TransportError> {
        self.states
            .has_samples()
            .map_err(TransportError::Connection)
    }

    /// The iceoryx2 node of this role.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }
}

/// A monitor: receives telemetry, never publishes.
pub struct MonitorPorts {
    telemetry: Subscriber<Svc, Telemetry, ()>,
    _node: Node<Svc>,
}

impl MonitorPorts {
    /// Attaches to the telemetry of `instance`.
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        let names = wire::service_names(instance).map_err(|detail| TransportError::Setup {
            what: "instance name".into(),
            detail,
        })?;
        let node = node("monitor", instance)?;
        let telemetry = telemetry_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(TELEMETRY_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.telemetry)))?;
        Ok(Self {
            telemetry,
            _node: node,
        })
    }

    /// The next telemetry sample, oldest first, if any.
    pub fn receive(&self) -> Result<Option<Telemetry>, TransportError> {
        Ok(self
            .telemetry
            .receive()
            .map_err(TransportError::Receive)?
            .map(|sample| *sample))
    }
}

/// A watcher of the joint states: receives them, never publishes, and
/// opens the service with the contract's own settings (tools and tests that
/// observe a plant).
pub struct StateMonitorPorts {
    states: Subscriber<Svc, JointState, ()>,
    _node: Node<Svc>,
}

impl StateMonitorPorts {
    /// Attaches to the joint states of `instance`.
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        let names = wire::service_names(instance).map_err(|detail| TransportError::Setup {
            what: "instance name".into(),
            detail,
        })?;
        let node = node("state-monitor", instance)?;
        let states = state_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(STATE_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.joint_state)))?;
        Ok(Self {
            states,
            _node: node,
        })
    }

    /// The next joint state, oldest first, if any.
    pub fn receive(&self) -> Result<Option<JointState>, TransportError> {
        Ok(self
            .states
            .receive()
            .map_err(TransportError::Receive)?
            .map(|sample| *sample))
    }
}

/// One sample a recorder took off a service.
// The variants are the payloads by value (232 to 480 bytes since layout
// version 3): boxing them would allocate once per sample taken.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recorded {
    /// From `joint_state`.
    State(JointState),
    /// From `torque_command`.
    Command(TorqueCommand),
    /// From `telemetry`.
    Telemetry(Telemetry),
    /// From `timing`.
    Timing(TimingWindow),
}

/// A recorder (`nncomp record`): subscribes to all four publish-subscribe
/// services of an instance with the largest buffers they allow, and never
/// publishes. Safe overflow means a slow recorder loses its oldest samples
/// and never slows a publisher; the recorder counts the gaps itself from
/// the sequence numbers.
pub struct RecorderPorts {
    states: Subscriber<Svc, JointState, ()>,
    commands: Subscriber<Svc, TorqueCommand, ()>,
    telemetry: Subscriber<Svc, Telemetry, ()>,
    timing: Subscriber<Svc, TimingWindow, ()>,
    _node: Node<Svc>,
}

impl RecorderPorts {
    /// Attaches to the services of `instance` (creating them with the
    /// contract's settings if the run has not started yet), as a node of
    /// role `recorder`.
    pub fn open(instance: &str) -> Result<Self, TransportError> {
        Self::open_as(instance, "recorder")
    }

    /// [`Self::open`] with another role in the node's name (`watch`).
    pub fn open_as(instance: &str, role: &str) -> Result<Self, TransportError> {
        let names = wire::service_names(instance).map_err(|detail| TransportError::Setup {
            what: "instance name".into(),
            detail,
        })?;
        let node = node(role, instance)?;
        let states = state_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(MONITOR_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.joint_state)))?;
        let commands = command_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(MONITOR_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.torque_command)))?;
        let telemetry = telemetry_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(MONITOR_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.telemetry)))?;
        let timing = timing_service(&node, &names)?
            .subscriber_builder()
            .buffer_size(TIMING_BUFFER)
            .create()
            .map_err(setup(format!("subscriber on {}", names.timing)))?;
        Ok(Self {
            states,
            commands,
            telemetry,
            timing,
            _node: node,
        })
    }

    /// Drains every subscriber, oldest first within each service, into
    /// `sink`; returns how many samples it took.
    pub fn drain(&self, mut sink: impl FnMut(Recorded)) -> Result<usize, TransportError> {
        let mut n = 0;
        while let Some(s) = self.states.receive().map_err(TransportError::Receive)? {
            sink(Recorded::State(*s));
            n += 1;
        }
        while let Some(s) = self.commands.receive().map_err(TransportError::Receive)? {
            sink(Recorded::Command(*s));
            n += 1;
        }
        while let Some(s) = self.telemetry.receive().map_err(TransportError::Receive)? {
            sink(Recorded::Telemetry(*s));
            n += 1;
        }
        while let Some(s) = self.timing.receive().map_err(TransportError::Receive)? {
            sink(Recorded::Timing(*s));
            n += 1;
        }
        Ok(n)
    }
}

/// Whether a live node of `role` serves `instance` (by iceoryx2's node
/// list and file-lock liveness). Not real-time safe: it reads the file
/// system. Dead nodes found on the way are cleaned up.
pub fn peer_alive(own: &Node<Svc>, role: &str, instance: &str) -> bool {
    let wanted = format!("nncomp-{role}-{instance}");
    let mut alive = false;
    let _ = Node::<Svc>::list(own.config(), |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(details) = view.details() {
                if details.name().as_str() == wanted {
                    alive = true;
                }
            }
        }
        CallbackProgression::Continue
    });
    own.try_cleanup_dead_nodes();
    alive
}
