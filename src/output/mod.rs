//! What people and tools read: `result.json`, trajectories as CSV and GeoJSON, the plan's
//! plot ([`report`]) and terrain renderings ([`render`]); and a result.json read back to fly
//! its answer again ([`replay`]).

pub mod paths;
pub mod plot;
pub mod render;
pub mod replay;
pub mod report;
