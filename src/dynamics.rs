//! Equations of motion and costates for N constant-speed vehicles (PROBLEM.md §2–§5).
//!
//! One flat state vector serves both forms so that the integrator, the events and the
//! accumulators are shared. Per vehicle i the slots are `4i..4i+4`:
//! - costate form: (x, y, λx, λy) — the reference semantics, no singularity;
//! - paper form (simplified, two vehicles): (x, y, ψ, ·) with λx1 in slot 3 and, in slot 7,
//!   the Hamiltonian of the vehicles still flying (0 until the first arrival).
//!
//! Slots 16 and 17 accumulate c1 = ∫(1−K) + K Σ f̂ dt and c2 = ∫ W Σ 1/d dt. Positions are
//! stored relative to each vehicle's start, so f32 keeps its precision on long flights.

use crate::real::Real;
use crate::scenario::{Form, Model, Scenario, MAX_VEHICLES};
use crate::terrain::{Terrain, TerrainSample};

/// Length of the state vector.
pub const NS: usize = 4 * MAX_VEHICLES + 2;
pub const C1: usize = 4 * MAX_VEHICLES;
pub const C2: usize = 4 * MAX_VEHICLES + 1;
/// Slot of the paper form's remaining-vehicles Hamiltonian.
pub const PAPER_H: usize = 7;
/// Slot of the paper form's λx1.
pub const PAPER_LX1: usize = 3;

pub type State<T> = [T; NS];

/// Why the right-hand side could not be evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A vehicle is off the terrain grid.
    LeftTerrain,
    /// The heading is undefined: |λ|e = 0, or the paper form's cos ψ1 → 0.
    Singular,
}

/// The right-hand side at one state, with what the events and outputs need.
#[derive(Clone, Copy, Debug)]
pub struct Eval<T> {
    pub d: State<T>,
    /// (cos ψ, sin ψ) of each flying vehicle, in the e-basis.
    pub heading: [[T; 2]; MAX_VEHICLES],
    /// The running cost L.
    pub lag: T,
}

impl<T: Real> Eval<T> {
    pub fn zero() -> Self {
        Eval { d: [T::zero(); NS], heading: [[T::zero(); 2]; MAX_VEHICLES], lag: T::zero() }
    }
}

/// |cos ψ1| below which the paper form reports `singular` (ψ1 within 0.057° of ±90°):
/// there λx1 and cos ψ1 both pass through zero and |λ1| = −λx1/cos ψ1 is 0/0.
pub const PAPER_COS_TOL: f64 = 1e-3;

/// Constants of one problem in kernel precision, shared by every candidate.
#[derive(Clone, Debug)]
pub struct Dynamics<'a, T> {
    pub terrain: &'a Terrain,
    pub model: Model,
    pub form: Form,
    pub n: usize,
    pub k: T,
    pub w: T,
    pub h_ref: T,
    pub inv_h_scale: T,
    pub speed: [T; MAX_VEHICLES],
    /// Target relative to the vehicle's start.
    pub target: [[T; 2]; MAX_VEHICLES],
    /// Start in grid coordinates (fractional sample index).
    pub start_grid: [[T; 2]; MAX_VEHICLES],
    /// start_i − start_j.
    pub start_offset: [[[T; 2]; MAX_VEHICLES]; MAX_VEHICLES],
    pub inv_dx: T,
    pub inv_dy: T,
    /// Whether the terrain enters the right-hand side at all: on non-flat ground, with the
    /// LTP model or K ≠ 0. (On flat ground the LTP basis is the identity and every slope
    /// and curvature is exactly zero, so the flat sample is the exact terrain.)
    pub needs_slope: bool,
    /// f64 copies for reports.
    pub starts: [[f64; 2]; MAX_VEHICLES],
}

#[inline(always)]
fn sq<T: Real>(x: T) -> T {
    x * x
}

