//! The polish (PROBLEM.md §8): from a GA candidate, shoot onto the hitting extremals and
//! minimise the selected cost along them, in f64 on the CPU.
//!
//! For two vehicles the unknowns are (s, ψ1, ψ2) and the misses are two equations, so the
//! hitting extremals form curves in the box; coordinated arrival adds a third equation and
//! leaves points (N vehicles: 2N − 1 unknowns, a hitting set of N − 1 − gaps dimensions). On
//! the hitting set the selected cost (c1 for `--select paper`, J for `--select cost`) is
//! minimised by Newton steps over the coordinates of its tangent space, with a
//! finite-difference Hessian and a trust radius (`newton_step`; the cost and its gradient are
//! argmin's `CostFunction` and `Gradient`). Every cost evaluation first corrects its point back onto the targets
//! (chord steps, Gauss–Newton as the fallback), so every point the descent looks at hits the
//! targets to 1e-8 ft and the cost it sees is the exact c1 or J, not a penalty mixture. The
//! tangent space is re-taken where a step stops, until the point no longer moves.
//!
//! Inequalities (minimum separation, "vehicle 2 no later") are handled by an active set: a
//! violated one becomes one more equation (held a hair inside: 1e-3 ft, 1e-4 s) and the
//! polish goes on over the smaller manifold.
//!
//! At a minimum of J along the hitting curve the Hamiltonian of the vehicle still flying
//! after the first arrival is zero (the transversality condition of the free first arrival
//! time): `Outcome::h_after_first_arrival` is the check.

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Gradient};
use nalgebra::{DMatrix, DVector};

use super::genes::{from_genes, genes, in_box};
use super::objective::{charged_cost, selected_cost, Select};
use super::shoot::{jacobian, residuals, shoot_to, violated, Active, Hit, SHOOT_TOL};
use crate::backend::cpu::{evaluate_f64, evaluate_f64_batch};
use crate::kernel::Outcome;
use crate::problem::{Params, Problem};

/// The polish stops where the slope of the cost along the manifold (per radian) is below
/// this times the cost: ~5e-4 /rad on case 1's J ≈ 48, moving the answer by ~1e-6 rad and
/// its cost by ~1e-10 (the curvature is ~1e3 /rad²); the slope's own noise is ~1e-4.
const GTOL: f64 = 1e-5;
/// Rounds of (chart, one Newton step) the plan allows each polish.
pub const ROUNDS: usize = 40;
/// Evaluations after which a polish takes no further round. Where the cost has no interior
/// minimum along the curve (case 1 at W = 1000: c1 → 20.000 s only as vehicle 1's path
/// straightens, each round gaining ~25 % of the rest) the rounds would otherwise run to
/// `ROUNDS`; 1500 is ~5× what a converging polish takes (case 1 J: ~850).
const EVAL_BUDGET: u64 = 1500;
/// The evaluations of a polish at the scenario's dt from a minimum found at the GA's step
/// ([`Budget::from_minimum`], in place of [`EVAL_BUDGET`]): that minimum moves at dt by the
/// step's RK4 error only. On the paper cases and dted-islands (seed 1, traced) such a polish
/// took ≤ 240 evaluations. Over the held-out LTP crossings the hitting curve at dt is linear
/// only within ~1e-5 rad of a point, so every round there is a cascade of corrections that
/// fail (~800 evaluations); cumberland-crossing spent 1754 evaluations to gain 2e-3 of J's
/// 293.79 (6e-6 relative).
const FROM_MINIMUM_BUDGET: u64 = 400;

/// The evaluations of the polish at the scenario's dt that rescues a minimum lost there
/// ([`Budget::rescue`]), within its round as well: it starts from a hit walked at dt to within
/// the step's error of that minimum (`shoot::walk`). On gabon-crossing `--select paper` (seed
/// 1, traced) its one round reached its best point within 230 evaluations and spent 546 more
/// on trials that did not hit.
const RESCUE_BUDGET: u64 = 200;

/// How far a polish may go: rounds, evaluations after which it takes no further round, and
/// evaluations after which it stops even inside a round.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    pub rounds: usize,
    pub evaluations: u64,
    /// A round on a hitting set of many dimensions (eight vehicles: seven) takes thousands of
    /// evaluations, a round on one of one dimension (two vehicles) well under a hundred where
    /// its corrections work: 4 × `evaluations` but for [`Budget::rescue`].
    pub hard: u64,
}

impl Budget {
    /// `rounds` rounds within [`EVAL_BUDGET`] evaluations.
    pub fn rounds(rounds: usize) -> Budget {
        Budget { rounds, evaluations: EVAL_BUDGET, hard: 4 * EVAL_BUDGET }
    }

