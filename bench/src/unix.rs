//! The `unix socket` case: a `std::os::unix::net::UnixStream` ping-pong (blocking reads).

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::Child;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;

use crate::process::finish_child;
use crate::{record, PING, PONG};

/// Parent side: binds a socket in the temp dir, starts the child with `spawn(path)`,
/// measures `total` round trips into `hist` (ns; the first `warmup` unrecorded), closes
/// the stream (the child stops at EOF) and removes the socket file.
pub fn parent(
    spawn: impl FnOnce(&str) -> Result<Child>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let path = std::env::temp_dir().join(format!("biped-bench-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let listener =
        UnixListener::bind(&path).with_context(|| format!("binding {}", path.display()))?;
    let mut child = spawn(path.to_str().unwrap_or_default())?;
    let (mut stream, _) = listener.accept()?;
    let result = measure(&mut stream, total, warmup, hist);
    drop(stream); // EOF stops the child
    finish_child(&mut child)?;
    std::fs::remove_file(&path)?;
    result
}

fn measure(
    stream: &mut UnixStream,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let mut ping = [7u8; PING];
    let mut pong = [0u8; PONG];
    for i in 1..=total {
        let t0 = Instant::now();
        ping[..8].copy_from_slice(&i.to_ne_bytes());
        stream.write_all(&ping)?;
        stream.read_exact(&mut pong)?;
        if pong[..8] != i.to_ne_bytes() {
            bail!("unix: answer out of order at {i}");
        }
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

/// Child side: connects to the parent's socket at `peer` and echoes the sequence of every
/// ping until EOF.
pub fn child(peer: &str) -> Result<()> {
    let mut stream = UnixStream::connect(peer)?;
    let mut ping = [0u8; PING];
    let mut pong = [3u8; PONG];
    loop {
        match stream.read_exact(&mut ping) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e.into()),
        }
        pong[..8].copy_from_slice(&ping[..8]);
        stream.write_all(&pong)?;
    }
}