impl<'a, T: Real> Dynamics<'a, T> {
    pub fn new(s: &Scenario, terrain: &'a Terrain, model: Model, form: Form) -> Self {
        let n = s.vehicles.len();
        let z = [T::zero(); 2];
        let mut d = Dynamics {
            terrain,
            model,
            form,
            n,
            k: T::c(s.cost.k),
            w: T::c(s.cost.w),
            h_ref: T::c(s.cost.h_ref),
            inv_h_scale: T::c(1.0 / s.cost.h_scale),
            speed: [T::zero(); MAX_VEHICLES],
            target: [z; MAX_VEHICLES],
            start_grid: [z; MAX_VEHICLES],
            start_offset: [[z; MAX_VEHICLES]; MAX_VEHICLES],
            inv_dx: T::c(1.0 / terrain.dx),
            inv_dy: T::c(1.0 / terrain.dy),
            needs_slope: !terrain.is_flat && (model == Model::Ltp || s.cost.k != 0.0),
            starts: [[0.0; 2]; MAX_VEHICLES],
        };
        for (i, v) in s.vehicles.iter().enumerate() {
            d.speed[i] = T::c(v.speed);
            d.target[i] = [T::c(v.target[0] - v.start[0]), T::c(v.target[1] - v.start[1])];
            let (u, w) = terrain.grid_coords(v.start[0], v.start[1]);
            d.start_grid[i] = [T::c(u), T::c(w)];
            d.starts[i] = v.start;
            for (j, o) in s.vehicles.iter().enumerate() {
                d.start_offset[i][j] = [T::c(v.start[0] - o.start[0]), T::c(v.start[1] - o.start[1])];
            }
        }
        d
    }

    /// Terrain at vehicle i's relative position; `None` off the grid.
    #[inline(always)]
    pub fn terrain_at<const HESS: bool>(&self, i: usize, rx: T, ry: T) -> Option<TerrainSample<T>> {
        let u = self.start_grid[i][0] + rx * self.inv_dx;
        let v = self.start_grid[i][1] + ry * self.inv_dy;
        self.terrain.sample_grid::<T, HESS>(u, v)
    }

    /// Terrain sample for the right-hand side: a full sample when the slope matters, else
    /// only the bounds check and the (constant) height.
    #[inline(always)]
    fn terrain_rhs(&self, i: usize, rx: T, ry: T) -> Result<TerrainSample<T>, Fault> {
        if self.needs_slope {
            if self.model == Model::Ltp {
                self.terrain_at::<true>(i, rx, ry).ok_or(Fault::LeftTerrain)
            } else {
                self.terrain_at::<false>(i, rx, ry).ok_or(Fault::LeftTerrain)
            }
        } else {
            let u = self.start_grid[i][0] + rx * self.inv_dx;
            let v = self.start_grid[i][1] + ry * self.inv_dy;
            let umax = T::c((self.terrain.nx - 1) as f64);
            let vmax = T::c((self.terrain.ny - 1) as f64);
            if u >= T::zero() && u <= umax && v >= T::zero() && v <= vmax {
                // Flat ground (either model), or K = 0 with the simplified model: the height
                // only enters through K f̂, and on a flat grid it is the one sample value.
                Ok(TerrainSample { h: T::c(self.terrain.heights[0]), ..Default::default() })
            } else {
                Err(Fault::LeftTerrain)
            }
        }
    }

    /// The horizontal parts of the tangent-plane basis, e1 and e2, from the slopes (p, q).
    #[inline(always)]
    pub fn basis(&self, p: T, q: T) -> ([T; 2], [T; 2]) {
        match self.model {
            Model::Simplified => ([T::one(), T::zero()], [T::zero(), T::one()]),
            Model::Ltp => {
                let (a1s, r1, r2) = ltp_roots(p, q);
                ([r1, T::zero()], [-p * q * (r1 * r2), a1s * (r1 * r2)])
            }
        }
    }

