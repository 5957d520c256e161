//! Camera frames: an RGB8 image as an iceoryx2 byte slice with a [`FrameHeader`] as its user
//! header, on `{domain}/camera/image`. The publisher renders straight into the loaned shared
//! memory ([`FramePublisher::publish_with`]); a subscriber reads the pixels in place
//! ([`Frame::pixels`]): no copy on either side.

use core::fmt;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;

use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::{monotonic_ns, wait_with, Ipc, IpcError, NodeId, Refresh, WaitStrategy};
use common::msg::FrameHeader;
use std::rc::{Rc, Weak};

/// The ports of a [`FramePublisher`].
struct FramePorts {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], FrameHeader>,
    notifier: Notifier<Ipc>,
}

impl Refresh for FramePorts {
    fn refresh(&self) -> Result<(), String> {
        self.publisher
            .update_connections()
            .map_err(|e| format!("{e:?}"))?;
        self.notifier
            .update_connections()
            .map_err(|e| format!("{e:?}"))
    }
}

/// Publishes camera frames.
pub struct FramePublisher {
    ports: Rc<FramePorts>,
    service: String,
}

impl fmt::Debug for FramePublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FramePublisher")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl FramePublisher {
    pub(super) fn new(
        publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], FrameHeader>,
        notifier: Notifier<Ipc>,
        service: String,
    ) -> Self {
        Self {
            ports: Rc::new(FramePorts {
                publisher,
                notifier,
            }),
            service,
        }
    }

    /// A handle that refreshes this publisher's connections while it lives.
    pub fn refresher(&self) -> Weak<dyn Refresh> {
        let weak: Weak<FramePorts> = Rc::downgrade(&self.ports);
        weak
    }

    /// Loans a frame of `len` pixel bytes in shared memory, lets `fill` write the pixels and
    /// the header in place, stamps `stamp_publish_ns`, sends it and notifies blocked readers.
    /// Returns the number of subscribers reached. Never blocks (safe overflow): with every
    /// sample in use the loan fails with an `Io` error, which a caller counts as a dropped
    /// frame.
    pub fn publish_with(
        &self,
        len: usize,
        fill: impl FnOnce(&mut FrameHeader, &mut [u8]),
    ) -> Result<usize, IpcError> {
        let mut sample = self
            .ports
            .publisher
            .loan_slice(len)
            .map_err(|e| self.io("loan", e))?;
        let mut header = FrameHeader::default();
        fill(&mut header, sample.payload_mut());
        header.stamp_publish_ns = monotonic_ns();
        *sample.user_header_mut() = header;
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.ports
            .notifier
            .notify()
            .map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Publishes a frame as another process published it (a bridge between domains): the
    /// `header` as it is (the original sender's stamps kept) and the pixel bytes, given in
    /// `parts` that together are `len` bytes, copied straight into the loaned shared memory
    /// (not zeroed first). Notifies blocked readers; returns the number of subscribers
    /// reached. An `Io` error if the parts are not `len` bytes or `len` exceeds the
    /// publisher's maximum.
    pub fn forward<'a>(
        &self,
        header: &FrameHeader,
        len: usize,
        parts: impl IntoIterator<Item = &'a [u8]>,
    ) -> Result<usize, IpcError> {
        let mut sample = self
            .ports
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| self.io("loan", e))?;
        let mut at = 0;
        {
            let payload = sample.payload_mut();
            for part in parts {
                let Some(dst) = payload.get_mut(at..at + part.len()) else {
                    return Err(self.io("forward", format!("more than the {len} pixel bytes")));
                };
                // SAFETY: `dst` is `part.len()` writable bytes of the loan, distinct from `part`.
                unsafe {
                    core::ptr::copy_nonoverlapping(
                        part.as_ptr(),
                        dst.as_mut_ptr().cast::<u8>(),
                        part.len(),
                    )
                };
                at += part.len();
            }
        }
        if at != len {
            return Err(self.io("forward", format!("{at} pixel bytes, {len} announced")));
        }
        // SAFETY: all `len` bytes were written above.
        let mut sample = unsafe { sample.assume_init() };
        *sample.user_header_mut() = *header;
        let reached = sample.send().map_err(|e| self.io("send", e))?;
        self.ports
            .notifier
            .notify()
            .map_err(|e| self.io("notify", e))?;
        Ok(reached)
    }

    /// Connects subscribers that joined since the last send and delivers their history.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.ports
            .refresh()
            .map_err(|e| self.io("update connections", e))
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn io(&self, op: &'static str, e: impl fmt::Debug) -> IpcError {
        IpcError::Io {
            op,
            service: self.service.clone(),
            reason: format!("{e:?}"),
        }
    }
}

/// A received frame, held in shared memory until dropped (a subscriber may hold
/// [`crate::Qos::max_borrowed_samples`] at once).
pub struct Frame {
    sample: iceoryx2::sample::Sample<Ipc, [u8], FrameHeader>,
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Frame")
            .field("header", self.header())
            .field("bytes", &self.pixels().len())
            .finish()
    }
}

impl Frame {
    /// The header, in shared memory.
    pub fn header(&self) -> &FrameHeader {
        self.sample.user_header()
    }

    /// The pixel bytes, in shared memory (no copy).
    pub fn pixels(&self) -> &[u8] {
        self.sample.payload()
    }

    /// The node that published it.
    pub fn origin(&self) -> NodeId {
        self.sample.header().node_id()
    }
}

/// Receives camera frames.
pub struct FrameSubscriber {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], FrameHeader>,
    listener: Option<Listener<Ipc>>,
    strategy: WaitStrategy,
    service: String,
    unnotified: crate::Unnotified,
}

impl fmt::Debug for FrameSubscriber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrameSubscriber")
            .field("service", &self.service)
            .field("strategy", &self.strategy)
            .finish_non_exhaustive()
    }
}

impl FrameSubscriber {
    pub(super) fn new(
        subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], FrameHeader>,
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
        }
    }

    /// The oldest unread frame, if any. Never blocks.
    pub fn try_receive(&self) -> Result<Option<Frame>, IpcError> {
        self.subscriber
            .receive()
            .map(|s| s.map(|sample| Frame { sample }))
            .map_err(|e| IpcError::Io {
                op: "receive",
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })
    }

    /// The next frame, waiting up to `timeout`; `Ok(None)` on timeout.
    pub fn wait(&self, timeout: Duration) -> Result<Option<Frame>, IpcError> {
        wait_with(
            self.strategy,
            self.listener.as_ref(),
            &self.service,
            timeout,
            &self.unnotified,
            || self.try_receive(),
        )
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}