    /// [`ROUNDS`] within [`FROM_MINIMUM_BUDGET`]: the polish at the scenario's dt of a point
    /// polished to its minimum at a coarser step.
    pub fn from_minimum() -> Budget {
        Budget { rounds: ROUNDS, evaluations: FROM_MINIMUM_BUDGET, hard: 4 * FROM_MINIMUM_BUDGET }
    }

    /// [`RESCUE_BUDGET`] evaluations, inside a round too: the polish at the scenario's dt from
    /// a hit walked to a minimum lost there.
    pub fn rescue() -> Budget {
        Budget { rounds: ROUNDS, evaluations: RESCUE_BUDGET, hard: RESCUE_BUDGET }
    }
}

/// The chart of the hitting manifold at a point: x(z) = base + basis·z, corrected back onto
/// the manifold by chord steps with the Jacobian taken at base (each one evaluation; the
/// correction lies in the row space of that Jacobian, so z stays the coordinate of x along
/// the tangent space), falling back to full Gauss–Newton when the chord steps stall.
#[derive(Clone)]
struct Chart {
    base: Vec<f64>,
    basis: DMatrix<f64>,
    /// Jᵀ(JJᵀ)⁻¹ at base: the minimum-norm correction of a residual.
    pinv: DMatrix<f64>,
}

impl Chart {
    /// The chart at a point on the manifold, `None` where the manifold is a point there.
    /// `scale` multiplies the basis (a unit of z is then that many radians along it).
    fn at(pb: &Problem, x: &[f64], active: Active, evals: &mut u64) -> Option<Chart> {
        let jac = jacobian(pb, x, active, evals)?;
        let (m, n) = jac.shape();
        if m >= n {
            return None;
        }
        let pinv = jac.transpose() * (&jac * jac.transpose()).try_inverse()?;
        // The null space of J: the eigenvectors of JᵀJ with the n − m smallest eigenvalues.
        let eig = (jac.transpose() * &jac).symmetric_eigen();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let cols: Vec<DVector<f64>> = order[..n - m].iter().map(|&k| eig.eigenvectors.column(k).into_owned()).collect();
        Some(Chart { base: x.to_vec(), basis: DMatrix::from_columns(&cols), pinv })
    }

    fn dims(&self) -> usize {
        self.basis.ncols()
    }

    /// The point of the manifold at chart coordinates z (see [`Chart::hit_many`]).
    fn hit(&self, pb: &Problem, z: &[f64], active: Active, evals: &mut u64) -> Option<Hit> {
        self.hit_many(pb, &[z.to_vec()], active, evals).pop().flatten()
    }

    /// The points of the manifold at chart coordinates zs: x = base + basis·z corrected by
    /// chord steps (the residual times the pseudo-inverse at base) until it hits to
    /// `SHOOT_TOL`, Gauss–Newton (`shoot_to`) from where the chord steps stall; `None` where a
    /// step leaves the box or the shot fails. Each round's evaluations of all points go
    /// together through the f64 batch evaluator (bit for bit the scalar kernel), so a point
    /// ends where it would alone and `evals` grows by the same sum.
    fn hit_many(&self, pb: &Problem, zs: &[Vec<f64>], active: Active, evals: &mut u64) -> Vec<Option<Hit>> {
        let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut xs: Vec<Vec<f64>> = zs
            .iter()
            .map(|z| {
                let dz = &self.basis * DVector::from_column_slice(z);
                self.base.iter().zip(dz.iter()).map(|(b, d)| b + d).collect()
            })
            .collect();
        let mut last = vec![f64::INFINITY; zs.len()];
        let mut out: Vec<Option<Option<Hit>>> = vec![None; zs.len()];
        // Points whose chord steps stalled: Gauss–Newton from where they stopped.
        let mut fallback = vec![false; zs.len()];
        for _ in 0..12 {
            let mut flying = Vec::new();
            for k in 0..zs.len() {
                if out[k].is_none() && !fallback[k] {
                    if in_box(&xs[k]) {
                        flying.push(k);
                    } else {
                        out[k] = Some(None);
                    }
                }
            }
            if flying.is_empty() {
                break;
            }
            let params: Vec<Params> = flying.iter().map(|&k| from_genes(&xs[k])).collect();
            *evals += params.len() as u64;
            for (&k, o) in flying.iter().zip(evaluate_f64_batch(pb, &params)) {
                let Some(r) = residuals(pb, &o, active) else {
                    fallback[k] = true;
                    continue;
                };
                let n = norm(&r);
                if n < SHOOT_TOL {
                    out[k] = Some(Some(Hit { x: xs[k].clone(), outcome: o }));
                } else if n > 0.5 * last[k] {
                    fallback[k] = true;
                } else {
                    last[k] = n;
                    let dx = &self.pinv * DVector::from_vec(r);
                    xs[k].iter_mut().zip(dx.iter()).for_each(|(a, d)| *a -= d);
                }
            }
        }
        out.into_iter()
            .zip(xs)
            .map(|(done, x)| match done {
                Some(h) => h,
                None => shoot_to(pb, &x, active, 8, evals),
            })
            .collect()
    }
}

