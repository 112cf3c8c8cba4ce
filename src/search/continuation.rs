//! Continuation in the repulsion weight W, for when the search finds no hitting extremal at
//! the scenario's W.

use super::objective::feasible;
use super::polish::{polish, Budget, ROUNDS};
use super::shoot::shoot;
use super::{plan, Options};
use crate::backend::cpu::evaluate_f64;
use crate::backend::Evaluator;
use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{Params, Problem};

/// The repulsion weight continuation starts from.
pub const W_START: f64 = 1000.0;

/// Continuation in the repulsion weight, for when the GA finds no hitting extremal at the
/// scenario's W. Forward in time the costates turn each vehicle toward the other
/// (λ̇ᵢ = +2W(xᵢ − xⱼ)/d⁴ rotates the heading −λᵢ toward j), so at a strong W the hitting set
/// is exponentially small in the initial values and no sampling finds it. At a weak W it is
/// wide: solve there (the same GA and polish), then raise W geometrically, shooting onto the
/// targets from the previous answer at every step (the step grows after a success, halves
/// after a failure), and polish at the scenario's W. The answer where it is feasible, and the
/// evaluations spent either way.
pub fn continue_in_w(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
) -> Result<(Option<(Params, Outcome)>, u64)> {
    let w_final = pb.scenario.cost.w;
    if pb.scenario.vehicles.len() < 2 || w_final <= W_START {
        return Ok((None, 0));
    }
    let at_w = |w: f64| pb.with_w(w);
    let weak = at_w(W_START);
    let start = plan(&weak, ev, &Options { polish: opts.polish.min(4), ..*opts }, seeds, |_| {})?;
    let mut evaluations = start.evaluations;
    if !start.feasible {
        return Ok((None, evaluations));
    }
    let (mut p, mut lw) = (start.params, W_START.ln());
    let target = w_final.ln();
    let mut step = (target - lw) / 16.0;
    while lw < target {
        if step < 1e-4 {
            return Ok((None, evaluations));
        }
        let nw = (lw + step).min(target);
        let q = at_w(nw.exp());
        let (p2, e) = shoot(&q, &p, 20);
        evaluations += e;
        if feasible(&q, &evaluate_f64(&q, &p2)) {
            (p, lw) = (p2, nw);
            step *= 1.5;
        } else {
            step *= 0.5;
        }
    }
    let r = polish(pb, &p, opts.select, Budget::rounds(ROUNDS), opts.deadline);
    let ok = feasible(pb, &r.outcome);
    Ok((ok.then_some((r.params, r.outcome)), evaluations + r.evaluations))
}
