//! Progress of long commands on stderr (indicatif): how many runs are done of how many, the
//! time so far and the time left. Hidden when stderr is not a terminal (logs stay clean).

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` runs labelled `prefix`.
pub fn runs(len: u64, prefix: impl Into<String>) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} runs, {elapsed} ({eta} left) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix.into());
    bar
}

/// Prints `line` on stderr above `bar` (or plainly when the bar is hidden, stderr not being a
/// terminal): a bench's per-run lines stay out of its results on stdout.
pub fn note(bar: &ProgressBar, line: impl AsRef<str>) {
    if bar.is_hidden() {
        eprintln!("{}", line.as_ref());
    } else {
        bar.println(line.as_ref());
    }
}