    /// The right-hand side. `active[i]` is false for vehicles that have arrived.
    #[inline]
    pub fn eval(&self, y: &State<T>, active: &[bool; MAX_VEHICLES]) -> Result<Eval<T>, Fault> {
        let mut e = Eval::zero();
        self.eval_into(y, active, &mut e)?;
        Ok(e)
    }

    /// The right-hand side written into `e` (the hot path: no large values are moved).
    #[inline(always)]
    pub fn eval_into(&self, y: &State<T>, active: &[bool; MAX_VEHICLES], e: &mut Eval<T>) -> Result<(), Fault> {
        match self.form {
            Form::Costate => self.eval_costate(y, active, e),
            Form::Paper => self.eval_paper(y, active, e),
        }
    }

    #[inline]
    fn collision_terms(&self, y: &State<T>, active: &[bool; MAX_VEHICLES], dl: &mut [[T; 2]; MAX_VEHICLES]) -> T {
        let two_w = T::c(2.0) * self.w;
        let mut sum = T::zero();
        for i in 0..self.n {
            if !active[i] {
                continue;
            }
            for j in i + 1..self.n {
                if !active[j] {
                    continue;
                }
                let dx = self.start_offset[i][j][0] + (y[4 * i] - y[4 * j]);
                let dy = self.start_offset[i][j][1] + (y[4 * i + 1] - y[4 * j + 1]);
                let d = dx * dx + dy * dy;
                let inv = T::one() / d;
                sum = sum + inv;
                let f = two_w * inv * inv;
                dl[i][0] = dl[i][0] + f * dx;
                dl[i][1] = dl[i][1] + f * dy;
                dl[j][0] = dl[j][0] - f * dx;
                dl[j][1] = dl[j][1] - f * dy;
            }
        }
        self.w * sum
    }

    #[inline(always)]
    fn eval_costate(&self, y: &State<T>, active: &[bool; MAX_VEHICLES], e: &mut Eval<T>) -> Result<(), Fault> {
        let Eval { d, heading, lag } = e;
        *d = [T::zero(); NS];
        let mut dl = [[T::zero(); 2]; MAX_VEHICLES];
        let mut mask = T::zero();
        for i in 0..self.n {
            if !active[i] {
                continue;
            }
            let (rx, ry, lx, ly) = (y[4 * i], y[4 * i + 1], y[4 * i + 2], y[4 * i + 3]);
            let ts = self.terrain_rhs(i, rx, ry)?;
            mask = mask + (ts.h - self.h_ref) * self.inv_h_scale;
            let (p, q) = (ts.hx, ts.hy);
            let ltp = self.model == Model::Ltp;
            let (e1, e2) = self.basis(p, q);
            // The simplified model's basis is the identity: λ itself, not its products by 1
            // and 0, which the compiler keeps for IEEE zeros (239 fewer multiplies and as
            // many adds in the AVX-512 f32 lane kernels, which mirror this; the results
            // differ at most in the sign of a zero).
            let (a, b) = if ltp { (lx * e1[0] + ly * e1[1], lx * e2[0] + ly * e2[1]) } else { (lx, ly) };
            let m2 = a * a + b * b;
            if !(m2 > T::zero()) || !m2.is_finite() {
                return Err(Fault::Singular);
            }
            let inv_m = T::one() / m2.sqrt();
            let (c, s) = (-a * inv_m, -b * inv_m);
            heading[i] = [c, s];
            let v = self.speed[i];
            let (vx, vy) = if ltp { (c * e1[0] + s * e2[0], c * e1[1] + s * e2[1]) } else { (c, s) };
            d[4 * i] = v * vx;
            d[4 * i + 1] = v * vy;
            dl[i][0] = -self.k * p * self.inv_h_scale;
            dl[i][1] = -self.k * q * self.inv_h_scale;
            if ltp {
                let (ga, gb) = ltp_basis_gradients(lx, ly, &ts);
                dl[i][0] = dl[i][0] - v * (c * ga[0] + s * gb[0]);
                dl[i][1] = dl[i][1] - v * (c * ga[1] + s * gb[1]);
            }
        }
        let coll = self.collision_terms(y, active, &mut dl);
        for i in 0..self.n {
            if active[i] {
                d[4 * i + 2] = dl[i][0];
                d[4 * i + 3] = dl[i][1];
            }
        }
        let time_and_mask = (T::one() - self.k) + self.k * mask;
        d[C1] = time_and_mask;
        d[C2] = coll;
        *lag = time_and_mask + coll;
        Ok(())
    }

