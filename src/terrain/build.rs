//! The grid a scenario flies over: synthetic terrain sampled on the region, or a DEM window
//! resampled into the local level frame; smoothed when the scenario asks.

use std::path::Path;

use super::{dem, Terrain};
use crate::error::{Error, Result};
use crate::geo::{Crs, LocalFrame};
use crate::scenario::{Origin, Scenario, TerrainSpec, MAX_GRID_SIDE};

/// Builds the terrain grid; every start and target must lie on it. A region whose grid
/// would pass the limits ([`grid_spacing`]) is downsampled (coarser spacing) with a warning on
/// stderr, for every backend alike.
pub fn build(sc: &Scenario) -> Result<Terrain> {
    let (x0, x1, y0, y1) = sc.region();
    let (s, nx, ny) = grid_spacing(sc, x0, x1, y0, y1)?;
    if s > sc.spacing {
        eprintln!(
            "noe: warning: {}: the terrain region needs {}×{} samples at terrain.spacing = {}; downsampled to spacing {s:.4} ({nx}×{ny}) to stay within {MAX_GRID_SIDE} samples a side (the GPU texture's) and {MAX_GRID_SAMPLES} in all",
            sc.path.display(),
            ((x1 - x0) / sc.spacing).ceil() + 1.0,
            ((y1 - y0) / sc.spacing).ceil() + 1.0,
            sc.spacing
        );
    }
    let mut terrain = match &sc.terrain_spec {
        TerrainSpec::Flat => Terrain::from_fn(x0, x1, y0, y1, s, "flat", |_, _| 0.0)?,
        TerrainSpec::Plane { h0, gx, gy } => {
            let (h0, gx, gy) = (*h0, *gx, *gy);
            Terrain::from_fn(x0, x1, y0, y1, s, "plane", move |x, y| h0 + gx * x + gy * y)?
        }
        TerrainSpec::File { path, origin, crs } => resample_dem(sc, path, *origin, crs.as_ref(), (x0, x1, y0, y1), s)?,
        TerrainSpec::Hills(hills) => Terrain::from_fn(x0, x1, y0, y1, s, "hills", |x, y| {
            hills
                .iter()
                .map(|h| {
                    let (u, v) = ((x - h.x) / h.sigma_x, (y - h.y) / h.sigma_y);
                    h.height * (-0.5 * (u * u + v * v)).exp()
                })
                .sum()
        })?,
    };
    if sc.smoothing > 0.0 {
        terrain = terrain.smoothed(sc.smoothing)?;
    }
    for (i, v) in sc.vehicles.iter().enumerate() {
        for (what, p) in [("start", v.start), ("target", v.target)] {
            if !terrain.contains(p[0], p[1]) {
                return Err(Error::OutOfRange {
                    path: sc.path.clone(),
                    key: format!("vehicles[{i}].{what}"),
                    value: format!("({}, {})", p[0], p[1]),
                    expected: format!(
                        "lies outside the terrain x ∈ [{}, {}], y ∈ [{}, {}]",
                        terrain.x0,
                        terrain.x_max(),
                        terrain.y0,
                        terrain.y_max()
                    ),
                });
            }
        }
    }
    Ok(terrain)
}

/// Most samples a terrain grid may hold: about 64 bytes each at their peak (heights,
/// coefficients, row cubics, the build's temporaries), so 1 GB.
pub const MAX_GRID_SAMPLES: usize = 16 << 20;
/// How much coarser than `terrain.spacing` a grid may be made to fit the limits; past that
/// the request is refused (a typo in the spacing or the margin, most likely).
pub const MAX_COARSENING: f64 = 4.0;

/// The grid spacing for a region: the scenario's, or coarser when the grid would pass
/// [`MAX_GRID_SIDE`] samples a side or [`MAX_GRID_SAMPLES`] in all — decided from the numbers
/// before anything is allocated, and refused with them when the grid would have to be more
/// than [`MAX_COARSENING`] times coarser than asked.
pub fn grid_spacing(sc: &Scenario, x0: f64, x1: f64, y0: f64, y1: f64) -> Result<(f64, usize, usize)> {
    let count = |s: f64| (((x1 - x0) / s).ceil() + 1.0, ((y1 - y0) / s).ceil() + 1.0);
    let (w, h) = (x1 - x0, y1 - y0);
    let fits = |s: f64| {
        let (nx, ny) = count(s);
        nx.max(ny) <= MAX_GRID_SIDE as f64 && nx * ny <= MAX_GRID_SAMPLES as f64
    };
    let mut s = sc.spacing;
    if !fits(s) {
        let side = w.max(h) / (MAX_GRID_SIDE - 1) as f64;
        let area = ((w + sc.spacing) * (h + sc.spacing) / MAX_GRID_SAMPLES as f64).sqrt();
        s = side.max(area) * (1.0 + 1e-9);
        while !fits(s) {
            s *= 1.01;
        }
    }
    if !(s <= MAX_COARSENING * sc.spacing) || !s.is_finite() {
        let (nx, ny) = count(sc.spacing);
        let u = &sc.units;
        return Err(Error::OutOfRange {
            path: sc.path.clone(),
            key: "terrain.spacing".into(),
            value: format!("{}", sc.spacing),
            expected: format!(
                "the region (the starts and targets ± terrain.margin = {}) is {w:.0} × {h:.0} {u} and needs {nx:.0}×{ny:.0} samples at this spacing, more than the {MAX_GRID_SAMPLES} (and {MAX_GRID_SIDE} a side) a grid may hold; set terrain.spacing ≥ {:.3} {u}, or reduce terrain.margin",
                sc.margin,
                s / MAX_COARSENING
            ),
        });
    }
    let (nx, ny) = count(s);
    Ok((s, nx as usize, ny as usize))
}

