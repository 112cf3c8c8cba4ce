//! The search's coordinates (PROBLEM.md §6, §10): a candidate's genes are its first n − 1
//! costate shares, then its n headings — (s, ψ1, ψ2) for two vehicles, ψ alone for one —
//! wrapped onto the GA box (shares on the open simplex, angles on the circle), and the
//! distance between two of them.

use std::f64::consts::PI;

use crate::problem::Params;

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
