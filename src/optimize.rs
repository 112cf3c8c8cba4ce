//! The optimizer (PROBLEM.md §6, §8): a genetic algorithm over the compact box (s, ψ1, ψ2),
//! each generation one batch on the chosen evaluator, then the best distinct candidates
//! polished in f64 on the CPU by nonlinear conjugate gradient (argmin: Polak–Ribière with a
//! More–Thuente line search satisfying the strong Wolfe conditions), gradients by central
//! differences. The answer is chosen among the polished candidates as `--select` says.

use std::f64::consts::PI;

use argmin::core::{CostFunction, Executor, Gradient};
use argmin::solver::conjugategradient::beta::PolakRibiere;
use argmin::solver::conjugategradient::NonlinearConjugateGradient;
use argmin::solver::linesearch::MoreThuenteLineSearch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::evaluator::Evaluator;
use crate::extremal::{integrate, Outcome, Status};
use crate::params::Params;
use crate::problem::Problem;

/// How the answer is chosen among feasible hitting extremals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Select {
    /// As the paper (§8): lowest c1 = ∫(1−K) + K Σ f̂ dt.
    Paper,
    /// Lowest J = c1 + c2, the optimum of the optimal-control problem.
    Cost,
}

#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub seed: u64,
    pub population: usize,
    pub generations: usize,
    pub select: Select,
    /// Distinct candidates polished.
    pub polish: usize,
    /// The GA integrates with a step this many times the scenario's dt (1: the same). The GA
    /// only ranks candidates: a coarser RK4 step moves arrival times and misses far less
    /// than the differences it ranks (4 × dt: ~1e-2 s and ~1 ft, from the fourth-order
    /// error of the dt-halving checks, ≤ 1e-4 s at dt), and the shooting and the polish
    /// then run at the scenario's dt.
    pub ga_coarsen: u32,
}

/// Where the work stands, for a progress bar.
pub enum Progress {
    Generation(usize, usize, f64),
    Polish(usize, usize),
}

/// The answer and how it was found.
#[derive(Clone, Debug)]
pub struct Plan {
    pub params: Params,
    pub outcome: Outcome,
    pub feasible: bool,
    pub evaluations: u64,
    /// Best shooting cost after each generation.
    pub history: Vec<f64>,
}

/// The smooth objective the GA ranks by and CG polishes: squared misses (ft²), the shortfall
/// of separation, coordinated-arrival and ordering terms, plus the selected cost. Outcomes
/// that did not arrive get a large constant plus their misses, so the GA still sees a slope.
pub fn objective(pb: &Problem, o: &Outcome, select: Select) -> f64 {
    let rq = &pb.scenario.requirements;
    let n = o.n;
    let misses: f64 = o.miss[..n].iter().sum();
    if o.status != Status::Ok {
        return 1e6 + misses;
    }
    let mut f: f64 = o.miss[..n].iter().map(|m| m * m).sum();
    if n > 1 {
        let short = (rq.min_separation - o.min_separation).max(0.0);
        f += 100.0 * short * short;
        if let Some(gap) = rq.arrival_gap {
            let g = o.arrival[1] - o.arrival[0] - gap;
            f += 1e4 * g * g;
        }
        if rq.second_no_later {
            let late = (o.arrival[1] - o.arrival[0]).max(0.0);
            f += 1e4 * late * late;
        }
    }
    f + match select {
        Select::Paper => o.c1,
        Select::Cost => o.c1 + o.c2,
    }
}

/// Whether an outcome meets the scenario's requirements (§8).
pub fn feasible(pb: &Problem, o: &Outcome) -> bool {
    let rq = &pb.scenario.requirements;
    let n = o.n;
    o.status == Status::Ok
        && o.miss[..n].iter().all(|&m| m <= rq.miss)
        && (n < 2 || o.min_separation >= rq.min_separation)
        && rq.arrival_gap.is_none_or(|g| (o.arrival[1] - o.arrival[0] - g).abs() <= 0.02)
        && (!rq.second_no_later || o.arrival[1] <= o.arrival[0])
}

