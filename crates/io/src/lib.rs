//! Safe outputs: nothing a user typed may lose data, and a killed command leaves no partial file
//! under a final name.
//!
//! - [`atomic`]: every file is written to a temporary sibling `.NAME.PID.tmp` and renamed into
//!   place; temporary files are registered so that SIGINT/SIGTERM removes them
//!   ([`install_signal_cleanup`]), and a later run removes those of dead processes (SIGKILL).
//! - [`guard`]: what a command may write: a new file (`collect --out`), a run directory
//!   (`train --out`), or files in a directory that a manifest says wiresort created there
//!   (`report`, `render`, `sweep`). Anything else is refused unless the user says `--force`.
//! - [`options`]: the options an error asks for, in every front end's spelling.
//! - [`metrics`]: a run's `metrics.jsonl` and its TensorBoard event files ([`events`]), written
//!   record by record.

pub mod atomic;
pub mod events;
pub mod guard;
pub mod metrics;
pub mod options;

use std::path::PathBuf;

pub use atomic::{
    Existing, TempPath, atomic_write, atomic_write_as, install_signal_cleanup, remove_stale_temps,
};
pub use guard::{OwnedFiles, check_new_file, check_run_dir};
pub use metrics::{Kept, MetricsLog};

/// Errors of output handling.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output exists and the command did not create it (or may not replace it).
    #[error("{}: {reason}", path.display())]
    Exists {
        /// The output.
        path: PathBuf,
        /// Why it is refused and what to do instead.
        reason: String,
    },
    /// File-system error.
    #[error("{}: {message}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl OutputError {
    /// The file or directory concerned.
    pub fn path(&self) -> &std::path::Path {
        match self {
            OutputError::Exists { path, .. } | OutputError::Io { path, .. } => path,
        }
    }

    /// What went wrong, without the path (for other crates' `{path}: {message}` errors).
    pub fn detail(&self) -> &str {
        match self {
            OutputError::Exists { reason, .. } => reason,
            OutputError::Io { message, .. } => message,
        }
    }
}

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |e| OutputError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// A fresh scratch directory for one test.
#[cfg(test)]
pub(crate) fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
