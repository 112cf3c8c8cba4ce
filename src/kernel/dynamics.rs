//! Equations of motion and costates for N constant-speed vehicles (PROBLEM.md §2–§5): the
//! right-hand side, written once over `L` lanes ([`rhs`]; one lane is the scalar kernel).
//! Mirrored by `shaders/shared/dynamics.wgsl` (`eval`).
//!
//! One flat state vector serves both forms so that the integrator, the events and the
//! accumulators are shared (see [`super::state`] for the slots).

use std::mem::MaybeUninit;

use super::state::{one_lane, Active, Slots, State, C1, C2, NS, PAPER_H, PAPER_LX1};
use crate::constants::{NO_FAULT, PAPER_COS_TOL, STATUS_LEFT_TERRAIN, STATUS_SINGULAR};
use crate::problem::Problem;
use crate::real::Real;
use crate::scenario::{Form, Model, MAX_VEHICLES};
use crate::terrain::bspline::{ltp_roots, sample_lanes, Grid, Samples};
use crate::terrain::{Terrain, TerrainSample};

/// Why the right-hand side could not be evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A vehicle is off the terrain grid.
    LeftTerrain,
    /// The heading is undefined: |λ|e = 0, or the paper form's cos ψ1 → 0.
    Singular,
}

impl Fault {
    /// From a lane's fault code (`NO_FAULT` or a status code).
    pub fn from_code(c: u32) -> Option<Fault> {
        match c {
            STATUS_LEFT_TERRAIN => Some(Fault::LeftTerrain),
            STATUS_SINGULAR => Some(Fault::Singular),
            _ => None,
        }
    }
}

/// The first of two fault codes (`NO_FAULT` when neither): the stages of an RK4 step and the
/// vehicles of one evaluation report their first fault, as the scalar order of operations
/// meets them.
#[inline(always)]
pub fn first_fault(a: u32, b: u32) -> u32 {
    if a == NO_FAULT {
        b
    } else {
        a
    }
}

/// `$body` for each vehicle index `$i` below `$n`. Where `$unrolled` (a block of lanes) it is
/// written out once per index (up to [`MAX_VEHICLES`]) rather than as a loop: with `$n` a
/// shape's constant the copies past it fold away, and the lane loop around them is an
/// innermost loop, which LLVM vectorises. As a loop over three vehicles or more it was not
/// unrolled (its body too large), so the lane loop was not innermost and ran lane by lane,
/// at about three times the cost per candidate-step (README, "Value functions"). One lane
/// writes them out where its shape is a constant too ([`Shape::written_out`]); the scalar
/// kernel, whose shape is a run-time value, keeps the loop: eight guarded copies made it
/// slower. `$body` must not `continue` or `break`: written out, that would leave the
/// lane loop.
macro_rules! each_vehicle {
    ($unrolled:expr, $n:expr, |$i:ident| $body:block) => {{
        let n: usize = $n;
        if $unrolled {
            each_vehicle!(@at n, $i, $body, 0 1 2 3 4 5 6 7);
        } else {
            for $i in 0..n $body
        }
    }};
    (@at $n:ident, $i:ident, $body:block, $($k:literal)*) => {
        $(
            if $k < $n {
                let $i: usize = $k;
                $body
            }
        )*
    };
}

/// `$body` for each pair `$i < $j` of vehicles below `$n`, written out where `$unrolled` as
/// [`each_vehicle`] writes its vehicles.
macro_rules! each_pair {
    ($unrolled:expr, $n:expr, |$i:ident, $j:ident| $body:block) => {{
        let n: usize = $n;
        if $unrolled {
            each_vehicle!(true, n, |$i| {
                each_vehicle!(true, n, |$j| {
                    if $i < $j $body
                });
            });
        } else {
            for $i in 0..n {
                for $j in $i + 1..n $body
            }
        }
    }};
}

const _: () = assert!(MAX_VEHICLES == 8, "each_vehicle writes out eight vehicle indices");

/// The right-hand side at one state (the scalar view), with what traces and outputs need.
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

