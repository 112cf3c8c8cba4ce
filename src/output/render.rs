//! `noe terrain render`: a hillshade with hypsometric tint and contours, as a PNG, of a DEM
//! file or of a scenario's terrain (then with the region outlined, starts as circles and
//! targets as crosses).
//!
//! Everything is drawn in "map" coordinates X (west → east) and Y (south → north): longitude
//! and latitude or easting and northing for a DEM, the local (y east, x north) for synthetic
//! terrain.

use std::path::Path;

use resvg::tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::error::{Error, Result};
use crate::geo::Crs;
use crate::problem::{Overrides, Problem};
use crate::scenario::TerrainSpec;
use crate::terrain::dem::{self, Dem};

/// A height field over a map rectangle.
pub struct Field<'a> {
    /// West, south, east, north.
    pub bounds: [f64; 4],
    /// Metres per map unit along X and along Y (for the hillshade and the aspect ratio).
    pub metres: (f64, f64),
    /// Height in metres at (X, Y), `None` off the data.
    pub height: &'a (dyn Fn(f64, f64) -> Option<f64> + Sync),
    /// Whether heights at or below 0 are the sea (real DEMs store it as 0), drawn as water.
    pub sea: bool,
}

/// What is drawn over the relief, in map coordinates.
#[derive(Default)]
pub struct Overlay {
    pub outline: Vec<[f64; 2]>,
    pub starts: Vec<[f64; 2]>,
    pub targets: Vec<[f64; 2]>,
}

/// What `render` drew, for the command's report.
#[derive(Debug, serde::Serialize)]
pub struct Rendered {
    pub width: u32,
    pub height: u32,
    pub contour_interval_m: f64,
    pub min_m: f64,
    pub max_m: f64,
}

/// A "nice" contour interval (1, 2, 2.5 or 5 × 10ⁿ) giving about 12 levels over the range.
fn interval(range: f64) -> f64 {
    nice(range / 12.0)
}

/// The "nice" step (1, 2, 2.5 or 5 × 10ⁿ) at or above `raw`: contour intervals, axis ticks,
/// scale bars.
pub fn nice(raw: f64) -> f64 {
    let raw = raw.max(1e-3);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0].into_iter().map(|m| m * p).find(|&v| v >= raw).unwrap_or(10.0 * p)
}

/// A relief image: RGBA pixels (row 0 north), the contour interval and the height range.
pub struct Relief {
    pub width: usize,
    pub height: usize,
    pub rgba: Vec<u8>,
    pub contour_interval_m: f64,
    pub min_m: f64,
    pub max_m: f64,
}

impl Relief {
    /// The image as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>> {
        let mut pix = Pixmap::new(self.width as u32, self.height as u32)
            .ok_or_else(|| Error::Terrain("render: empty image".into()))?;
        pix.data_mut().copy_from_slice(&self.rgba);
        pix.encode_png().map_err(|e| Error::Terrain(format!("render: {e}")))
    }
}

/// The pixel size that gives `longest` pixels on the longer side of the field.
fn image_size(field: &Field, longest: u32) -> Result<(usize, usize)> {
    let [w0, s0, e0, n0] = field.bounds;
    let (span_x, span_y) = ((e0 - w0) * field.metres.0, (n0 - s0) * field.metres.1);
    if !(span_x > 0.0 && span_y > 0.0) {
        return Err(Error::Terrain("render: the region is empty".into()));
    }
    let longest = longest.clamp(64, 8192) as f64;
    let (w, h) = if span_x >= span_y {
        (longest, (longest * span_y / span_x).round().max(16.0))
    } else {
        ((longest * span_x / span_y).round().max(16.0), longest)
    };
    Ok((w as usize, h as usize))
}

