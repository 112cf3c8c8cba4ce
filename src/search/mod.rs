//! The optimizer (PROBLEM.md §6, §8): a genetic algorithm over the compact box (s, ψ1, ψ2) in
//! islands that evolve apart, each generation one batch on the chosen evaluator (one vehicle
//! alone: a scan of its heading instead, `scan`); a screen that
//! shoots distinct GA candidates onto the targets and ranks them by the selected cost there;
//! then the best of them polished in f64 on the CPU along the hitting set (`polish`: Newton
//! steps on its charts; every seed a few rounds, the best two to the end). The answer is
//! chosen among the polished candidates as `--select` says; continuations in the terrain's
//! roughness (multiple shooting, `multiple`), in the arrival gaps' seconds (`gaps`) and in W
//! are the fallback when none is feasible. Over real terrain the roughness one runs before
//! the polish for two vehicles or more (the polish then runs only from hits that may descend
//! below its answer), and before the whole search where a vehicle's alone route needed it
//! (`plan`).

pub mod alone;
pub mod budget;
pub mod cloud;
pub mod continuation;
pub mod descent;
pub mod ga;
pub mod gaps;
pub mod genes;
pub mod multiple;
pub mod objective;
pub mod polish;
pub mod roughness;
pub mod scan;
pub mod shares;
pub mod shoot;

use crate::backend::Evaluator;
use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{Params, Problem};
use genes::{distance, from_genes};
pub use objective::{feasible, objective, Select};
use polish::{polish, Budget, Polished, ROUNDS};
use roughness::Answer;
use shoot::screen_all;

/// Rounds of the polish every seed takes before the best go on (see `plan`).
pub const SCOUT_ROUNDS: usize = 3;
/// Seeds of one or two vehicles polished to the end.
pub const FINISHED: usize = 2;
/// Basins of a one-vehicle scan screened.
pub const SCAN_SCREENED: usize = 32;
/// How far above the roughness homotopy's answer (relative) a screened hit beside it is still
/// polished: a polish descends from its hit by up to 5 % in the polishes traced (README,
/// "Value functions").
const DESCENT_MARGIN: f64 = 0.05;
/// Steps of the walk at dt from a scout's hit to its minimum lost there (see `plan`): at 4 the
/// walk on gabon-crossing `--select paper` stopped at 3/4 of the way, at 8 at 7/8.
const WALK_STEPS: usize = 8;

#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub seed: u64,
    pub population: usize,
    pub generations: usize,
    pub select: Select,
    /// Distinct screened candidates polished.
    pub polish: usize,
    /// The GA, the screen and the polish's scouting and finishing integrate with a step this
    /// many times the scenario's dt (1: the same). They rank candidates and find basins:
    /// RK4's error grows as the fourth power of the step (≤ 1e-4 s at dt in the dt-halving
    /// checks, so ≲ 0.4 s at 8 × dt), far less than the differences between basins, and
    /// the answer is then polished at the scenario's dt. 8 gives the same answers as 4 on
    /// the scenarios whose step stays within half a terrain cell (`budget::coarsening`
    /// picks the default so), in half the GA time.
    pub ga_coarsen: u32,
    /// Groups the population is split into, each evolving apart (at most one per 32).
    pub islands: usize,
    /// GA candidates shot onto the hitting manifold to choose the `polish` seeds from.
    pub screen: usize,
    /// Generations without a gain in the best cost after which the GA stops (0: never).
    pub patience: usize,
    /// When the search answers with the best found so far (`--time-limit`): the GA stops
    /// at the next generation, the screen and the polish at their next round.
    pub deadline: Option<std::time::Instant>,
    /// Whether the GA stops hopeless candidates early (`kernel::prune`); the answer is the
    /// same either way, only the steps differ.
    pub prune: bool,
    /// Whether an infeasible search goes on with the homotopies (in W, then in the
    /// terrain's roughness); off inside them.
    pub homotopy: bool,
    /// Whether the plan starts with the roughness homotopy, before the single-shooting
    /// search (which runs after it only where it finds nothing): set where a vehicle's
    /// alone route needed that homotopy, so no single shot flies it over this terrain.
    pub rough_first: bool,
    /// Whether an infeasible search ends with the W continuation (with `homotopy`); off in
    /// the plan the gaps' continuation starts from (`gaps`), which is a fallback already.
    pub w_continuation: bool,
}

impl Options {
    /// The problem at the GA's step (`ga_coarsen` × dt).
    pub fn at_ga_step(&self, pb: &Problem) -> Problem {
        at_step_factor(pb, self.ga_coarsen)
    }

    fn past_deadline(&self) -> bool {
        self.deadline.is_some_and(|d| std::time::Instant::now() >= d)
    }
}

/// The problem integrated with `factor` × its dt (at least 1 ×).
pub fn at_step_factor(pb: &Problem, factor: u32) -> Problem {
    let mut coarse = pb.clone();
    coarse.settings.dt = pb.settings.dt * factor.max(1) as f64;
    coarse
}

/// Walks a point found at `factor` × dt down to the problem's dt: at each halved step a shot
/// from the last hit (kept where it misses); the point and the evaluations.
fn down_the_steps(pb: &Problem, p: &Params, factor: u32) -> (Params, u64) {
    let (mut at, mut evaluations) = (*p, 0);
    let mut f = factor / 2;
    while f >= 1 {
        let (next, e) = shoot::shoot(&at_step_factor(pb, f), &at, 30);
        (at, evaluations) = (next, evaluations + e);
        f /= 2;
    }
    (at, evaluations)
}

