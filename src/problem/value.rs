//! Each vehicle's value function (PROBLEM.md §11): the cost-to-go T(x, y) to its target,
//! the viscosity solution of |∇T| = L / V_ground with T = 0 at the target, by a factored,
//! second-order upwind fast marching method on the terrain's grid.
//!
//! Written here rather than taken from the `eikonal` crate (0.1): that crate is first order,
//! takes unit cells and node sources only, and brings ndarray; on a 1001² uniform field its
//! error at the far corner is ~15× this solver's (README, "Value functions").
//!
//! Along an optimal path λ = ∇T, so the alone extremal starts with the heading down −∇T and
//! |λ| = L/V (H = 0): [`ValueField::heading`] gives the first, the parameter map the second.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::scenario::Model;
use crate::terrain::{tangent_basis, Terrain};

/// A solved cost-to-go on a regular grid, `t[ix * ny + iy]` (∞ where never reached).
#[derive(Clone, Debug)]
pub struct ValueField {
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    pub nx: usize,
    pub ny: usize,
    pub t: Vec<f64>,
    /// The target the field is the cost-to-go to.
    pub target: [f64; 2],
}

/// f64 ordered by `total_cmp`, for the heap.
#[derive(Clone, Copy, PartialEq)]
struct Key(f64);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Key {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Nodes within this many cells of the target start from the exact local solution
/// slowness × distance (the point source's kink is where a grid scheme loses its order).
const SOURCE_CELLS: f64 = 2.5;

/// Solves |∇T| = slowness on the grid (`slowness[ix * ny + iy]` > 0 and finite) with T = 0
/// at the point `target` (local coordinates): factored fast marching (T = T0 τ, [`Factor`])
/// with Sethian's second-order upwind differences of τ (one-sided second differences where
/// the two upwind nodes are accepted and monotone, else first order), O(n log n) with a
/// binary heap.
pub fn fast_march(
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
    nx: usize,
    ny: usize,
    slowness: &[f64],
    target: [f64; 2],
) -> ValueField {
    let n = nx * ny;
    assert_eq!(slowness.len(), n, "one slowness per node");
    let mut t = vec![f64::INFINITY; n];
    let mut known = vec![false; n];
    let mut heap = BinaryHeap::new();
    // Exact initialisation around the source, at the slowness where it lies.
    let (u, v) = ((target[0] - x0) / dx, (target[1] - y0) / dy);
    let (iu, iv) = (u.round().clamp(0.0, (nx - 1) as f64) as usize, v.round().clamp(0.0, (ny - 1) as f64) as usize);
    let s0 = slowness[iu * ny + iv];
    let fac = Factor { x0, y0, dx, dy, ny, target, s0 };
    let r = SOURCE_CELLS.ceil() as isize;
    for a in -r..=r {
        for b in -r..=r {
            let (ix, iy) = (iu as isize + a, iv as isize + b);
            if ix < 0 || iy < 0 || ix >= nx as isize || iy >= ny as isize {
                continue;
            }
            let (ix, iy) = (ix as usize, iy as usize);
            let (px, py) = ((ix as f64 - u) * dx, (iy as f64 - v) * dy);
            let d = (px * px + py * py).sqrt();
            if d <= SOURCE_CELLS * dx.max(dy) {
                let k = ix * ny + iy;
                t[k] = 0.5 * (s0 + slowness[k]) * d;
                known[k] = true;
            }
        }
    }
    let neighbours = |k: usize| -> [Option<usize>; 4] {
        let (ix, iy) = (k / ny, k % ny);
        [(ix > 0).then(|| k - ny), (ix + 1 < nx).then(|| k + ny), (iy > 0).then(|| k - 1), (iy + 1 < ny).then(|| k + 1)]
    };
    // The trial values of an accepted node's neighbours, lowered where the update gives less.
    let relax = |k: usize, t: &mut Vec<f64>, known: &[bool], heap: &mut BinaryHeap<Reverse<(Key, usize)>>| {
        for m in neighbours(k).into_iter().flatten() {
            if !known[m] {
                let tm = update(t, known, m, nx, ny, &fac, slowness[m]);
                if tm < t[m] {
                    t[m] = tm;
                    heap.push(Reverse((Key(tm), m)));
                }
            }
        }
    };
    for k in 0..n {
        if known[k] {
            relax(k, &mut t, &known, &mut heap);
        }
    }
    while let Some(Reverse((Key(tk), k))) = heap.pop() {
        if known[k] || tk > t[k] {
            continue;
        }
        known[k] = true;
        relax(k, &mut t, &known, &mut heap);
    }
    ValueField { x0, y0, dx, dy, nx, ny, t, target }
}

/// The factor T0 = s0 · |x − target| of the factored scheme (Fomel, Luo & Zhao 2009): the
/// exact solution for the source's own slowness, which carries the point source's kink, so
/// that the grid only resolves the smooth ratio τ = T / T0.
struct Factor {
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
    ny: usize,
    target: [f64; 2],
    s0: f64,
}

impl Factor {
    /// (T0, ∂T0/∂x, ∂T0/∂y) at node k.
    fn at(&self, k: usize) -> (f64, f64, f64) {
        let (px, py) = (
            self.x0 + (k / self.ny) as f64 * self.dx - self.target[0],
            self.y0 + (k % self.ny) as f64 * self.dy - self.target[1],
        );
        let r = (px * px + py * py).sqrt();
        if r == 0.0 {
            return (0.0, 0.0, 0.0);
        }
        (self.s0 * r, self.s0 * px / r, self.s0 * py / r)
    }
}

/// The upwind value at node k from its accepted neighbours: per axis the upwind side (the
/// smaller T), τ's one-sided difference of second order where the two upwind nodes are
/// accepted and monotone (else first order), then |∇(T0 τ)|² = f² solved for τ.
#[allow(clippy::too_many_arguments)]
fn update(t: &[f64], known: &[bool], k: usize, nx: usize, ny: usize, fac: &Factor, f: f64) -> f64 {
    let (ix, iy) = (k / ny, k % ny);
    let (t0, gx, gy) = fac.at(k);
    if t0 == 0.0 {
        return 0.0;
    }
    let tau = |m: usize| -> f64 {
        let z = fac.at(m).0;
        if z > 0.0 {
            t[m] / z
        } else {
            1.0
        }
    };
    // Per axis: (A, B, T1) of the term (A τ − B)², T1 the upwind value it was built from.
    let axis = |i: usize, len: usize, stride: usize, h: f64, g: f64| -> Option<(f64, f64, f64)> {
        let mut best: Option<(f64, f64, f64)> = None;
        for dir in [-1isize, 1] {
            let i1 = i as isize + dir;
            if i1 < 0 || i1 >= len as isize {
                continue;
            }
            let k1 = (k as isize + dir * stride as isize) as usize;
            if !known[k1] {
                continue;
            }
            let t1 = t[k1];
            if best.is_some_and(|b| b.2 <= t1) {
                continue;
            }
            let i2 = i as isize + 2 * dir;
            let k2 = (k as isize + 2 * dir * stride as isize) as usize;
            let (alpha, c) = if i2 >= 0 && (i2 as usize) < len && known[k2] && t[k2] <= t1 {
                (1.5 / h, (4.0 * tau(k1) - tau(k2)) / 3.0)
            } else {
                (1.0 / h, tau(k1))
            };
            // ∂τ ≈ σ α (τ − c), σ = −dir (the neighbour lies behind: backward difference).
            let sa = -(dir as f64) * alpha;
            best = Some((g + t0 * sa, t0 * sa * c, t1));
        }
        best
    };
    let terms: Vec<(f64, f64, f64)> =
        [axis(ix, nx, ny, fac.dx, gx), axis(iy, ny, 1, fac.dy, gy)].into_iter().flatten().collect();
    let solve = |terms: &[(f64, f64, f64)]| -> Option<f64> {
        let (a, b, c) =
            terms.iter().fold((0.0, 0.0, 0.0), |(a, b, c), &(ak, bk, _)| (a + ak * ak, b + ak * bk, c + bk * bk));
        let disc = b * b - a * (c - f * f);
        if !(disc >= 0.0 && a > 0.0) {
            return None;
        }
        let x = t0 * (b + disc.sqrt()) / a;
        // Causality: the value must not lie below a value it was built from.
        terms.iter().all(|&(_, _, t1)| x >= t1).then_some(x)
    };
    if terms.len() == 2 {
        if let Some(x) = solve(&terms) {
            return x;
        }
    }
    terms.iter().filter_map(|&tk| solve(&[tk])).fold(f64::INFINITY, f64::min)
}

impl ValueField {
    /// Vehicle `i`'s value function over the problem's terrain: slowness L_i / V_ground with
    /// L_i = (1 − K) + K f̂(h) (no collision term). V_ground is V for the simplified model; for
    /// LTP the ground speed depends on the heading against the slope (V across it,
    /// V/√(1 + |∇h|²) along it) and the isotropic V (1 + |∇h|²)^(−1/4) (their geometric mean)
    /// is used: its error in the slowness is at most a factor (1 + |∇h|²)^(±1/4), which the
    /// shooting and the polish correct.
    pub fn of_vehicle(
        terrain: &Terrain,
        cost: &crate::scenario::Cost,
        model: Model,
        speed: f64,
        target: [f64; 2],
        role: Role,
    ) -> ValueField {
        let (nx, ny) = (terrain.nx, terrain.ny);
        let mut slow = vec![0.0; nx * ny];
        for ix in 0..nx {
            for iy in 0..ny {
                let k = ix * ny + iy;
                let l = role.density(cost, terrain.heights[k]);
                let v = match model {
                    Model::Simplified => speed,
                    // The interpolant's slope at the node, as the kernels see it.
                    Model::Ltp => match terrain.sample_grid::<f64, false>(ix as f64, iy as f64) {
                        Some(t) => speed * (1.0 + t.hx * t.hx + t.hy * t.hy).powf(-0.25),
                        None => speed,
                    },
                };
                slow[k] = l / v;
            }
        }
        fast_march(terrain.x0, terrain.y0, terrain.dx, terrain.dy, nx, ny, &slow, target)
    }