/// What the kernels branch on: compile-time constants in the lane kernel and the single
/// flight's (each combination compiled apart, `kernel::lanes`), run-time values in the scalar
/// one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    /// Vehicles.
    pub n: usize,
    /// The LTP model (else the simplified one).
    pub ltp: bool,
    /// Whether the terrain enters the right-hand side (`Dynamics::needs_slope`).
    pub terrain: bool,
    /// The paper's 7-ODE form (else the costate form).
    pub paper: bool,
    /// Whether a single lane's vehicle and pair loops are written out per index
    /// (`each_vehicle!`), as a block's always are: where the shape is a constant (the copies
    /// past n fold away), not where it is a run-time value (eight guarded copies ran slower
    /// than the loops there).
    pub written_out: bool,
}

/// Constants of one problem in kernel precision, shared by every candidate.
#[derive(Clone, Debug)]
pub struct Dynamics<'a, T> {
    pub terrain: &'a Terrain,
    /// The terrain in the form precision T samples.
    pub grid: Grid<'a, T>,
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
    /// The last grid coordinates, nx − 1 and ny − 1.
    pub umax: T,
    pub vmax: T,
    /// Whether the terrain enters the right-hand side at all: on non-flat ground, with the
    /// LTP model or K ≠ 0. (On flat ground the LTP basis is the identity and every slope
    /// and curvature is exactly zero, so the flat sample is the exact terrain.)
    pub needs_slope: bool,
    /// f64 copies for reports.
    pub starts: [[f64; 2]; MAX_VEHICLES],
    /// The batch's early stop (`kernel::prune`), when it has one.
    pub prune: Option<super::prune::PruneBound<T>>,
}

