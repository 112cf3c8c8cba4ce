//! Refining an arrival time: the Hermite estimate of the event time is O(h³) (it uses the
//! interpolant's derivative); Newton steps on the event function of the RK4 sub-step state
//! bring it to the integrator's own order. Mirrored by shaders/shared/refine.wgsl.

use super::dynamics::{Dynamics, Fault};
use super::events::{dot, inside_circle, range_rate};
use super::state::State;
use super::step::{rk4_eval, rk4_only, StepEnds};
use crate::constants::{REFINE_EPS, REFINE_ITERS, REFINE_SLOPE_STEP};
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// A refined arrival: the vehicle, the step fraction, the state there, and the event
/// function's slope per unit step fraction at the last Newton step.
#[derive(Clone, Copy, Debug)]
pub struct Arrival<T> {
    pub who: usize,
    pub tau: T,
    pub ye: State<T>,
    pub slope: T,
}

/// Newton steps on vehicle `who`'s event function of the RK4 sub-step state, from the
/// located fraction `tau`; the slope is the Hermite interpolant's (central differences). A
/// fault of a sub-step is the candidate's fault. When the steps do not converge, the last
/// estimate's state is kept.
pub fn refine_arrival<T: Real>(
    dy: &Dynamics<T>,
    set: &Settings,
    act: &[bool; MAX_VEHICLES],
    st: &StepEnds<T>,
    who: usize,
    mut tau: T,
) -> Result<Arrival<T>, Fault> {
    let rc2 = T::c(set.capture_radius * set.capture_radius);
    let tg = dy.target[who];
    let (p0, p1) = st.pos(who);
    let r0 = [p0[0] - tg[0], p0[1] - tg[1]];
    let r1 = [p1[0] - tg[0], p1[1] - tg[1]];
    let (v0, v1) = st.vel(who);
    let capture = rc2 > T::zero() && dot(r1, r1) <= rc2;
    let h = st.h;
    let event =
        |s: T| if capture { inside_circle(rc2, r0, v0, r1, v1, h, s) } else { range_rate(r0, v0, r1, v1, h, s) };
    let ds = T::c(REFINE_SLOPE_STEP);
    let mut ye = st.y;
    let mut slope = T::zero();
    let mut converged = false;
    for _ in 0..REFINE_ITERS {
        let (yn, kn) = rk4_eval(dy, act, &st.y, &st.k, h * tau)?;
        ye = yn;
        let re = [ye[4 * who] - tg[0], ye[4 * who + 1] - tg[1]];
        let ve = [kn[4 * who], kn[4 * who + 1]];
        let g = if capture { rc2 - dot(re, re) } else { dot(re, ve) };
        let sl = (event(tau + ds) - event(tau - ds)) / (ds + ds);
        slope = sl;
        if !(sl > T::zero()) {
            converged = true;
            break;
        }
        let next = (tau - g / sl).max(T::zero()).min(T::one());
        let done = (next - tau).abs() <= T::epsilon() * T::c(REFINE_EPS);
        tau = next;
        if done {
            converged = true;
            break;
        }
    }
    if !converged {
        // Not converged: the state at the last estimate (one more sub-step).
        ye = rk4_only(dy, act, &st.y, &st.k, h * tau)?;
    }
    Ok(Arrival { who, tau, ye, slope })
}
