//! The plain step, written once over `L` lanes (one lane: the scalar kernel): the classical
//! RK4 step ([`rk4`]), whether it holds an event ([`has_event`]), and taking it ([`accept`]).
//! Mirrored by `rk4`, `has_event` and `accept` in shaders/shared/step.wgsl.

use super::dynamics::{first_fault, rhs, Dynamics, Fault, Shape};
use super::state::{one_lane, slots, Active, Slots, State, NS};
use crate::constants::{NO_FAULT, STATUS_SINGULAR};
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// What plain steps read and write, for `L` lanes: the state, the right-hand side there, and
/// the accumulators of the plain steps.
#[derive(Clone, Copy, Debug)]
pub struct Lanes<T, const L: usize> {
    pub y: Slots<T, L>,
    /// The right-hand side at `y`.
    pub k: Slots<T, L>,
    pub act: Active<L>,
    /// Horizontal path length of each vehicle (trapezoid rule on the speed).
    pub path: [[f64; L]; MAX_VEHICLES],
    /// Each vehicle's speed |k| at `y`: the next step's start speed is this step's end
    /// speed, so one square root per vehicle and step, not two.
    pub speed: [[T; L]; MAX_VEHICLES],
    /// The least squared separation at the ends of the plain steps; its root joins the
    /// outcome's minimum separation at the next event step (the root is monotone, so this is
    /// the minimum of the roots bit for bit, with one root instead of one per pair and step).
    pub min_d2: [T; L],
    /// Steps since the last event (the time is t_base + since·dt).
    pub since: [u64; L],
    /// Accepted steps (event sub-steps included).
    pub steps: [u64; L],
}

impl<T: Real, const L: usize> Lanes<T, L> {
    pub fn empty() -> Self {
        let z = [[T::zero(); L]; NS];
        Lanes {
            y: z,
            k: z,
            act: [[false; L]; MAX_VEHICLES],
            path: [[0.0; L]; MAX_VEHICLES],
            speed: [[T::zero(); L]; MAX_VEHICLES],
            min_d2: [T::infinity(); L],
            since: [0; L],
            steps: [0; L],
        }
    }
}

/// The RK4 stages' scratch.
#[derive(Clone, Copy, Debug)]
pub struct Stages<T, const L: usize> {
    ys: Slots<T, L>,
    acc: Slots<T, L>,
    e: Slots<T, L>,
}

/// A plain step's scratch and its end, (y1, k1 = f(y1)).
#[derive(Clone, Copy, Debug)]
pub struct Scratch<T, const L: usize> {
    pub stages: Stages<T, L>,
    pub y1: Slots<T, L>,
    pub k1: Slots<T, L>,
}

impl<T: Real, const L: usize> Stages<T, L> {
    pub fn new() -> Self {
        let z = [[T::zero(); L]; NS];
        Stages { ys: z, acc: z, e: z }
    }
}

impl<T: Real, const L: usize> Scratch<T, L> {
    pub fn new() -> Self {
        let z = [[T::zero(); L]; NS];
        Scratch { stages: Stages::new(), y1: z, k1: z }
    }
}

impl<T: Real, const L: usize> Default for Scratch<T, L> {
    fn default() -> Self {
        Self::new()
    }
}

/// The right-hand side without headings.
#[inline(always)]
pub fn eval<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    shape: Shape,
    act: &Active<L>,
    y: &Slots<T, L>,
    d: &mut Slots<T, L>,
    fault: &mut [u32; L],
) {
    let mut unused = [[[T::zero(); L]; 2]; MAX_VEHICLES];
    rhs::<T, L, false>(dy, shape, act, y, d, fault, &mut unused);
}