    #[inline(always)]
    fn eval_paper(&self, y: &State<T>, active: &[bool; MAX_VEHICLES], e: &mut Eval<T>) -> Result<(), Fault> {
        debug_assert!(self.n == 2 && self.model == Model::Simplified);
        let Eval { d, heading, lag: lag_out } = e;
        *d = [T::zero(); NS];
        let mut dl = [[T::zero(); 2]; MAX_VEHICLES];
        let mut mask = T::zero();
        for i in 0..2 {
            if !active[i] {
                continue;
            }
            let ts = self.terrain_rhs(i, y[4 * i], y[4 * i + 1])?;
            mask = mask + (ts.h - self.h_ref) * self.inv_h_scale;
            let psi = y[4 * i + 2];
            let (s, c) = psi.sin_cos();
            heading[i] = [c, s];
            d[4 * i] = self.speed[i] * c;
            d[4 * i + 1] = self.speed[i] * s;
            dl[i][0] = -self.k * ts.hx * self.inv_h_scale;
            dl[i][1] = -self.k * ts.hy * self.inv_h_scale;
        }
        let coll = self.collision_terms(y, active, &mut dl);
        let time_and_mask = (T::one() - self.k) + self.k * mask;
        let lag = time_and_mask + coll;
        // |λ1| from λx1 (eq 12); |λ2| from the conserved Hamiltonian (eqs 13–14).
        let mut m = [T::zero(); 2];
        if active[0] {
            let c1 = heading[0][0];
            if c1.abs() < T::c(PAPER_COS_TOL) {
                return Err(Fault::Singular);
            }
            m[0] = -y[PAPER_LX1] / c1;
        }
        if active[1] {
            m[1] = (lag - m[0] * self.speed[0] - y[PAPER_H]) / self.speed[1];
        }
        for i in 0..2 {
            if !active[i] {
                continue;
            }
            if !(m[i] > T::zero()) || !m[i].is_finite() {
                return Err(Fault::Singular);
            }
            let [c, s] = heading[i];
            // ψ̇ = (sin ψ λ̇x − cos ψ λ̇y)/|λ| (eqs 22–23), from λ = −|λ|(cos ψ, sin ψ).
            d[4 * i + 2] = (s * dl[i][0] - c * dl[i][1]) / m[i];
        }
        if active[0] {
            d[PAPER_LX1] = dl[0][0];
        }
        d[C1] = time_and_mask;
        d[C2] = coll;
        *lag_out = lag;
        Ok(())
    }

    /// The running cost L at a state (positions only).
    pub fn running_cost(&self, y: &State<T>, active: &[bool; MAX_VEHICLES]) -> Result<T, Fault> {
        let mut mask = T::zero();
        for i in 0..self.n {
            if active[i] {
                let ts = self.terrain_rhs(i, y[4 * i], y[4 * i + 1])?;
                mask = mask + (ts.h - self.h_ref) * self.inv_h_scale;
            }
        }
        let mut dl = [[T::zero(); 2]; MAX_VEHICLES];
        let coll = self.collision_terms(y, active, &mut dl);
        Ok((T::one() - self.k) + self.k * mask + coll)
    }

