//! Terrain: a regular height grid in the local level frame (x north, y east), its
//! interpolant ([`bspline`]), the DEM readers ([`dem`]) and the grid a scenario builds
//! ([`build`]).
//!
//! A plan builds its terrain once and shares it (`Arc`): the coordinated pair, the alone
//! paths, the coarse GA steps and every continuation step fly the same grid, and the GPU
//! recognises it by [`Terrain::id`].

pub mod bspline;
pub mod build;
pub mod dem;

use std::sync::atomic::{AtomicU64, Ordering};

pub use bspline::{ltp_roots, tangent_basis, TerrainSample};
use bspline::{prefilter_line, row_cubic_of, sample_lanes, Grid};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::real::Real;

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
    /// Unique to this grid among the grids built by the process (a smoothed copy is a new
    /// grid): the GPU keeps the texture of the terrain it last saw by this number.
    pub id: u64,
}

/// The next [`Terrain::id`].
fn next_id() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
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
        // Coefficients below 1e-12 of the largest height are flushed to zero in f32: over flat
        // ground such as the sea the prefilter leaves geometric tails (~1e-30 … 1e-40) whose
        // products are subnormal, and x86 takes ~100× longer on every operation with a
        // subnormal operand (dted-islands: 1.8 M against 26 M candidate-steps/s); GPUs flush
        // them anyway. Each is 1e-5 of f32's resolution of that height.
        let tiny = 1e-12 * heights.iter().fold(1.0f64, |a, h| a.max(h.abs()));
        let row_cubics_f32 = row_cubics(&coeffs, nx, ny, |m| if m.abs() < tiny { 0.0 } else { m as f32 });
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
            id: next_id(),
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
        let (nx, ny) = (self.nx, self.ny);
        // Along y (contiguous), then along x (whole rows at a time, so the inner loops run
        // over contiguous memory): each sample's sum is made in the same tap order as a
        // direct loop, so the result is the same to the bit; rows in parallel.
        let (wy, wx) = (gaussian_taps(sigma, self.dy), gaussian_taps(sigma, self.dx));
        let (sum_y, sum_x) = (tap_sums(ny, &wy), tap_sums(nx, &wx));
        let mut h = vec![0.0; nx * ny];
        h.par_chunks_mut(ny).zip(self.heights.par_chunks(ny)).for_each(|(out, line)| {
            for (t, &w) in wy.iter().enumerate() {
                let (lo, hi, j) = tap_range(t, wy.len(), ny);
                for i in lo..hi {
                    out[i] += w * line[i.wrapping_add_signed(j)];
                }
            }
            out.iter_mut().zip(&sum_y).for_each(|(o, s)| *o /= s);
        });
        let mut out = vec![0.0; nx * ny];
        out.par_chunks_mut(ny).enumerate().for_each(|(ix, row)| {
            for (t, &w) in wx.iter().enumerate() {
                let (lo, hi, j) = tap_range(t, wx.len(), nx);
                if (lo..hi).contains(&ix) {
                    let k = ix.wrapping_add_signed(j);
                    row.iter_mut().zip(&h[k * ny..(k + 1) * ny]).for_each(|(o, &v)| *o += w * v);
                }
            }
            row.iter_mut().for_each(|o| *o /= sum_x[ix]);
        });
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

    /// The row cubics in f64, in `row_cubics_f32`'s layout (the f64 GPU kernels' form; made
    /// on demand, 32 bytes per grid sample).
    pub fn row_cubics_f64(&self) -> Vec<f64> {
        row_cubics(&self.coeffs_f64, self.nx, self.ny, |m| m)
    }

    /// The coefficients in the form precision T samples: row cubics for f32, the padded
    /// B-spline coefficients for f64 (`Real::ROW_CUBICS`).
    pub fn coeffs<T: Real>(&self) -> &[T] {
        let form: &dyn std::any::Any = if T::ROW_CUBICS { &self.row_cubics_f32 } else { &self.coeffs_f64 };
        form.downcast_ref::<Vec<T>>().map(Vec::as_slice).expect("f32 samples row cubics, f64 the coefficients")
    }

    /// What the samplers read, in precision T.
    pub fn grid<T: Real>(&self) -> Grid<'_, T> {
        Grid {
            nx: self.nx,
            ny: self.ny,
            inv_dx: T::c(1.0 / self.dx),
            inv_dy: T::c(1.0 / self.dy),
            coeffs: self.coeffs(),
        }
    }

    /// Evaluates the interpolant at grid coordinates (u, v); `None` outside the grid.
    /// With `HESS = false` the second derivatives are left zero (cheaper).
    pub fn sample_grid<T: Real, const HESS: bool>(&self, u: T, v: T) -> Option<TerrainSample<T>> {
        let umax = T::c((self.nx - 1) as f64);
        let vmax = T::c((self.ny - 1) as f64);
        // Written so that NaN also fails.
        if !(u >= T::zero() && u <= umax && v >= T::zero() && v <= vmax) {
            return None;
        }
        Some(sample_lanes::<T, 1, HESS>(&self.grid(), &[u], &[v]).at(0))
    }

    /// Evaluates the interpolant (with Hessian) at a local point in f64.
    pub fn sample(&self, x: f64, y: f64) -> Option<TerrainSample<f64>> {
        let (u, v) = self.grid_coords(x, y);
        self.sample_grid::<f64, true>(u, v)
    }

    /// Height at a local point, `None` off the grid.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        let (u, v) = self.grid_coords(x, y);
        self.sample_grid::<f64, false>(u, v).map(|s| s.h)
    }

    /// Smallest and largest sample.
    pub fn min_max(&self) -> (f64, f64) {
        self.heights.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)))
    }
}

