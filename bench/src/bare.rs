//! The `iceoryx2 bare` cases: iceoryx2 0.10 publish-subscribe on raw byte arrays, no
//! wrapper, with the settings of iceoryx2's own benchmark (history 0, buffer 1, safe
//! overflow); busy-poll, and event-woken (Notifier/Listener). The sender writes the whole
//! payload and the receiver copies the whole payload out, exactly the data work
//! the `ipc` crate does, so the ratio isolates the wrapper (Qos, stamps, notifier, wait loop).

use std::process::Child;
use std::time::{Duration, Instant};

use ::ipc::service::Domain;
use ::ipc::{self, Ipc};
use anyhow::{bail, Result};
use hdrhistogram::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use crate::process::finish_child;
use crate::{record, CHILD_IDLE, PING, PONG, STOP};

/// Parent side: opens a fresh domain's services (with event services if `events`), starts
/// the child with `spawn(domain)`, measures `total` round trips into `hist` (ns; the first
/// `warmup` unrecorded) and stops the child.
pub fn parent(
    events: bool,
    spawn: impl FnOnce(&str) -> Result<Child>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let domain = Domain::unique("bench-bare");
    let bare = Bare::open(&domain, "bare-parent", events, true)?;
    let mut child = spawn(domain.as_str())?;
    let result = measure(&bare, total, warmup, hist);
    bare.send(STOP, &bare.ping_out);
    finish_child(&mut child)?;
    result
}

