//! Digital elevation models read from files: SRTM `.hgt`, DTED `.dt0/.dt1/.dt2`, ESRI ASCII
//! grid `.asc` and GeoTIFF, each optionally gzip-compressed. A reader first parses the header
//! into a [`Grid`] (size and georeference), asks the caller which [`Window`] it needs, and
//! decodes only that window (for GeoTIFF only the strips or tiles it touches). Voids are
//! counted and filled.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};
pub use crate::geo::Crs;

/// Most samples one decoded window may hold (1e8 f32 = 400 MB; a whole 3601² tile is 1.3e7).
pub const MAX_WINDOW_SAMPLES: u64 = 100_000_000;
/// Most bytes one GeoTIFF strip or tile may decode to.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;
/// Most samples a file may declare (10⁵ × 10⁵); past that a header is taken as corrupt.
pub const MAX_FILE_SAMPLES: u64 = 10_000_000_000;

/// A DEM file's sample grid before decoding: sample (r, c) lies at (x0 + c·dx, y0 − r·dy),
/// row 0 the northern edge (x = longitude or easting, y = latitude or northing; sample
/// centres, whatever the file's pixel-is-area or -point convention).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub format: &'static str,
    pub cols: usize,
    pub rows: usize,
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    pub crs: Crs,
}

/// Sample columns c0..c1 and rows r0..r1 (ends exclusive) of a [`Grid`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub c0: usize,
    pub c1: usize,
    pub r0: usize,
    pub r1: usize,
}

impl Window {
    fn all(g: &Grid) -> Self {
        Window { c0: 0, c1: g.cols, r0: 0, r1: g.rows }
    }
    fn cols(&self) -> usize {
        self.c1 - self.c0
    }
    fn rows(&self) -> usize {
        self.r1 - self.r0
    }
}

impl Grid {
    /// West, south, east, north of the sample centres.
    pub fn bounds(&self) -> [f64; 4] {
        [self.x0, self.y0 - (self.rows - 1) as f64 * self.dy, self.x0 + (self.cols - 1) as f64 * self.dx, self.y0]
    }

    /// The window covering DEM coordinates [x_min, x_max] × [y_min, y_max] plus `pad`
    /// samples each side, clipped to the grid; `None` when the box is not inside the grid.
    pub fn window_for(&self, x_min: f64, x_max: f64, y_min: f64, y_max: f64, pad: usize) -> Option<Window> {
        let [w, s, e, n] = self.bounds();
        if !(x_min >= w && x_max <= e && y_min >= s && y_max <= n) {
            return None;
        }
        let c0 = ((x_min - self.x0) / self.dx).floor().max(0.0) as usize;
        let c1 = ((x_max - self.x0) / self.dx).ceil() as usize + 1;
        let r0 = ((self.y0 - y_max) / self.dy).floor().max(0.0) as usize;
        let r1 = ((self.y0 - y_min) / self.dy).ceil() as usize + 1;
        Some(Window {
            c0: c0.saturating_sub(pad),
            c1: (c1 + pad).min(self.cols),
            r0: r0.saturating_sub(pad),
            r1: (r1 + pad).min(self.rows),
        })
    }

    /// This grid cut to a window (the georeference moves to the window's corner).
    fn cut(&self, w: &Window) -> Grid {
        Grid {
            cols: w.cols(),
            rows: w.rows(),
            x0: self.x0 + w.c0 as f64 * self.dx,
            y0: self.y0 - w.r0 as f64 * self.dy,
            ..self.clone()
        }
    }
}

/// Decoded samples of a window of a DEM file; its fields (`cols`, `x0`, `crs`, …) and
/// `bounds()` are the window's grid, reached through `Deref`.
#[derive(Clone, Debug)]
pub struct Dem {
    /// The window's grid.
    pub window: Grid,
    /// Heights in metres, row-major, row 0 north.
    pub data: Vec<f32>,
    /// Voids (NoData) found in the window and filled.
    pub voids: usize,
    /// The whole file's grid (this window may be part of it).
    pub file: Grid,
}

impl std::ops::Deref for Dem {
    type Target = Grid;
    fn deref(&self) -> &Grid {
        &self.window
    }
}

