//! The integration state and its slots, scalar ([`State`]) and over lanes ([`Slots`]), and the
//! initial state a candidate defines. Mirrored by `St` in shaders/shared/types.wgsl.
//!
//! Per vehicle i the slots are `4i..4i+4`:
//! - costate form: (x, y, λx, λy) — the reference semantics, no singularity;
//! - paper form (simplified, two vehicles): (x, y, ψ, ·) with λx1 in slot 3 and, in slot 7,
//!   the Hamiltonian of the vehicles still flying (0 until the first arrival).
//!
//! The last two slots accumulate c1 = ∫(1−K) + K Σ f̂ dt and c2 = ∫ W Σ 1/d dt. Positions are
//! stored relative to each vehicle's start, so f32 keeps its precision on long flights.

use crate::problem::{Params, StartGeometry};
use crate::real::Real;
use crate::scenario::{Form, MAX_VEHICLES};

/// Length of the state vector.
pub const NS: usize = 4 * MAX_VEHICLES + 2;
pub const C1: usize = 4 * MAX_VEHICLES;
pub const C2: usize = 4 * MAX_VEHICLES + 1;
/// Slot of the paper form's remaining-vehicles Hamiltonian.
pub const PAPER_H: usize = 7;
/// Slot of the paper form's λx1.
pub const PAPER_LX1: usize = 3;

/// One candidate's state.
pub type State<T> = [T; NS];
/// The states of `L` lanes, slot-major (every slot an array over the lanes).
pub type Slots<T, const L: usize> = [[T; L]; NS];
/// Which vehicles fly, per lane.
pub type Active<const L: usize> = [[bool; L]; MAX_VEHICLES];

/// A scalar state as one lane.
#[inline(always)]
pub fn one_lane<T: Copy>(y: &State<T>) -> Slots<T, 1> {
    y.map(|v| [v])
}

/// The slots a problem with n vehicles uses.
#[inline(always)]
pub fn slots(n: usize) -> impl Iterator<Item = usize> {
    (0..4 * n).chain([C1, C2])
}

/// The initial state of a candidate, in the chosen form.
pub fn initial_state<T: Real>(geom: &StartGeometry, p: &Params, form: Form) -> State<T> {
    let mut y = [T::zero(); NS];
    for i in 0..geom.n {
        match form {
            Form::Costate => {
                let l = geom.costate(p, i);
                y[4 * i + 2] = T::c(l[0]);
                y[4 * i + 3] = T::c(l[1]);
            }
            Form::Paper => y[4 * i + 2] = T::c(p.psi[i]),
        }
    }
    if form == Form::Paper {
        y[PAPER_LX1] = T::c(geom.lambda_x1(p));
    }
    y
}