fn genes(p: &Params) -> Vec<f64> {
    if p.n == 1 {
        vec![p.psi[0]]
    } else {
        vec![p.s(), p.psi[0], p.psi[1]]
    }
}

fn from_genes(g: &[f64]) -> Params {
    if g.len() == 1 {
        Params::alone(wrap(g[0]))
    } else {
        Params::pair(g[0].clamp(1e-4, 1.0 - 1e-4), wrap(g[1]), wrap(g[2]))
    }
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Distance in the box, angles on the circle, s scaled to the angles' range.
fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(k, (x, y))| {
            let d = if a.len() > 1 && k == 0 { (x - y) * 2.0 * PI } else { wrap(x - y) };
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

/// One candidate in f64 on the CPU.
pub fn evaluate_f64(pb: &Problem, p: &Params) -> Outcome {
    integrate(&pb.dynamics::<f64>(), pb.geom.initial_state::<f64>(p, pb.form), &pb.settings, &mut ())
}

struct Polish<'a> {
    pb: &'a Problem,
    select: Select,
}

impl CostFunction for Polish<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        if x.len() > 1 && !(x[0] > 0.0 && x[0] < 1.0) {
            return Ok(1e12);
        }
        Ok(objective(self.pb, &evaluate_f64(self.pb, &from_genes(x)), self.select))
    }
}

impl Gradient for Polish<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Vec<f64>) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        // Central differences: the objective is smooth in the parameters while the event
        // sequence stays the same; 1e-6 balances truncation (h²) against f64 noise.
        let h = 1e-6;
        let mut g = vec![0.0; x.len()];
        for k in 0..x.len() {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[k] += h;
            b[k] -= h;
            g[k] = (self.cost(&a)? - self.cost(&b)?) / (2.0 * h);
        }
        Ok(g)
    }
}

/// Polishes one candidate; returns it unchanged when CG cannot improve it.
pub fn polish(pb: &Problem, p: &Params, select: Select, iters: u64) -> (Params, u64) {
    let problem = Polish { pb, select };
    let x0 = genes(p);
    let f0 = problem.cost(&x0).unwrap_or(f64::INFINITY);
    let solver = NonlinearConjugateGradient::new(MoreThuenteLineSearch::new(), PolakRibiere::new()).restart_iters(10);
    let run = Executor::new(Polish { pb, select }, solver).configure(|s| s.param(x0.clone()).max_iters(iters)).run();
    match run {
        Ok(r) => {
            let state = r.state();
            let evals = state.counts.values().sum::<u64>();
            match &state.best_param {
                Some(best) if state.best_cost < f0 => (from_genes(best), evals),
                _ => (*p, evals),
            }
        }
        Err(_) => (*p, 0),
    }
}

