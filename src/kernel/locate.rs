//! Locating an event inside a step: where a flight leaves the terrain grid
//! ([`locate_exit`]) and the earliest arrival ([`locate_arrival`]). Mirrored by
//! shaders/shared/locate.wgsl.

use super::dynamics::Dynamics;
use super::events::{bracket_root, dot, inside_circle, range_rate};
use super::state::State;
use super::step::{rk4_eval, StepEnds};
use crate::constants::EXIT_BISECTIONS;
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// Where the step of length h from (y, k) leaves the grid: bisection on the sub-step length,
/// so that the end time and state are continuous in the parameters. The last fraction that
/// stays on the grid and the state there.
pub fn locate_exit<T: Real>(
    dy: &Dynamics<T>,
    act: &[bool; MAX_VEHICLES],
    y: &State<T>,
    k: &State<T>,
    h: T,
) -> (T, State<T>) {
    let (mut lo, mut hi) = (T::zero(), T::one());
    let mut ylo = *y;
    for _ in 0..EXIT_BISECTIONS {
        let mid = (lo + hi) * T::c(0.5);
        if mid <= lo || mid >= hi {
            break;
        }
        match rk4_eval(dy, act, y, k, h * mid) {
            Ok((ym, _)) => {
                lo = mid;
                ylo = ym;
            }
            Err(_) => hi = mid,
        }
    }
    (lo, ylo)
}

/// The earliest arrival inside the step: the vehicle and the step fraction in (0, 1] where
/// it enters the capture circle, or else where its range rate turns non-negative (a local
/// minimum of the range), on the Hermite interpolant of its step.
pub fn locate_arrival<T: Real>(
    dy: &Dynamics<T>,
    set: &Settings,
    act: &[bool; MAX_VEHICLES],
    st: &StepEnds<T>,
) -> Option<(usize, T)> {
    let rc2 = T::c(set.capture_radius * set.capture_radius);
    let mut best: Option<(usize, T)> = None;
    for i in 0..dy.n {
        if !act[i] {
            continue;
        }
        let tg = dy.target[i];
        let (p0, p1) = st.pos(i);
        let r0 = [p0[0] - tg[0], p0[1] - tg[1]];
        let r1 = [p1[0] - tg[0], p1[1] - tg[1]];
        let (v0, v1) = st.vel(i);
        let h = st.h;
        let mut tau = None;
        if rc2 > T::zero() && dot(r0, r0) > rc2 && dot(r1, r1) <= rc2 {
            let f = |s: T| inside_circle(rc2, r0, v0, r1, v1, h, s);
            tau = Some(bracket_root(f, rc2 - dot(r0, r0), T::one(), rc2 - dot(r1, r1)));
        }
        let (g0, g1) = (dot(r0, v0), dot(r1, v1));
        if tau.is_none() && g0 < T::zero() && g1 >= T::zero() {
            let f = |s: T| range_rate(r0, v0, r1, v1, h, s);
            tau = Some(bracket_root(f, g0, T::one(), g1));
        }
        if let Some(tau) = tau {
            if best.is_none_or(|(_, b)| tau < b) {
                best = Some((i, tau));
            }
        }
    }
    best
}
