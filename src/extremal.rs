//! Integration of one extremal: fixed-step RK4, arrival events located inside the step and
//! the step split there (PROBLEM.md §7), collisions, the terrain edge and t_max, with c1, c2
//! and the minimum separation accumulated over the continuous trajectory.

use crate::dynamics::{Dynamics, Eval, Fault, State, C1, C2, NS};
use crate::real::Real;
use crate::scenario::{Form, Scenario, MAX_VEHICLES};

/// How a candidate's flight ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every vehicle reached its closest approach (or capture radius) to its target.
    Ok,
    /// Two vehicles came closer than the collision radius.
    Collided,
    /// The heading became undefined (|λ|e = 0, or the paper form's cos ψ1 → 0).
    Singular,
    /// A vehicle flew off the terrain grid.
    LeftTerrain,
    /// t_max passed before every vehicle arrived.
    Timeout,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Collided => "collided",
            Status::Singular => "singular",
            Status::LeftTerrain => "left_terrain",
            Status::Timeout => "timeout",
        }
    }
    /// Numeric code shared with the WGSL kernel (`shaders/shared/types.wgsl`).
    pub fn code(self) -> u32 {
        self as u32
    }
    pub fn from_code(c: u32) -> Option<Self> {
        [Status::Ok, Status::Collided, Status::Singular, Status::LeftTerrain, Status::Timeout].get(c as usize).copied()
    }
    fn from_fault(f: Fault) -> Self {
        match f {
            Fault::LeftTerrain => Status::LeftTerrain,
            Fault::Singular => Status::Singular,
        }
    }
}

/// Integration settings (from the scenario, overridable on the command line).
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub dt: f64,
    pub t_max: f64,
    pub capture_radius: f64,
    pub collision_radius: f64,
}

impl Settings {
    pub fn from_scenario(s: &Scenario) -> Self {
        Settings {
            dt: s.integration.dt,
            t_max: s.integration.t_max,
            capture_radius: s.integration.capture_radius,
            collision_radius: s.integration.collision_radius,
        }
    }
}

/// The result of one candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub status: Status,
    pub n: usize,
    /// Arrival time of each vehicle (t at the end of its flight when it did not arrive).
    pub arrival: [f64; MAX_VEHICLES],
    pub arrived: [bool; MAX_VEHICLES],
    /// Range to the target at arrival (or at the end).
    pub miss: [f64; MAX_VEHICLES],
    /// Smallest separation while at least two vehicles fly (∞ for one vehicle).
    pub min_separation: f64,
    pub c1: f64,
    pub c2: f64,
    pub final_pos: [[f64; 2]; MAX_VEHICLES],
    /// Horizontal path length of each vehicle.
    pub path_length: [f64; MAX_VEHICLES],
    /// Accepted RK4 steps (event sub-steps included).
    pub steps: u64,
    /// Rate of the range rate at each arrival over the speed squared, d²r²/dt² / (2 |v|²):
    /// 1 for a straight pass, → 0 at a grazing local minimum, where the arrival time is
    /// ill-conditioned (f32 headings, ~1e-7 rad, then move it by ~1e-7 r/(rate · V)).
    /// NaN where not measured (no arrival, or the GPU).
    pub arrival_rate: [f64; MAX_VEHICLES],
    /// Signed miss at arrival: (v̂ × (p − T)), positive with the target on the right of the
    /// track. Smooth through zero, unlike the miss, so shooting can solve for it (NaN where
    /// no arrival happened).
    pub cross_track: [f64; MAX_VEHICLES],
    /// Hamiltonian of the vehicles still flying just after the first arrival (costate form;
    /// NaN when there was none). Zero here is the transversality condition for J.
    pub h_after_first_arrival: f64,
}

impl Outcome {
    /// An empty outcome for `n` vehicles (status Ok, nothing flown yet).
    pub(crate) fn new(n: usize) -> Self {
        Outcome {
            status: Status::Ok,
            n,
            arrival: [0.0; MAX_VEHICLES],
            arrived: [false; MAX_VEHICLES],
            miss: [0.0; MAX_VEHICLES],
            min_separation: f64::INFINITY,
            c1: 0.0,
            c2: 0.0,
            final_pos: [[0.0; 2]; MAX_VEHICLES],
            path_length: [0.0; MAX_VEHICLES],
            steps: 0,
            arrival_rate: [f64::NAN; MAX_VEHICLES],
            cross_track: [f64::NAN; MAX_VEHICLES],
            h_after_first_arrival: f64::NAN,
        }
    }
    /// Equality with NaN equal to NaN (bit for bit), for determinism checks.
    pub fn same_bits(&self, o: &Outcome) -> bool {
        let f = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        self.status == o.status
            && self.n == o.n
            && self.arrived == o.arrived
            && self.steps == o.steps
            && f(&self.arrival, &o.arrival)
            && f(&self.miss, &o.miss)
            && f(&self.path_length, &o.path_length)
            && f(&self.arrival_rate, &o.arrival_rate)
            && f(&self.cross_track, &o.cross_track)
            && f(
                &[self.min_separation, self.c1, self.c2, self.h_after_first_arrival],
                &[o.min_separation, o.c1, o.c2, o.h_after_first_arrival],
            )
            && self.final_pos.iter().zip(&o.final_pos).all(|(a, b)| f(a, b))
    }
}

