//! Output files that survive a full disk: a process reserves the space of its end-of-run files
//! (`summary.json`, `timing_*.json`, `report.json`) when it starts ([`reserve`]), and writes
//! them over that space at the end ([`write`]), so a disk that filled up during the run (a log
//! growing into it) does not take them.

use std::io::{self, Write};
use std::os::unix::fs::FileExt;
use std::path::Path;

/// Bytes reserved for a summary or report (a summary lists every support switch: 128 kB hold
/// some 2500).
pub const SUMMARY_BYTES: usize = 128 << 10;

/// Bytes reserved for a timing table.
pub const TIMING_BYTES: usize = 32 << 10;

/// Creates (truncates) `path` as `bytes` spaces, written out so that the file system has
/// allocated them (a sparse file or `set_len` would not).
pub fn reserve(path: &Path, bytes: usize) -> io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    f.write_all(&vec![b' '; bytes])?;
    f.sync_data().or(Ok(()))
}

/// Allocates `bytes` past the end of `file` without changing its size (`fallocate`,
/// `FALLOC_FL_KEEP_SIZE`), so that appends up to that much (a process's stderr log) find their
/// space on a disk that filled up since. A file system without `fallocate` is left as it is.
pub fn preallocate(file: &std::fs::File, bytes: u64) {
    use std::os::unix::io::AsRawFd;
    // SAFETY: fallocate on a file the caller owns; no memory is involved.
    let _ = unsafe {
        libc::fallocate(
            file.as_raw_fd(),
            libc::FALLOC_FL_KEEP_SIZE,
            0,
            bytes as libc::off_t,
        )
    };
}

/// Bytes preallocated for a process's stderr log.
pub const STDERR_BYTES: u64 = 256 << 10;

/// Writes `contents` to `path`: over its reserved space if [`reserve`]d (the file is then cut
/// to `contents`), as a new file otherwise. Contents longer than the reservation need the
/// difference from the disk. The error names the file.
pub fn write(path: &Path, contents: impl AsRef<[u8]>) -> io::Result<()> {
    let contents = contents.as_ref();
    let named =
        |e: io::Error| io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display()));
    let f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(named)?;
    f.write_all_at(contents, 0).map_err(named)?;
    f.set_len(contents.len() as u64).map_err(named)
}
