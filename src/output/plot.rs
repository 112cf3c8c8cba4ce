//! The plan's plot for people, in the look of the paper's Figures 2–5: plot.svg and plot.png.

use std::fmt::Write as _;
use std::path::Path;

use super::paths::Path2;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::problem::Problem;

/// Colours of the vehicles' paths: eight that stay apart from each other and from the
/// relief's greens and browns.
pub const COLOURS: [&str; 8] = ["#1f4fd1", "#d62728", "#7a2ab8", "#e67e00", "#00838f", "#c2185b", "#111111", "#6d4c41"];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A bold label beside a point at x, on its left when it would pass the frame's right edge.
fn label_at(x: f64, y: f64, text: &str, right: f64) -> String {
    let width = 7.5 * text.chars().count() as f64;
    let (x, anchor) = if x + 9.0 + width > right { (x - 9.0, "end") } else { (x + 9.0, "start") };
    format!(
        r#"<text x="{x:.1}" y="{y:.1}" text-anchor="{anchor}" font-weight="bold" stroke="white" stroke-width="3" paint-order="stroke">{text}</text>"#
    )
}

/// The relief (`noe terrain render`'s) of the problem's terrain over the local rectangle
/// [x0, x1] × [y0, y1] (north, east) at w × h pixels, north up.
fn terrain_relief(pb: &Problem, [x0, x1, y0, y1]: [f64; 4], w: usize, h: usize) -> Result<super::render::Relief> {
    let unit = pb.scenario.unit_m();
    let t = &pb.terrain;
    let height = |e: f64, n: f64| t.height(n, e).map(|z| z * unit);
    let field = super::render::Field {
        bounds: [y0, x0, y1, x1],
        metres: (unit, unit),
        height: &height,
        sea: t.frame.is_some(),
    };
    super::render::relief(&field, w, h)
}

/// A PNG embedded in the SVG at [x, y, width, height], drawn pixel for pixel: its size is the
/// box's to within a pixel, so a smoothing filter would only cost time.
fn embed_png(s: &mut String, png: &[u8], [x, y, w, h]: [f64; 4]) {
    use base64::Engine as _;
    let _ = writeln!(
        s,
        r#"<image x="{x}" y="{y}" width="{w:.1}" height="{h:.1}" preserveAspectRatio="none" image-rendering="optimizeSpeed" href="data:image/png;base64,{}"/>"#,
        base64::engine::general_purpose::STANDARD.encode(png)
    );
}