/// Receives the trajectory as it is integrated (for traces); `()` records nothing.
pub trait Recorder<T: Real> {
    const ACTIVE: bool;
    fn record(&mut self, _t: f64, _dy: &Dynamics<T>, _y: &State<T>, _e: &Eval<T>, _active: &[bool; MAX_VEHICLES]) {}
    /// An arrival: recorders that thin the trajectory keep these points.
    fn record_event(&mut self, t: f64, dy: &Dynamics<T>, y: &State<T>, e: &Eval<T>, active: &[bool; MAX_VEHICLES]) {
        self.record(t, dy, y, e, active);
    }
}
impl<T: Real> Recorder<T> for () {
    const ACTIVE: bool = false;
}

/// One sampled point of a trace.
#[derive(Clone, Copy, Debug)]
pub struct TracePoint {
    pub t: f64,
    pub vehicle: usize,
    pub x: f64,
    pub y: f64,
    pub h: f64,
    pub psi: f64,
}

/// Records every `every`-th step of every flying vehicle (events always).
pub struct Trace {
    pub every: u64,
    pub points: Vec<TracePoint>,
    count: u64,
}

impl Trace {
    pub fn new(every: u64) -> Self {
        Trace { every: every.max(1), points: Vec::new(), count: 0 }
    }
    fn push<T: Real>(&mut self, t: f64, dy: &Dynamics<T>, y: &State<T>, e: &Eval<T>, active: &[bool; MAX_VEHICLES]) {
        for i in 0..dy.n {
            if active[i] {
                let [x, yy] = dy.position(y, i);
                let h = dy.terrain.height(x, yy).unwrap_or(f64::NAN);
                let psi = e.heading[i][1].to_f64().atan2(e.heading[i][0].to_f64());
                self.points.push(TracePoint { t, vehicle: i, x, y: yy, h, psi });
            }
        }
    }
}

impl<T: Real> Recorder<T> for Trace {
    const ACTIVE: bool = true;
    fn record(&mut self, t: f64, dy: &Dynamics<T>, y: &State<T>, e: &Eval<T>, active: &[bool; MAX_VEHICLES]) {
        if self.count % self.every == 0 {
            self.push(t, dy, y, e, active);
        }
        self.count += 1;
    }
    fn record_event(&mut self, t: f64, dy: &Dynamics<T>, y: &State<T>, e: &Eval<T>, active: &[bool; MAX_VEHICLES]) {
        self.push(t, dy, y, e, active);
    }
}

/// One classical RK4 step from (y, k1 = f(y)), written into `out`. The same arithmetic, in
/// the same order, as `rk4` in shaders/integrate.wgsl.
#[inline(always)]
pub fn rk4_into<T: Real>(
    dy: &Dynamics<T>,
    y: &State<T>,
    k1: &State<T>,
    h: T,
    active: &[bool; MAX_VEHICLES],
    out: &mut State<T>,
) -> Result<(), Fault> {
    let half = h * T::c(0.5);
    let mut e = Eval::zero();
    let mut acc = *k1;
    let mut ys = [T::zero(); NS];
    axpy_into(y, half, k1, &mut ys);
    dy.eval_into(&ys, active, &mut e)?;
    for j in 0..NS {
        acc[j] = acc[j] + T::c(2.0) * e.d[j];
    }
    axpy_into(y, half, &e.d, &mut ys);
    dy.eval_into(&ys, active, &mut e)?;
    for j in 0..NS {
        acc[j] = acc[j] + T::c(2.0) * e.d[j];
    }
    axpy_into(y, h, &e.d, &mut ys);
    dy.eval_into(&ys, active, &mut e)?;
    let sixth = h / T::c(6.0);
    for j in 0..NS {
        out[j] = y[j] + sixth * (acc[j] + e.d[j]);
    }
    Ok(())
}

