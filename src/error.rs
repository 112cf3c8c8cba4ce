//! The library's error type: every message carries the offending value and what to do about
//! it. The binary prints it as `noe: error: <message>` and exits with 1 (2 for usage errors,
//! which clap reports; 3 when a plan finds no feasible solution).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An input that cannot be read. (The OS error is part of the message, not a source, so
    /// that a chain printer does not print it twice.)
    #[error("{path}: cannot read: {err}")]
    Read { path: PathBuf, err: std::io::Error },
    /// An output that cannot be written.
    #[error("{path}: cannot write: {err}")]
    Write { path: PathBuf, err: std::io::Error },
    /// An input file that is not what it should be (not a regular file, too large, not text).
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Scenario { path: PathBuf, message: String },
    #[error("{path}: key `{key}` = {value}: {expected}")]
    OutOfRange { path: PathBuf, key: String, value: String, expected: String },
    #[error("{path}, line {line}: {message}")]
    Params { path: PathBuf, line: usize, message: String },
    #[error("parameter {name} = {value}: {expected}")]
    BadParameter { name: String, value: f64, expected: String },
    /// A request that would need more memory than noe allows itself.
    #[error("{what} needs about {need} of memory, more than the {limit} noe allows itself: {fix}")]
    Memory { what: String, need: String, limit: String, fix: String },
    #[error("terrain: {0}")]
    Terrain(String),
    #[error("{what} is not supported: {fix}")]
    Unsupported { what: String, fix: String },
    #[error("GPU: {0}")]
    Gpu(String),
}

pub type Result<T> = std::result::Result<T, Error>;
