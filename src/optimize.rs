//! The optimizer (PROBLEM.md §6, §8): a genetic algorithm over the compact box (s, ψ1, ψ2) in
//! islands that evolve apart, each generation one batch on the chosen evaluator; a screen that
//! shoots distinct GA candidates onto the targets and ranks them by the selected cost there;
//! then the best of them polished in f64 on the CPU along the hitting curve (`polish`: argmin's
//! nonlinear CG with a More–Thuente line search). The answer is chosen among the polished
//! candidates as `--select` says; a continuation in W is the fallback when none is feasible.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::evaluator::Evaluator;
use crate::extremal::{Outcome, Status};
use crate::params::Params;
pub use crate::polish::evaluate_f64;
use crate::polish::{polish, screen, selected_cost, shoot, ROUNDS};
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
    /// Distinct screened candidates polished.
    pub polish: usize,
    /// The GA and the screen integrate with a step this many times the scenario's dt (1: the
    /// same). They only rank candidates and find basins: RK4's error grows as the fourth
    /// power of the step (≤ 1e-4 s at dt in the dt-halving checks, so ≲ 0.4 s at 8 × dt),
    /// far less than the differences between basins, and the polish then runs at the
    /// scenario's dt. 8 gives the same answers as 4 on every scenario and seed tried, in
    /// half the GA time.
    pub ga_coarsen: u32,
    /// Groups the population is split into, each evolving apart (at most one per 32).
    pub islands: usize,
    /// GA candidates shot onto the hitting manifold to choose the `polish` seeds from.
    pub screen: usize,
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

/// How far an outcome falls short of the inequalities (PROBLEM.md §8 and the scenario's
/// order): (separation below the required minimum, length units; vehicle 2's arrival after
/// vehicle 1's, seconds). Both 0 when met, and for one vehicle.
pub(crate) fn shortfalls(pb: &Problem, o: &Outcome) -> (f64, f64) {
    let rq = &pb.scenario.requirements;
    if o.n < 2 {
        return (0.0, 0.0);
    }
    let short = (rq.min_separation - o.min_separation).max(0.0);
    let late = if rq.second_no_later { (o.arrival[1] - o.arrival[0]).max(0.0) } else { 0.0 };
    (short, late)
}