#[inline(always)]
fn axpy_into<T: Real>(y: &State<T>, h: T, k: &State<T>, o: &mut State<T>) {
    for j in 0..NS {
        o[j] = y[j] + h * k[j];
    }
}

/// One classical RK4 step from (y, k1 = f(y)).
#[inline]
pub fn rk4_step<T: Real>(
    dy: &Dynamics<T>,
    y: &State<T>,
    k1: &State<T>,
    h: T,
    active: &[bool; MAX_VEHICLES],
) -> Result<State<T>, Fault> {
    let mut o = [T::zero(); NS];
    rk4_into(dy, y, k1, h, active, &mut o)?;
    Ok(o)
}

/// Cubic Hermite interpolation of a 2-D point over a step of length h, at fraction τ:
/// the point and its time derivative. Written in p1 − p0 (exact in floating point for
/// nearby points) because h00 p0 + h01 p1 and (d00 p0 + d01 p1)/h cancel catastrophically
/// in f32: 1500 ft from the target the latter lost 0.05 ft/s and moved an event by 0.09 of
/// a step.
#[inline(always)]
pub fn hermite<T: Real>(p0: [T; 2], v0: [T; 2], p1: [T; 2], v1: [T; 2], h: T, tau: T) -> ([T; 2], [T; 2]) {
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let (two, three) = (T::c(2.0), T::c(3.0));
    let h10 = t3 - two * t2 + tau;
    let h01 = three * t2 - two * t3;
    let h11 = t3 - t2;
    let d10 = three * t2 - T::c(4.0) * tau + T::one();
    let d01 = T::c(6.0) * (tau - t2);
    let d11 = three * t2 - two * tau;
    let mut p = [T::zero(); 2];
    let mut v = [T::zero(); 2];
    for k in 0..2 {
        let dp = p1[k] - p0[k];
        p[k] = p0[k] + h01 * dp + h * (h10 * v0[k] + h11 * v1[k]);
        v[k] = d01 * dp / h + d10 * v0[k] + d11 * v1[k];
    }
    (p, v)
}

/// A root of f on [0, hi] with f(0) < 0 ≤ f(hi), by the Illinois false-position method.
#[inline]
pub fn bracket_root<T: Real>(f: impl Fn(T) -> T, f0: T, hi: T, fhi: T) -> T {
    let (mut a, mut fa, mut b, mut fb) = (T::zero(), f0, hi, fhi);
    let tol = T::epsilon() * T::c(8.0);
    let mut side = 0i32;
    for _ in 0..60 {
        if b - a <= tol {
            break;
        }
        let denom = fb - fa;
        let mut c = if denom > T::zero() { (a * fb - b * fa) / denom } else { (a + b) * T::c(0.5) };
        if !(c > a && c < b) {
            c = (a + b) * T::c(0.5);
        }
        let fc = f(c);
        if fc < T::zero() {
            a = c;
            fa = fc;
            if side == -1 {
                fb = fb * T::c(0.5);
            }
            side = -1;
        } else {
            b = c;
            fb = fc;
            if side == 1 {
                fa = fa * T::c(0.5);
            }
            side = 1;
        }
        if fc == T::zero() {
            return c;
        }
    }
    // The right end keeps f ≥ 0: the event has happened there.
    b
}

#[inline(always)]
fn dot<T: Real>(a: [T; 2], b: [T; 2]) -> T {
    a[0] * b[0] + a[1] * b[1]
}

/// One candidate's flight, advanced one step (or one event) at a time; `integrate` runs it
/// to the end. Plain steps take a short path (`has_event`, `accept`), the loop shape of the
/// WGSL kernel's plain-step loop; steps with events take the general path.
#[derive(Clone, Copy, Debug)]
pub struct Flight<T: Real> {
    pub out: Outcome,
    pub active: [bool; MAX_VEHICLES],
    pub y: State<T>,
    /// The right-hand side at `y`.
    pub e: Eval<T>,
    pub t_base: f64,
    pub since: u64,
    pub first_arrival_seen: bool,
    pub done: bool,
}

impl<T: Real> Flight<T> {
    /// The flight at t = 0 (already done when the right-hand side is undefined there).
    pub fn start<R: Recorder<T>>(dy: &Dynamics<T>, y0: State<T>, rec: &mut R) -> Self {
        let n = dy.n;
        let mut out = Outcome::new(n);
        let mut active = [false; MAX_VEHICLES];
        active[..n].fill(true);
        let y = y0;
        let mut f =
            Flight { out, active, y, e: Eval::zero(), t_base: 0.0, since: 0, first_arrival_seen: false, done: false };
        match dy.eval(&y, &active) {
            Ok(e) => f.e = e,
            Err(fault) => {
                f.finish(dy, &y, 0.0, Status::from_fault(fault));
                return f;
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                let d = [
                    dy.start_offset[i][j][0] + y[4 * i] - y[4 * j],
                    dy.start_offset[i][j][1] + y[4 * i + 1] - y[4 * j + 1],
                ];
                out.min_separation = out.min_separation.min(dot(d, d).sqrt().to_f64());
            }
        }
        f.out.min_separation = out.min_separation;
        active = f.active;
        if R::ACTIVE {
            rec.record(0.0, dy, &y, &f.e, &active);
        }
        f
    }

