//! The logbook writes what it is given and reads it back bit for bit, and a file whose
//! writer died is still readable up to its last chunk.

use std::path::PathBuf;

use common::msg::TorqueCmd;
use logbook::{time_ns, Level, Logbook, LogbookSpec, RawTopic, Recording};

fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("logbook-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    d
}

fn spec() -> LogbookSpec {
    LogbookSpec {
        raw: vec![RawTopic::of::<TorqueCmd>("/controller/torque")],
        ..Default::default()
    }
}

fn cmd(i: u64) -> TorqueCmd {
    let mut c = TorqueCmd {
        seq: i,
        state_seq: i,
        ..Default::default()
    };
    for (k, t) in c.tau.iter_mut().enumerate() {
        // Values whose bits a text format would not keep.
        *t = (i as f64 + k as f64 / 7.0).sin() * 1e-3 + f64::EPSILON * i as f64;
    }
    c
}

#[test]
fn messages_come_back_bit_for_bit_in_order_with_their_times_and_events() {
    let d = dir("roundtrip");
    let path = d.join("t.mcap");
    let book = Logbook::create(&path, spec()).expect("create");
    let n = 10_000u64;
    for i in 0..n {
        book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
            .expect("log");
    }
    book.event(time_ns(1.0), Level::Warning, "fallback");
    let stats = book.finish().expect("finish");
    assert_eq!(stats.messages, n + 1);
    let rec = Recording::read(&path).expect("read");
    assert!(!rec.truncated);
    let back: Vec<TorqueCmd> = rec.messages("/controller/torque").collect();
    assert_eq!(back.len() as u64, n);
    for (i, c) in back.iter().enumerate() {
        let want = cmd(i as u64);
        assert_eq!(c.seq, want.seq);
        for (a, b) in c.tau.iter().zip(want.tau) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }
    let times: Vec<u64> = rec.topic("/controller/torque").map(|(t, _)| t).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(times[1], 1_000_000);
    assert_eq!(rec.topic("/events").count(), 1);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_file_whose_writer_is_still_open_reads_up_to_its_last_flush() {
    let d = dir("truncated");
    let path = d.join("t.mcap");
    let book = Logbook::create(&path, spec()).expect("create");
    for i in 0..5000u64 {
        book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
            .expect("log");
    }
    // The writer flushes within its time bound (2 s) even without more messages.
    std::thread::sleep(std::time::Duration::from_secs(4));
    // A copy now is what a SIGKILL would leave: no footer.
    let copy = d.join("cut.mcap");
    std::fs::copy(&path, &copy).expect("copy");
    let rec = Recording::read(&copy).expect("a cut file is readable");
    assert!(rec.truncated, "the open file has no footer yet");
    let back: Vec<TorqueCmd> = rec.messages("/controller/torque").collect();
    assert_eq!(
        back.len(),
        5000,
        "every message logged before the flush is there"
    );
    assert!(back.iter().enumerate().all(|(i, c)| c.seq == i as u64));
    book.finish().expect("finish");
    // Cut anywhere (a half-written chunk included): fewer messages, in order, no error.
    let bytes = std::fs::read(&path).expect("read");
    for k in 1..16 {
        std::fs::write(&copy, &bytes[..bytes.len() * k / 16]).expect("write");
        let rec = Recording::read(&copy).expect("a cut file is readable");
        assert!(rec.truncated, "cut at {k}/16");
        let back: Vec<TorqueCmd> = rec.messages("/controller/torque").collect();
        assert!(back.len() <= 5000);
        assert!(back.iter().enumerate().all(|(i, c)| c.seq == i as u64));
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_file_that_is_not_mcap_is_an_error_naming_it() {
    let d = dir("garbage");
    let path = d.join("g.mcap");
    std::fs::write(&path, b"this is not an mcap file at all").expect("write");
    let e = Recording::read(&path).expect_err("garbage is refused");
    assert!(e.to_string().contains("g.mcap"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_log_written_again_at_the_same_path_replaces_the_old_one() {
    let d = dir("rewrite");
    let path = d.join("t.mcap");
    for n in [50u64, 7] {
        let book = Logbook::create(&path, spec()).expect("create (again)");
        for i in 0..n {
            book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
                .expect("log");
        }
        book.finish().expect("finish");
        let rec = Recording::read(&path).expect("read");
        assert_eq!(
            rec.messages::<TorqueCmd>("/controller/torque").count() as u64,
            n
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_loop_ahead_of_the_writer_by_a_whole_queue_waits_and_loses_nothing() {
    let d = dir("full");
    let path = d.join("t.mcap");
    let queue = 16;
    let book = Logbook::create(&path, LogbookSpec { queue, ..spec() }).expect("create");
    // Far faster than the writer, which drains the queue every 20 ms.
    let n = 2000u64;
    for i in 0..n {
        book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
            .expect("log");
    }
    let stats = book.finish().expect("finish");
    assert_eq!(stats.messages, n, "{stats:?}");
    assert!(
        stats.waits > 0,
        "the loop never found the queue full: {stats:?}"
    );
    // The queue holds `queue` messages of the largest size (logbook::ENTRY_BYTES), more of
    // smaller ones.
    assert!(
        stats.max_backlog >= queue as u64,
        "the writer woke to a full queue: {stats:?}"
    );
    let back: Vec<TorqueCmd> = Recording::read(&path)
        .expect("read")
        .messages("/controller/torque")
        .collect();
    assert_eq!(back.len() as u64, n);
    assert!(back.iter().enumerate().all(|(i, c)| c.seq == i as u64));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_real_time_loop_ahead_of_the_writer_by_a_whole_queue_drops_and_counts_and_never_waits() {
    let d = dir("full-rt");
    let path = d.join("t.mcap");
    let book = Logbook::create(
        &path,
        LogbookSpec {
            queue: 16,
            ..spec()
        },
    )
    .expect("create");
    eprintln!("{}", book.realtime());
    let n = 2000u64;
    for i in 0..n {
        book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
            .expect("log");
    }
    let stats = book.finish().expect("finish");
    assert_eq!(stats.waits, 0, "{stats:?}");
    assert!(stats.dropped > 0, "nothing was dropped: {stats:?}");
    assert_eq!(stats.messages + stats.dropped, n, "{stats:?}");
    let back: Vec<TorqueCmd> = Recording::read(&path)
        .expect("read")
        .messages("/controller/torque")
        .collect();
    assert_eq!(back.len() as u64, stats.messages);
    assert!(back.windows(2).all(|w| w[0].seq < w[1].seq), "in order");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_finished_file_has_a_summary_indexing_every_chunk_channel_attachment_and_metadata() {
    let d = dir("summary");
    let path = d.join("t.mcap");
    let mut s = spec();
    s.urdf = Some("<robot name=\"r\"/>".into());
    s.metadata.insert("config".into(), "walk".into());
    s.links = vec!["a".into(), "b".into()];
    let book = Logbook::create(&path, s).expect("create");
    let n = 30_000u64;
    for i in 0..n {
        book.message(0, time_ns(i as f64 * 1e-3), &cmd(i))
            .expect("log");
    }
    book.poses(time_ns(0.5), vec![[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]; 2]);
    book.event(time_ns(0.7), Level::Info, "switch");
    book.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("a summary that parses")
        .expect("a summary");
    let stats = summary.stats.clone().expect("statistics");
    // The torques, a pose, an event, the robot description.
    assert_eq!(stats.message_count, n + 3);
    assert_eq!(summary.channels.len(), 4);
    assert!(!summary.chunk_indexes.is_empty());
    assert_eq!(summary.attachment_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes.len(), 1);
    // Every message through the chunk indexes, as indexed readers find them.
    let mut indexed = 0;
    for c in &summary.chunk_indexes {
        indexed += summary
            .read_message_indexes(&bytes, c)
            .expect("message indexes")
            .values()
            .map(Vec::len)
            .sum::<usize>();
    }
    assert_eq!(indexed as u64, n + 3);
    let rec = Recording::read(&path).expect("read");
    assert_eq!(rec.metadata.get("config").map(String::as_str), Some("walk"));
    assert_eq!(rec.topic("/tf").count(), 1);
    assert_eq!(rec.topic("/events").count(), 1);
    std::fs::remove_dir_all(&d).ok();
}
