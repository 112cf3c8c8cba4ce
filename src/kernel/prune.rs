//! The early stop of hopeless candidates (mirrored by shaders/shared/prune.wgsl): a flight
//! whose selected cost so far plus a lower bound on its cost to go exceeds the batch's
//! threshold (`problem::Prune`) ends before its next step with status `pruned`. The GA ranks
//! every candidate above the threshold last, pruned or not, so the early stop changes no
//! ranking: it only saves the steps such a flight would have taken.

use super::state::{State, C1, C2};
use crate::problem::Prune;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// A batch's threshold and rates in kernel precision; the rates are squared, so the test
/// needs no square root.
#[derive(Clone, Copy, Debug)]
pub struct PruneBound<T> {
    pub above: T,
    pub c2_weight: T,
    pub rate2: [T; MAX_VEHICLES],
}

impl<T: Real> PruneBound<T> {
    pub fn of(p: &Prune) -> Self {
        PruneBound { above: T::c(p.above), c2_weight: T::c(p.c2_weight), rate2: p.rate.map(|r| T::c(r * r)) }
    }
}

/// Whether the flight is hopeless: room = above − (c1 + w·c2) is negative, or some vehicle
/// still flying has rate² · range² > room². `y(j)` is the state's slot j, `active(i)`
/// whether vehicle i flies, `target` each target relative to its start.
#[inline(always)]
pub fn hopeless<T: Real>(
    b: &PruneBound<T>,
    n: usize,
    target: &[[T; 2]; MAX_VEHICLES],
    y: impl Fn(usize) -> T,
    active: impl Fn(usize) -> bool,
) -> bool {
    let room = b.above - (y(C1) + b.c2_weight * y(C2));
    if room < T::zero() {
        return true;
    }
    let room2 = room * room;
    let mut over = false;
    for i in 0..n {
        let dx = y(4 * i) - target[i][0];
        let dy = y(4 * i + 1) - target[i][1];
        over |= active(i) && b.rate2[i] * (dx * dx + dy * dy) > room2;
    }
    over
}

/// [`hopeless`] for one state.
#[inline(always)]
pub fn hopeless_state<T: Real>(
    b: &PruneBound<T>,
    n: usize,
    target: &[[T; 2]; MAX_VEHICLES],
    y: &State<T>,
    active: &[bool; MAX_VEHICLES],
) -> bool {
    hopeless(b, n, target, |j| y[j], |i| active[i])
}