/// The relief of a field at w × h pixels: ESRI's hillshade (light from 315° at 45°) over a
/// hypsometric tint, water at sea level, contours (every fifth darker). One relief serves
/// `noe terrain render` and the plan's plot.
pub fn relief(field: &Field, w: usize, h: usize) -> Result<Relief> {
    let [w0, s0, e0, n0] = field.bounds;
    let (span_x, span_y) = ((e0 - w0) * field.metres.0, (n0 - s0) * field.metres.1);
    let to_map = |i: usize, j: usize| {
        (w0 + (i as f64 + 0.5) / w as f64 * (e0 - w0), n0 - (j as f64 + 0.5) / h as f64 * (n0 - s0))
    };
    use rayon::prelude::*;
    // Rows in parallel: a plan renders its plot and each vehicle's map side by side, and
    // the rows balance those uneven jobs over the threads.
    let heights: Vec<Option<f64>> = (0..w * h)
        .into_par_iter()
        .map(|k| {
            let (x, y) = to_map(k % w, k / w);
            (field.height)(x, y)
        })
        .collect();
    let (lo, hi) = heights.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return Err(Error::Terrain("render: no terrain data inside the region".into()));
    }
    let ci = interval(hi - lo);
    let (px_x, px_y) = (span_x / w as f64, span_y / h as f64);
    let at = |i: usize, j: usize| heights[j.min(h - 1) * w + i.min(w - 1)];
    let mut data = vec![0u8; 4 * w * h];
    data.par_chunks_mut(4 * w).enumerate().for_each(|(j, row)| {
        for i in 0..w {
            let k = j * w + i;
            let rgb = match heights[k] {
                None => [235.0, 235.0, 235.0],
                Some(z) => {
                    // Central differences (metres per metre) and ESRI's hillshade: light
                    // from azimuth 315° (north-west), 45° up; dz/dy positive to the south.
                    let get = |a: usize, b: usize| at(a, b).unwrap_or(z);
                    let dzdx = (get(i + 1, j) - get(i.saturating_sub(1), j)) / (2.0 * px_x);
                    let dzdy = (get(i, j + 1) - get(i, j.saturating_sub(1))) / (2.0 * px_y);
                    // cos z cos s + sin z sin s cos(az - aspect) with tan s = |grad|, aspect =
                    // atan2(dzdy, -dzdx), written without the angles.
                    let (az_math, zenith) = (135f64.to_radians(), 45f64.to_radians());
                    let towards_light = -dzdx * az_math.cos() + dzdy * az_math.sin();
                    let shade = ((zenith.cos() + zenith.sin() * towards_light)
                        / (1.0 + dzdx * dzdx + dzdy * dzdy).sqrt())
                    .clamp(0.0, 1.0);
                    // Hypsometric tint: green lowlands, tan, brown, pale summits.
                    let t = if hi > lo { (z - lo) / (hi - lo) } else { 0.5 };
                    let stops = [
                        (0.0, [110.0, 160.0, 100.0]),
                        (0.4, [200.0, 190.0, 130.0]),
                        (0.75, [160.0, 120.0, 80.0]),
                        (1.0, [245.0, 240.0, 235.0]),
                    ];
                    let mut c = stops[0].1;
                    for p in stops.windows(2) {
                        if t >= p[0].0 && t <= p[1].0 {
                            let f = (t - p[0].0) / (p[1].0 - p[0].0);
                            c = [0, 1, 2].map(|q| p[0].1[q] + f * (p[1].1[q] - p[0].1[q]));
                        }
                    }
                    // Sea level and below (DEMs store the sea as 0) as water.
                    if field.sea && z <= 0.0 && lo <= 0.0 {
                        c = [150.0, 185.0, 215.0];
                    }
                    let s = 0.35 + 0.65 * shade;
                    let mut rgb = c.map(|v| v * s);
                    // Contours: where the level index changes to the right or below; every
                    // fifth level darker (index contours).
                    let level = |v: f64| (v / ci).floor();
                    for (a, b) in [(i + 1, j), (i, j + 1)] {
                        if a < w && b < h {
                            if let Some(z2) = at(a, b) {
                                let (l1, l2) = (level(z), level(z2));
                                if l1 != l2 {
                                    let index = (l1.max(l2) as i64).rem_euclid(5) == 0;
                                    let dark = if index { 0.35 } else { 0.65 };
                                    rgb = rgb.map(|v| v * dark);
                                }
                            }
                        }
                    }
                    rgb
                }
            };
            row[4 * i..4 * i + 4].copy_from_slice(&[rgb[0] as u8, rgb[1] as u8, rgb[2] as u8, 255]);
        }
    });
    Ok(Relief { width: w, height: h, rgba: data, contour_interval_m: ci, min_m: lo, max_m: hi })
}

/// Renders the field with `longest` pixels on its longer side.
pub fn render(out: &Path, field: &Field, overlay: &Overlay, longest: u32) -> Result<Rendered> {
    let [w0, s0, e0, n0] = field.bounds;
    let (w, h) = image_size(field, longest)?;
    let r = relief(field, w, h)?;
    let (ci, lo, hi) = (r.contour_interval_m, r.min_m, r.max_m);
    let mut pix = Pixmap::new(w as u32, h as u32).ok_or_else(|| Error::Terrain("render: empty image".into()))?;
    pix.data_mut().copy_from_slice(&r.rgba);
    let px = |p: [f64; 2]| -> (f32, f32) {
        (((p[0] - w0) / (e0 - w0) * w as f64) as f32, ((n0 - p[1]) / (n0 - s0) * h as f64) as f32)
    };
    let mut paint = Paint::default();
    paint.anti_alias = true;
    let stroke = Stroke { width: 2.0, ..Stroke::default() };
    if overlay.outline.len() >= 2 {
        let mut pb = PathBuilder::new();
        for (k, &p) in overlay.outline.iter().enumerate() {
            let (x, y) = px(p);
            if k == 0 {
                pb.move_to(x, y);
            } else {
                pb.line_to(x, y);
            }
        }
        pb.close();
        if let Some(path) = pb.finish() {
            paint.set_color(Color::from_rgba8(20, 20, 20, 230));
            let dashed = Stroke {
                width: 1.5,
                dash: resvg::tiny_skia::StrokeDash::new(vec![8.0, 5.0], 0.0),
                ..Stroke::default()
            };
            pix.stroke_path(&path, &paint, &dashed, Transform::identity(), None);
        }
    }
    paint.set_color(Color::from_rgba8(220, 20, 20, 255));
    for &p in &overlay.starts {
        let (x, y) = px(p);
        if let Some(c) = PathBuilder::from_circle(x, y, 7.0) {
            pix.stroke_path(&c, &paint, &stroke, Transform::identity(), None);
        }
    }
    for &p in &overlay.targets {
        let (x, y) = px(p);
        let mut pb = PathBuilder::new();
        pb.move_to(x - 6.0, y - 6.0);
        pb.line_to(x + 6.0, y + 6.0);
        pb.move_to(x + 6.0, y - 6.0);
        pb.line_to(x - 6.0, y + 6.0);
        if let Some(path) = pb.finish() {
            pix.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
        }
    }
    let png = pix.encode_png().map_err(|e| Error::Terrain(format!("render: {e}")))?;
    crate::files::write_atomic(out, &png)?;
    Ok(Rendered { width: w as u32, height: h as u32, contour_interval_m: ci, min_m: lo, max_m: hi })
}

