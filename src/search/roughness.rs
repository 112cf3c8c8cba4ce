//! The homotopy in the terrain's roughness (for when the search finds no hitting extremal
//! over the scenario's terrain). The costate equations integrate the terrain's gradient (LTP:
//! its Hessian too), so over rough ground single shooting over a long flight is chaotic and
//! the hitting set is too small to sample. Over the same terrain smoothed at a coarse scale it
//! is wide: solve there (the same GA, seeded by that terrain's value functions, and polish),
//! then halve the smoothing, shooting onto the targets from the previous answer at every step
//! (a failed halving is retried at the geometric mean of the last σ reached and the failed
//! one), down to the scenario's own terrain.

use std::sync::Arc;

use super::objective::feasible;
use super::polish::{polish, ROUNDS};
use super::shoot::shoot;
use super::{plan, Options};
use crate::backend::cpu::evaluate_f64;
use crate::backend::Evaluator;
use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{value, Params, Problem};

/// What the homotopy reached.
pub struct Smoothed {
    /// The answer over the scenario's terrain, when the homotopy got there.
    pub answer: Option<(Params, Outcome)>,
    /// The finest extra smoothing σ (scenario units, on top of the scenario's `smoothing`)
    /// at which a feasible hitting extremal was followed; 0 is the scenario's terrain.
    /// `None` when even the coarsest did not solve.
    pub reached: Option<f64>,
    pub evaluations: u64,
}

/// The coarsest σ: a twentieth of the longest straight route, at least four grid cells.
pub fn coarsest(pb: &Problem) -> f64 {
    let longest = pb
        .scenario
        .vehicles
        .iter()
        .map(|v| ((v.target[0] - v.start[0]).powi(2) + (v.target[1] - v.start[1]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    (longest / 20.0).max(4.0 * pb.terrain.dx.max(pb.terrain.dy))
}

/// Runs the homotopy from [`coarsest`] down to the scenario's terrain.
pub fn continue_in_roughness(pb: &Problem, ev: &mut Evaluator, opts: &Options) -> Result<Smoothed> {
    let cell = pb.terrain.dx.min(pb.terrain.dy);
    let at = |sigma: f64| -> Result<Problem> {
        if sigma == 0.0 {
            return Ok(pb.clone());
        }
        Ok(pb.with_terrain(Arc::new(pb.terrain.smoothed(sigma)?)))
    };
    let mut sigma = coarsest(pb);
    let coarse = at(sigma)?;
    let seeds: Vec<Vec<f64>> = value::decoupled_genes(&coarse, &value::fields(&coarse)).into_iter().collect();
    let start = plan(&coarse, ev, &Options { polish: opts.polish.min(4), ..*opts }, &seeds, |_| {})?;
    let mut evaluations = start.evaluations;
    if !start.feasible {
        return Ok(Smoothed { answer: None, reached: None, evaluations });
    }
    let mut p = start.params;
    let mut failed: Option<f64> = None;
    let mut tries = 0;
    while sigma > 0.0 && tries < 40 {
        tries += 1;
        if opts.past_deadline() {
            break;
        }
        // Next: half the last σ reached (0 once below half a cell), or midway (geometric) to a
        // σ that failed; two failures in a row at nearly the same σ end the homotopy.
        let next = match failed {
            Some(f) if f > 0.0 => (sigma * f).sqrt(),
            Some(_) => 0.5 * cell,
            None if sigma / 2.0 < 0.5 * cell => 0.0,
            None => sigma / 2.0,
        };
        if failed.is_some_and(|f| (sigma - f).abs() < 0.05 * sigma) {
            break;
        }
        let q = at(next)?;
        let (p2, e) = shoot(&q, &p, 20);
        evaluations += e;
        if feasible(&q, &evaluate_f64(&q, &p2)) {
            (p, sigma, failed) = (p2, next, None);
        } else {
            failed = Some(next);
        }
    }
    if sigma > 0.0 {
        return Ok(Smoothed { answer: None, reached: Some(sigma), evaluations });
    }
    let r = polish(pb, &p, opts.select, ROUNDS, opts.deadline);
    evaluations += r.evaluations;
    let ok = feasible(pb, &r.outcome);
    Ok(Smoothed { answer: ok.then_some((r.params, r.outcome)), reached: Some(0.0), evaluations })
}