fn bad(path: &Path, msg: impl Into<String>) -> Error {
    Error::Scenario { path: path.to_path_buf(), message: msg.into() }
}

/// Reads a whole DEM by its extension (`.hgt`, `.dt0/1/2`, `.asc`, `.tif/.tiff`, each
/// optionally `.gz`).
pub fn read(path: &Path) -> Result<Dem> {
    read_window(path, |_| Ok(None))
}

/// Reads the window `choose` picks from the file's grid (`None`: the whole file). The format
/// is known from the name before the file is opened, and the file is read only when it is a
/// regular file of at most [`MAX_DEM_BYTES`](crate::files::MAX_DEM_BYTES).
pub fn read_window(path: &Path, choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Dem> {
    let name = path.file_name().map(|s| s.to_string_lossy().to_lowercase()).unwrap_or_default();
    format_of(path, &name)?;
    let raw = crate::files::read_input(path, "DEM", crate::files::MAX_DEM_BYTES)?;
    parse(path, &name, raw, choose)
}

/// The DEM formats by file name (lower case, `.gz` optional).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Hgt,
    Asc,
    Dted,
    GeoTiff,
}

fn format_of(path: &Path, name: &str) -> Result<Format> {
    let name = name.strip_suffix(".gz").unwrap_or(name);
    let f = if name.ends_with(".hgt") {
        Format::Hgt
    } else if name.ends_with(".asc") {
        Format::Asc
    } else if name.ends_with(".dt0") || name.ends_with(".dt1") || name.ends_with(".dt2") {
        Format::Dted
    } else if name.ends_with(".tif") || name.ends_with(".tiff") {
        Format::GeoTiff
    } else {
        return Err(Error::Unsupported {
            what: format!("{}: the DEM format", path.display()),
            fix: "use an SRTM .hgt, DTED .dt0/.dt1/.dt2, ESRI ASCII .asc or GeoTIFF .tif file (optionally .gz)".into(),
        });
    };
    Ok(f)
}

/// Parses a DEM from its bytes; `name` (lower case) gives the format by its extension and
/// `path` names the file in errors. The entry point the fuzz targets drive.
pub fn parse(
    path: &Path,
    name: &str,
    raw: Vec<u8>,
    choose: impl FnOnce(&Grid) -> Result<Option<Window>>,
) -> Result<Dem> {
    let format = format_of(path, name)?;
    let bytes = if name.ends_with(".gz") { gunzip(path, &raw)? } else { raw };
    match format {
        Format::Hgt => read_hgt(path, name.trim_end_matches(".gz"), &bytes, choose),
        Format::Asc => read_asc(path, &bytes, choose),
        Format::Dted => read_dted(path, &bytes, choose),
        Format::GeoTiff => read_geotiff(path, &bytes, choose),
    }
}

/// Inflates a gzip file, every member of it (bgzip, `pigz -i` and concatenated `.gz` files
/// have several), capped at 512 MiB (far past any tile: a 3601×3601 SRTM tile is 26 MB) so a
/// gzip bomb cannot exhaust memory.
fn gunzip(path: &Path, raw: &[u8]) -> Result<Vec<u8>> {
    const CAP: u64 = 512 << 20;
    // The last member's trailer holds its size: a hint for the usual single-member file.
    let isize = raw.len().checked_sub(4).map(|k| u32::from_le_bytes([raw[k], raw[k + 1], raw[k + 2], raw[k + 3]]));
    let mut out = Vec::with_capacity(isize.map_or(0, |n| (n as u64).min(CAP) as usize + 1));
    flate2::read::MultiGzDecoder::new(raw)
        .take(CAP + 1)
        .read_to_end(&mut out)
        .map_err(|e| bad(path, format!("not a valid gzip stream: {e}")))?;
    if out.len() as u64 > CAP {
        return Err(bad(path, "inflates past 512 MiB: not a DEM tile (or a gzip bomb)"));
    }
    Ok(out)
}