/// One classical RK4 step of length h from (y, k = f(y)) into `out`; `fault[l]` gets the
/// first fault of the lane's stages (the stages after it run on, meaninglessly). Only the
/// slots in use are touched.
#[inline(always)]
pub fn rk4<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    shape: Shape,
    act: &Active<L>,
    y: &Slots<T, L>,
    k: &Slots<T, L>,
    h: T,
    s: &mut Stages<T, L>,
    out: &mut Slots<T, L>,
    fault: &mut [u32; L],
) {
    let half = h * T::c(0.5);
    let two = T::c(2.0);
    for j in slots(shape.n) {
        for l in 0..L {
            s.acc[j][l] = k[j][l];
            s.ys[j][l] = y[j][l] + half * k[j][l];
        }
    }
    eval(dy, shape, act, &s.ys, &mut s.e, fault);
    for w in [half, h] {
        for j in slots(shape.n) {
            for l in 0..L {
                s.acc[j][l] = s.acc[j][l] + two * s.e[j][l];
                s.ys[j][l] = y[j][l] + w * s.e[j][l];
            }
        }
        eval(dy, shape, act, &s.ys, &mut s.e, fault);
    }
    let sixth = h / T::c(6.0);
    for j in slots(shape.n) {
        for l in 0..L {
            out[j][l] = y[j][l] + sixth * (s.acc[j][l] + s.e[j][l]);
        }
    }
    if shape.paper {
        // The 7-ODE form is singular where cos ψ1 = 0 (PROBLEM.md §5). The stage points can
        // all miss the band around it where a step crosses it, so a change of the sign of
        // cos ψ1 over the step is the singularity too.
        for l in 0..L {
            let crossed = !(y[2][l].cos() * out[2][l].cos() > T::zero());
            if act[0][l] & crossed {
                fault[l] = first_fault(fault[l], STATUS_SINGULAR);
            }
        }
    }
}

/// One plain step of every lane: RK4 with dt to `s.y1`, the right-hand side there to `s.k1`,
/// and `plain[l]` cleared where the step faulted or holds an event ([`has_event`]).
#[inline(always)]
pub fn step<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    shape: Shape,
    set: &Settings,
    ln: &Lanes<T, L>,
    s: &mut Scratch<T, L>,
    plain: &mut [bool; L],
) {
    let mut fault = [NO_FAULT; L];
    rk4(dy, shape, &ln.act, &ln.y, &ln.k, T::c(set.dt), &mut s.stages, &mut s.y1, &mut fault);
    eval(dy, shape, &ln.act, &s.y1, &mut s.k1, &mut fault);
    let ev = has_event(dy, shape, set, &ln.act, &ln.y, &ln.k, &s.y1, &s.k1);
    for l in 0..L {
        plain[l] = plain[l] & (fault[l] == NO_FAULT) & !ev[l];
    }
}

/// Whether the step (y, k) → (y1, k1) of each lane holds something the plain step does not
/// handle: an arrival (the range rate turns non-negative) or a capture, a closest approach of
/// a pair inside the step, or a collision.
#[inline(always)]
pub fn has_event<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    shape: Shape,
    set: &Settings,
    act: &Active<L>,
    y: &Slots<T, L>,
    k: &Slots<T, L>,
    y1: &Slots<T, L>,
    k1: &Slots<T, L>,
) -> [bool; L] {
    let n = shape.n;
    let rc2 = T::c(set.capture_radius * set.capture_radius);
    let rcol = T::c(set.collision_radius);
    let zero = T::zero();
    let mut ev = [false; L];
    for i in 0..n {
        let tg = dy.target[i];
        for l in 0..L {
            let r0 = [y[4 * i][l] - tg[0], y[4 * i + 1][l] - tg[1]];
            let r1 = [y1[4 * i][l] - tg[0], y1[4 * i + 1][l] - tg[1]];
            let g0 = r0[0] * k[4 * i][l] + r0[1] * k[4 * i + 1][l];
            let g1 = r1[0] * k1[4 * i][l] + r1[1] * k1[4 * i + 1][l];
            ev[l] |=
                act[i][l] & (((g0 < zero) & (g1 >= zero)) | ((rc2 > zero) & (r1[0] * r1[0] + r1[1] * r1[1] <= rc2)));
        }
        for j in i + 1..n {
            let off = dy.start_offset[i][j];
            for l in 0..L {
                let d0 = [off[0] + y[4 * i][l] - y[4 * j][l], off[1] + y[4 * i + 1][l] - y[4 * j + 1][l]];
                let d1 = [off[0] + y1[4 * i][l] - y1[4 * j][l], off[1] + y1[4 * i + 1][l] - y1[4 * j + 1][l]];
                let w0 = [k[4 * i][l] - k[4 * j][l], k[4 * i + 1][l] - k[4 * j + 1][l]];
                let w1 = [k1[4 * i][l] - k1[4 * j][l], k1[4 * i + 1][l] - k1[4 * j + 1][l]];
                let approach = (d0[0] * w0[0] + d0[1] * w0[1] < zero) & (d1[0] * w1[0] + d1[1] * w1[1] > zero);
                ev[l] |= act[i][l] & act[j][l] & (approach | (d1[0] * d1[0] + d1[1] * d1[1] < rcol * rcol));
            }
        }
    }
    ev
}

