//! A publisher that sends without notifying (against the contract) is still seen by a waiting
//! subscriber within `ipc::SLEEP_SLICE`, not after the wait's whole timeout, and the subscriber
//! counts its samples (and says so once on stderr); a notifying publisher's are not counted.

use std::time::{Duration, Instant};

use ::ipc::service::{Domain, Topic};
use ::ipc::{Participant, WaitStrategy};
use common::msg::TorqueCmd;
use iceoryx2::prelude::*;

const SAMPLES: u64 = 5;

/// Sends `SAMPLES` torques on `domain`, one every 30 ms, notifying or not.
fn send(domain: &str, notify: bool) -> std::thread::JoinHandle<()> {
    let domain = Domain::new(domain).expect("domain");
    std::thread::spawn(move || {
        if notify {
            let p = Participant::new(&domain, "notifying").expect("join");
            let tx = p.publisher::<TorqueCmd>().expect("publisher");
            for seq in 0..SAMPLES {
                std::thread::sleep(Duration::from_millis(30));
                tx.publish(&TorqueCmd {
                    seq,
                    ..Default::default()
                })
                .expect("publish");
            }
            return;
        }
        // Raw iceoryx2: a publisher of the same service that never notifies.
        let node = NodeBuilder::new().create::<::ipc::Ipc>().expect("node");
        let name = domain.service_name(Topic::Torque);
        let service = node
            .service_builder(&name.as_str().try_into().expect("service name"))
            .publish_subscribe::<TorqueCmd>()
            .open()
            .expect("open the service the subscriber made");
        let tx = service.publisher_builder().create().expect("publisher");
        for seq in 0..SAMPLES {
            std::thread::sleep(Duration::from_millis(30));
            tx.send_copy(TorqueCmd {
                seq,
                ..Default::default()
            })
            .expect("send");
        }
    })
}

/// Waits for `SAMPLES` torques (1 s each at most); the longest wait and the unnotified count.
fn receive(tag: &str, notify: bool) -> (Duration, u64) {
    let name = format!("t{}-unnotified-{tag}", std::process::id());
    let domain = Domain::new(&name).expect("domain");
    let p = Participant::new(&domain, "waiting").expect("join");
    let rx = p
        .subscriber::<TorqueCmd>(WaitStrategy::Hybrid {
            spin: Duration::from_micros(50),
        })
        .expect("subscriber");
    let sender = send(&name, notify);
    let mut longest = Duration::ZERO;
    for seq in 0..SAMPLES {
        let t0 = Instant::now();
        let got = rx.wait(Duration::from_secs(1)).expect("wait");
        longest = longest.max(t0.elapsed());
        assert_eq!(got.map(|m| m.seq), Some(seq), "sample {seq}");
    }
    sender.join().expect("sender");
    (longest, rx.unnotified())
}

#[test]
fn samples_sent_without_notify_are_seen_within_a_sleep_slice_and_counted() {
    let (longest, unnotified) = receive("silent", false);
    assert_eq!(unnotified, SAMPLES, "every sample came without its event");
    // Each sample comes 30 ms after the last was received; found within one slice after it.
    let bound = Duration::from_millis(30) + ::ipc::SLEEP_SLICE * 2 + Duration::from_millis(100);
    assert!(
        longest < bound,
        "a wait lasted {longest:?}, not within {bound:?}"
    );
}

#[test]
fn samples_of_a_notifying_publisher_are_not_counted() {
    let (_, unnotified) = receive("notifying", true);
    assert_eq!(unnotified, 0);
}
