//! Terrain: a regular height grid in the local level frame (x north, y east) and its interpolant.
//!
//! The interpolant is an *interpolating uniform cubic B-spline*: the samples are prefiltered
//! into B-spline coefficients once, and evaluation is a 4×4 tensor product of cubic B-spline
//! weights. Why this and not bicubic (Catmull-Rom) patches: the LTP costate equations contain
//! the terrain Hessian, and a B-spline is C² — height, slope and curvature are all continuous —
//! so the right-hand side of the ODE is continuous and RK4 keeps its order across cell
//! boundaries; Catmull-Rom is only C¹ and its curvature jumps at every grid line. The same 16
//! coefficients and weights are used by the WGSL kernel (`shaders/shared/terrain.wgsl`).
//!
//! Boundary: the end coefficients satisfy zero second difference (c₋₁ = 2c₀ − c₁), which makes
//! c₀ = f₀ and reproduces linear terrain (a plane) exactly, up to the edges.

use crate::error::{Error, Result};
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

/// A regular grid of heights with its B-spline coefficients, in f64 and f32.
#[derive(Clone, Debug)]
pub struct Terrain {
    /// Local coordinates of sample (0, 0).
    pub x0: f64,
    pub y0: f64,
    /// Spacing along x (north) and y (east).
    pub dx: f64,
    pub dy: f64,
    /// Samples along x and y.
    pub nx: usize,
    pub ny: usize,
    /// Heights, `heights[ix * ny + iy]`.
    pub heights: Vec<f64>,
    /// Padded coefficients, `(nx + 2) × (ny + 2)`, index `(ix + 1) * (ny + 2) + (iy + 1)`.
    /// The f64 kernels sample these with the B-spline weights (the reference form).
    pub coeffs_f64: Vec<f64>,
    /// The f32 form: for each padded row and each cell along y, the row's cubic on that cell
    /// in the power basis (`row_cubic_of`), rounded once from f64; `(nx + 2) × (ny − 1)`
    /// cubics of 4, cubic `(ix + 1) * (ny − 1) + iy` for cell iy. The same layout is the GPU
    /// texture. A sample then needs no y weights, one Horner pass per row (llvmpipe's LTP
    /// step loop: 5896 -> 5067 instructions); 16 bytes per grid point.
    pub row_cubics_f32: Vec<f32>,
    /// True when every sample is the same height: gradients are then exactly zero.
    pub is_flat: bool,
    /// Where the grid came from, for reports.
    pub source: String,
    /// Where the local frame lies on the Earth (or in a projected CRS), for a DEM's grid.
    pub frame: Option<crate::geo::LocalFrame>,
}

