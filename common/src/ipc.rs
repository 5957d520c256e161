//! The thin typed layer over iceoryx2 0.10 that the plant, vision and controller share.
//!
//! One [`Participant`] per process owns the iceoryx2 node; it hands out a
//! [`Publisher`] / [`Subscriber`] per [`Message`] type. Every choice that both ends of a
//! service must agree on (service name, payload type name, [`Qos`], the iceoryx2 config)
//! is made here, so two processes built from this crate always open the same service.
//!
//! # Service settings ([`Qos`]) and why
//!
//! - **Safe overflow on, every topic**: a full subscriber buffer drops its *oldest*
//!   sample instead of blocking the publisher. A frozen or dead controller can therefore
//!   never block the plant's `publish`, and a slow vision process never blocks anyone.
//! - **History 1 for state and ψ**: a process that joins late (controller restarted
//!   mid-walk) receives the latest state/ψ at once instead of waiting for the next one.
//!   iceoryx2 delivers history when the *publisher* next sends or calls
//!   [`Publisher::update_connections`] — a publisher that is blocked waiting (lockstep
//!   plant waiting for its torque) must call it periodically or re-publish.
//!   Torque has history 0: a torque answers one state, a stale one is worthless.
//! - **Buffer 4**: lockstep keeps one message in flight; the slack lets a reader that
//!   was descheduled see the few most recent, and [`Subscriber::receive_latest`] drains.
//! - **Publishers 4, subscribers 8, nodes 16 per service**: a killed controller's port
//!   stays registered until dead-node cleanup runs, so a replacement (or a Python
//!   controller, or a logger) must fit next to it.
//!
//! # Wait strategies ([`WaitStrategy`])
//!
//! - [`WaitStrategy::BusyPoll`]: spin on the subscriber. Lowest latency (about 1–2 µs
//!   round trip here) but burns a core; on this 2-core VM two busy-pollers starve a third
//!   process.
//! - [`WaitStrategy::Blocking`]: sleep on an iceoryx2 event (a `Listener` woken by the
//!   publisher's `Notifier`, a Unix datagram underneath). No CPU while idle; the wake-up
//!   costs a syscall on both sides and a scheduler hop (about 20 µs round trip).
//! - [`WaitStrategy::Hybrid`]: spin for a bounded time, then block. Gets busy-poll
//!   latency when the answer comes quickly (lockstep, fast controller) and frees the
//!   core when it does not (real time between periods).
//!
//! Blocking and hybrid subscribers create an event `Listener`; publishers always own a
//! `Notifier` and notify after every send, which costs (almost) nothing while no
//! listener is attached, so a busy-polling pair pays no syscalls.
//!
//! # Resources and cleanup
//!
//! All files live under the domain's iceoryx2 prefix (see [`crate::service`]). Dropping
//! every port and the [`Participant`] removes them. A process killed with SIGKILL leaves
//! them behind; the next [`Participant::new`] in the same domain detects the dead node
//! (its monitoring lock is gone) and removes its resources, reporting how many in
//! [`Participant::dead_nodes_cleaned`].
//!
//! iceoryx2 installs SIGINT/SIGTERM handlers (installed when the participant is created):
//! the signals no longer kill the process but set a flag that
//! [`Participant::termination_requested`] reports, so the loop can exit and drop its
//! ports cleanly. Loops must poll it (blocking waits use timeouts for that reason).

use core::fmt::Debug;
use core::marker::PhantomData;
use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use crate::msg::{HeadPoseMsg, PlantState, TorqueCmd};
use crate::service::{Domain, Topic};

/// The iceoryx2 service type used between processes: shared memory, inter-process.
pub type Ipc = ipc::Service;