/// The objective the GA ranks by: misses (linear plus a small quadratic part), the
/// separation shortfall, coordinated-arrival and ordering terms, plus the selected cost.
/// Outcomes that did not arrive get a large constant plus their misses, so the GA still sees
/// a slope.
pub fn objective(pb: &Problem, o: &Outcome, select: Select) -> f64 {
    let rq = &pb.scenario.requirements;
    let n = o.n;
    let misses: f64 = o.miss[..n].iter().sum();
    if o.status != Status::Ok {
        return 1e6 + misses;
    }
    // Misses enter linearly (an exact penalty: 1 per length unit is far above what a unit
    // of miss is worth in c1 or J, ~1/V), so near the hitting set the GA ranks by the cost
    // itself rather than by which candidate comes closest; the quadratic part keeps far
    // misses, which cut the flight short and so carry a small cost, ranked last.
    let mut f: f64 = o.miss[..n].iter().map(|m| m + 0.01 * m * m).sum();
    if n > 1 {
        let (short, late) = shortfalls(pb, o);
        f += 100.0 * short * short;
        if let Some(gap) = rq.arrival_gap {
            let g = o.arrival[1] - o.arrival[0] - gap;
            f += 1e4 * g * g;
        }
        f += 1e4 * late * late;
    }
    f + selected_cost(o, select)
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

pub(crate) fn genes(p: &Params) -> Vec<f64> {
    if p.n == 1 {
        vec![p.psi[0]]
    } else {
        vec![p.s(), p.psi[0], p.psi[1]]
    }
}

pub(crate) fn from_genes(g: &[f64]) -> Params {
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

/// Runs the GA and the polish; deterministic for a seed on a backend.
pub fn plan(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    mut progress: impl FnMut(Progress) + Send,
) -> Result<Plan> {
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
    // Islands: the population is split into groups that evolve apart (selection and
    // crossover within a group, no migration), so each group settles in its own basin and a
    // minority basin holding the optimum is not swept away by a larger one (case 1 has two,
    // J 48.35 and 52.44; one panmictic population kept only one of them in 4 seeds of 10).
    let islands = opts.islands.clamp(1, (size / 32).max(1));
    // Island i holds candidates ⌈i·size/islands⌉ .. ⌈(i+1)·size/islands⌉.
    let start = |i: usize| (i * size).div_ceil(islands);
    let bounds: Vec<(usize, usize)> = (0..islands).map(|i| (start(i), start(i + 1))).collect();
    // Each island's members, scored and sorted best first.
    let mut ranked: Vec<Vec<(f64, Vec<f64>)>> = Vec::new();
    let mut coarse = pb.clone();
    coarse.settings.dt = pb.settings.dt * opts.ga_coarsen.max(1) as f64;
    for gen in 0..opts.generations.max(1) {
        let params: Vec<Params> = pop.iter().map(|g| from_genes(g)).collect();
        let outs = ev.evaluate(&coarse, &params)?;
        evaluations += params.len() as u64;
        ranked = bounds
            .iter()
            .map(|&(lo, hi)| {
                let mut r: Vec<(f64, Vec<f64>)> =
                    (lo..hi).map(|k| (objective(&coarse, &outs[k], opts.select), pop[k].clone())).collect();
                r.sort_by(|a, b| a.0.total_cmp(&b.0));
                r
            })
            .collect();
        let best = ranked.iter().map(|r| r[0].0).fold(f64::INFINITY, f64::min);
        history.push(best);
        progress(Progress::Generation(gen + 1, opts.generations, best));
        if gen + 1 == opts.generations {
            break;
        }
        // Next generation, island by island: elites, then tournament selection, blend
        // crossover, mutation with a step that shrinks as the generations go.
        let frac = gen as f64 / opts.generations.max(2) as f64;
        let sig_s = 0.08 * (1.0 - frac) + 0.005;
        let sig_a = 0.4 * (1.0 - frac) + 0.01;
        let mut next: Vec<Vec<f64>> = Vec::with_capacity(size);
        for r in &ranked {
            let len = r.len();
            let elite = (len / 50).max(1);
            next.extend(r[..elite].iter().map(|(_, g)| g.clone()));
            let pick = |rng: &mut ChaCha8Rng| -> usize {
                let a = rng.gen_range(0..len);
                let b = rng.gen_range(0..len);
                let c = rng.gen_range(0..len);
                a.min(b).min(c)
            };
            for _ in elite..len {
                let (pa, pb_) = (&r[pick(&mut rng)].1, &r[pick(&mut rng)].1);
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
        }
        pop = next;
    }
    // Screening: up to `screen` distinct candidates (each island's best, then the next best of
    // the islands in turn, none within 0.05 of another) are shot onto the hitting manifold at
    // the GA's dt and ranked by the selected cost there, the measure the answer is chosen by;
    // near the hitting set the GA's ranking still mixes misses with cost.
    let mut picked: Vec<Vec<f64>> = Vec::new();
    let mut cursor = vec![0usize; ranked.len()];
    let want = opts.screen.max(opts.polish).max(1);
    while picked.len() < want && cursor.iter().zip(&ranked).any(|(&c, r)| c < r.len()) {
        for (i, r) in ranked.iter().enumerate() {
            while cursor[i] < r.len() {
                let g = &r[cursor[i]].1;
                cursor[i] += 1;
                if picked.iter().all(|s| distance(s, g) > 0.05) {
                    picked.push(g.clone());
                    break;
                }
            }
            if picked.len() == want {
                break;
            }
        }
    }
    let screened: Vec<(Option<(f64, Vec<f64>)>, u64)> = {
        use rayon::prelude::*;
        picked.par_iter().map(|g| screen(&coarse, g, opts.select)).collect()
    };
    let mut on_manifold: Vec<(f64, Vec<f64>)> = Vec::new();
    for (r, e) in screened {
        evaluations += e;
        on_manifold.extend(r);
    }
    on_manifold.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The polished: the best distinct shot points, then (when shots failed) the GA's picks.
    let mut seeds: Vec<Vec<f64>> = Vec::new();
    for g in on_manifold.iter().map(|(_, g)| g).chain(picked.iter()) {
        if seeds.len() == opts.polish.max(1) {
            break;
        }
        if seeds.iter().all(|s| distance(s, g) > 0.05) {
            seeds.push(g.clone());
        }
    }
    // Each seed is shot and polished independently, in parallel; the results are taken in
    // seed order, so the answer does not depend on the thread count.
    // Progress is reported as each polish finishes (from whichever thread ran it).
    progress(Progress::Polish(0, seeds.len()));
    let polished: Vec<(Params, Outcome, u64)> = {
        use rayon::prelude::*;
        let done = std::sync::Mutex::new((0usize, &mut progress));
        seeds
            .par_iter()
            .map(|g| {
                let r = polish(pb, &from_genes(g), opts.select, ROUNDS);
                let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
                d.0 += 1;
                let k = d.0;
                (d.1)(Progress::Polish(k, seeds.len()));
                (r.params, r.outcome, r.evaluations)
            })
            .collect()
    };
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
    let r = polish(pb, &p, opts.select, ROUNDS);
    Ok(feasible(pb, &r.outcome).then_some((r.params, r.outcome, evaluations + r.evaluations)))
}