/// Applies the caller's choice, checks it and its size.
fn pick(path: &Path, g: &Grid, choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Window> {
    let w = choose(g)?.unwrap_or_else(|| Window::all(g));
    if !(w.c0 < w.c1 && w.c1 <= g.cols && w.r0 < w.r1 && w.r1 <= g.rows) {
        return Err(bad(path, format!("window {w:?} does not lie inside the {}×{} grid", g.cols, g.rows)));
    }
    if (w.cols() as u64) * (w.rows() as u64) > MAX_WINDOW_SAMPLES {
        return Err(bad(
            path,
            format!(
                "a {}×{} window is more than {MAX_WINDOW_SAMPLES} samples; use a smaller region",
                w.cols(),
                w.rows()
            ),
        ));
    }
    Ok(w)
}

/// The decoded window, its voids filled; a window of voids only is an error (there is no
/// terrain to fill them from).
fn finish(path: &Path, g: &Grid, w: &Window, data: Vec<f32>, voids: usize) -> Result<Dem> {
    if voids == data.len() {
        return Err(bad(
            path,
            format!(
                "every one of the {}×{} samples read is NoData (a void): there is no terrain there; move the scenario's region onto the DEM's data or use another DEM",
                w.cols(),
                w.rows()
            ),
        ));
    }
    let mut dem = Dem { window: g.cut(w), data, voids, file: g.clone() };
    fill_voids(&mut dem);
    Ok(dem)
}

/// SRTM: headerless big-endian i16, 1201² (3″) or 3601² (1″), SW corner from the name.
fn read_hgt(path: &Path, name: &str, b: &[u8], choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Dem> {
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
        let ns = stem.get(0..1)?;
        let lat: f64 = stem.get(1..3)?.parse().ok()?;
        let ew = stem.get(3..4)?;
        let lon: f64 = stem.get(4..7)?.parse().ok()?;
        let lat = match ns {
            "N" => lat,
            "S" => -lat,
            _ => return None,
        };
        let lon = match ew {
            "E" => lon,
            "W" => -lon,
            _ => return None,
        };
        (lat.abs() < 90.0 && lon.abs() <= 180.0).then_some((lat, lon))
    };
    let (lat0, lon0) = parse().ok_or_else(|| bad(path, "the name must give the south-west corner, as N44W072.hgt"))?;
    let d = 1.0 / (n - 1) as f64;
    let g = Grid { format: "SRTM hgt", cols: n, rows: n, x0: lon0, y0: lat0 + 1.0, dx: d, dy: d, crs: Crs::Geographic };
    let w = pick(path, &g, choose)?;
    let mut data = Vec::with_capacity(w.cols() * w.rows());
    let mut voids = 0;
    for r in w.r0..w.r1 {
        let row = &b[2 * (r * n + w.c0)..2 * (r * n + w.c1)];
        for c in row.chunks_exact(2) {
            let v = i16::from_be_bytes([c[0], c[1]]);
            if v == -32768 {
                voids += 1;
                data.push(f32::NAN);
            } else {
                data.push(v as f32);
            }
        }
    }
    finish(path, &g, &w, data, voids)
}

/// DTED levels 0–2: UHL/DSI/ACC headers (80 + 648 + 2700 bytes), then one record per
/// longitude line, west to east, of latitude samples south to north, each a big-endian
/// signed-magnitude i16 (−32767 is a void), framed by an 8-byte header and a 4-byte checksum.
fn read_dted(path: &Path, b: &[u8], choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Dem> {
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
    if nlon < 2 || nlat < 2 || dlon <= 0.0 || dlat <= 0.0 || lat0.abs() > 90.0 || lon0.abs() > 180.0 {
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
    let g = Grid {
        format: "DTED",
        cols: nlon,
        rows: nlat,
        x0: lon0,
        y0: lat0 + (nlat - 1) as f64 * dlat,
        dx: dlon,
        dy: dlat,
        crs: Crs::Geographic,
    };
    let w = pick(path, &g, choose)?;
    let mut data = vec![0f32; w.cols() * w.rows()];
    let mut voids = 0;
    for c in w.c0..w.c1 {
        let r0 = 3428 + c * rec;
        if b[r0] != 0xAA {
            return Err(bad(path, format!("record {c} does not start with the 0xAA sentinel")));
        }
        // Row 0 is the northern edge; record samples run south to north.
        for row in w.r0..w.r1 {
            let k = nlat - 1 - row;
            let s = u16::from_be_bytes([b[r0 + 8 + 2 * k], b[r0 + 9 + 2 * k]]);
            let mag = (s & 0x7fff) as f32;
            let v = if s & 0x8000 != 0 { -mag } else { mag };
            data[(row - w.r0) * w.cols() + (c - w.c0)] = if v == -32767.0 {
                voids += 1;
                f32::NAN
            } else {
                v
            };
        }
    }
    finish(path, &g, &w, data, voids)
}

/// GeoTIFF: one band (or the first of several, interleaved); int8–int32, uint8–uint32,
/// float32, float64 samples; strips or tiles; uncompressed, LZW, Deflate or PackBits (the `tiff`
/// crate decodes each chunk). Georeference by ModelPixelScale + ModelTiepoint or an
/// axis-aligned ModelTransformation; CRS from the GeoKeys. Only the chunks the window
/// touches are decoded. A header declaring absurd dimensions is refused before any sample
/// buffer exists.
fn read_geotiff(path: &Path, b: &[u8], choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Dem> {
    use tiff::decoder::{ChunkType, Decoder, Limits};
    use tiff::tags::Tag;
    let terr = |e: tiff::TiffError| bad(path, format!("GeoTIFF: {e}"));
    let mut limits = Limits::default();
    limits.decoding_buffer_size = MAX_CHUNK_BYTES as usize;
    limits.intermediate_buffer_size = MAX_CHUNK_BYTES as usize;
    let mut dec = Decoder::new(std::io::Cursor::new(b)).map_err(terr)?.with_limits(limits);
    let (width, height) = dec.dimensions().map_err(terr)?;
    let (wu, hu) = (width as usize, height as usize);
    let declared = width as u64 * height as u64;
    if declared > MAX_FILE_SAMPLES || width < 2 || height < 2 {
        return Err(bad(
            path,
            format!("the GeoTIFF header declares {width}×{height} samples: at least 2×2 and at most {MAX_FILE_SAMPLES} are read; the file is corrupt or not a DEM"),
        ));
    }
    let unsigned =
        |dec: &mut Decoder<_>, t: Tag| -> Result<Option<u64>> { dec.find_tag_unsigned::<u64>(t).map_err(terr) };
    let spp = unsigned(&mut dec, Tag::SamplesPerPixel)?.unwrap_or(1).max(1) as usize;
    let bits = dec.find_tag_unsigned_vec::<u16>(Tag::BitsPerSample).map_err(terr)?.unwrap_or_else(|| vec![1]);
    let bytes_per = (bits.first().copied().unwrap_or(1) as u64).div_ceil(8).max(1);
    let compression = unsigned(&mut dec, Tag::Compression)?.unwrap_or(1);
    if !matches!(compression, 1 | 5 | 8 | 32773 | 32946) {
        return Err(Error::Unsupported {
            what: format!("{}: GeoTIFF compression {compression}", path.display()),
            fix: "re-save it uncompressed, LZW (5), Deflate (8) or PackBits (32773), e.g. gdal_translate -co COMPRESS=DEFLATE".into(),
        });
    }
    if compression == 1 && declared * spp as u64 * bytes_per > b.len() as u64 {
        return Err(bad(
            path,
            format!(
                "the header declares {width}×{height} uncompressed samples ({} bytes) but the file has {} bytes: truncated or corrupt",
                declared * spp as u64 * bytes_per,
                b.len()
            ),
        ));
    }
    // Georeference: pixel (i, j) ↦ model (x, y).
    let scale = dec.get_tag_f64_vec(Tag::ModelPixelScaleTag).ok();
    let tie = dec.get_tag_f64_vec(Tag::ModelTiepointTag).ok();
    let xform = dec.get_tag_f64_vec(Tag::ModelTransformationTag).ok();
    let (a, b0, d, e0) = match (scale, tie, xform) {
        (Some(s), Some(t), _) if s.len() >= 2 && t.len() >= 6 => {
            if !(s[0] > 0.0 && s[1] > 0.0 && s[0].is_finite() && s[1].is_finite()) {
                return Err(bad(path, format!("ModelPixelScale {:?} must be positive", &s[..2])));
            }
            // x = tx + (i − ti)·sx, y = ty − (j − tj)·sy
            (s[0], t[3] - t[0] * s[0], -s[1], t[4] + t[1] * s[1])
        }
        (_, _, Some(m)) if m.len() >= 16 => {
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(Error::Unsupported {
                    what: format!("{}: a rotated or sheared ModelTransformation", path.display()),
                    fix: "warp it north-up first (gdalwarp)".into(),
                });
            }
            (m[0], m[3], m[5], m[7])
        }
        _ => {
            return Err(bad(
                path,
                "GeoTIFF without ModelPixelScale + ModelTiepoint (tags 33550, 33922) or ModelTransformation (34264): not georeferenced",
            ))
        }
    };
    if !(a > 0.0 && d != 0.0 && a.is_finite() && d.is_finite() && b0.is_finite() && e0.is_finite()) {
        return Err(bad(path, "GeoTIFF georeference is degenerate (zero, negative or non-finite pixel size)"));
    }
    // GeoKeys: 1024 model type (1 projected, 2 geographic), 1025 raster type (1 area, 2
    // point), 2048 geographic CRS code, 3072 projected CRS code, 3076 projected linear unit.
    let keys: Vec<u64> = match dec.find_tag(Tag::GeoKeyDirectoryTag).map_err(terr)? {
        Some(v) => v.into_u64_vec().unwrap_or_default(),
        None => Vec::new(),
    };
    let key = |id: u64| keys.chunks(4).skip(1).find(|k| k.len() == 4 && k[0] == id && k[1] == 0).map(|k| k[3]);
    let unit_m = match key(3076) {
        None | Some(9001) => 1.0,
        Some(9002) => 0.3048,
        Some(9003) => 1200.0 / 3937.0,
        Some(u) => {
            return Err(Error::Unsupported {
                what: format!("{}: projected linear unit code {u}", path.display()),
                fix: "re-project it to metres".into(),
            })
        }
    };
    let crs = match (key(1024), key(3072), key(2048)) {
        (Some(1), Some(code), _) if code != 32767 => Crs::from_epsg(code as u32),
        (Some(1), _, _) => Crs::Projected { epsg: None },
        (Some(2), _, _) => Crs::Geographic,
        (None, Some(code), _) if code != 32767 => Crs::from_epsg(code as u32),
        (None, None, Some(_)) => Crs::Geographic,
        _ => Crs::Unknown,
    };
    let unit_m = if matches!(crs, Crs::Geographic) { 1.0 } else { unit_m };
    let pixel_is_area = key(1025) != Some(2);
    let nodata: Option<f64> = dec
        .get_tag_ascii_string(Tag::GdalNodata)
        .ok()
        .and_then(|s| s.trim().trim_end_matches('\0').trim().parse().ok());
    // Sample centres: pixel-is-area puts the model point at the cell's corner.
    let half = if pixel_is_area { 0.5 } else { 0.0 };
    let (dx, dy) = (a * unit_m, d.abs() * unit_m);
    let south_up = d > 0.0;
    let g = Grid {
        format: "GeoTIFF",
        cols: wu,
        rows: hu,
        x0: (b0 + half * a) * unit_m,
        y0: if south_up { (e0 + (hu as f64 - 1.0 + half) * d) * unit_m } else { (e0 + half * d) * unit_m },
        dx,
        dy,
        crs,
    };
    let w = pick(path, &g, choose)?;
    // The file's rows covering the window (a south-up file stores them mirrored).
    let (fr0, fr1) = if south_up { (hu - w.r1, hu - w.r0) } else { (w.r0, w.r1) };
    let (tw, th, across) = match dec.get_chunk_type() {
        ChunkType::Tile => {
            let tw = unsigned(&mut dec, Tag::TileWidth)?.unwrap_or(0) as usize;
            let th = unsigned(&mut dec, Tag::TileLength)?.unwrap_or(0) as usize;
            if tw == 0 || th == 0 {
                return Err(bad(path, "GeoTIFF tiles of zero size"));
            }
            (tw, th, wu.div_ceil(tw))
        }
        ChunkType::Strip => {
            let rps = unsigned(&mut dec, Tag::RowsPerStrip)?.unwrap_or(height as u64).clamp(1, height as u64) as usize;
            (wu, rps, 1)
        }
    };
    // A strip or tile decodes whole: one larger than the cap (a whole 20000² image in one
    // strip, say) is refused before it is decoded.
    let chunk_bytes = tw as u64 * th as u64 * spp as u64 * bytes_per;
    if chunk_bytes > MAX_CHUNK_BYTES {
        return Err(bad(
            path,
            format!(
                "one GeoTIFF {} of {tw}×{th} samples decodes to {}, more than the {} noe decodes at once; re-save the file tiled (gdal_translate -co TILED=YES)",
                if across > 1 || th < hu { "tile or strip" } else { "strip (the whole image)" },
                crate::files::human(chunk_bytes),
                crate::files::human(MAX_CHUNK_BYTES)
            ),
        ));
    }
    let mut vals = vec![f32::NAN; w.cols() * w.rows()];
    let mut voids = 0;
    for ty in fr0 / th..=(fr1 - 1) / th {
        for tx in w.c0 / tw..=(w.c1 - 1) / tw {
            let index = ty * across + tx;
            let chunk = chunk_f64(dec.read_chunk(index as u32).map_err(terr)?).ok_or_else(|| Error::Unsupported {
                what: format!("{}: GeoTIFF 64-bit integer samples", path.display()),
                fix: "use int16, uint16, int32, float32 or float64 samples".into(),
            })?;
            let (cw, ch) = (tw.min(wu - tx * tw), th.min(hu - ty * th));
            if chunk.len() < cw * ch * spp {
                return Err(bad(
                    path,
                    format!("GeoTIFF chunk {index} holds {} samples, {} expected", chunk.len(), cw * ch * spp),
                ));
            }
            for fr in (ty * th).max(fr0)..(ty * th + ch).min(fr1) {
                let row = if south_up { hu - 1 - fr } else { fr };
                for c in (tx * tw).max(w.c0)..(tx * tw + cw).min(w.c1) {
                    let v = chunk[((fr - ty * th) * cw + (c - tx * tw)) * spp];
                    vals[(row - w.r0) * w.cols() + (c - w.c0)] = if nodata == Some(v) || !v.is_finite() || v < -1e30 {
                        voids += 1;
                        f32::NAN
                    } else {
                        v as f32
                    };
                }
            }
        }
    }
    finish(path, &g, &w, vals, voids)
}

/// A decoded GeoTIFF chunk as f64 samples; `None` for 64-bit integers (not exact in f64).
fn chunk_f64(chunk: tiff::decoder::DecodingResult) -> Option<Vec<f64>> {
    use tiff::decoder::DecodingResult as D;
    Some(match chunk {
        D::U8(v) => v.into_iter().map(f64::from).collect(),
        D::U16(v) => v.into_iter().map(f64::from).collect(),
        D::U32(v) => v.into_iter().map(f64::from).collect(),
        D::I8(v) => v.into_iter().map(f64::from).collect(),
        D::I16(v) => v.into_iter().map(f64::from).collect(),
        D::I32(v) => v.into_iter().map(f64::from).collect(),
        D::F32(v) => v.into_iter().map(f64::from).collect(),
        D::F64(v) => v,
        _ => return None,
    })
}

/// ESRI ASCII grid: a header (ncols, nrows, xll/yll corner or center, cellsize, NODATA_value)
/// then rows from north to south. The whole file is checked; only the window is kept.
fn read_asc(path: &Path, b: &[u8], choose: impl FnOnce(&Grid) -> Result<Option<Window>>) -> Result<Dem> {
    let text = std::str::from_utf8(b).map_err(|_| bad(path, "not text: an ESRI ASCII grid is plain text"))?;
    let mut words = text.split_ascii_whitespace().peekable();
    let (mut ncols, mut nrows, mut cell) = (None, None, None);
    let (mut xll, mut yll, mut center) = (None, None, false);
    let mut nodata: Option<f64> = None;
    while let Some(w) = words.peek() {
        if w.parse::<f64>().is_ok() {
            break;
        }
        let key = words.next().unwrap_or_default().to_lowercase();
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
    if !(cs > 0.0 && cs.is_finite() && xll.is_finite() && yll.is_finite()) {
        return Err(bad(path, format!("cellsize = {cs}: must be > 0 (and the corner finite)")));
    }
    let (cols, rows) = (nc as usize, nr as usize);
    // Sample centres: a corner origin is half a cell outside the first sample.
    let off = if center { 0.0 } else { 0.5 * cs };
    let g = Grid {
        format: "ESRI ASCII grid",
        cols,
        rows,
        x0: xll + off,
        y0: yll + off + (rows - 1) as f64 * cs,
        dx: cs,
        dy: cs,
        crs: Crs::Unknown,
    };
    let w = pick(path, &g, choose)?;
    let mut data = Vec::with_capacity(w.cols() * w.rows());
    let (mut voids, mut k) = (0, 0usize);
    for word in words {
        if k >= cols * rows {
            return Err(bad(path, format!("more than the {cols}×{rows} samples the header declares")));
        }
        let v: f64 = word.parse().map_err(|_| bad(path, format!("sample {k} = `{word}` is not a number")))?;
        let (r, c) = (k / cols, k % cols);
        if r >= w.r0 && r < w.r1 && c >= w.c0 && c < w.c1 {
            if nodata == Some(v) || !v.is_finite() {
                voids += 1;
                data.push(f32::NAN);
            } else {
                data.push(v as f32);
            }
        }
        k += 1;
    }
    if k != cols * rows {
        return Err(bad(path, format!("{k} samples for a {cols}×{rows} grid")));
    }
    finish(path, &g, &w, data, voids)
}

/// Fills voids by repeated averaging of the valid 4-neighbours, inward from each void's edge
/// (a pass fills every void that touches valid data, from the values before the pass); a
/// grid with no valid sample is filled with 0. Work is proportional to voids × passes.
fn fill_voids(dem: &mut Dem) {
    if dem.voids == 0 {
        return;
    }
    let (c, r) = (dem.cols, dem.rows);
    let mut left: Vec<usize> = (0..dem.data.len()).filter(|&k| dem.data[k].is_nan()).collect();
    let mut fills = Vec::new();
    while !left.is_empty() {
        fills.clear();
        left.retain(|&k| {
            let (i, j) = (k / c, k % c);
            let (mut s, mut n) = (0.0f64, 0);
            let mut take = |kk: usize| {
                let v = dem.data[kk];
                if !v.is_nan() {
                    s += v as f64;
                    n += 1;
                }
            };
            if i > 0 {
                take(k - c);
            }
            if i + 1 < r {
                take(k + c);
            }
            if j > 0 {
                take(k - 1);
            }
            if j + 1 < c {
                take(k + 1);
            }
            if n > 0 {
                fills.push((k, (s / n as f64) as f32));
            }
            n == 0
        });
        if fills.is_empty() {
            left.iter().for_each(|&k| dem.data[k] = 0.0);
            break;
        }
        for &(k, v) in &fills {
            dem.data[k] = v;
        }
    }
}

impl Dem {
    /// The warning a window with voids deserves, with their share.
    pub fn void_warning(&self, path: &Path) -> Option<String> {
        (self.voids > 0).then(|| {
            format!(
                "noe: warning: {}: {} of the {}×{} samples read ({:.1} %) are voids (NoData), filled by repeated averaging of their valid neighbours{}",
                path.display(),
                self.voids,
                self.cols,
                self.rows,
                100.0 * self.voids as f64 / (self.cols * self.rows) as f64,
                if 2 * self.voids > self.cols * self.rows { ": most of this terrain is invented" } else { "" }
            )
        })
    }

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

    /// A summary for `noe terrain info`.
    pub fn info(&self) -> serde_json::Value {
        let (lo, hi) = self.min_max();
        serde_json::json!({
            "format": self.format,
            "cols": self.file.cols,
            "rows": self.file.rows,
            "crs": self.crs.describe(),
            "bounds_wsen": self.file.bounds(),
            "pixel_size": [self.dx, self.dy],
            "min_m": lo,
            "max_m": hi,
            "voids": self.voids,
            "voids_filled_by": "repeated averaging of the valid 4-neighbours, inward from each void's edge",
        })
    }
}