/// A point polished at `rough` (the GA's step) solved at `pb`'s dt by multiple shooting where
/// single shooting at dt loses it (gabon-crossing seed 2: its best basin, J 263.883 at 8 ×
/// dt, missed by 75 ft at dt and no shot or polish there closed it): the flight at the GA's
/// step cut into nodes every [`multiple::CELLS_PER_SEGMENT`] cells, solved over `pb` with
/// its shares held (the misses and matching conditions only: the shares of the minimum at
/// the GA's step, whose cost differs from the minimum at dt's to second order), then for
/// `--select cost` with the shares freed (J's transversality) where that solves and costs
/// less, for `paper` with c1 descended from it (`shares::descend`: the point at the GA's
/// step may be one where single shooting stuck, c1 not at its minimum; a held-out
/// two-vehicle Cumberland crossing's `paper` answer was such a held solve, c1 281.745918,
/// until 2026-12-25, and the descent takes it to 280.971198). `None` where no feasible solve
/// converges.
pub fn at_dt_by_nodes(
    pb: &Problem,
    rough: &Problem,
    p: &Params,
    select: Select,
    deadline: Option<std::time::Instant>,
    evals: &mut u64,
) -> Option<multiple::Solution> {
    let cut = multiple::Solution::along(rough, p, multiple::CELLS_PER_SEGMENT)?;
    let n = pb.scenario.vehicles.len();
    if select == Select::Paper && n > 1 {
        return descended_by_nodes(pb, cut, select, deadline, evals);
    }
    let held = cut.with_free_shares(false).solve_with(pb, evals, multiple::Effort::FROM_GUESS)?;
    if !feasible(pb, &held.outcome) {
        return None;
    }
    let cost = |s: &multiple::Solution| objective::selected_cost(&s.outcome, select);
    let freed = (select == Select::Cost && n > 1)
        .then(|| held.with_free_shares(true).solve(pb, evals))
        .flatten()
        .filter(|s| feasible(pb, &s.outcome) && cost(s) < cost(&held));
    Some(freed.unwrap_or(held))
}

/// The roughness homotopy's answer as `--select` wants it. That homotopy solves for J's
/// minimum along the hitting set whatever `--select` (multiple shooting solves J's
/// transversality), so for `paper` its extremal is polished along the hitting set to c1's
/// minimum: by single shooting at the GA's step, then at the scenario's dt (as the screen's
/// hits are; directly at dt where the GA's step misses it), and by multiple shooting
/// ([`descended_by_nodes`]) where only its nodes fly it or that polish sticks; taken where
/// feasible and of lower c1. Until 2026-12-25 it was taken as it came: two held-out
/// two-vehicle crossings' `paper` answers were the homotopy's J-minimum, c1 200.743496 and
/// 149.539178, where c1 descends to 200.348157 and 149.531903 along their hitting sets.
fn as_selected(pb: &Problem, opts: &Options, a: Answer, evaluations: &mut u64) -> Answer {
    if opts.select != Select::Paper || opts.past_deadline() {
        return a;
    }
    let single = a.nodes.is_none().then(|| {
        let rough = opts.at_ga_step(pb);
        let near = polish(&rough, &a.params, Select::Paper, Budget::rounds(ROUNDS), opts.deadline);
        *evaluations += near.evaluations;
        let (from, budget) = if feasible(&rough, &near.outcome) && !near.stuck && opts.ga_coarsen > 1 {
            (near.params, Budget::from_minimum())
        } else {
            (a.params, Budget::rounds(ROUNDS))
        };
        let fine = polish(pb, &from, Select::Paper, budget, opts.deadline);
        *evaluations += fine.evaluations;
        fine
    });
    let descended = match single {
        Some(fine) if !fine.stuck => Some(Answer { params: fine.params, outcome: fine.outcome, nodes: None }),
        _ => {
            let sol = match &a.nodes {
                Some(nodes) => Some(nodes.solution(pb, &a.params)),
                None => multiple::Solution::along(pb, &a.params, multiple::CELLS_PER_SEGMENT),
            };
            sol.and_then(|s| descended_by_nodes(pb, s, Select::Paper, opts.deadline, evaluations))
                .map(|s| Answer::of(pb, s))
        }
    };
    match descended {
        Some(d) if feasible(pb, &d.outcome) && d.outcome.c1 < a.outcome.c1 => d,
        _ => a,
    }
}

/// The selected cost descended along the hitting set by multiple shooting from `start` (a
/// layout over `pb`, `multiple::Solution::along` or an answer's nodes): solved with its shares
/// held, then `shares::descend`. For a point where the single-shooting polish sticks
/// (`polish::Polished::stuck`): over rough ground a shot's misses move by up to 1e8 ft per
/// radian, and the polish there takes no step, but segments of a few cells each are
/// near-linear again (a held-out two-vehicle Cumberland crossing's `paper` answer was a
/// stuck hit, c1 281.745918, which this takes to 280.971198; its `cost` answer's own point
/// was at c1 281.330686). `None` where the held solve does not converge to a feasible
/// extremal.
fn descended_by_nodes(
    pb: &Problem,
    start: multiple::Solution,
    select: Select,
    deadline: Option<std::time::Instant>,
    evaluations: &mut u64,
) -> Option<multiple::Solution> {
    let held = start.with_free_shares(false).solve_with(pb, evaluations, multiple::Effort::FROM_GUESS)?;
    if !feasible(pb, &held.outcome) {
        return None;
    }
    Some(shares::descend(pb, &held, select, deadline, evaluations))
}

