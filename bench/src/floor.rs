//! The `floor` case: an atomic sequence flag plus the payload bytes in a shared `mmap` of a
//! `/dev/shm` file, both sides spinning: the physical floor (cache-line transfers).

use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;

use crate::process::finish_child;
use crate::{record, CHILD_IDLE, PING, PONG, STOP};

/// Parent side: creates the shared file, starts the child with `spawn(path)`, measures
/// `total` round trips into `hist` (ns; the first `warmup` unrecorded), stops the child
/// and removes the file.
pub fn parent(
    spawn: impl FnOnce(&str) -> Result<Child>,
    total: u64,
    warmup: u64,
    hist: &mut Histogram<u64>,
) -> Result<()> {
    let path = PathBuf::from(format!("/dev/shm/biped-bench-floor-{}", std::process::id()));
    let shm = SharedFlag::create(&path)?;
    let mut child = spawn(path.to_str().unwrap_or_default())?;
    let result = measure(&shm, total, warmup, hist);
    shm.stop();
    finish_child(&mut child)?;
    drop(shm);
    std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
    result
}

fn measure(shm: &SharedFlag, total: u64, warmup: u64, hist: &mut Histogram<u64>) -> Result<()> {
    let payload = [7u8; PING];
    let mut back = [0u8; PONG];
    // The child may not have mapped the file yet: the first round trip waits for it.
    for i in 1..=total {
        let t0 = Instant::now();
        shm.write_ping(&payload, i);
        let spin_start = Instant::now();
        while shm.pong.load(Ordering::Acquire) != i {
            core::hint::spin_loop();
            if spin_start.elapsed() > Duration::from_secs(10) {
                bail!("floor: no answer to {i}");
            }
        }
        shm.read_pong(&mut back);
        record(hist, i, warmup, t0)?;
    }
    Ok(())
}

/// Child side: maps the parent's file at `peer` and answers every ping until the stop
/// sequence, or fails after [`CHILD_IDLE`] without one.
pub fn child(peer: &str) -> Result<()> {
    let shm = SharedFlag::open(Path::new(peer))?;
    let mut ping = [0u8; PING];
    let back = [3u8; PONG];
    let mut last = 0u64;
    let mut idle = Instant::now();
    loop {
        let seq = shm.ping.load(Ordering::Acquire);
        if seq == STOP {
            return Ok(());
        }
        if seq != last {
            shm.read_ping(&mut ping);
            shm.write_pong(&back, seq);
            last = seq;
            idle = Instant::now();
        } else {
            core::hint::spin_loop();
            if idle.elapsed() > CHILD_IDLE {
                bail!("floor child: parent silent");
            }
        }
    }
}

/// A 4 KiB `mmap` of a `/dev/shm` file: ping seq at 0, pong seq at 64 (own cache lines),
/// ping payload at 128, pong payload at 640.
struct SharedFlag {
    base: *mut u8,
    ping: &'static AtomicU64,
    pong: &'static AtomicU64,
}

const SHM_LEN: usize = 4096;
const PING_AT: usize = 128;
const PONG_AT: usize = 640;

impl SharedFlag {
    fn create(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path)
            .with_context(|| format!("creating {}", path.display()))?;
        file.set_len(SHM_LEN as u64)?;
        Self::map(&file)
    }

    fn open(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        Self::map(&file)
    }

    fn map(file: &std::fs::File) -> Result<Self> {
        use std::os::fd::AsRawFd;
        // SAFETY: mapping a regular file we opened read-write, of length SHM_LEN.
        let base = unsafe {
            libc::mmap(
                core::ptr::null_mut(),
                SHM_LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            bail!("mmap failed: {}", std::io::Error::last_os_error());
        }
        let base = base.cast::<u8>();
        // SAFETY: the mapping is page aligned, zero-filled (a fresh file), lives until
        // `drop` (we never hand the references out beyond `self`), and AtomicU64 has the
        // layout of u64.
        let (ping, pong) = unsafe {
            (
                &*base.cast::<AtomicU64>(),
                &*base.add(64).cast::<AtomicU64>(),
            )
        };
        Ok(Self { base, ping, pong })
    }

    fn write_ping(&self, payload: &[u8; PING], seq: u64) {
        // SAFETY: in bounds of the mapping; the peer reads only after the Release below.
        unsafe { core::ptr::copy_nonoverlapping(payload.as_ptr(), self.base.add(PING_AT), PING) };
        self.ping.store(seq, Ordering::Release);
    }

    fn read_ping(&self, out: &mut [u8; PING]) {
        // SAFETY: in bounds; called after an Acquire load saw the new seq.
        unsafe { core::ptr::copy_nonoverlapping(self.base.add(PING_AT), out.as_mut_ptr(), PING) };
    }

    fn write_pong(&self, payload: &[u8; PONG], seq: u64) {
        // SAFETY: as write_ping.
        unsafe { core::ptr::copy_nonoverlapping(payload.as_ptr(), self.base.add(PONG_AT), PONG) };
        self.pong.store(seq, Ordering::Release);
    }

    fn read_pong(&self, out: &mut [u8; PONG]) {
        // SAFETY: as read_ping.
        unsafe { core::ptr::copy_nonoverlapping(self.base.add(PONG_AT), out.as_mut_ptr(), PONG) };
    }

    fn stop(&self) {
        self.ping.store(STOP, Ordering::Release);
    }
}

impl Drop for SharedFlag {
    fn drop(&mut self) {
        // SAFETY: unmapping what `map` mapped; the atomics are not used afterwards.
        unsafe { libc::munmap(self.base.cast(), SHM_LEN) };
    }
}
