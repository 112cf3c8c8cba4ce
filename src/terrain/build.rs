//! The grid a scenario flies over: synthetic terrain sampled on the region, or a DEM window
//! resampled into the local level frame; smoothed when the scenario asks.

use std::path::Path;

use super::{dem, Terrain};
use crate::error::{Error, Result};
use crate::geo::{Crs, LocalFrame};
use crate::scenario::{Origin, Scenario, TerrainSpec, MAX_GRID_SIDE};

/// Builds the terrain grid; every start and target must lie on it. A region whose grid
/// would pass [`MAX_GRID_SIDE`] samples a side is downsampled (coarser spacing) with a
/// warning on stderr, for every backend alike.
pub fn build(sc: &Scenario) -> Result<Terrain> {
    let (x0, x1, y0, y1) = sc.region();
    let (s, nx, ny) = grid_spacing(sc, x0, x1, y0, y1)?;
    if s > sc.spacing {
        eprintln!(
            "noe: warning: {}: the terrain region needs {}×{} samples at terrain.spacing = {}; downsampled to spacing {s:.4} ({nx}×{ny}) to stay within the {MAX_GRID_SIDE}-sample texture side",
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

/// The grid spacing for a region: the scenario's, or coarser when a side would pass
/// [`MAX_GRID_SIDE`]; refuses more than 1e8 samples before anything is allocated.
pub fn grid_spacing(sc: &Scenario, x0: f64, x1: f64, y0: f64, y1: f64) -> Result<(f64, usize, usize)> {
    let count = |s: f64| (((x1 - x0) / s).ceil() + 1.0, ((y1 - y0) / s).ceil() + 1.0);
    let mut s = sc.spacing;
    let (nx, ny) = count(s);
    if nx.max(ny) > MAX_GRID_SIDE as f64 {
        s = ((x1 - x0).max(y1 - y0) / (MAX_GRID_SIDE - 1) as f64) * (1.0 + 1e-9);
    }
    let (nx, ny) = count(s);
    if !(nx * ny <= 1e8) {
        return Err(Error::OutOfRange {
            path: sc.path.clone(),
            key: "terrain.spacing".into(),
            value: format!("{}", sc.spacing),
            expected: format!("gives {nx}×{ny} samples; increase the spacing or reduce terrain.margin"),
        });
    }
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
                    "puts the scenario's region (DEM x {a:.6}…{b:.6}, y {c:.6}…{d:.6}) outside {} (bounds W,S,E,N {:?}); move the origin or shrink terrain.margin",
                    path.display(),
                    g.bounds()
                ),
            });
        };
        frame = Some(f);
        Ok(Some(w))
    })?;
    let frame = frame.expect("the window was chosen with a frame");
    if dem.voids > 0 {
        eprintln!(
            "noe: warning: {}: {} void (NoData) samples in the {}×{} window read, filled by repeated averaging of their valid neighbours",
            path.display(),
            dem.voids,
            dem.cols,
            dem.rows
        );
    }
    let mut t = Terrain::from_fn(x0, x1, y0, y1, s, path.display().to_string(), |x, y| {
        let (p, q) = frame.to_dem(x, y);
        dem.bilinear(p, q).map_or(f64::NAN, |h| h / unit)
    })?;
    t.frame = Some(frame);
    Ok(t)
}
