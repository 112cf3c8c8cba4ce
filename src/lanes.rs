//! The CPU batch kernel in structure-of-arrays form: [`L`] candidates per block, every state
//! slot an array over the lanes, so the plain RK4 step — the hot loop — runs as vector
//! instructions (SSE2 everywhere; AVX2 or AVX-512 when the CPU has them, chosen at run time).
//!
//! It mirrors the scalar kernel of `extremal.rs` + `dynamics.rs` operation for operation
//! (same formulas, same order, no fused multiply-adds), so every lane's numbers are the
//! scalar kernel's bit for bit. Only plain steps run here: a lane whose step holds an event
//! (arrival, closest approach, collision, fault, t_max) is handed to its scalar [`Flight`]
//! for that step. Arrived vehicles are computed and discarded by selects.
//!
//! It takes the costate form, both models, flat or sampled terrain; the paper's 7-ODE form
//! takes the lane-interleaved scalar kernel ([`crate::extremal::integrate_lanes`]).

use crate::dynamics::{ltp_basis_gradients, ltp_roots, Dynamics, C1, C2, NS};
use crate::extremal::{Flight, Outcome, Settings};
use crate::real::Real;
use crate::scenario::{Form, Model, MAX_VEHICLES};
use crate::terrain::{bspline_weights, row_cubic_at, Terrain, TerrainSample};

/// Lanes per block: 16 f32 fill an AVX-512 register, 16 f64 two (two independent chains
/// hide the latency of the square roots and divisions; 8 lanes measured 10% slower).
pub const L: usize = 16;

type V<T> = [T; L];
/// Which vehicles fly, per lane.
type Act = [[bool; L]; MAX_VEHICLES];

/// Whether the SoA kernel can take this problem's plain steps.
pub fn applies<T: Real>(dy: &Dynamics<T>) -> bool {
    dy.form == Form::Costate && dy.n >= 1
}

/// The lanes' states and right-hand sides, slot-major.
struct Block<T> {
    y: [V<T>; NS],
    k: [V<T>; NS],
    // Scratch of the step.
    ys: [V<T>; NS],
    acc: [V<T>; NS],
    e: [V<T>; NS],
    y1: [V<T>; NS],
    k1: [V<T>; NS],
}

impl<T: Real> Block<T> {
    fn new() -> Box<Self> {
        let z = [[T::zero(); L]; NS];
        Box::new(Block { y: z, k: z, ys: z, acc: z, e: z, y1: z, k1: z })
    }
}

/// The terrain under every lane, field by field.
struct Samples<T> {
    h: V<T>,
    hx: V<T>,
    hy: V<T>,
    hxx: V<T>,
    hxy: V<T>,
    hyy: V<T>,
}

impl<T: Real> Samples<T> {
    fn flat(h0: T) -> Self {
        let z = [T::zero(); L];
        Samples { h: [h0; L], hx: z, hy: z, hxx: z, hxy: z, hyy: z }
    }
    #[inline(always)]
    fn at(&self, l: usize) -> TerrainSample<T> {
        TerrainSample {
            h: self.h[l],
            hx: self.hx[l],
            hy: self.hy[l],
            hxx: self.hxx[l],
            hxy: self.hxy[l],
            hyy: self.hyy[l],
        }
    }
}