/// Solves the interpolation conditions along one line: `(c[i-1] + 4c[i] + c[i+1]) / 6 = f[i]`
/// with c₀ = f₀, cₙ₋₁ = fₙ₋₁; writes c₋₁..cₙ (n + 2 values) into `out`.
fn prefilter_line(f: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) {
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

impl Terrain {
    /// Builds the interpolant from a grid of heights (`heights[ix * ny + iy]`).
    pub fn from_grid(
        x0: f64,
        y0: f64,
        dx: f64,
        dy: f64,
        nx: usize,
        ny: usize,
        heights: Vec<f64>,
        source: impl Into<String>,
    ) -> Result<Self> {
        if nx < 4 || ny < 4 {
            return Err(Error::Terrain(format!(
                "grid is {nx}×{ny} samples; at least 4×4 are needed for the cubic interpolant (make the region larger or the spacing smaller)"
            )));
        }
        // The batch kernels index the f32 row cubics (4 values per padded sample) with 32-bit
        // integers.
        if nx.max(ny) >= 1 << 23 || (nx + 2).saturating_mul(ny + 2) >= 1 << 30 {
            return Err(Error::Terrain(format!(
                "grid is {nx}×{ny} samples; at most 2³⁰ padded samples and 2²³ a side are supported (use a coarser spacing or a smaller region)"
            )));
        }
        if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
            return Err(Error::Terrain(format!("grid spacing ({dx}, {dy}) must be positive and finite")));
        }
        if heights.len() != nx * ny {
            return Err(Error::Terrain(format!("{} heights for a {nx}×{ny} grid", heights.len())));
        }
        if let Some(i) = heights.iter().position(|h| !h.is_finite()) {
            return Err(Error::Terrain(format!(
                "height at sample ({}, {}) is {}; fill voids before building the interpolant",
                i / ny,
                i % ny,
                heights[i]
            )));
        }
        let (px, py) = (nx + 2, ny + 2);
        // Along x for every iy: tmp[(ix+1) * ny + iy].
        let mut tmp = vec![0.0; px * ny];
        let mut line = vec![0.0; nx];
        let mut out = vec![0.0; px];
        let mut scratch = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                line[ix] = heights[ix * ny + iy];
            }
            prefilter_line(&line, &mut out, &mut scratch);
            for (k, &c) in out.iter().enumerate() {
                tmp[k * ny + iy] = c;
            }
        }
        // Along y for every padded ix.
        let mut coeffs = vec![0.0; px * py];
        let mut outy = vec![0.0; py];
        for kx in 0..px {
            prefilter_line(&tmp[kx * ny..(kx + 1) * ny], &mut outy, &mut scratch);
            coeffs[kx * py..(kx + 1) * py].copy_from_slice(&outy);
        }
        let is_flat = heights.iter().all(|&h| h == heights[0]);
        let mut row_cubics_f32 = Vec::with_capacity(px * (ny - 1) * 4);
        for kx in 0..px {
            for iy in 0..ny - 1 {
                let m = row_cubic_of(&coeffs[kx * py + iy..kx * py + iy + 4]);
                row_cubics_f32.extend(m.map(|m| m as f32));
            }
        }
        Ok(Terrain {
            x0,
            y0,
            dx,
            dy,
            nx,
            ny,
            heights,
            coeffs_f64: coeffs,
            row_cubics_f32,
            is_flat,
            source: source.into(),
            frame: None,
        })
    }

    /// Samples a height function on a grid covering `[x_min, x_max] × [y_min, y_max]`.
    pub fn from_fn(
        x_min: f64,
        x_max: f64,
        y_min: f64,
        y_max: f64,
        spacing: f64,
        source: impl Into<String>,
        f: impl Fn(f64, f64) -> f64,
    ) -> Result<Self> {
        if !(spacing > 0.0 && spacing.is_finite()) {
            return Err(Error::Terrain(format!("spacing {spacing} must be positive")));
        }
        let nx = ((x_max - x_min) / spacing).ceil() as usize + 1;
        let ny = ((y_max - y_min) / spacing).ceil() as usize + 1;
        let mut heights = Vec::with_capacity(nx * ny);
        for ix in 0..nx {
            for iy in 0..ny {
                heights.push(f(x_min + ix as f64 * spacing, y_min + iy as f64 * spacing));
            }
        }
        Self::from_grid(x_min, y_min, spacing, spacing, nx, ny, heights, source)
    }

    /// The same grid smoothed by a separable Gaussian of σ = `sigma` (the grid's unit),
    /// truncated at 3σ, edges renormalised: the interpolant is rebuilt from the result.
    pub fn smoothed(&self, sigma: f64) -> Result<Self> {
        let blur = |n: usize, d: f64, get: &dyn Fn(usize) -> f64| -> Vec<f64> {
            let r = (3.0 * sigma / d).ceil() as isize;
            let w: Vec<f64> = (-r..=r).map(|k| (-0.5 * (k as f64 * d / sigma).powi(2)).exp()).collect();
            (0..n as isize)
                .map(|i| {
                    let (mut s, mut ws) = (0.0, 0.0);
                    for (j, wk) in (-r..=r).zip(&w) {
                        let k = i + j;
                        if k >= 0 && (k as usize) < n {
                            s += wk * get(k as usize);
                            ws += wk;
                        }
                    }
                    s / ws
                })
                .collect()
        };
        let (nx, ny) = (self.nx, self.ny);
        let mut h = self.heights.clone();
        for ix in 0..nx {
            let row = blur(ny, self.dy, &|iy| self.heights[ix * ny + iy]);
            h[ix * ny..(ix + 1) * ny].copy_from_slice(&row);
        }
        let mut out = h.clone();
        for iy in 0..ny {
            let col = blur(nx, self.dx, &|ix| h[ix * ny + iy]);
            for ix in 0..nx {
                out[ix * ny + iy] = col[ix];
            }
        }
        let mut t = Self::from_grid(
            self.x0,
            self.y0,
            self.dx,
            self.dy,
            nx,
            ny,
            out,
            format!("{} (smoothed, σ = {sigma})", self.source),
        )?;
        t.frame = self.frame.clone();
        Ok(t)
    }

    pub fn x_max(&self) -> f64 {
        self.x0 + (self.nx - 1) as f64 * self.dx
    }
    pub fn y_max(&self) -> f64 {
        self.y0 + (self.ny - 1) as f64 * self.dy
    }

    /// Whether a point of the local frame lies on the grid (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x <= self.x_max() && y >= self.y0 && y <= self.y_max()
    }

    /// Grid coordinates (fractional sample indices) of a local point.
    pub fn grid_coords(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.dx, (y - self.y0) / self.dy)
    }

    /// Evaluates the interpolant at grid coordinates (u, v); `None` outside the grid.
    /// With `HESS = false` the second derivatives are left zero (cheaper).
    #[inline(always)]
    pub fn sample_grid<T: Real, const HESS: bool>(&self, u: T, v: T) -> Option<TerrainSample<T>> {
        let umax = T::c((self.nx - 1) as f64);
        let vmax = T::c((self.ny - 1) as f64);
        // Written so that NaN also fails.
        if !(u >= T::zero() && u <= umax && v >= T::zero() && v <= vmax) {
            return None;
        }
        Some(self.sample_grid_inside::<T, HESS>(u, v))
    }

    /// [`Self::sample_grid`] for (u, v) known to lie on the grid (the structure-of-arrays
    /// kernel clamps lanes that left it, then discards their values).
    #[inline(always)]
    pub fn sample_grid_inside<T: Real, const HESS: bool>(&self, u: T, v: T) -> TerrainSample<T> {
        let umax = T::c((self.nx - 1) as f64);
        let vmax = T::c((self.ny - 1) as f64);
        let iu = u.floor().min(umax - T::one());
        let iv = v.floor().min(vmax - T::one());
        let (tu, tv) = (u - iu, v - iv);
        let (iu, iv) = (iu.to_f64() as usize, iv.to_f64() as usize);
        let (wu, dwu, d2wu) = bspline_weights(tu);
        // The y weights serve the coefficient form only (compiled out for row cubics).
        let (wv, dwv, d2wv) = bspline_weights(tv);
        let c = T::coeffs(self);
        let py = self.ny + 2;
        let pw = self.ny - 1;
        let mut s = TerrainSample::<T>::default();
        for a in 0..4 {
            let (r0, r1, r2) = if T::ROW_CUBICS {
                // Row cubic of padded row iu + a on cell iv.
                let o = ((iu + a) * pw + iv) * 4;
                row_cubic_at::<T, HESS>([c[o], c[o + 1], c[o + 2], c[o + 3]], tv)
            } else {
                // Padded index of coefficient (iu - 1 + a, iv - 1 + b) is (iu + a) * py + (iv + b).
                let row = &c[(iu + a) * py + iv..(iu + a) * py + iv + 4];
                let (mut r0, mut r1, mut r2) = (T::zero(), T::zero(), T::zero());
                for b in 0..4 {
                    r0 = r0 + wv[b] * row[b];
                    r1 = r1 + dwv[b] * row[b];
                    if HESS {
                        r2 = r2 + d2wv[b] * row[b];
                    }
                }
                (r0, r1, r2)
            };
            s.h = s.h + wu[a] * r0;
            s.hx = s.hx + dwu[a] * r0;
            s.hy = s.hy + wu[a] * r1;
            if HESS {
                s.hxx = s.hxx + d2wu[a] * r0;
                s.hxy = s.hxy + dwu[a] * r1;
                s.hyy = s.hyy + wu[a] * r2;
            }
        }
        let idx = T::c(1.0 / self.dx);
        let idy = T::c(1.0 / self.dy);
        s.hx = s.hx * idx;
        s.hy = s.hy * idy;
        if HESS {
            s.hxx = s.hxx * idx * idx;
            s.hxy = s.hxy * idx * idy;
            s.hyy = s.hyy * idy * idy;
        }
        s
    }

    /// Evaluates the interpolant (with Hessian) at a local point in f64.
    pub fn sample(&self, x: f64, y: f64) -> Option<TerrainSample<f64>> {
        let (u, v) = self.grid_coords(x, y);
        self.sample_grid::<f64, true>(u, v)
    }

    /// Height at a local point, `None` off the grid.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        self.sample(x, y).map(|s| s.h)
    }

    /// Smallest and largest sample.
    pub fn min_max(&self) -> (f64, f64) {
        self.heights.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_the_samples() {
        let t = Terrain::from_fn(0.0, 90.0, 0.0, 70.0, 10.0, "test", |x, y| {
            (x * 0.05).sin() * 30.0 + (y * 0.07).cos() * 20.0
        })
        .unwrap();
        for ix in 0..t.nx {
            for iy in 0..t.ny {
                let h = t.sample_grid::<f64, false>(ix as f64, iy as f64).unwrap().h;
                let want = t.heights[ix * t.ny + iy];
                assert!((h - want).abs() < 1e-10, "({ix},{iy}): {h} vs {want}");
            }
        }
    }

    #[test]
    fn reproduces_a_plane_to_the_edges() {
        let t = Terrain::from_fn(-50.0, 50.0, 0.0, 80.0, 10.0, "plane", |x, y| 3.0 + 0.2 * x - 0.1 * y).unwrap();
        for &(x, y) in &[(-50.0, 0.0), (-47.3, 3.1), (0.0, 40.0), (49.9, 79.9), (50.0, 80.0)] {
            let s = t.sample(x, y).unwrap();
            assert!((s.h - (3.0 + 0.2 * x - 0.1 * y)).abs() < 1e-11);
            assert!((s.hx - 0.2).abs() < 1e-12 && (s.hy + 0.1).abs() < 1e-12);
            assert!(s.hxx.abs() < 1e-12 && s.hxy.abs() < 1e-12 && s.hyy.abs() < 1e-12);
        }
        assert!(t.sample(50.01, 10.0).is_none());
        assert!(t.sample(f64::NAN, 10.0).is_none());
    }

    #[test]
    fn row_cubics_are_the_weighted_sums() {
        // Σ_b w_b(t) c_b against the power basis, in f64: exact up to a few roundings.
        let c = [3.25, -1.5, 7.0, 0.125];
        let m = row_cubic_of(&c);
        for k in 0..=16 {
            let t = k as f64 / 16.0;
            let (w, dw, d2w) = bspline_weights(t);
            let dot = |w: [f64; 4]| w.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>();
            let (r0, r1, r2) = row_cubic_at::<f64, true>(m, t);
            assert!((r0 - dot(w)).abs() < 1e-13 && (r1 - dot(dw)).abs() < 1e-13 && (r2 - dot(d2w)).abs() < 1e-13);
        }
    }

    #[test]
    fn the_f32_row_cubic_form_matches_the_f64_weights() {
        // Heights of ±50 ft, gradients ≲ 0.5, curvatures ≲ 0.01 per ft (10 ft spacing). The
        // f32 form rounds each cubic coefficient once (relative 6e-8) and takes ~20 f32
        // operations per value, so a few ulp (1.2e-7 each) of the height scale, and the
        // derivatives the same relative to theirs per grid step (÷ dx, ÷ dx²). Seen: 2.1e-7
        // at most; the bound is 1e-6 (~8 ulp).
        let t = Terrain::from_fn(0.0, 300.0, 0.0, 200.0, 10.0, "test", |x, y| {
            (x * 0.05).sin() * 30.0 + (y * 0.07).cos() * 20.0
        })
        .unwrap();
        let mut worst = [0f64; 6];
        for k in 0..2000 {
            // A low-discrepancy walk over the grid, cell edges included.
            let u = ((k as f64 * 0.618_033_988_7) % 1.0) * (t.nx - 1) as f64;
            let v = ((k as f64 * 0.754_877_666_2) % 1.0) * (t.ny - 1) as f64;
            let b = t.sample_grid::<f32, true>(u as f32, v as f32).unwrap();
            // The f32 point itself moved by up to 2e-7 grid steps: compare at the f32 point.
            let a32 = t.sample_grid::<f64, true>(u as f32 as f64, v as f32 as f64).unwrap();
            let d = [
                (a32.h - b.h as f64).abs() / 50.0,
                (a32.hx - b.hx as f64).abs() * t.dx / 50.0,
                (a32.hy - b.hy as f64).abs() * t.dy / 50.0,
                (a32.hxx - b.hxx as f64).abs() * t.dx * t.dx / 50.0,
                (a32.hxy - b.hxy as f64).abs() * t.dx * t.dy / 50.0,
                (a32.hyy - b.hyy as f64).abs() * t.dy * t.dy / 50.0,
            ];
            for (w, d) in worst.iter_mut().zip(d) {
                *w = w.max(d);
            }
        }
        assert!(worst.iter().all(|&w| w < 1e-6), "relative errors (h, hx, hy, hxx, hxy, hyy): {worst:?}");
    }
}