/// The weights of a Gaussian of σ = `sigma` sampled every `d`, truncated at 3σ (taps −r..=r).
fn gaussian_taps(sigma: f64, d: f64) -> Vec<f64> {
    let r = (3.0 * sigma / d).ceil() as isize;
    (-r..=r).map(|k| (-0.5 * (k as f64 * d / sigma).powi(2)).exp()).collect()
}

/// For each of `n` samples, the sum of the weights of its taps inside `0..n`, added in tap
/// order (the edges are renormalised by it).
fn tap_sums(n: usize, w: &[f64]) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let mut sum = 0.0;
            for (t, wk) in w.iter().enumerate() {
                let (lo, hi, _) = tap_range(t, w.len(), n);
                if (lo..hi).contains(&i) {
                    sum += wk;
                }
            }
            sum
        })
        .collect()
}

/// Tap `t` of `taps` (offset j = t − r): the samples `lo..hi` of `0..n` whose sample i + j
/// lies inside `0..n`, and j.
fn tap_range(t: usize, taps: usize, n: usize) -> (usize, usize, isize) {
    let j = t as isize - (taps / 2) as isize;
    let lo = (-j).clamp(0, n as isize) as usize;
    let hi = (n as isize - j).clamp(0, n as isize) as usize;
    (lo, hi.max(lo), j)
}

/// The cubic in tv of each padded row on each cell (4 values per (row, cell), row-major, ny −
/// 1 cells a row) from the padded B-spline coefficients (nx + 2 rows of ny + 2), each value
/// converted by `to` (no f64 copy on the way to the f32 form).
fn row_cubics<T>(coeffs: &[f64], nx: usize, ny: usize, to: impl Fn(f64) -> T) -> Vec<T> {
    let (px, py) = (nx + 2, ny + 2);
    let mut out = Vec::with_capacity(px * (ny - 1) * 4);
    for kx in 0..px {
        for iy in 0..ny - 1 {
            out.extend(row_cubic_of(&coeffs[kx * py + iy..kx * py + iy + 4]).map(&to));
        }
    }
    out
}