/// `Terrain::sample_grid_inside` for every lane (the same operations in the same order):
/// the cell and fractions, the 4×4 coefficients gathered, then the weighted sums as vector
/// code.
#[inline(always)]
fn sample<T: Real, const HESS: bool>(t: &Terrain, u: &V<T>, v: &V<T>) -> Samples<T> {
    let zero = T::zero();
    let one = T::one();
    let umax = T::c((t.nx - 1) as f64);
    let vmax = T::c((t.ny - 1) as f64);
    let c = T::coeffs(t);
    // Row stride of `coeffs` and the stride of one of its entries: padded coefficients, or
    // row cubics of 4 (`Real::ROW_CUBICS`), one cell fewer than coefficients, per row.
    let (py, unit) = if T::ROW_CUBICS { (t.ny - 1, 4) } else { (t.ny + 2, 1) };
    // 32-bit indices keep the index arithmetic in vector registers (`Terrain::from_grid`
    // caps the padded grid below 2³⁰ samples, 2³² row-cubic values, and 2²³ a side; asserted
    // below per lane).
    let py32 = py as u32;
    let (mut tu, mut tv, mut base) = ([zero; L], [zero; L], [0u32; L]);
    for l in 0..L {
        let iu = u[l].floor().min(umax - one);
        let iv = v[l].floor().min(vmax - one);
        tu[l] = u[l] - iu;
        tv[l] = v[l] - iv;
        // iu, iv are whole numbers in [0, nx − 2] × [0, ny − 2] (u, v were clamped to the grid).
        base[l] = iu.whole_to_u32().wrapping_mul(py32).wrapping_add(iv.whole_to_u32()).wrapping_mul(unit as u32);
    }
    // Padded index of coefficient (iu − 1 + a, iv − 1 + b) is (iu + a)·py + (iv + b); of
    // row cubic (iu − 1 + a, cell iv), component b, 4·((iu + a)·py + iv) + b. One bounds
    // check for the whole block (each lane's block ends at base + unit·3·py + 3), then
    // unchecked loads, value by value across the lanes (a gather).
    let last = c.len() as u64;
    let mut ok = true;
    for l in 0..L {
        ok &= (base[l] as u64 + (unit * 3 * py) as u64 + 3) < last;
    }
    assert!(ok, "terrain sample outside the coefficient grid");
    let mut cf = [[zero; L]; 16];
    for a in 0..4 {
        for b in 0..4 {
            let off = unit * a * py + b;
            for l in 0..L {
                // SAFETY: base[l] + off ≤ base[l] + unit·3·py + 3 < c.len(), asserted above.
                cf[4 * a + b][l] = unsafe { *c.get_unchecked(base[l] as usize + off) };
            }
        }
    }
    let mut s = Samples::flat(zero);
    for l in 0..L {
        let (wu, dwu, d2wu) = bspline_weights(tu[l]);
        // The y weights serve the coefficient form only (compiled out for row cubics).
        let (wv, dwv, d2wv) = bspline_weights(tv[l]);
        let (mut h, mut hx, mut hy, mut hxx, mut hxy, mut hyy) = (zero, zero, zero, zero, zero, zero);
        for a in 0..4 {
            let (r0, r1, r2) = if T::ROW_CUBICS {
                row_cubic_at::<T, HESS>([cf[4 * a][l], cf[4 * a + 1][l], cf[4 * a + 2][l], cf[4 * a + 3][l]], tv[l])
            } else {
                let (mut r0, mut r1, mut r2) = (zero, zero, zero);
                for b in 0..4 {
                    let x = cf[4 * a + b][l];
                    r0 = r0 + wv[b] * x;
                    r1 = r1 + dwv[b] * x;
                    if HESS {
                        r2 = r2 + d2wv[b] * x;
                    }
                }
                (r0, r1, r2)
            };
            h = h + wu[a] * r0;
            hx = hx + dwu[a] * r0;
            hy = hy + wu[a] * r1;
            if HESS {
                hxx = hxx + d2wu[a] * r0;
                hxy = hxy + dwu[a] * r1;
                hyy = hyy + wu[a] * r2;
            }
        }
        let idx = T::c(1.0 / t.dx);
        let idy = T::c(1.0 / t.dy);
        s.h[l] = h;
        s.hx[l] = hx * idx;
        s.hy[l] = hy * idy;
        if HESS {
            s.hxx[l] = hxx * idx * idx;
            s.hxy[l] = hxy * idx * idy;
            s.hyy[l] = hyy * idy * idy;
        }
    }
    s
}