/// `CLOCK_MONOTONIC` now, in ns: the time base of every `stamp_*_ns` field. The clock is
/// system-wide, so stamps taken in different processes are comparable.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The service settings of one topic. Both ends use the same values (creation) or
/// require at least them (opening), so they live in one table: [`Qos::of`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples kept for late-joining subscribers.
    pub history: usize,
    /// Largest subscriber buffer the service supports (and the one we request).
    pub buffer: usize,
    /// Publishers per service.
    pub max_publishers: usize,
    /// Subscribers per service.
    pub max_subscribers: usize,
    /// Nodes (processes) per service.
    pub max_nodes: usize,
}

impl Qos {
    /// The settings of `topic`; see the module documentation for the reasons.
    pub const fn of(topic: Topic) -> Qos {
        let history = match topic {
            Topic::PlantState | Topic::HeadPose => 1,
            Topic::Torque => 0,
        };
        Qos {
            history,
            buffer: 4,
            max_publishers: 4,
            max_subscribers: 8,
            max_nodes: 16,
        }
    }
}

/// A wire type with its topic: what [`Participant::publisher`] and
/// [`Participant::subscriber`] accept.
pub trait Message: Debug + Copy + ZeroCopySend + 'static {
    /// The topic this type travels on.
    const TOPIC: Topic;
    /// The message's sequence number.
    fn seq(&self) -> u64;
    /// Writes the publish stamp (`CLOCK_MONOTONIC` ns); called by [`Publisher::publish`].
    fn set_stamp_publish_ns(&mut self, ns: u64);
}

impl Message for PlantState {
    const TOPIC: Topic = Topic::PlantState;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn set_stamp_publish_ns(&mut self, ns: u64) {
        self.stamp_publish_ns = ns;
    }
}

impl Message for TorqueCmd {
    const TOPIC: Topic = Topic::Torque;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn set_stamp_publish_ns(&mut self, ns: u64) {
        self.stamp_publish_ns = ns;
    }
}

impl Message for HeadPoseMsg {
    const TOPIC: Topic = Topic::HeadPose;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn set_stamp_publish_ns(&mut self, ns: u64) {
        self.stamp_publish_ns = ns;
    }
}

/// How a [`Subscriber`] waits for the next message (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Spin on the subscriber until a message arrives or the timeout passes.
    BusyPoll,
    /// Sleep on the topic's iceoryx2 event until notified or the timeout passes.
    Blocking,
    /// Spin for `spin`, then sleep as [`WaitStrategy::Blocking`].
    Hybrid {
        /// How long to spin before blocking.
        spin: Duration,
    },
}

impl WaitStrategy {
    fn needs_listener(self) -> bool {
        !matches!(self, WaitStrategy::BusyPoll)
    }
}

/// What went wrong in the IPC layer; every variant names the service involved.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The domain's iceoryx2 prefix or a service name was rejected by iceoryx2.
    #[error("invalid iceoryx2 name {name:?}: {reason}")]
    InvalidName {
        /// The rejected name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node {node:?} in domain {domain:?}: {reason}")]
    Node {
        /// Node name.
        node: String,
        /// The domain.
        domain: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The service exists with a different payload layout: the peer was built from a
    /// different version of `common::msg` (or declares the type differently).
    #[error(
        "service {service:?} exists with a payload type incompatible with {type_name:?} \
         ({size} bytes, align {align}): the peer was built with another message layout or \
         type name; rebuild both sides from the same common::msg"
    )]
    IncompatibleTypes {
        /// The service.
        service: String,
        /// Our type name.
        type_name: &'static str,
        /// Our payload size, bytes.
        size: usize,
        /// Our payload alignment, bytes.
        align: usize,
    },
    /// The service exists with settings (buffer, history, port counts, overflow,
    /// deadline…) below what we require: the peer uses another `Qos`.
    #[error("service {service:?} exists with incompatible settings ({detail}); expected {qos:?}")]
    IncompatibleSettings {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        detail: String,
        /// The settings we require.
        qos: Qos,
    },
    /// Opening or creating the service failed for another reason.
    #[error("cannot open or create service {service:?}: {reason}")]
    Service {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A port (publisher, subscriber, notifier, listener) could not be created.
    #[error("cannot create a {port} on service {service:?}: {reason}")]
    Port {
        /// Which kind of port.
        port: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's reason (e.g. the service's port limit is reached).
        reason: String,
    },
    /// Sending, receiving or waiting failed at run time.
    #[error("{op} on service {service:?} failed: {reason}")]
    Io {
        /// The operation (`send`, `receive`, `wait`).
        op: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// The iceoryx2 configuration of a domain: the global config (defaults, or
/// `iceoryx2.toml` if the user has one) with `global.prefix = biped_{domain}_`, and
/// dead-node cleanup on node creation off because [`Participant::new`] runs it itself to
/// count the cleaned nodes. A peer in another language must set the same prefix.
pub fn iceoryx2_config(domain: &Domain) -> Result<Config, IpcError> {
    let mut config = Config::global_config().clone();
    let prefix = domain.iceoryx2_prefix();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::InvalidName {
        name: prefix.clone(),
        reason: format!("{e:?}"),
    })?;
    config.global.node.cleanup_dead_nodes_on_creation = false;
    Ok(config)
}