/// Resamples a DEM (bilinear) into the local level frame over the region: only the
/// window the region touches is decoded; heights become the scenario's unit.
fn resample_dem(
    sc: &Scenario,
    path: &Path,
    origin: Origin,
    crs: Option<&Crs>,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    s: f64,
) -> Result<Terrain> {
    let unit = sc.unit_m();
    let mut frame: Option<LocalFrame> = None;
    let dem = dem::read_window(path, |g| {
        let crs = crs.cloned().unwrap_or_else(|| g.crs.clone());
        let f = match origin {
            Origin::Geographic([lat, lon]) => LocalFrame::at_geographic(crs.clone(), unit, lat, lon),
            Origin::Projected([e, n]) => LocalFrame::at_projected(crs.clone(), unit, e, n),
        };
        let Some(f) = f else {
            let fix = match origin {
                Origin::Geographic(_) => format!(
                    "terrain.origin = [lat, lon] needs a DEM in EPSG:4326 or UTM, and {} is {}: give terrain.origin_projected = [easting, northing] in its coordinates, or terrain.crs when the file has none",
                    path.display(),
                    crs.describe()
                ),
                Origin::Projected(_) => format!(
                    "terrain.origin_projected needs a projected DEM, and {} is {}: give terrain.origin = [lat, lon]",
                    path.display(),
                    crs.describe()
                ),
            };
            return Err(Error::Scenario { path: sc.path.clone(), message: fix });
        };
        // Each start and target on the DEM first: a point off it is that vehicle's error.
        let [bw, bs, be, bn] = g.bounds();
        for (i, v) in sc.vehicles.iter().enumerate() {
            for (what, p) in [("start", v.start), ("target", v.target)] {
                let (a, b) = f.to_dem(p[0], p[1]);
                if !(a >= bw && a <= be && b >= bs && b <= bn) {
                    return Err(Error::OutOfRange {
                        path: sc.path.clone(),
                        key: format!("vehicles[{i}].{what}"),
                        value: format!("[{}, {}]", p[0], p[1]),
                        expected: format!(
                            "lies off {} (it falls at DEM x {a:.6}, y {b:.6}; the DEM spans W,S,E,N {:?}); move it, or the terrain origin",
                            path.display(),
                            g.bounds()
                        ),
                    });
                }
            }
        }
        // The DEM's pixel in the scenario's unit, near the region's middle: a spacing far
        // below it adds samples, not detail.
        let (xc, yc) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (p0, q0) = f.to_dem(xc, yc);
        let (p1, q1) = f.to_dem(xc + 1.0, yc + 1.0);
        let pixel = (g.dy / (q1 - q0).abs()).min(g.dx / (p1 - p0).abs());
        if pixel.is_finite() && sc.spacing < pixel / 8.0 {
            return Err(Error::OutOfRange {
                path: sc.path.clone(),
                key: "terrain.spacing".into(),
                value: format!("{}", sc.spacing),
                expected: format!(
                    "is 1/{:.0} of the DEM's pixel ({pixel:.2} {} here): the resampled grid would hold no more detail than the DEM; set terrain.spacing ≥ {:.2}",
                    pixel / sc.spacing,
                    sc.units,
                    pixel / 8.0
                ),
            });
        }
        // The region's outline in DEM coordinates (its edges, sampled: a projection
        // bends them) gives the window, padded by two samples for the bilinear taps.
        let (mut a, mut b, mut c, mut d) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..=64 {
            let u = k as f64 / 64.0;
            for (x, y) in
                [(x0 + u * (x1 - x0), y0), (x0 + u * (x1 - x0), y1), (x0, y0 + u * (y1 - y0)), (x1, y0 + u * (y1 - y0))]
            {
                let (p, q) = f.to_dem(x, y);
                (a, b, c, d) = (a.min(p), b.max(p), c.min(q), d.max(q));
            }
        }
        let Some(w) = g.window_for(a, b, c, d, 2) else {
            return Err(Error::OutOfRange {
                path: sc.path.clone(),
                key: match origin {
                    Origin::Geographic(_) => "terrain.origin".into(),
                    Origin::Projected(_) => "terrain.origin_projected".into(),
                },
                value: match origin {
                    Origin::Geographic([a, b]) | Origin::Projected([a, b]) => format!("[{a}, {b}]"),
                },
                expected: format!(
                    "puts the scenario's region (DEM x {a:.6}…{b:.6}, y {c:.6}…{d:.6}: the starts and targets ± terrain.margin = {}) partly off {} (bounds W,S,E,N {:?}); shrink terrain.margin or move the origin",
                    sc.margin,
                    path.display(),
                    g.bounds()
                ),
            });
        };
        frame = Some(f);
        Ok(Some(w))
    })?;
    let frame = frame.expect("the window was chosen with a frame");
    if let Some(w) = dem.void_warning(path) {
        eprintln!("{w}");
    }
    let mut t = Terrain::from_fn(x0, x1, y0, y1, s, path.display().to_string(), |x, y| {
        let (p, q) = frame.to_dem(x, y);
        dem.bilinear(p, q).map_or(f64::NAN, |h| h / unit)
    })?;
    t.frame = Some(frame);
    Ok(t)
}
