//! Fixed-size messages: a [`Publisher`] and a [`Subscriber`] per [`Message`] type. Samples are
//! copied in and out of shared memory at once (a few hundred bytes), which returns the slot
//! to the publisher.

use core::fmt::Debug;
use core::marker::PhantomData;
use std::rc::{Rc, Weak};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;

use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::{monotonic_ns, wait_with, Ipc, IpcError, Message, NodeId, Refresh, WaitStrategy};
use common::contract::Described;

/// The ports of a [`Publisher`], shared with its node's refresh list.
#[derive(Debug)]
struct Ports<M: Message> {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, M, ()>,
    notifier: Notifier<Ipc>,
}

impl<M: Message> Refresh for Ports<M> {
    fn refresh(&self) -> Result<(), String> {
        self.publisher
            .update_connections()
            .map_err(|e| format!("{e:?}"))?;
        self.notifier
            .update_connections()
            .map_err(|e| format!("{e:?}"))
    }
}

/// Publishes `M` on its topic and wakes blocked readers.
#[derive(Debug)]
pub struct Publisher<M: Message> {
    ports: Rc<Ports<M>>,
    service: String,
}

impl<M: Message> Publisher<M> {
    pub(super) fn new(
        publisher: iceoryx2::port::publisher::Publisher<Ipc, M, ()>,
        notifier: Notifier<Ipc>,
        service: String,
    ) -> Self {
        Self {
            ports: Rc::new(Ports {
                publisher,
                notifier,
            }),
            service,
        }
    }

    /// A handle that refreshes this publisher's connections while it lives (for
    /// [`crate::node::Node`], which refreshes its outputs while it waits).
    pub fn refresher(&self) -> Weak<dyn Refresh> {
        let weak: Weak<Ports<M>> = Rc::downgrade(&self.ports);
        weak
    }

    /// Writes `msg` into a shared-memory sample, stamps `stamp_publish_ns` right before
    /// sending, sends it and notifies blocked listeners. Returns the number of
    /// subscribers reached. Never blocks (safe overflow).
    pub fn publish(&self, msg: &M) -> Result<usize, IpcError> {
        let sample = self
            .ports
            .publisher
            .loan_uninit()
            .map_err(|e| self.io("loan", e))?;
        let mut sample = sample.write_payload(*msg);
        sample.payload_mut().set_stamp_publish_ns(monotonic_ns());
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.ports
            .notifier
            .notify()
            .map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Like [`Self::publish`], but stamps `msg` itself (just before the copy into shared
    /// memory), so the caller knows the publish stamp the receivers see.
    pub fn publish_stamped(&self, msg: &mut M) -> Result<usize, IpcError> {
        let sample = self
            .ports
            .publisher
            .loan_uninit()
            .map_err(|e| self.io("loan", e))?;
        msg.set_stamp_publish_ns(monotonic_ns());
        let sample = sample.write_payload(*msg);
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.ports
            .notifier
            .notify()
            .map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Publishes `bytes`, the wire image of one `M` as another process published it, as they
    /// are: copied straight into the loaned shared-memory sample (no `M` in between), with no
    /// new publish stamp, then notifies blocked listeners. For a bridge that carries samples
    /// between domains, so that readers see the original sender's stamps. Returns the number
    /// of subscribers reached; an `Io` error if `bytes` is not `size_of::<M>()` long.
    pub fn forward(&self, bytes: &[u8]) -> Result<usize, IpcError>
    where
        M: Described,
    {
        let size = core::mem::size_of::<M>();
        if bytes.len() != size {
            return Err(self.io(
                "forward",
                format!("{} bytes where the message has {size}", bytes.len()),
            ));
        }
        let mut sample = self
            .ports
            .publisher
            .loan_uninit()
            .map_err(|e| self.io("loan", e))?;
        // SAFETY: the payload is `size` writable bytes; every bit pattern is a valid
        // `wire_message!` type (see `contract::from_bytes`), so after the copy it is
        // initialised.
        let sample = unsafe {
            core::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                sample.payload_mut().as_mut_ptr().cast::<u8>(),
                size,
            );
            sample.assume_init()
        };
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.ports
            .notifier
            .notify()
            .map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Connects subscribers that joined since the last send and delivers their history.
    /// Call it periodically while not publishing (e.g. a lockstep plant waiting).
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.ports
            .refresh()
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
    unnotified: crate::Unnotified,
    _m: PhantomData<M>,
}

impl<M: Message> Subscriber<M> {
    pub(super) fn new(
        subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, M, ()>,
        listener: Option<Listener<Ipc>>,
        strategy: WaitStrategy,
        service: String,
    ) -> Self {
        Self {
            subscriber,
            listener,
            strategy,
            service,
            unnotified: crate::Unnotified::default(),
            _m: PhantomData,
        }
    }

    /// The oldest unread message, if any. Never blocks.
    pub fn try_receive(&self) -> Result<Option<M>, IpcError> {
        Ok(self.try_receive_from()?.map(|(m, _)| m))
    }

    /// The oldest unread message and the node that published it, if any. Never blocks.
    pub fn try_receive_from(&self) -> Result<Option<(M, NodeId)>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some((*sample.payload(), sample.header().node_id()))),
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
        Ok(self.wait_from(timeout, |m, _| accept(m))?.map(|(m, _)| m))
    }

    /// Like [`Self::wait_for`], with the publishing node given to `accept` and returned.
    pub fn wait_from(
        &self,
        timeout: Duration,
        mut accept: impl FnMut(&M, NodeId) -> bool,
    ) -> Result<Option<(M, NodeId)>, IpcError> {
        wait_with(
            self.strategy,
            self.listener.as_ref(),
            &self.service,
            timeout,
            &self.unnotified,
            || loop {
                match self.try_receive_from()? {
                    Some((m, from)) if accept(&m, from) => return Ok(Some((m, from))),
                    Some(_) => continue,
                    None => return Ok(None),
                }
            },
        )
    }

    /// Samples this subscriber received after a sleep that ended without their notify event
    /// (a publisher that does not notify; said once on stderr).
    pub fn unnotified(&self) -> u64 {
        self.unnotified.count()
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
