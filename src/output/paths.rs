//! The sampled paths every output draws or writes: a candidate's trajectory traced in f64,
//! and a path of one vehicle, coordinated or alone.

use crate::kernel::{initial_state, integrate, Dynamics, Trace, TracePoint};
use crate::problem::{Params, Problem};

/// A sampled path: (vehicle, points), coordinated or alone.
pub struct Path2 {
    pub vehicle: usize,
    pub alone: bool,
    pub arrival: f64,
    pub points: Vec<TracePoint>,
}

/// Samples a plan's answer in f64: through its multiple-shooting nodes where it has them
/// (rough ground, `search::multiple`), else the single shot of its parameters.
pub fn trace_plan(pb: &Problem, plan: &crate::search::Plan, every: u64) -> Vec<TracePoint> {
    match &plan.nodes {
        Some(nodes) => nodes.trace(pb, &plan.params, every),
        None => trace(pb, &plan.params, every),
    }
}

/// Samples a candidate's trajectory in f64 (every `every` steps, and every arrival).
pub fn trace(pb: &Problem, p: &Params, every: u64) -> Vec<TracePoint> {
    let mut tr = Trace::new(every);
    integrate(&Dynamics::<f64>::of(pb), initial_state::<f64>(&pb.geom, p, pb.form), &pb.settings, &mut tr);
    tr.points
}
