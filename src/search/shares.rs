//! J's descent along the hitting set by multiple shooting, the shares moved and every point a
//! solve with them held (`multiple`). Where Newton on the transversality rows does not
//! converge from a solution with held shares (J's stationary point along the hitting set lies
//! beyond its basin, or there is none: the minimum is where two arrivals meet or where the
//! curve folds), the held solves still follow the hitting set. Over the held-out two-vehicle
//! N00E011 crossing the roughness homotopy's answer kept its coarsest start's share 0.386
//! down to the DEM, where J fell steadily as the share fell (the Hamiltonian after the first
//! arrival 0.17–0.27 all the way), while the single-shooting polish there stalls within
//! 1e-5 rad of each point (`polish::FROM_MINIMUM_BUDGET`).
//!
//! So the shares walk down J's finite-difference gradient, a predictor–corrector
//! continuation: the difference solves give the hitting set's tangent too (how headings and
//! nodes move per unit of share), each step starts from the point it predicts and corrects
//! it by a held solve; where a step finds J rising again (a minimum bracketed), the
//! transversality Newton finishes from the lowest point, and where it does not, the solve with
//! the two arrivals nearest in time meeting (J's minimum on the kink there: on the held-out
//! three-vehicle N00E011 crossing at K 0.4 the descent stopped 1.2 s short of it).
//!
//! The cost descended is `--select`'s: the roughness homotopy descends J (it follows J's
//! minimum), the plan descends c1 too, where its single-shooting polish sticks
//! (`polish::Polished::stuck`) and from the homotopy's answer for `paper`. c1 has no
//! transversality row, so its descent ends at the lowest point or at the meeting.

use std::time::Instant;

use super::genes::{genes, in_box};
use super::multiple::{Effort, Solution};
use super::objective::{feasible, selected_cost, Select};
use crate::kernel::State;
use crate::problem::Problem;

/// Held solves a descent may spend (gradients, steps and failed trials together).
const MAX_SOLVES: usize = 24;
/// The share step of the finite-difference gradient: J changes by ~3 per unit of share where
/// the descent is needed, and a solve's residual (1e-9) moves it by far less.
const GRADIENT_STEP: f64 = 1e-3;
/// The first step along the descent direction, and the range a step stays in (shares). At
/// the smallest, a step gains ~3e-3 of J (~3e-5 relative), far below the 0.1 % the seeds
/// must agree to.
const FIRST_STEP: f64 = 0.01;
const LARGEST_STEP: f64 = 0.16;
const SMALLEST_STEP: f64 = 1e-3;

/// How a held solution's unknowns move per unit of one share along the hitting set.
struct Tangent {
    psi: Vec<f64>,
    nodes: Vec<State<f64>>,
}

/// `from` with its first shares moved by `shift` and its headings and nodes along the
/// tangent of each share as far (none given: held where they are): the start of a held solve.
fn predicted(from: &Solution, tangents: &[Tangent], shift: &[f64]) -> Solution {
    let mut s = from.clone();
    for (k, &d) in shift.iter().enumerate() {
        s.params.shares[k] += d;
    }
    for (t, d) in tangents.iter().zip(shift) {
        for (p, dp) in s.params.psi.iter_mut().zip(&t.psi) {
            *p += d * dp;
        }
        for (y, dy) in s.nodes.iter_mut().zip(&t.nodes) {
            for (v, dv) in y.iter_mut().zip(dy) {
                *v += d * dv;
            }
        }
    }
    s
}

/// A held solve from `start`: its cost and the solution; `None` off the open simplex, where
/// the solve fails or where the solution is infeasible.
fn held(pb: &Problem, start: Solution, select: Select, evals: &mut u64) -> Option<(f64, Solution)> {
    if !in_box(&genes(&start.params)) {
        return None;
    }
    let solved = start.solve_with(pb, evals, Effort::STEP)?;
    feasible(pb, &solved.outcome).then(|| (selected_cost(&solved.outcome, select), solved))
}

