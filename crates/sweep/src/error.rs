//! Errors of the sweep crate.

use std::path::PathBuf;

/// What can go wrong with a sweep; every variant names the file or the command involved.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep's description is inconsistent (bad axis, flag set twice, …).
    #[error("invalid sweep: {0}")]
    Spec(String),
    /// A file of the sweep could not be read or parsed.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] wiresort_io::OutputError),
    /// A Slurm command failed or printed something unexpected.
    #[error("`{command}`: {message}")]
    Slurm { command: String, message: String },
}

/// Maps an I/O or parse error on `path` to [`SweepError::File`].
pub(crate) fn file_err<E: std::fmt::Display>(path: &std::path::Path) -> impl Fn(E) -> SweepError + '_ {
    move |e| SweepError::File { path: path.to_path_buf(), message: e.to_string() }
}
