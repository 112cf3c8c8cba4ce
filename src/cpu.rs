//! CPU batch evaluation: every candidate of a population integrated in parallel (rayon).

use rayon::prelude::*;

use crate::dynamics::Dynamics;
use crate::extremal::{integrate, Outcome, Settings};
use crate::params::{Params, StartGeometry};
use crate::real::Real;

/// Evaluates a population with the scalar reference kernel, in precision T.
pub fn evaluate<T: Real>(dy: &Dynamics<T>, geom: &StartGeometry, pop: &[Params], set: &Settings) -> Vec<Outcome> {
    pop.par_iter().with_min_len(16).map(|p| integrate(dy, geom.initial_state::<T>(p, dy.form), set, &mut ())).collect()
}
