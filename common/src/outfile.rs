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
