//! Opening the rig's topics with the quality of service each kind of run needs.
//!
//! [`Qos::Lockstep`] must lose nothing: no safe overflow, and publishers retry until every
//! subscriber has room (backpressure), giving up only when a peer stalls for [`STALL_LIMIT`],
//! or for [`STOP_GRACE`] once the process is asked to stop. [`Qos::Realtime`] must never block the plant: safe overflow on, and
//! subscribers detect lost samples from the tick counter.

use core::fmt::Debug;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::topics::{self, MAX_NAMESPACE_LEN, Namespace, Role, Topic, TopicName};
use crate::wire::Wire;

pub type Ipc = ipc::Service;
pub type RigPublisher<T> = Publisher<Ipc, T, ()>;
pub type RigSubscriber<T> = Subscriber<Ipc, T, ()>;

/// Samples a subscriber can hold at most.
pub const MAX_BUFFER: usize = 4096;
/// Samples a subscriber of a role's own services (heartbeat, scenario) holds at most.
pub const ROLE_BUFFER: usize = 4;
/// The recorder's buffer in lockstep: how far the plant may run ahead of what is recorded.
pub const LOCKSTEP_RECORDER_BUFFER: usize = 256;
/// A lockstep publisher gives up when a subscriber has not made room for this long.
pub const STALL_LIMIT: Duration = Duration::from_secs(10);
/// Once asked to stop, a lockstep publisher still waits this long for room, so that the run's
/// final state reaches a subscriber that is merely behind (a stalled one is not waited for).
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// Why the bus could not be used. Each message says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(
        "namespace `{given}`: {why} (allowed: 1 to {MAX_NAMESPACE_LEN} ASCII letters, digits, `-`, `_`, starting with a letter or a digit)"
    )]
    Namespace { given: String, why: &'static str },
    #[error(
        "namespace `{namespace}` is already in use by another rig (a second {role} tried to join); stop it or pick another --namespace"
    )]
    NamespaceInUse { namespace: String, role: String },
    #[error(
        "namespace `{namespace}` already has a {role}{}; one {role} per namespace: stop it or pick another --namespace",
        pid.map_or(String::new(), |p| format!(" (pid {p})"))
    )]
    RoleTaken {
        namespace: String,
        role: Role,
        pid: Option<u32>,
    },
    #[error(
        "topic `{service}`: a peer uses a different wire layout than `{type_name}`; rebuild all rig binaries from one source"
    )]
    IncompatibleTypes {
        service: String,
        type_name: &'static str,
    },
    #[error(
        "topic `{service}`: a peer runs in the other mode (lockstep vs realtime); start all processes with the same scenario"
    )]
    IncompatibleMode { service: String },
    /// A lockstep publisher gave up: a subscriber had no room for [`STALL_LIMIT`] (or for
    /// [`STOP_GRACE`] after the process was asked to stop).
    #[error(
        "a subscriber took no sample for {} s (lockstep holds the publisher until every subscriber has room)",
        STALL_LIMIT.as_secs()
    )]
    Undelivered,
    #[error("{what}: {detail}")]
    Iceoryx { what: String, detail: String },
}

impl BusError {
    /// Whether the error is in what the user gave (exit code 2): a namespace that is not one.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, BusError::Namespace { .. })
    }
}