/// One process's membership in a domain: owns the iceoryx2 node.
///
/// Not `Send`: create it in the thread that runs the loop.
#[derive(Debug)]
pub struct Participant {
    // `Option` only so that `Drop` can drop the node before releasing the domain.
    node: Option<Node<Ipc>>,
    config: Config,
    domain: Domain,
    node_name: String,
    dead_nodes_cleaned: u64,
    dead_nodes_failed: u64,
    terminated: Cell<bool>,
}

impl Participant {
    /// Joins `domain` as `role` (e.g. `"plant"`): creates the node `{role}-{pid}`, removes
    /// what dead nodes of this domain left behind, and installs iceoryx2's SIGINT/SIGTERM
    /// handling.
    pub fn new(domain: &Domain, role: &str) -> Result<Self, IpcError> {
        // iceoryx2 warns on every start that it found no config file (we build the config in
        // code, on purpose); keep its errors, drop that noise. IOX2_LOG_LEVEL still overrides.
        set_log_level_from_env_or(LogLevel::Error);
        let config = iceoryx2_config(domain)?;
        let node_name = format!("{role}-{}", std::process::id());
        let name = NodeName::new(&node_name).map_err(|e| IpcError::InvalidName {
            name: node_name.clone(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| IpcError::Node {
                node: node_name.clone(),
                domain: domain.to_string(),
                reason: format!("{e:?}"),
            })?;
        let cleanup = node.try_cleanup_dead_nodes();
        let participant = Self {
            node: Some(node),
            config,
            domain: domain.clone(),
            node_name,
            dead_nodes_cleaned: cleanup.cleanups,
            dead_nodes_failed: cleanup.failed_cleanups,
            terminated: Cell::new(false),
        };
        // The first query installs iceoryx2's signal handlers (lazily, process-wide).
        participant.termination_requested();
        Ok(participant)
    }

    /// The domain this participant lives in.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The node name, `{role}-{pid}`.
    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// The underlying iceoryx2 node (for WaitSets, discovery, custom services).
    pub fn node(&self) -> &Node<Ipc> {
        self.node.as_ref().expect("the node lives until drop")
    }

    /// The iceoryx2 config of this participant's domain ([`iceoryx2_config`]).
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Dead nodes of this domain whose resources were removed when joining.
    pub fn dead_nodes_cleaned(&self) -> u64 {
        self.dead_nodes_cleaned
    }

    /// Dead nodes that could not be cleaned (permissions, or another process is cleaning).
    pub fn dead_nodes_failed(&self) -> u64 {
        self.dead_nodes_failed
    }

    /// True once SIGINT or SIGTERM was received (sticky). Cheap enough to call every
    /// loop iteration (a `nanosleep(0)` syscall; iceoryx2 has no lighter public query).
    pub fn termination_requested(&self) -> bool {
        if !self.terminated.get() {
            match self.node().wait(Duration::ZERO) {
                Ok(()) => {}
                Err(NodeWaitFailure::TerminationRequest | NodeWaitFailure::Interrupt) => {
                    self.terminated.set(true)
                }
            }
        }
        self.terminated.get()
    }

    /// Opens (or creates) `M`'s service and its event service, and a publisher on it.
    pub fn publisher<M: Message>(&self) -> Result<Publisher<M>, IpcError> {
        let service = self.pubsub::<M>()?;
        let name = self.domain.service_name(M::TOPIC);
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| IpcError::Port {
                port: "publisher",
                service: name.clone(),
                reason: format!("{e:?}"),
            })?;
        let event = self.event::<M>()?;
        let event_name = self.domain.event_service_name(M::TOPIC);
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::Port {
                port: "notifier",
                service: event_name,
                reason: format!("{e:?}"),
            })?;
        Ok(Publisher {
            publisher,
            notifier,
            service: name,
        })
    }

