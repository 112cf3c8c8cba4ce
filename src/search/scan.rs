//! The search of one vehicle alone: its single unknown is the heading ψ, so instead of a GA
//! the whole circle is scanned — one batch of evenly spaced headings on the evaluator — and
//! every local minimum of the GA's objective along it (each a basin: a route that nearly
//! hits) goes on to the screen, best first. Exhaustive up to the spacing, and the same for
//! every seed.

use std::f64::consts::PI;

use super::genes::from_genes;
use super::{objective, Options};
use crate::backend::Evaluator;
use crate::error::Result;
use crate::problem::Problem;

/// Headings scanned: 0.5° apart.
pub const HEADINGS: usize = 720;

/// The basins of the scan on `coarse` (one vehicle): the headings at local minima of the
/// objective, with it, best first; then the evaluations it took.
pub fn basins(coarse: &Problem, ev: &mut Evaluator, opts: &Options) -> Result<(Vec<(f64, Vec<f64>)>, u64)> {
    let psi: Vec<f64> = (0..HEADINGS).map(|k| -PI + 2.0 * PI * k as f64 / HEADINGS as f64).collect();
    let params: Vec<_> = psi.iter().map(|&a| from_genes(&[a])).collect();
    let outs = ev.evaluate(coarse, &params)?;
    let f: Vec<f64> = outs.iter().map(|o| objective(coarse, o, opts.select)).collect();
    let mut out: Vec<(f64, Vec<f64>)> = (0..HEADINGS)
        .filter(|&k| {
            let (l, r) = (f[(k + HEADINGS - 1) % HEADINGS], f[(k + 1) % HEADINGS]);
            f[k].is_finite() && f[k] <= l && f[k] < r
        })
        .map(|k| (f[k], vec![psi[k]]))
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok((out, HEADINGS as u64))
}