fn measure(bare: &Bare, total: u64, warmup: u64, hist: &mut Histogram<u64>) -> Result<()> {
    // Handshake: repeat seq 0 until the child answers (it may not be subscribed yet).
    let start = Instant::now();
    loop {
        bare.send(0, &bare.ping_out);
        if bare.wait(0, Duration::from_millis(10))? {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            bail!("bare iceoryx2: child never answered");
        }
    }
    for i in 1..=total {
        let t0 = Instant::now();
        bare.send(i, &bare.ping_out);
        if !bare.wait(i, Duration::from_secs(10))? {
            bail!("bare iceoryx2: no answer to {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

/// Child side: joins the parent's domain `peer` and answers every ping until the stop
/// sequence, or fails after [`CHILD_IDLE`] without one.
pub fn child(peer: &str, events: bool) -> Result<()> {
    let domain = Domain::new(peer)?;
    let bare = Bare::open(&domain, "bare-child", events, false)?;
    let mut idle = Instant::now();
    loop {
        match bare.receive_seq()? {
            Some(STOP) => return Ok(()),
            Some(seq) => {
                bare.send(seq, &bare.pong_out);
                idle = Instant::now();
            }
            None => {
                if let Some(l) = &bare.listener {
                    l.timed_wait(|_| {}, Duration::from_millis(100))
                        .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
                }
                if idle.elapsed() > CHILD_IDLE {
                    bail!("bare child: parent silent");
                }
            }
        }
    }
}

type PingPayload = [u8; PING];
type PongPayload = [u8; PONG];

/// Raw iceoryx2: two pub-sub services on byte arrays (history 0, buffer 1, safe
/// overflow, as iceoryx2's own benchmark), optional event services for wake-ups.
struct Bare {
    _node: Node<Ipc>,
    ping_out: Out,
    pong_out: Out,
    ping_in: Option<iceoryx2::port::subscriber::Subscriber<Ipc, PingPayload, ()>>,
    pong_in: Option<iceoryx2::port::subscriber::Subscriber<Ipc, PongPayload, ()>>,
    listener: Option<Listener<Ipc>>,
}

enum Out {
    Ping(
        iceoryx2::port::publisher::Publisher<Ipc, PingPayload, ()>,
        Option<Notifier<Ipc>>,
    ),
    Pong(
        iceoryx2::port::publisher::Publisher<Ipc, PongPayload, ()>,
        Option<Notifier<Ipc>>,
    ),
    None,
}

impl Bare {
    fn open(domain: &Domain, name: &str, events: bool, is_parent: bool) -> Result<Self> {
        let config = ipc::iceoryx2_config();
        let node = NodeBuilder::new()
            .name(&NodeName::new(&domain.node_name(name))?)
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| anyhow::anyhow!("node: {e:?}"))?;
        let svc = |s: &str| ServiceName::new(&format!("{domain}/bare/{s}"));
        let ping = node
            .service_builder(&svc("ping")?)
            .publish_subscribe::<PingPayload>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("ping service: {e:?}"))?;
        let pong = node
            .service_builder(&svc("pong")?)
            .publish_subscribe::<PongPayload>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("pong service: {e:?}"))?;
        let event = |s: &str| -> Result<_> {
            node.service_builder(&svc(s)?)
                .event()
                .open_or_create()
                .map_err(|e| anyhow::anyhow!("event service {s}: {e:?}"))
        };
        let err = |e: &dyn core::fmt::Debug| anyhow::anyhow!("port: {e:?}");
        let (out_event, in_event) = if is_parent {
            ("ping-ev", "pong-ev")
        } else {
            ("pong-ev", "ping-ev")
        };
        let notifier = if events {
            Some(
                event(out_event)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| err(&e))?,
            )
        } else {
            None
        };
        let listener = if events {
            Some(
                event(in_event)?
                    .listener_builder()
                    .create()
                    .map_err(|e| err(&e))?,
            )
        } else {
            None
        };
        let (ping_out, pong_out, ping_in, pong_in) = if is_parent {
            (
                Out::Ping(
                    ping.publisher_builder().create().map_err(|e| err(&e))?,
                    notifier,
                ),
                Out::None,
                None,
                Some(pong.subscriber_builder().create().map_err(|e| err(&e))?),
            )
        } else {
            (
                Out::None,
                Out::Pong(
                    pong.publisher_builder().create().map_err(|e| err(&e))?,
                    notifier,
                ),
                Some(ping.subscriber_builder().create().map_err(|e| err(&e))?),
                None,
            )
        };
        Ok(Self {
            _node: node,
            ping_out,
            pong_out,
            ping_in,
            pong_in,
            listener,
        })
    }

    fn send(&self, seq: u64, out: &Out) {
        // Errors here would be bugs of the benchmark; the round trip then times out.
        match out {
            Out::Ping(p, n) => {
                if let Ok(mut s) = p.loan_uninit().map(|s| s.write_payload([7u8; PING])) {
                    s.payload_mut()[..8].copy_from_slice(&seq.to_ne_bytes());
                    let _ = s.send();
                }
                if let Some(n) = n {
                    let _ = n.notify();
                }
            }
            Out::Pong(p, n) => {
                if let Ok(mut s) = p.loan_uninit().map(|s| s.write_payload([3u8; PONG])) {
                    s.payload_mut()[..8].copy_from_slice(&seq.to_ne_bytes());
                    let _ = s.send();
                }
                if let Some(n) = n {
                    let _ = n.notify();
                }
            }
            Out::None => {}
        }
    }

    /// Child side: the seq of the next ping, if any.
    fn receive_seq(&self) -> Result<Option<u64>> {
        let Some(sub) = &self.ping_in else {
            return Ok(None);
        };
        let sample = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?;
        // Copy the payload out, as `ipc` does, so both read the same bytes.
        Ok(sample.map(|s| {
            let data: PingPayload = *s.payload();
            seq_of(&data[..8])
        }))
    }

    /// Parent side: waits (spinning, or on the listener) for the pong carrying `seq`.
    fn wait(&self, seq: u64, timeout: Duration) -> Result<bool> {
        let Some(sub) = &self.pong_in else {
            return Ok(false);
        };
        let start = Instant::now();
        loop {
            while let Some(s) = sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
            {
                let data: PongPayload = *s.payload();
                if seq_of(&data[..8]) == seq {
                    return Ok(true);
                }
            }
            let elapsed = start.elapsed();
            if elapsed > timeout {
                return Ok(false);
            }
            match &self.listener {
                Some(l) => {
                    l.timed_wait(|_| {}, timeout - elapsed)
                        .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
                }
                None => core::hint::spin_loop(),
            }
        }
    }
}

fn seq_of(bytes: &[u8]) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(bytes);
    u64::from_ne_bytes(b)
}