    /// Opens (or creates) `M`'s service and a subscriber waiting with `strategy`
    /// ([`WaitStrategy::Blocking`] and [`WaitStrategy::Hybrid`] also open the event service
    /// and attach a listener).
    pub fn subscriber<M: Message>(
        &self,
        strategy: WaitStrategy,
    ) -> Result<Subscriber<M>, IpcError> {
        let service = self.pubsub::<M>()?;
        let name = self.domain.service_name(M::TOPIC);
        let subscriber = service
            .subscriber_builder()
            .buffer_size(Qos::of(M::TOPIC).buffer)
            .create()
            .map_err(|e| IpcError::Port {
                port: "subscriber",
                service: name.clone(),
                reason: format!("{e:?}"),
            })?;
        let listener = if strategy.needs_listener() {
            let event = self.event::<M>()?;
            Some(
                event
                    .listener_builder()
                    .create()
                    .map_err(|e| IpcError::Port {
                        port: "listener",
                        service: self.domain.event_service_name(M::TOPIC),
                        reason: format!("{e:?}"),
                    })?,
            )
        } else {
            None
        };
        Ok(Subscriber {
            subscriber,
            listener,
            strategy,
            service: name,
            _m: PhantomData,
        })
    }

    fn pubsub<M: Message>(
        &self,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, M, ()>, IpcError>
    {
        let name = self.domain.service_name(M::TOPIC);
        let service_name = ServiceName::new(&name).map_err(|e| IpcError::InvalidName {
            name: name.clone(),
            reason: format!("{e:?}"),
        })?;
        let qos = Qos::of(M::TOPIC);
        let mut last = None;
        // Two processes creating the same service at the same instant can observe a
        // half-created service ("system in flux"); retrying resolves it.
        for _ in 0..20 {
            let result = self
                .node()
                .service_builder(&service_name)
                .publish_subscribe::<M>()
                .history_size(qos.history)
                .subscriber_max_buffer_size(qos.buffer)
                .max_publishers(qos.max_publishers)
                .max_subscribers(qos.max_subscribers)
                .max_nodes(qos.max_nodes)
                .enable_safe_overflow(true)
                .open_or_create();
            match result {
                Ok(factory) => return Ok(factory),
                Err(PublishSubscribeOpenOrCreateError::SystemInFlux) => {
                    last = Some("system in flux".to_owned());
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(e)) => {
                    return Err(pubsub_open_error::<M>(&name, qos, e));
                }
                Err(e) => {
                    return Err(IpcError::Service {
                        service: name,
                        reason: format!("{e:?}"),
                    })
                }
            }
        }
        Err(IpcError::Service {
            service: name,
            reason: last.unwrap_or_default(),
        })
    }

    fn event<M: Message>(
        &self,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, IpcError> {
        let name = self.domain.event_service_name(M::TOPIC);
        let service_name = ServiceName::new(&name).map_err(|e| IpcError::InvalidName {
            name: name.clone(),
            reason: format!("{e:?}"),
        })?;
        let qos = Qos::of(M::TOPIC);
        let mut last = None;
        for _ in 0..20 {
            let result = self
                .node()
                .service_builder(&service_name)
                .event()
                .max_notifiers(qos.max_publishers)
                .max_listeners(qos.max_subscribers)
                .max_nodes(qos.max_nodes)
                .open_or_create();
            match result {
                Ok(factory) => return Ok(factory),
                Err(EventOpenOrCreateError::SystemInFlux) => {
                    last = Some("system in flux".to_owned());
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(EventOpenOrCreateError::EventOpenError(
                    e @ (EventOpenError::IncompatibleDeadline
                    | EventOpenError::IncompatibleNotifierCreatedEvent
                    | EventOpenError::IncompatibleNotifierDroppedEvent
                    | EventOpenError::IncompatibleNotifierDeadEvent
                    | EventOpenError::IncompatibleAttributes
                    | EventOpenError::IncompatibleMessagingPattern
                    | EventOpenError::DoesNotSupportRequestedAmountOfNotifiers
                    | EventOpenError::DoesNotSupportRequestedAmountOfListeners
                    | EventOpenError::DoesNotSupportRequestedAmountOfNodes
                    | EventOpenError::DoesNotSupportRequestedMaxEventId),
                )) => {
                    return Err(IpcError::IncompatibleSettings {
                        service: name,
                        detail: format!("{e:?}"),
                        qos,
                    })
                }
                Err(e) => {
                    return Err(IpcError::Service {
                        service: name,
                        reason: format!("{e:?}"),
                    })
                }
            }
        }
        Err(IpcError::Service {
            service: name,
            reason: last.unwrap_or_default(),
        })
    }
}

impl Drop for Participant {
    fn drop(&mut self) {
        drop(self.node.take());
        release_domain(&self.config);
    }
}

/// Removes what iceoryx2 keeps of a domain after its last node is gone.
///
/// iceoryx2 keeps one *persistent* segment per prefix, `…node.0_10_0.global_mgmt` in
/// `/dev/shm` (a node counter for unique ids), which it never removes. With one prefix per
/// run that would leak one file per run, so when no node of the domain is left (dead ones
/// are cleaned first) it is removed here. Ports still alive keep their node alive, so
/// this only succeeds after every port is dropped; [`Participant`]'s `Drop` calls it.
/// Returns true if the segment was removed.
pub fn release_domain(config: &Config) -> bool {
    let mut others = 0usize;
    let listed = Node::<Ipc>::list(config, |state| {
        match state {
            NodeState::Dead(view) => {
                if view.try_remove_stale_resources().is_err() {
                    others += 1;
                }
            }
            NodeState::Alive(_) | NodeState::Inaccessible(_) | NodeState::Undefined(_) => {
                others += 1
            }
        }
        CallbackProgression::Continue
    });
    if listed.is_err() || others > 0 {
        return false;
    }
    // SAFETY: iceoryx2 requires that no process uses the domain. We just listed no node
    // in it; a process joining concurrently would recreate the counter, and unique node
    // ids also contain the pid and creation time, so a restarted counter cannot collide.
    matches!(
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(config) },
        Ok(true)
    )
}

fn pubsub_open_error<M: Message>(name: &str, qos: Qos, e: PublishSubscribeOpenError) -> IpcError {
    use PublishSubscribeOpenError as E;
    match e {
        E::IncompatibleTypes => IpcError::IncompatibleTypes {
            service: name.to_owned(),
            // SAFETY: reading the derive-generated constant name.
            type_name: unsafe { <M as ZeroCopySend>::type_name() },
            size: core::mem::size_of::<M>(),
            align: core::mem::align_of::<M>(),
        },
        E::IncompatibleMessagingPattern
        | E::IncompatibleAttributes
        | E::DoesNotSupportRequestedMinBufferSize
        | E::DoesNotSupportRequestedMinHistorySize
        | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
        | E::DoesNotSupportRequestedAmountOfPublishers
        | E::DoesNotSupportRequestedAmountOfSubscribers
        | E::DoesNotSupportRequestedAmountOfNodes
        | E::IncompatibleOverflowBehavior => IpcError::IncompatibleSettings {
            service: name.to_owned(),
            detail: format!("{e:?}"),
            qos,
        },
        other => IpcError::Service {
            service: name.to_owned(),
            reason: format!("{other:?}"),
        },
    }
}

/// Publishes `M` on its topic and wakes blocked readers.
#[derive(Debug)]
pub struct Publisher<M: Message> {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, M, ()>,
    notifier: Notifier<Ipc>,
    service: String,
}

impl<M: Message> Publisher<M> {
    /// Writes `msg` into a shared-memory sample, stamps `stamp_publish_ns` right before
    /// sending, sends it and notifies blocked listeners. Returns the number of
    /// subscribers reached. Never blocks (safe overflow).
    pub fn publish(&self, msg: &M) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.io("loan", e))?;
        let mut sample = sample.write_payload(*msg);
        sample.payload_mut().set_stamp_publish_ns(monotonic_ns());
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.notifier.notify().map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Like [`Self::publish`], but stamps `msg` itself (just before the copy into shared
    /// memory), so the caller knows the publish stamp the receivers see.
    pub fn publish_stamped(&self, msg: &mut M) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.io("loan", e))?;
        msg.set_stamp_publish_ns(monotonic_ns());
        let sample = sample.write_payload(*msg);
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.notifier.notify().map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Connects subscribers that joined since the last send and delivers their history.
    /// Call it periodically while not publishing (e.g. a lockstep plant waiting).
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(|e| self.io("update connections", e))?;
        self.notifier
            .update_connections()
            .map_err(|e| self.io("update connections", e))
    }

