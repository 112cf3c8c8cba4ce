//! The terrain interpolant: an interpolating uniform cubic B-spline, prefiltered once into
//! coefficients and evaluated as a 4×4 tensor product. Mirrored by
//! `shaders/shared/terrain.wgsl` (`terrain_sample`), which evaluates the f32 form the same way.
//!
//! Why a B-spline and not bicubic (Catmull-Rom) patches: the LTP costate equations contain the
//! terrain Hessian, and a B-spline is C² — height, slope and curvature are all continuous — so
//! the right-hand side of the ODE is continuous and RK4 keeps its order across cell
//! boundaries; Catmull-Rom is only C¹ and its curvature jumps at every grid line.
//!
//! Two forms of the same spline: f64 samples the padded coefficients with B-spline weights in
//! both directions (the reference); f32 samples *row cubics*, each padded row's cubic on each
//! cell along y in the power basis, so a sample needs no y weights and one Horner pass per
//! stencil row (the GPU texture holds the same values).

use crate::real::Real;

/// Height and its first and second derivatives at a point, in the grid's length unit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TerrainSample<T> {
    pub h: T,
    pub hx: T,
    pub hy: T,
    pub hxx: T,
    pub hxy: T,
    pub hyy: T,
}

/// [`TerrainSample`]s of `L` lanes, field by field.
#[derive(Clone, Copy, Debug)]
pub struct Samples<T, const L: usize> {
    pub h: [T; L],
    pub hx: [T; L],
    pub hy: [T; L],
    pub hxx: [T; L],
    pub hxy: [T; L],
    pub hyy: [T; L],
}

