//! Shooting onto the hitting extremals (PROBLEM.md §8): the equations a hitting extremal
//! meets (signed misses, the coordinated-arrival gap, active inequalities), Gauss–Newton on
//! them, and the screen that ranks GA candidates by the selected cost once they hit.

use nalgebra::{DMatrix, DVector};

use super::genes::{from_genes, genes, in_box};
use super::objective::{charged_cost, lateness, separation_shortfall, Select};
use crate::backend::cpu::{evaluate_f64, evaluate_f64_batch};
use crate::kernel::{Outcome, Status};
use crate::problem::{Params, Problem};

/// Shooting stops when the residual norm (ft) is below this: far below the 1 ft a miss may
/// have, and small enough that the cost's central differences along the curve (h = 1e-6)
/// see no noise from it.
pub const SHOOT_TOL: f64 = 1e-8;
/// An active separation constraint is held this far inside (scenario length units).
const SEPARATION_MARGIN: f64 = 1e-3;
/// How far (scenario length units) a miss may exceed twice its cross-track distance before
/// the arrival is taken as no closest approach (`residuals`): far below a required miss.
pub(crate) const NOT_A_CLOSEST_APPROACH: f64 = 1e-3;
/// An active ordering constraint is held this far inside (seconds).
const ORDER_MARGIN: f64 = 1e-4;

/// Screening of GA candidates: each shot onto the hitting manifold (at whatever dt `pb`
/// has; all in lockstep, [`shoot_all`]), its genes there and the selected cost with the
/// inequalities charged (`None` where the shot fails), with its evaluations, in the order
/// given.
pub fn screen_all(pb: &Problem, xs: &[Vec<f64>], select: Select) -> Vec<(Option<(f64, Vec<f64>)>, u64)> {
    shoot_all(pb, xs, Active::default(), 20)
        .into_iter()
        .map(|(hit, evals)| (hit.map(|h| (charged_cost(pb, &h.outcome, select), h.x)), evals))
        .collect()
}

/// The inequalities held as equations: the separation, and the arrival orders by their
/// index in the scenario's list (a bit each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Active {
    pub separation: bool,
    pub orders: u32,
}

/// The equations of the hitting extremals: signed misses (ft), the coordinated-arrival gaps
/// and the active inequalities, all in length units (times × the later vehicle's speed).
/// `None` for a flight that did not end well, and for one with an arrival that is no closest
/// approach: the signed miss is the cross-track distance, which is ± the miss where the
/// range has a smooth minimum (r ⟂ v); where the range turns at a kink instead (a vehicle
/// with a tiny costate whipping round a second after its start), the cross-track distance
/// can be 0 at a miss of miles, a false hit.
pub fn residuals(pb: &Problem, o: &Outcome, active: Active) -> Option<Vec<f64>> {
    if o.status != Status::Ok {
        return None;
    }
    if (0..o.n).any(|i| o.miss[i] > 2.0 * o.cross_track[i].abs() + NOT_A_CLOSEST_APPROACH) {
        return None;
    }
    let rq = &pb.scenario.requirements;
    let speed = |i: usize| pb.scenario.vehicles[i].speed;
    let mut r: Vec<f64> = o.cross_track[..o.n].to_vec();
    if o.n > 1 {
        for g in &rq.gaps {
            r.push((o.arrival[g.then] - o.arrival[g.first] - g.seconds) * speed(g.then));
        }
        if active.separation {
            r.push(o.min_separation - (rq.min_separation + SEPARATION_MARGIN));
        }
        for (k, ord) in rq.orders.iter().enumerate() {
            if active.orders & (1 << k) != 0 {
                r.push((o.arrival[ord.early] - o.arrival[ord.late] + ORDER_MARGIN) * speed(ord.early));
            }
        }
    }
    r.iter().all(|v| v.is_finite()).then_some(r)
}

/// An inequality the outcome breaks that is not yet active.
pub fn violated(pb: &Problem, o: &Outcome, active: Active) -> Option<Active> {
    if !active.separation && separation_shortfall(pb, o) > 0.0 {
        return Some(Active { separation: true, ..active });
    }
    for (k, late) in lateness(pb, o).enumerate() {
        if active.orders & (1 << k) == 0 && late > 0.0 {
            return Some(Active { orders: active.orders | (1 << k), ..active });
        }
    }
    None
}