/// A finished polish at the scenario's dt as an answer: where it stuck, descended by
/// multiple shooting instead ([`descended_by_nodes`]) where that is lower.
fn unstuck(pb: &Problem, opts: &Options, p: Params, o: Outcome, stuck: bool, evaluations: &mut u64) -> Answer {
    let score = |o: &Outcome| objective(pb, o, opts.select);
    let descended = (stuck && feasible(pb, &o) && !pb.terrain.is_flat && !opts.past_deadline())
        .then(|| multiple::Solution::along(pb, &p, multiple::CELLS_PER_SEGMENT))
        .flatten()
        .and_then(|s| descended_by_nodes(pb, s, opts.select, opts.deadline, evaluations))
        .map(|s| Answer::of(pb, s))
        .filter(|a| feasible(pb, &a.outcome) && score(&a.outcome) < score(&o));
    descended.unwrap_or(Answer { params: p, outcome: o, nodes: None })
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
    /// GA flights the early stop ended (`kernel::prune`).
    pub pruned: u64,
    /// Best shooting cost after each generation.
    pub history: Vec<f64>,
    /// Where the search stopped short of its full budget, and why.
    pub stopped: Vec<String>,
    /// When the roughness homotopy ran: the finest extra smoothing σ (scenario units) at
    /// which it followed a feasible extremal (0: the scenario's own terrain), or `None` when
    /// even its coarsest terrain gave none.
    pub smoothing_reached: Option<Option<f64>>,
    /// Wall seconds of each phase.
    pub phases: Phases,
    /// The multiple-shooting nodes the answer flies through (`multiple`), where its single
    /// shot does not reproduce it (rough ground); `None` for a single-shot answer.
    pub nodes: Option<multiple::Nodes>,
}

/// Wall seconds of a plan's phases (result.json `phase_seconds`).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Phases {
    pub ga: f64,
    pub screen: f64,
    pub polish: f64,
    /// The continuations in W and in the terrain's roughness (0 when not run).
    pub homotopy: f64,
}

/// The GA's basins shot onto the hitting manifold: the first stage of [`plan`].
pub struct Basins {
    /// The screened candidates that hit, by the selected cost there (charged for broken
    /// inequalities), with their genes on the manifold.
    pub on_manifold: Vec<(f64, Vec<f64>)>,
    /// The candidates screened: the seeds, then the GA's distinct picks.
    pub picked: Vec<Vec<f64>>,
    pub evaluations: u64,
    pub pruned: u64,
    pub history: Vec<f64>,
    pub stopped: Vec<String>,
    pub phases: Phases,
}

impl Basins {
    /// Up to `k` distinct starts for a polish: the best distinct shot points, then (when
    /// shots failed) the GA's picks.
    pub fn starts(&self, k: usize) -> Vec<Vec<f64>> {
        let mut starts: Vec<Vec<f64>> = Vec::new();
        for g in self.on_manifold.iter().map(|(_, g)| g).chain(self.picked.iter()) {
            if starts.len() == k {
                break;
            }
            if starts.iter().all(|s| distance(s, g) > 0.05) {
                starts.push(g.clone());
            }
        }
        starts
    }

    /// `seeds` screened at `coarse` (a problem at the GA's step) with no GA: the hits ranked
    /// by `select`'s cost there.
    pub fn screened(coarse: &Problem, seeds: Vec<Vec<f64>>, select: Select) -> Basins {
        let (on_manifold, evaluations) = screen_hits(coarse, &seeds, select);
        Basins {
            on_manifold,
            picked: seeds,
            evaluations,
            pruned: 0,
            history: Vec::new(),
            stopped: Vec::new(),
            phases: Phases::default(),
        }
    }
}

