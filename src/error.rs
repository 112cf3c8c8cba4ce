//! The library's error type: every message carries the offending value and what to do about it.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Scenario { path: PathBuf, message: String },
    #[error("{path}: key `{key}` = {value}: {expected}")]
    OutOfRange { path: PathBuf, key: String, value: String, expected: String },
    #[error("{path}, line {line}: {message}")]
    Params { path: PathBuf, line: usize, message: String },
    #[error("parameter {name} = {value}: {expected}")]
    BadParameter { name: &'static str, value: f64, expected: String },
    #[error("terrain: {0}")]
    Terrain(String),
    #[error("{what} is not supported: {fix}")]
    Unsupported { what: String, fix: String },
    #[error("GPU: {0}")]
    Gpu(String),
}

pub type Result<T> = std::result::Result<T, Error>;
