//! Multiple shooting started on the value functions' descent paths (PROBLEM.md §11: along an
//! optimum λ = ∇T and the vehicle heads down −∇T). Where single shooting cannot follow a route
//! (a valley: transverse deviations grow exponentially along it; a rough DEM: the costates
//! integrate its Hessian), the fast-marching path itself is a guess for every node: positions
//! along the path at the node times, costates that fly down it with H = 0. Newton on the
//! matching conditions (`multiple`) then finds the extremal of the interpolated terrain next
//! to the grid's optimum, the correction being the FMM's discretisation error and (LTP) its
//! isotropic ground speed.

use super::multiple::{Effort, Solution, CELLS_PER_SEGMENT};
use crate::kernel::{Outcome, State, C1, C2, NS};
use crate::problem::value::{Role, ValueField};
use crate::problem::{Params, Problem};
use crate::scenario::{Form, Model, MAX_VEHICLES};
use crate::terrain::tangent_basis;

/// One vehicle's descent path with the time it is flown at.
struct Timed {
    points: Vec<[f64; 2]>,
    /// Flight time at each point (ground speed along the path).
    times: Vec<f64>,
}

impl Timed {
    fn arrival(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The position at time t (the target past the arrival).
    fn at(&self, t: f64) -> [f64; 2] {
        let k = self.times.partition_point(|&s| s <= t);
        if k == 0 {
            return self.points[0];
        }
        if k >= self.points.len() {
            return *self.points.last().expect("a point");
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let (a, b) = (self.points[k - 1], self.points[k]);
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }
}

/// The ground speed along direction d (unit): V for the simplified model, for LTP the ground
/// projection of V along the tangent plane, V / √(1 + (∇h·d)²).
fn ground_speed(pb: &Problem, speed: f64, p: [f64; 2], d: [f64; 2]) -> Option<f64> {
    match pb.model {
        Model::Simplified => Some(speed),
        Model::Ltp => {
            let s = pb.terrain.sample(p[0], p[1])?;
            let rise = s.hx * d[0] + s.hy * d[1];
            Some(speed / (1.0 + rise * rise).sqrt())
        }
    }
}

/// The descent path of `field` from `start`, timed; `None` when it does not reach the target.
fn timed_descent(pb: &Problem, field: &ValueField, start: [f64; 2], speed: f64) -> Option<Timed> {
    let points = field.descent(start);
    if points.last() != Some(&field.target) || points.len() < 2 {
        return None;
    }
    let mut times = vec![0.0];
    for w in points.windows(2) {
        let d = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let mid = [0.5 * (w[0][0] + w[1][0]), 0.5 * (w[0][1] + w[1][1])];
        let unit = if len > 0.0 { [d[0] / len, d[1] / len] } else { [1.0, 0.0] };
        let v = ground_speed(pb, speed, mid, unit)?;
        times.push(times.last().expect("a time") + len / v);
    }
    Some(Timed { points, times })
}

/// The costate at p that flies the vehicle down −∇T with its own Hamiltonian zero: the
/// heading whose ground velocity V (cos ψ e1 + sin ψ e2) points along −∇T, (a, b) = −(L/V)
/// (cos ψ, sin ψ) with L its `role`'s density, and λ from (λ·e1, λ·e2) = (a, b). For the
/// simplified model (e = identity) that is ∇T scaled onto H = 0; for LTP it follows the
/// descent path the nodes lie on rather than the isotropic field's gradient, which turns the
/// velocity by the tangent plane's metric (at a slope of 0.5, up to 0.1 rad). `None` where
/// ∇T is not finite or zero.
fn costate(pb: &Problem, field: &ValueField, role: Role, speed: f64, p: [f64; 2]) -> Option<[f64; 2]> {
    let g = field.gradient(p[0], p[1]);
    let m = (g[0] * g[0] + g[1] * g[1]).sqrt();
    let s = pb.terrain.sample(p[0], p[1])?;
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    let d = [-g[0] / m, -g[1] / m];
    let (e1, e2) = match pb.model {
        Model::Simplified => ([1.0, 0.0], [0.0, 1.0]),
        Model::Ltp => tangent_basis(s.hx, s.hy),
    };
    // (cos ψ, sin ψ) ∝ E⁻¹ d with E = [e1 e2] (columns).
    let det = e1[0] * e2[1] - e2[0] * e1[1];
    let c = [(e2[1] * d[0] - e2[0] * d[1]) / det, (-e1[1] * d[0] + e1[0] * d[1]) / det];
    let cn = (c[0] * c[0] + c[1] * c[1]).sqrt();
    let l = role.density(&pb.scenario.cost, s.h);
    let (a, b) = (-l / speed * c[0] / cn, -l / speed * c[1] / cn);
    // Eᵀ λ = (a, b).
    let lambda = [(e2[1] * a - e1[1] * b) / det, (-e2[0] * a + e1[0] * b) / det];
    (lambda[0].is_finite() && lambda[1].is_finite()).then_some(lambda)
}

/// A multiple-shooting layout whose nodes lie on each vehicle's descent path of `fields`
/// (vehicle i paying its `roles[i]` density), the parameters `params` (headings and shares,
/// e.g. [`crate::problem::value::decoupled_genes_with_last`]'s); nodes every `segment_cells`
/// grid cells of flight, none within a quarter segment of a predicted arrival nor in the last
/// half segment, as [`Solution::along`] places them. `None` for the paper's 7-ODE form, or
/// where a path does not reach its target.
pub fn along_descent(
    pb: &Problem,
    fields: &[ValueField],
    roles: &[Role],
    params: &Params,
    segment_cells: f64,
) -> Option<Solution> {
    let n = pb.scenario.vehicles.len();
    if pb.form != Form::Costate || fields.len() != n || roles.len() != n {
        return None;
    }
    let mut paths = Vec::with_capacity(n);
    for (v, f) in pb.scenario.vehicles.iter().zip(fields) {
        paths.push(timed_descent(pb, f, v.start, v.speed)?);
    }
    let vmax = pb.scenario.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max);
    let cell = pb.terrain.dx.min(pb.terrain.dy);
    let dt = pb.settings.dt;
    let seg = ((segment_cells * cell / vmax) / dt).round().max(1.0) * dt;
    let arrival: Vec<f64> = paths.iter().map(Timed::arrival).collect();
    let last = arrival.iter().copied().fold(0.0, f64::max);
    let (mut times, mut nodes, mut flying) = (Vec::new(), Vec::new(), Vec::new());
    let mut k = 1.0;
    while (k + 0.5) * seg < last {
        let t = k * seg;
        k += 1.0;
        if arrival.iter().any(|&a| (a - t).abs() <= 0.25 * seg) {
            continue;
        }
        let mut y: State<f64> = [0.0; NS];
        let mut active = [false; MAX_VEHICLES];
        for (i, v) in pb.scenario.vehicles.iter().enumerate() {
            let p = paths[i].at(t);
            y[4 * i] = p[0] - v.start[0];
            y[4 * i + 1] = p[1] - v.start[1];
            if t < arrival[i] {
                active[i] = true;
                let l = costate(pb, &fields[i], roles[i], v.speed, p)?;
                y[4 * i + 2] = l[0];
                y[4 * i + 3] = l[1];
            }
        }
        // The accumulators are carried over from the segment before when the nodes are
        // chained (`System::chain`); these are placeholders.
        (y[C1], y[C2]) = (0.0, 0.0);
        times.push(t);
        nodes.push(y);
        flying.push(active);
    }
    Some(Solution {
        params: *params,
        times,
        nodes,
        flying,
        outcome: Outcome::new(n),
        residual: f64::NAN,
        jacobian: None,
        free_shares: n > 1,
        together: None,
    })
}

/// A vehicle alone (`pb` one vehicle) by multiple shooting from its value function's descent
/// path: the heading down −∇T at the start, nodes every half [`CELLS_PER_SEGMENT`] cells
/// (from a guess, shorter segments converge where the longer do not: gabon-crossing's vehicle
/// 1 and davos at 50 ft converged at 8 cells after 18–30 Jacobians at 16 had not; a Jacobian
/// costs about the same either way, one flight per unknown of a segment). `None` when it does
/// not solve.
pub fn alone(pb: &Problem, field: &ValueField, evals: &mut u64) -> Option<Solution> {
    let v = pb.scenario.vehicles.first()?;
    let psi = field.heading(&pb.terrain, pb.model, v.start)?;
    let params = Params::alone(psi);
    along_descent(pb, std::slice::from_ref(field), &[Role::Last], &params, 0.5 * CELLS_PER_SEGMENT)?.solve_with(
        pb,
        evals,
        Effort::FROM_GUESS,
    )
}