/// Ticks at multiples of a nice step inside [lo, hi].
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let step = super::render::nice((hi - lo) / 6.0);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// The plan as a map (SVG, and PNG beside it): the terrain's relief (the hillshade of
/// `noe terrain render`) under the paths, north up, coordinated paths dashed and alone paths
/// solid in each vehicle's colour, starts and targets labelled, round ticks, a legend of
/// every line with the vehicle's name, a scale bar and a north arrow. Everything but the
/// relief is vector.
pub fn write_plot(path: &Path, pb: &Problem, paths: &[Path2], legend: &[String]) -> Result<()> {
    let sc = &pb.scenario;
    let u = &sc.units;
    // Plot region: the paths and the points, with a margin; east (y) to the right, north
    // (x) up, as a map.
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut grow = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    };
    for v in &sc.vehicles {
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
    // At most 760 × 900 px of map, aspect kept.
    let scale = (760.0 / (y1 - y0)).min(900.0 / (x1 - x0));
    let (w, h) = ((y1 - y0) * scale, (x1 - x0) * scale);
    let (ml, mt, mb, mr) = (70.0, 20.0, 50.0, 330.0);
    let sx = |y: f64| ml + (y - y0) * scale;
    let sy = |x: f64| mt + (x1 - x) * scale;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif" font-size="12">"#,
        w + ml + mr,
        (h + mt + mb).max(40.0 + 18.0 * (legend.len() + 2 * sc.vehicles.len()) as f64)
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // The relief, as one embedded image (the rest stays vector).
    let (rw, rh) = ((w.round() as usize).max(16), (h.round() as usize).max(16));
    if let Ok(relief) = terrain_relief(pb, [x0, x1, y0, y1], rw, rh) {
        embed_png(&mut s, &relief.png()?, [ml, mt, w, h]);
    }
    // Paths: a white casing under each so it reads over the relief.
    let colour = |i: usize| COLOURS[i % COLOURS.len()];
    for p in paths {
        let d: Vec<String> = p.points.iter().map(|q| format!("{:.1},{:.1}", sx(q.y), sy(q.x))).collect();
        let (dash, width) = if p.alone { ("", 1.4) } else { (r#" stroke-dasharray="7,4""#, 2.4) };
        let pts = d.join(" ");
        let _ = writeln!(
            s,
            r#"<polyline points="{pts}" fill="none" stroke="white" stroke-opacity="0.7" stroke-width="{:.1}"/>"#,
            width + 2.0
        );
        let _ = writeln!(
            s,
            r#"<polyline points="{pts}" fill="none" stroke="{}" stroke-width="{width}"{dash}/>"#,
            colour(p.vehicle)
        );
    }
    // Starts (circles) and targets (crosses), labelled; a shared target is labelled once.
    let mut targets: Vec<([f64; 2], Vec<&str>)> = Vec::new();
    for (i, v) in sc.vehicles.iter().enumerate() {
        let (cx, cy) = (sx(v.start[1]), sy(v.start[0]));
        let _ = writeln!(
            s,
            r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="6" fill="white" stroke="{}" stroke-width="2.5"/>"#,
            colour(i)
        );
        let label = format!("{} start", esc(&v.name));
        let _ = writeln!(s, "{}", label_at(cx, cy - 7.0, &label, ml + w));
        match targets.iter_mut().find(|(p, _)| (p[0] - v.target[0]).hypot(p[1] - v.target[1]) < 1e-6 * pad) {
            Some((_, names)) => names.push(&v.name),
            None => targets.push((v.target, vec![&v.name])),
        }
    }
    for (p, names) in &targets {
        let (tx, ty) = (sx(p[1]), sy(p[0]));
        let _ = writeln!(
            s,
            r#"<path d="M{:.1},{:.1}l12,12m0,-12l-12,12" stroke="white" stroke-width="5"/>"#,
            tx - 6.0,
            ty - 6.0
        );
        let _ = writeln!(
            s,
            r#"<path d="M{:.1},{:.1}l12,12m0,-12l-12,12" stroke="black" stroke-width="2.5"/>"#,
            tx - 6.0,
            ty - 6.0
        );
        let label = format!("{} target", esc(&names.join(", ")));
        let _ = writeln!(s, "{}", label_at(tx, ty + 16.0, &label, ml + w));
    }
    // Frame and round ticks in the scenario's unit.
    let _ = writeln!(s, r#"<rect x="{ml}" y="{mt}" width="{w:.1}" height="{h:.1}" fill="none" stroke="black"/>"#);
    for y in ticks(y0, y1) {
        let _ = writeln!(
            s,
            r#"<line x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="black"/>"#,
            sx(y),
            mt + h,
            mt + h + 5.0
        );
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{y}</text>"#, sx(y), mt + h + 18.0);
    }
    for x in ticks(x0, x1) {
        let _ = writeln!(
            s,
            r#"<line x1="{0:.1}" y1="{1:.1}" x2="{2:.1}" y2="{1:.1}" stroke="black"/>"#,
            ml - 5.0,
            sy(x),
            ml
        );
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{x}</text>"#, ml - 8.0, sy(x) + 4.0);
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">y, east ({u})</text>"#,
        ml + w / 2.0,
        mt + h + 40.0
    );
    let _ = writeln!(
        s,
        r#"<text x="16" y="{0:.1}" transform="rotate(-90 16 {0:.1})" text-anchor="middle">x, north ({u})</text>"#,
        mt + h / 2.0
    );
    // North arrow (north is up) and a scale bar of a round length, about a fifth of the width.
    let (nx, ny) = (ml + 24.0, mt + 18.0);
    let _ = writeln!(
        s,
        r#"<path d="M{nx:.1},{ny:.1} l-8,22 l8,-6 l8,6 z" fill="black" stroke="white" stroke-width="1.5"/><text x="{nx:.1}" y="{:.1}" text-anchor="middle" font-weight="bold" stroke="white" stroke-width="3" paint-order="stroke">N</text>"#,
        ny + 36.0
    );
    let bar = super::render::nice((y1 - y0) / 6.0);
    let (bx, by, bw) = (ml + 16.0, mt + h - 18.0, bar * scale);
    let _ = writeln!(
        s,
        r#"<rect x="{bx:.1}" y="{by:.1}" width="{bw:.1}" height="6" fill="white" stroke="black"/><rect x="{bx:.1}" y="{by:.1}" width="{:.1}" height="6" fill="black"/><text x="{:.1}" y="{:.1}" text-anchor="middle" stroke="white" stroke-width="3" paint-order="stroke">{bar} {u}</text>"#,
        bw / 2.0,
        bx + bw / 2.0,
        by - 6.0
    );
    // Legend: each line's colour and style with the vehicle's name, then the notes.
    let lx = ml + w + 16.0;
    let mut ly = mt + 14.0;
    let mut item = |s: &mut String, text: &str, line: Option<(usize, bool)>| {
        if let Some((i, alone)) = line {
            let dash = if alone { "" } else { r#" stroke-dasharray="7,4""# };
            let _ = writeln!(
                s,
                r#"<line x1="{lx:.1}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="{2}" stroke-width="{3}"{dash}/>"#,
                ly - 4.0,
                lx + 30.0,
                colour(i),
                if alone { 1.4 } else { 2.4 }
            );
        }
        let x = if line.is_some() { lx + 38.0 } else { lx };
        let _ = writeln!(s, r#"<text x="{x:.1}" y="{ly:.1}">{}</text>"#, esc(text));
        ly += 18.0;
    };
    for p in paths {
        let name = &sc.vehicles[p.vehicle].name;
        let kind = if p.alone { "alone" } else { "coordinated" };
        item(&mut s, &format!("{name} {kind}: {:.2} s", p.arrival), Some((p.vehicle, p.alone)));
    }
    for line in legend {
        item(&mut s, line, None);
    }
    let _ = writeln!(s, "</svg>");
    write_atomic(path, s.as_bytes())?;
    write_png(&path.with_extension("png"), &s)
}

/// The system's fonts, loaded once per process (a plan writes a PNG per vehicle beside the
/// plot). fontdb maps `sans-serif` to Arial, which Linux machines rarely have: the first
/// installed of the common free sans faces (else any face) takes its place, so the PNGs
/// carry their text.
fn system_fonts() -> std::sync::Arc<resvg::usvg::fontdb::Database> {
    static FONTS: std::sync::OnceLock<std::sync::Arc<resvg::usvg::fontdb::Database>> = std::sync::OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = resvg::usvg::fontdb::Database::new();
            db.load_system_fonts();
            let families: Vec<String> = db.faces().flat_map(|f| f.families.iter().map(|(n, _)| n.clone())).collect();
            let pick = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial", "Helvetica"]
                .iter()
                .map(|s| s.to_string())
                .find(|want| families.contains(want))
                .or_else(|| families.first().cloned());
            if let Some(name) = pick {
                in_memory(&mut db, &name);
                db.set_sans_serif_family(name);
            }
            std::sync::Arc::new(db)
        })
        .clone()
}

/// The faces of `family` read into memory, in place of their files. A file-backed face is
/// opened and mapped again for every use: the three PNGs of a two-vehicle plan opened the one
/// face their text is set in 2609 times (fontdb's `make_shared_face_data` maps a file once,
/// but is unsafe: the file may change under the map). A file that cannot be read keeps its
/// faces as they were.
fn in_memory(db: &mut resvg::usvg::fontdb::Database, family: &str) {
    use resvg::usvg::fontdb::Source;
    let mut files: Vec<std::path::PathBuf> = Vec::new();
    for face in db.faces().filter(|f| f.families.iter().any(|(n, _)| n == family)) {
        if let Source::File(path) = &face.source {
            if !files.contains(path) {
                files.push(path.clone());
            }
        }
    }
    for path in files {
        let Ok(data) = std::fs::read(&path) else { continue };
        let ids: Vec<_> =
            db.faces().filter(|f| matches!(&f.source, Source::File(p) if *p == path)).map(|f| f.id).collect();
        ids.into_iter().for_each(|id| db.remove_face(id));
        db.load_font_data(data);
    }
}

/// Rasterises the SVG (resvg) to a PNG beside it; text uses the system's fonts.
fn write_png(path: &Path, svg: &str) -> Result<()> {
    let opt = resvg::usvg::Options { fontdb: system_fonts(), ..Default::default() };
    let tree = resvg::usvg::Tree::from_str(svg, &opt).map_err(|e| Error::Terrain(format!("plot: {e}")))?;
    let size = tree.size().to_int_size();
    let mut pix = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| Error::Terrain("plot: empty image".into()))?;
    pix.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pix.as_mut());
    let png = pix.encode_png().map_err(|e| Error::Terrain(format!("plot: {e}")))?;
    crate::files::write_atomic(path, &png)
}

/// A vehicle's value function as a map (value-N.png): the cost-to-go T tinted over the
/// relief with iso-T contours, the path of steepest descent of T from the start (white,
/// dotted: what the seed heading follows), the vehicle's alone and coordinated paths, its
/// start and target; north up. It shows why a route goes where it goes: it crosses the
/// contours where they lie far apart (cheap ground) and bends around bunched ones.
pub fn write_value_plot(
    path: &Path,
    pb: &Problem,
    field: &crate::problem::value::ValueField,
    vehicle: usize,
    paths: &[Path2],
) -> Result<()> {
    let sc = &pb.scenario;
    let v = &sc.vehicles[vehicle];
    let t_start = field.at(v.start[0], v.start[1]);
    // Region: the vehicle's start, target and paths with a margin, inside the grid.
    let (mut x0, mut x1, mut y0, mut y1) = (
        v.start[0].min(v.target[0]),
        v.start[0].max(v.target[0]),
        v.start[1].min(v.target[1]),
        v.start[1].max(v.target[1]),
    );
    for p in paths.iter().filter(|p| p.vehicle == vehicle) {
        for q in &p.points {
            (x0, x1, y0, y1) = (x0.min(q.x), x1.max(q.x), y0.min(q.y), y1.max(q.y));
        }
    }
    let pad = 0.25 * (x1 - x0).max(y1 - y0).max(1.0);
    let gx1 = field.x0 + (field.nx - 1) as f64 * field.dx;
    let gy1 = field.y0 + (field.ny - 1) as f64 * field.dy;
    let (x0, x1, y0, y1) =
        ((x0 - pad).max(field.x0), (x1 + pad).min(gx1), (y0 - pad).max(field.y0), (y1 + pad).min(gy1));
    let scale = (700.0 / (y1 - y0)).min(760.0 / (x1 - x0));
    let (w, h) = (((y1 - y0) * scale).round().max(16.0), ((x1 - x0) * scale).round().max(16.0));
    let (ml, mt, mr, mb) = (20.0, 46.0, 20.0, 20.0);
    let sx = |y: f64| ml + (y - y0) * scale;
    let sy = |x: f64| mt + (x1 - x) * scale;
    let (rw, rh) = (w as usize, h as usize);
    let mut relief = terrain_relief(pb, [x0, x1, y0, y1], rw, rh)?;
    // Tint: T relative to T(start), light (cheap to go) to dark blue (dear); contours of T
    // at a nice interval (~10 over [0, T(start)]).
    let top = if t_start.is_finite() && t_start > 0.0 {
        1.5 * t_start
    } else {
        field.t.iter().copied().filter(|v| v.is_finite()).fold(1.0, f64::max)
    };
    let ci = super::render::nice(top / 15.0);
    use rayon::prelude::*;
    let tv: Vec<f64> = (0..rw * rh)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % rw, k / rw);
            let y = y0 + (i as f64 + 0.5) / rw as f64 * (y1 - y0);
            let x = x1 - (j as f64 + 0.5) / rh as f64 * (x1 - x0);
            field.at(x, y)
        })
        .collect();
    let band = |v: f64| if v.is_finite() { (v / ci).floor() as i64 } else { i64::MAX };
    relief.rgba.par_chunks_mut(4 * rw).enumerate().for_each(|(j, row)| {
        for i in 0..rw {
            let k = j * rw + i;
            let u = (tv[k] / top).clamp(0.0, 1.0);
            let tint = [255.0 - 200.0 * u, 250.0 - 160.0 * u, 200.0 + 30.0 * u];
            let edge =
                (i + 1 < rw && band(tv[k]) != band(tv[k + 1])) || (j + 1 < rh && band(tv[k]) != band(tv[k + rw]));
            let px = &mut row[4 * i..4 * i + 3];
            for c in 0..3 {
                let base = px[c] as f64;
                let mixed = 0.45 * base + 0.55 * tint[c] * (base / 255.0 * 0.6 + 0.4);
                px[c] = if edge { (mixed * 0.35) as u8 } else { mixed.clamp(0.0, 255.0) as u8 };
            }
        }
    });
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif" font-size="13">"#,
        w + ml + mr,
        h + mt + mb
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    embed_png(&mut s, &relief.png()?, [ml, mt, w, h]);
    let colour = COLOURS[vehicle % COLOURS.len()];
    let line = |pts: &[[f64; 2]], stroke: &str, width: f64, dash: &str| -> String {
        let d: Vec<String> = pts.iter().map(|q| format!("{:.1},{:.1}", sx(q[1]), sy(q[0]))).collect();
        format!(r#"<polyline points="{}" fill="none" stroke="{stroke}" stroke-width="{width}"{dash}/>"#, d.join(" "))
    };
    let descent = field.descent(v.start);
    let _ = writeln!(s, "{}", line(&descent, "white", 2.5, r#" stroke-dasharray="2,3""#));
    for p in paths.iter().filter(|p| p.vehicle == vehicle) {
        let pts: Vec<[f64; 2]> = p.points.iter().map(|q| [q.x, q.y]).collect();
        let dash = if p.alone { "" } else { r#" stroke-dasharray="7,4""# };
        let _ = writeln!(s, "{}", line(&pts, "white", 4.0, ""));
        let _ = writeln!(s, "{}", line(&pts, colour, 2.0, dash));
    }
    let _ = writeln!(
        s,
        r#"<circle cx="{:.1}" cy="{:.1}" r="6" fill="white" stroke="{colour}" stroke-width="2.5"/>"#,
        sx(v.start[1]),
        sy(v.start[0])
    );
    let (tx, ty) = (sx(v.target[1]), sy(v.target[0]));
    let _ = writeln!(
        s,
        r#"<path d="M{:.1},{:.1} l12,12 M{:.1},{:.1} l-12,12" stroke="{colour}" stroke-width="3"/>"#,
        tx - 6.0,
        ty - 6.0,
        tx + 6.0,
        ty - 6.0
    );
    let title = format!(
        "{}: cost-to-go T to its target (fast marching), T(start) = {:.2}, contours every {}",
        esc(&v.name),
        t_start,
        ci
    );
    let _ = writeln!(s, r#"<text x="{ml}" y="18" font-size="12">{title}</text>"#);
    let _ = writeln!(
        s,
        r##"<text x="{ml}" y="36" font-size="11" fill="#444">dotted: steepest descent of T · solid: alone · dashed: coordinated · light: cheap, dark: dear · north up · {} {}</text>"##,
        esc(&sc.name),
        pb.model.name()
    );
    let _ = writeln!(s, "</svg>");
    write_png(path, &s)
}
