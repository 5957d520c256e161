//! CSV logs written off the loop's path: the loop hands fixed-size records over a
//! crossbeam channel to a writer thread that formats and writes them, flushing about once a
//! second of records, and on [`CsvLog::finish`] (called on every exit path, errors included),
//! so a run that stops on a failure keeps everything logged up to that point.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{unbounded, Sender};

/// A record type that can be written as one CSV row.
pub trait CsvRecord: Send + 'static {
    /// The header line (no newline).
    fn header() -> String;
    /// Write the row (no newline).
    fn write_row(&self, w: &mut dyn Write) -> std::io::Result<()>;
}

/// A CSV file fed by a writer thread.
pub struct CsvLog<R: CsvRecord> {
    tx: Option<Sender<R>>,
    handle: Option<JoinHandle<std::io::Result<u64>>>,
    path: PathBuf,
}

impl<R: CsvRecord> CsvLog<R> {
    /// Create (truncate) `path`, write the header, start the writer thread.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut w = BufWriter::with_capacity(1 << 16, File::create(path)?);
        writeln!(w, "{}", R::header())?;
        let (tx, rx) = unbounded::<R>();
        let handle = std::thread::Builder::new()
            .name("csv-log".into())
            .spawn(move || {
                let mut rows = 0u64;
                for r in rx {
                    r.write_row(&mut w)?;
                    w.write_all(b"\n")?;
                    rows += 1;
                    if rows.is_multiple_of(1000) {
                        w.flush()?;
                    }
                }
                w.flush()?;
                Ok(rows)
            })?;
        Ok(Self {
            tx: Some(tx),
            handle: Some(handle),
            path: path.to_path_buf(),
        })
    }

    /// Queue a record (never blocks).
    pub fn send(&self, r: R) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(r);
        }
    }

    /// Close the channel, wait for the writer, return the number of rows written.
    pub fn finish(mut self) -> std::io::Result<u64> {
        self.close()
    }

    fn close(&mut self) -> std::io::Result<u64> {
        self.tx.take();
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| {
                std::io::Error::other(format!(
                    "the writer thread of {} panicked",
                    self.path.display()
                ))
            })?,
            None => Ok(0),
        }
    }
}

impl<R: CsvRecord> Drop for CsvLog<R> {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
