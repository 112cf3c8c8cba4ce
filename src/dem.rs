//! Digital elevation models read from files (first formats: SRTM `.hgt` and ESRI ASCII grid,
//! either gzip-compressed). A [`Dem`] is a north-up grid of samples with its georeference;
//! voids are counted and filled.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// Coordinate reference of a DEM.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum Crs {
    /// Geographic WGS 84 (EPSG:4326), degrees.
    Geographic,
    /// Projected or unknown, in the file's units (ESRI grids carry no CRS).
    Unknown,
}

/// A north-up grid: sample (r, c) lies at (x0 + c·dx, y0 − r·dy), row 0 the northern edge
/// (x = longitude or easting, y = latitude or northing; pixel-is-point).
#[derive(Clone, Debug)]
pub struct Dem {
    pub format: &'static str,
    pub cols: usize,
    pub rows: usize,
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    pub crs: Crs,
    /// Heights in metres, row-major.
    pub data: Vec<f32>,
    /// Voids (NoData) found and filled.
    pub voids: usize,
}

fn bad(path: &Path, msg: impl Into<String>) -> Error {
    Error::Scenario { path: path.to_path_buf(), message: msg.into() }
}

/// Reads a DEM by its extension (`.hgt`, `.asc`, each optionally `.gz`).
pub fn read(path: &Path) -> Result<Dem> {
    let raw = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let name = path.file_name().map(|s| s.to_string_lossy().to_lowercase()).unwrap_or_default();
    let (bytes, name) = if let Some(stem) = name.strip_suffix(".gz") {
        // Cap the inflated size: a 3601×3601 SRTM tile is 26 MB; 512 MiB is far past any
        // tile and keeps a gzip bomb from exhausting memory.
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&raw[..])
            .take(512 << 20)
            .read_to_end(&mut out)
            .map_err(|e| bad(path, format!("not a valid gzip stream: {e}")))?;
        (out, stem.to_string())
    } else {
        (raw, name)
    };
    if name.ends_with(".hgt") {
        read_hgt(path, &name, &bytes)
    } else if name.ends_with(".asc") {
        read_asc(path, &bytes)
    } else if name.ends_with(".dt0") || name.ends_with(".dt1") || name.ends_with(".dt2") {
        read_dted(path, &bytes)
    } else if name.ends_with(".tif") || name.ends_with(".tiff") {
        read_geotiff(path, &bytes)
    } else {
        Err(Error::Unsupported {
            what: format!("{}: the DEM format", path.display()),
            fix: "use an SRTM .hgt, DTED .dt0/.dt1/.dt2, ESRI ASCII .asc or GeoTIFF .tif file (optionally .gz)".into(),
        })
    }
}

/// SRTM: headerless big-endian i16, 1201² (3″) or 3601² (1″), SW corner from the name.
fn read_hgt(path: &Path, name: &str, b: &[u8]) -> Result<Dem> {
    let n = match b.len() {
        2_884_802 => 1201,
        25_934_402 => 3601,
        len => {
            return Err(bad(
                path,
                format!("{len} bytes: an SRTM tile has 2884802 (1201×1201, 3″) or 25934402 (3601×3601, 1″); the file is truncated or not SRTM"),
            ))
        }
    };
    let stem = name.trim_end_matches(".hgt").to_uppercase();
    let parse = || -> Option<(f64, f64)> {
        let (ns, rest) = stem.split_at(1);
        let lat: f64 = rest.get(..2)?.parse().ok()?;
        let (ew, lon) = rest.get(2..3).zip(rest.get(3..6))?;
        let lon: f64 = lon.parse().ok()?;
        let lat = if ns == "N" {
            lat
        } else if ns == "S" {
            -lat
        } else {
            return None;
        };
        let lon = if ew == "E" {
            lon
        } else if ew == "W" {
            -lon
        } else {
            return None;
        };
        Some((lat, lon))
    };
    let (lat0, lon0) = parse().ok_or_else(|| bad(path, "the name must give the south-west corner, as N44W072.hgt"))?;
    let mut data = Vec::with_capacity(n * n);
    let mut voids = 0;
    for c in b.chunks_exact(2) {
        let v = i16::from_be_bytes([c[0], c[1]]);
        if v == -32768 {
            voids += 1;
            data.push(f32::NAN);
        } else {
            data.push(v as f32);
        }
    }
    let d = 1.0 / (n - 1) as f64;
    let mut dem = Dem {
        format: "SRTM hgt",
        cols: n,
        rows: n,
        x0: lon0,
        y0: lat0 + 1.0,
        dx: d,
        dy: d,
        crs: Crs::Geographic,
        data,
        voids,
    };
    fill_voids(&mut dem);
    Ok(dem)
}