impl<'a, T: Real> Dynamics<'a, T> {
    /// The dynamics of a problem, in precision T.
    pub fn of(pb: &'a Problem) -> Self {
        let s = &pb.scenario;
        let terrain: &'a Terrain = &pb.terrain;
        let n = s.vehicles.len();
        let z = [T::zero(); 2];
        let mut d = Dynamics {
            terrain,
            grid: terrain.grid(),
            model: pb.model,
            form: pb.form,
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
            umax: T::c((terrain.nx - 1) as f64),
            vmax: T::c((terrain.ny - 1) as f64),
            needs_slope: !terrain.is_flat && (pb.model == Model::Ltp || s.cost.k != 0.0),
            starts: [[0.0; 2]; MAX_VEHICLES],
            prune: pb.settings.prune.as_ref().map(super::prune::PruneBound::of),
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

    /// The shape the scalar kernel runs with.
    pub fn shape(&self) -> Shape {
        Shape {
            n: self.n,
            ltp: self.model == Model::Ltp,
            terrain: self.needs_slope,
            paper: self.form == Form::Paper,
            written_out: false,
        }
    }

    /// Terrain at vehicle i's relative position; `None` off the grid.
    pub fn terrain_at<const HESS: bool>(&self, i: usize, rx: T, ry: T) -> Option<TerrainSample<T>> {
        let u = self.start_grid[i][0] + rx * self.inv_dx;
        let v = self.start_grid[i][1] + ry * self.inv_dy;
        self.terrain.sample_grid::<T, HESS>(u, v)
    }

    /// The horizontal parts of the tangent-plane basis, e1 and e2, from the slopes (p, q).
    pub fn basis(&self, p: T, q: T) -> ([T; 2], [T; 2]) {
        match self.model {
            Model::Simplified => ([T::one(), T::zero()], [T::zero(), T::one()]),
            Model::Ltp => crate::terrain::tangent_basis(p, q),
        }
    }

    /// The right-hand side at one state; `active[i]` is false for vehicles that have arrived.
    pub fn eval(&self, y: &State<T>, active: &[bool; MAX_VEHICLES]) -> Result<Eval<T>, Fault> {
        let (yl, act) = (one_lane(y), active.map(|a| [a]));
        let mut d = [[T::zero(); 1]; NS];
        let mut fault = [NO_FAULT];
        let mut heading = [[[T::zero(); 1]; 2]; MAX_VEHICLES];
        rhs::<T, 1, true>(self, self.shape(), &act, &yl, &mut d, &mut fault, &mut heading);
        if let Some(f) = Fault::from_code(fault[0]) {
            return Err(f);
        }
        let d = d.map(|v| v[0]);
        Ok(Eval { d, heading: heading.map(|h| [h[0][0], h[1][0]]), lag: d[C1] + d[C2] })
    }

    /// The running cost L at a state (positions only).
    pub fn running_cost(&self, y: &State<T>, active: &[bool; MAX_VEHICLES]) -> Result<T, Fault> {
        let mut mask = T::zero();
        for i in 0..self.n {
            if active[i] {
                let ts = self.terrain_rhs(i, y[4 * i], y[4 * i + 1]).ok_or(Fault::LeftTerrain)?;
                mask = mask + (ts.h - self.h_ref) * self.inv_h_scale;
            }
        }
        let mut sum = T::zero();
        for i in 0..self.n {
            for j in i + 1..self.n {
                if active[i] && active[j] {
                    let dx = self.start_offset[i][j][0] + (y[4 * i] - y[4 * j]);
                    let dy = self.start_offset[i][j][1] + (y[4 * i + 1] - y[4 * j + 1]);
                    sum = sum + T::one() / (dx * dx + dy * dy);
                }
            }
        }
        Ok((T::one() - self.k) + self.k * mask + self.w * sum)
    }

    /// The terrain the right-hand side sees at vehicle i: a full sample where the slope
    /// enters, else the flat sample (the grid's height); `None` off the grid.
    fn terrain_rhs(&self, i: usize, rx: T, ry: T) -> Option<TerrainSample<T>> {
        if self.needs_slope {
            self.terrain_at::<false>(i, rx, ry)
        } else {
            let u = self.start_grid[i][0] + rx * self.inv_dx;
            let v = self.start_grid[i][1] + ry * self.inv_dy;
            let inside = u >= T::zero() && u <= self.umax && v >= T::zero() && v <= self.vmax;
            inside.then(|| TerrainSample { h: T::c(self.terrain.heights[0]), ..Default::default() })
        }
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
        let e = self.eval(y, active)?;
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

/// The right-hand side of `L` lanes (one lane: the scalar kernel). `act[i][l]` says whether
/// vehicle i of lane l still flies; an arrived vehicle contributes nothing (its values are
/// computed and discarded by selects, so that the loop over lanes stays vector code).
/// `fault[l]` keeps the first fault it holds or gets this lane's first one, in vehicle order
/// (leaving the grid before a singular heading); a faulted lane's values are meaningless (a
/// lane off the grid is sampled at the nearest grid point). `HEAD` also writes each
/// vehicle's (cos ψ, sin ψ).
#[inline(always)]
pub fn rhs<T: Real, const L: usize, const HEAD: bool>(
    dy: &Dynamics<T>,
    shape: Shape,
    act: &Active<L>,
    y: &Slots<T, L>,
    d: &mut Slots<T, L>,
    fault: &mut [u32; L],
    heading: &mut [[[T; L]; 2]; MAX_VEHICLES],
) {
    let n = shape.n;
    let zero = T::zero();
    let one = T::one();
    // The flat sample: the grid's height, no slope.
    let flat = TerrainSample { h: T::c(dy.terrain.heights[0]), ..Default::default() };
    // Grid coordinates of vehicle i in lane l, and whether they lie on the grid.
    let grid = |i: usize, l: usize| {
        let u = dy.start_grid[i][0] + y[4 * i][l] * dy.inv_dx;
        let w = dy.start_grid[i][1] + y[4 * i + 1][l] * dy.inv_dy;
        let inside = (u >= zero) & (u <= dy.umax) & (w >= zero) & (w <= dy.vmax);
        (u, w, inside)
    };
    // The terrain under every lane (a lane off the grid at its nearest grid point): a
    // gather, lane by lane, before the vector loop. Only the first n entries are written and
    // read (initialising all MAX_VEHICLES of them measurably slowed the lane kernel).
    let mut tl: [MaybeUninit<Samples<T, L>>; MAX_VEHICLES] = [const { MaybeUninit::uninit() }; MAX_VEHICLES];
    if shape.terrain {
        for i in 0..n {
            let (mut uc, mut wc) = ([zero; L], [zero; L]);
            for l in 0..L {
                let (u, w, inside) = grid(i, l);
                uc[l] = if inside { u } else { u.max(zero).min(dy.umax) };
                wc[l] = if inside { w } else { w.max(zero).min(dy.vmax) };
            }
            tl[i].write(if shape.ltp {
                sample_lanes::<T, L, true>(&dy.grid, &uc, &wc)
            } else {
                sample_lanes::<T, L, false>(&dy.grid, &uc, &wc)
            });
        }
    }
    let two_w = T::c(2.0) * dy.w;
    // One loop over the lanes with every vehicle and pair unrolled inside, so the whole
    // right-hand side stays in vector registers (separate loops per quantity go through
    // memory between them).
    for l in 0..L {
        let mut mask = zero;
        let mut dl = [[zero; 2]; MAX_VEHICLES];
        let mut hd = [[zero; 2]; MAX_VEHICLES];
        let mut flt = NO_FAULT;
        each_vehicle!(L > 1 || shape.written_out, n, |i| {
            let v = dy.speed[i];
            let (_, _, inside) = grid(i, l);
            // SAFETY: with the terrain sampled, tl[i] was written above for every i < n.
            let ts = if shape.terrain { unsafe { tl[i].assume_init_ref() }.at(l) } else { flat };
            let on = act[i][l];
            let m = mask + (ts.h - dy.h_ref) * dy.inv_h_scale;
            mask = if on { m } else { mask };
            let (p, q) = (ts.hx, ts.hy);
            let left = if on & !inside { STATUS_LEFT_TERRAIN } else { NO_FAULT };
            flt = first_fault(flt, left);
            let g0 = [-dy.k * p * dy.inv_h_scale, -dy.k * q * dy.inv_h_scale];
            if shape.paper {
                // The heading is a state (slot 4i + 2); the costate rate waits for |λ| below.
                let (s, c) = y[4 * i + 2][l].sin_cos();
                hd[i] = [c, s];
                d[4 * i][l] = if on { v * c } else { zero };
                d[4 * i + 1][l] = if on { v * s } else { zero };
                dl[i] = if on { g0 } else { [zero; 2] };
            } else {
                let (lx, ly) = (y[4 * i + 2][l], y[4 * i + 3][l]);
                let (e1, e2) = if shape.ltp {
                    let (a1s, r1, r2) = ltp_roots(p, q);
                    ([r1, zero], [-p * q * (r1 * r2), a1s * (r1 * r2)])
                } else {
                    ([one, zero], [zero, one])
                };
                // The simplified model's basis is the identity: λ itself, not its products by 1
                // and 0, which the compiler keeps for IEEE zeros.
                let (a, b) = if shape.ltp { (lx * e1[0] + ly * e1[1], lx * e2[0] + ly * e2[1]) } else { (lx, ly) };
                let m2 = a * a + b * b;
                let singular = if on & (!(m2 > zero) | !m2.is_finite()) { STATUS_SINGULAR } else { NO_FAULT };
                flt = first_fault(flt, singular);
                let inv_m = one / m2.sqrt();
                let (c, s) = (-a * inv_m, -b * inv_m);
                hd[i] = [c, s];
                let mut g = g0;
                if shape.ltp {
                    let (ga, gb) = ltp_basis_gradients(lx, ly, &ts);
                    g = [g[0] - v * (c * ga[0] + s * gb[0]), g[1] - v * (c * ga[1] + s * gb[1])];
                }
                let (vx, vy) = if shape.ltp { (c * e1[0] + s * e2[0], c * e1[1] + s * e2[1]) } else { (c, s) };
                d[4 * i][l] = if on { v * vx } else { zero };
                d[4 * i + 1][l] = if on { v * vy } else { zero };
                dl[i] = if on { g } else { [zero; 2] };
            }
        });
        // Collision terms W/dij and their costate rates 2W (pi − pj)/dij², every pair
        // flying; selects, not branches.
        let mut sum = zero;
        each_pair!(L > 1 || shape.written_out, n, |i, j| {
            let off = dy.start_offset[i][j];
            let on = act[i][l] & act[j][l];
            let dx = off[0] + (y[4 * i][l] - y[4 * j][l]);
            let dyy = off[1] + (y[4 * i + 1][l] - y[4 * j + 1][l]);
            let dd = dx * dx + dyy * dyy;
            let inv = one / dd;
            let f = two_w * inv * inv;
            let (s0, a0, a1, b0, b1) =
                (sum + inv, dl[i][0] + f * dx, dl[i][1] + f * dyy, dl[j][0] - f * dx, dl[j][1] - f * dyy);
            sum = if on { s0 } else { sum };
            dl[i] = if on { [a0, a1] } else { dl[i] };
            dl[j] = if on { [b0, b1] } else { dl[j] };
        });
        let time_and_mask = (one - dy.k) + dy.k * mask;
        let coll = dy.w * sum;
        if shape.paper {
            flt = first_fault(flt, paper_costates(dy, act, y, l, time_and_mask + coll, &hd, &dl, d));
        } else {
            each_vehicle!(L > 1 || shape.written_out, n, |i| {
                let on = act[i][l];
                d[4 * i + 2][l] = if on { dl[i][0] } else { zero };
                d[4 * i + 3][l] = if on { dl[i][1] } else { zero };
            });
        }
        d[C1][l] = time_and_mask;
        d[C2][l] = coll;
        if HEAD {
            each_vehicle!(L > 1 || shape.written_out, n, |i| {
                heading[i][0][l] = if act[i][l] { hd[i][0] } else { zero };
                heading[i][1][l] = if act[i][l] { hd[i][1] } else { zero };
            });
        }
        fault[l] = first_fault(fault[l], flt);
    }
}

/// The paper form's costate slots of lane l (two vehicles, simplified model): |λ1| from λx1
/// (eq 12), |λ2| from the conserved Hamiltonian (eqs 13–14), then ψ̇ = (sin ψ λ̇x − cos ψ λ̇y)/|λ|
/// (eqs 22–23, from λ = −|λ|(cos ψ, sin ψ)) and λ̇x1. Returns the lane's fault code.
#[inline(always)]
fn paper_costates<T: Real, const L: usize>(
    dy: &Dynamics<T>,
    act: &Active<L>,
    y: &Slots<T, L>,
    l: usize,
    lag: T,
    hd: &[[T; 2]; MAX_VEHICLES],
    dl: &[[T; 2]; MAX_VEHICLES],
    d: &mut Slots<T, L>,
) -> u32 {
    let zero = T::zero();
    let mut flt = NO_FAULT;
    let mut m = [zero; 2];
    if act[0][l] {
        let c1 = hd[0][0];
        if c1.abs() < T::c(PAPER_COS_TOL) {
            flt = STATUS_SINGULAR;
        }
        m[0] = -y[PAPER_LX1][l] / c1;
    }
    if act[1][l] {
        m[1] = (lag - m[0] * dy.speed[0] - y[PAPER_H][l]) / dy.speed[1];
    }
    for i in 0..2 {
        if !act[i][l] {
            d[4 * i + 2][l] = zero;
            continue;
        }
        if !(m[i] > zero) || !m[i].is_finite() {
            flt = first_fault(flt, STATUS_SINGULAR);
        }
        let [c, s] = hd[i];
        d[4 * i + 2][l] = (s * dl[i][0] - c * dl[i][1]) / m[i];
    }
    d[PAPER_LX1][l] = if act[0][l] { dl[0][0] } else { zero };
    d[PAPER_H][l] = zero;
    flt
}

/// ∇a and ∇b of PROBLEM.md §4: gradients of a = λ·e1 and b = λ·e2 with respect to the
/// position, through the slopes (p, q) and the Hessian of the terrain.
#[inline(always)]
pub fn ltp_basis_gradients<T: Real>(lx: T, ly: T, ts: &TerrainSample<T>) -> ([T; 2], [T; 2]) {
    let (p, q) = (ts.hx, ts.hy);
    let (a1s, r1, r2) = ltp_roots(p, q);
    let a2s = a1s + q * q;
    // 1/a1³, 1/a2³ and their mixed products: multiplications, not the five divisions of the
    // textbook form (divisions are the slowest vector instructions).
    let r12 = r1 * r2;
    let r13 = r1 * r1 * r1;
    let r23 = r2 * r2 * r2;
    let ap = -lx * p * r13;
    let bp = -lx * (q * r12 - p * p * q * (a1s + a2s) * (r13 * r23)) + ly * p * (q * q) * (r1 * r23);
    let bq = -(a1s * r1) * (lx * p + ly * q) * r23;
    let ga = [ap * ts.hxx, ap * ts.hxy];
    let gb = [bp * ts.hxx + bq * ts.hxy, bp * ts.hxy + bq * ts.hyy];
    (ga, gb)
}

/// a and b as functions of (λ, p, q), for derivative checks.
pub fn ltp_a_b(lx: f64, ly: f64, p: f64, q: f64) -> (f64, f64) {
    let a1 = (1.0 + p * p).sqrt();
    let a2 = (1.0 + p * p + q * q).sqrt();
    (lx / a1, -lx * p * q / (a1 * a2) + ly * a1 / a2)
}