    /// The full service name, e.g. `biped/plant/state`.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn io(&self, op: &'static str, e: impl Debug) -> IpcError {
        IpcError::Io {
            op,
            service: self.service.clone(),
            reason: format!("{e:?}"),
        }
    }
}

/// Receives `M` from its topic. Samples are copied out of shared memory at once (the
/// messages are a few hundred bytes), which returns the slot to the publisher.
#[derive(Debug)]
pub struct Subscriber<M: Message> {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, M, ()>,
    listener: Option<Listener<Ipc>>,
    strategy: WaitStrategy,
    service: String,
    _m: PhantomData<M>,
}

impl<M: Message> Subscriber<M> {
    /// The oldest unread message, if any. Never blocks.
    pub fn try_receive(&self) -> Result<Option<M>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::Io {
                op: "receive",
                service: self.service.clone(),
                reason: format!("{e:?}"),
            }),
        }
    }

    /// The newest unread message, discarding older ones. Never blocks.
    pub fn receive_latest(&self) -> Result<Option<M>, IpcError> {
        let mut latest = None;
        while let Some(m) = self.try_receive()? {
            latest = Some(m);
        }
        Ok(latest)
    }

    /// The next message, waiting up to `timeout` with this subscriber's strategy.
    /// `Ok(None)` on timeout.
    pub fn wait(&self, timeout: Duration) -> Result<Option<M>, IpcError> {
        self.wait_for(timeout, |_| true)
    }

    /// The next message for which `accept` is true, waiting up to `timeout`; messages
    /// rejected by `accept` are consumed and dropped (e.g. torques answering an older
    /// state). `Ok(None)` on timeout.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut accept: impl FnMut(&M) -> bool,
    ) -> Result<Option<M>, IpcError> {
        let start = Instant::now();
        let spin = match self.strategy {
            WaitStrategy::BusyPoll => timeout,
            WaitStrategy::Blocking => Duration::ZERO,
            WaitStrategy::Hybrid { spin } => spin.min(timeout),
        };
        loop {
            while let Some(m) = self.try_receive()? {
                if accept(&m) {
                    return Ok(Some(m));
                }
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(None);
            }
            if elapsed < spin {
                core::hint::spin_loop();
                continue;
            }
            let Some(listener) = &self.listener else {
                continue;
            };
            // A notification that arrived between the receive above and this wait is
            // still pending, so the wait returns at once: no lost wake-up. Stale
            // notifications only cause one extra loop.
            listener
                .timed_wait(|_| {}, timeout - elapsed)
                .map_err(|e| IpcError::Io {
                    op: "wait",
                    service: self.service.clone(),
                    reason: format!("{e:?}"),
                })?;
        }
    }

    /// The newest message a process loop should act on: waits in 100 ms slices so that a
    /// SIGINT/SIGTERM seen by `part` ends the wait (`Ok(None)`), drains to the newest message,
    /// and while waiting says every 2 s (tracked in `last_note`) that `who` still waits on
    /// this service.
    pub fn wait_newest(
        &self,
        part: &Participant,
        who: &str,
        last_note: &mut Instant,
    ) -> Result<Option<M>, IpcError> {
        loop {
            if let Some(mut m) = self.wait(Duration::from_millis(100))? {
                while let Some(newer) = self.try_receive()? {
                    m = newer;
                }
                return Ok(Some(m));
            }
            if part.termination_requested() {
                return Ok(None);
            }
            if last_note.elapsed() > Duration::from_secs(2) {
                eprintln!("{who}: still waiting on {}", self.service);
                *last_note = Instant::now();
            }
        }
    }

    /// This subscriber's wait strategy.
    pub fn strategy(&self) -> WaitStrategy {
        self.strategy
    }

    /// The full service name, e.g. `biped/controller/torque`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// The event listener of blocking/hybrid subscribers, to attach to an iceoryx2
    /// `WaitSet` when one thread waits on several topics (the controller: state and ψ).
    pub fn listener(&self) -> Option<&Listener<Ipc>> {
        self.listener.as_ref()
    }
}