/// DTED levels 0–2: UHL/DSI/ACC headers (80 + 648 + 2700 bytes), then one record per
/// longitude line, west to east, of latitude samples south to north, each a big-endian
/// signed-magnitude i16 (−32767 is a void), framed by an 8-byte header and a 4-byte checksum.
fn read_dted(path: &Path, b: &[u8]) -> Result<Dem> {
    if b.len() < 3428 || &b[0..3] != b"UHL" {
        return Err(bad(path, "not DTED: no UHL header at the start of the file"));
    }
    let field = |a: usize, n: usize| std::str::from_utf8(&b[a..a + n]).ok().map(str::trim);
    let num = |a: usize, n: usize| field(a, n).and_then(|s| s.parse::<u32>().ok());
    let angle = |a: usize| -> Option<f64> {
        let s = field(a, 8)?;
        let (d, m, sec, h) = (
            s.get(0..3)?.parse::<f64>().ok()?,
            s.get(3..5)?.parse::<f64>().ok()?,
            s.get(5..7)?.parse::<f64>().ok()?,
            s.get(7..8)?,
        );
        let v = d + m / 60.0 + sec / 3600.0;
        Some(if h == "W" || h == "S" { -v } else { v })
    };
    let hdr = || bad(path, "DTED UHL header fields are malformed");
    let (lon0, lat0) = (angle(4).ok_or_else(hdr)?, angle(12).ok_or_else(hdr)?);
    let (dlon, dlat) = (num(20, 4).ok_or_else(hdr)? as f64 / 36000.0, num(24, 4).ok_or_else(hdr)? as f64 / 36000.0);
    let (nlon, nlat) = (num(47, 4).ok_or_else(hdr)? as usize, num(51, 4).ok_or_else(hdr)? as usize);
    if nlon < 2 || nlat < 2 || dlon <= 0.0 || dlat <= 0.0 {
        return Err(hdr());
    }
    let rec = 8 + 2 * nlat + 4;
    let want = 3428 + nlon * rec;
    if b.len() < want {
        return Err(bad(
            path,
            format!("{} bytes; {nlon} records of {nlat} samples need {want}: the file is truncated", b.len()),
        ));
    }
    let mut data = vec![0f32; nlon * nlat];
    let mut voids = 0;
    for c in 0..nlon {
        let r0 = 3428 + c * rec;
        if b[r0] != 0xAA {
            return Err(bad(path, format!("record {c} does not start with the 0xAA sentinel")));
        }
        for k in 0..nlat {
            let w = u16::from_be_bytes([b[r0 + 8 + 2 * k], b[r0 + 9 + 2 * k]]);
            let mag = (w & 0x7fff) as f32;
            let v = if w & 0x8000 != 0 { -mag } else { mag };
            // Row 0 is the northern edge; record samples run south to north.
            let row = nlat - 1 - k;
            data[row * nlon + c] = if v == -32767.0 {
                voids += 1;
                f32::NAN
            } else {
                v
            };
        }
    }
    let mut dem = Dem {
        format: "DTED",
        cols: nlon,
        rows: nlat,
        x0: lon0,
        y0: lat0 + (nlat - 1) as f64 * dlat,
        dx: dlon,
        dy: dlat,
        crs: Crs::Geographic,
        data,
        voids,
    };
    fill_voids(&mut dem);
    Ok(dem)
}