/// The selected cost over the coordinates z of a chart of the hitting manifold. Inactive
/// inequalities a trial point breaks are charged quadratically, so the line search backs off
/// them; the outer loop then makes them active. The best point seen is kept, so a line
/// search that ends in an error (no descent left: the gradient is noise) loses nothing.
struct OnManifold<'a> {
    pb: &'a Problem,
    select: Select,
    active: Active,
    chart: Chart,
    evals: &'a Cell<u64>,
    /// The evaluations this round may take ([`Budget::hard`] less those already spent).
    limit: u64,
    best: &'a RefCell<Option<(f64, Hit)>>,
    /// Set where a gradient found neither side of some step on the manifold.
    no_slope: &'a Cell<bool>,
}

/// Cost of a trial that left the manifold or the box: the line search treats it as a wall.
const WALL: f64 = 1e12;

impl CostFunction for OnManifold<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, z: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        if self.evals.get() > self.limit {
            // Ends the round (an error is taken as "no further descent"); the best point seen
            // is kept.
            return Err(argmin::core::Error::msg("the polish's evaluation budget is spent"));
        }
        let mut evals = 0;
        let hit = self.chart.hit(self.pb, z, self.active, &mut evals);
        self.evals.set(self.evals.get() + evals);
        let Some(hit) = hit else { return Ok(WALL) };
        let f = charged_cost(self.pb, &hit.outcome, self.select);
        let mut best = self.best.borrow_mut();
        if best.as_ref().is_none_or(|(b, _)| f < *b) {
            *best = Some((f, hit));
        }
        Ok(f)
    }
}

impl OnManifold<'_> {
    /// [`CostFunction::cost`] at several points, shot back onto the manifold together
    /// ([`Chart::hit_many`]); the best point is updated in the points' order, as calls one by
    /// one would. The budget is checked once, before the batch.
    fn costs(&self, zs: &[Vec<f64>]) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        if self.evals.get() > self.limit {
            return Err(argmin::core::Error::msg("the polish's evaluation budget is spent"));
        }
        let mut evals = 0;
        let hits = self.chart.hit_many(self.pb, zs, self.active, &mut evals);
        self.evals.set(self.evals.get() + evals);
        let mut best = self.best.borrow_mut();
        Ok(hits
            .into_iter()
            .map(|hit| {
                let Some(hit) = hit else { return WALL };
                let f = charged_cost(self.pb, &hit.outcome, self.select);
                if best.as_ref().is_none_or(|(b, _)| f < *b) {
                    *best = Some((f, hit));
                }
                f
            })
            .collect())
    }
}

impl Gradient for OnManifold<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, z: &Vec<f64>) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        // Central differences, h = 1e-6 of a chart unit (~1e-8 rad): the corrected points
        // hit the targets to 1e-8 ft, so the cost carries ~1e-10 of noise, 1e-4 in the slope.
        let h = 1e-6;
        let mut g = vec![0.0; z.len()];
        let mut points = Vec::with_capacity(2 * z.len());
        for k in 0..z.len() {
            let (mut a, mut b) = (z.clone(), z.clone());
            a[k] += h;
            b[k] -= h;
            points.push(a);
            points.push(b);
        }
        let f = self.costs(&points)?;
        for k in 0..z.len() {
            let (fa, fb) = (f[2 * k], f[2 * k + 1]);
            // Where the manifold ends within h (a shot fails), one-sided; both: no slope,
            // which stops the polish there.
            g[k] = match (fa < WALL, fb < WALL) {
                (true, true) => (fa - fb) / (2.0 * h),
                (true, false) => (fa - self.cost(z)?) / h,
                (false, true) => (self.cost(z)? - fb) / h,
                (false, false) => {
                    self.no_slope.set(true);
                    0.0
                }
            };
        }
        Ok(g)
    }
}

