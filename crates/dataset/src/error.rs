//! Errors of the dataset crate: every one names the file and, where it applies, the object.

use std::path::PathBuf;

/// What can go wrong reading, writing or collecting a dataset.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// The file does not exist.
    #[error("{path}: no such file")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// HDF5 could not open the file (not HDF5, or truncated).
    #[error("{path}: cannot open as HDF5 (not an HDF5 file, or truncated): {message}")]
    Open {
        /// The file.
        path: PathBuf,
        /// HDF5's message.
        message: String,
    },
    /// The file is HDF5 but not a wiresort dataset.
    #[error(
        "{path}: attribute /data.schema is {found:?}, expected \"wiresort-demo\" (not a wiresort dataset)"
    )]
    Schema {
        /// The file.
        path: PathBuf,
        /// What the file says (or "missing").
        found: String,
    },
    /// A dataset from another schema version.
    #[error("{path}: schema_version {found}, this build reads versions 1 to {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        expected: u32,
    },
    /// A required group, dataset or attribute is absent.
    #[error("{path}: missing {object}")]
    MissingObject {
        /// The file.
        path: PathBuf,
        /// HDF5 path of the object, e.g. `/data/demo_3/actions`.
        object: String,
    },
    /// An object has the wrong shape or an invalid value.
    #[error("{path}: {object}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// HDF5 path of the object.
        object: String,
        /// What is wrong.
        reason: String,
    },
    /// An HDF5 operation failed.
    #[error("{path}: {context}: {message}")]
    Hdf5 {
        /// The file.
        path: PathBuf,
        /// What was being done.
        context: String,
        /// HDF5's message.
        message: String,
    },
    /// A filesystem operation failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        message: String,
    },
    /// An output file was refused or could not be written.
    #[error(transparent)]
    Output(#[from] wiresort_io::OutputError),
    /// The environment failed (collection, replay).
    #[error(transparent)]
    Env(#[from] wiresort_env::EnvError),
    /// The expert failed.
    #[error(transparent)]
    Oracle(#[from] wiresort_oracle::OracleError),
}
