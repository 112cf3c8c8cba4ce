//! Outputs of `noe plan`: result.json for machines, trajectories.csv and .geojson for tools
//! (QGIS), plot.svg for people (in the look of the paper's Figures 2–5).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::kernel::{initial_state, integrate, Dynamics, Trace, TracePoint};
use crate::problem::{Params, Problem};

/// A sampled path: (vehicle, points), coordinated or alone.
pub struct Path2 {
    pub vehicle: usize,
    pub alone: bool,
    pub arrival: f64,
    pub points: Vec<TracePoint>,
}

/// Samples a candidate's trajectory in f64 (every `every` steps, and every arrival).
pub fn trace(pb: &Problem, p: &Params, every: u64) -> Vec<TracePoint> {
    let mut tr = Trace::new(every);
    integrate(&Dynamics::<f64>::of(pb), initial_state::<f64>(&pb.geom, p, pb.form), &pb.settings, &mut tr);
    tr.points
}

fn write(path: &Path, text: &str) -> Result<()> {
    // Write beside, then rename: a reader never sees half a file, and a failure leaves the
    // old file as it was.
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|source| Error::Io { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}

pub fn write_csv(path: &Path, points: &[TracePoint]) -> Result<()> {
    let mut s = String::from("t,vehicle,x,y,h,psi\n");
    for q in points {
        let _ = writeln!(s, "{:.6},{},{:.6},{:.6},{:.6},{:.8}", q.t, q.vehicle + 1, q.x, q.y, q.h, q.psi);
    }
    write(path, &s)
}

/// GeoJSON, one LineString per path with its properties. On georeferenced terrain the
/// coordinates are [lon, lat, h in metres] (RFC 7946), or [easting, northing, h in metres]
/// with a `crs` member naming the CRS when the DEM's projection cannot be inverted; on
/// synthetic terrain they are the local frame's [east y, north x, h] in the scenario's unit.
pub fn write_geojson(path: &Path, pb: &Problem, paths: &[Path2]) -> Result<()> {
    let frame = pb.terrain.frame.as_ref();
    let unit = pb.scenario.unit_m();
    let coords = |q: &TracePoint| -> [f64; 3] {
        match frame {
            Some(f) => {
                let [a, b] = f.to_output(q.x, q.y);
                [a, b, q.h * unit]
            }
            None => [q.y, q.x, q.h],
        }
    };
    let feats: Vec<serde_json::Value> = paths
        .iter()
        .map(|p| {
            serde_json::json!({
                "type": "Feature",
                "properties": {
                    "vehicle": p.vehicle + 1,
                    "kind": if p.alone { "alone" } else { "coordinated" },
                    "arrival_s": p.arrival,
                    "units": if frame.is_some() { "m" } else { pb.scenario.units.as_str() },
                },
                "geometry": {
                    "type": "LineString",
                    "coordinates": p.points.iter().map(coords).collect::<Vec<_>>(),
                },
            })
        })
        .collect();
    let mut doc = serde_json::json!({
        "type": "FeatureCollection",
        "name": pb.scenario.name,
        "features": feats,
    });
    match frame {
        Some(f) => {
            let crs = f.output_crs();
            doc["coordinate_system"] = serde_json::json!(crs.describe());
            if crs != crate::geo::Crs::Geographic {
                if let Some(urn) = crs.urn() {
                    doc["crs"] = serde_json::json!({"type": "name", "properties": {"name": urn}});
                }
            }
        }
        None => {
            doc["coordinate_system"] = serde_json::json!(format!(
                "local level frame of the scenario (synthetic terrain): [east y, north x, height] in {}",
                pb.scenario.units
            ));
        }
    }
    write(path, &serde_json::to_string_pretty(&doc).unwrap())
}

/// An SVG plot: terrain shading with contours, coordinated paths dashed, alone paths solid,
/// starts as circles, targets as crosses, a legend with arrival times and separation.
pub fn write_svg(path: &Path, pb: &Problem, paths: &[Path2], legend: &[String]) -> Result<()> {
    // Plot region: the paths and the points, with a margin; east (y) to the right, north
    // (x) up, as a map.
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut grow = |x: f64, y: f64| {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    };
    for v in &pb.scenario.vehicles {
        grow(v.start[0], v.start[1]);
        grow(v.target[0], v.target[1]);
    }
    for p in paths {
        for q in &p.points {
            grow(q.x, q.y);
        }
    }
    let pad = 0.08 * (x1 - x0).max(y1 - y0).max(1.0);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let (w, h) = (760.0, 760.0 * (x1 - x0) / (y1 - y0));
    let (ml, mt, mb, mr) = (70.0, 20.0, 50.0, 320.0);
    let sx = |y: f64| ml + (y - y0) / (y1 - y0) * w;
    let sy = |x: f64| mt + (x1 - x) / (x1 - x0) * h;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
        w + ml + mr,
        h + mt + mb
    );
    // Shaded relief: a grid of cells coloured by height, lit from the north-west.
    let t = &pb.terrain;
    let (hmin, hmax) = t.min_max();
    let cells = 60;
    for a in 0..cells {
        for b in 0..cells {
            let x = x1 - (a as f64 + 0.5) / cells as f64 * (x1 - x0);
            let y = y0 + (b as f64 + 0.5) / cells as f64 * (y1 - y0);
            let (v, shade) = match t.sample(x, y) {
                Some(q) => {
                    let v = if hmax > hmin { (q.h - hmin) / (hmax - hmin) } else { 0.0 };
                    // Lambert shading with light from the north-west, 45° up.
                    let n = [-q.hy, -q.hx, 1.0];
                    let l = [-0.5, 0.5, 0.7071];
                    let d = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / (n[0] * n[0] + n[1] * n[1] + 1.0).sqrt();
                    (v, d.clamp(0.3, 1.0))
                }
                None => (0.0, 0.9),
            };
            let (r, g, bl) =
                ((150.0 + 90.0 * v) * shade, (190.0 + 40.0 * v) * shade, (150.0 + 60.0 * (1.0 - v)) * shade);
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.2}" height="{:.2}" fill="rgb({:.0},{:.0},{:.0})" shape-rendering="crispEdges"/>"#,
                ml + b as f64 * w / cells as f64,
                mt + a as f64 * h / cells as f64,
                w / cells as f64 + 0.5,
                h / cells as f64 + 0.5,
                r,
                g,
                bl
            );
        }
    }
    // Contours: marching squares on the same cells.
    if hmax > hmin {
        let levels = 8;
        for k in 1..levels {
            let lv = hmin + (hmax - hmin) * k as f64 / levels as f64;
            let hv = |a: usize, b: usize| {
                let x = x1 - a as f64 / cells as f64 * (x1 - x0);
                let y = y0 + b as f64 / cells as f64 * (y1 - y0);
                t.height(x, y).unwrap_or(hmin)
            };
            for a in 0..cells {
                for b in 0..cells {
                    let c = [hv(a, b), hv(a, b + 1), hv(a + 1, b + 1), hv(a + 1, b)];
                    let pts = [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)];
                    let mut cross = Vec::new();
                    for e in 0..4 {
                        let (p, q) = (c[e], c[(e + 1) % 4]);
                        if (p - lv) * (q - lv) < 0.0 {
                            let f = (lv - p) / (q - p);
                            let (pa, pb2) = (pts[e], pts[(e + 1) % 4]);
                            cross.push((pa.0 + f * (pb2.0 - pa.0), pa.1 + f * (pb2.1 - pa.1)));
                        }
                    }
                    if cross.len() == 2 {
                        let px = |r: (f64, f64)| {
                            (ml + (b as f64 + r.1) * w / cells as f64, mt + (a as f64 + r.0) * h / cells as f64)
                        };
                        let (p, q) = (px(cross[0]), px(cross[1]));
                        let _ = writeln!(
                            s,
                            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#6b5b3e" stroke-width="0.6" opacity="0.6"/>"##,
                            p.0, p.1, q.0, q.1
                        );
                    }
                }
            }
        }
    }
    let colours = ["#1f4fd1", "#1a8a2a", "#b8420f", "#7a2ab8"];
    for p in paths {
        let d: Vec<String> = p.points.iter().map(|q| format!("{:.1},{:.1}", sx(q.y), sy(q.x))).collect();
        let dash = if p.alone { "" } else { r#" stroke-dasharray="7,4""# };
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="{}"{dash}/>"#,
            d.join(" "),
            colours[p.vehicle % 4],
            if p.alone { 1.2 } else { 2.2 }
        );
    }
    for v in &pb.scenario.vehicles {
        let (cx, cy) = (sx(v.start[1]), sy(v.start[0]));
        let _ = writeln!(s, r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="6" fill="none" stroke="red" stroke-width="2"/>"#);
        let (tx, ty) = (sx(v.target[1]), sy(v.target[0]));
        let _ = writeln!(
            s,
            r#"<path d="M{:.1},{:.1}l10,10m0,-10l-10,10" stroke="red" stroke-width="2"/>"#,
            tx - 5.0,
            ty - 5.0
        );
    }
    // Axes in scenario units.
    let _ = writeln!(s, r#"<rect x="{ml}" y="{mt}" width="{w:.1}" height="{h:.1}" fill="none" stroke="black"/>"#);
    for k in 0..=5 {
        let y = y0 + (y1 - y0) * k as f64 / 5.0;
        let x = x0 + (x1 - x0) * k as f64 / 5.0;
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{y:.0}</text>"#, sx(y), mt + h + 18.0);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{x:.0}</text>"#, ml - 6.0, sy(x) + 4.0);
    }
    let u = &pb.scenario.units;
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">y, east ({u})</text>"#,
        ml + w / 2.0,
        mt + h + 40.0
    );
    let _ = writeln!(
        s,
        r#"<text x="16" y="{:.1}" transform="rotate(-90 16 {:.1})" text-anchor="middle">x, north ({u})</text>"#,
        mt + h / 2.0,
        mt + h / 2.0
    );
    for (k, line) in legend.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
            ml + w + 12.0,
            mt + 16.0 + 18.0 * k as f64,
            line.replace('&', "&amp;").replace('<', "&lt;")
        );
    }
    let _ = writeln!(s, "</svg>");
    write(path, &s)?;
    write_png(&path.with_extension("png"), &s)
}