/// Runs the GA (its first island started from `seeds`, genes such as
/// [`crate::problem::value::decoupled_genes`]) and the screen; deterministic for a seed on a
/// backend.
pub fn basins(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
    progress: &mut (impl FnMut(Progress) + Send),
) -> Result<Basins> {
    let coarse = opts.at_ga_step(pb);
    // Seeds of another vehicle count (none are made so, but a caller could) are left out.
    let seeds_in: Vec<Vec<f64>> =
        seeds.iter().filter(|g| g.len() == 2 * pb.scenario.vehicles.len() - 1).cloned().collect();
    let clock = std::time::Instant::now();
    let mut phases = Phases::default();
    let lap = |into: &mut f64, since: &mut f64| {
        let now = clock.elapsed().as_secs_f64();
        *into += now - *since;
        *since = now;
    };
    let mut since = 0.0;
    let n = pb.scenario.vehicles.len();
    // One vehicle: the scan of its one unknown replaces the GA (`scan`).
    let ga::Islands { ranked, evaluations, history, stopped, pruned, .. } = if n == 1 {
        let (basins, evaluations) = scan::basins(&coarse, ev, opts)?;
        let history = basins.first().map(|b| b.0).into_iter().collect();
        ga::Islands { ranked: vec![basins], evaluations, history, stopped: None, steps: 0, pruned: 0 }
    } else {
        ga::evolve(&coarse, ev, opts, &seeds_in, progress)?
    };
    lap(&mut phases.ga, &mut since);
    let stopped: Vec<String> = stopped.into_iter().collect();
    // The seeds themselves are screened, whatever the GA made of them (below). Screening: up
    // to `screen` distinct candidates (each island's best, then the next best of the islands
    // in turn, none within 0.05 of another) are shot onto
    // the hitting manifold at the GA's dt and ranked by the selected cost there, the measure
    // the answer is chosen by; near the hitting set the GA's ranking still mixes misses with
    // cost.
    let mut picked: Vec<Vec<f64>> = seeds_in;
    let mut cursor = vec![0usize; ranked.len()];
    // One vehicle: every basin of the scan (up to SCAN_SCREENED; its shots are cheap). Past
    // one, `screen` of the GA's picks beyond the seeds: over terrain the route seeds alone
    // outnumber the screen (65 for two vehicles, 133 for three): were the seeds counted in
    // it, no GA pick would be screened there, the GA's work unused where the seeds miss the
    // best basin (README, "Value functions").
    let want = if n == 1 { SCAN_SCREENED } else { opts.screen.max(opts.polish).max(1) + picked.len() };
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
    // The seeds are screened whatever the picks hit, so whether they are is the same on every
    // seed: their hits over the scenario's terrain hold basins the homotopy's do not (until
    // 2026-12-25 one or two vehicles skipped them where the picks hit sparsely; a held-out
    // two-vehicle Cumberland crossing then gave 289.998888 on seed 1, where a pick hit below
    // the homotopy's answer, and the homotopy's 293.205182 on seeds 2-6; with the seeds
    // 286.361493 on both seeds tried; README, "Value functions").
    let mut found = Basins { on_manifold: Vec::new(), picked, evaluations, pruned, history, stopped, phases };
    if opts.past_deadline() {
        found.stopped.push("screen skipped by --time-limit".into());
    } else {
        let (hits, e) = screen_hits(&coarse, &found.picked, opts.select);
        (found.on_manifold, found.evaluations) = (hits, found.evaluations + e);
    }
    lap(&mut found.phases.screen, &mut since);
    Ok(found)
}

/// Where no plan met the scenario's arrival gaps: the plan with only the orders they imply,
/// followed to them (`gaps::continue_in_gaps`). The answer, with the finest σ that plan's
/// roughness homotopy reached (where it ran); the evaluations; a note for `stopped`.
#[allow(clippy::type_complexity)]
fn meet_gaps(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
) -> Result<(Option<(Answer, Option<Option<f64>>)>, u64, String)> {
    // Without a W continuation of its own: where the search and the roughness homotopy find
    // no ordered plan, the W continuation below runs on the scenario itself (a one-target
    // case whose gap is 58 s from its alone arrivals: 92.6 s to infeasible with it).
    let ordered = plan(&pb.gaps_as_orders(), ev, &Options { w_continuation: false, ..*opts }, seeds, |_| {})?;
    if !ordered.feasible {
        let note = "no continuation in the gaps' seconds: the plan with their orders only is infeasible too";
        return Ok((None, ordered.evaluations, note.into()));
    }
    let met = gaps::continue_in_gaps(pb, &ordered, opts.deadline);
    let own: Vec<String> = met.from.iter().map(|g| format!("{g:.2}")).collect();
    let own = own.join(", ");
    let evaluations = ordered.evaluations + met.evaluations;
    let note = match (&met.answer, &met.not_started) {
        (Some(_), _) => format!("no search met the arrival gaps; they were met by a continuation in their seconds from the plan with their orders only (its own gaps: {own} s)"),
        (None, Some(why)) => format!("no continuation in the gaps' seconds: {why} (its own gaps: {own} s)"),
        (None, None) => format!(
            "the continuation in the gaps' seconds from the plan with their orders only (its own gaps: {own} s) stopped {:.0} % of the way",
            100.0 * met.reached
        ),
    };
    Ok((met.answer.map(|a| (a, ordered.smoothing_reached)), evaluations, note))
}

/// Screened candidates polished: past two vehicles fewer (16/n, at least 2), a polish on
/// the (n − 1)-dimensional hitting set of n vehicles costing more with n.
fn polish_seeds(n: usize, opts: &Options) -> usize {
    if n > 2 { opts.polish.min((16 / n).max(2)) } else { opts.polish }.max(1)
}

/// Whether `hits` screened candidates of `n` vehicles are too few for single shooting to
/// sample the hitting set (see [`plan`]): fewer than twice the seeds the polish takes, or
/// for one vehicle (its heading scan sees every route a single shot flies) none.
fn sparse(n: usize, hits: usize, polish_seeds: usize) -> bool {
    if n == 1 {
        hits == 0
    } else {
        hits < 2 * polish_seeds
    }
}

/// `xs` shot onto the hitting manifold at `coarse` (`shoot::screen_all`): the hits by the
/// selected cost there, cheapest first, and the evaluations spent.
fn screen_hits(coarse: &Problem, xs: &[Vec<f64>], select: Select) -> (Vec<(f64, Vec<f64>)>, u64) {
    let mut hits = Vec::new();
    let mut evaluations = 0;
    for (r, e) in screen_all(coarse, xs, select) {
        evaluations += e;
        hits.extend(r);
    }
    hits.sort_by(|a, b| a.0.total_cmp(&b.0));
    (hits, evaluations)
}