/// Step of the finite-difference Hessian on a chart (gene units, ~radians): the cost's noise
/// (~1e-10) over its square is 1e-4, against curvatures of 1e1–1e3 per rad².
const HESSIAN_STEP: f64 = 1e-3;
/// The Newton step's trust radius on a chart (gene units): its start, and its bounds. The
/// hitting sets of several aircraft hold long, nearly flat valleys (crossing-four: curvature
/// ~1 per rad², slopes ~0.4 per rad, and the minimum tenths of a radian away).
const NEWTON_RADIUS: f64 = 0.1;
const NEWTON_RADIUS_MAX: f64 = 1.0;
const NEWTON_RADIUS_MIN: f64 = 1e-4;

/// One Newton step on a chart, with a backtracking line search; the best point it evaluates
/// is kept in `problem.best`. The gradient `g` is the central difference of [`Gradient`]
/// (h = 1e-6) and the Hessian the central second differences of the cost at
/// [`HESSIAN_STEP`] (2 d² evaluations of the cost). Where the Hessian is not positive definite
/// its eigenvalues are taken by magnitude, floored at 1e-6 of the largest, so the step still
/// descends. Why not argmin's nonlinear conjugate gradient (PR+, More–Thuente), which this
/// polish used before: on the hitting curve of two aircraft these steps reach the same J
/// (case 1: 48.350343465 either way) in half the time (case 1 `--select cost`, population
/// 4096, staged polish: screen and polish 0.93 s with CG, 0.45 s with these steps); on the
/// hitting set of four aircraft (three
/// dimensions) its restarted cycles, one per chart, crept along the valley and spent the
/// evaluation budget at J 33.642 with H after the arrivals 0.20–0.27 (crossing-four, seed 1);
/// these steps reach J 33.51–33.57 with H 0.01–0.09 (10 seeds). On crossing-eight (seven
/// dimensions) neither wins: seed 1 on lavapipe 36.10 against conjugate gradient's 36.36, on
/// the CPU 34.60 against 34.52, seed 2 on the CPU 34.75 against 34.68, in about the same
/// time (2 d² cost evaluations per Hessian, fewer charts). H is not 0 there: J's
/// optimum sits where an arrival meets the last one, a kink of J (see the README, "N
/// vehicles").
fn newton_step(problem: &OnManifold<'_>, f0: f64, g: &[f64], radius: &mut f64) {
    let d = problem.chart.dims();
    let f = |z: &[f64]| problem.cost(&z.to_vec()).ok().filter(|v| *v < WALL);
    let h = HESSIAN_STEP;
    let mut hess = DMatrix::<f64>::zeros(d, d);
    let at = |pairs: &[(usize, f64)]| {
        let mut z = vec![0.0; d];
        for &(k, v) in pairs {
            z[k] += v;
        }
        z
    };
    // Every point of the stencil in one batch, in the order k, then l < k.
    let corners = [(h, h), (h, -h), (-h, h), (-h, -h)];
    let mut points = Vec::with_capacity(2 * d * d);
    for k in 0..d {
        points.push(at(&[(k, h)]));
        points.push(at(&[(k, -h)]));
        for l in 0..k {
            points.extend(corners.iter().map(|&(a, b)| at(&[(k, a), (l, b)])));
        }
    }
    let gv = DVector::from_column_slice(g);
    // Without a Hessian (a stencil point that does not shoot back onto the manifold, or a
    // curvature of zero), a steepest-descent step to the trust radius.
    let descent = || -gv.clone() * (*radius / gv.norm().max(1e-300));
    let mut newton = || -> Option<DVector<f64>> {
        let values = problem.costs(&points).ok()?;
        if values.iter().any(|v| !(*v < WALL)) {
            return None;
        }
        let mut next = values.into_iter();
        for k in 0..d {
            let (p, m) = (next.next()?, next.next()?);
            hess[(k, k)] = (p - 2.0 * f0 + m) / (h * h);
            for l in 0..k {
                let v: Vec<f64> = next.by_ref().take(4).collect();
                let x = (v[0] - v[1] - v[2] + v[3]) / (4.0 * h * h);
                hess[(k, l)] = x;
                hess[(l, k)] = x;
            }
        }
        let eig = hess.clone().symmetric_eigen();
        let top = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !(top > 0.0) {
            return None;
        }
        let q = &eig.eigenvectors;
        let qg = q.transpose() * &gv;
        let scaled = DVector::from_iterator(d, (0..d).map(|k| -qg[k] / eig.eigenvalues[k].abs().max(1e-6 * top)));
        Some(q * scaled)
    };
    let mut step = match newton() {
        Some(s) => s,
        None => descent(),
    };
    let norm = step.norm();
    let capped = norm > *radius * (1.0 + 1e-12);
    if capped {
        step *= *radius / norm;
    }
    let slope = gv.dot(&step);
    let mut alpha = 1.0;
    for _ in 0..8 {
        let z: Vec<f64> = step.iter().map(|v| alpha * v).collect();
        if let Some(c) = f(&z) {
            if c <= f0 + 1e-4 * alpha * slope {
                // A trust radius carried over the charts: a capped full step that gained at
                // least half its linear prediction doubles it, a backtrack halves it. (Setting
                // it to the length taken instead sent the held-out three-vehicle crossing to
                // another minimum, c1 0.26 % higher.)
                if alpha == 1.0 && capped && f0 - c >= 0.5 * -slope {
                    *radius = (*radius * 2.0).min(NEWTON_RADIUS_MAX);
                } else if alpha < 1.0 {
                    *radius = (*radius * 0.5).max(NEWTON_RADIUS_MIN);
                }
                return;
            }
        }
        alpha *= 0.5;
    }
    // No trial descended: the next round starts below the shortest one tried, instead of
    // repeating the same failed trials (over the held-out LTP crossings at dt each is a
    // Gauss–Newton fallback of ~70 evaluations that does not hit).
    *radius = (alpha * step.norm()).max(NEWTON_RADIUS_MIN);
}