/// Takes every lane's step to (s.y1, s.k1): path lengths, speeds, the least squared
/// separation, the state and the step count. Lanes whose step was not plain are updated too;
/// the caller has handed them to the event step first and reloads them after it.
#[inline(always)]
pub fn accept<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    shape: Shape,
    set: &Settings,
    ln: &mut Lanes<T, L>,
    s: &Scratch<T, L>,
) {
    let n = shape.n;
    let hf = set.dt;
    for i in 0..n {
        for l in 0..L {
            let c = [s.k1[4 * i][l], s.k1[4 * i + 1][l]];
            let s1 = (c[0] * c[0] + c[1] * c[1]).sqrt();
            let p = ln.path[i][l] + 0.5 * hf * (ln.speed[i][l] + s1).to_f64();
            ln.path[i][l] = if ln.act[i][l] { p } else { ln.path[i][l] };
            ln.speed[i][l] = s1;
        }
        for j in i + 1..n {
            let off = dy.start_offset[i][j];
            for l in 0..L {
                let d1 = [off[0] + s.y1[4 * i][l] - s.y1[4 * j][l], off[1] + s.y1[4 * i + 1][l] - s.y1[4 * j + 1][l]];
                let m = ln.min_d2[l].min(d1[0] * d1[0] + d1[1] * d1[1]);
                ln.min_d2[l] = if ln.act[i][l] & ln.act[j][l] { m } else { ln.min_d2[l] };
            }
        }
    }
    // The step's end becomes the next start (only the slots in use).
    for j in slots(n) {
        ln.y[j] = s.y1[j];
        ln.k[j] = s.k1[j];
    }
    for l in 0..L {
        ln.since[l] += 1;
        ln.steps[l] += 1;
    }
}

/// One candidate's RK4 step of length h and the right-hand side at its end, or the first
/// fault (the event stages' sub-steps).
pub fn rk4_eval<T: Real>(
    dy: &Dynamics<T>,
    act: &[bool; MAX_VEHICLES],
    y: &State<T>,
    k: &State<T>,
    h: T,
) -> Result<(State<T>, State<T>), Fault> {
    let (y1, mut fault) = rk4_one(dy, act, y, k, h);
    let mut k1 = [[T::zero(); 1]; NS];
    if fault[0] == NO_FAULT {
        eval(dy, dy.shape(), &act.map(|a| [a]), &y1, &mut k1, &mut fault);
    }
    match Fault::from_code(fault[0]) {
        Some(f) => Err(f),
        None => Ok((y1.map(|v| v[0]), k1.map(|v| v[0]))),
    }
}

/// One candidate's RK4 step of length h, without the right-hand side at its end.
pub fn rk4_only<T: Real>(
    dy: &Dynamics<T>,
    act: &[bool; MAX_VEHICLES],
    y: &State<T>,
    k: &State<T>,
    h: T,
) -> Result<State<T>, Fault> {
    let (y1, fault) = rk4_one(dy, act, y, k, h);
    Fault::from_code(fault[0]).map_or(Ok(y1.map(|v| v[0])), Err)
}

fn rk4_one<T: Real>(
    dy: &Dynamics<T>,
    act: &[bool; MAX_VEHICLES],
    y: &State<T>,
    k: &State<T>,
    h: T,
) -> (Slots<T, 1>, [u32; 1]) {
    let mut s = Stages::<T, 1>::new();
    let mut fault = [NO_FAULT];
    let mut y1 = [[T::zero(); 1]; NS];
    rk4(dy, dy.shape(), &act.map(|a| [a]), &one_lane(y), &one_lane(k), h, &mut s, &mut y1, &mut fault);
    (y1, fault)
}

/// The ends of one candidate's step of length h (f64: hf) from time t, as the event stages
/// see it: (y, k = f(y)) → (y1, k1 = f(y1)).
#[derive(Clone, Copy, Debug)]
pub struct StepEnds<T> {
    pub y: State<T>,
    pub k: State<T>,
    pub y1: State<T>,
    pub k1: State<T>,
    pub h: T,
    pub hf: f64,
    pub t: f64,
}

impl<T: Real> StepEnds<T> {
    /// Vehicle i's position relative to its start, at the step's start and end.
    #[inline(always)]
    pub fn pos(&self, i: usize) -> ([T; 2], [T; 2]) {
        ([self.y[4 * i], self.y[4 * i + 1]], [self.y1[4 * i], self.y1[4 * i + 1]])
    }
    /// Vehicle i's velocity at the step's start and end.
    #[inline(always)]
    pub fn vel(&self, i: usize) -> ([T; 2], [T; 2]) {
        ([self.k[4 * i], self.k[4 * i + 1]], [self.k1[4 * i], self.k1[4 * i + 1]])
    }
}
