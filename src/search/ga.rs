//! The genetic algorithm over the compact box (PROBLEM.md §6), in islands that evolve
//! apart; every generation is one batch on the evaluator.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::genes::{from_genes, is_share, wrap};
use super::objective::{objective, Select};
use super::{Options, Progress};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::{Params, Problem, Prune};

/// What the GA ends with: each island's members, scored and sorted best first; the
/// evaluations spent; the best objective after each generation.
pub struct Islands {
    pub ranked: Vec<Vec<(f64, Vec<f64>)>>,
    pub evaluations: u64,
    pub history: Vec<f64>,
    /// Why the GA stopped before its last generation, if it did.
    pub stopped: Option<String>,
    /// RK4 steps its flights took, and how many of them the early stop ended.
    pub steps: u64,
    pub pruned: u64,
}

/// Heading spread (radians) and relative share spread of the perturbed copies of a seed.
const SEED_SPREAD_PSI: f64 = 0.15;
const SEED_SPREAD_SHARE: f64 = 0.2;

/// Runs the GA on `coarse` (the problem at the GA's step); deterministic for a seed. The
/// first island starts from `seeds` (the value functions' candidates), each once as given
/// and then in perturbed copies filling half the island; the other islands start at random,
/// so that basins the seeds miss are still searched.
pub fn evolve(
    coarse: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
    progress: &mut impl FnMut(Progress),
) -> Result<Islands> {
    let pb = coarse;
    let n = pb.scenario.vehicles.len();
    let dims = 2 * n - 1;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let size = opts.population.max(8);
    let mut pop: Vec<Vec<f64>> = (0..size).map(|_| random_genes(n, &mut rng)).collect();
    let mut evaluations = 0u64;
    let mut history = Vec::new();
    let mut stopped = None;
    let (mut steps, mut pruned) = (0u64, 0u64);
    // Islands: the population is split into groups that evolve apart (selection and
    // crossover within a group, no migration), so each group settles in its own basin and a
    // minority basin holding the optimum is not swept away by a larger one (case 1 has two,
    // J 48.35 and 52.44; one panmictic population kept only one of them in 4 seeds of 10).
    let islands = opts.islands.clamp(1, (size / 32).max(1));
    // Island i holds candidates ⌈i·size/islands⌉ .. ⌈(i+1)·size/islands⌉.
    let start = |i: usize| (i * size).div_ceil(islands);
    let bounds: Vec<(usize, usize)> = (0..islands).map(|i| (start(i), start(i + 1))).collect();
    debug_assert!(seeds.iter().all(|g| g.len() == dims), "seeds of {n} vehicles have {dims} genes");
    if !seeds.is_empty() {
        let (lo, hi) = bounds[0];
        let copies = ((hi - lo) / 2).max(seeds.len());
        for k in 0..copies.min(hi - lo) {
            let mut g = seeds[k % seeds.len()].clone();
            if k >= seeds.len() {
                for (j, v) in g.iter_mut().enumerate() {
                    let z: f64 = rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0);
                    *v += if j + 1 < n { *v * SEED_SPREAD_SHARE * z } else { SEED_SPREAD_PSI * z };
                }
            }
            onto_box(&mut g);
            pop[lo + k] = g;
        }
    }
    // Each island's members, scored and sorted best first.
    let mut ranked: Vec<Vec<(f64, Vec<f64>)>> = Vec::new();
    // The early stop's rates (a scan of the grid: once) and the generation's threshold.
    let rates = Prune::rates(pb);
    let c2_weight = match opts.select {
        Select::Paper => 0.0,
        Select::Cost => 1.0,
    };
    let mut above = f64::INFINITY;
    for gen in 0..opts.generations.max(1) {
        let params: Vec<Params> = pop.iter().map(|g| from_genes(g)).collect();
        let outs = if opts.prune && above.is_finite() {
            let mut q = coarse.clone();
            q.settings.prune = Some(Prune { above, c2_weight, rate: rates });
            ev.evaluate(&q, &params)?
        } else {
            ev.evaluate(coarse, &params)?
        };
        evaluations += params.len() as u64;
        steps += outs.iter().map(|o| o.steps).sum::<u64>();
        pruned += outs.iter().filter(|o| o.status == crate::kernel::Status::Pruned).count() as u64;
        // Every objective above the threshold ranks last, pruned or not, in the order of the
        // population (a stable sort): so the ranking, and everything after it, is the same
        // with the early stop and without it.
        let capped = |v: f64| if v > above { f64::INFINITY } else { v };
        ranked = bounds
            .iter()
            .map(|&(lo, hi)| {
                let mut r: Vec<(f64, Vec<f64>)> =
                    (lo..hi).map(|k| (capped(objective(coarse, &outs[k], opts.select)), pop[k].clone())).collect();
                r.sort_by(|a, b| a.0.total_cmp(&b.0));
                r
            })
            .collect();
        above = threshold(&ranked);
        let best = ranked.iter().map(|r| r[0].0).fold(f64::INFINITY, f64::min);
        history.push(best);
        progress(Progress::Generation(gen + 1, opts.generations, best));
        if gen + 1 == opts.generations {
            break;
        }
        // Stagnation: the best has not moved (relative 1e-9) for `patience` generations.
        if opts.patience > 0 && history.len() > opts.patience {
            let before = history[history.len() - 1 - opts.patience];
            if !(best < before - 1e-9 * before.abs().max(1.0)) {
                stopped =
                    Some(format!("GA stopped after {} generations: no gain in the last {}", gen + 1, opts.patience));
                break;
            }
        }
        if opts.past_deadline() {
            stopped = Some(format!("GA stopped by --time-limit after {} generations", gen + 1));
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
                    let share = is_share(pa, k);
                    let d = if share { pb_[k] - pa[k] } else { wrap(pb_[k] - pa[k]) };
                    let u: f64 = rng.gen_range(-0.3..1.3);
                    child[k] = pa[k] + u * d;
                    if rng.gen_bool(0.25) {
                        let sig = if share { sig_s } else { sig_a };
                        let z: f64 = rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0);
                        child[k] += sig * z;
                    }
                }
                onto_box(&mut child);
                next.push(child);
            }
        }
        pop = next;
    }
    Ok(Islands { ranked, evaluations, history, stopped, steps, pruned })
}

