//! The search's coordinates (PROBLEM.md §6, §10): a candidate's genes are its first n − 1
//! costate shares, then its n headings — (s, ψ1, ψ2) for two vehicles, ψ alone for one —
//! wrapped onto the GA box (shares on the open simplex, angles on the circle), and the
//! distance between two of them; and the seeds the value functions give (`route_seeds_fanned`).

use std::f64::consts::PI;

use crate::problem::value::{decoupled_genes, decoupled_genes_with_last, fields_as, Role, ValueField};
use crate::problem::{Params, Problem};

/// The vehicle count of a genome (2n − 1 genes).
pub fn vehicles(g: &[f64]) -> usize {
    g.len().div_ceil(2)
}

/// Whether gene k is a share (else a heading).
pub fn is_share(g: &[f64], k: usize) -> bool {
    k + 1 < vehicles(g)
}

pub fn genes(p: &Params) -> Vec<f64> {
    let n = p.n;
    p.shares[..n - 1].iter().chain(&p.psi[..n]).copied().collect()
}

/// The smallest share a genome maps to (each vehicle keeps a positive costate).
const SHARE_FLOOR: f64 = 1e-4;

pub fn from_genes(g: &[f64]) -> Params {
    let n = vehicles(g);
    let mut shares: Vec<f64> = g[..n - 1].iter().map(|s| s.clamp(SHARE_FLOOR, 1.0 - SHARE_FLOOR)).collect();
    // Three or more vehicles: the last share is 1 − the others', so they must sum below 1.
    let sum: f64 = shares.iter().sum();
    if n > 2 && sum > 1.0 - SHARE_FLOOR {
        shares.iter_mut().for_each(|s| *s *= (1.0 - SHARE_FLOOR) / sum);
    }
    let psi: Vec<f64> = g[n - 1..].iter().map(|&a| wrap(a)).collect();
    Params::new(&shares, &psi)
}

pub fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Distance in the box: angles on the circle, shares scaled to the angles' range.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(k, (x, y))| {
            let d = if is_share(a, k) { (x - y) * 2.0 * PI } else { wrap(x - y) };
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

/// Whether genes lie inside the box: every share, the last one (1 − the others) included,
/// in (0, 1).
pub fn in_box(x: &[f64]) -> bool {
    let n = vehicles(x);
    let s = &x[..n - 1];
    s.iter().all(|&v| v > 0.0 && v < 1.0) && (n <= 2 || s.iter().sum::<f64>() < 1.0)
}

/// Heading offsets (radians) of the alternative-route seeds: a fan about each vehicle's
/// descent of its value function, out to about ±70°, where a neighbouring valley's route
/// leaves the start (±35° found dted-islands' best route, not mountain-white's).
pub const FAN: [f64; 6] = [-1.2, -0.8, -0.4, 0.4, 0.8, 1.2];

/// The decoupled bases, distinct: the decoupled candidate of [`decoupled_genes`] (every
/// vehicle on its alone field) and, for each vehicle j, the decoupled optimum with j arriving
/// last ([`decoupled_genes_with_last`]: the others on their masking-only fields or on their
/// alone headings, with the role shares).
pub fn route_bases(pb: &Problem, fields: &[ValueField]) -> Vec<Vec<f64>> {
    let Some(first) = decoupled_genes(pb, fields) else { return Vec::new() };
    let n = pb.scenario.vehicles.len();
    let mut bases = vec![first];
    if n > 1 {
        let early = fields_as(pb, Role::Early);
        for last in 0..n {
            for heading in [Role::Early, Role::Last] {
                if let Some(g) = decoupled_genes_with_last(pb, fields, &early, last, heading) {
                    if bases.iter().all(|b| distance(b, &g) > 1e-9) {
                        bases.push(g);
                    }
                }
            }
        }
    }
    bases
}

/// The decoupled candidates ([`route_bases`]) and their alternative routes: each base's
/// headings turned by the offsets of [`FAN`], one vehicle at a time (1 + 6N per base), so the
/// GA's first generation and the screen start in the basins of routes down other valleys
/// too, not only the steepest descent's. On flat ground (T the distance, one route) only the
/// bases.
///
/// Past two vehicles each vehicle's fan is laid out once per distinct heading of it (bases
/// that differ in the other vehicles' headings or the shares only share it): 43 seeds, not
/// 133, on the held-out three-vehicle N00E011 crossing at K 0.4. There it gave the same or a
/// lower J, sooner, on the held-out three-vehicle crossings (README, "Value functions"); for
/// two vehicles the fans of a repeated heading with other shares reach other hits
/// (`cumberland-crossing`: 16 % worse without them), so the full layout is kept there.
pub fn route_seeds_fanned(pb: &Problem, fields: &[ValueField]) -> Vec<Vec<f64>> {
    fan_out(pb, &route_bases(pb, fields), pb.scenario.vehicles.len() <= 2)
}

/// The bases (`route_bases`) each followed by its alternative routes, every vehicle's fan at
/// every base, for any vehicle count (the plan's seeds, `cloud::ValueSeeds`: with a fan once
/// per distinct heading there the three-vehicle DTED crossing lost its best route). Every
/// combination of two vehicles' offsets (49 per base) screened 245 seeds where this screens
/// 65; with the roughness homotopy run beside the search for two vehicles (`plan`) the
/// combinations gave the same answers on the scenarios and held-out cases traced (README,
/// "Value functions").
pub fn fanned(pb: &Problem, bases: &[Vec<f64>]) -> Vec<Vec<f64>> {
    fan_out(pb, bases, true)
}

/// Each base followed by its vehicles' fans, one vehicle at a time: at every base, or
/// (`at_every_base` false) a vehicle's fan only at the first base with its heading.
fn fan_out(pb: &Problem, bases: &[Vec<f64>], at_every_base: bool) -> Vec<Vec<f64>> {
    if pb.terrain.is_flat {
        return bases.to_vec();
    }
    let n = pb.scenario.vehicles.len();
    let mut out = Vec::new();
    for (b, base) in bases.iter().enumerate() {
        out.push(base.clone());
        for i in 0..n {
            let psi = base[n - 1 + i];
            if !at_every_base && bases[..b].iter().any(|e| (e[n - 1 + i] - psi).abs() < 1e-9) {
                continue;
            }
            for &a in &FAN {
                let mut g = base.clone();
                g[n - 1 + i] = wrap(psi + a);
                out.push(g);
            }
        }
    }
    out
}