/// A point on the hitting manifold.
#[derive(Clone)]
pub struct Hit {
    pub x: Vec<f64>,
    pub outcome: Outcome,
}

/// Gauss–Newton on the residuals: minimum-norm steps (dx = −Jᵀ(JJᵀ)⁻¹r, Jacobian by central
/// differences) with backtracking. From a GA candidate in the right basin this lands on the
/// hitting manifold in a few steps. `None` when it does not get below `SHOOT_TOL`.
pub fn shoot_to(pb: &Problem, x0: &[f64], active: Active, iters: usize, evals: &mut u64) -> Option<Hit> {
    let eval = |x: &[f64], evals: &mut u64| -> Option<(Vec<f64>, Outcome)> {
        if !in_box(x) {
            return None;
        }
        *evals += 1;
        let o = evaluate_f64(pb, &from_genes(x));
        residuals(pb, &o, active).map(|r| (r, o))
    };
    let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut x = x0.to_vec();
    let (mut r, mut o) = eval(&x, evals)?;
    for _ in 0..iters {
        if norm(&r) < SHOOT_TOL {
            break;
        }
        let jac = jacobian(pb, &x, active, evals)?;
        let m = r.len();
        let dx = gauss_newton_step(&jac, &r)?;
        let mut improved = false;
        for group in TRIAL_GROUPS {
            // The group's steps inside the box, flown together; the longest that lowers the
            // residual is taken, as trying them one by one would.
            let trials: Vec<Vec<f64>> = group.map(|k| trial_step(&x, &dx, k)).filter(|c| in_box(c)).collect();
            if trials.is_empty() {
                continue;
            }
            let params: Vec<Params> = trials.iter().map(|c| from_genes(c)).collect();
            let flown = trials.into_iter().zip(evaluate_f64_batch(pb, &params)).enumerate();
            let better = flown
                .filter_map(|(j, (c, o))| residuals(pb, &o, active).map(|rc| (j, c, rc, o)))
                .find(|(_, _, rc, _)| norm(rc) < norm(&r));
            // The trials the one-by-one search flies (see TRIAL_GROUPS).
            *evals += better.as_ref().map_or(params.len(), |b| b.0 + 1) as u64;
            if let Some((_, c, rc, oc)) = better {
                (x, r, o) = (c, rc, oc);
                improved = true;
                break;
            }
        }
        debug_assert_eq!(r.len(), m);
        if !improved {
            break;
        }
    }
    (norm(&r) < SHOOT_TOL).then_some(Hit { x, outcome: o })
}

/// From a hit towards `to` (genes) in `steps` equal steps, each a shot ([`shoot_to`]) from the
/// last hit moved one step on: a continuation along the hitting manifold towards a point
/// whose own shot fails (a minimum found at a coarser step, lost at dt). The last hit: `from`
/// where the first step fails.
pub fn walk(pb: &Problem, from: Hit, to: &[f64], steps: usize, active: Active, evals: &mut u64) -> Hit {
    let step: Vec<f64> = to.iter().zip(&from.x).map(|(a, b)| (a - b) / steps.max(1) as f64).collect();
    let mut at = from;
    for _ in 0..steps {
        let x: Vec<f64> = at.x.iter().zip(&step).map(|(a, d)| a + d).collect();
        match shoot_to(pb, &x, active, 30, evals) {
            Some(h) => at = h,
            None => break,
        }
    }
    at
}

/// The line search's trial steps, 2^-h of the Gauss–Newton step for h < 12 (halvings), in
/// groups flown together: the longest step of a group that lowers the residual is taken, as
/// trying the steps one by one would take it, so the hits are those of the one-by-one search.
/// So are the evaluations counted (the polish's budgets count them): the shorter steps of a
/// group flown beside the one taken count only as candidate-steps.
/// Over rough ground most trials fail (the three-vehicle N00E011 crossing's screen: of 1335
/// line searches, 1103 went past the full step and 132 through all twelve), and one by one
/// each halving is a wave of a few flights through mostly empty lane blocks; in groups there
/// are four waves at most, a few more flights each (README, "The screen's line search").
const TRIAL_GROUPS: [std::ops::Range<i32>; 4] = [0..1, 1..4, 4..8, 8..12];