/// The right-hand side of the costate form (mirrors `Dynamics::eval_costate`): `LTP` the
/// model, `TERRAIN` whether the terrain enters (`Dynamics::needs_slope`; else the flat
/// sample of `terrain_rhs`). `fault[l]` is set where the scalar kernel would return a
/// fault; that lane's values are then meaningless (a lane off the grid is sampled at the
/// nearest grid point and discarded).
#[inline(always)]
fn eval<T: Real, const N: usize>(
    dy: &Dynamics<T>,
    act: &Act,
    y: &[V<T>; NS],
    d: &mut [V<T>; NS],
    fault: &mut [bool; L],
) {
    match (dy.model == Model::Ltp, dy.needs_slope) {
        (false, false) => eval_impl::<T, false, false, N>(dy, act, y, d, fault),
        (false, true) => eval_impl::<T, false, true, N>(dy, act, y, d, fault),
        (true, false) => eval_impl::<T, true, false, N>(dy, act, y, d, fault),
        (true, true) => eval_impl::<T, true, true, N>(dy, act, y, d, fault),
    }
}

#[inline(always)]
fn eval_impl<T: Real, const LTP: bool, const TERRAIN: bool, const N: usize>(
    dy: &Dynamics<T>,
    act: &Act,
    y: &[V<T>; NS],
    d: &mut [V<T>; NS],
    fault: &mut [bool; L],
) {
    let zero = T::zero();
    let one = T::one();
    let umax = T::c((dy.terrain.nx - 1) as f64);
    let vmax = T::c((dy.terrain.ny - 1) as f64);
    // The flat sample of `Dynamics::terrain_rhs`.
    let flat = TerrainSample { h: T::c(dy.terrain.heights[0]), ..Default::default() };
    // Grid coordinates (as `Dynamics::terrain_at`).
    let grid = |i: usize, l: usize| {
        let u = dy.start_grid[i][0] + y[4 * i][l] * dy.inv_dx;
        let w = dy.start_grid[i][1] + y[4 * i + 1][l] * dy.inv_dy;
        let inside = (u >= zero) & (u <= umax) & (w >= zero) & (w <= vmax);
        (u, w, inside)
    };
    // The terrain under every lane (a lane off the grid at its nearest grid point): a
    // gather, lane by lane, before the vector loop.
    let mut tl: [Samples<T>; N] = std::array::from_fn(|_| Samples::flat(flat.h));
    if TERRAIN {
        for i in 0..N {
            let (mut uc, mut wc) = ([zero; L], [zero; L]);
            for l in 0..L {
                let (u, w, inside) = grid(i, l);
                uc[l] = if inside { u } else { u.max(zero).min(umax) };
                wc[l] = if inside { w } else { w.max(zero).min(vmax) };
            }
            tl[i] = sample::<T, LTP>(dy.terrain, &uc, &wc);
        }
    }
    let two_w = T::c(2.0) * dy.w;
    // One loop over the lanes with every vehicle and pair unrolled inside, so the whole
    // right-hand side stays in vector registers (separate loops per quantity went through
    // memory between them: 15 % slower).
    for l in 0..L {
        let mut mask = zero;
        let mut dl = [[zero; 2]; N];
        let mut flt = fault[l];
        for i in 0..N {
            let v = dy.speed[i];
            let (_, _, inside) = grid(i, l);
            let (lx, ly) = (y[4 * i + 2][l], y[4 * i + 3][l]);
            let ts = if TERRAIN { tl[i].at(l) } else { flat };
            let on = act[i][l];
            // An arrived vehicle is skipped by the scalar kernel: no mask term, no fault, a
            // zero right-hand side. Here it is computed and discarded (a select), so the
            // flying lanes' arithmetic is the scalar kernel's.
            let m = mask + (ts.h - dy.h_ref) * dy.inv_h_scale;
            mask = if on { m } else { mask };
            let (p, q) = (ts.hx, ts.hy);
            let (e1, e2) = if LTP {
                let (a1s, r1, r2) = ltp_roots(p, q);
                ([r1, zero], [-p * q * (r1 * r2), a1s * (r1 * r2)])
            } else {
                ([one, zero], [zero, one])
            };
            // The identity basis of the simplified model as λ itself (as the scalar kernel).
            let (a, b) = if LTP { (lx * e1[0] + ly * e1[1], lx * e2[0] + ly * e2[1]) } else { (lx, ly) };
            let m2 = a * a + b * b;
            flt |= on & (!inside | !(m2 > zero) | !m2.is_finite());
            let inv_m = one / m2.sqrt();
            let (c, s) = (-a * inv_m, -b * inv_m);
            let mut g = [-dy.k * p * dy.inv_h_scale, -dy.k * q * dy.inv_h_scale];
            if LTP {
                let (ga, gb) = ltp_basis_gradients(lx, ly, &ts);
                g = [g[0] - v * (c * ga[0] + s * gb[0]), g[1] - v * (c * ga[1] + s * gb[1])];
            }
            let (vx, vy) = if LTP { (c * e1[0] + s * e2[0], c * e1[1] + s * e2[1]) } else { (c, s) };
            d[4 * i][l] = if on { v * vx } else { zero };
            d[4 * i + 1][l] = if on { v * vy } else { zero };
            dl[i] = if on { g } else { [zero; 2] };
        }
        // `Dynamics::collision_terms`, every pair flying; selects, not branches, so the loop
        // stays vector code.
        let mut sum = zero;
        for i in 0..N {
            for j in i + 1..N {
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
            }
        }
        for i in 0..N {
            let on = act[i][l];
            d[4 * i + 2][l] = if on { dl[i][0] } else { zero };
            d[4 * i + 3][l] = if on { dl[i][1] } else { zero };
        }
        d[C1][l] = (one - dy.k) + dy.k * mask;
        d[C2][l] = dy.w * sum;
        fault[l] = flt;
    }
}