fn iceoryx(what: impl Into<String>, e: impl Debug) -> BusError {
    BusError::Iceoryx {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

/// The quality of service of a run's topics; every process of one rig uses the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Nothing is lost: a full subscriber holds its publisher back.
    Lockstep,
    /// Nothing waits: a full subscriber loses its oldest samples.
    Realtime,
}

impl Qos {
    /// Samples the recorder's subscribers hold. In lockstep the buffer only bounds how far the
    /// plant runs ahead of what is recorded (and so, beyond the open chunk, what a killed
    /// recorder loses): backpressure makes any size lossless. In realtime it is how long the
    /// recorder may stall before it loses samples: 4096 ticks, 4 s at 1 ms.
    pub fn recorder_buffer(self) -> usize {
        match self {
            Qos::Lockstep => LOCKSTEP_RECORDER_BUFFER,
            Qos::Realtime => MAX_BUFFER,
        }
    }
}

/// One process's connection to the rig's bus.
#[derive(Debug)]
pub struct RigNode {
    node: Node<Ipc>,
    namespace: Namespace,
    role: String,
    qos: Qos,
}

impl RigNode {
    /// Creates the process's node; stale resources of dead peers are cleaned up here.
    pub fn new(namespace: &Namespace, role: &str, qos: Qos) -> Result<Self, BusError> {
        set_log_level_from_env_or(LogLevel::Error);
        let name = NodeName::new(role).map_err(|e| iceoryx(format!("node name `{role}`"), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| iceoryx("cannot create the iceoryx2 node", e))?;
        Ok(Self {
            node,
            namespace: namespace.clone(),
            role: role.to_string(),
            qos,
        })
    }

    pub fn namespace(&self) -> &Namespace {
        &self.namespace
    }

    pub fn qos(&self) -> Qos {
        self.qos
    }

    /// Whether any service of this namespace exists already (another rig is using it).
    pub fn namespace_in_use(&self) -> Result<bool, BusError> {
        for topic in topics::ALL {
            let service = self.namespace.service(topic);
            let name = ServiceName::new(&service).map_err(|e| iceoryx(&service, e))?;
            let exists = Ipc::does_exist(
                &name,
                self.node.config(),
                MessagingPattern::PublishSubscribe,
            )
            .map_err(|e| iceoryx(&service, e))?;
            if exists {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Opens (or creates) one topic, with its wire type, with the rig's QoS for this mode.
    pub fn topic<T: Debug + ZeroCopySend + Wire + 'static>(
        &self,
        topic: Topic<T>,
    ) -> Result<RigTopic<T>, BusError> {
        self.topic_as(topic.name())
    }

    /// Opens the topic called `topic` as `T`, whatever its own wire type (what a peer of another
    /// build does).
    fn topic_as<T: Debug + ZeroCopySend + Wire + 'static>(
        &self,
        topic: TopicName,
    ) -> Result<RigTopic<T>, BusError> {
        let mut t = self.service::<T>(self.namespace.service(topic), self.qos, 0, MAX_BUFFER, 4)?;
        if self.qos == Qos::Lockstep {
            // The backpressure handler asks whether a stuck subscriber's node died through a
            // factory of its own (the handler must be Send, the port is not).
            let second = self
                .service::<T>(t.service.clone(), self.qos, 0, MAX_BUFFER, 4)?
                .factory;
            t.handler_factory = core::cell::RefCell::new(Some(second));
        }
        Ok(t)
    }

    /// A role's heartbeat: never blocks (safe overflow), the last one kept for newcomers.
    pub fn heartbeat(&self, role: Role) -> Result<RigTopic<crate::HeartbeatV1>, BusError> {
        let name = self.namespace.role_service(role, "heartbeat");
        self.service(name, Qos::Realtime, 1, ROLE_BUFFER, 8)
    }

    /// The scenario a role runs, published once and kept for newcomers. Small buffers: the
    /// publisher's shared memory is buffers × subscribers × 16 KiB.
    pub fn scenario(&self, role: Role) -> Result<RigTopic<crate::ScenarioV1>, BusError> {
        let name = self.namespace.role_service(role, "scenario");
        self.service(name, Qos::Realtime, 1, ROLE_BUFFER, 8)
    }

    /// The event a topic's publisher notifies after each sample (wait strategies `event` and
    /// `hybrid`).
    pub fn event(&self, topic: impl Into<TopicName>) -> Result<RigEvent, BusError> {
        let service = self.namespace.event_service(topic);
        let name = ServiceName::new(&service).map_err(|e| iceoryx(&service, e))?;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(4)
            .max_listeners(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| iceoryx(format!("cannot open event `{service}`"), e))?;
        Ok(RigEvent { factory, service })
    }

    fn service<T: Debug + ZeroCopySend + Wire + 'static>(
        &self,
        service: String,
        qos: Qos,
        history: usize,
        buffer: usize,
        subscribers: usize,
    ) -> Result<RigTopic<T>, BusError> {
        let name = ServiceName::new(&service).map_err(|e| iceoryx(&service, e))?;
        let factory = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(qos == Qos::Realtime)
            .subscriber_max_buffer_size(buffer)
            .history_size(history)
            .max_publishers(1)
            .max_subscribers(subscribers)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| match e {
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes,
                )
                | PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(
                    PublishSubscribeCreateError::AlreadyExists,
                ) => BusError::IncompatibleTypes {
                    service: service.clone(),
                    type_name: T::WIRE_NAME,
                },
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleOverflowBehavior,
                ) => BusError::IncompatibleMode {
                    service: service.clone(),
                },
                e => iceoryx(format!("cannot open topic `{service}`"), e),
            })?;
        Ok(RigTopic {
            factory,
            handler_factory: core::cell::RefCell::new(None),
            service,
            namespace: self.namespace.to_string(),
            role: self.role.clone(),
            qos,
        })
    }
}

