//! The one error type of the library: every failure names the file and the problem.

use std::path::PathBuf;

/// Everything that can go wrong in a bake, each variant printable as one line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The input could not be read from disk.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The input is not an image this tool decodes, or is damaged.
    #[error("{path}: {reason}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The input holds NaN or infinite texels and the policy refuses them.
    #[error("{path}: non-finite value {value} at pixel (col {col}, row {row}), channel {channel}; pass --replace-nonfinite to replace such values with 0")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Column of the first bad pixel.
        col: usize,
        /// Row of the first bad pixel.
        row: usize,
        /// Channel index (0 = R).
        channel: usize,
        /// The value found.
        value: f32,
    },
    /// A sun was asked for (`--extract-sun`, `--keep-sun`) and the environment has none.
    #[error("{path}: no sun to extract: {reason}; bake without --extract-sun/--keep-sun, or name it with --sun-direction")]
    NoSun {
        /// The file.
        path: PathBuf,
        /// Why no region qualified.
        reason: String,
    },
    /// An option is out of range or contradicts another.
    #[error("invalid option: {0}")]
    Option(String),
    /// Writing an output failed.
    #[error("{path}: cannot write: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A stop was requested (Ctrl-C, SIGTERM, [`crate::interrupt::request`]) before the bake
    /// was committed: nothing was written, the output directory is as it was.
    #[error("interrupted: the bake stopped before its commit; the output directory is unchanged")]
    Interrupted,
    /// Encoding an output failed.
    #[error("{path}: cannot encode: {reason}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