    /// Ends the flight: vehicles still flying get the time, range and position at `y`.
    fn finish(&mut self, dy: &Dynamics<T>, y: &State<T>, t: f64, status: Status) {
        finish_outcome(&mut self.out, dy, y, t, &self.active, status);
        self.done = true;
    }

    /// Advances one RK4 step, or to the next event inside it.
    #[inline]
    pub fn step<R: Recorder<T>>(&mut self, dy: &Dynamics<T>, set: &Settings, rec: &mut R) {
        let mut y1 = [T::zero(); NS];
        let mut e1 = Eval::zero();
        let remaining = set.t_max - (self.t_base + self.since as f64 * set.dt);
        if remaining >= set.dt {
            let h = T::c(set.dt);
            let ok = rk4_into(dy, &self.y, &self.e.d, h, &self.active, &mut y1)
                .and_then(|_| dy.eval_into(&y1, &self.active, &mut e1));
            if ok.is_ok() && !self.has_event(dy, set, &y1, &e1) {
                self.accept(dy, set, &y1, &e1, rec);
                return;
            }
        }
        self.event_step(dy, set, rec);
    }

    /// Whether the step to (y1, e1) holds something the plain step does not handle: an
    /// arrival, a capture, a closest approach of a pair inside the step, or a collision.
    #[inline(always)]
    pub fn has_event(&self, dy: &Dynamics<T>, set: &Settings, y1: &State<T>, e1: &Eval<T>) -> bool {
        let (y, e) = (&self.y, &self.e);
        let rc2 = T::c(set.capture_radius * set.capture_radius);
        let rcol = T::c(set.collision_radius);
        let mut ev = false;
        for i in 0..dy.n {
            if self.active[i] {
                let tg = dy.target[i];
                let r0 = [y[4 * i] - tg[0], y[4 * i + 1] - tg[1]];
                let r1 = [y1[4 * i] - tg[0], y1[4 * i + 1] - tg[1]];
                let g0 = dot(r0, [e.d[4 * i], e.d[4 * i + 1]]);
                let g1 = dot(r1, [e1.d[4 * i], e1.d[4 * i + 1]]);
                ev |= (g0 < T::zero() && g1 >= T::zero()) || (rc2 > T::zero() && dot(r1, r1) <= rc2);
                for j in i + 1..dy.n {
                    if self.active[j] {
                        let off = dy.start_offset[i][j];
                        let d0 = [off[0] + y[4 * i] - y[4 * j], off[1] + y[4 * i + 1] - y[4 * j + 1]];
                        let d1 = [off[0] + y1[4 * i] - y1[4 * j], off[1] + y1[4 * i + 1] - y1[4 * j + 1]];
                        let w0 = [e.d[4 * i] - e.d[4 * j], e.d[4 * i + 1] - e.d[4 * j + 1]];
                        let w1 = [e1.d[4 * i] - e1.d[4 * j], e1.d[4 * i + 1] - e1.d[4 * j + 1]];
                        ev |= (dot(d0, w0) < T::zero() && dot(d1, w1) > T::zero()) || dot(d1, d1) < rcol * rcol;
                    }
                }
            }
        }
        ev
    }

    /// Takes a plain step (no event inside it) to (y1, e1).
    #[inline(always)]
    pub fn accept<R: Recorder<T>>(
        &mut self,
        dy: &Dynamics<T>,
        set: &Settings,
        y1: &State<T>,
        e1: &Eval<T>,
        rec: &mut R,
    ) {
        let hf = set.dt;
        for i in 0..dy.n {
            if self.active[i] {
                let (a, b) = ([self.e.d[4 * i], self.e.d[4 * i + 1]], [e1.d[4 * i], e1.d[4 * i + 1]]);
                self.out.path_length[i] += 0.5 * hf * (dot(a, a).sqrt() + dot(b, b).sqrt()).to_f64();
                for j in i + 1..dy.n {
                    if self.active[j] {
                        let off = dy.start_offset[i][j];
                        let d1 = [off[0] + y1[4 * i] - y1[4 * j], off[1] + y1[4 * i + 1] - y1[4 * j + 1]];
                        self.out.min_separation = self.out.min_separation.min(dot(d1, d1).sqrt().to_f64());
                    }
                }
            }
        }
        self.y = *y1;
        self.e = *e1;
        self.since += 1;
        self.out.steps += 1;
        if R::ACTIVE {
            let t = self.t_base + self.since as f64 * set.dt;
            rec.record(t, dy, &self.y, &self.e, &self.active);
        }
    }