/// Rasterises the SVG (resvg) to a PNG beside it; text uses the system's fonts.
fn write_png(path: &Path, svg: &str) -> Result<()> {
    let mut opt = resvg::usvg::Options::default();
    let db = opt.fontdb_mut();
    db.load_system_fonts();
    // fontdb maps `sans-serif` to Arial, which Linux machines rarely have: take the first
    // installed of the common free sans faces (else any face), so the PNG carries its text.
    let families: Vec<String> = db.faces().flat_map(|f| f.families.iter().map(|(n, _)| n.clone())).collect();
    let pick = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial", "Helvetica"]
        .iter()
        .map(|s| s.to_string())
        .find(|want| families.contains(want))
        .or_else(|| families.first().cloned());
    if let Some(name) = pick {
        db.set_sans_serif_family(name);
    }
    let tree = resvg::usvg::Tree::from_str(svg, &opt).map_err(|e| Error::Terrain(format!("plot: {e}")))?;
    let size = tree.size().to_int_size();
    let mut pix = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| Error::Terrain("plot: empty image".into()))?;
    pix.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pix.as_mut());
    let png = pix.encode_png().map_err(|e| Error::Terrain(format!("plot: {e}")))?;
    let tmp = path.with_extension("png.tmp");
    std::fs::write(&tmp, png).map_err(|source| Error::Io { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}
