//! What people and tools read: `result.json`, trajectories as CSV and GeoJSON, the plan's
//! plot ([`report`]) and terrain renderings ([`render`]).

pub mod paths;
pub mod plot;
pub mod render;
pub mod report;
