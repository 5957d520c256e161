//! The controller's log, `controller.mcap`: the law's terms for every state it answered
//! (`/controller/terms`, [`common::terms::TermsRecord`]; `biped export` turns it into
//! `controller.csv`). The controller process and the in-process runner write it alike.

use std::path::Path;

use common::terms::TermsRecord;
use logbook::{LogError, Logbook, LogbookSpec, RawTopic};

/// The topic of the terms.
pub const TERMS: &str = "/controller/terms";

/// Creates `path`, written by process `name` (as its stderr lines begin).
pub fn create(name: &str, path: &Path) -> Result<Logbook, LogError> {
    Logbook::create(
        path,
        LogbookSpec {
            raw: vec![RawTopic::of::<TermsRecord>(TERMS)],
            name: name.to_owned(),
            ..LogbookSpec::default()
        },
    )
}

/// Logs one record.
pub fn record(book: &Logbook, r: &TermsRecord) -> Result<(), LogError> {
    book.message(0, logbook::time_ns(r.t), r)
}