/// GeoTIFF (one band; integer or float samples; strips or tiles; uncompressed, LZW or
/// Deflate through the `tiff` crate) with ModelPixelScale + ModelTiepoint. The decoder's
/// limits refuse absurd dimensions before allocating.
fn read_geotiff(path: &Path, b: &[u8]) -> Result<Dem> {
    use tiff::decoder::{Decoder, DecodingResult, Limits};
    use tiff::tags::Tag;
    let terr = |e: tiff::TiffError| bad(path, format!("GeoTIFF: {e}"));
    let mut limits = Limits::default();
    limits.decoding_buffer_size = 1 << 30;
    limits.intermediate_buffer_size = 1 << 30;
    let mut dec = Decoder::new(std::io::Cursor::new(b)).map_err(terr)?.with_limits(limits);
    let (w, h) = dec.dimensions().map_err(terr)?;
    if (w as u64) * (h as u64) > 400_000_000 || w < 2 || h < 2 {
        return Err(bad(path, format!("GeoTIFF of {w}×{h} samples: at most 4e8 and at least 2×2 are read")));
    }
    let scale = dec
        .get_tag_f64_vec(Tag::from_u16_exhaustive(33550))
        .map_err(|_| bad(path, "GeoTIFF without ModelPixelScale (tag 33550): not georeferenced"))?;
    let tie = dec
        .get_tag_f64_vec(Tag::from_u16_exhaustive(33922))
        .map_err(|_| bad(path, "GeoTIFF without ModelTiepoint (tag 33922): not georeferenced"))?;
    if scale.len() < 2 || tie.len() < 6 || !(scale[0] > 0.0 && scale[1] > 0.0) {
        return Err(bad(path, "GeoTIFF georeference tags are malformed"));
    }
    // GeoKeys: 1024 model type (2 = geographic), 1025 raster type (1 = area, 2 = point).
    let keys: Vec<u64> = match dec.find_tag(Tag::from_u16_exhaustive(34735)).map_err(terr)? {
        Some(v) => v.into_u64_vec().unwrap_or_default(),
        None => Vec::new(),
    };
    let key = |id: u64| keys.chunks(4).skip(1).find(|k| k.len() == 4 && k[0] == id && k[1] == 0).map(|k| k[3]);
    let geographic = key(1024) == Some(2);
    let pixel_is_area = key(1025) != Some(2);
    let nodata: Option<f64> = dec
        .get_tag_ascii_string(Tag::from_u16_exhaustive(42113))
        .ok()
        .and_then(|s| s.trim().trim_end_matches('\0').parse().ok());
    let img = dec.read_image().map_err(terr)?;
    let vals: Vec<f64> = match img {
        DecodingResult::I16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F64(v) => v,
        _ => {
            return Err(bad(path, "GeoTIFF sample format not supported: use int16, uint16, int32, float32 or float64"))
        }
    };
    if vals.len() != (w as usize) * (h as usize) {
        return Err(bad(path, format!("GeoTIFF has {} samples for {w}×{h} (more than one band?)", vals.len())));
    }
    let mut voids = 0;
    let data: Vec<f32> = vals
        .into_iter()
        .map(|v| {
            if nodata == Some(v) || !v.is_finite() || v < -1e30 {
                voids += 1;
                f32::NAN
            } else {
                v as f32
            }
        })
        .collect();
    // Tiepoint: raster (i, j) ↔ model (x, y). Pixel-is-area puts the model point at the cell
    // corner; samples are taken at cell centres.
    let (dx, dy) = (scale[0], scale[1]);
    let half = if pixel_is_area { 0.5 } else { 0.0 };
    let x0 = tie[3] + (half - tie[0]) * dx;
    let y0 = tie[4] - (half - tie[1]) * dy;
    let mut dem = Dem {
        format: "GeoTIFF",
        cols: w as usize,
        rows: h as usize,
        x0,
        y0,
        dx,
        dy,
        crs: if geographic { Crs::Geographic } else { Crs::Unknown },
        data,
        voids,
    };
    fill_voids(&mut dem);
    Ok(dem)
}

/// ESRI ASCII grid: a header (ncols, nrows, xll/yll corner or center, cellsize, NODATA_value)
/// then rows from north to south.
fn read_asc(path: &Path, b: &[u8]) -> Result<Dem> {
    let text = std::str::from_utf8(b).map_err(|_| bad(path, "not text: an ESRI ASCII grid is plain text"))?;
    let mut words = text.split_ascii_whitespace().peekable();
    let (mut ncols, mut nrows, mut cell) = (None, None, None);
    let (mut xll, mut yll, mut center) = (None, None, false);
    let mut nodata: Option<f64> = None;
    while let Some(w) = words.peek() {
        if w.parse::<f64>().is_ok() {
            break;
        }
        let key = words.next().unwrap().to_lowercase();
        let val = words.next().ok_or_else(|| bad(path, format!("header `{key}` has no value")))?;
        let num: f64 = val.parse().map_err(|_| bad(path, format!("header `{key}` = `{val}` is not a number")))?;
        match key.as_str() {
            "ncols" => ncols = Some(num),
            "nrows" => nrows = Some(num),
            "xllcorner" => xll = Some(num),
            "yllcorner" => yll = Some(num),
            "xllcenter" => {
                xll = Some(num);
                center = true;
            }
            "yllcenter" => yll = Some(num),
            "cellsize" => cell = Some(num),
            "nodata_value" => nodata = Some(num),
            _ => return Err(bad(path, format!("unknown header `{key}`"))),
        }
    }
    let need = |v: Option<f64>, k: &str| v.ok_or_else(|| bad(path, format!("header `{k}` is missing")));
    let (nc, nr, cs) = (need(ncols, "ncols")?, need(nrows, "nrows")?, need(cell, "cellsize")?);
    let (xll, yll) = (need(xll, "xllcorner")?, need(yll, "yllcorner")?);
    if !(nc >= 2.0 && nr >= 2.0 && nc * nr <= 4e8 && nc.fract() == 0.0 && nr.fract() == 0.0) {
        return Err(bad(path, format!("ncols × nrows = {nc} × {nr}: must be whole numbers ≥ 2 and at most 4e8 cells")));
    }
    if !(cs > 0.0) {
        return Err(bad(path, format!("cellsize = {cs}: must be > 0")));
    }
    let (cols, rows) = (nc as usize, nr as usize);
    let mut data = Vec::with_capacity(cols * rows);
    let mut voids = 0;
    for w in words {
        let v: f64 = w.parse().map_err(|_| bad(path, format!("sample {} = `{w}` is not a number", data.len())))?;
        if nodata == Some(v) {
            voids += 1;
            data.push(f32::NAN);
        } else {
            data.push(v as f32);
        }
        if data.len() > cols * rows {
            break;
        }
    }
    if data.len() != cols * rows {
        return Err(bad(path, format!("{} samples for a {cols}×{rows} grid", data.len())));
    }
    // Sample centres: a corner origin is half a cell outside the first sample.
    let off = if center { 0.0 } else { 0.5 * cs };
    let mut dem = Dem {
        format: "ESRI ASCII grid",
        cols,
        rows,
        x0: xll + off,
        y0: yll + off + (rows - 1) as f64 * cs,
        dx: cs,
        dy: cs,
        crs: Crs::Unknown,
        data,
        voids,
    };
    fill_voids(&mut dem);
    Ok(dem)
}

