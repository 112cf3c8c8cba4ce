//! Clouds about the decoupled bases: over long routes on real terrain the miss is chaotic in
//! the initial values (gabon-crossing: a vehicle's cross-track moves ~2.5e7 ft per radian of
//! its heading), so a base's own shot lands nowhere and its basin was found only where the
//! GA's random draws fell into it (gabon-crossing's best basin, vehicle 1 last, on seeds 1-2
//! of 5). Sampled about each base on a fixed pattern (the same for every `--seed`), a narrow
//! cloud and a wide one, ranked by the GA's objective at the GA's step, the best few distinct
//! points of each cloud are added to the seeds, so the screen shoots the same near-hits on
//! every seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::genes::{distance, fanned, from_genes, is_share, route_bases};
use super::{objective, Options, Select};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::value::ValueField;
use crate::problem::Problem;

/// Points sampled about each base, at each of the [`SPREADS`].
pub const CLOUD: usize = 256;
/// The best distinct points of each cloud kept as seeds.
pub const PICKS: usize = 4;
/// Half-widths of the clouds about each base: headings (radians), shares. The narrow one
/// finds basins next to a base (gabon-crossing's, 0.007 rad from it); the wide one those a
/// neighbouring valley away (a held-out two-vehicle N44W072 crossing, 0.05 rad out: `paper`
/// seeds 2, 5, 7 of 1-8 missed it). Either alone lost answers the other found (a held-out
/// Cumberland crossing: J 1.3 % higher with the wide cloud alone; README, "Value
/// functions").
pub const SPREADS: [(f64, f64); 2] = [(0.05, 0.15), (0.1, 0.15)];
/// Picks at least this far apart (genes' distance), those of other clouds too.
const APART: f64 = 0.01;
/// The pattern's fixed seed: the clouds do not depend on `--seed`.
const PATTERN: u64 = 0x5eed_c10d;

/// The plan's seeds from the value functions of its problem: each decoupled base
/// (`genes::route_bases`, computed once: the Early fields' fast marching is in them) with its
/// alternative routes (`genes::fanned`), and the bases, about which [`ValueSeeds::clouds`]
/// samples where the single-shooting search runs (`search::plan_seeded`).
pub struct ValueSeeds {
    pub routes: Vec<Vec<f64>>,
    bases: Vec<Vec<f64>>,
}

impl ValueSeeds {
    /// The seeds of `pb` from its value functions `fields`.
    pub fn new(pb: &Problem, fields: &[ValueField]) -> ValueSeeds {
        let bases = route_bases(pb, fields);
        ValueSeeds { routes: fanned(pb, &bases), bases }
    }

    /// The best near-hits of the clouds about the bases ([`cloud_seeds`]), none where the plan
    /// starts with the roughness homotopy for an alone route's sake (its smoothed terrain has
    /// seeds of its own), and the evaluations they spent.
    pub fn clouds(&self, pb: &Problem, ev: &mut Evaluator, opts: &Options) -> Result<(Vec<Vec<f64>>, u64)> {
        if opts.rough_first {
            return Ok((Vec::new(), 0));
        }
        cloud_seeds(&opts.at_ga_step(pb), &self.bases, ev, opts.select)
    }
}

/// The best [`PICKS`] distinct points of each cloud about the decoupled `bases`
/// (`genes::route_bases`) at each of the [`SPREADS`] ([`cloud_seeds_at`]).
pub fn cloud_seeds(
    coarse: &Problem,
    bases: &[Vec<f64>],
    ev: &mut Evaluator,
    select: Select,
) -> Result<(Vec<Vec<f64>>, u64)> {
    cloud_seeds_at(coarse, bases, ev, select, &SPREADS)
}

/// The best [`PICKS`] distinct points (apart from every pick before them) of a cloud about
/// each of the decoupled `bases` at each of the `spreads` (heading, share), the clouds of
/// the first spread first, evaluated on `ev` at `coarse` (the problem at the GA's step), and
/// the evaluations spent. Over flat ground (the bases' shots hit) and for one vehicle (the
/// heading scan sees every basin) none.
pub fn cloud_seeds_at(
    coarse: &Problem,
    bases: &[Vec<f64>],
    ev: &mut Evaluator,
    select: Select,
    spreads: &[(f64, f64)],
) -> Result<(Vec<Vec<f64>>, u64)> {
    if coarse.terrain.is_flat || coarse.scenario.vehicles.len() < 2 {
        return Ok((Vec::new(), 0));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(PATTERN);
    let mut points: Vec<Vec<f64>> = Vec::with_capacity(spreads.len() * bases.len() * CLOUD);
    for &(spread_psi, spread_share) in spreads {
        for b in bases {
            for _ in 0..CLOUD {
                let x: Vec<f64> = b
                    .iter()
                    .enumerate()
                    .map(|(k, &v)| {
                        if is_share(b, k) {
                            (v + rng.gen_range(-spread_share..spread_share)).clamp(0.01, 0.99)
                        } else {
                            v + rng.gen_range(-spread_psi..spread_psi)
                        }
                    })
                    .collect();
                points.push(x);
            }
        }
    }
    let params: Vec<_> = points.iter().map(|x| from_genes(x)).collect();
    let outcomes = ev.evaluate(coarse, &params)?;
    let score: Vec<f64> = outcomes.iter().map(|o| objective(coarse, o, select)).collect();
    let mut picks: Vec<Vec<f64>> = Vec::new();
    for cloud in 0..points.len() / CLOUD {
        let mut order: Vec<usize> = (cloud * CLOUD..(cloud + 1) * CLOUD).collect();
        order.sort_by(|&a, &b| score[a].total_cmp(&score[b]));
        let mut kept = 0;
        for i in order {
            if kept == PICKS || !score[i].is_finite() {
                break;
            }
            if picks.iter().all(|k| distance(k, &points[i]) > APART) {
                picks.push(points[i].clone());
                kept += 1;
            }
        }
    }
    Ok((picks, points.len() as u64))
}