/// What became of the node that owns a topic's publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// No publisher.
    None,
    Alive,
    /// Its process is gone; its ports stay registered until someone cleans up.
    Dead,
}

/// An event service: notifiers wake listeners.
#[derive(Debug)]
pub struct RigEvent {
    factory: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
    service: String,
}

pub type RigNotifier = iceoryx2::port::notifier::Notifier<Ipc>;
pub type RigListener = iceoryx2::port::listener::Listener<Ipc>;

impl RigEvent {
    pub fn notifier(&self) -> Result<RigNotifier, BusError> {
        self.factory
            .notifier_builder()
            .create()
            .map_err(|e| iceoryx(format!("cannot notify on `{}`", self.service), e))
    }

    pub fn listener(&self) -> Result<RigListener, BusError> {
        self.factory
            .listener_builder()
            .create()
            .map_err(|e| iceoryx(format!("cannot listen on `{}`", self.service), e))
    }
}

/// Wakes the listeners of an event (one `sendto`; no allocation).
pub fn notify(notifier: &RigNotifier) -> Result<(), BusError> {
    notifier
        .notify()
        .map(|_| ())
        .map_err(|e| iceoryx("cannot notify", e))
}

/// Blocks until the event is notified or `timeout` passes; consumes every pending
/// notification. `Ok(true)` when notified.
pub fn wait(listener: &RigListener, timeout: Duration) -> Result<bool, BusError> {
    let mut woke = false;
    listener
        .timed_wait(|_| woke = true, receive_timeout(timeout))
        .map_err(|e| iceoryx("cannot wait on an event", e))?;
    Ok(woke)
}

/// The timeout handed to iceoryx2's listener: at least 1 µs. Its socket timeout is a
/// `timeval` in whole microseconds, and a zero `timeval` means *no* timeout, so a wait of less
/// than 1 µs (a deadline a few hundred ns away) would block until the next notification: for
/// ever when the notifier has died (a plant waiting for a replacement controller hung so).
fn receive_timeout(timeout: Duration) -> Duration {
    timeout.max(Duration::from_micros(1))
}