    /// The general step: events located and split, faults, t_max.
    fn event_step<R: Recorder<T>>(&mut self, dy: &Dynamics<T>, set: &Settings, rec: &mut R) {
        let n = dy.n;
        let rc2 = T::c(set.capture_radius * set.capture_radius);
        let rcol = T::c(set.collision_radius);
        let rcol2 = rcol * rcol;
        let Flight { mut out, mut active, mut y, mut e, mut t_base, mut since, mut first_arrival_seen, mut done } =
            *self;
        let mut t: f64;
        let finish = |out: &mut Outcome, y: &State<T>, t: f64, active: &[bool; MAX_VEHICLES], status: Status| {
            finish_outcome(out, dy, y, t, active, status);
        };
        let pos = |y: &State<T>, i: usize| [y[4 * i], y[4 * i + 1]];
        let vel = |e: &Eval<T>, i: usize| [e.d[4 * i], e.d[4 * i + 1]];
        let mut y1 = [T::zero(); NS];
        let mut e1 = Eval::zero();
        'body: {
            t = t_base + since as f64 * set.dt;
            let remaining = set.t_max - t;
            if remaining <= set.dt * 1e-9 {
                finish(&mut out, &y, t.min(set.t_max), &active, Status::Timeout);
                done = true;
                break 'body;
            }
            let hf = set.dt.min(remaining);
            let h = T::c(hf);
            if let Err(f) =
                rk4_into(dy, &y, &e.d, h, &active, &mut y1).and_then(|_| dy.eval_into(&y1, &active, &mut e1))
            {
                if f == Fault::LeftTerrain {
                    // Locate the exit inside the step (bisection on the sub-step length), so
                    // the end time and state are continuous in the parameters.
                    let (mut lo, mut hi) = (T::zero(), T::one());
                    let mut ylo = y;
                    for _ in 0..30 {
                        let mid = (lo + hi) * T::c(0.5);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        let inside = rk4_into(dy, &y, &e.d, h * mid, &active, &mut y1)
                            .and_then(|_| dy.eval_into(&y1, &active, &mut e1));
                        if inside.is_ok() {
                            lo = mid;
                            ylo = y1;
                        } else {
                            hi = mid;
                        }
                    }
                    finish(&mut out, &ylo, t + hf * lo.to_f64(), &active, Status::LeftTerrain);
                } else {
                    finish(&mut out, &y, t, &active, Status::from_fault(f));
                }
                done = true;
                break 'body;
            }

            // Arrivals: the earliest event fraction in (0, 1].
            let mut tau_ev = T::c(2.0);
            let mut who = usize::MAX;
            for i in 0..n {
                if !active[i] {
                    continue;
                }
                let tg = dy.target[i];
                let r0 = [y[4 * i] - tg[0], y[4 * i + 1] - tg[1]];
                let r1 = [y1[4 * i] - tg[0], y1[4 * i + 1] - tg[1]];
                let (v0, v1) = (vel(&e, i), vel(&e1, i));
                let mut tau = None;
                if rc2 > T::zero() && dot(r0, r0) > rc2 && dot(r1, r1) <= rc2 {
                    let f = |s: T| {
                        let (p, _) = hermite(r0, v0, r1, v1, h, s);
                        rc2 - dot(p, p)
                    };
                    tau = Some(bracket_root(f, rc2 - dot(r0, r0), T::one(), rc2 - dot(r1, r1)));
                }
                let (g0, g1) = (dot(r0, v0), dot(r1, v1));
                if tau.is_none() && g0 < T::zero() && g1 >= T::zero() {
                    let f = |s: T| {
                        let (p, v) = hermite(r0, v0, r1, v1, h, s);
                        dot(p, v)
                    };
                    tau = Some(bracket_root(f, g0, T::one(), g1));
                }
                if let Some(tau) = tau {
                    if tau < tau_ev {
                        tau_ev = tau;
                        who = i;
                    }
                }
            }
            // Refine the arrival time first, so that the separation below is taken up to it.
            let mut ye = y;
            let mut last_slope = T::zero();
            if who != usize::MAX {
                let mut ee = Eval::zero();
                // Split the step at the arrival: integrate to the event, remove the vehicle.
                // The Hermite estimate of the event time is O(h³) (it uses the interpolant's
                // derivative); Newton steps on the event function of the RK4 sub-step state
                // bring it to the integrator's own order.
                let tg = dy.target[who];
                let r0 = [y[4 * who] - tg[0], y[4 * who + 1] - tg[1]];
                let r1 = [y1[4 * who] - tg[0], y1[4 * who + 1] - tg[1]];
                let (v0, v1) = (vel(&e, who), vel(&e1, who));
                let capture = rc2 > T::zero() && dot(r1, r1) <= rc2;
                let event = |r: [T; 2], v: [T; 2]| if capture { rc2 - dot(r, r) } else { dot(r, v) };
                let slope = |s: T| {
                    let ds = T::c(1e-3);
                    let g = |s: T| {
                        let (p, v) = hermite(r0, v0, r1, v1, h, s);
                        event(p, v)
                    };
                    (g(s + ds) - g(s - ds)) / (ds + ds)
                };
                let mut ok = false;
                for _ in 0..3 {
                    let fault = rk4_into(dy, &y, &e.d, h * tau_ev, &active, &mut ye)
                        .and_then(|_| dy.eval_into(&ye, &active, &mut ee));
                    if let Err(f) = fault {
                        finish(&mut out, &y, t, &active, Status::from_fault(f));
                        done = true;
                        break 'body;
                    }
                    let g = event([ye[4 * who] - tg[0], ye[4 * who + 1] - tg[1]], vel(&ee, who));
                    let sl = slope(tau_ev);
                    last_slope = sl;
                    if !(sl > T::zero()) {
                        ok = true;
                        break;
                    }
                    let next = (tau_ev - g / sl).max(T::zero()).min(T::one());
                    let done = (next - tau_ev).abs() <= T::epsilon() * T::c(4.0);
                    tau_ev = next;
                    if done {
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    // Not converged in three Newton steps: keep the last estimate's state.
                    if let Err(f) = rk4_into(dy, &y, &e.d, h * tau_ev, &active, &mut ye) {
                        finish(&mut out, &y, t, &active, Status::from_fault(f));
                        done = true;
                        break 'body;
                    }
                }
            }
            let lim = if who == usize::MAX { T::one() } else { tau_ev };

            // Separation over [0, lim] of the step, from the Hermite interpolant of each pair.
            let mut tau_col = T::c(2.0);
            for i in 0..n {
                if !active[i] {
                    continue;
                }
                for j in i + 1..n {
                    if !active[j] {
                        continue;
                    }
                    let off = dy.start_offset[i][j];
                    let (pi0, pj0, pi1, pj1) = (pos(&y, i), pos(&y, j), pos(&y1, i), pos(&y1, j));
                    let d0 = [off[0] + pi0[0] - pj0[0], off[1] + pi0[1] - pj0[1]];
                    let d1 = [off[0] + pi1[0] - pj1[0], off[1] + pi1[1] - pj1[1]];
                    let (vi0, vj0, vi1, vj1) = (vel(&e, i), vel(&e, j), vel(&e1, i), vel(&e1, j));
                    let w0 = [vi0[0] - vj0[0], vi0[1] - vj0[1]];
                    let w1 = [vi1[0] - vj1[0], vi1[1] - vj1[1]];
                    let (dl, wl) = if lim < T::one() { hermite(d0, w0, d1, w1, h, lim) } else { (d1, w1) };
                    let (mut dmin2, mut at) = (dot(dl, dl), lim);
                    let (g0, gl) = (dot(d0, w0), dot(dl, wl));
                    if g0 < T::zero() && gl > T::zero() {
                        let f = |s: T| {
                            let (p, v) = hermite(d0, w0, d1, w1, h, s);
                            dot(p, v)
                        };
                        let tm = bracket_root(f, g0, lim, gl);
                        let (p, _) = hermite(d0, w0, d1, w1, h, tm);
                        if dot(p, p) < dmin2 {
                            dmin2 = dot(p, p);
                            at = tm;
                        }
                    }
                    out.min_separation = out.min_separation.min(dmin2.sqrt().to_f64());
                    if dmin2 < rcol2 {
                        let f = |s: T| {
                            let (p, _) = hermite(d0, w0, d1, w1, h, s);
                            rcol2 - dot(p, p)
                        };
                        let d02 = dot(d0, d0);
                        let tc = if d02 <= rcol2 { T::zero() } else { bracket_root(f, rcol2 - d02, at, rcol2 - dmin2) };
                        tau_col = tau_col.min(tc);
                    }
                }
            }

            if tau_col <= T::one() {
                // Ends at the collision, integrated to it.
                let yc =
                    if tau_col > T::zero() { rk4_step(dy, &y, &e.d, h * tau_col, &active).unwrap_or(y) } else { y };
                t += hf * tau_col.to_f64();
                finish(&mut out, &yc, t, &active, Status::Collided);
                done = true;
                break 'body;
            }

            if who != usize::MAX {
                let he = h * tau_ev;
                let te = t + hf * tau_ev.to_f64();
                // The right-hand side at the event, once: trace, path length, cross-track
                // (as the kernel's `ke`).
                let e_at = dy.eval(&ye, &active).ok();
                if R::ACTIVE {
                    if let Some(ee) = &e_at {
                        rec.record_event(te, dy, &ye, ee, &active);
                    }
                }
                for i in 0..n {
                    if active[i] {
                        // Trapezoid on the horizontal speed over the partial step.
                        let a = vel(&e, i);
                        let b = e_at.as_ref().map_or(a, |ee| vel(ee, i));
                        out.path_length[i] += 0.5 * he.to_f64() * (dot(a, a).sqrt() + dot(b, b).sqrt()).to_f64();
                    }
                }
                let r = [ye[4 * who] - dy.target[who][0], ye[4 * who + 1] - dy.target[who][1]];
                out.arrival[who] = te;
                out.arrived[who] = true;
                let v2 = {
                    let v0 = vel(&e, who);
                    dot(v0, v0).to_f64().max(1e-300)
                };
                // The slope is per unit step fraction: d/dτ = h d/dt.
                out.arrival_rate[who] = last_slope.to_f64() / hf / v2;
                out.miss[who] = dot(r, r).sqrt().to_f64();
                if let Some(ev) = &e_at {
                    let v = [ev.d[4 * who].to_f64(), ev.d[4 * who + 1].to_f64()];
                    let sp = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-300);
                    out.cross_track[who] = (v[0] * r[1].to_f64() - v[1] * r[0].to_f64()) / sp;
                }
                out.final_pos[who] = dy.position(&ye, who);
                if dy.form == Form::Paper {
                    match dy.paper_hamiltonian_after_arrival(&ye, &active, who) {
                        Ok(hp) => {
                            ye[crate::dynamics::PAPER_H] = hp;
                        }
                        Err(f) => {
                            finish(&mut out, &ye, te, &active, Status::from_fault(f));
                            done = true;
                            break 'body;
                        }
                    }
                }
                active[who] = false;
                out.steps += 1;
                y = ye;
                t = te;
                t_base = te;
                since = 0;
                if !active.iter().any(|&a| a) {
                    finish(&mut out, &y, t, &active, Status::Ok);
                    done = true;
                    break 'body;
                }
                e = match dy.eval(&y, &active) {
                    Ok(v) => v,
                    Err(f) => {
                        finish(&mut out, &y, t, &active, Status::from_fault(f));
                        done = true;
                        break 'body;
                    }
                };
                if !first_arrival_seen {
                    first_arrival_seen = true;
                    if dy.form == Form::Costate {
                        out.h_after_first_arrival = dy.hamiltonian(&y, &active).map(|v| v.to_f64()).unwrap_or(f64::NAN);
                    } else if active[1] {
                        out.h_after_first_arrival = y[crate::dynamics::PAPER_H].to_f64();
                    } else {
                        // Vehicle 1 flies on alone: H = L − |λ1| V1 with |λ1| = −λx1 / cos ψ1.
                        let m1 = -y[crate::dynamics::PAPER_LX1] / e.heading[0][0];
                        out.h_after_first_arrival = (e.lag - m1 * dy.speed[0]).to_f64();
                    }
                }
                break 'body;
            }

            for i in 0..n {
                if active[i] {
                    let (a, b) = (vel(&e, i), vel(&e1, i));
                    out.path_length[i] += 0.5 * hf * (dot(a, a).sqrt() + dot(b, b).sqrt()).to_f64();
                }
            }
            std::mem::swap(&mut y, &mut y1);
            std::mem::swap(&mut e, &mut e1);
            since += 1;
            t = t_base + since as f64 * set.dt;
            out.steps += 1;
            if R::ACTIVE {
                rec.record(t, dy, &y, &e, &active);
            }
        }
        *self = Flight { out, active, y, e, t_base, since, first_arrival_seen, done };
    }
}