/// Shooting: Gauss–Newton steps (minimum-norm, with backtracking) on the signed misses of
/// the vehicles, the residuals that are zero on the hitting extremals. From a GA candidate
/// in the right basin this lands on the hitting manifold in a few steps, where CG then
/// moves along it; CG alone on the squared misses crawls in the stiff valleys of strong
/// repulsion.
pub fn shoot(pb: &Problem, p: &Params, iters: usize) -> (Params, u64) {
    let resid = |x: &[f64]| -> Option<Vec<f64>> {
        if x.len() > 1 && !(x[0] > 0.0 && x[0] < 1.0) {
            return None;
        }
        let o = evaluate_f64(pb, &from_genes(x));
        if o.status != Status::Ok {
            return None;
        }
        let mut r: Vec<f64> = o.cross_track[..o.n].to_vec();
        if let (Some(gap), true) = (pb.scenario.requirements.arrival_gap, o.n > 1) {
            // Coordinated arrival as a third residual, in length units (gap error × speed).
            r.push((o.arrival[1] - o.arrival[0] - gap) * pb.scenario.vehicles[1].speed);
        }
        r.iter().all(|v| v.is_finite()).then_some(r)
    };
    let mut x = genes(p);
    let mut evals = 1u64;
    let Some(mut r) = resid(&x) else { return (*p, evals) };
    let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
    for _ in 0..iters {
        if norm(&r) < 1e-6 {
            break;
        }
        // Jacobian by central differences.
        let (m, nx) = (r.len(), x.len());
        let h = 1e-6;
        let mut jac = vec![vec![0.0; nx]; m];
        let mut ok = true;
        for k in 0..nx {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[k] += h;
            b[k] -= h;
            evals += 2;
            match (resid(&a), resid(&b)) {
                (Some(ra), Some(rb)) => {
                    for i in 0..m {
                        jac[i][k] = (ra[i] - rb[i]) / (2.0 * h);
                    }
                }
                _ => ok = false,
            }
        }
        if !ok {
            break;
        }
        // Minimum-norm step: dx = −Jᵀ (J Jᵀ)⁻¹ r.
        let jjt = nalgebra::DMatrix::from_fn(m, m, |i, j| (0..nx).map(|k| jac[i][k] * jac[j][k]).sum::<f64>());
        let Some(inv) = jjt.try_inverse() else { break };
        let rv = nalgebra::DVector::from_vec(r.clone());
        let w = inv * rv;
        let dx: Vec<f64> = (0..nx).map(|k| -(0..m).map(|i| jac[i][k] * w[i]).sum::<f64>()).collect();
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..12 {
            let cand: Vec<f64> = x.iter().zip(&dx).map(|(a, d)| a + step * d).collect();
            evals += 1;
            if let Some(rc) = resid(&cand) {
                if norm(&rc) < norm(&r) {
                    x = cand;
                    r = rc;
                    improved = true;
                    break;
                }
            }
            step *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (from_genes(&x), evals)
}

/// Runs the GA and the polish; deterministic for a seed on a backend.
pub fn plan(pb: &Problem, ev: &mut Evaluator, opts: &Options, mut progress: impl FnMut(Progress)) -> Result<Plan> {
    let n = pb.scenario.vehicles.len();
    let dims = if n == 1 { 1 } else { 3 };
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let size = opts.population.max(8);
    let mut pop: Vec<Vec<f64>> = (0..size)
        .map(|_| {
            if dims == 1 {
                vec![rng.gen_range(-PI..PI)]
            } else {
                vec![rng.gen_range(0.01..0.99), rng.gen_range(-PI..PI), rng.gen_range(-PI..PI)]
            }
        })
        .collect();
    let mut evaluations = 0u64;
    let mut history = Vec::new();
    let mut scored: Vec<(f64, Vec<f64>)> = Vec::new();
    let elite = (size / 50).max(2);
    let mut coarse = pb.clone();
    coarse.settings.dt = pb.settings.dt * opts.ga_coarsen.max(1) as f64;
    for gen in 0..opts.generations.max(1) {
        let params: Vec<Params> = pop.iter().map(|g| from_genes(g)).collect();
        let outs = ev.evaluate(&coarse, &params)?;
        evaluations += params.len() as u64;
        scored = pop.iter().cloned().zip(&outs).map(|(g, o)| (objective(&coarse, o, opts.select), g)).collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        history.push(scored[0].0);
        progress(Progress::Generation(gen + 1, opts.generations, scored[0].0));
        if gen + 1 == opts.generations {
            break;
        }
        // Next generation: elites, then tournament selection, blend crossover, mutation
        // with a step that shrinks as the generations go.
        let frac = gen as f64 / opts.generations.max(2) as f64;
        let sig_s = 0.08 * (1.0 - frac) + 0.005;
        let sig_a = 0.4 * (1.0 - frac) + 0.01;
        let mut next: Vec<Vec<f64>> = scored[..elite].iter().map(|(_, g)| g.clone()).collect();
        let pick = |rng: &mut ChaCha8Rng| -> usize {
            let a = rng.gen_range(0..size);
            let b = rng.gen_range(0..size);
            let c = rng.gen_range(0..size);
            a.min(b).min(c)
        };
        while next.len() < size {
            let (pa, pb_) = (&scored[pick(&mut rng)].1, &scored[pick(&mut rng)].1);
            let mut child = pa.clone();
            for k in 0..dims {
                let d = if dims > 1 && k == 0 { pb_[k] - pa[k] } else { wrap(pb_[k] - pa[k]) };
                let u: f64 = rng.gen_range(-0.3..1.3);
                child[k] = pa[k] + u * d;
                if rng.gen_bool(0.25) {
                    let sig = if dims > 1 && k == 0 { sig_s } else { sig_a };
                    let z: f64 = rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0);
                    child[k] += sig * z;
                }
            }
            if dims > 1 {
                child[0] = child[0].clamp(0.001, 0.999);
            }
            for k in (if dims > 1 { 1 } else { 0 })..dims {
                child[k] = wrap(child[k]);
            }
            next.push(child);
        }
        pop = next;
    }
    // The best distinct candidates (niches), polished in f64.
    let mut seeds: Vec<Vec<f64>> = Vec::new();
    for (_, g) in &scored {
        if seeds.iter().all(|s| distance(s, g) > 0.05) {
            seeds.push(g.clone());
            if seeds.len() == opts.polish.max(1) {
                break;
            }
        }
    }
    // Each seed is shot and polished independently, in parallel; the results are taken in
    // seed order, so the answer does not depend on the thread count.
    progress(Progress::Polish(0, seeds.len()));
    let polished: Vec<(Params, Outcome, u64)> = {
        use rayon::prelude::*;
        seeds
            .par_iter()
            .map(|g| {
                let (p, e1) = shoot(pb, &from_genes(g), 20);
                let (p, e2) = polish(pb, &p, opts.select, 60);
                (p, evaluate_f64(pb, &p), e1 + e2)
            })
            .collect()
    };
    progress(Progress::Polish(seeds.len(), seeds.len()));
    let mut best: Option<(f64, Params, Outcome)> = None;
    for (p, o, e) in polished {
        evaluations += e;
        let score = objective(pb, &o, opts.select) + if feasible(pb, &o) { 0.0 } else { 1e9 };
        if best.as_ref().is_none_or(|b| score < b.0) {
            best = Some((score, p, o));
        }
    }
    let (_, mut params, mut outcome) = best.expect("at least one candidate");
    if !feasible(pb, &outcome) {
        if let Some((p, o, e)) = continue_in_w(pb, ev, opts)? {
            (params, outcome) = (p, o);
            evaluations += e;
        }
    }
    Ok(Plan { params, feasible: feasible(pb, &outcome), outcome, evaluations, history })
}

/// The repulsion weight continuation starts from.
const W_START: f64 = 1000.0;

/// Continuation in the repulsion weight, for when the GA finds no hitting extremal at the
/// scenario's W. Forward in time the costates turn each vehicle toward the other
/// (λ̇ᵢ = +2W(xᵢ − xⱼ)/d⁴ rotates the heading −λᵢ toward j), so at a strong W the hitting set
/// is exponentially small in the initial values and no sampling finds it. At a weak W it is
/// wide: solve there (the same GA and polish), then raise W geometrically, shooting onto the
/// targets from the previous answer at every step (the step grows after a success, halves
/// after a failure), and polish at the scenario's W.
fn continue_in_w(pb: &Problem, ev: &mut Evaluator, opts: &Options) -> Result<Option<(Params, Outcome, u64)>> {
    let w_final = pb.scenario.cost.w;
    if pb.scenario.vehicles.len() < 2 || w_final <= W_START {
        return Ok(None);
    }
    let at_w = |w: f64| {
        let mut q = pb.clone();
        q.scenario.cost.w = w;
        q
    };
    let weak = at_w(W_START);
    let start = plan(&weak, ev, &Options { polish: opts.polish.min(4), ..*opts }, |_| {})?;
    let mut evaluations = start.evaluations;
    if !start.feasible {
        return Ok(None);
    }
    let (mut p, mut lw) = (start.params, W_START.ln());
    let target = w_final.ln();
    let mut step = (target - lw) / 16.0;
    while lw < target {
        if step < 1e-4 {
            return Ok(None);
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
    let (p, e) = polish(pb, &p, opts.select, 60);
    let o = evaluate_f64(pb, &p);
    Ok(feasible(pb, &o).then_some((p, o, evaluations + e)))
}