/// What the polish found.
#[derive(Clone, Debug)]
pub struct Polished {
    pub params: Params,
    pub outcome: Outcome,
    pub evaluations: u64,
    /// Where single shooting could not polish: the start's shot failed, or the last round
    /// found no slope, neither side of its gradient's step shooting back onto the manifold
    /// (over rough ground a miss's sensitivity reaches 1e8 ft per radian, so nothing
    /// 1e-6 along the chart is within reach of its chord steps). The point is not a minimum
    /// there, only where this polish stopped.
    pub stuck: bool,
}

/// Shoots a candidate onto the hitting manifold and minimises the selected cost along it
/// (see the module comment), within `budget` (rounds, each a chart and one Newton step, and
/// evaluations). A `deadline` ends it between rounds with the best point so far.
pub fn polish(
    pb: &Problem,
    p: &Params,
    select: Select,
    budget: Budget,
    deadline: Option<std::time::Instant>,
) -> Polished {
    let mut evals = 0u64;
    let mut active = Active::default();
    let unpolished = |evals| Polished { params: *p, outcome: evaluate_f64(pb, p), evaluations: evals + 1, stuck: true };
    let Some(mut at) = shoot_to(pb, &genes(p), active, 30, &mut evals) else { return unpolished(evals) };
    let mut radius = NEWTON_RADIUS;
    let mut stuck = false;
    for _round in 0..budget.rounds {
        if evals > budget.evaluations || deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            break;
        }
        // A broken inequality becomes an equation; shoot onto the smaller manifold.
        if let Some(more) = violated(pb, &at.outcome, active) {
            match shoot_to(pb, &at.x, more, 30, &mut evals) {
                Some(h) => (at, active) = (h, more),
                None => break,
            }
            continue;
        }
        let Some(chart) = Chart::at(pb, &at.x, active, &mut evals) else { break };
        let limit = budget.hard.saturating_sub(evals);
        let counted = Cell::new(0);
        let best = RefCell::new(None);
        let f0 = selected_cost(&at.outcome, select);
        let no_slope = Cell::new(false);
        let problem =
            OnManifold { pb, select, active, chart, evals: &counted, limit, best: &best, no_slope: &no_slope };
        let g = problem.gradient(&vec![0.0; problem.chart.dims()]).unwrap_or_default();
        let slope = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        // Stationary along the manifold (to the noise of the central differences): done.
        if !(slope > GTOL * f0.abs().max(1.0)) {
            evals += counted.get();
            stuck = no_slope.get();
            break;
        }
        newton_step(&problem, f0, &g, &mut radius);
        drop(problem);
        evals += counted.get();
        let Some((f, next)) = best.into_inner() else { break };
        if !(f < f0) {
            break;
        }
        let moved = next.x.iter().zip(&at.x).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        at = next;
        if moved < 1e-9 || f0 - f < 1e-12 * f0.abs().max(1.0) {
            break;
        }
    }
    // A last check: an inequality broken by the final step.
    if let Some(more) = violated(pb, &at.outcome, active) {
        if let Some(h) = shoot_to(pb, &at.x, more, 30, &mut evals) {
            at = h;
        }
    }
    Polished { params: from_genes(&at.x), outcome: at.outcome, evaluations: evals, stuck }
}