/// The slots a problem with n vehicles uses.
#[inline(always)]
fn slots(n: usize) -> impl Iterator<Item = usize> {
    (0..4 * n).chain([C1, C2])
}

/// One plain step of every lane (mirrors `rk4_into` and the right-hand side at its end,
/// then `Flight::has_event`); `plain[l]` comes back true where the lane's step is plain.
#[inline(always)]
fn step<T: Real, const N: usize>(dy: &Dynamics<T>, set: &Settings, act: &Act, b: &mut Block<T>, plain: &mut [bool; L]) {
    let n = N;
    let h = T::c(set.dt);
    let half = h * T::c(0.5);
    let two = T::c(2.0);
    let mut fault = [false; L];
    for j in slots(n) {
        for l in 0..L {
            b.acc[j][l] = b.k[j][l];
            b.ys[j][l] = b.y[j][l] + half * b.k[j][l];
        }
    }
    eval::<T, N>(dy, act, &b.ys, &mut b.e, &mut fault);
    for w in [half, h] {
        for j in slots(n) {
            for l in 0..L {
                b.acc[j][l] = b.acc[j][l] + two * b.e[j][l];
                b.ys[j][l] = b.y[j][l] + w * b.e[j][l];
            }
        }
        eval::<T, N>(dy, act, &b.ys, &mut b.e, &mut fault);
    }
    let sixth = h / T::c(6.0);
    for j in slots(n) {
        for l in 0..L {
            b.y1[j][l] = b.y[j][l] + sixth * (b.acc[j][l] + b.e[j][l]);
        }
    }
    eval::<T, N>(dy, act, &b.y1, &mut b.k1, &mut fault);
    // Events, as `Flight::has_event`.
    let rc2 = T::c(set.capture_radius * set.capture_radius);
    let rcol = T::c(set.collision_radius);
    let zero = T::zero();
    let mut ev = [false; L];
    for i in 0..n {
        let tg = dy.target[i];
        for l in 0..L {
            let r0 = [b.y[4 * i][l] - tg[0], b.y[4 * i + 1][l] - tg[1]];
            let r1 = [b.y1[4 * i][l] - tg[0], b.y1[4 * i + 1][l] - tg[1]];
            let g0 = r0[0] * b.k[4 * i][l] + r0[1] * b.k[4 * i + 1][l];
            let g1 = r1[0] * b.k1[4 * i][l] + r1[1] * b.k1[4 * i + 1][l];
            ev[l] |=
                act[i][l] & (((g0 < zero) & (g1 >= zero)) | ((rc2 > zero) & (r1[0] * r1[0] + r1[1] * r1[1] <= rc2)));
        }
        for j in i + 1..n {
            let off = dy.start_offset[i][j];
            for l in 0..L {
                let d0 = [off[0] + b.y[4 * i][l] - b.y[4 * j][l], off[1] + b.y[4 * i + 1][l] - b.y[4 * j + 1][l]];
                let d1 = [off[0] + b.y1[4 * i][l] - b.y1[4 * j][l], off[1] + b.y1[4 * i + 1][l] - b.y1[4 * j + 1][l]];
                let w0 = [b.k[4 * i][l] - b.k[4 * j][l], b.k[4 * i + 1][l] - b.k[4 * j + 1][l]];
                let w1 = [b.k1[4 * i][l] - b.k1[4 * j][l], b.k1[4 * i + 1][l] - b.k1[4 * j + 1][l]];
                let approach = (d0[0] * w0[0] + d0[1] * w0[1] < zero) & (d1[0] * w1[0] + d1[1] * w1[1] > zero);
                ev[l] |= act[i][l] & act[j][l] & (approach | (d1[0] * d1[0] + d1[1] * d1[1] < rcol * rcol));
            }
        }
    }
    for l in 0..L {
        plain[l] = plain[l] & !fault[l] & !ev[l];
    }
}

