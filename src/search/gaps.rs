//! The continuation in the arrival gaps' seconds: where no plan met a scenario's
//! `arrival_gaps`, the plan with only the orders they imply (`Problem::gaps_as_orders`) is
//! followed as its gaps move from its own arrival differences to the asked seconds. With
//! gaps the hitting set has N − 1 − (gaps) dimensions (two aircraft and one gap: isolated
//! points), which the GA and the screen miss where the asked gap is far from the natural
//! one (two aircraft to one target over the Cumberland tile, alone 95.66 and 95.18 s, 7.4 s
//! apart without the gap, 2 s asked). The plan with the orders is a root of the gap rows at
//! its own seconds, so each step is a multiple-shooting solve (`multiple`, the gaps as rows
//! in place of the transversality rows of their pairs' earlier vehicles) from the last
//! answer's nodes.

use super::multiple::{Solution, CELLS_PER_SEGMENT};
use super::objective::feasible;
use super::roughness::Answer;
use super::Plan;
use crate::problem::Problem;

/// Solves of the continuation, failed ones included.
const MAX_STEPS: usize = 48;
/// The shortest step, as a fraction of the way from the plan's own gaps to the asked ones.
const SHORTEST_STEP: f64 = 1.0 / 64.0;

/// What the continuation reached.
pub struct Met {
    /// The answer over the scenario with its gaps, where the continuation got there.
    pub answer: Option<Answer>,
    /// The ordered plan's own gaps (seconds, one per scenario gap).
    pub from: Vec<f64>,
    /// How far it got, 0 (the ordered plan) to 1 (the asked gaps).
    pub reached: f64,
    pub evaluations: u64,
    /// Why it did not start, where it did not.
    pub not_started: Option<String>,
}

/// From `ordered` (a feasible plan of `pb` with its gaps as orders) to `pb`'s gaps, stopping
/// at the deadline.
pub fn continue_in_gaps(pb: &Problem, ordered: &Plan, deadline: Option<std::time::Instant>) -> Met {
    let gaps = &pb.scenario.requirements.gaps;
    let o = &ordered.outcome;
    let from: Vec<f64> = gaps.iter().map(|g| o.arrival[g.then] - o.arrival[g.first]).collect();
    let asked: Vec<f64> = gaps.iter().map(|g| g.seconds).collect();
    let mut met = Met { answer: None, from: from.clone(), reached: 0.0, evaluations: 0, not_started: None };
    // A gap of the other sign would reorder two arrivals through equal arrival times (at one
    // target, a collision); the orders make that rare (an order held within its margin).
    if from.iter().zip(&asked).any(|(f, a)| f * a < 0.0) {
        met.not_started = Some("the plan with the gaps' orders arrives in another order".into());
        return met;
    }
    let at = |lam: f64| {
        if lam == 1.0 {
            return pb.clone();
        }
        let seconds: Vec<f64> = from.iter().zip(&asked).map(|(f, a)| f + lam * (a - f)).collect();
        pb.with_gap_seconds(&seconds)
    };
    let start = at(0.0);
    let layout = match &ordered.nodes {
        Some(nodes) => Some(nodes.solution(&start, &ordered.params)),
        None => Solution::along(&start, &ordered.params, CELLS_PER_SEGMENT),
    };
    let Some(mut sol) = layout.and_then(|l| l.solve(&start, &mut met.evaluations)) else {
        met.not_started = Some("the plan with the gaps' orders did not solve with their rows".into());
        return met;
    };
    let past = || deadline.is_some_and(|d| std::time::Instant::now() >= d);
    // The step doubles after a solve and halves after a failure, as in σ (`roughness`).
    let (mut lam, mut step, mut tries) = (0.0f64, 1.0f64, 0);
    while lam < 1.0 && tries < MAX_STEPS && !past() {
        tries += 1;
        let next = (lam + step).min(1.0);
        match sol.solve(&at(next), &mut met.evaluations) {
            Some(s) => {
                (sol, lam) = (s, next);
                step *= 2.0;
            }
            None if step > SHORTEST_STEP => step *= 0.5,
            None => break,
        }
    }
    met.reached = lam;
    if lam < 1.0 {
        return met;
    }
    let answer = Answer::of(pb, sol);
    met.answer = feasible(pb, &answer.outcome).then_some(answer);
    met
}