/// Runs the GA and the screen ([`basins`]) and the polish, then where nothing is feasible
/// the homotopies; deterministic for a seed on a backend. Over terrain with `rough_first`, or
/// past two vehicles with `--select cost`, the roughness homotopy runs first, and the rest
/// only where it finds no feasible answer.
pub fn plan(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
    progress: impl FnMut(Progress) + Send,
) -> Result<Plan> {
    plan_seeded(pb, ev, opts, seeds, |_| Ok((Vec::new(), 0)), progress)
}

/// [`plan`] with seeds beside `seeds` that `more` makes on the evaluator (the clouds of
/// `cloud::ValueSeeds`), with the evaluations they take, only where the single-shooting
/// search runs: a plan that starts with the roughness homotopy and ends there spends none on
/// them (two clouds of 256 flights at the GA's step about each base: up to 7 bases for three
/// vehicles, 9 for four).
pub fn plan_seeded(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
    more: impl FnOnce(&mut Evaluator) -> Result<(Vec<Vec<f64>>, u64)>,
    progress: impl FnMut(Progress) + Send,
) -> Result<Plan> {
    let search = |ev: &mut Evaluator, rough_reached: Option<Option<f64>>| -> Result<Plan> {
        let (more, evaluations) = more(ev)?;
        let all: Vec<Vec<f64>> = seeds.iter().chain(&more).cloned().collect();
        let mut p = plan_direct(pb, ev, opts, &all, progress, rough_reached)?;
        p.evaluations += evaluations;
        Ok(p)
    };
    // Past two vehicles over terrain, for `cost`: the homotopy (every extremal of its
    // coarsest start followed down) gave the plan's J, or one below it, on 25 of the 26
    // held-out three- and four-vehicle crossings where it reached the scenario's terrain
    // (draws 2415, 2416, 2420; 0.7 % above single shooting's on the other), while the GA, the
    // screen and the polish beside it took 5-42 s of their 15-147 s (README, "Value
    // functions"). Its start has no GA of its own, so its answer is the same on every seed.
    // Not for `paper`: the homotopy follows J's minimum, a start for c1's descent only, and
    // single shooting's c1 polish finds basins it does not (a held-out four-vehicle N00E011
    // crossing: c1 212.19 against 217.52).
    let past_two = pb.scenario.vehicles.len() > 2 && opts.select == Select::Cost;
    if !(opts.homotopy && (opts.rough_first || past_two) && !pb.terrain.is_flat) {
        return search(ev, None);
    }
    let clock = std::time::Instant::now();
    // No GA of its own: where it finds nothing, the search below runs one.
    let r = roughness::continue_in_roughness(pb, ev, &Options { homotopy: false, ..*opts }, roughness::Start::Seeded)?;
    let seconds = clock.elapsed().as_secs_f64();
    let why = if opts.rough_first {
        "the roughness homotopy ran first: a vehicle's alone route needed it (no single shot flies it over this terrain)"
    } else {
        "the roughness homotopy ran first (past two vehicles over real terrain, --select cost)"
    };
    if let Some(a) = r.answer.filter(|a| feasible(pb, &a.outcome)) {
        let mut evaluations = r.evaluations;
        let a = as_selected(pb, opts, a, &mut evaluations);
        // Its seconds, where it polished (`paper`).
        let polish = if evaluations > r.evaluations { clock.elapsed().as_secs_f64() - seconds } else { 0.0 };
        return Ok(Plan {
            params: a.params,
            outcome: a.outcome,
            feasible: true,
            evaluations,
            pruned: 0,
            history: Vec::new(),
            stopped: vec![format!("{why}; the single-shooting search was not run")],
            smoothing_reached: Some(r.reached),
            phases: Phases { homotopy: seconds, polish, ..Phases::default() },
            nodes: a.nodes,
        });
    }
    let mut p = search(ev, Some(r.reached))?;
    p.evaluations += r.evaluations;
    p.phases.homotopy += seconds;
    p.stopped.push(format!("{why} and found no feasible answer"));
    // What it reached, as where it runs beside the search.
    if p.smoothing_reached.is_none() {
        p.smoothing_reached = Some(r.reached);
    }
    Ok(p)
}