/// The trial point x + 2^-h·dx (the halvings of [`TRIAL_GROUPS`]; a power of two, exact).
fn trial_step(x: &[f64], dx: &DVector<f64>, h: i32) -> Vec<f64> {
    let step = 0.5f64.powi(h);
    x.iter().zip(dx.iter()).map(|(a, d)| a + step * d).collect()
}

/// A shot of [`shoot_all`] under way.
struct Shot {
    x: Vec<f64>,
    r: Vec<f64>,
    o: Outcome,
    evals: u64,
    /// Gauss–Newton iterations begun.
    iterations: usize,
    /// The step's direction while its line search runs.
    dx: Option<DVector<f64>>,
    /// Ended: `Some(hit or not)`.
    ended: Option<bool>,
}

/// [`shoot_to`] from many starts in lockstep: each iteration's Jacobian points of every shot
/// still going, then each round of their line searches (a group of [`TRIAL_GROUPS`]), are
/// one batch through the f64 lane kernel, in parallel and in full blocks (one shot's six
/// points fill a third of a block). Each shot takes exactly the steps [`shoot_to`] takes
/// alone, with the same arithmetic in the same order and outcomes the scalar kernel's bit
/// for bit, so the hits and the evaluation counts are the same; with its evaluations, per
/// start.
pub fn shoot_all(pb: &Problem, x0s: &[Vec<f64>], active: Active, iters: usize) -> Vec<(Option<Hit>, u64)> {
    let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
    // Flies points (genes) together: their outcomes in order.
    let fly = |points: &[Vec<f64>]| -> Vec<Outcome> {
        let params: Vec<Params> = points.iter().map(|x| from_genes(x)).collect();
        evaluate_f64_batch(pb, &params)
    };
    // The starts (`eval` of shoot_to: outside the box no evaluation, no shot).
    let inside: Vec<usize> = (0..x0s.len()).filter(|&k| in_box(&x0s[k])).collect();
    let mut shots: Vec<Option<Shot>> = (0..x0s.len()).map(|_| None).collect();
    let mut evals0 = vec![0u64; x0s.len()];
    let starts: Vec<Vec<f64>> = inside.iter().map(|&k| x0s[k].clone()).collect();
    for ((&k, x), o) in inside.iter().zip(&starts).zip(fly(&starts)) {
        evals0[k] = 1;
        if let Some(r) = residuals(pb, &o, active) {
            shots[k] = Some(Shot { x: x.clone(), r, o, evals: 1, iterations: 0, dx: None, ended: None });
        }
    }
    loop {
        // Iterations: shots at their tolerance or out of iterations end; the others take
        // their Jacobians together.
        let mut going: Vec<usize> = Vec::new();
        for (k, s) in shots.iter_mut().enumerate() {
            let Some(s) = s.as_mut().filter(|s| s.ended.is_none()) else { continue };
            if s.iterations == iters || norm(&s.r) < SHOOT_TOL {
                s.ended = Some(norm(&s.r) < SHOOT_TOL);
            } else {
                s.iterations += 1;
                going.push(k);
            }
        }
        if going.is_empty() {
            break;
        }
        let mut points: Vec<Vec<f64>> = Vec::new();
        let mut jac_of: Vec<usize> = Vec::new();
        for &k in &going {
            let s = shots[k].as_mut().expect("a shot going");
            match jacobian_points(&s.x) {
                Some(mine) => {
                    s.evals += mine.len() as u64;
                    jac_of.push(k);
                    points.extend(mine);
                }
                None => s.ended = Some(false),
            }
        }
        let outs = fly(&points);
        let mut at = 0;
        for &k in &jac_of {
            let s = shots[k].as_mut().expect("a shot going");
            let m = 2 * s.x.len();
            s.dx = jacobian_of(pb, &outs[at..at + m], active).and_then(|jac| gauss_newton_step(&jac, &s.r));
            at += m;
            if s.dx.is_none() {
                s.ended = Some(false);
            }
        }
        // The line searches, a round per group of trial steps.
        for group in TRIAL_GROUPS {
            let (mut who, mut trial) = (Vec::new(), Vec::new());
            for &k in &jac_of {
                let s = shots[k].as_ref().expect("a shot going");
                if let Some(dx) = s.dx.as_ref().filter(|_| s.ended.is_none()) {
                    for cand in group.clone().map(|h| trial_step(&s.x, dx, h)).filter(|c| in_box(c)) {
                        who.push(k);
                        trial.push(cand);
                    }
                }
            }
            let outs = fly(&trial);
            for ((k, cand), oc) in who.into_iter().zip(trial).zip(outs) {
                let s = shots[k].as_mut().expect("a shot going");
                // A longer step of the group lowered the residual already.
                if s.dx.is_none() {
                    continue;
                }
                s.evals += 1;
                if let Some(rc) = residuals(pb, &oc, active) {
                    if norm(&rc) < norm(&s.r) {
                        (s.x, s.r, s.o, s.dx) = (cand, rc, oc, None);
                    }
                }
            }
        }
        // A line search that found no better point ends its shot (a miss).
        for &k in &jac_of {
            let s = shots[k].as_mut().expect("a shot going");
            if s.ended.is_none() && s.dx.take().is_some() {
                s.ended = Some(norm(&s.r) < SHOOT_TOL);
            }
        }
    }
    shots
        .into_iter()
        .zip(evals0)
        .map(|(s, e0)| match s {
            Some(s) => {
                let hit = s.ended == Some(true);
                (hit.then_some(Hit { x: s.x, outcome: s.o }), s.evals)
            }
            None => (None, e0),
        })
        .collect()
}

