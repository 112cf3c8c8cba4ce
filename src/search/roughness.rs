//! The homotopy in the terrain's roughness (for when the search finds no hitting extremal
//! over the scenario's terrain or few, for two vehicles beside it, and past two before it:
//! `search::plan`). The costate equations integrate the terrain's gradient (LTP: its Hessian
//! too), so over rough ground single shooting over a long flight is chaotic and the hitting
//! set is too small to sample. Over the same terrain smoothed at a coarse scale it is wide:
//! solve there (the screen of that terrain's value-function seeds and their alternative
//! routes, and where the homotopy is the last resort a GA from them first, [`Start`]; the
//! best candidates polished), then halve the smoothing, solving by multiple shooting
//! (`multiple`) from the previous answer's nodes at every step (a failed halving is retried
//! midway between the last σ reached and the failed one; where the extremal followed ends, a
//! fresh search over the terrain of half that σ starts a new one, where that finds nothing
//! the coarsest start's next distinct extremal is followed, and where those end short too the
//! fresh starts search with GAs of fixed seeds), down to the scenario's own terrain, where an
//! answer whose shares stayed held descends J along the hitting set (`shares`); the coarsest
//! start's other extremals are then followed down too, and the cheapest answer taken. Single
//! shooting from the previous answer's parameters got davos to 341 ft of extra smoothing (the
//! halving from there failed at every σ); multiple shooting gets it to the DEM.

use std::sync::Arc;

use super::genes::{distance, from_genes, genes, route_seeds_fanned};
use super::multiple::{self, Solution};
use super::objective::{feasible, selected_cost, Select};
use super::polish::{polish, Budget, ROUNDS};
use super::shares;
use super::shoot::{shoot_to, Active};
use super::{basins, Basins, Options};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{value, Params, Problem};

/// Steps of the continuation in σ (each a multiple-shooting solve, failed ones included).
/// Where the solves converge only for small steps (σ × 0.75–0.97), the way down takes many:
/// `davos-crossing-50ft` `paper` seed 2 stopped at an extra σ of 39.6 ft under a cap of 40.
const MAX_STEPS: usize = 120;
/// Fresh searches where the followed extremal ends (see `continue_in_roughness`).
const REPLANS: usize = 3;
/// Distinct screened candidates of a start solved by multiple shooting (the cheapest answer
/// is followed).
const STARTS_SOLVED: usize = 2;
/// Polished starts closer than this in genes (shares and radians) are the same point.
const SAME_POINT: f64 = 1e-6;
/// Screened candidates of the coarsest start solved beyond the first STARTS_SOLVED, only
/// where the extremal followed ends short of the scenario's terrain and the fresh starts
/// below it find nothing: their distinct extremals are followed down in turn, cheapest
/// first (see `continue_in_roughness`).
const ALTERNATE_STARTS: usize = 6;
/// The GA seeds of the starts searched where the route seeds have nothing left (see
/// `continue_in_roughness`): fixed, so the homotopy follows the same extremal on every
/// `--seed`; the cheapest of their solutions is followed (two held-out four-vehicle
/// crossings: one GA's start solved J 245.6 and the other's 289.8 on one, 181.5 and 172.5 on
/// the other).
const SEARCH_SEEDS: [u64; 2] = [1, 2];
/// Two solutions whose J differ by less than this (relative) and whose genes lie within
/// ALTERNATE_APART are one extremal: solves of one converge to ~1e-9 of J, and distinct
/// extremals of one start came within 3e-6 of each other (a held-out three-vehicle crossing).
const SAME_J: f64 = 1e-7;
const ALTERNATE_APART: f64 = 1e-3;

/// How far (relative) above the best answer's J over the scenario's terrain the J of another
/// extremal of the coarsest start may be while it is followed down (see
/// `continue_in_roughness`): along the extremals traced, J moved by up to 1.8 % between the
/// coarsest σ and the scenario's terrain (a held-out two-vehicle N44W072 crossing: 210.45 to
/// 206.61); davos' three others started 2.1-4.8 % above its answer and ended 2.7-6.5 % above.
const FOLLOW_MARGIN: f64 = 0.02;

/// The largest Hamiltonian after an arrival (J's slope in that arrival's time; the cost
/// density is 1 − K + K f̂ ≥ 1 − K) at which a held solution's shares are freed again. Of the
/// 53 re-freeing solves traced over 14 real-terrain plans, the one that converged started
/// at 0.0047 (davos at 50 ft); the 52 that failed from 0.056 or more (0.3–1.9 s a plan)
/// found no stationary point there: two arrivals meet at J's minimum, or the curve folds.
/// Held shares descend J at the end (`shares`).
const FREE_AGAIN_BELOW: f64 = 0.02;

