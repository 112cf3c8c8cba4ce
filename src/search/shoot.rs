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

/// Screening of a GA candidate: shot onto the hitting manifold (at whatever dt `pb` has),
/// its genes there and the selected cost with the inequalities charged. `None` when the shot
/// fails.
pub fn screen(pb: &Problem, x: &[f64], select: Select) -> (Option<(f64, Vec<f64>)>, u64) {
    let mut evals = 0;
    let hit = shoot_to(pb, x, Active::default(), 20, &mut evals);
    (hit.map(|h| (charged_cost(pb, &h.outcome, select), h.x)), evals)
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
        let (m, nx) = (r.len(), x.len());
        let jjt = &jac * jac.transpose();
        let w = jjt.try_inverse()? * DVector::from_vec(r.clone());
        let dx = -(jac.transpose() * w);
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..12 {
            let cand: Vec<f64> = (0..nx).map(|k| x[k] + step * dx[k]).collect();
            if let Some((rc, oc)) = eval(&cand, evals) {
                if norm(&rc) < norm(&r) {
                    (x, r, o) = (cand, rc, oc);
                    improved = true;
                    break;
                }
            }
            step *= 0.5;
        }
        debug_assert_eq!(r.len(), m);
        if !improved {
            break;
        }
    }
    (norm(&r) < SHOOT_TOL).then_some(Hit { x, outcome: o })
}

/// Jacobian (rows: residuals) by central differences; 1e-6 balances truncation (h²) against
/// f64 noise of the integration. Its 2n points are integrated together through the f64 lane
/// kernel (the scalar kernel's outcomes bit for bit, several at once); `evals` counts them.
pub fn jacobian(pb: &Problem, x: &[f64], active: Active, evals: &mut u64) -> Option<DMatrix<f64>> {
    let h = 1e-6;
    let mut points = Vec::with_capacity(2 * x.len());
    for k in 0..x.len() {
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[k] += h;
        b[k] -= h;
        points.push(a);
        points.push(b);
    }
    if !points.iter().all(|p| in_box(p)) {
        return None;
    }
    let params: Vec<Params> = points.iter().map(|p| from_genes(p)).collect();
    *evals += params.len() as u64;
    let outs = evaluate_f64_batch(pb, &params);
    let mut cols = Vec::with_capacity(x.len());
    for pair in outs.chunks_exact(2) {
        let (ra, rb) = (residuals(pb, &pair[0], active)?, residuals(pb, &pair[1], active)?);
        cols.push(DVector::from_iterator(ra.len(), ra.iter().zip(&rb).map(|(p, q)| (p - q) / (2.0 * h))));
    }
    Some(DMatrix::from_columns(&cols))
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
