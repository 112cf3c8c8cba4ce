//! One candidate's flight: its lane of plain-step state, its outcome so far and its clock.
//! The scalar kernel and the event step of the lane kernel both advance a [`Flight`]
//! (`kernel::integrate`); the GPU's twin is `CandState` in shaders/shared/types.wgsl.

use super::dynamics::Dynamics;
use super::outcome::{Outcome, Status};
use super::state::{one_lane, State, C1, C2};
use super::step::Lanes;
use super::trace::Recorder;
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// One candidate's flight, advanced one step (or one event) at a time.
#[derive(Clone, Copy, Debug)]
pub struct Flight<T: Real> {
    /// The state, the right-hand side there and the plain-step accumulators, as one lane.
    pub ln: Lanes<T, 1>,
    pub out: Outcome,
    /// Time of the last event: the time is t_base + since·dt (one rounding, not thousands).
    pub t_base: f64,
    /// The last `since` at which a full dt still fits before t_max ([`plain_until`]).
    pub until: Option<u64>,
    pub first_arrival_seen: bool,
    pub done: bool,
}

impl<T: Real> Flight<T> {
    /// The flight at t = 0 (already done when the right-hand side is undefined there).
    #[inline(never)]
    pub fn start<R: Recorder<T>>(dy: &Dynamics<T>, set: &Settings, y0: State<T>, rec: &mut R) -> Self {
        let n = dy.n;
        let mut active = [false; MAX_VEHICLES];
        active[..n].fill(true);
        let mut f = Self::resume(dy, set, y0, 0.0, active, Outcome::new(n));
        if f.done {
            return f;
        }
        for i in 0..n {
            for j in i + 1..n {
                let d = [
                    dy.start_offset[i][j][0] + y0[4 * i] - y0[4 * j],
                    dy.start_offset[i][j][1] + y0[4 * i + 1] - y0[4 * j + 1],
                ];
                f.out.min_separation = f.out.min_separation.min((d[0] * d[0] + d[1] * d[1]).sqrt().to_f64());
            }
        }
        if R::ACTIVE {
            if let Ok(e) = dy.eval(&y0, &active) {
                rec.record(0.0, dy, &y0, &e, &active);
            }
        }
        f
    }

    /// The flight resumed at time `t0` from state `y0` with the vehicles `active` still
    /// flying, its outcome so far `out` (arrivals, separation, path lengths, steps) carried
    /// on: a segment of multiple shooting (`search::multiple`). [`Flight::start`] is this at
    /// t0 = 0 with every vehicle flying and nothing flown, plus the start's separation.
    pub fn resume(
        dy: &Dynamics<T>,
        set: &Settings,
        y0: State<T>,
        t0: f64,
        active: [bool; MAX_VEHICLES],
        out: Outcome,
    ) -> Self {
        let mut ln = Lanes::<T, 1>::empty();
        ln.y = one_lane(&y0);
        ln.act = active.map(|a| [a]);
        for i in 0..MAX_VEHICLES {
            ln.path[i] = [out.path_length[i]];
        }
        ln.steps = [out.steps];
        let first_arrival_seen = out.arrived[..dy.n].iter().any(|&a| a);
        let mut f = Flight {
            ln,
            out: Outcome { status: Status::Ok, ..out },
            t_base: t0,
            until: plain_until(t0, 0, set),
            first_arrival_seen,
            done: false,
        };
        match dy.eval(&y0, &active) {
            Ok(e) => {
                f.ln.k = one_lane(&e.d);
                for i in 0..dy.n {
                    let v = [e.d[4 * i], e.d[4 * i + 1]];
                    f.ln.speed[i] = [(v[0] * v[0] + v[1] * v[1]).sqrt()];
                }
            }
            Err(fault) => f.finish(dy, &y0, t0, Status::from_fault(fault)),
        }
        f
    }

    /// Which vehicles still fly.
    #[inline(always)]
    pub fn active(&self) -> [bool; MAX_VEHICLES] {
        self.ln.act.map(|a| a[0])
    }

    /// The state.
    #[inline(always)]
    pub fn y(&self) -> State<T> {
        self.ln.y.map(|v| v[0])
    }

