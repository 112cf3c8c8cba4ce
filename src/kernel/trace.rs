//! Receiving the trajectory as it is integrated: [`Recorder`] (`()` records nothing) and
//! [`Trace`], the sampled points of a candidate's paths.

use super::dynamics::{Dynamics, Eval};
use super::state::State;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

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