    /// Paper form: the Hamiltonian of the vehicles still flying once vehicle `arrived` has
    /// left, H+ = L+ + λ2·v2 with |λ2| taken from H = 0 just before (costates are continuous).
    pub fn paper_hamiltonian_after_arrival(
        &self,
        y: &State<T>,
        before: &[bool; MAX_VEHICLES],
        arrived: usize,
    ) -> Result<T, Fault> {
        if arrived == 1 || !before[1] {
            // Vehicle 1 keeps λx1 as a state; the slot is not used.
            return Ok(y[PAPER_H]);
        }
        let lag = self.running_cost(y, before)?;
        let c1 = y[2].cos();
        let m1 = -y[PAPER_LX1] / c1;
        let m2 = (lag - m1 * self.speed[0] - y[PAPER_H]) / self.speed[1];
        let mut after = *before;
        after[arrived] = false;
        let lag_after = self.running_cost(y, &after)?;
        Ok(lag_after - m2 * self.speed[1])
    }

    /// H = L + Σ λi·vi for the costate form (0 along an extremal while all fly).
    pub fn hamiltonian(&self, y: &State<T>, active: &[bool; MAX_VEHICLES]) -> Result<T, Fault> {
        let mut e = Eval::zero();
        self.eval_costate(y, active, &mut e)?;
        let mut h = e.lag;
        for i in 0..self.n {
            if active[i] {
                h = h + y[4 * i + 2] * e.d[4 * i] + y[4 * i + 3] * e.d[4 * i + 1];
            }
        }
        Ok(h)
    }

    /// Absolute position of vehicle i, f64.
    pub fn position(&self, y: &State<T>, i: usize) -> [f64; 2] {
        [self.starts[i][0] + y[4 * i].to_f64(), self.starts[i][1] + y[4 * i + 1].to_f64()]
    }
}

/// ∇a and ∇b of PROBLEM.md §4: gradients of a = λ·e1 and b = λ·e2 with respect to the
/// position, through the slopes (p, q) and the Hessian of the terrain.
#[inline(always)]
pub fn ltp_basis_gradients<T: Real>(lx: T, ly: T, ts: &TerrainSample<T>) -> ([T; 2], [T; 2]) {
    let (p, q) = (ts.hx, ts.hy);
    let (a1s, r1, r2) = ltp_roots(p, q);
    let a2s = a1s + q * q;
    // 1/a1³, 1/a2³ and their mixed products: multiplications, not the five divisions of the
    // textbook form (PROBLEM.md §4; divisions are the slowest vector instructions here).
    let r12 = r1 * r2;
    let r13 = r1 * r1 * r1;
    let r23 = r2 * r2 * r2;
    let ap = -lx * p * r13;
    let bp = -lx * (q * r12 - p * p * q * (a1s + a2s) * (r13 * r23)) + ly * p * sq(q) * (r1 * r23);
    let bq = -(a1s * r1) * (lx * p + ly * q) * r23;
    let ga = [ap * ts.hxx, ap * ts.hxy];
    let gb = [bp * ts.hxx + bq * ts.hxy, bp * ts.hxy + bq * ts.hyy];
    (ga, gb)
}

/// (a1², 1/a1, 1/a2) of the tangent-plane basis, a1 = √(1 + p²), a2 = √(1 + p² + q²): the
/// two roots and two divisions that the basis and its gradients share (written once so the
/// compiler merges the copies in `basis` and `ltp_basis_gradients`; the shader does the same).
#[inline(always)]
pub fn ltp_roots<T: Real>(p: T, q: T) -> (T, T, T) {
    let a1s = T::one() + p * p;
    let a2s = a1s + q * q;
    (a1s, T::one() / a1s.sqrt(), T::one() / a2s.sqrt())
}

/// a and b as functions of (λ, p, q), for derivative checks.
pub fn ltp_a_b(lx: f64, ly: f64, p: f64, q: f64) -> (f64, f64) {
    let a1 = (1.0 + p * p).sqrt();
    let a2 = (1.0 + p * p + q * q).sqrt();
    (lx / a1, -lx * p * q / (a1 * a2) + ly * a1 / a2)
}
