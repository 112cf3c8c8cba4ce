//! The search's coordinates: a candidate's genes (s, ψ1, ψ2), or ψ alone for one vehicle,
//! wrapped onto the GA box, and the distance between two of them.

use std::f64::consts::PI;

use crate::problem::Params;

pub fn genes(p: &Params) -> Vec<f64> {
    if p.n == 1 {
        vec![p.psi[0]]
    } else {
        vec![p.s(), p.psi[0], p.psi[1]]
    }
}

pub fn from_genes(g: &[f64]) -> Params {
    if g.len() == 1 {
        Params::alone(wrap(g[0]))
    } else {
        Params::pair(g[0].clamp(1e-4, 1.0 - 1e-4), wrap(g[1]), wrap(g[2]))
    }
}

pub fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Distance in the box, angles on the circle, s scaled to the angles' range.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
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

/// Whether genes lie inside the box (s ∈ (0, 1)).
pub fn in_box(x: &[f64]) -> bool {
    x.len() == 1 || (x[0] > 0.0 && x[0] < 1.0)
}