fn finish_outcome<T: Real>(
    out: &mut Outcome,
    dy: &Dynamics<T>,
    y: &State<T>,
    t: f64,
    active: &[bool; MAX_VEHICLES],
    status: Status,
) {
    out.status = status;
    for i in 0..dy.n {
        if active[i] {
            out.arrival[i] = t;
            let p = [y[4 * i] - dy.target[i][0], y[4 * i + 1] - dy.target[i][1]];
            out.miss[i] = dot(p, p).sqrt().to_f64();
            out.final_pos[i] = dy.position(y, i);
        }
    }
    out.c1 = y[C1].to_f64();
    out.c2 = y[C2].to_f64();
}

/// Candidates advanced together by [`integrate_lanes`].
pub const LANES: usize = 4;

/// Integrates candidates `LANES` at a time, RK4 stage by stage across the lanes. One
/// candidate's step is a chain of dependent long-latency operations (each stage needs the
/// last; each holds a square root and divisions), so one candidate alone leaves the core
/// waiting; the lanes' chains are independent and the core overlaps them. Each lane runs
/// exactly the scalar kernel's arithmetic (the same functions, the same order), so results
/// are identical bit for bit to [`integrate`]; a lane with an event takes the scalar general
/// step, and a finished lane is refilled from the queue at once.
pub fn integrate_lanes<T: Real>(dy: &Dynamics<T>, y0s: &[State<T>], set: &Settings) -> Vec<Outcome> {
    const L: usize = LANES;
    let mut out: Vec<Option<Outcome>> = vec![None; y0s.len()];
    let mut next = 0;
    let mut lanes: [Option<(usize, Flight<T>)>; L] = Default::default();
    let mut refill = |slot: &mut Option<(usize, Flight<T>)>, out: &mut Vec<Option<Outcome>>| {
        *slot = None;
        while next < y0s.len() {
            let k = next;
            next += 1;
            let f = Flight::start(dy, y0s[k], &mut ());
            if f.done {
                out[k] = Some(f.out);
            } else {
                *slot = Some((k, f));
                return;
            }
        }
    };
    for slot in lanes.iter_mut() {
        refill(slot, &mut out);
    }
    let h = T::c(set.dt);
    let half = h * T::c(0.5);
    let sixth = h / T::c(6.0);
    let zero_state = [T::zero(); NS];
    let mut ys = [zero_state; L];
    let mut acc = [zero_state; L];
    let mut e = [Eval::zero(); L];
    let mut y1 = [zero_state; L];
    let mut e1 = [Eval::zero(); L];
    while lanes.iter().any(Option::is_some) {
        // Which lanes take a plain step (a full dt before t_max), and whether it evaluates.
        let mut ok = [false; L];
        for (l, slot) in lanes.iter().enumerate() {
            if let Some((_, f)) = slot {
                ok[l] = set.t_max - (f.t_base + f.since as f64 * set.dt) >= set.dt;
            }
        }
        // rk4_into, one stage for every lane in turn.
        for stage in 0..3 {
            for l in 0..L {
                if !ok[l] {
                    continue;
                }
                let f = &lanes[l].as_ref().unwrap().1;
                let (k, w) = if stage == 0 { (&f.e.d, half) } else { (&e[l].d, if stage == 1 { half } else { h }) };
                if stage == 0 {
                    acc[l] = f.e.d;
                }
                axpy_into(&f.y, w, k, &mut ys[l]);
                ok[l] = dy.eval_into(&ys[l], &f.active, &mut e[l]).is_ok();
                if ok[l] && stage < 2 {
                    for j in 0..NS {
                        acc[l][j] = acc[l][j] + T::c(2.0) * e[l].d[j];
                    }
                }
            }
        }
        for l in 0..L {
            if !ok[l] {
                continue;
            }
            let f = &lanes[l].as_ref().unwrap().1;
            for j in 0..NS {
                y1[l][j] = f.y[j] + sixth * (acc[l][j] + e[l].d[j]);
            }
            ok[l] = dy.eval_into(&y1[l], &f.active, &mut e1[l]).is_ok();
        }
        for l in 0..L {
            let Some((k, f)) = lanes[l].as_mut() else { continue };
            if ok[l] && !f.has_event(dy, set, &y1[l], &e1[l]) {
                f.accept(dy, set, &y1[l], &e1[l], &mut ());
            } else {
                f.event_step(dy, set, &mut ());
            }
            if f.done {
                out[*k] = Some(f.out);
                refill(&mut lanes[l], &mut out);
            }
        }
    }
    out.into_iter().map(|o| o.expect("every candidate finishes")).collect()
}

/// Integrates one candidate from its initial state.
pub fn integrate<T: Real, R: Recorder<T>>(dy: &Dynamics<T>, y0: State<T>, set: &Settings, rec: &mut R) -> Outcome {
    let mut f = Flight::start(dy, y0, rec);
    while !f.done {
        f.step(dy, set, rec);
    }
    f.out
}
