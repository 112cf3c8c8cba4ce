//! noe (nap-of-the-earth): coordinated terrain-following, terrain-masking flight planning for
//! several constant-speed aircraft by indirect shooting (Twigg, Calise, Johnson, AIAA
//! 2005-7098), with the contract in `shared/PROBLEM.md`.
//!
//! The data path, one folder a stage, each importing only from the stages before it:
//! [`scenario`] → [`terrain`] → [`problem`] → [`kernel`] → [`backend`] → [`search`] →
//! [`output`]. [`constants`] (shared with the WGSL kernels), [`real`], [`geo`] and [`error`]
//! serve them all.

pub mod backend;
pub mod constants;
pub mod error;
pub mod files;
pub mod geo;
pub mod kernel;
pub mod output;
pub mod problem;
pub mod real;
pub mod scenario;
pub mod search;
pub mod terrain;

pub use error::{Error, Result};