/// Metres per map unit of a DEM's coordinates around latitude `lat`.
fn dem_metres(crs: &Crs, lat: f64) -> (f64, f64) {
    match crs {
        Crs::Geographic => {
            let (m, n) = crate::geo::radii(lat);
            (n * lat.to_radians().cos() * std::f64::consts::PI / 180.0, m * std::f64::consts::PI / 180.0)
        }
        _ => (1.0, 1.0),
    }
}

/// Renders a whole DEM file.
pub fn render_file(file: &Path, out: &Path, longest: u32) -> Result<Rendered> {
    let d = dem::read(file)?;
    let b = d.bounds();
    let metres = dem_metres(&d.crs, 0.5 * (b[1] + b[3]));
    let f = |x: f64, y: f64| d.bilinear(x, y);
    render(out, &Field { bounds: b, metres, height: &f, sea: true }, &Overlay::default(), longest)
}

/// Renders a scenario: a DEM-backed scenario shows the DEM around its region (the region's
/// size again on each side, within the file); synthetic terrain shows its grid.
pub fn render_scenario(scenario: &Path, out: &Path, longest: u32) -> Result<Rendered> {
    let pb = Problem::load(scenario, Overrides::default())?;
    let sc = &pb.scenario;
    let t = &pb.terrain;
    let (x0, x1, y0, y1) = (t.x0, t.x_max(), t.y0, t.y_max());
    let local_outline = [[x0, y0], [x0, y1], [x1, y1], [x1, y0]];
    match (&sc.terrain_spec, &t.frame) {
        (TerrainSpec::File { path, .. }, Some(frame)) => {
            let to = |p: [f64; 2]| {
                let (a, b) = frame.to_dem(p[0], p[1]);
                [a, b]
            };
            let outline: Vec<[f64; 2]> = local_outline.iter().map(|&p| to(p)).collect();
            let (mut w, mut s, mut e, mut n) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for p in &outline {
                (w, s, e, n) = (w.min(p[0]), s.min(p[1]), e.max(p[0]), n.max(p[1]));
            }
            let (cw, ch) = (e - w, n - s);
            let mut view = [w - cw, s - ch, e + cw, n + ch];
            let d: Dem = dem::read_window(path, |g| {
                let gb = g.bounds();
                view = [view[0].max(gb[0]), view[1].max(gb[1]), view[2].min(gb[2]), view[3].min(gb[3])];
                Ok(g.window_for(view[0], view[2], view[1], view[3], 1))
            })?;
            let metres = dem_metres(&d.crs, 0.5 * (view[1] + view[3]));
            let f = |x: f64, y: f64| d.bilinear(x, y);
            let overlay = Overlay {
                outline,
                starts: sc.vehicles.iter().map(|v| to(v.start)).collect(),
                targets: sc.vehicles.iter().map(|v| to(v.target)).collect(),
            };
            render(out, &Field { bounds: view, metres, height: &f, sea: true }, &overlay, longest)
        }
        _ => {
            // Map X = east y, Y = north x; heights to metres.
            let unit = sc.unit_m();
            let f = |e: f64, n: f64| t.height(n, e).map(|h| h * unit);
            let sw = |p: [f64; 2]| [p[1], p[0]];
            let overlay = Overlay {
                outline: local_outline.iter().map(|&p| sw(p)).collect(),
                starts: sc.vehicles.iter().map(|v| sw(v.start)).collect(),
                targets: sc.vehicles.iter().map(|v| sw(v.target)).collect(),
            };
            render(
                out,
                &Field { bounds: [y0, x0, y1, x1], metres: (unit, unit), height: &f, sea: false },
                &overlay,
                longest,
            )
        }
    }
}