    /// T at a point by bilinear interpolation (∞ outside the grid).
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let (u, v) = ((x - self.x0) / self.dx, (y - self.y0) / self.dy);
        if !(u >= 0.0 && v >= 0.0 && u <= (self.nx - 1) as f64 && v <= (self.ny - 1) as f64) {
            return f64::INFINITY;
        }
        let (i, j) = ((u.floor() as usize).min(self.nx - 2), (v.floor() as usize).min(self.ny - 2));
        let (fu, fv) = (u - i as f64, v - j as f64);
        let g = |a: usize, b: usize| self.t[a * self.ny + b];
        (1.0 - fu) * ((1.0 - fv) * g(i, j) + fv * g(i, j + 1)) + fu * ((1.0 - fv) * g(i + 1, j) + fv * g(i + 1, j + 1))
    }

    /// ∇T at a point by central differences of the interpolant over one cell.
    pub fn gradient(&self, x: f64, y: f64) -> [f64; 2] {
        let (hx, hy) = (self.dx, self.dy);
        [(self.at(x + hx, y) - self.at(x - hx, y)) / (2.0 * hx), (self.at(x, y + hy) - self.at(x, y - hy)) / (2.0 * hy)]
    }

    /// The alone extremal's initial heading at `p` (PROBLEM.md §11): the ground direction
    /// −∇T, expressed in the start's tangent basis (the heading's frame in both models:
    /// for the simplified model the basis is the identity). `None` where ∇T is not finite.
    pub fn heading(&self, terrain: &Terrain, model: Model, p: [f64; 2]) -> Option<f64> {
        let g = self.gradient(p[0], p[1]);
        if !(g[0].is_finite() && g[1].is_finite()) || g[0] == 0.0 && g[1] == 0.0 {
            return None;
        }
        // λ = ∇T; the heading solves (cos ψ, sin ψ) ∝ −(λ·e1, λ·e2).
        let (e1, e2) = match model {
            Model::Simplified => ([1.0, 0.0], [0.0, 1.0]),
            Model::Ltp => {
                let s = terrain.sample(p[0], p[1])?;
                tangent_basis(s.hx, s.hy)
            }
        };
        let a = g[0] * e1[0] + g[1] * e1[1];
        let b = g[0] * e2[0] + g[1] * e2[1];
        Some((-b).atan2(-a))
    }