/// [`plan`]'s single-shooting search and then the homotopies (the roughness one unless
/// `rough_reached` says it ran already, with the finest σ it reached; over real terrain
/// before the polish where fewer screened candidates hit than twice the seeds the polish
/// takes).
fn plan_direct(
    pb: &Problem,
    ev: &mut Evaluator,
    opts: &Options,
    seeds: &[Vec<f64>],
    mut progress: impl FnMut(Progress) + Send,
    rough_reached: Option<Option<f64>>,
) -> Result<Plan> {
    let clock = std::time::Instant::now();
    let n = pb.scenario.vehicles.len();
    let homotopy_may_run = opts.homotopy && rough_reached.is_none() && !pb.terrain.is_flat;
    let mut found = basins(pb, ev, opts, seeds, &mut progress)?;
    let (mut evaluations, mut stopped, mut phases) =
        (found.evaluations, std::mem::take(&mut found.stopped), found.phases);
    let lap = |into: &mut f64, since: &mut f64| {
        let now = clock.elapsed().as_secs_f64();
        *into += now - *since;
        *since = now;
    };
    let mut since = clock.elapsed().as_secs_f64();
    let polish_seeds = polish_seeds(n, opts);
    // Where fewer screened candidates hit over real terrain than twice the seeds the polish
    // takes, the hitting set is too sparse for single shooting to sample, and the roughness
    // homotopy runs first. With none hit, the polish from the GA's picks ended infeasible in
    // every case traced (8 of 8: the alone paths over davos and its variants, and one pair);
    // with a few, it ended in a worse optimum than the homotopy's in every case traced
    // (README, "Value functions": 0.5–4.5 %; with up to twice its seeds, the three-vehicle
    // N00E011 crossing's cost seed 3 and dem-hills' paper seed 1). Where the homotopy finds a
    // feasible answer, the hits that cost less there are polished still, and the cheaper
    // answer taken: a polish descends from its hit, so one of them beats it (a hit above it
    // may descend below it too, by up to 5 % in the polishes traced, but none of the sparse
    // screens' did).
    //
    // Over real terrain the homotopy runs beside the search whatever the screen hit, its
    // answer one more candidate: single shooting's basins need not include the best
    // (gabon-crossing and cumberland-crossing: 2.6 % and 16 % lower with it; held-out
    // three-vehicle crossings: 0.1–2.4 %, and seeds that disagreed then agree; README, "Value
    // functions"), nor need the homotopy's (two held-out three-vehicle crossings: 0.6 % and
    // 1.2 % above single shooting's), so neither alone. Its start screens the route seeds
    // with no GA of its own (`roughness::Start::Seeded`), the same on every seed: beside a
    // sparse screen too, where a GA there left the seeds of the three-vehicle N00E011
    // crossing 0.05 % apart (seeds 4 and 7; README, "Value functions").
    let mut smoothing_reached = None;
    let inner = Options { homotopy: false, ..*opts };
    let sparse = sparse(n, found.on_manifold.len(), polish_seeds);
    // One vehicle (an alone path): only where its heading scan hit nothing.
    let beside = n > 1;
    let mut homotopy_answer: Option<Answer> = None;
    if homotopy_may_run && (sparse || beside) && !opts.past_deadline() {
        let r = roughness::continue_in_roughness(pb, ev, &inner, roughness::Start::Seeded)?;
        evaluations += r.evaluations;
        smoothing_reached = Some(r.reached);
        lap(&mut phases.homotopy, &mut since);
        if let Some(a) = r.answer.filter(|a| feasible(pb, &a.outcome)) {
            let spent = evaluations;
            let a = as_selected(pb, opts, a, &mut evaluations);
            if evaluations > spent {
                lap(&mut phases.polish, &mut since);
            }
            // Only the hits that may descend below the homotopy's answer are polished (not the
            // GA's picks that missed): beside a screen that hit enough, those within
            // DESCENT_MARGIN above it.
            let margin = if sparse { 0.0 } else { DESCENT_MARGIN };
            let bar = objective(pb, &a.outcome, opts.select) * (1.0 + margin);
            found.on_manifold.retain(|(c, _)| *c < bar);
            found.picked.clear();
            if found.on_manifold.is_empty() {
                return Ok(Plan {
                    params: a.params,
                    outcome: a.outcome,
                    feasible: true,
                    evaluations,
                    pruned: found.pruned,
                    history: found.history,
                    stopped,
                    smoothing_reached,
                    phases,
                    nodes: a.nodes,
                });
            }
            homotopy_answer = Some(a);
        }
    }
    let rough = opts.at_ga_step(pb);
    let starts = found.starts(polish_seeds);
    // The polish in two stages: every seed is shot and takes SCOUT_ROUNDS rounds, which show
    // its basin; the FINISHED best of them by score go on, up to ROUNDS (for two vehicles
    // this gave the same J as polishing all eight to the end on both paper cases, seeds
    // 1–6, the screen and polish taking 0.9 s instead of 1.5 s on case 1). The scouting,
    // and the finishing up to its last rounds, run at the GA's step (`ga_coarsen` × dt:
    // the RK4 error there, ≲ 0.4 s at 8 × dt, moves the optimum far less than the basins
    // differ); the finished points then polish again at the scenario's dt (a few rounds on
    // the paper cases and most tiles; over the rough LTP tiles up to the smaller budget of
    // `Budget::from_minimum`), so the answer is the scenario-dt extremal as before. Each
    // polish runs independently, in parallel; the results are taken in seed order, so the
    // answer does not depend on the thread count. Progress is reported as each polish
    // finishes.
    let score_at = |at: &Problem, o: &Outcome| objective(at, o, opts.select) + if feasible(at, o) { 0.0 } else { 1e9 };
    let score = |o: &Outcome| score_at(pb, o);
    let two_steps = opts.ga_coarsen > 1;
    // Past two vehicles every seed is polished to the end (the Newton polish on a hitting set
    // of N − 1 dimensions is where those cases find their J; they polish 16/N seeds).
    let finished = if n > 2 { starts.len() } else { FINISHED.min(starts.len()) };
    // Of those, the FINISHED best at the GA's step go on to the scenario's dt.
    let at_dt = FINISHED.min(finished);
    let total = starts.len() + finished + if two_steps { at_dt } else { 0 };
    progress(Progress::Polish(0, total));
    let done = std::sync::Mutex::new((0usize, &mut progress));
    let run = |at: &Problem, seeds: &[Params], budget: Budget| -> Vec<Polished> {
        use rayon::prelude::*;
        seeds
            .par_iter()
            .map(|p| {
                let r = polish(at, p, opts.select, budget, opts.deadline);
                let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
                d.0 += 1;
                let k = d.0;
                (d.1)(Progress::Polish(k, total));
                r
            })
            .collect()
    };
    let scouted = run(&rough, &starts.iter().map(|g| from_genes(g)).collect::<Vec<_>>(), Budget::rounds(SCOUT_ROUNDS));
    let mut order: Vec<usize> = (0..scouted.len()).collect();
    order.sort_by(|&a, &b| score_at(&rough, &scouted[a].outcome).total_cmp(&score_at(&rough, &scouted[b].outcome)));
    let mut go_on: Vec<usize> = Vec::new();
    for &k in &order {
        let g = genes::genes(&scouted[k].params);
        if go_on.len() < finished && go_on.iter().all(|&j| distance(&genes::genes(&scouted[j].params), &g) > 1e-6) {
            go_on.push(k);
        }
    }
    evaluations += scouted.iter().map(|s| s.evaluations).sum::<u64>();
    let chosen: Vec<Answer> = if two_steps {
        let near = run(&rough, &go_on.iter().map(|&k| scouted[k].params).collect::<Vec<_>>(), Budget::rounds(ROUNDS));
        evaluations += near.iter().map(|s| s.evaluations).sum::<u64>();
        // The GA's step ranks the finished basins as the scenario's dt does (held-out
        // three-vehicle gabon crossing: J at 8 × dt within 0.07 of J at dt, 3.4e-4, the
        // basins 1–3 % apart), and a polish at dt costs `ga_coarsen` × as much per
        // evaluation, so only the FINISHED best are polished again at dt.
        let mut best_near: Vec<usize> = (0..near.len()).collect();
        best_near.sort_by(|&a, &b| score_at(&rough, &near[a].outcome).total_cmp(&score_at(&rough, &near[b].outcome)));
        best_near.truncate(at_dt);
        // A minimum at the GA's step moves at dt by the step's error only: a smaller budget
        // (`Budget::from_minimum`).
        let fine = run(pb, &best_near.iter().map(|&i| near[i].params).collect::<Vec<_>>(), Budget::from_minimum());
        evaluations += fine.iter().map(|s| s.evaluations).sum::<u64>();
        let mut chosen = Vec::new();
        let mut best_at_dt = f64::INFINITY;
        for (&i, Polished { params: p, outcome: o, stuck, .. }) in best_near.iter().zip(fine) {
            if feasible(pb, &o) {
                let answer = unstuck(pb, opts, p, o, stuck, &mut evaluations);
                best_at_dt = best_at_dt.min(score(&answer.outcome));
                chosen.push(answer);
                continue;
            }
            // A lost point that cannot beat an answer already found at dt (its cost at the
            // GA's step above that answer's by more than the step's error, ≲ 1e-4 of it) is
            // left lost: the rescue below costs seconds (coordinated-arrival's second point).
            // Past the --time-limit deadline no rescue starts either.
            if score_at(&rough, &near[i].outcome) > best_at_dt * (1.0 + 1e-3) || opts.past_deadline() {
                chosen.push(Answer { params: p, outcome: o, nodes: None });
                continue;
            }
            // The scenario's dt lost the point the GA's step converged to (its shot from there no
            // longer hits). First that flight is cut into nodes and solved at dt by multiple
            // shooting (`at_dt_by_nodes`: a few Jacobians where it converges). Failing that, the
            // scout's shot at dt is walked towards the lost point (`shoot::walk`, WALK_STEPS steps)
            // and polished from there within `Budget::rescue` (gabon-crossing `--select paper`: c1
            // 257.963159 after 576 evaluations at dt, where the scout polished at dt with the full
            // budget reached 257.963454 after 1675). Where the scout misses at dt too, the step is
            // halved down to dt, each time shooting from the last hit, and that point polished at
            // dt (the held-out three-vehicle gabon crossing: a 12.9-ft miss Gauss–Newton at dt did
            // not close).
            if let Some(s) = at_dt_by_nodes(pb, &rough, &near[i].params, opts.select, opts.deadline, &mut evaluations) {
                chosen.push(Answer { params: s.params, outcome: s.outcome.clone(), nodes: Some(s.nodes()) });
                continue;
            }
            let targets = shoot::Active::default();
            let walked = shoot::shoot_to(pb, &genes::genes(&scouted[go_on[i]].params), targets, 30, &mut evaluations)
                .map(|hit| shoot::walk(pb, hit, &genes::genes(&near[i].params), WALK_STEPS, targets, &mut evaluations));
            let mut tries = vec![Answer { params: p, outcome: o, nodes: None }];
            if let Some(hit) = walked {
                let r = polish(pb, &from_genes(&hit.x), opts.select, Budget::rescue(), opts.deadline);
                evaluations += r.evaluations;
                tries.push(Answer { params: r.params, outcome: r.outcome, nodes: None });
            }
            if !tries.iter().any(|t| feasible(pb, &t.outcome)) {
                let (stepped, e) = down_the_steps(pb, &near[i].params, opts.ga_coarsen);
                evaluations += e;
                let r = polish(pb, &stepped, opts.select, Budget::rounds(ROUNDS), opts.deadline);
                evaluations += r.evaluations;
                tries.push(Answer { params: r.params, outcome: r.outcome, nodes: None });
            }
            chosen.extend(tries.into_iter().min_by(|a, b| score(&a.outcome).total_cmp(&score(&b.outcome))));
        }
        chosen
    } else {
        let more = run(pb, &go_on.iter().map(|&k| scouted[k].params).collect::<Vec<_>>(), Budget::rounds(ROUNDS));
        evaluations += more.iter().map(|s| s.evaluations).sum::<u64>();
        // At the scenario's own dt every scout is an answer too; a finished polish that ends
        // worse than its scout keeps the scout.
        let mut chosen: Vec<Answer> =
            scouted.iter().map(|s| Answer { params: s.params, outcome: s.outcome.clone(), nodes: None }).collect();
        for (&k, Polished { params: p, outcome: o, stuck, .. }) in go_on.iter().zip(more) {
            if score(&o) <= score(&chosen[k].outcome) {
                chosen[k] = unstuck(pb, opts, p, o, stuck, &mut evaluations);
            }
        }
        chosen
    };
    drop(done);
    let chosen = chosen.into_iter().chain(homotopy_answer);
    // With the two steps only finished points are answers: they carry the scenario's dt (a
    // scout at the GA's step need not hit at it).
    let mut best: Option<(f64, Answer)> = None;
    for a in chosen {
        let s = score(&a.outcome);
        if best.as_ref().is_none_or(|b| s < b.0) {
            best = Some((s, a));
        }
    }
    let (_, Answer { mut params, mut outcome, mut nodes }) = best.expect("at least one candidate");
    if opts.past_deadline() {
        stopped.push("the polish was cut short by --time-limit: the answer is the best found so far".into());
    }
    lap(&mut phases.polish, &mut since);
    // The homotopies: over real terrain the roughness first (over davos' 10 m DEM the W
    // continuation spent 3 s finding nothing, single shooting being the obstacle there), then
    // W; over flat ground W only.
    // The roughness homotopy has run where this is `Some` (its finest σ, `None` in it where even
    // the coarsest solved nothing).
    let roughness_ran = rough_reached.or(smoothing_reached).is_some();
    if opts.homotopy && !roughness_ran && !feasible(pb, &outcome) && !opts.past_deadline() && !pb.terrain.is_flat {
        // The last resort: a GA of its own over the smoothed terrain too.
        let r = roughness::continue_in_roughness(pb, ev, &inner, roughness::Start::Searched)?;
        evaluations += r.evaluations;
        smoothing_reached = Some(r.reached);
        if let Some(a) = r.answer {
            let a = if feasible(pb, &a.outcome) { as_selected(pb, opts, a, &mut evaluations) } else { a };
            (params, outcome, nodes) = (a.params, a.outcome, a.nodes);
        }
    }
    // Where the roughness homotopy followed a feasible extremal but stopped short of the
    // scenario's terrain, the terrain is the obstacle: single shooting does not fly the routes
    // there, and the W continuation (single shooting over that terrain) finds nothing either
    // (over davos' crossing routes at 50 ft, with the homotopy capped at 40 steps, it ran
    // 150 s for nothing). Where even the coarsest σ solved nothing, W may be the obstacle.
    let short_of = match rough_reached.or(smoothing_reached) {
        Some(Some(sigma)) if sigma > 0.0 => Some(sigma),
        _ => None,
    };
    // Where nothing met the arrival gaps, the plan with only their orders is followed to them
    // (`gaps`); the W continuation runs where that finds nothing.
    if opts.homotopy && !feasible(pb, &outcome) && !opts.past_deadline() && !pb.scenario.requirements.gaps.is_empty() {
        let (met, e, note) = meet_gaps(pb, ev, opts, seeds)?;
        evaluations += e;
        stopped.push(note);
        if let Some((a, reached)) = met {
            (params, outcome, nodes, smoothing_reached) = (a.params, a.outcome, a.nodes, reached);
        }
    }
    if let Some(sigma) = short_of.filter(|_| opts.homotopy && !feasible(pb, &outcome)) {
        stopped.push(format!(
            "the W continuation was not run: the roughness homotopy stopped at σ = {sigma:.1} {} of extra smoothing, short of the scenario's terrain, which single shooting does not fly",
            pb.scenario.units
        ));
    }
    if opts.homotopy && opts.w_continuation && !feasible(pb, &outcome) && !opts.past_deadline() && short_of.is_none() {
        let (answer, e) = continuation::continue_in_w(pb, ev, &inner, seeds)?;
        evaluations += e;
        if let Some((p, o)) = answer {
            (params, outcome, nodes) = (p, o, None);
        }
    }
    lap(&mut phases.homotopy, &mut since);
    Ok(Plan {
        phases,
        params,
        feasible: feasible(pb, &outcome),
        outcome,
        evaluations,
        pruned: found.pruned,
        history: found.history,
        stopped,
        smoothing_reached,
        nodes,
    })
}