/// The cost's one-sided finite-difference gradient in the first n − 1 shares at `at` (the
/// cost there `j`) and the tangent along each (the side of +GRADIENT_STEP, else of −); `None`
/// where neither side solves for some share.
fn gradient(
    pb: &Problem,
    at: &Solution,
    j: f64,
    select: Select,
    solves: &mut usize,
    evals: &mut u64,
) -> Option<(Vec<f64>, Vec<Tangent>)> {
    let n = pb.scenario.vehicles.len();
    let mut g = Vec::with_capacity(n - 1);
    let mut tangents = Vec::with_capacity(n - 1);
    for k in 0..n - 1 {
        let mut side = None;
        for d in [GRADIENT_STEP, -GRADIENT_STEP] {
            let mut shift = vec![0.0; n - 1];
            shift[k] = d;
            *solves += 1;
            if let Some((c, s)) = held(pb, predicted(at, &[], &shift), select, evals) {
                side = Some((d, c, s));
                break;
            }
        }
        let (d, c, s) = side?;
        g.push((c - j) / d);
        tangents.push(Tangent {
            psi: s.params.psi.iter().zip(&at.params.psi).map(|(a, b)| (a - b) / d).collect(),
            nodes: s.nodes.iter().zip(&at.nodes).map(|(a, b)| std::array::from_fn(|i| (a[i] - b[i]) / d)).collect(),
        });
    }
    Some((g, tangents))
}

/// `select`'s cost descended along the hitting set from `sol` (feasible, shares held or free)
/// over `pb`: the lowest feasible solution reached, for `cost` with free shares where the
/// transversality Newton converges from it, else with the two arrivals nearest in time
/// meeting where that solves lower ([`meeting`]); `sol` itself where nothing is lower. Past
/// `deadline` (`--time-limit`) it takes no further solve and answers with the lowest point so
/// far.
pub fn descend(pb: &Problem, sol: &Solution, select: Select, deadline: Option<Instant>, evals: &mut u64) -> Solution {
    let cost = |s: &Solution| selected_cost(&s.outcome, select);
    let past = || deadline.is_some_and(|d| Instant::now() >= d);
    let n = pb.scenario.vehicles.len();
    // With arrival gaps every solve takes the shares as unknowns (`multiple`: each gap's row
    // takes one's freedom), so there are no held shares to descend in, nor a pair to meet.
    if n < 2 || !feasible(pb, &sol.outcome) || !pb.scenario.requirements.gaps.is_empty() {
        return sol.clone();
    }
    let j0 = cost(sol);
    // A held solution keeps its Jacobian for the chord steps of the first solve.
    let mut at = if sol.free_shares { sol.with_free_shares(false) } else { sol.clone() };
    let mut j = j0;
    let mut step = FIRST_STEP;
    let mut solves = 0;
    // Whether a step solved but J fell by less than its slope's tenth: a minimum lies near.
    let mut bracketed = false;
    'descent: while solves + n - 1 < MAX_SOLVES && !past() {
        let Some((g, tangents)) = gradient(pb, &at, j, select, &mut solves, evals) else { break };
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0) {
            break;
        }
        // A step along −g from the point reached, predicted along the tangents: taken where
        // J falls by a tenth of what the slope predicts (the next step then twice as long,
        // from a fresh gradient), else halved.
        while solves < MAX_SOLVES && step >= SMALLEST_STEP && !past() {
            let shift: Vec<f64> = g.iter().map(|d| -step * d / norm).collect();
            solves += 1;
            match held(pb, predicted(&at, &tangents, &shift), select, evals) {
                Some((c, next)) if j - c > 0.1 * step * norm => {
                    (at, j) = (next, c);
                    step = (2.0 * step).min(LARGEST_STEP);
                    continue 'descent;
                }
                Some(_) => bracketed = true,
                None => {}
            }
            step *= 0.5;
        }
        break;
    }
    // The transversality Newton from the lowest point, where J rose again beyond it.
    let free = (bracketed && select == Select::Cost && !past())
        .then(|| at.with_free_shares(true).solve_with(pb, evals, Effort::FROM_GUESS))
        .flatten()
        .filter(|f| feasible(pb, &f.outcome) && cost(f) <= j);
    // Else the two arrivals nearest in time made one (J's minimum where two arrivals meet is
    // a kink, no stationary point), where that solves lower.
    let lowest = free.or_else(|| {
        (!past()).then(|| meeting(pb, &at, evals)).flatten().filter(|m| feasible(pb, &m.outcome) && cost(m) < j)
    });
    match lowest {
        Some(f) => f,
        None if j < j0 => at,
        None => sol.clone(),
    }
}

/// `at` solved with the two vehicles whose arrivals are nearest in time arriving together
/// (`Solution::arriving_together`); `None` where that does not converge.
fn meeting(pb: &Problem, at: &Solution, evals: &mut u64) -> Option<Solution> {
    let n = pb.scenario.vehicles.len();
    let arrival = &at.outcome.arrival;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| arrival[a].total_cmp(&arrival[b]));
    let pair =
        order.windows(2).min_by(|a, b| (arrival[a[1]] - arrival[a[0]]).total_cmp(&(arrival[b[1]] - arrival[b[0]])))?;
    at.arriving_together([pair[0], pair[1]]).solve_with(pb, evals, Effort::FROM_GUESS)
}
