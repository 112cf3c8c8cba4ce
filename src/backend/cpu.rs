//! CPU batch evaluation: every candidate of a population integrated in parallel (rayon),
//! chunk by chunk through the lane kernel (`kernel::lanes`), which gives the scalar kernel's
//! results bit for bit.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::kernel::{initial_state, integrate, lanes, Dynamics, Landed, Launch, Outcome, State};
use crate::problem::{Params, Problem, Settings};
use crate::real::Real;

/// Evaluates a population in precision T.
pub fn evaluate<T: lanes::LaneKernel>(pb: &Problem, pop: &[Params]) -> Vec<Outcome> {
    // Too few candidates for a block of lanes to beat single flights (the same bits either
    // way).
    if !through_lanes(pop.len()) {
        return scalar_tasks::<T>(pb, pop, 1, T::integrate_one);
    }
    let dy = Dynamics::<T>::of(pb);
    // Written in place, chunk by chunk: collecting a flat_map would hold every outcome twice
    // at the end (rayon concatenates per-chunk vectors).
    let mut out = vec![Outcome::new(dy.n); pop.len()];
    let chunk = chunk_len(pop.len(), rayon::current_num_threads());
    out.par_chunks_mut(chunk).zip(pop.par_chunks(chunk)).for_each(|(dst, chunk)| {
        let y0s: Vec<_> = chunk.iter().map(|p| initial_state::<T>(&pb.geom, p, pb.form)).collect();
        dst.copy_from_slice(&lanes::integrate(&dy, &y0s, &pb.settings));
    });
    out
}

/// Candidates per rayon task. A block of lanes idles at the end of its chunk until the
/// chunk's longest flight lands, so long chunks keep the lanes full (each lane flies ~chunk/16
/// candidates in a row); eight tasks per thread keep the threads balanced. A batch too small
/// for that many chunks of [`MIN_CHUNK`] is cut into fewer, a multiple of the threads, of
/// whole blocks as equal as can be: in chunks of `MIN_CHUNK` a screen's round of 192 trial
/// points ran as three tasks, eight blocks on one thread and four on the other. A batch of a
/// block or less stays one task (a block's step costs about the same however many of its
/// lanes fly). The results do not depend on it (every lane gives the scalar kernel's bits).
fn chunk_len(candidates: usize, threads: usize) -> usize {
    let threads = threads.max(1);
    let tasks = (candidates / MIN_CHUNK).clamp(threads, 8 * threads).next_multiple_of(threads);
    (candidates.div_ceil(lanes::L).div_ceil(tasks) * lanes::L).min(MAX_CHUNK)
}

/// A chunk's length where the batch fills eight tasks a thread: four 16-lane blocks at least
/// (smaller batches are cut into fewer tasks, above); at most 128 candidates per lane.
const MIN_CHUNK: usize = 64;
const MAX_CHUNK: usize = 2048;
/// Candidates from which a batch goes through the lane kernel on one thread: a block's step
/// costs about the same whatever its lanes hold, about as much as this many single flights'
/// steps, so a block holding fewer costs more per candidate-step than the scalar kernel
/// (README, "Value functions", measured on three vehicles in f64).
pub const LANES_FROM: usize = 8;

/// Whether a batch of `n` flights goes through the lane kernel rather than as single flights,
/// whichever ends first on the threads free for it. Called from inside the thread pool (a
/// polish beside others, a solve beside another), the other threads have work of their own
/// and the batch has its one thread: [`LANES_FROM`]. Called from outside, the other threads
/// idle until it ends, so its blocks of lanes, about `LANES_FROM` single flights each, are
/// set against its single flights spread over all of them (two threads: single flights up
/// to 15; a multiple-shooting residual's 8–9 segments had run as one block on one thread).
fn through_lanes(n: usize) -> bool {
    let free = if rayon::current_thread_index().is_some() { 1 } else { rayon::current_num_threads().max(1) };
    n > 0 && n.div_ceil(lanes::L).div_ceil(free) * LANES_FROM <= n.div_ceil(free)
}