/// Every entry (files and directories) of `/dev/shm` and, recursively, of iceoryx2's root
/// (`/tmp/iceoryx2/`): where iceoryx2 keeps its resources.
pub fn resource_entries() -> Vec<std::path::PathBuf> {
    set_log_level_from_env_or(LogLevel::Error);
    let mut found = Vec::new();
    let root = Config::global_config().global.root_path().to_string();
    let mut dirs = vec![std::path::PathBuf::from("/dev/shm"), root.into()];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path.clone());
            }
            found.push(path);
        }
    }
    found.sort();
    found
}

/// Files of `domain` currently present in `/dev/shm` and under iceoryx2's root, as paths.
/// Empty after a clean shutdown of every participant; used by tests and benchmarks to prove
/// nothing leaked.
pub fn domain_files(domain: &Domain) -> Vec<std::path::PathBuf> {
    let prefix = domain.iceoryx2_prefix();
    resource_entries()
        .into_iter()
        .filter(|p| {
            !p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_history_fits_the_buffer() {
        for topic in Topic::ALL {
            let q = Qos::of(topic);
            assert!(q.history <= q.buffer, "{topic:?}");
            assert!(q.max_publishers >= 2, "a replacement publisher must fit");
        }
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
    }

    #[test]
    fn round_trip_in_one_process() -> Result<(), IpcError> {
        let domain = Domain::unique("unit");
        {
            let p = Participant::new(&domain, "unit")?;
            let tx = p.publisher::<TorqueCmd>()?;
            let rx = p.subscriber::<TorqueCmd>(WaitStrategy::Blocking)?;
            for seq in 0..3 {
                let cmd = TorqueCmd {
                    seq,
                    ..Default::default()
                };
                assert_eq!(tx.publish(&cmd)?, 1);
            }
            let got = rx
                .wait_for(Duration::from_secs(1), |m| m.seq == 1)?
                .expect("seq 1 arrives");
            assert_eq!(got.seq, 1);
            assert!(got.stamp_publish_ns > 0);
            assert_eq!(rx.receive_latest()?.map(|m| m.seq), Some(2));
            assert_eq!(rx.wait(Duration::from_millis(5))?, None);
            assert!(!domain_files(&domain).is_empty());
        }
        assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
        Ok(())
    }
}