/// Fills voids by repeated averaging of valid 4-neighbours (inward from the void's edge);
/// a grid with no valid sample is filled with 0.
fn fill_voids(dem: &mut Dem) {
    if dem.voids == 0 {
        return;
    }
    let (c, r) = (dem.cols, dem.rows);
    let mut left = dem.voids;
    while left > 0 {
        let mut next = dem.data.clone();
        let mut filled = 0;
        for i in 0..r {
            for j in 0..c {
                let k = i * c + j;
                if !dem.data[k].is_nan() {
                    continue;
                }
                let (mut s, mut n) = (0.0f64, 0);
                for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii >= 0 && jj >= 0 && (ii as usize) < r && (jj as usize) < c {
                        let v = dem.data[ii as usize * c + jj as usize];
                        if !v.is_nan() {
                            s += v as f64;
                            n += 1;
                        }
                    }
                }
                if n > 0 {
                    next[k] = (s / n as f64) as f32;
                    filled += 1;
                }
            }
        }
        dem.data = next;
        if filled == 0 {
            dem.data.iter_mut().filter(|v| v.is_nan()).for_each(|v| *v = 0.0);
            break;
        }
        left -= filled;
    }
}

impl Dem {
    pub fn min_max(&self) -> (f32, f32) {
        self.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)))
    }

    /// Bilinear height at (x, y) in the DEM's coordinates; `None` outside the samples.
    pub fn bilinear(&self, x: f64, y: f64) -> Option<f64> {
        let u = (x - self.x0) / self.dx;
        let v = (self.y0 - y) / self.dy;
        if !(u >= 0.0 && v >= 0.0 && u <= (self.cols - 1) as f64 && v <= (self.rows - 1) as f64) {
            return None;
        }
        let (c, r) = ((u.floor() as usize).min(self.cols - 2), (v.floor() as usize).min(self.rows - 2));
        let (fu, fv) = (u - c as f64, v - r as f64);
        let at = |r: usize, c: usize| self.data[r * self.cols + c] as f64;
        Some(
            (1.0 - fv) * ((1.0 - fu) * at(r, c) + fu * at(r, c + 1))
                + fv * ((1.0 - fu) * at(r + 1, c) + fu * at(r + 1, c + 1)),
        )
    }

    /// West, south, east, north of the sample centres.
    pub fn bounds(&self) -> [f64; 4] {
        [self.x0, self.y0 - (self.rows - 1) as f64 * self.dy, self.x0 + (self.cols - 1) as f64 * self.dx, self.y0]
    }

    /// A summary for `noe terrain info`.
    pub fn info(&self) -> serde_json::Value {
        let (lo, hi) = self.min_max();
        serde_json::json!({
            "format": self.format,
            "cols": self.cols,
            "rows": self.rows,
            "crs": match self.crs { Crs::Geographic => "EPSG:4326 (WGS 84, degrees)", Crs::Unknown => "unknown (file units)" },
            "bounds_wsen": self.bounds(),
            "pixel_size": [self.dx, self.dy],
            "min_m": lo,
            "max_m": hi,
            "voids": self.voids,
            "voids_filled_by": "repeated averaging of valid 4-neighbours",
        })
    }
}
