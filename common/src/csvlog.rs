//! CSV rows of the logs' records: what `biped export` writes (`log.csv`, `psi.csv`,
//! `controller.csv`) from the MCAP logs.

use std::io::{BufWriter, Write};
use std::path::Path;

/// A record type that can be written as one CSV row.
pub trait CsvRecord {
    /// The header line (no newline).
    fn header() -> String;
    /// Write the row (no newline).
    fn write_row(&self, w: &mut dyn Write) -> std::io::Result<()>;
}

/// Writes `rows` to `path` (created or truncated) with the header.
pub fn write_csv<R: CsvRecord>(path: &Path, rows: &[R]) -> std::io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 16, std::fs::File::create(path)?);
    writeln!(w, "{}", R::header())?;
    for r in rows {
        r.write_row(&mut w)?;
        w.write_all(b"\n")?;
    }
    w.flush()
}
