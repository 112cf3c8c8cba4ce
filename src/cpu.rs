//! CPU batch evaluation: every candidate of a population integrated in parallel (rayon).

use rayon::prelude::*;

use crate::dynamics::Dynamics;
use crate::extremal::{integrate, integrate_lanes, Outcome, Settings};
use crate::params::{Params, StartGeometry};
use crate::real::Real;

/// Evaluates a population in precision T: chunks of candidates in parallel (rayon), each
/// chunk by the structure-of-arrays kernel ([`crate::lanes`]) where it applies, else
/// [`LANES`](crate::extremal::LANES) candidates at a time ([`integrate_lanes`]); both give
/// the scalar reference kernel's results bit for bit.
pub fn evaluate<T: Real>(dy: &Dynamics<T>, geom: &StartGeometry, pop: &[Params], set: &Settings) -> Vec<Outcome> {
    // Written in place, chunk by chunk: collecting a flat_map would hold every outcome twice
    // at the end (rayon concatenates per-chunk vectors), 288 bytes per candidate more.
    let mut out = vec![Outcome::new(dy.n); pop.len()];
    let chunk = chunk_len(pop.len(), rayon::current_num_threads());
    out.par_chunks_mut(chunk).zip(pop.par_chunks(chunk)).for_each(|(dst, chunk)| {
        let y0s: Vec<_> = chunk.iter().map(|p| geom.initial_state::<T>(p, dy.form)).collect();
        let r = if crate::lanes::applies(dy) {
            crate::lanes::integrate(dy, &y0s, set)
        } else {
            integrate_lanes(dy, &y0s, set)
        };
        dst.copy_from_slice(&r);
    });
    out
}

/// Candidates per rayon task. A block of lanes idles at the end of its chunk until the
/// chunk's longest flight lands, so long chunks keep the lanes full (each lane flies ~chunk/16
/// candidates in a row); eight tasks per thread keep the threads balanced. The results do not
/// depend on it (every lane gives the scalar kernel's bits).
fn chunk_len(candidates: usize, threads: usize) -> usize {
    let per_task = candidates / (8 * threads.max(1));
    per_task.clamp(MIN_CHUNK, MAX_CHUNK).next_multiple_of(crate::lanes::L)
}

/// Four 16-lane blocks at least; at most 128 candidates per lane.
const MIN_CHUNK: usize = 64;
const MAX_CHUNK: usize = 2048;

pub fn evaluate_scalar<T: Real>(
    dy: &Dynamics<T>,
    geom: &StartGeometry,
    pop: &[Params],
    set: &Settings,
) -> Vec<Outcome> {
    pop.par_iter().with_min_len(16).map(|p| integrate(dy, geom.initial_state::<T>(p, dy.form), set, &mut ())).collect()
}
