//! Shared CLI plumbing: JSON output, progress bars on a terminal, Ctrl-C as cancellation.
//!
//! Each subcommand lives in its own file in this folder and exposes `Args` (clap) and
//! `run(args) -> anyhow::Result<()>`. Results go to stdout (JSON with `--json`), progress to stderr.

#![allow(dead_code)] // shared helpers, used by subcommands as they land

pub mod analyze;
pub mod bench;
pub mod bench_pitch;
pub mod corpus;
pub mod evaluate;
pub mod export;
#[cfg(feature = "gui")]
pub mod gui;
pub mod negatives;
pub mod outguard;
pub mod pitch;
pub mod prosody;
#[cfg(feature = "gui")]
pub mod render;
pub mod synthesize;
#[cfg(feature = "vision")]
pub mod track;

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};

use headgesture::progress::Progress;
use indicatif::{ProgressBar, ProgressStyle};

/// The process-wide cancel flag; Ctrl-C sets it (installed once by [`cancel_flag`]).
pub fn cancel_flag() -> &'static AtomicBool {
    static FLAG: OnceLock<&'static AtomicBool> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
        // A second handler cannot be installed; ignoring that failure only loses Ctrl-C cancellation.
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                // Second Ctrl-C: the user really wants out.
                std::process::exit(130);
            }
            eprintln!("\ncancelling… (press Ctrl-C again to quit at once)");
        });
        flag
    })
}

/// A progress sink that draws an `indicatif` bar when stderr is a terminal and stays silent otherwise.
pub struct TermProgress {
    bar: Mutex<Option<(String, ProgressBar)>>,
    enabled: bool,
}

impl TermProgress {
    pub fn new() -> Self {
        Self {
            bar: Mutex::new(None),
            enabled: std::io::stderr().is_terminal(),
        }
    }

    pub fn report(&self, p: Progress) {
        if !self.enabled {
            return;
        }
        let Ok(mut slot) = self.bar.lock() else {
            return;
        };
        let same_stage = matches!(&*slot, Some((stage, _)) if *stage == p.stage);
        if !same_stage {
            if let Some((_, old)) = slot.take() {
                old.finish_and_clear();
            }
            let bar = ProgressBar::new(p.total);
            if let Ok(style) = ProgressStyle::with_template(
                "{msg:>28} [{bar:40}] {pos}/{len} ({elapsed_precise}, eta {eta})",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_message(p.stage.clone());
            *slot = Some((p.stage.clone(), bar));
        }
        if let Some((_, bar)) = &*slot {
            bar.set_length(p.total);
            bar.set_position(p.done);
        }
    }

    pub fn finish(&self) {
        if let Ok(mut slot) = self.bar.lock()
            && let Some((_, bar)) = slot.take()
        {
            bar.finish_and_clear();
        }
    }
}

impl Default for TermProgress {
    fn default() -> Self {
        Self::new()
    }
}

/// A count of one or more (runs, repeats, frames): zero is refused rather than quietly made one.
pub fn parse_count(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{s:?} is not a whole number ({e})")),
    }
}

/// Prints a serializable value as pretty JSON on stdout. A closed pipe (`| head`) is not an error.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(value)?;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_count_of_zero_is_refused() {
        assert_eq!(super::parse_count("3"), Ok(3));
        assert!(super::parse_count("0").unwrap_err().contains("at least 1"));
        assert!(
            super::parse_count("-1")
                .unwrap_err()
                .contains("not a whole number")
        );
    }
}