    /// The path of steepest descent of T from `p` to the target (for pictures): steps of half
    /// a cell along −∇T, at most 8 (nx + ny) of them.
    pub fn descent(&self, p: [f64; 2]) -> Vec<[f64; 2]> {
        let h = 0.5 * self.dx.min(self.dy);
        let mut out = vec![p];
        let mut q = p;
        for _ in 0..8 * (self.nx + self.ny) {
            let d = ((q[0] - self.target[0]).powi(2) + (q[1] - self.target[1]).powi(2)).sqrt();
            if d < 2.0 * h {
                out.push(self.target);
                break;
            }
            let g = self.gradient(q[0], q[1]);
            let m = (g[0] * g[0] + g[1] * g[1]).sqrt();
            if !m.is_finite() || m == 0.0 {
                break;
            }
            q = [q[0] - h * g[0] / m, q[1] - h * g[1] / m];
            out.push(q);
        }
        out
    }
}

/// Which part of the cost a vehicle pays (PROBLEM.md §7): the time term (1 − K) runs to the
/// *last* arrival, each masking term K f̂ to its own vehicle's. So the vehicle that arrives
/// last pays L = (1 − K) + K f̂ for its flight, one that arrives before it only K f̂ (its own
/// arrival time does not move the time term), and at W = 0 the decoupled optimum has the
/// last vehicle on its `Last` value function and every other on its `Early` one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Last,
    Early,
}

