//! The homotopy in the terrain's roughness (for when the search finds no hitting extremal
//! over the scenario's terrain). The costate equations integrate the terrain's gradient (LTP:
//! its Hessian too), so over rough ground single shooting over a long flight is chaotic and
//! the hitting set is too small to sample. Over the same terrain smoothed at a coarse scale it
//! is wide: solve there (the same GA, seeded by that terrain's value functions, and polish),
//! then halve the smoothing, solving by multiple shooting (`multiple`) from the previous
//! answer's nodes at every step (a failed halving is retried midway between the last σ
//! reached and the failed one), down to the scenario's own terrain. Single shooting from the
//! previous answer's parameters got davos to 341 ft of extra smoothing (the halving from
//! there failed at every σ); multiple shooting gets it to the DEM.

use std::sync::Arc;

use super::multiple;
use super::objective::{feasible, Select};
use super::{plan, Options};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{value, Params, Problem};

/// Steps of the continuation in σ (each a multiple-shooting solve).
const MAX_STEPS: usize = 40;

/// An answer over the scenario's terrain.
pub struct Answer {
    pub params: Params,
    pub outcome: Outcome,
    /// The multiple-shooting nodes, where the parameters' single shot does not fly it.
    pub nodes: Option<multiple::Nodes>,
}

/// What the homotopy reached.
pub struct Smoothed {
    /// The answer over the scenario's terrain, when the homotopy got there.
    pub answer: Option<Answer>,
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
    // Over the coarse terrain the value seeds start in the basin; a smaller search finds the
    // same answer there (davos seeds 1–3: the same J as with population 4096, 4 polished).
    // J's minimum along the hitting set, whatever `--select`: multiple shooting solves for
    // its transversality.
    let small = Options {
        select: Select::Cost,
        polish: opts.polish.min(2),
        screen: opts.screen.min(16),
        population: opts.population.min(1024),
        ..*opts
    };
    let start = plan(&coarse, ev, &small, &seeds, |_| {})?;
    let mut evaluations = start.evaluations;
    if !start.feasible {
        return Ok(Smoothed { answer: None, reached: None, evaluations });
    }
    // Multiple shooting from the coarse answer's flight, down in σ: each step half the last
    // σ reached (0 once below half a cell), a failed one retried midway to it; the nodes of
    // each answer start the next.
    let Some(cut) = multiple::Solution::along(&coarse, &start.params, multiple::CELLS_PER_SEGMENT) else {
        return Ok(Smoothed { answer: None, reached: Some(sigma), evaluations });
    };
    // First solved over the coarse terrain itself, with J's transversality; where J has no
    // stationary point near the coarse answer, with its shares held.
    let Some(mut sol) =
        cut.solve(&coarse, &mut evaluations).or_else(|| cut.holding_shares().solve(&coarse, &mut evaluations))
    else {
        return Ok(Smoothed { answer: None, reached: Some(sigma), evaluations });
    };
    // The step: to q·σ, q = 1/2 at first; a failure retries midway (q → (1 + q)/2) and a
    // success after one undoes one such retry, so the steps settle where the solves converge.
    let mut q = 0.5;
    let mut halved = false;
    let mut tries = 0;
    while sigma > 0.0 && tries < MAX_STEPS && !opts.past_deadline() {
        tries += 1;
        let target = if sigma * q < 0.25 * cell { 0.0 } else { sigma * q };
        match sol.solve(&at(target)?, &mut evaluations) {
            Some(next) => {
                (sol, sigma) = (next, target);
                q = (2.0 * q - 1.0).max(0.5);
            }
            // Stuck: once, the segments cut in two (their growth square-rooted).
            None if 1.0 - q < 0.02 && !halved => match sol.halved(&at(sigma)?) {
                Some(h) => {
                    (sol, halved, q) = (h, true, 0.5);
                }
                None => break,
            },
            None if 1.0 - q < 0.02 => break,
            None => q = 0.5 * (1.0 + q),
        }
    }
    if sigma > 0.0 {
        return Ok(Smoothed { answer: None, reached: Some(sigma), evaluations });
    }
    // Where the parameters' single shot flies the same extremal (smooth enough ground), the
    // answer needs no nodes.
    let single = sol.single_shot(pb);
    let answer = if feasible(pb, &single) {
        Answer { params: sol.params, outcome: single, nodes: None }
    } else {
        Answer { params: sol.params, outcome: sol.outcome, nodes: Some(sol.nodes()) }
    };
    let ok = feasible(pb, &answer.outcome);
    Ok(Smoothed { answer: ok.then_some(answer), reached: Some(0.0), evaluations })
}