/// Whether a held solution's Hamiltonians after the arrivals but the last (the
/// transversality rows of its shares) are all below [`FREE_AGAIN_BELOW`].
fn near_stationary(held: &Solution) -> bool {
    let n = held.params.n;
    held.outcome.h_after[..n - 1].iter().all(|h| h.abs() < FREE_AGAIN_BELOW)
}

/// An answer over the scenario's terrain.
pub struct Answer {
    pub params: Params,
    pub outcome: Outcome,
    /// The multiple-shooting nodes, where the parameters' single shot does not fly it.
    pub nodes: Option<multiple::Nodes>,
}

impl Answer {
    /// A multiple-shooting solution over `pb` as an answer: without nodes where the
    /// parameters' single shot flies a feasible extremal (smooth enough ground), else with
    /// them.
    pub fn of(pb: &Problem, sol: Solution) -> Answer {
        let single = sol.single_shot(pb);
        if feasible(pb, &single) {
            Answer { params: sol.params, outcome: single, nodes: None }
        } else {
            let nodes = Some(sol.nodes());
            Answer { params: sol.params, outcome: sol.outcome, nodes }
        }
    }
}

/// A start's candidates beside the solution it returns: its other feasible solutions, and
/// screened candidates not yet solved.
struct StartRest {
    others: Vec<Solution>,
    unsolved: Vec<Vec<f64>>,
}

/// What the homotopy reached.
pub struct Smoothed {
    /// The answer over the scenario's terrain, when the homotopy got there.
    pub answer: Option<Answer>,
    /// The finest extra smoothing σ (scenario units, on top of the scenario's `smoothing`)
    /// at which a feasible hitting extremal was followed; 0 is the scenario's terrain.
    /// `None` when even the coarsest did not solve.
    pub reached: Option<f64>,
    pub evaluations: u64,
}