impl<T: Real, const L: usize> Samples<T, L> {
    /// Every lane at height `h0` with zero slope and curvature (flat ground).
    pub fn flat(h0: T) -> Self {
        let z = [T::zero(); L];
        Samples { h: [h0; L], hx: z, hy: z, hxx: z, hxy: z, hyy: z }
    }
    #[inline(always)]
    pub fn at(&self, l: usize) -> TerrainSample<T> {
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

/// Solves the interpolation conditions along one line: `(c[i-1] + 4c[i] + c[i+1]) / 6 = f[i]`
/// with c₀ = f₀, cₙ₋₁ = fₙ₋₁; writes c₋₁..cₙ (n + 2 values) into `out`. The end coefficients
/// satisfy zero second difference (c₋₁ = 2c₀ − c₁), which reproduces a plane exactly up to
/// the edges.
pub(super) fn prefilter_line(f: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) {
    let n = f.len();
    debug_assert_eq!(out.len(), n + 2);
    let c = &mut out[1..n + 1];
    c[0] = f[0];
    c[n - 1] = f[n - 1];
    if n > 2 {
        // Thomas algorithm on the interior unknowns c[1..n-1]: 4 on the diagonal, 1 off it.
        let m = n - 2;
        scratch.clear();
        scratch.resize(m, 0.0);
        let mut rhs: Vec<f64> = (1..n - 1).map(|i| 6.0 * f[i]).collect();
        rhs[0] -= c[0];
        rhs[m - 1] -= c[n - 1];
        let mut beta = 4.0;
        rhs[0] /= beta;
        for k in 1..m {
            scratch[k] = 1.0 / beta;
            beta = 4.0 - scratch[k];
            rhs[k] = (rhs[k] - rhs[k - 1]) / beta;
        }
        for k in (0..m - 1).rev() {
            rhs[k] -= scratch[k + 1] * rhs[k + 1];
        }
        c[1..n - 1].copy_from_slice(&rhs);
    }
    out[0] = 2.0 * out[1] - out[2];
    out[n + 1] = 2.0 * out[n] - out[n - 1];
}

/// The cubic m0 + m1 t + m2 t² + m3 t³ that four consecutive B-spline coefficients make on
/// their middle cell (t ∈ [0, 1]): Σ_b w_b(t) c_b with the weights of `bspline_weights`.
pub fn row_cubic_of(c: &[f64]) -> [f64; 4] {
    [
        (c[0] + 4.0 * c[1] + c[2]) / 6.0,
        (c[2] - c[0]) / 2.0,
        (c[0] - 2.0 * c[1] + c[2]) / 2.0,
        (c[3] - c[0] + 3.0 * (c[1] - c[2])) / 6.0,
    ]
}

/// A row cubic's value and first and second derivatives at t, by Horner's rule (the same
/// operations as `terrain_sample` in shaders/shared/terrain.wgsl).
#[inline(always)]
pub fn row_cubic_at<T: Real, const HESS: bool>(m: [T; 4], t: T) -> (T, T, T) {
    let m2x2 = m[2] + m[2];
    let m3x3 = T::c(3.0) * m[3];
    let r0 = ((m[3] * t + m[2]) * t + m[1]) * t + m[0];
    let r1 = (m3x3 * t + m2x2) * t + m[1];
    let r2 = if HESS { (m3x3 + m3x3) * t + m2x2 } else { T::zero() };
    (r0, r1, r2)
}

/// Cubic B-spline weights and their first and second derivatives at fraction `t` ∈ [0, 1].
#[inline(always)]
pub fn bspline_weights<T: Real>(t: T) -> ([T; 4], [T; 4], [T; 4]) {
    let one = T::one();
    let s = one - t;
    let t2 = t * t;
    let t3 = t2 * t;
    let sixth = T::c(1.0 / 6.0);
    let half = T::c(0.5);
    let three = T::c(3.0);
    let w = [
        s * s * s * sixth,
        (three * t3 - T::c(6.0) * t2 + T::c(4.0)) * sixth,
        (-three * t3 + three * t2 + three * t + one) * sixth,
        t3 * sixth,
    ];
    let dw =
        [-s * s * half, (three * t2 - T::c(4.0) * t) * half, (-three * t2 + T::c(2.0) * t + one) * half, t2 * half];
    let d2w = [s, three * t - T::c(2.0), -three * t + one, t];
    (w, dw, d2w)
}

/// The grid a sampler reads: its size, spacing and the coefficients in the precision's form
/// (`Terrain::coeffs`).
#[derive(Clone, Copy, Debug)]
pub struct Grid<'a, T> {
    pub nx: usize,
    pub ny: usize,
    pub inv_dx: T,
    pub inv_dy: T,
    pub coeffs: &'a [T],
}

/// The interpolant at grid coordinates (u, v) of every lane, which must lie on the grid
/// (callers clamp lanes that left it and discard their values). The cell and fractions, the
/// 4×4 stencil gathered value by value across the lanes, then the weighted sums as vector code;
/// with `HESS = false` the second derivatives are left zero. One lane is the scalar sampler.
#[inline(always)]
pub fn sample_lanes<T: Real, const L: usize, const HESS: bool>(g: &Grid<T>, u: &[T; L], v: &[T; L]) -> Samples<T, L> {
    let zero = T::zero();
    let one = T::one();
    let umax = T::c((g.nx - 1) as f64);
    let vmax = T::c((g.ny - 1) as f64);
    let c = g.coeffs;
    // Row stride of `coeffs` and the stride of one of its entries: padded coefficients, or
    // row cubics of 4 (`Real::ROW_CUBICS`), one cell fewer than coefficients, per row.
    let (py, unit) = if T::ROW_CUBICS { (g.ny - 1, 4) } else { (g.ny + 2, 1) };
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
        // iu, iv are whole numbers in [0, nx − 2] × [0, ny − 2] (u, v lie on the grid).
        base[l] = iu.whole_to_u32().wrapping_mul(py32).wrapping_add(iv.whole_to_u32()).wrapping_mul(unit as u32);
    }
    // Padded index of coefficient (iu − 1 + a, iv − 1 + b) is (iu + a)·py + (iv + b); of
    // row cubic (iu − 1 + a, cell iv), component b, 4·((iu + a)·py + iv) + b. One bounds
    // check for the whole block (each lane's stencil ends at base + unit·3·py + 3), then
    // unchecked loads.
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
        s.h[l] = h;
        s.hx[l] = hx * g.inv_dx;
        s.hy[l] = hy * g.inv_dy;
        if HESS {
            s.hxx[l] = hxx * g.inv_dx * g.inv_dx;
            s.hxy[l] = hxy * g.inv_dx * g.inv_dy;
            s.hyy[l] = hyy * g.inv_dy * g.inv_dy;
        }
    }
    s
}

/// (a1², 1/a1, 1/a2) of the tangent-plane basis at slopes (p, q), a1 = √(1 + p²),
/// a2 = √(1 + p² + q²): the two roots and two divisions that the basis and its gradients
/// share (mirrors `ltp_roots` in shaders/shared/dynamics.wgsl).
#[inline(always)]
pub fn ltp_roots<T: Real>(p: T, q: T) -> (T, T, T) {
    let a1s = T::one() + p * p;
    let a2s = a1s + q * q;
    (a1s, T::one() / a1s.sqrt(), T::one() / a2s.sqrt())
}

/// The horizontal parts of the terrain's tangent-plane unit vectors at slopes (p, q)
/// (PROBLEM.md §2): e1 = (1/a1, 0), e2 = (−p q /(a1 a2), a1/a2).
#[inline(always)]
pub fn tangent_basis<T: Real>(p: T, q: T) -> ([T; 2], [T; 2]) {
    let (a1s, r1, r2) = ltp_roots(p, q);
    ([r1, T::zero()], [-p * q * (r1 * r2), a1s * (r1 * r2)])
}
