//! noe (nap-of-the-earth): coordinated terrain-following, terrain-masking flight planning for
//! several constant-speed aircraft by indirect shooting (Twigg, Calise, Johnson, AIAA
//! 2005-7098), with the contract in `shared/PROBLEM.md`.
//!
//! Data path: [`scenario`] → [`terrain`] → [`params`] (population) → [`dynamics`] +
//! [`extremal`] (the kernel) → outputs.

pub mod cpu;
pub mod dem;
pub mod dynamics;
pub mod error;
pub mod evaluator;
pub mod extremal;
pub mod geo;
pub mod gpu;
pub mod lanes;
pub mod optimize;
pub mod params;
pub mod polish;
pub mod population;
pub mod problem;
pub mod real;
pub mod render;
pub mod report;
pub mod scenario;
pub mod terrain;

pub use error::{Error, Result};