/// The coarsest σ: a twentieth of the longest straight route, at least four grid cells.
pub fn coarsest(pb: &Problem) -> f64 {
    let longest = pb
        .scenario
        .vehicles
        .iter()
        .map(|v| ((v.target[0] - v.start[0]).powi(2) + (v.target[1] - v.start[1]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    (longest / 20.0).max(4.0 * pb.terrain.dx.max(pb.terrain.dy))
}

/// How a start over smoothed terrain finds its candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// The GA and the screen from the route seeds: where the homotopy is the last resort of a
    /// plan where nothing was feasible (`plan`).
    Searched,
    /// The route seeds screened alone, no GA: beside or after a single-shooting search that
    /// ran its own GA, or before one that runs where this finds nothing (`plan`). The same
    /// candidates on every `--seed`, so the same extremal is followed (davos: the same J as
    /// with the GA, 2 s sooner).
    Seeded,
}

/// Runs the homotopy from [`coarsest`] down to the scenario's terrain.
pub fn continue_in_roughness(pb: &Problem, ev: &mut Evaluator, opts: &Options, start: Start) -> Result<Smoothed> {
    let cell = pb.terrain.dx.min(pb.terrain.dy);
    let at = |sigma: f64| -> Result<Problem> {
        if sigma == 0.0 {
            return Ok(pb.clone());
        }
        Ok(pb.with_terrain(Arc::new(pb.terrain.smoothed(sigma)?)))
    };
    // Over a smoothed terrain the route seeds start in the basins; a smaller GA (`Searched`)
    // finds the same answer there (davos seeds 1–3: the same J as with population 4096). J's
    // minimum along the hitting set, whatever `--select`: multiple shooting solves for its
    // transversality.
    let small =
        Options { select: Select::Cost, screen: opts.screen.min(16), population: opts.population.min(1024), ..*opts };
    let mut evaluations = 0;
    let cost = |s: &Solution| selected_cost(&s.outcome, Select::Cost);
    // Screened candidates (`starts`, genes) over `smoothed` (the terrain smoothed by σ), each
    // polished (J along the hitting set) at the screen's step (Newton on the multiple-shooting
    // system finds the stationary point nearest its start, not the minimum the polish
    // descends to), cut into nodes and solved by multiple shooting over the same terrain,
    // with J's transversality or, where J has no stationary point near it, with its shares
    // held: whether any hit is feasible, and the feasible solutions in the order polished.
    let solve_starts = |smoothed: &Problem, starts: &[Vec<f64>], evaluations: &mut u64| -> (bool, Vec<Solution>) {
        let coarse = small.at_ga_step(smoothed);
        let polished: Vec<_> = {
            use rayon::prelude::*;
            starts
                .par_iter()
                .map(|g| polish(&coarse, &from_genes(g), Select::Cost, Budget::rounds(ROUNDS), small.deadline))
                .collect()
        };
        // Distinct hits often polish to the same point (cumberland-crossing at σ 1000 ft):
        // it is solved once.
        let mut solved_from: Vec<Vec<f64>> = Vec::new();
        for p in &polished {
            *evaluations += p.evaluations;
            let at_genes = genes(&p.params);
            if solved_from.iter().all(|g| distance(g, &at_genes) >= SAME_POINT) {
                solved_from.push(at_genes);
            }
        }
        // Each point shot and solved on its own thread: a solve's chord steps are one block
        // of lanes each, so one solve alone leaves the other threads idle.
        let solved: Vec<(bool, Option<Solution>, u64)> = {
            use rayon::prelude::*;
            solved_from
                .par_iter()
                .map(|at_genes| {
                    let mut evals = 0;
                    // The solve starts from a hit at the scenario's step.
                    let Some(hit) = shoot_to(&smoothed, at_genes, Active::default(), 30, &mut evals) else {
                        return (false, None, evals);
                    };
                    if !feasible(&smoothed, &hit.outcome) {
                        return (false, None, evals);
                    }
                    let Some(cut) = Solution::along(&smoothed, &from_genes(&hit.x), multiple::CELLS_PER_SEGMENT) else {
                        return (true, None, evals);
                    };
                    // One vehicle has no shares: its held system is the same one again.
                    let solved = cut.solve(&smoothed, &mut evals).or_else(|| {
                        (smoothed.scenario.vehicles.len() > 1)
                            .then(|| cut.with_free_shares(false).solve(&smoothed, &mut evals))
                            .flatten()
                    });
                    (true, solved.filter(|s| feasible(&smoothed, &s.outcome)), evals)
                })
                .collect()
        };
        let mut any_feasible = false;
        let mut feasible_solutions = Vec::new();
        for (hit_feasible, s, evals) in solved {
            *evaluations += evals;
            any_feasible |= hit_feasible;
            feasible_solutions.extend(s);
        }
        (any_feasible, feasible_solutions)
    };
    // A start over the terrain smoothed by σ: the screen there of the route seeds, after a GA
    // from them of the seed `ga_seed` where given (`genes::route_seeds_fanned`: with the
    // decoupled candidate alone, davos at 50 ft found routes 3–11 % above the best, one per
    // seed), the STARTS_SOLVED best distinct hits solved (`solve_starts`): whether any hit is
    // feasible, the cheapest solution (`None` where none is feasible or no solve converges),
    // and the others with the next ALTERNATE_STARTS distinct candidates of the screen.
    let mut start_at =
        |sigma: f64, evaluations: &mut u64, ga_seed: Option<u64>| -> Result<(bool, Option<Solution>, StartRest)> {
            let smoothed = at(sigma)?;
            // The screen's step, at which the best candidates are polished too.
            let coarse = small.at_ga_step(&smoothed);
            let seeds = route_seeds_fanned(&smoothed, &value::fields(&smoothed));
            let found = match ga_seed {
                Some(seed) => basins(&smoothed, ev, &Options { seed, ..small }, &seeds, &mut |_| {})?,
                None => Basins::screened(&coarse, seeds, Select::Cost),
            };
            *evaluations += found.evaluations;
            let mut starts = found.starts(STARTS_SOLVED + ALTERNATE_STARTS);
            let unsolved = starts.split_off(STARTS_SOLVED.min(starts.len()));
            let (any_feasible, solutions) = solve_starts(&smoothed, &starts, evaluations);
            // In the order polished, so the cheaper of equal answers is the same on any thread
            // count.
            let mut best = None::<Solution>;
            let mut others = Vec::new();
            for s in solutions {
                if best.as_ref().is_none_or(|b| cost(&s) < cost(b)) {
                    others.extend(best.replace(s));
                } else {
                    others.push(s);
                }
            }
            Ok((any_feasible, best, StartRest { others, unsolved }))
        };
    let same_extremal = |a: &Solution, b: &Solution| {
        (cost(a) - cost(b)).abs() < SAME_J * cost(a) && distance(&genes(&a.params), &genes(&b.params)) < ALTERNATE_APART
    };
    let top = coarsest(pb);
    let mut sigma = top;
    // Where a coarsest hit is feasible but no solve from it converges, that σ is still the
    // finest a feasible extremal was found at.
    let ga_seed = (start == Start::Searched).then_some(opts.seed);
    let (mut sol, mut first) = match start_at(sigma, &mut evaluations, ga_seed)? {
        (_, Some(s), rest) => (s, rest),
        (feasible, None, _) => return Ok(Smoothed { answer: None, reached: feasible.then_some(sigma), evaluations }),
    };
    // The coarsest start's other solutions with its unsolved candidates solved: the extremals
    // left to follow, cheapest last (popped first).
    let alternates_of = |rest: &mut StartRest, evaluations: &mut u64| -> Result<Vec<Solution>> {
        let (_, more) = solve_starts(&at(top)?, &std::mem::take(&mut rest.unsolved), evaluations);
        let mut sols: Vec<Solution> = std::mem::take(&mut rest.others);
        sols.extend(more);
        sols.sort_by(|a, b| cost(b).total_cmp(&cost(a)));
        Ok(sols)
    };
    // The coarsest start's extremals followed so far, and those left to follow (cheapest
    // last, popped first), solved only once the first one ends short.
    let mut followed = vec![sol.clone()];
    let mut alternates: Option<Vec<Solution>> = None;
    let mut finest = sigma;
    // Multiple shooting down in σ, each solve from the last answer's nodes. The step: to
    // q·σ, q = 1/2 at first; a failure retries midway (q → (1 + q)/2) and a success after
    // one undoes one such retry, so the steps settle where the solves converge. Where the
    // extremal followed ends (a fold: the steps shrink to nothing), the search starts again
    // over the terrain of half (else three quarters of) that σ, up to REPLANS searches: a
    // route of its own there, followed on down. (Cutting the segments in two before that, as
    // until 2026-12-18, solved nothing in the cases traced and cost cumberland-crossing 6
    // failed solves, 1.7 s: README, "Value functions".)
    let mut q = 0.5;
    let mut replans = 0;
    // f·σ, or the scenario's terrain (0) below a quarter cell.
    let below = |sigma: f64, f: f64| if sigma * f < 0.25 * cell { 0.0 } else { sigma * f };
    // A fresh start at half of `from`, or where it solves nothing at three quarters of it
    // (over the scenario's own terrain the search has failed already), up to REPLANS of them;
    // `searched`: the cheaper solution of the SEARCH_SEEDS' GAs there.
    let mut fresh =
        |from: f64, searched: bool, replans: &mut usize, evaluations: &mut u64| -> Result<Option<(Solution, f64)>> {
            for f in [0.5, 0.75] {
                let at_sigma = below(from, f);
                if at_sigma == 0.0 || *replans == REPLANS {
                    continue;
                }
                *replans += 1;
                let mut best = None::<Solution>;
                let seeds = if searched { SEARCH_SEEDS.map(Some).to_vec() } else { vec![ga_seed] };
                for seed in seeds {
                    if let (_, Some(s), _) = start_at(at_sigma, evaluations, seed)? {
                        if best.as_ref().is_none_or(|b| cost(&s) < cost(b)) {
                            best = Some(s);
                        }
                    }
                }
                if let Some(s) = best {
                    return Ok(Some((s, at_sigma)));
                }
            }
            Ok(None)
        };
    // One try of the continuation from `sol` at σ: the solve at q·σ (`below`), taken where it
    // converges (q then eased back towards 1/2), else q moved halfway to 1. `true` where the
    // extremal followed ends: the step failed with q within 2 % of 1.
    let advance = |sol: &mut Solution, sigma: &mut f64, q: &mut f64, evaluations: &mut u64| -> Result<bool> {
        let target = below(*sigma, *q);
        let there = at(target)?;
        let Some(next) = sol.solve(&there, evaluations) else {
            let stuck = 1.0 - *q < 0.02;
            if !stuck {
                *q = 0.5 * (1.0 + *q);
            }
            return Ok(stuck);
        };
        // Shares held where J had no stationary point near: freed again where one may be, the
        // Hamiltonians after the arrivals small (davos at 50 ft: J 192.184 held to σ = 0,
        // 192.175 freed). One vehicle's layouts are never held (above).
        let next = match next.free_shares {
            true => next,
            false if near_stationary(&next) => next.with_free_shares(true).solve(&there, evaluations).unwrap_or(next),
            false => next,
        };
        (*sol, *sigma) = (next, target);
        *q = (2.0 * *q - 1.0).max(0.5);
        Ok(false)
    };
    // Whether the fresh starts search with a GA (SEARCH_SEEDS): once the route seeds' starts
    // and the coarsest start's alternates have nothing left.
    let mut searching = false;
    let mut tries = 0;
    while sigma > 0.0 && tries < MAX_STEPS && !opts.past_deadline() {
        tries += 1;
        // Stuck: a fresh start below the σ reached (`fresh`).
        if advance(&mut sol, &mut sigma, &mut q, &mut evaluations)? {
            let mut restarted = false;
            if let Some((s, at_sigma)) = fresh(sigma, searching, &mut replans, &mut evaluations)? {
                (sol, sigma, q, restarted) = (s, at_sigma, 0.5, true);
            }
            // Where the fresh starts find nothing either, the coarsest start's next distinct
            // extremal is followed down (a held-out three-vehicle N00E011 crossing: the
            // cheapest folded near σ = 420 ft, where no route seed hit below 315 ft even
            // with a GA, and the next two reached the DEM).
            if !restarted && !searching {
                finest = finest.min(sigma);
                if alternates.is_none() {
                    alternates = Some(alternates_of(&mut first, &mut evaluations)?);
                }
                let queue = alternates.as_mut().expect("alternates solved");
                while let Some(next) = queue.pop() {
                    if followed.iter().all(|f| !same_extremal(f, &next)) {
                        followed.push(next.clone());
                        (sol, sigma, q, restarted) = (next, top, 0.5, true);
                        break;
                    }
                }
            }
            // Where those find nothing either, the fresh starts search with a GA from the
            // finest σ reached (two held-out four-vehicle crossings: one stalled at 506 ft
            // with no alternate and no route seed hitting below it, the other's three
            // extremals stalled at 172–614 ft; both then reached the DEM).
            if !restarted && !searching {
                searching = true;
                replans = 0;
                if let Some((s, at_sigma)) = fresh(finest, true, &mut replans, &mut evaluations)? {
                    (sol, sigma, q, restarted) = (s, at_sigma, 0.5, true);
                }
            }
            if !restarted {
                break;
            }
        }
    }
    if sigma > 0.0 {
        return Ok(Smoothed { answer: None, reached: Some(finest.min(sigma)), evaluations });
    }
    // An extremal over the scenario's terrain as an answer, where feasible. Shares still held
    // there: J had no stationary point near it, and descends along the hitting set from it
    // (`shares`).
    let finish = |sol: Solution, evaluations: &mut u64| -> Option<Answer> {
        let sol =
            if sol.free_shares { sol } else { shares::descend(pb, &sol, Select::Cost, opts.deadline, evaluations) };
        let answer = Answer::of(pb, sol);
        feasible(pb, &answer.outcome).then_some(answer)
    };
    let mut answer = finish(sol, &mut evaluations);
    // The coarsest start's other distinct extremals followed down too, cheapest first, each
    // by the steps alone (one that stalls is left: no fresh starts), while its J stays within
    // FOLLOW_MARGIN of the best answer's, and the cheapest answer taken: J's order at the
    // coarsest σ is not its order over the scenario's terrain (a held-out two-vehicle N44W072
    // crossing: the extremal followed, J 211.95 at the coarsest, ended at 213.62, and one at
    // 210.45 there at 206.61, 2.5 % below every seed's answer before; held-out three- and
    // four-vehicle crossings: 0.075-2.6 % lower on four of 30). Past two vehicles a follow
    // costs ten seconds or more, paid for, with `--select cost`, by the single-shooting search
    // the plan then skips (`search::plan`).
    let cost_of = |a: &Answer| selected_cost(&a.outcome, Select::Cost);
    let hopeless = |s: &Solution, answer: &Option<Answer>| {
        answer.as_ref().is_some_and(|a| cost(s) > (1.0 + FOLLOW_MARGIN) * cost_of(a))
    };
    let mut rest = match alternates {
        Some(queue) => queue,
        None => alternates_of(&mut first, &mut evaluations)?,
    };
    while let Some(next) = rest.pop() {
        if opts.past_deadline() {
            break;
        }
        if followed.iter().any(|f| same_extremal(f, &next)) || hopeless(&next, &answer) {
            continue;
        }
        followed.push(next.clone());
        let (mut sol, mut sigma, mut q, mut tries) = (next, top, 0.5, 0);
        while sigma > 0.0 && tries < MAX_STEPS && !opts.past_deadline() && !hopeless(&sol, &answer) {
            tries += 1;
            if advance(&mut sol, &mut sigma, &mut q, &mut evaluations)? {
                break;
            }
        }
        if sigma > 0.0 {
            continue;
        }
        if let Some(a) = finish(sol, &mut evaluations) {
            if answer.as_ref().is_none_or(|b| cost_of(&a) < cost_of(b)) {
                answer = Some(a);
            }
        }
    }
    Ok(Smoothed { answer, reached: Some(0.0), evaluations })
}
