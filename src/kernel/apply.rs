//! Applying what the event step found: a collision ends the flight there
//! ([`apply_collision`]); an arrival splits the step and removes the vehicle
//! ([`apply_arrival`], PROBLEM.md §7); otherwise the step is taken whole ([`apply_step`]).
//! Mirrored by shaders/shared/apply.wgsl.

use super::dynamics::Dynamics;
use super::events::dot;
use super::flight::{plain_until, Flight};
use super::outcome::Status;
use super::refine::Arrival;
use super::state::{one_lane, PAPER_H, PAPER_LX1};
use super::step::{rk4_only, StepEnds};
use super::trace::Recorder;
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::Form;

/// The flight ends at the step fraction `tau_col` where a pair came within the collision
/// radius, integrated to it.
pub fn apply_collision<T: Real>(f: &mut Flight<T>, dy: &Dynamics<T>, st: &StepEnds<T>, tau_col: T) {
    let act = f.active();
    let yc = if tau_col > T::zero() { rk4_only(dy, &act, &st.y, &st.k, st.h * tau_col).unwrap_or(st.y) } else { st.y };
    f.finish(dy, &yc, st.t + st.hf * tau_col.to_f64(), Status::Collided);
}

/// Vehicle `a.who` arrives at the fraction `a.tau`: the step is split there, the vehicle's
/// arrival time, miss, signed miss and position recorded, and the others fly on from the
/// event's state. After the first arrival the Hamiltonian of the vehicles still flying is
/// recorded (transversality of the free first arrival time).
pub fn apply_arrival<T: Real, R: Recorder<T>>(
    f: &mut Flight<T>,
    dy: &Dynamics<T>,
    set: &Settings,
    st: &StepEnds<T>,
    a: &Arrival<T>,
    rec: &mut R,
) {
    let (who, mut ye) = (a.who, a.ye);
    let mut active = f.active();
    let he = st.h * a.tau;
    let te = st.t + st.hf * a.tau.to_f64();
    // The right-hand side at the event, once: trace, path length, signed miss.
    let e_at = dy.eval(&ye, &active).ok();
    if R::ACTIVE {
        if let Some(ee) = &e_at {
            rec.record_event(te, dy, &ye, ee, &active);
        }
    }
    let vel = |d: &[T], i: usize| [d[4 * i], d[4 * i + 1]];
    for i in 0..dy.n {
        if active[i] {
            // Trapezoid on the horizontal speed over the partial step.
            let a0 = vel(&st.k, i);
            let b0 = e_at.as_ref().map_or(a0, |ee| vel(&ee.d, i));
            f.ln.path[i][0] += 0.5 * he.to_f64() * (dot(a0, a0).sqrt() + dot(b0, b0).sqrt()).to_f64();
        }
    }
    let r = [ye[4 * who] - dy.target[who][0], ye[4 * who + 1] - dy.target[who][1]];
    let out = &mut f.out;
    out.arrival[who] = te;
    out.arrived[who] = true;
    let v2 = {
        let v0 = vel(&st.k, who);
        dot(v0, v0).to_f64().max(1e-300)
    };
    // The slope is per unit step fraction: d/dτ = h d/dt.
    out.arrival_rate[who] = a.slope.to_f64() / st.hf / v2;
    out.miss[who] = dot(r, r).sqrt().to_f64();
    if let Some(ev) = &e_at {
        let v = [ev.d[4 * who].to_f64(), ev.d[4 * who + 1].to_f64()];
        let sp = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-300);
        out.cross_track[who] = (v[0] * r[1].to_f64() - v[1] * r[0].to_f64()) / sp;
    }
    out.final_pos[who] = dy.position(&ye, who);
    if dy.form == Form::Paper {
        match dy.paper_hamiltonian_after_arrival(&ye, &active, who) {
            Ok(hp) => ye[PAPER_H] = hp,
            Err(fault) => return f.finish(dy, &ye, te, Status::from_fault(fault)),
        }
    }
    active[who] = false;
    f.ln.act[who] = [false];
    f.ln.steps[0] += 1;
    f.ln.y = one_lane(&ye);
    f.ln.since[0] = 0;
    f.t_base = te;
    f.until = plain_until(te, 0, set);
    if !active.iter().any(|&a| a) {
        return f.finish(dy, &ye, te, Status::Ok);
    }
    let e = match dy.eval(&ye, &active) {
        Ok(e) => e,
        Err(fault) => return f.finish(dy, &ye, te, Status::from_fault(fault)),
    };
    f.ln.k = one_lane(&e.d);
    for i in 0..dy.n {
        let v = vel(&e.d, i);
        f.ln.speed[i] = [dot(v, v).sqrt()];
    }
    if dy.form == Form::Costate {
        let k = f.out.arrived[..dy.n].iter().filter(|&&a| a).count() - 1;
        f.out.h_after[k] = dy.hamiltonian(&ye, &active).map(|v| v.to_f64()).unwrap_or(f64::NAN);
    }
    if !f.first_arrival_seen {
        f.first_arrival_seen = true;
        f.out.h_after_first_arrival = if dy.form == Form::Costate {
            f.out.h_after[0]
        } else if active[1] {
            ye[PAPER_H].to_f64()
        } else {
            // Vehicle 1 flies on alone: H = L − |λ1| V1 with |λ1| = −λx1 / cos ψ1.
            let m1 = -ye[PAPER_LX1] / e.heading[0][0];
            (e.lag - m1 * dy.speed[0]).to_f64()
        };
    }
}

/// The step is taken whole (no arrival or collision inside it).
pub fn apply_step<T: Real, R: Recorder<T>>(
    f: &mut Flight<T>,
    dy: &Dynamics<T>,
    set: &Settings,
    st: &StepEnds<T>,
    rec: &mut R,
) {
    let vel = |d: &[T], i: usize| [d[4 * i], d[4 * i + 1]];
    for i in 0..dy.n {
        if f.ln.act[i][0] {
            let (a, b) = (vel(&st.k, i), vel(&st.k1, i));
            f.ln.path[i][0] += 0.5 * st.hf * (dot(a, a).sqrt() + dot(b, b).sqrt()).to_f64();
        }
    }
    f.ln.y = one_lane(&st.y1);
    f.ln.k = one_lane(&st.k1);
    for i in 0..dy.n {
        let v = vel(&st.k1, i);
        f.ln.speed[i] = [dot(v, v).sqrt()];
    }
    f.ln.since[0] += 1;
    f.ln.steps[0] += 1;
    if R::ACTIVE {
        let (y, active) = (st.y1, f.active());
        if let Ok(e) = dy.eval(&y, &active) {
            rec.record(f.t(set), dy, &y, &e, &active);
        }
    }
}