/// What a lane holds.
enum Lane<T: Real> {
    Empty,
    /// Flown in the block: the block holds y and the right-hand side, and these the rest.
    Block {
        index: usize,
        flight: Box<Flight<T>>,
    },
}

/// Per-lane accumulators of the plain steps (written back to the flight on hand-over).
struct Acc<T> {
    act: Act,
    path: [[f64; L]; MAX_VEHICLES],
    /// Each vehicle's speed |k| at the block's y: the next step's start speed is this
    /// step's end speed, so one square root per vehicle and step, not two.
    speed: [[T; L]; MAX_VEHICLES],
    min_sep: [f64; L],
    /// The least squared separation of the plain steps since the lane was loaded; its root
    /// joins `min_sep` at hand-over (the root is monotone, so this is the minimum of the
    /// roots bit for bit, with one root per hand-over instead of one per pair and step).
    min_d2: [T; L],
    since: [u64; L],
    steps: [u64; L],
    /// The last `since` at which a full dt still fits before t_max ([`plain_until`]).
    until: [u64; L],
}

/// The largest `since` for which `Flight::step` takes a plain step, i.e. for which
/// `t_max − (t_base + since·dt) ≥ dt` holds in f64 (the same expression, evaluated here
/// once per hand-over instead of every step; it is monotone in `since`, so the search
/// from the real-number estimate is exact). `None` when not even `since` qualifies.
fn plain_until(t_base: f64, since: u64, set: &Settings) -> Option<u64> {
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

/// Integrates candidates through the SoA kernel; results in input order.
pub fn integrate<T: Real>(dy: &Dynamics<T>, y0s: &[crate::dynamics::State<T>], set: &Settings) -> Vec<Outcome> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { integrate_avx512(dy, y0s, set) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { integrate_avx2(dy, y0s, set) };
        }
    }
    by_vehicles(dy, y0s, set)
}