/// Every candidate through the scalar kernel, in parallel (the reference the lane kernel and
/// the single flight's are checked against).
pub fn evaluate_scalar<T: Real>(pb: &Problem, pop: &[Params]) -> Vec<Outcome> {
    scalar_tasks::<T>(pb, pop, 16, |dy, y0, set| integrate(dy, y0, set, &mut ()))
}

/// Every candidate flown alone by `fly` (the scalar kernel or the single flight's), in
/// parallel tasks of at least `min_len`.
fn scalar_tasks<T: Real>(
    pb: &Problem,
    pop: &[Params],
    min_len: usize,
    fly: impl Fn(&Dynamics<T>, State<T>, &Settings) -> Outcome + Sync,
) -> Vec<Outcome> {
    let dy = Dynamics::<T>::of(pb);
    pop.par_iter()
        .with_min_len(min_len)
        .map(|p| fly(&dy, initial_state::<T>(&pb.geom, p, pb.form), &pb.settings))
        .collect()
}

/// One candidate in f64, a single flight (`lanes::LaneKernel::integrate_one`: the scalar
/// kernel's bits; the polish's evaluation).
pub fn evaluate_f64(pb: &Problem, p: &Params) -> Outcome {
    use lanes::LaneKernel;
    let o = f64::integrate_one(&Dynamics::<f64>::of(pb), initial_state::<f64>(&pb.geom, p, pb.form), &pb.settings);
    STEPS.fetch_add(o.steps, Ordering::Relaxed);
    o
}

/// Several candidates in f64 through the lane kernel, or too few for it ([`through_lanes`])
/// through the scalar kernel in parallel: the polish's and the screen's finite-difference and
/// trial points, evaluated together, with the same outcomes as [`evaluate_f64`] on each, bit
/// for bit.
pub fn evaluate_f64_batch(pb: &Problem, ps: &[Params]) -> Vec<Outcome> {
    let out = evaluate::<f64>(pb, ps);
    count_steps(&out);
    out
}

/// Flights from their start or resumed (the segments of multiple shooting) in f64 through
/// the lane kernel, or too few for it ([`through_lanes`]) as single flights, in parallel:
/// where each ended, as the scalar kernel's `Flight` would end it, bit for bit. Their steps
/// count as candidate-steps (resumed outcomes start their count at 0).
pub fn integrate_launches_f64(
    dy: &Dynamics<f64>,
    flights: &[Launch<f64>],
    set: &crate::problem::Settings,
) -> Vec<Landed<f64>> {
    // A block of lanes per task. A solve's segments span equal times (its Jacobian's launches,
    // column by column, a segment each), so a block flies them in one wave; a longer task
    // ends in a second wave of a few lanes, at a whole block's cost per step (tasks of a
    // quarter of a thread's share, 21 of a Jacobian's 174 launches, ran waves of 16 and 5).
    use lanes::LaneKernel;
    let out: Vec<Landed<f64>> = if through_lanes(flights.len()) {
        flights.par_chunks(lanes::L).flat_map_iter(|c| lanes::integrate_launches(dy, c, set)).collect()
    } else {
        flights.par_iter().map(|f| f64::fly_one(dy, f, set)).collect()
    };
    STEPS.fetch_add(out.iter().map(|l| l.out.steps).sum(), Ordering::Relaxed);
    out
}

/// RK4 steps of every candidate integrated through [`crate::backend::Evaluator::evaluate`] and
/// [`evaluate_f64`] (the GA, the screen, the shooting and the polish) in this process.
static STEPS: AtomicU64 = AtomicU64::new(0);

/// The candidate-steps counter: a plan reports its growth over the run (`candidate_steps`;
/// process-wide, so exact for the CLI, which runs one plan).
pub fn candidate_steps() -> u64 {
    STEPS.load(Ordering::Relaxed)
}

pub(crate) fn count_steps(outcomes: &[Outcome]) {
    STEPS.fetch_add(outcomes.iter().map(|o| o.steps).sum(), Ordering::Relaxed);
}

/// Steps integrated outside the batch evaluators (the segments of multiple shooting).
pub(crate) fn candidate_steps_add(steps: u64) {
    STEPS.fetch_add(steps, Ordering::Relaxed);
}
