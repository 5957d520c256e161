//! The CSV log of a run: one row per logged control period, flushed as it goes so that a run
//! that stops on an error keeps everything written up to that point.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use controller::Terms;
use plant::Plant;

use crate::runner::{csv_header, csv_row};

/// A CSV log file.
pub struct CsvLog {
    w: BufWriter<File>,
    path: PathBuf,
    rows: u64,
}

impl CsvLog {
    /// Create (truncate) the file and write the header.
    pub fn create(path: &Path) -> Result<Self> {
        let f =
            File::create(path).with_context(|| format!("cannot create log {}", path.display()))?;
        let mut w = BufWriter::with_capacity(1 << 16, f);
        writeln!(w, "{}", csv_header())
            .with_context(|| format!("cannot write log {}", path.display()))?;
        Ok(Self {
            w,
            path: path.to_path_buf(),
            rows: 0,
        })
    }

    /// Append a row.
    pub fn row(
        &mut self,
        plant: &Plant,
        tau: &[f64; common::N_JOINTS],
        terms: &Terms,
    ) -> Result<()> {
        csv_row(&mut self.w, plant, tau, terms)
            .with_context(|| format!("cannot write log {}", self.path.display()))?;
        self.rows += 1;
        Ok(())
    }

    /// Flush to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.w
            .flush()
            .with_context(|| format!("cannot write log {}", self.path.display()))
    }
}
