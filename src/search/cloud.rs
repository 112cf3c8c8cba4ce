//! Clouds about the decoupled bases: over long routes on real terrain the miss is chaotic in
//! the initial values (gabon-crossing: a vehicle's cross-track moves ~2.5e7 ft per radian of
//! its heading), so a base's own shot lands nowhere and its basin was found only where the
//! GA's random draws fell into it (gabon-crossing's best basin, vehicle 1 last, on seeds 1-2
//! of 5). Sampled about each base on a fixed pattern (the same for every `--seed`), ranked by
//! the GA's objective at the GA's step, the best few distinct points of each cloud are added
//! to the seeds, so the screen shoots the same near-hits on every seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::genes::{distance, fanned, from_genes, is_share, route_bases};
use super::{objective, Options, Select};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::value::ValueField;
use crate::problem::Problem;

/// Points sampled about each base.
pub const CLOUD: usize = 256;
/// The best distinct points of each cloud kept as seeds.
pub const PICKS: usize = 4;
/// Half-widths of the cloud: headings (radians) and shares.
pub const SPREAD_PSI: f64 = 0.05;
pub const SPREAD_SHARE: f64 = 0.15;
/// Picks of one cloud at least this far apart (genes' distance).
const APART: f64 = 0.01;
/// The pattern's fixed seed: the clouds do not depend on `--seed`.
const PATTERN: u64 = 0x5eed_c10d;

/// The plan's seeds from the value functions `fields` of `pb`: each decoupled base
/// (`genes::route_bases`, computed once: the Early fields' fast marching is in them) with its
/// alternative routes (`genes::fanned`), then the best near-hits of its cloud
/// ([`cloud_seeds`]) unless the plan starts with the roughness homotopy (its smoothed terrain
/// has seeds of its own); and the evaluations the clouds spent.
pub fn value_seeds(
    pb: &Problem,
    fields: &[ValueField],
    ev: &mut Evaluator,
    opts: &Options,
) -> Result<(Vec<Vec<f64>>, u64)> {
    let bases = route_bases(pb, fields);
    let mut seeds = fanned(pb, &bases);
    if opts.rough_first {
        return Ok((seeds, 0));
    }
    let (picks, evaluations) = cloud_seeds(&opts.at_ga_step(pb), &bases, ev, opts.select)?;
    seeds.extend(picks);
    Ok((seeds, evaluations))
}

/// The best [`PICKS`] distinct points of a cloud about each of the decoupled `bases`
/// (`genes::route_bases`), evaluated on `ev` at `coarse` (the problem at the GA's step), and
/// the evaluations spent. Over flat ground (the bases' shots hit) and for one vehicle (the
/// heading scan sees every basin) none.
pub fn cloud_seeds(
    coarse: &Problem,
    bases: &[Vec<f64>],
    ev: &mut Evaluator,
    select: Select,
) -> Result<(Vec<Vec<f64>>, u64)> {
    if coarse.terrain.is_flat || coarse.scenario.vehicles.len() < 2 {
        return Ok((Vec::new(), 0));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(PATTERN);
    let mut points: Vec<Vec<f64>> = Vec::with_capacity(bases.len() * CLOUD);
    for b in bases {
        for _ in 0..CLOUD {
            let x: Vec<f64> = b
                .iter()
                .enumerate()
                .map(|(k, &v)| {
                    if is_share(b, k) {
                        (v + rng.gen_range(-SPREAD_SHARE..SPREAD_SHARE)).clamp(0.01, 0.99)
                    } else {
                        v + rng.gen_range(-SPREAD_PSI..SPREAD_PSI)
                    }
                })
                .collect();
            points.push(x);
        }
    }
    let params: Vec<_> = points.iter().map(|x| from_genes(x)).collect();
    let outcomes = ev.evaluate(coarse, &params)?;
    let score: Vec<f64> = outcomes.iter().map(|o| objective(coarse, o, select)).collect();
    let mut picks = Vec::new();
    for cloud in 0..bases.len() {
        let mut order: Vec<usize> = (cloud * CLOUD..(cloud + 1) * CLOUD).collect();
        order.sort_by(|&a, &b| score[a].total_cmp(&score[b]));
        let mut kept: Vec<Vec<f64>> = Vec::new();
        for i in order {
            if kept.len() == PICKS || !score[i].is_finite() {
                break;
            }
            if kept.iter().all(|k| distance(k, &points[i]) > APART) {
                kept.push(points[i].clone());
            }
        }
        picks.extend(kept);
    }
    Ok((picks, points.len() as u64))
}
