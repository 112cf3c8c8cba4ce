//! Integration of one extremal (PROBLEM.md §7): plain RK4 steps while nothing happens inside
//! them, and the event step when something does — t_max, the terrain's edge, an arrival
//! (located, refined, the step split there), a close pass or a collision. Mirrored by
//! shaders/integrate.wgsl (`main`'s plain-step loop, then `event_step`).

use super::apply::{apply_arrival, apply_collision, apply_step};
use super::dynamics::{Dynamics, Fault, Shape};
use super::flight::Flight;
use super::locate::{locate_arrival, locate_exit};
use super::outcome::{Outcome, Status};
use super::refine::refine_arrival;
use super::separation::separation;
use super::state::State;
use super::step::{accept, rk4_eval, step, Scratch, StepEnds};
use super::trace::Recorder;
use crate::constants::TIMEOUT_TOL;
use crate::problem::Settings;
use crate::real::Real;

impl<T: Real> Flight<T> {
    /// Advances one plain step, or else one event step (the scalar kernel's step).
    #[inline(never)]
    pub fn step<R: Recorder<T>>(&mut self, dy: &Dynamics<T>, set: &Settings, rec: &mut R) {
        self.step_as(dy, set, rec, dy.shape(), &mut Scratch::new());
    }

    /// [`Flight::step`] with the shape given (a constant where the caller is compiled per
    /// shape, `kernel::lanes`) and the plain step's scratch space the caller's.
    #[inline(always)]
    pub fn step_as<R: Recorder<T>>(
        &mut self,
        dy: &Dynamics<T>,
        set: &Settings,
        rec: &mut R,
        shape: Shape,
        s: &mut Scratch<T, 1>,
    ) {
        if self.until.is_some_and(|u| self.ln.since[0] <= u) && !self.hopeless(dy) {
            let mut plain = [true];
            step(dy, shape, set, &self.ln, s, &mut plain);
            if plain[0] {
                accept(dy, shape, set, &mut self.ln, s);
                if R::ACTIVE {
                    let (y, active) = (self.y(), self.active());
                    if let Ok(e) = dy.eval(&y, &active) {
                        rec.record(self.t(set), dy, &y, &e, &active);
                    }
                }
                return;
            }
        }
        self.event_step(dy, set, rec);
    }

    /// Steps the flight until it ends ([`Flight::step_as`], one scratch space for all its
    /// steps): from its start ([`integrate_as`]) or resumed at a node (`search::multiple`).
    #[inline(always)]
    pub fn fly_to_end<R: Recorder<T>>(&mut self, dy: &Dynamics<T>, set: &Settings, rec: &mut R, shape: Shape) {
        let mut s = Scratch::new();
        while !self.done {
            self.step_as(dy, set, rec, shape, &mut s);
        }
    }

    /// Whether the flight is hopeless under the batch's early stop (`kernel::prune`).
    #[inline(always)]
    pub fn hopeless(&self, dy: &Dynamics<T>) -> bool {
        dy.prune
            .as_ref()
            .is_some_and(|b| super::prune::hopeless(b, dy.n, &dy.target, |j| self.ln.y[j][0], |i| self.ln.act[i][0]))
    }

    /// The event step, in stages: the early stop; t_max; the RK4 step (a fault ends the
    /// flight, leaving the grid located inside the step); the earliest arrival located and
    /// refined; the separation up to it; then the collision, the arrival or the whole step
    /// applied. The lane kernel's lanes with an event come here directly; not inlined, so one
    /// copy serves every shape it is compiled for.
    #[inline(never)]
    pub fn event_step<R: Recorder<T>>(&mut self, dy: &Dynamics<T>, set: &Settings, rec: &mut R) {
        self.merge_separation();
        let (y, k, act) = (self.y(), self.k(), self.active());
        let t = self.t(set);
        if self.hopeless(dy) {
            return self.finish(dy, &y, t, Status::Pruned);
        }
        let remaining = set.t_max - t;
        if remaining <= set.dt * TIMEOUT_TOL {
            return self.finish(dy, &y, t.min(set.t_max), Status::Timeout);
        }
        let hf = set.dt.min(remaining);
        let h = T::c(hf);
        let (y1, k1) = match rk4_eval(dy, &act, &y, &k, h) {
            Ok(ends) => ends,
            Err(Fault::LeftTerrain) => {
                let (lo, ylo) = locate_exit(dy, &act, &y, &k, h);
                return self.finish(dy, &ylo, t + hf * lo.to_f64(), Status::LeftTerrain);
            }
            Err(fault) => return self.finish(dy, &y, t, Status::from_fault(fault)),
        };
        let st = StepEnds { y, k, y1, k1, h, hf, t };
        // Refine the arrival time first, so that the separation below is taken up to it.
        let arrival = match locate_arrival(dy, set, &act, &st) {
            Some((who, tau)) => match refine_arrival(dy, set, &act, &st, who, tau) {
                Ok(a) => Some(a),
                Err(fault) => return self.finish(dy, &y, t, Status::from_fault(fault)),
            },
            None => None,
        };
        let lim = arrival.map_or(T::one(), |a| a.tau);
        let tau_col = separation(dy, set, &act, &st, lim, &mut self.out.min_separation);
        if tau_col <= T::one() {
            apply_collision(self, dy, &st, tau_col);
        } else if let Some(a) = &arrival {
            apply_arrival(self, dy, set, &st, a, rec);
        } else {
            apply_step(self, dy, set, &st, rec);
        }
    }
}

/// Integrates one candidate from its initial state (the scalar kernel).
pub fn integrate<T: Real, R: Recorder<T>>(dy: &Dynamics<T>, y0: State<T>, set: &Settings, rec: &mut R) -> Outcome {
    integrate_as(dy, y0, set, rec, dy.shape())
}

/// [`integrate`] with the shape given: a constant in the single flight's kernel compiled per
/// shape (`kernel::lanes::LaneKernel::integrate_one`), the same steps.
#[inline(always)]
pub fn integrate_as<T: Real, R: Recorder<T>>(
    dy: &Dynamics<T>,
    y0: State<T>,
    set: &Settings,
    rec: &mut R,
    shape: Shape,
) -> Outcome {
    let mut f = Flight::start(dy, set, y0, rec);
    f.fly_to_end(dy, set, rec, shape);
    f.out
}
