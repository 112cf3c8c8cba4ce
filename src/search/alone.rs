//! A vehicle's alone path (its reference: `alone_arrival_s`, `alone_c1`): multiple shooting
//! from its value function's descent path (`descent::alone`) and the one-vehicle search
//! (`plan`: the heading scan, the screen, the polish); the answer is the cheaper of those
//! that arrive. The scan finds every route a single shot can fly; the descent path is the
//! grid's optimum, which a single shot cannot follow along a valley or over a rough DEM
//! (cumberland-crossing's vehicle 1: 186.5 by the scan, 155.4 from the descent path, T(start)
//! 155.1). The search's roughness homotopy runs only where the descent path does not solve.

use super::{descent, feasible, plan, Options, Plan};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::value::ValueField;
use crate::problem::Problem;

/// Vehicle `i` of `pb` alone: its one-vehicle problem and plan. `field` is its value function
/// (`None`: the search alone, as `--no-value-seeds` asks).
pub fn alone_path(
    pb: &Problem,
    i: usize,
    field: Option<&ValueField>,
    ev: &mut Evaluator,
    opts: &Options,
) -> Result<(Problem, Plan)> {
    let single = pb.alone(i)?;
    let v = &pb.scenario.vehicles[i];
    let seed: Vec<Vec<f64>> =
        field.and_then(|f| f.heading(&pb.terrain, pb.model, v.start)).map(|psi| vec![psi]).into_iter().collect();
    let mut evals = 0;
    let by_descent = field
        .filter(|_| !opts.past_deadline())
        .and_then(|f| descent::alone(&single, f, &mut evals))
        .filter(|ms| feasible(&single, &ms.outcome));
    let inner = Options { homotopy: opts.homotopy && by_descent.is_none(), ..*opts };
    let mut r = plan(&single, ev, &inner, &seed, |_| {})?;
    r.evaluations += evals;
    if let Some(ms) = by_descent.filter(|ms| !r.feasible || ms.outcome.c1 < r.outcome.c1) {
        // Where the single shot of its heading flies the same path (smooth ground), the
        // answer needs no nodes.
        let shot = ms.single_shot(&single);
        let same = feasible(&single, &shot) && (shot.c1 / ms.outcome.c1 - 1.0).abs() < 1e-6;
        r.nodes = (!same).then(|| ms.nodes());
        (r.params, r.outcome) = (ms.params, if same { shot } else { ms.outcome });
        r.feasible = true;
        r.smoothing_reached = None;
    }
    Ok((single, r))
}