/// The kernel monomorphised on the number of vehicles, so every loop over vehicles and
/// slots has constant bounds (unrolled, the state kept in registers where it fits).
#[inline(always)]
fn by_vehicles<T: Real>(dy: &Dynamics<T>, y0s: &[crate::dynamics::State<T>], set: &Settings) -> Vec<Outcome> {
    match dy.n {
        1 => integrate_generic::<T, 1>(dy, y0s, set),
        2 => integrate_generic::<T, 2>(dy, y0s, set),
        3 => integrate_generic::<T, 3>(dy, y0s, set),
        4 => integrate_generic::<T, 4>(dy, y0s, set),
        n => unreachable!("{n} vehicles: the scenario loader caps them at {MAX_VEHICLES}"),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,avx")]
unsafe fn integrate_avx512<T: Real>(
    dy: &Dynamics<T>,
    y0s: &[crate::dynamics::State<T>],
    set: &Settings,
) -> Vec<Outcome> {
    by_vehicles(dy, y0s, set)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx")]
unsafe fn integrate_avx2<T: Real>(dy: &Dynamics<T>, y0s: &[crate::dynamics::State<T>], set: &Settings) -> Vec<Outcome> {
    by_vehicles(dy, y0s, set)
}

#[inline(always)]
fn integrate_generic<T: Real, const N: usize>(
    dy: &Dynamics<T>,
    y0s: &[crate::dynamics::State<T>],
    set: &Settings,
) -> Vec<Outcome> {
    debug_assert!(applies(dy) && dy.n == N);
    let n = N;
    let mut out: Vec<Option<Outcome>> = vec![None; y0s.len()];
    let mut next = 0usize;
    let mut b = Block::<T>::new();
    let mut acc = Acc {
        act: [[false; L]; MAX_VEHICLES],
        path: [[0.0; L]; MAX_VEHICLES],
        speed: [[T::zero(); L]; MAX_VEHICLES],
        min_sep: [f64::INFINITY; L],
        min_d2: [T::infinity(); L],
        since: [0; L],
        steps: [0; L],
        until: [0; L],
    };
    // Lanes that hold a candidate and may take plain steps (`until` valid).
    let mut live = [false; L];
    let mut lanes: Vec<Lane<T>> = (0..L).map(|_| Lane::Empty).collect();
    // A benign state for lanes not in the block (heading defined, vehicles apart), so their
    // arithmetic stays ordinary numbers.
    let benign = {
        let mut s = [T::zero(); NS];
        for i in 0..n {
            s[4 * i + 2] = -T::one();
        }
        s
    };
    let load = |b: &mut Block<T>, acc: &mut Acc<T>, l: usize, f: &Flight<T>| {
        for j in 0..NS {
            b.y[j][l] = f.y[j];
            b.k[j][l] = f.e.d[j];
        }
        for i in 0..MAX_VEHICLES {
            acc.path[i][l] = f.out.path_length[i];
            acc.act[i][l] = f.active[i];
            let k = [f.e.d[4 * i], f.e.d[4 * i + 1]];
            acc.speed[i][l] = (k[0] * k[0] + k[1] * k[1]).sqrt();
        }
        acc.min_sep[l] = f.out.min_separation;
        acc.min_d2[l] = T::infinity();
        acc.since[l] = f.since;
        acc.steps[l] = f.out.steps;
        acc.until[l] = plain_until(f.t_base, f.since, set).unwrap_or(0);
        plain_until(f.t_base, f.since, set).is_some()
    };
    let park = |b: &mut Block<T>, acc: &mut Acc<T>, l: usize| {
        for i in 0..MAX_VEHICLES {
            acc.act[i][l] = false;
        }
        for j in 0..NS {
            b.y[j][l] = benign[j];
            b.k[j][l] = T::zero();
        }
    };
    // Puts the next candidate that does not finish at once into lane l (an emptied lane is
    // parked once: with no vehicle active its state stays ordinary numbers).
    let mut fill = |l: usize, b: &mut Block<T>, acc: &mut Acc<T>, out: &mut Vec<Option<Outcome>>| -> (Lane<T>, bool) {
        while next < y0s.len() {
            let index = next;
            next += 1;
            let f = Box::new(Flight::start(dy, y0s[index], &mut ()));
            if f.done {
                out[index] = Some(f.out);
                continue;
            }
            let live = load(b, acc, l, &f);
            return (Lane::Block { index, flight: f }, live);
        }
        park(b, acc, l);
        (Lane::Empty, false)
    };
    let mut occupied = [false; L];
    for l in 0..L {
        (lanes[l], live[l]) = fill(l, &mut b, &mut acc, &mut out);
        occupied[l] = matches!(lanes[l], Lane::Block { .. });
    }
    let hf = set.dt;
    while occupied.iter().any(|&o| o) {
        let mut plain = [false; L];
        for l in 0..L {
            plain[l] = live[l] & (acc.since[l] <= acc.until[l]);
        }
        if plain.iter().any(|&p| p) {
            step::<T, N>(dy, set, &acc.act, &mut b, &mut plain);
        }
        // Lanes with something else to do: their flight takes the state before this step.
        for l in 0..L {
            if plain[l] | !occupied[l] {
                continue;
            }
            if let Lane::Block { flight: f, .. } = &mut lanes[l] {
                for j in 0..NS {
                    f.y[j] = b.y[j][l];
                }
                // The full evaluation (headings, running cost) at y: the block keeps only d,
                // and the scalar kernel computes it from y the same way.
                if let Ok(e) = dy.eval(&f.y, &f.active) {
                    f.e = e;
                }
                for i in 0..MAX_VEHICLES {
                    f.out.path_length[i] = acc.path[i][l];
                }
                f.out.min_separation = acc.min_sep[l].min(acc.min_d2[l].sqrt().to_f64());
                f.since = acc.since[l];
                f.out.steps = acc.steps[l];
            }
        }
        // Accept (mirrors `Flight::accept`). Every lane is updated, without selects on
        // `plain`: the others are reloaded from their flights below.
        for i in 0..n {
            for l in 0..L {
                let c = [b.k1[4 * i][l], b.k1[4 * i + 1][l]];
                let s1 = (c[0] * c[0] + c[1] * c[1]).sqrt();
                let p = acc.path[i][l] + 0.5 * hf * (acc.speed[i][l] + s1).to_f64();
                acc.path[i][l] = if acc.act[i][l] { p } else { acc.path[i][l] };
                acc.speed[i][l] = s1;
            }
            for j in i + 1..n {
                let off = dy.start_offset[i][j];
                for l in 0..L {
                    let d1 =
                        [off[0] + b.y1[4 * i][l] - b.y1[4 * j][l], off[1] + b.y1[4 * i + 1][l] - b.y1[4 * j + 1][l]];
                    let m = acc.min_d2[l].min(d1[0] * d1[0] + d1[1] * d1[1]);
                    acc.min_d2[l] = if acc.act[i][l] & acc.act[j][l] { m } else { acc.min_d2[l] };
                }
            }
        }
        // The step's end becomes the next start (only the slots in use).
        for j in slots(n) {
            b.y[j] = b.y1[j];
            b.k[j] = b.k1[j];
        }
        for l in 0..L {
            acc.since[l] += 1;
            acc.steps[l] += 1;
        }
        for l in 0..L {
            if plain[l] | !occupied[l] {
                continue;
            }
            let lane = std::mem::replace(&mut lanes[l], Lane::Empty);
            let Lane::Block { index, flight: mut f } = lane else { unreachable!("lane {l} is occupied") };
            f.step(dy, set, &mut ());
            (lanes[l], live[l]) = if f.done {
                out[index] = Some(f.out);
                fill(l, &mut b, &mut acc, &mut out)
            } else {
                let live = load(&mut b, &mut acc, l, &f);
                (Lane::Block { index, flight: f }, live)
            };
            occupied[l] = matches!(lanes[l], Lane::Block { .. });
        }
    }
    out.into_iter().map(|o| o.expect("every candidate finishes")).collect()
}
