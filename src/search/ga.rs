//! The genetic algorithm over the compact box (PROBLEM.md §6), in islands that evolve
//! apart; every generation is one batch on the evaluator.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::genes::{from_genes, wrap};
use super::objective::objective;
use super::{Options, Progress};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::{Params, Problem};

/// What the GA ends with: each island's members, scored and sorted best first; the
/// evaluations spent; the best objective after each generation.
pub struct Islands {
    pub ranked: Vec<Vec<(f64, Vec<f64>)>>,
    pub evaluations: u64,
    pub history: Vec<f64>,
}

/// Runs the GA on `coarse` (the problem at the GA's step); deterministic for a seed.
pub fn evolve(
    coarse: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    progress: &mut impl FnMut(Progress),
) -> Result<Islands> {
    let pb = coarse;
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
    for gen in 0..opts.generations.max(1) {
        let params: Vec<Params> = pop.iter().map(|g| from_genes(g)).collect();
        let outs = ev.evaluate(coarse, &params)?;
        evaluations += params.len() as u64;
        ranked = bounds
            .iter()
            .map(|&(lo, hi)| {
                let mut r: Vec<(f64, Vec<f64>)> =
                    (lo..hi).map(|k| (objective(coarse, &outs[k], opts.select), pop[k].clone())).collect();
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
    Ok(Islands { ranked, evaluations, history })
}