    /// The right-hand side at the state.
    #[inline(always)]
    pub fn k(&self) -> State<T> {
        self.ln.k.map(|v| v[0])
    }

    /// The time now.
    #[inline(always)]
    pub fn t(&self, set: &Settings) -> f64 {
        self.t_base + self.ln.since[0] as f64 * set.dt
    }

    /// The least squared separation of the plain steps joins the outcome's minimum.
    #[inline(always)]
    pub fn merge_separation(&mut self) {
        self.out.min_separation = self.out.min_separation.min(self.ln.min_d2[0].sqrt().to_f64());
        self.ln.min_d2[0] = T::infinity();
    }

    /// Ends the flight at state y and time t: vehicles still flying get the time, range and
    /// position there; the accumulators become the outcome's.
    pub fn finish(&mut self, dy: &Dynamics<T>, y: &State<T>, t: f64, status: Status) {
        self.merge_separation();
        let out = &mut self.out;
        out.status = status;
        for i in 0..dy.n {
            if self.ln.act[i][0] {
                out.arrival[i] = t;
                let p = [y[4 * i] - dy.target[i][0], y[4 * i + 1] - dy.target[i][1]];
                out.miss[i] = (p[0] * p[0] + p[1] * p[1]).sqrt().to_f64();
                out.final_pos[i] = dy.position(y, i);
            }
        }
        out.c1 = y[C1].to_f64();
        out.c2 = y[C2].to_f64();
        self.sync();
        self.done = true;
    }

    /// The outcome's path lengths and step count from the lane.
    #[inline(always)]
    pub fn sync(&mut self) {
        for i in 0..MAX_VEHICLES {
            self.out.path_length[i] = self.ln.path[i][0];
        }
        self.out.steps = self.ln.steps[0];
    }
}

/// A flight for the lane kernel to fly (`kernel::lanes`).
#[derive(Clone, Copy, Debug)]
pub enum Launch<T: Real> {
    /// From t = 0 with every vehicle flying ([`Flight::start`]), up to the settings' t_max.
    Start(State<T>),
    /// A segment of multiple shooting (`search::multiple`): resumed at `t0`
    /// ([`Flight::resume`]) and flown up to its own `t_max`.
    Resume { y0: State<T>, t0: f64, t_max: f64, active: [bool; MAX_VEHICLES], out: Outcome },
}

impl<T: Real> Launch<T> {
    /// The flight and the settings it flies under (the segment's own t_max).
    pub fn flight(&self, dy: &Dynamics<T>, set: &Settings) -> (Flight<T>, Settings) {
        match *self {
            Launch::Start(y0) => (Flight::start(dy, set, y0, &mut ()), *set),
            Launch::Resume { y0, t0, t_max, active, out } => {
                let s = Settings { t_max, ..*set };
                (Flight::resume(dy, &s, y0, t0, active, out), s)
            }
        }
    }
}

/// Where a flight ended: its outcome, its state there and which vehicles still fly (a
/// segment's end, for the next one's matching conditions).
#[derive(Clone, Copy, Debug)]
pub struct Landed<T: Real> {
    pub out: Outcome,
    pub y: State<T>,
    pub active: [bool; MAX_VEHICLES],
}

impl<T: Real> Flight<T> {
    /// The ended flight's outcome, state and flying vehicles.
    pub fn landed(&self) -> Landed<T> {
        Landed { out: self.out, y: self.y(), active: self.active() }
    }
}

/// The largest `since` for which a plain step of a full dt fits before t_max, i.e. for
/// which `t_max − (t_base + since·dt) ≥ dt` holds in f64 (the same expression, evaluated
/// once per event instead of every step; it is monotone in `since`, so the search from the
/// real-number estimate is exact). `None` when not even `since` qualifies.
pub fn plain_until(t_base: f64, since: u64, set: &Settings) -> Option<u64> {
    let fits = |k: u64| set.t_max - (t_base + k as f64 * set.dt) >= set.dt;
    if !fits(since) {
        return None;
    }
    let guess = ((set.t_max - t_base) / set.dt - 1.0).floor();
    let mut k = if guess.is_finite() && guess > since as f64 { guess as u64 } else { since };
    while k > since && !fits(k) {
        k -= 1;
    }
    while fits(k + 1) {
        k += 1;
    }
    Some(k)
}