/// The central-difference step of [`jacobian`]: 1e-6 balances truncation (h²) against f64
/// noise of the integration.
const JACOBIAN_STEP: f64 = 1e-6;

/// Jacobian (rows: residuals) by central differences ([`JACOBIAN_STEP`]). Its 2n points are
/// integrated together through the f64 lane kernel (the scalar kernel's outcomes bit for
/// bit, several at once); `evals` counts them.
pub fn jacobian(pb: &Problem, x: &[f64], active: Active, evals: &mut u64) -> Option<DMatrix<f64>> {
    let points = jacobian_points(x)?;
    let params: Vec<Params> = points.iter().map(|p| from_genes(p)).collect();
    *evals += params.len() as u64;
    jacobian_of(pb, &evaluate_f64_batch(pb, &params), active)
}

/// The points [`jacobian`] flies about x (each gene + and − the step, in turn); `None` where
/// one leaves the box.
fn jacobian_points(x: &[f64]) -> Option<Vec<Vec<f64>>> {
    let mut points = Vec::with_capacity(2 * x.len());
    for k in 0..x.len() {
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[k] += JACOBIAN_STEP;
        b[k] -= JACOBIAN_STEP;
        points.push(a);
        points.push(b);
    }
    points.iter().all(|p| in_box(p)).then_some(points)
}

/// The Jacobian from the outcomes at [`jacobian_points`]; `None` where a residual is not
/// defined there.
fn jacobian_of(pb: &Problem, outs: &[Outcome], active: Active) -> Option<DMatrix<f64>> {
    let mut cols = Vec::with_capacity(outs.len() / 2);
    for pair in outs.chunks_exact(2) {
        let (ra, rb) = (residuals(pb, &pair[0], active)?, residuals(pb, &pair[1], active)?);
        cols.push(DVector::from_iterator(ra.len(), ra.iter().zip(&rb).map(|(p, q)| (p - q) / (2.0 * JACOBIAN_STEP))));
    }
    Some(DMatrix::from_columns(&cols))
}

/// The minimum-norm Gauss–Newton step dx = −Jᵀ(JJᵀ)⁻¹r; `None` where JJᵀ is singular.
fn gauss_newton_step(jac: &DMatrix<f64>, r: &[f64]) -> Option<DVector<f64>> {
    let w = (jac * jac.transpose()).try_inverse()? * DVector::from_vec(r.to_vec());
    Some(-(jac.transpose() * w))
}

/// Shoots a candidate onto the targets (and the coordinated-arrival gap); returns it
/// unchanged when shooting does not converge.
pub fn shoot(pb: &Problem, p: &Params, iters: usize) -> (Params, u64) {
    let mut evals = 0;
    match shoot_to(pb, &genes(p), Active::default(), iters, &mut evals) {
        Some(hit) => (from_genes(&hit.x), evals),
        None => (*p, evals),
    }
}
