//! The file under a log's MCAP writer, made to survive a full disk.
//!
//! The writer thread commits the file at record boundaries (after each finished chunk,
//! [`Tail::commit`]) and keeps [`TAIL_RESERVE`] bytes allocated past the last commit
//! (`fallocate` with `FALLOC_FL_KEEP_SIZE`: the file's size is unchanged, its blocks are the
//! file's). The first write that fails (ENOSPC, EIO, …) makes the [`Sink`] inert: it drops what
//! it buffers and accepts every later write without writing it, so the MCAP writer above it
//! goes on without an error it could not recover from. The thread then ends the file at the
//! last commit with a data-end record, a footer without summary and the closing magic
//! ([`Tail::finish_at`]), written over blocks the reservation kept: a valid MCAP file that
//! holds every chunk finished before the failure, whatever space the disk has left.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::os::unix::io::AsRawFd;
use std::sync::{Arc, Mutex};

/// Bytes kept allocated past the last commit, for the end of a file stopped by a full disk
/// (the end takes [`END_LEN`]; a page, the allocation unit of tmpfs and most file systems,
/// and its next, whatever the commit's offset in its page).
pub const TAIL_RESERVE: u64 = 8192;

/// Bytes of the end written at a stop: data end (13), footer (29), magic (8).
pub const END_LEN: usize = 50;

/// What the sink and the thread share.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    state: Mutex<State>,
}

#[derive(Debug, Default)]
struct State {
    /// The stream position the writer sees, bytes.
    pos: u64,
    /// The first failed write.
    failure: Option<io::Error>,
}

impl Shared {
    /// The writer's position, bytes.
    pub(crate) fn pos(&self) -> u64 {
        self.state.lock().map(|s| s.pos).unwrap_or(0)
    }

    /// The first failed write, if any (its text and OS error number).
    pub(crate) fn failure(&self) -> Option<(String, Option<i32>)> {
        self.state.lock().ok().and_then(|s| {
            s.failure
                .as_ref()
                .map(|e| (e.to_string(), e.raw_os_error()))
        })
    }
}

/// The MCAP writer's output: the file through a buffer while writes succeed, nothing after
/// the first that fails.
pub(crate) struct Sink {
    out: Option<BufWriter<File>>,
    shared: Arc<Shared>,
    pos: u64,
    len: u64,
}

impl Sink {
    pub(crate) fn new(file: File, shared: Arc<Shared>) -> Self {
        Self {
            out: Some(BufWriter::new(file)),
            shared,
            pos: 0,
            len: 0,
        }
    }

    fn fail(&mut self, e: io::Error) {
        // Whatever is buffered is dropped unwritten: a later flush (at drop) would write it
        // over the end the thread writes.
        if let Some(w) = self.out.take() {
            let _ = w.into_parts();
        }
        if let Ok(mut s) = self.shared.state.lock() {
            s.failure.get_or_insert(e);
        }
    }

    fn moved(&mut self, pos: u64) {
        self.pos = pos;
        self.len = self.len.max(pos);
        if let Ok(mut s) = self.shared.state.lock() {
            s.pos = pos;
        }
    }
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if let Some(w) = self.out.as_mut() {
            match w.write(buf) {
                Ok(n) => {
                    self.moved(self.pos + n as u64);
                    return Ok(n);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => return Err(e),
                Err(e) => self.fail(e),
            }
        }
        self.moved(self.pos + buf.len() as u64);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        if let Some(w) = self.out.as_mut() {
            if let Err(e) = w.flush() {
                self.fail(e);
            }
        }
        Ok(())
    }
}

impl Seek for Sink {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        if let Some(w) = self.out.as_mut() {
            match w.seek(to) {
                Ok(p) => {
                    self.moved(p);
                    return Ok(p);
                }
                Err(e) => self.fail(e),
            }
        }
        // Inert: the position the writer would have had.
        let p = match to {
            SeekFrom::Start(p) => p as i128,
            SeekFrom::Current(d) => self.pos as i128 + d as i128,
            SeekFrom::End(d) => self.len as i128 + d as i128,
        };
        let p = u64::try_from(p.max(0)).unwrap_or(u64::MAX);
        self.moved(p);
        Ok(p)
    }
}

/// The thread's handle on the file: the last commit and its reservation.
pub(crate) struct Tail {
    file: File,
    /// The last record boundary committed, bytes.
    pub(crate) committed: u64,
    /// The commit before it (still backed by its reservation and the bytes written since).
    previous: u64,
    /// `fallocate` works here (not on every file system).
    reserving: bool,
}

/// Why a commit could not reserve the file's end.
pub(crate) struct NoRoom(pub(crate) io::Error);

impl Tail {
    pub(crate) fn new(file: File) -> Self {
        Self {
            file,
            committed: 0,
            previous: 0,
            reserving: true,
        }
    }

    /// Commits `pos`, a record boundary reached by the file, and reserves the bytes past it.
    /// `Err` when the disk has no room for the reservation: then the file should end now.
    pub(crate) fn commit(&mut self, pos: u64) -> Result<(), NoRoom> {
        if self.reserving {
            // SAFETY: fallocate on a file this handle owns; no memory is involved.
            let r = unsafe {
                libc::fallocate(
                    self.file.as_raw_fd(),
                    libc::FALLOC_FL_KEEP_SIZE,
                    pos as libc::off_t,
                    TAIL_RESERVE as libc::off_t,
                )
            };
            if r != 0 {
                let e = io::Error::last_os_error();
                match e.raw_os_error() {
                    Some(libc::EOPNOTSUPP) | Some(libc::ENOSYS) => self.reserving = false,
                    _ => {
                        self.previous = self.committed;
                        self.committed = pos;
                        return Err(NoRoom(e));
                    }
                }
            }
        }
        self.previous = self.committed;
        self.committed = pos;
        Ok(())
    }

    /// Ends the file at the last commit (or, if the disk refuses that, at the one before):
    /// data end, a footer without summary, the magic; the file is cut after them. Returns
    /// where the data ends, bytes.
    pub(crate) fn finish_at_commit(&self) -> io::Result<u64> {
        self.finish_at(self.committed)
            .map(|()| self.committed)
            .or_else(|_| self.finish_at(self.previous).map(|()| self.previous))
    }

    fn finish_at(&self, at: u64) -> io::Result<()> {
        if at == 0 {
            return Err(io::Error::other("nothing committed"));
        }
        self.file.write_all_at(&end_records(), at)?;
        self.file.set_len(at + END_LEN as u64)?;
        self.file.sync_data().or(Ok(()))
    }

    /// After a normal close: the reservation past the end is given back.
    pub(crate) fn release(&self, len: u64) {
        let _ = self.file.set_len(len);
    }
}

/// Data end (CRC 0: not computed), a footer with no summary section, the magic.
fn end_records() -> Vec<u8> {
    let mut b = Vec::with_capacity(END_LEN);
    b.push(0x0F); // DataEnd
    b.extend_from_slice(&4u64.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.push(0x02); // Footer
    b.extend_from_slice(&20u64.to_le_bytes());
    b.extend_from_slice(&0u64.to_le_bytes()); // summary_start
    b.extend_from_slice(&0u64.to_le_bytes()); // summary_offset_start
    b.extend_from_slice(&0u32.to_le_bytes()); // summary_crc
    b.extend_from_slice(mcap::MAGIC);
    debug_assert_eq!(b.len(), END_LEN);
    b
}