/// The share of each island that keeps its ranking in the next generation: the early stop's
/// threshold is the worst island's objective at this rank. Tournament selection (the best of
/// three uniform ranks) draws below it with probability (1 − KEEP)³ = 1/8.
pub const KEEP: f64 = 0.5;

/// The next generation's early-stop threshold (`kernel::prune`): the largest over islands of
/// the objective at rank KEEP; ∞ (no early stop) when that is an unfinished flight's (≥ 1e6,
/// `objective`), whose ranking by miss the GA still needs.
pub fn threshold(ranked: &[Vec<(f64, Vec<f64>)>]) -> f64 {
    let t = ranked
        .iter()
        .map(|r| r[((r.len() as f64 * KEEP) as usize).min(r.len() - 1)].0)
        .fold(f64::NEG_INFINITY, f64::max);
    if t < 1e6 {
        t
    } else {
        f64::INFINITY
    }
}

/// Random genes over the box: shares uniform on the simplex, headings uniform on the circle.
pub fn random_genes(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    match n {
        1 => vec![rng.gen_range(-PI..PI)],
        2 => vec![rng.gen_range(0.01..0.99), rng.gen_range(-PI..PI), rng.gen_range(-PI..PI)],
        _ => {
            // Dirichlet(1, …, 1): normalised exponentials, the last one dropped.
            let e: Vec<f64> = (0..n).map(|_| -(1.0 - rng.gen::<f64>()).ln()).collect();
            let sum: f64 = e.iter().sum();
            let mut g: Vec<f64> = e[..n - 1].iter().map(|v| (v / sum).clamp(0.001, 0.999)).collect();
            g.extend((0..n).map(|_| rng.gen_range(-PI..PI)));
            onto_box(&mut g);
            g
        }
    }
}

/// Puts a child back into the box: shares in [0.001, 0.999] (and, for three or more
/// vehicles, summing to at most 0.999), headings wrapped.
pub fn onto_box(g: &mut [f64]) {
    let n = super::genes::vehicles(g);
    for k in 0..n - 1 {
        g[k] = g[k].clamp(0.001, 0.999);
    }
    let sum: f64 = g[..n - 1].iter().sum();
    if n > 2 && sum > 0.999 {
        g[..n - 1].iter_mut().for_each(|s| *s *= 0.999 / sum);
    }
    for k in n - 1..g.len() {
        g[k] = wrap(g[k]);
    }
}