/// The least `Early` density, as a fraction of 1 − K (or of 1 at K = 1): K f̂ is 0 at
/// h_ref, and fast marching needs a positive slowness.
const EARLY_FLOOR: f64 = 1e-2;

impl Role {
    pub fn density(self, cost: &crate::scenario::Cost, h: f64) -> f64 {
        match self {
            Role::Last => cost.density(h),
            Role::Early => {
                let floor = EARLY_FLOOR * if cost.k < 1.0 { 1.0 - cost.k } else { 1.0 };
                (cost.density(h) - (1.0 - cost.k)).max(floor)
            }
        }
    }
}

/// Every vehicle's value function over the problem's grid (in parallel): the cost-to-go of
/// a vehicle alone, which is the `Last` role's.
pub fn fields(pb: &super::Problem) -> Vec<ValueField> {
    fields_as(pb, Role::Last)
}

/// Every vehicle's value function in one role (in parallel).
pub fn fields_as(pb: &super::Problem, role: Role) -> Vec<ValueField> {
    use rayon::prelude::*;
    pb.scenario
        .vehicles
        .par_iter()
        .map(|v| ValueField::of_vehicle(&pb.terrain, &pb.scenario.cost, pb.model, v.speed, v.target, role))
        .collect()
}

/// PROBLEM.md §11's decoupled candidate as genes: each vehicle's heading down −∇T (its alone
/// field) at its start and shares si = Li(0) / Σj Lj(0). With the time term run to the last
/// arrival (§7) that is no optimum at W = 0 — the shares there are the roles' (see
/// [`decoupled_genes_with_last`], and the W = 0 test in tests/value.rs) — but its headings are
/// the alone routes, kept as one more seed. `None` where a start's gradient is not finite.
pub fn decoupled_genes(pb: &super::Problem, fields: &[ValueField]) -> Option<Vec<f64>> {
    let mut psi = Vec::new();
    let mut l = Vec::new();
    for (v, f) in pb.scenario.vehicles.iter().zip(fields) {
        psi.push(f.heading(&pb.terrain, pb.model, v.start)?);
        let h = pb.terrain.height(v.start[0], v.start[1])?;
        l.push(pb.scenario.cost.density(h));
    }
    Some(genes_of(&l, psi))
}

/// Genes from each vehicle's density at its start (shares: each over their sum) and headings.
fn genes_of(densities: &[f64], psi: Vec<f64>) -> Vec<f64> {
    let sum: f64 = densities.iter().sum();
    let mut g: Vec<f64> = densities[..densities.len() - 1].iter().map(|li| li / sum).collect();
    g.extend(psi);
    g
}

/// The decoupled optimum at W = 0 with vehicle `last` arriving last (PROBLEM.md §7, [`Role`]):
/// the Hamiltonian is 0 for each vehicle's own part of the cost — |λj| Vj = (1 − K) + K f̂j
/// for the last, |λi| Vi = K f̂i for the others — so the shares are those densities at the
/// starts over L0 = (1 − K) + K Σ f̂ (they sum to 1). The last vehicle heads down its `Last`
/// field; the others down the field of `early_heading`: `Early` (their masking-only optimum)
/// or `Last` (the alone route, which an early vehicle often keeps where its valley is low
/// anyway). `None` where a gradient is not finite.
pub fn decoupled_genes_with_last(
    pb: &super::Problem,
    last_fields: &[ValueField],
    early_fields: &[ValueField],
    last: usize,
    early_heading: Role,
) -> Option<Vec<f64>> {
    let cost = &pb.scenario.cost;
    let mut psi = Vec::new();
    let mut l = Vec::new();
    for (i, v) in pb.scenario.vehicles.iter().enumerate() {
        let role = if i == last { Role::Last } else { Role::Early };
        let heading = if i == last { Role::Last } else { early_heading };
        let f = if heading == Role::Last { &last_fields[i] } else { &early_fields[i] };
        psi.push(f.heading(&pb.terrain, pb.model, v.start)?);
        l.push(role.density(cost, pb.terrain.height(v.start[0], v.start[1])?));
    }
    // The role densities sum to L0 = (1 − K) + K Σ f̂ (one time term, the last's), up to the
    // Early floor.
    Some(genes_of(&l, psi))
}