/// An open topic: makes ports and tells who is connected.
#[derive(Debug)]
pub struct RigTopic<T: Debug + ZeroCopySend + 'static> {
    factory: PubSubFactory<Ipc, T, ()>,
    handler_factory: core::cell::RefCell<Option<PubSubFactory<Ipc, T, ()>>>,
    service: String,
    namespace: String,
    role: String,
    qos: Qos,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> RigTopic<T> {
    pub fn service(&self) -> &str {
        &self.service
    }

    pub fn publishers(&self) -> usize {
        self.factory.dynamic_config().number_of_publishers()
    }

    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Whether the node that owns the publisher is alive (a scan of the system's nodes:
    /// a fraction of a millisecond, and it allocates; for the watchdog path only).
    pub fn owner(&self) -> Owner {
        let mut id = None;
        self.factory.dynamic_config().list_publishers(|p| {
            id = Some(p.node_id);
            CallbackProgression::Stop
        });
        let Some(id) = id else {
            return Owner::None;
        };
        match Node::<Ipc>::state_of(Config::global_config(), id) {
            Ok(Some(NodeState::Dead(_))) => Owner::Dead,
            Ok(None) => Owner::None,
            _ => Owner::Alive,
        }
    }

    /// Removes the ports of dead nodes from this topic (frees a dead publisher's slot).
    pub fn cleanup_dead(&self) {
        let _ = self.factory.try_cleanup_dead_nodes();
    }

    /// The single publisher of this topic, with a stall limit of [`STALL_LIMIT`].
    pub fn publisher(&self, stop: Arc<AtomicBool>) -> Result<RigPublisher<T>, BusError> {
        self.publisher_with(stop, STALL_LIMIT)
    }

    /// The single publisher of this topic. In lockstep it blocks while a subscriber is full,
    /// until a subscriber stalls past `stall_limit` (past [`STOP_GRACE`] once `stop` is
    /// raised), or the node of the stuck subscriber is found dead (checked every 10 ms of a
    /// stall, never on a healthy tick); then the sample is dropped for that subscriber and the
    /// send fails.
    pub fn publisher_with(
        &self,
        stop: Arc<AtomicBool>,
        stall_limit: Duration,
    ) -> Result<RigPublisher<T>, BusError> {
        // A dead publisher of an earlier process may still hold the single slot.
        if self.owner() == Owner::Dead {
            self.cleanup_dead();
        }
        let builder = self.factory.publisher_builder().max_loaned_samples(2);
        let handler_factory = self.handler_factory.borrow_mut().take();
        let builder = match (self.qos, handler_factory) {
            (Qos::Lockstep, Some(factory)) => {
                let checked_at = core::cell::Cell::new(Duration::ZERO);
                builder
                    .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                    .set_backpressure_handler(move |info: &BackpressureInfo| {
                        let limit = if stop.load(Ordering::Relaxed) {
                            stall_limit.min(STOP_GRACE)
                        } else {
                            stall_limit
                        };
                        if info.elapsed_time > limit {
                            return BackpressureAction::DiscardDataAndFail;
                        }
                        if info.retries == 0 {
                            checked_at.set(Duration::ZERO);
                        }
                        if info.elapsed_time > checked_at.get() + Duration::from_millis(10) {
                            checked_at.set(info.elapsed_time);
                            if subscriber_is_dead(&factory, info.receiver_port_id) {
                                return BackpressureAction::DiscardDataAndFail;
                            }
                        }
                        if info.retries > 64 {
                            std::thread::sleep(Duration::from_micros(20));
                        } else {
                            std::thread::yield_now();
                        }
                        BackpressureAction::Retry
                    })
            }
            _ => builder.backpressure_strategy(BackpressureStrategy::DiscardData),
        };
        builder.create().map_err(|e| match e {
            PublisherCreateError::ExceedsMaxSupportedPublishers => BusError::NamespaceInUse {
                namespace: self.namespace.clone(),
                role: self.role.clone(),
            },
            e => iceoryx(format!("cannot publish on `{}`", self.service), e),
        })
    }

    /// A subscriber, connected at once to the publishers that exist, so that it can receive
    /// their first samples without waiting for its own first `receive`.
    pub fn subscriber(&self, buffer: usize) -> Result<RigSubscriber<T>, BusError> {
        let subscriber = self
            .factory
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| iceoryx(format!("cannot subscribe to `{}`", self.service), e))?;
        subscriber.update_connections().map_err(|e| {
            iceoryx(
                format!("cannot connect to the publishers of `{}`", self.service),
                e,
            )
        })?;
        Ok(subscriber)
    }
}

fn subscriber_is_dead<T: Debug + ZeroCopySend + 'static>(
    factory: &PubSubFactory<Ipc, T, ()>,
    port: u128,
) -> bool {
    let mut owner = None;
    factory.dynamic_config().list_subscribers(|d| {
        if d.subscriber_id.value() == port {
            owner = Some(d.node_id);
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    owner.is_some_and(|id| {
        matches!(
            Node::<Ipc>::state_of(Config::global_config(), id),
            Ok(Some(NodeState::Dead(_)))
        )
    })
}

/// Sends tick 0 so that every one of `expected` subscribers has it: connects first, sends,
/// and if `send` reached fewer (a subscriber registered but not yet connectable), connects
/// again and resends; subscribers drop the repeated tick. Fails after `attempts`.
pub fn publish_first<T: Debug + ZeroCopySend + Copy + 'static>(
    publisher: &RigPublisher<T>,
    value: T,
    expected: usize,
    attempts: u32,
) -> Result<usize, BusError> {
    let mut reached = 0;
    for _ in 0..attempts.max(1) {
        connect(publisher)?;
        reached = publisher
            .loan_uninit()
            .map_err(|e| iceoryx("cannot loan a sample", e))?
            .write_payload(value)
            .send()
            .map_err(|e| iceoryx("cannot deliver the first sample", e))?;
        if reached >= expected {
            return Ok(reached);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err(BusError::Iceoryx {
        what: "the first sample".into(),
        detail: format!("reached {reached} of {expected} subscribers"),
    })
}

/// Publishes one sample by copying `value` into a loaned slot.
pub fn publish<T: Debug + ZeroCopySend + Copy + 'static>(
    publisher: &RigPublisher<T>,
    value: T,
) -> Result<(), BusError> {
    let sample = publisher
        .loan_uninit()
        .map_err(|e| iceoryx("cannot loan a sample", e))?;
    match sample.write_payload(value).send() {
        Ok(_) => Ok(()),
        Err(iceoryx2::port::SendError::UnableToDeliver) => Err(BusError::Undelivered),
        Err(e) => Err(iceoryx("cannot deliver a sample", e)),
    }
}

/// Connects a publisher to every subscriber that has appeared so far (iceoryx2 0.10 connects
/// lazily on `send` otherwise).
pub fn connect<T: Debug + ZeroCopySend + Copy + 'static>(
    publisher: &RigPublisher<T>,
) -> Result<(), BusError> {
    publisher
        .update_connections()
        .map_err(|e| iceoryx("cannot connect to the subscribers", e))
}

/// Takes the next sample, if any, by value.
pub fn take<T: Debug + ZeroCopySend + Copy + 'static>(
    subscriber: &RigSubscriber<T>,
) -> Result<Option<T>, BusError> {
    match subscriber.receive() {
        Ok(Some(sample)) => Ok(Some(*sample.payload())),
        Ok(None) => Ok(None),
        Err(e) => Err(iceoryx("cannot receive", e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{CommandV3, PlantStateV2};

    mod probe {
        use iceoryx2::prelude::ZeroCopySend;
        include!(concat!(env!("OUT_DIR"), "/wire_probe.rs"));
    }
    use probe::{ProbeA, ProbeB, ProbeC};

    /// A wait shorter than 1 µs must still end: it reaches the socket as a whole, nonzero
    /// number of microseconds (zero would block until a notification); longer waits are kept.
    #[test]
    fn a_sub_microsecond_wait_is_a_nonzero_socket_timeout() {
        for ns in [0, 1, 500, 999] {
            assert_eq!(receive_timeout(Duration::from_nanos(ns)).as_micros(), 1);
        }
        let long = Duration::from_nanos(123_456);
        assert_eq!(receive_timeout(long), long);
    }

    /// The layout is part of the type name: a peer whose type has the same name, version, size
    /// and alignment but other fields (swapped, or of another type of the same size) is
    /// refused, where comparing sizes alone would let it misread every sample.
    #[test]
    fn a_same_size_layout_change_is_refused() {
        assert_eq!(size_of::<ProbeA>(), size_of::<ProbeB>());
        assert_eq!(size_of::<ProbeA>(), size_of::<ProbeC>());
        assert_eq!(align_of::<ProbeA>(), align_of::<ProbeB>());
        let names = [ProbeA::WIRE_NAME, ProbeB::WIRE_NAME, ProbeC::WIRE_NAME];
        for name in names {
            assert!(name.starts_with("hilrig::ProbeV1@"), "{name}");
        }
        assert!(names[0] != names[1] && names[0] != names[2] && names[1] != names[2]);
        for (i, open_other) in [
            (|n: &RigNode| n.topic_as::<ProbeB>(crate::PLANT_STATE.name()).map(drop))
                as fn(&RigNode) -> _,
            |n: &RigNode| n.topic_as::<ProbeC>(crate::PLANT_STATE.name()).map(drop),
        ]
        .into_iter()
        .enumerate()
        {
            let n = node(&format!("layout{i}"));
            let _a = n.topic_as::<ProbeA>(crate::PLANT_STATE.name()).unwrap();
            let e = open_other(&n).unwrap_err();
            assert!(matches!(e, BusError::IncompatibleTypes { .. }), "{e}");
            assert!(e.to_string().contains("hilrig::ProbeV1@"), "{e}");
        }
    }

    /// The rig's own wire types carry their version and a layout hash in their names.
    #[test]
    fn wire_names_carry_version_and_layout_hash() {
        for (name, prefix) in [
            (PlantStateV2::WIRE_NAME, "hilrig::PlantStateV2@"),
            (CommandV3::WIRE_NAME, "hilrig::CommandV3@"),
            (
                crate::wire::DiagnosticsV2::WIRE_NAME,
                "hilrig::DiagnosticsV2@",
            ),
        ] {
            let hash = name
                .strip_prefix(prefix)
                .unwrap_or_else(|| panic!("{name}"));
            assert_eq!(hash.len(), 16, "{name}");
            assert!(hash.bytes().all(|b| b.is_ascii_hexdigit()), "{name}");
        }
    }

    fn node(tag: &str) -> RigNode {
        let ns = Namespace::new(&format!("t-ports-{tag}-{}", std::process::id())).unwrap();
        RigNode::new(&ns, "test", Qos::Lockstep).unwrap()
    }

    /// A peer built with another wire layout (here: another type on the same topic) is refused
    /// with an error naming the topic and the type.
    #[test]
    fn a_different_wire_type_is_refused_by_name() {
        let n = node("types");
        let _state = n.topic(crate::PLANT_STATE).unwrap();
        let e = n
            .topic_as::<CommandV3>(crate::PLANT_STATE.name())
            .unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, BusError::IncompatibleTypes { .. }), "{msg}");
        assert!(
            msg.contains("plant/state") && msg.contains("hilrig::CommandV3@"),
            "{msg}"
        );
    }

    #[test]
    fn a_second_publisher_means_the_namespace_is_in_use() {
        let n = node("busy");
        let topic = n.topic(crate::PLANT_STATE).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let _first = topic.publisher(stop.clone()).unwrap();
        let e = topic.publisher(stop).unwrap_err();
        assert!(matches!(e, BusError::NamespaceInUse { .. }), "{e}");
        assert!(n.namespace_in_use().unwrap());
    }

    #[test]
    fn samples_arrive_in_order() {
        let n = node("order");
        let topic = n.topic(crate::PLANT_STATE).unwrap();
        let sub = topic.subscriber(16).unwrap();
        let publisher = topic.publisher(Arc::new(AtomicBool::new(false))).unwrap();
        for tick in 0..10 {
            publish(
                &publisher,
                PlantStateV2 {
                    tick,
                    ..PlantStateV2::ZERO
                },
            )
            .unwrap();
        }
        let got: Vec<u64> = std::iter::from_fn(|| take(&sub).unwrap())
            .map(|s| s.tick)
            .collect();
        assert_eq!(got, (0..10).collect::<Vec<_>>());
    }
}
