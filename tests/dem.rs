//! DEM readers on the real files of ../shared/terrain (read in place, never copied).

mod common;

use std::path::PathBuf;

fn shared(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/terrain").join(rel)
}

/// A project scenario over the real DEMs, loaded from the project root as the README says
/// (its file path is root-relative).
fn load_from_root(name: &str, o: noe::problem::Overrides) -> noe::problem::Problem {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    std::env::set_current_dir(&root).unwrap();
    noe::problem::Problem::load(&root.join(format!("scenarios/{name}.toml")), o).unwrap()
}

/// The real DEMs live beside the checkout (../shared/terrain). Under CI=true they must be
/// there; elsewhere a test without them is skipped with the reason printed.
fn have_shared() -> bool {
    let dir = shared("");
    if dir.is_dir() {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and {} is missing", dir.display());
    }
    eprintln!("SKIPPED: {} is missing (the shared terrain files sit beside the checkout)", dir.display());
    false
}

#[test]
fn srtm_tile_georeference_and_mount_washington() {
    if !have_shared() {
        return;
    }
    let d = noe::terrain::dem::read(&shared("srtm/N44W072.hgt")).unwrap();
    assert_eq!((d.cols, d.rows, d.voids), (1201, 1201, 0));
    assert_eq!(d.bounds(), [-72.0, 44.0, -71.0, 45.0]);
    let (lo, hi) = d.min_max();
    assert_eq!((lo, hi), (115.0, 1908.0));
    // PROVENANCE.md: the maximum is at row 875, column 836 (Mount Washington).
    let k = d.data.iter().position(|&v| v == 1908.0).unwrap();
    assert_eq!((k / 1201, k % 1201), (875, 836));
}

#[test]
fn gzipped_full_resolution_tile() {
    if !have_shared() {
        return;
    }
    let d = noe::terrain::dem::read(&shared("srtm/S46W066.hgt.gz")).unwrap();
    assert_eq!((d.cols, d.rows), (3601, 3601));
    let (lo, hi) = d.min_max();
    assert_eq!((lo, hi), (-3.0, 146.0));
    assert_eq!(d.bounds(), [-66.0, -46.0, -65.0, -45.0]);
}

#[test]
fn esri_ascii_grid() {
    if !have_shared() {
        return;
    }
    let d = noe::terrain::dem::read(&shared("asc/jacksboro_fault_dem.asc")).unwrap();
    assert_eq!((d.cols, d.rows, d.voids), (403, 344, 0));
    let (lo, hi) = d.min_max();
    assert_eq!((lo, hi), (236.0, 1076.0));
}

#[test]
fn truncated_or_foreign_files_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("N44W072.hgt");
    std::fs::write(&short, vec![0u8; 1000]).unwrap();
    let e = noe::terrain::dem::read(&short).unwrap_err().to_string();
    assert!(e.contains("N44W072.hgt") && e.contains("1000 bytes") && e.contains("truncated"), "{e}");
    let asc = dir.path().join("x.asc");
    std::fs::write(&asc, "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4 5\n").unwrap();
    let e = noe::terrain::dem::read(&asc).unwrap_err().to_string();
    assert!(e.contains("x.asc") && e.contains("5 samples"), "{e}");
    let gz = dir.path().join("y.hgt.gz");
    std::fs::write(&gz, b"not gzip").unwrap();
    assert!(noe::terrain::dem::read(&gz).unwrap_err().to_string().contains("gzip"));
    let other = dir.path().join("z.png");
    std::fs::write(&other, b"png").unwrap();
    assert!(noe::terrain::dem::read(&other).unwrap_err().to_string().contains("DEM format"));
}

#[test]
fn voids_are_counted_and_filled() {
    let dir = tempfile::tempdir().unwrap();
    let asc = dir.path().join("v.asc");
    std::fs::write(
        &asc,
        "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 10\nNODATA_value -9999\n1 1 1\n1 -9999 1\n1 1 1\n",
    )
    .unwrap();
    let d = noe::terrain::dem::read(&asc).unwrap();
    assert_eq!(d.voids, 1);
    assert_eq!(d.data[4], 1.0);
}

#[test]
fn geotiffs_of_every_sample_format_in_the_shared_set() {
    if !have_shared() {
        return;
    }
    // (file, cols, rows, min, max, voids) as PROVENANCE.md lists them.
    for (f, c, r, lo, hi, voids) in [
        ("geotiff/pysheds_dem.tif", 367, 359, 147.0, 298.0, 0),
        ("geotiff/dem-hills.tiff", 333, 218, 138.29, 168.00, 949),
        ("geotiff/terra_elev_luxembourg.tif", 95, 90, 141.0, 547.0, 3942),
        ("geotiff/ETOPO1_Ice_g_geotiff.resampled-1deg.tif", 361, 181, -9200.0, 5855.0, 0),
        ("geotiff/davosdorf.tif", 559, 495, 1535.9, 2843.1, 0),
    ] {
        let d = noe::terrain::dem::read(&shared(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!((d.cols, d.rows, d.voids), (c, r, voids), "{f}");
        let (a, b) = d.min_max();
        // PROVENANCE.md rounds to 0.1 m or 0.01 m; voids are filled from their neighbours,
        // so the range stays inside the data's.
        assert!((a as f64 - lo).abs() < 0.06 && (b as f64 - hi).abs() < 0.06, "{f}: {a}..{b}");
    }
    // pysheds_dem.tif: 3″ cells, geographic.
    let d = noe::terrain::dem::read(&shared("geotiff/pysheds_dem.tif")).unwrap();
    assert_eq!(d.crs, noe::terrain::dem::Crs::Geographic);
    assert!((d.dx - 1.0 / 1200.0).abs() < 1e-12);
}

#[test]
fn dted_level2_gzipped() {
    if !have_shared() {
        return;
    }
    let d = noe::terrain::dem::read(&shared("dted/e015_n42.dt2.gz")).unwrap();
    assert_eq!((d.cols, d.rows, d.voids), (3601, 3601, 0));
    assert_eq!(d.bounds(), [15.0, 42.0, 16.0, 43.0]);
    assert_eq!(d.min_max(), (-4.0, 114.0));
    // A truncated copy is refused with the sizes.
    let dir = tempfile::tempdir().unwrap();
    let raw = {
        use std::io::Read;
        let mut v = Vec::new();
        flate2::read::GzDecoder::new(std::fs::File::open(shared("dted/e015_n42.dt2.gz")).unwrap())
            .read_to_end(&mut v)
            .unwrap();
        v
    };
    let cut = dir.path().join("cut.dt2");
    std::fs::write(&cut, &raw[..raw.len() / 2]).unwrap();
    let e = noe::terrain::dem::read(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.dt2") && e.contains("truncated"), "{e}");
}

#[test]
fn case3_on_real_terrain_loads_in_the_local_frame() {
    if !have_shared() {
        return;
    }
    // Run from the project root, as the README says; the file path is root-relative.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    std::env::set_current_dir(&root).unwrap();
    let pb = noe::problem::Problem::load(&root.join("scenarios/coordinated-arrival.toml"), Default::default()).unwrap();
    let (lo, hi) = pb.terrain.min_max();
    // pysheds_dem.tif spans 147…298 m = 482…978 ft; this 5 km window lies inside that.
    assert!(lo > 482.0 - 1e-6 && hi < 978.0 + 1e-6 && hi > lo, "{lo}..{hi} ft");
    let text = std::fs::read_to_string(root.join("scenarios/coordinated-arrival.toml"))
        .unwrap()
        .replace("pysheds_dem.tif", "missing.tif");
    let e = noe::scenario::Scenario::parse(&text, std::path::Path::new("x.toml")).unwrap_err().to_string();
    assert!(e.contains("missing.tif") && e.contains("not found"), "{e}");
    // An origin that puts the starts off the tile (its north edge is 32.82° N): the first
    // vehicle's start is named.
    let text = std::fs::read_to_string(root.join("scenarios/coordinated-arrival.toml"))
        .unwrap()
        .replace("origin = [32.55, -97.45]", "origin = [32.95, -97.45]");
    let s = noe::scenario::Scenario::parse(&text, std::path::Path::new("far.toml")).unwrap();
    let e = noe::problem::Problem::new(s, Default::default()).unwrap_err().to_string();
    assert!(
        e.contains("far.toml") && e.contains("vehicles[0].start") && e.contains("lies off") && e.contains("origin"),
        "{e}"
    );
    // Starts and targets on the tile, but a margin that takes the region off it.
    let text = std::fs::read_to_string(root.join("scenarios/coordinated-arrival.toml"))
        .unwrap()
        .replace("margin = 3000.0", "margin = 90000.0");
    let s = noe::scenario::Scenario::parse(&text, std::path::Path::new("wide.toml")).unwrap();
    let e = noe::problem::Problem::new(s, Default::default()).unwrap_err().to_string();
    assert!(e.contains("wide.toml") && e.contains("terrain.margin = 90000") && e.contains("partly off"), "{e}");
}

/// The window a reader decodes is exactly the same samples as the whole file's decode cut
/// to that window: hgt rows, DTED records, GeoTIFF tiles (pysheds, 16×16) and strips (Davos,
/// 3 rows each; Luxembourg, LZW).
#[test]
fn windowed_reads_equal_the_whole_file_cut_to_the_window() {
    if !have_shared() {
        return;
    }
    for f in [
        "srtm/N44W072.hgt",
        "dted/e015_n42.dt2.gz",
        "geotiff/pysheds_dem.tif",
        "geotiff/davosdorf.tif",
        "geotiff/ETOPO1_Ice_g_geotiff.resampled-1deg.tif",
    ] {
        let full = noe::terrain::dem::read(&shared(f)).unwrap();
        let w = noe::terrain::dem::Window { c0: 37, c1: 37 + 61, r0: 23, r1: 23 + 45 };
        let part = noe::terrain::dem::read_window(&shared(f), |_| Ok(Some(w))).unwrap();
        assert_eq!((part.cols, part.rows), (61, 45), "{f}");
        assert_eq!(part.file, full.file, "{f}");
        assert!(
            (part.x0 - (full.x0 + 37.0 * full.dx)).abs() < 1e-9 && (part.y0 - (full.y0 - 23.0 * full.dy)).abs() < 1e-9
        );
        for r in 0..45 {
            for c in 0..61 {
                assert_eq!(part.data[r * 61 + c], full.data[(r + 23) * full.cols + c + 37], "{f} ({r}, {c})");
            }
        }
    }
}

/// A small GeoTIFF written with the tiff crate's encoder: f32 samples from `h(col, row)`,
/// Deflate, georeferenced by `georef` (tag, values) and GeoKeys.
fn synthetic_geotiff(
    path: &std::path::Path,
    (w, h): (u32, u32),
    height: impl Fn(u32, u32) -> f32,
    georef: &[(u16, Vec<f64>)],
    geokeys: &[u16],
) {
    use tiff::encoder::{colortype::Gray32Float, compression::Deflate, TiffEncoder};
    use tiff::tags::Tag;
    let data: Vec<f32> = (0..h).flat_map(|r| (0..w).map(move |c| (r, c))).map(|(r, c)| height(c, r)).collect();
    let file = std::fs::File::create(path).unwrap();
    let mut enc = TiffEncoder::new(file).unwrap();
    let mut img = enc.new_image_with_compression::<Gray32Float, _>(w, h, Deflate::default()).unwrap();
    for (tag, v) in georef {
        img.encoder().write_tag(Tag::Unknown(*tag), &v[..]).unwrap();
    }
    img.encoder().write_tag(Tag::Unknown(34735), geokeys).unwrap();
    img.write_data(&data).unwrap();
}

const UTM_SCENARIO: &str = r#"
units = "ft"
[cost]
K = 0.1
W = 810000.0
h_scale = 100.0
[terrain]
kind = "file"
file = "FILE"
origin = [32.55, -97.45]
spacing = 100.0
margin = 1000.0
[[vehicles]]
start = [0.0, 0.0]
target = [3000.0, 2000.0]
speed = 80.0
"#;

/// A UTM (EPSG:32614) GeoTIFF georeferenced by ModelTransformation, Deflate, float32, over a
/// plane h = 200 + 0.01 (E − E₀) + 0.02 (N − N₀) m: the scenario's origin given as lat/lon
/// lands on the transverse-Mercator point of that lat/lon, heights become feet, and local
/// north is true north (1000 m north moves the UTM point 1000 m × the scale factor, turned
/// by the meridian convergence).
#[test]
fn utm_geotiff_with_model_transformation_maps_into_the_local_frame() {
    use noe::geo::TransverseMercator;
    let dir = tempfile::tempdir().unwrap();
    let tif = dir.path().join("utm.tif");
    let tm = TransverseMercator::utm(14, true);
    let (e_o, n_o) = tm.forward(32.55, -97.45);
    // 30 m pixels, upper-left corner 3 km west and north of the origin.
    let (e_ul, n_ul) = ((e_o - 3000.0).floor(), (n_o + 3000.0).floor());
    let plane = |e: f64, n: f64| 200.0 + 0.01 * (e - e_o) + 0.02 * (n - n_o);
    let xform = vec![30.0, 0.0, 0.0, e_ul, 0.0, -30.0, 0.0, n_ul, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    // GeoKeys: version 1.1.0, 3 keys: model type projected, raster pixel-is-area, EPSG:32614.
    let keys = [1u16, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32614];
    synthetic_geotiff(
        &tif,
        (200, 200),
        |c, r| plane(e_ul + 30.0 * (c as f64 + 0.5), n_ul - 30.0 * (r as f64 + 0.5)) as f32,
        &[(34264, xform)],
        &keys,
    );
    let d = noe::terrain::dem::read(&tif).unwrap();
    assert!(matches!(d.crs, noe::geo::Crs::Utm { zone: 14, north: true, epsg: 32614 }), "{:?}", d.crs);
    let text = UTM_SCENARIO.replace("FILE", tif.to_str().unwrap());
    let s = noe::scenario::Scenario::parse(&text, std::path::Path::new("utm.toml")).unwrap();
    let pb = noe::problem::Problem::new(s, Default::default()).unwrap();
    let frame = pb.terrain.frame.as_ref().expect("a DEM-backed terrain has its frame");
    let (e, n) = frame.to_dem(0.0, 0.0);
    assert!((e - e_o).abs() < 1e-6 && (n - n_o).abs() < 1e-6, "origin at ({e}, {n}), expected ({e_o}, {n_o})");
    // f32 samples of ~200 m carry 1.5e-5 m; bilinear is exact on a plane.
    let h0 = pb.terrain.height(0.0, 0.0).unwrap() * 0.3048;
    assert!((h0 - 200.0).abs() < 1e-3, "{h0}");
    for (x, y) in [(2500.0, 1700.0), (-900.0, 2900.0), (3900.0, -800.0)] {
        let (e, n) = frame.to_dem(x, y);
        let h = pb.terrain.height(x, y).unwrap() * 0.3048;
        assert!((h - plane(e, n)).abs() < 2e-3, "({x}, {y}): {h} vs {}", plane(e, n));
    }
    let (e1, n1) = frame.to_dem(1000.0 / 0.3048, 0.0);
    let (de, dn) = (e1 - e_o, n1 - n_o);
    let k = de.hypot(dn) / 1000.0;
    let gamma = de.atan2(dn).to_degrees();
    // Scale factor and convergence Δλ = 1.55° east of zone 14's central meridian (99° W) at
    // 32.55° N: k ≈ 0.9996 (1 + (Δλ cos φ)²/2) = 0.99986, and true north lies γ ≈ Δλ sin φ
    // = 0.834° west of grid north (the series' higher terms are below 1e-5 and 0.002°).
    assert!((k - 0.99986).abs() < 1e-5, "k = {k}");
    assert!((gamma + 0.834).abs() < 0.002, "γ = {gamma}°");
    // GeoJSON: lon/lat; back through the frame.
    let (lat, lon) = frame.to_geographic(0.0, 0.0).unwrap();
    assert!((lat - 32.55).abs() < 1e-12 && (lon + 97.45).abs() < 1e-12);
}

/// A projected CRS noe cannot invert (Davos, CH1903/LV03, EPSG:21781): the origin is a
/// projected point, local x is grid north; a lat/lon origin is refused with the fix.
#[test]
fn projected_dem_takes_a_projected_origin() {
    if !have_shared() {
        return;
    }
    let f = shared("geotiff/davosdorf.tif");
    let d = noe::terrain::dem::read(&f).unwrap();
    assert_eq!(d.crs, noe::geo::Crs::Projected { epsg: Some(21781) });
    let text = UTM_SCENARIO
        .replace("FILE", f.to_str().unwrap())
        .replace("origin = [32.55, -97.45]", "origin_projected = [781000.0, 187000.0]")
        .replace("units = \"ft\"", "units = \"m\"")
        .replace("target = [3000.0, 2000.0]", "target = [1000.0, 800.0]");
    let s = noe::scenario::Scenario::parse(&text, std::path::Path::new("davos.toml")).unwrap();
    let pb = noe::problem::Problem::new(s, Default::default()).unwrap();
    for (x, y) in [(0.0, 0.0), (700.0, -300.0), (1500.0, 1800.0)] {
        let want = d.bilinear(781000.0 + y, 187000.0 + x).unwrap();
        let got = pb.terrain.height(x, y).unwrap();
        // Grid samples are the DEM's bilinear values exactly; between them the B-spline
        // differs from bilinear by the curvature of the 10 m data (tens of cm on alpine slopes).
        assert!((got - want).abs() < 3.0, "({x}, {y}): {got} vs {want}");
    }
    assert_eq!(pb.terrain.frame.as_ref().unwrap().output_crs(), noe::geo::Crs::Projected { epsg: Some(21781) });
    let bad = text.replace("origin_projected = [781000.0, 187000.0]", "origin = [46.8, 9.83]");
    let s = noe::scenario::Scenario::parse(&bad, std::path::Path::new("davos.toml")).unwrap();
    let e = noe::problem::Problem::new(s, Default::default()).unwrap_err().to_string();
    assert!(e.contains("origin_projected") && e.contains("EPSG:21781"), "{e}");
}

/// A minimal little-endian TIFF: one strip, the given entries (tag, type, value) sorted.
fn tiny_tiff(entries: &[(u16, u16, u32)], payload: &[u8]) -> Vec<u8> {
    let mut e: Vec<(u16, u16, u32)> = entries.to_vec();
    e.sort();
    let ifd_len = 2 + 12 * e.len() + 4;
    let data_at = 8 + ifd_len as u32;
    let mut b = b"II*\0".to_vec();
    b.extend(8u32.to_le_bytes());
    b.extend((e.len() as u16).to_le_bytes());
    for (tag, ty, v) in e {
        let v = if tag == 273 { data_at } else { v };
        b.extend(tag.to_le_bytes());
        b.extend(ty.to_le_bytes());
        b.extend(1u32.to_le_bytes());
        if ty == 3 {
            b.extend((v as u16).to_le_bytes());
            b.extend([0, 0]);
        } else {
            b.extend(v.to_le_bytes());
        }
    }
    b.extend(0u32.to_le_bytes());
    b.extend(payload);
    b
}

fn header(w: u32, h: u32, compression: u32, bits: u32, format: u32, bytes: u32) -> Vec<(u16, u16, u32)> {
    vec![
        (256, 4, w),
        (257, 4, h),
        (258, 3, bits),
        (259, 3, compression),
        (262, 3, 1),
        (273, 4, 0),
        (277, 3, 1),
        (278, 4, h),
        (279, 4, bytes),
        (339, 3, format),
    ]
}

#[test]
fn geotiff_headers_that_lie_are_refused_before_any_sample_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let case = |name: &str, bytes: Vec<u8>| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        noe::terrain::dem::read(&p).unwrap_err().to_string()
    };
    // 10⁶ × 10⁶ int16 (2 TB): refused from the header alone.
    let e = case("huge.tif", tiny_tiff(&header(1_000_000, 1_000_000, 1, 16, 2, u32::MAX), &[0; 64]));
    assert!(e.contains("huge.tif") && e.contains("1000000×1000000") && e.contains("corrupt"), "{e}");
    // 20000 × 20000 uncompressed in a 200-byte file.
    let e = case("short.tif", tiny_tiff(&header(20_000, 20_000, 1, 16, 2, 800_000_000), &[0; 64]));
    assert!(e.contains("short.tif") && e.contains("truncated"), "{e}");
    // JPEG compression (7) and 64-bit integer samples are named, with the fix.
    let e = case("jpeg.tif", tiny_tiff(&header(4, 4, 7, 16, 2, 32), &[0; 32]));
    assert!(e.contains("jpeg.tif") && e.contains("compression 7") && e.contains("Deflate"), "{e}");
    // Not georeferenced.
    let e = case("plain.tif", tiny_tiff(&header(4, 4, 1, 16, 2, 32), &[0; 32]));
    assert!(e.contains("plain.tif") && e.contains("not georeferenced"), "{e}");
    // Not a TIFF at all.
    let e = case("text.tif", b"hello, not a tiff".to_vec());
    assert!(e.contains("text.tif") && e.contains("GeoTIFF"), "{e}");
}

/// Smoothing keeps the mean of a grid and lowers its steepest slope: a Gaussian hill of σ_h
/// blurred by σ_s becomes one of σ' = √(σ_h² + σ_s²) with amplitude (σ_h/σ')², so its peak
/// slope falls by σ_h³/σ'³ (0.86 for the 1200 ft hill and σ_s = 400 ft).
#[test]
fn smoothing_lowers_slopes_and_keeps_the_mean() {
    let pb = noe::problem::Problem::load(
        &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/coordinated-arrival-hills.toml"),
        Default::default(),
    )
    .unwrap();
    let t = &pb.terrain;
    let s = t.smoothed(400.0).unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean(&s.heights) - mean(&t.heights)).abs() < 0.02 * mean(&t.heights).abs().max(1.0));
    let steep = |t: &noe::terrain::Terrain| {
        let mut m = 0.0f64;
        for ix in 1..t.nx - 1 {
            for iy in 1..t.ny - 1 {
                let q = t.sample(t.x0 + ix as f64 * t.dx, t.y0 + iy as f64 * t.dy).unwrap();
                m = m.max(q.hx.hypot(q.hy));
            }
        }
        m
    };
    let ratio = steep(&s) / steep(t);
    assert!(ratio < 0.9 && ratio > 0.7, "{ratio}");
}

/// The smoothing is a separable Gaussian truncated at 3σ with its edges renormalised: it
/// equals, to the bit, a direct per-sample sum in tap order (the reference below), on a
/// grid with dx ≠ dy, nx ≠ ny, and a σ whose taps reach past both edges.
#[test]
fn smoothing_equals_the_direct_separable_sum_to_the_bit() {
    let (nx, ny, dx, dy) = (37, 23, 40.0, 25.0);
    let heights: Vec<f64> =
        (0..nx * ny).map(|k| ((k / ny) as f64 * 0.37).sin() * 300.0 + ((k % ny) as f64 * 0.71).cos() * 120.0).collect();
    let t = noe::terrain::Terrain::from_grid(0.0, 0.0, dx, dy, nx, ny, heights.clone(), "test").unwrap();
    let direct = |sigma: f64| -> Vec<f64> {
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
        let mut h = heights.clone();
        for ix in 0..nx {
            let row = blur(ny, dy, &|iy| heights[ix * ny + iy]);
            h[ix * ny..(ix + 1) * ny].copy_from_slice(&row);
        }
        let mut out = h.clone();
        for iy in 0..ny {
            let col = blur(nx, dx, &|ix| h[ix * ny + iy]);
            for ix in 0..nx {
                out[ix * ny + iy] = col[ix];
            }
        }
        out
    };
    // 30 ft: a tap or two; 100 ft: 8–12 taps; 400 ft: more than both sides of the grid.
    for sigma in [30.0, 100.0, 400.0] {
        let (got, want) = (t.smoothed(sigma).unwrap().heights, direct(sigma));
        let differ = got.iter().zip(&want).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "σ = {sigma}: {differ} of {} samples differ", got.len());
    }
}

/// A region too large for one grid gets a coarser spacing (both backends use it), decided
/// before anything is allocated; one that would need more than 4× the spacing is refused.
#[test]
fn a_region_past_the_grid_limits_is_downsampled_or_refused() {
    let text = std::fs::read_to_string(
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/coordinated-arrival-hills.toml"),
    )
    .unwrap()
    .replace("spacing = 100.0", "spacing = 1.0");
    let s = noe::scenario::Scenario::parse(&text, std::path::Path::new("big.toml")).unwrap();
    let (x0, x1, y0, y1) = s.region();
    // 11000 ft square at 1 ft: 1.2e8 samples, past the 2^24 cap; the spacing that fits is
    // within 1 % of the cap.
    let (sp, nx, ny) = noe::terrain::build::grid_spacing(&s, x0, x1, y0, y1).unwrap();
    let cap = noe::terrain::build::MAX_GRID_SAMPLES;
    assert!(nx * ny <= cap && nx * ny * 102 >= cap * 100, "{nx}×{ny}");
    assert!(nx.max(ny) <= noe::scenario::MAX_GRID_SIDE);
    assert!(sp > 2.5 && sp < 3.0, "{sp}");
    // A long thin region meets the side limit first.
    let (sp, nx, _) = noe::terrain::build::grid_spacing(&s, x0, x1, y0, y1 - 10000.0).unwrap();
    assert!(nx <= noe::scenario::MAX_GRID_SIDE && nx >= noe::scenario::MAX_GRID_SIDE - 1 && sp > 1.0, "{nx} {sp}");
    // At 0.1 ft the grid would have to be 27× coarser: refused with the spacing that fits.
    let fine = noe::scenario::Scenario::parse(
        &text.replace("spacing = 1.0", "spacing = 0.1"),
        std::path::Path::new("fine.toml"),
    )
    .unwrap();
    let e = noe::terrain::build::grid_spacing(&fine, x0, x1, y0, y1).unwrap_err().to_string();
    assert!(e.contains("terrain.spacing") && e.contains("set terrain.spacing ≥ 0.6"), "{e}");
}

/// GeoJSON over a georeferenced terrain carries [lon, lat, h m]: case 3's start 10000 ft
/// north and east of the origin (32.55 N, 97.45 W) lies 3048 m / M north and 3048 m /
/// (N cos φ) east of it.
#[test]
fn geojson_on_real_terrain_is_lon_lat() {
    if !have_shared() {
        return;
    }
    let pb = load_from_root("coordinated-arrival", Default::default());
    let pt = |x: f64, y: f64| noe::kernel::TracePoint { t: 0.0, vehicle: 0, x, y, h: 700.0, psi: 0.0 };
    let paths = [noe::output::paths::Path2 {
        vehicle: 0,
        alone: false,
        arrival: 62.5,
        points: vec![pt(10000.0, 10000.0), pt(15000.0, 10000.0)],
    }];
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("t.geojson");
    noe::output::report::write_geojson(&f, &pb, &paths).unwrap();
    let gj: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    let c = &gj["features"][0]["geometry"]["coordinates"][0];
    let (m, n) = noe::geo::radii(32.55);
    let lat = 32.55 + (3048.0 / m).to_degrees();
    let lon = -97.45 + (3048.0 / (n * 32.55f64.to_radians().cos())).to_degrees();
    assert!((c[0].as_f64().unwrap() - lon).abs() < 1e-9 && (c[1].as_f64().unwrap() - lat).abs() < 1e-9, "{c}");
    assert!((c[2].as_f64().unwrap() - 700.0 * 0.3048).abs() < 1e-9);
    assert!(gj["coordinate_system"].as_str().unwrap().contains("EPSG:4326"));
    assert!(gj.get("crs").is_none(), "RFC 7946 lon/lat carries no crs member");
}

/// Every sample format the issue names (int16, uint16, int32, float32, float64) under every
/// compression (none, LZW, Deflate, PackBits), in strips of 7 rows, georeferenced by
/// tiepoint + scale: read back exactly, whole and windowed, with the NoData value counted.
#[test]
fn geotiff_sample_formats_and_compressions_round_trip() {
    use tiff::encoder::colortype::{Gray16, Gray32Float, Gray64Float, GrayI16, GrayI32};
    use tiff::encoder::compression::{Deflate, Lzw, Packbits, Uncompressed};
    use tiff::encoder::TiffEncoder;
    use tiff::tags::Tag;
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (23u32, 19u32);
    let value = |c: u32, r: u32| (100 + 3 * c + 7 * r) as f64;
    macro_rules! write_one {
        ($name:expr, $ct:ty, $ty:ty, $comp:expr) => {{
            let p = dir.path().join($name);
            let mut data: Vec<$ty> = (0..h).flat_map(|r| (0..w).map(move |c| value(c, r) as $ty)).collect();
            data[5] = 9 as $ty; // NoData at (row 0, column 5)
            let mut enc = TiffEncoder::new(std::fs::File::create(&p).unwrap()).unwrap();
            let mut img = enc.new_image_with_compression::<$ct, _>(w, h, $comp).unwrap();
            img.rows_per_strip(7).unwrap();
            img.encoder().write_tag(Tag::Unknown(33550), &[0.5f64, 0.25, 0.0][..]).unwrap();
            img.encoder().write_tag(Tag::Unknown(33922), &[0.0f64, 0.0, 0.0, 10.0, 50.0, 0.0][..]).unwrap();
            img.encoder().write_tag(Tag::Unknown(34735), &[1u16, 1, 0, 1, 1024, 0, 1, 2][..]).unwrap();
            img.encoder().write_tag(Tag::Unknown(42113), "9").unwrap();
            img.write_data(&data).unwrap();
            p
        }};
    }
    let mut files = Vec::new();
    for (k, comp) in ["none", "lzw", "deflate", "packbits"].iter().enumerate() {
        macro_rules! all {
            ($c:expr) => {{
                files.push(write_one!(format!("i16-{comp}.tif"), GrayI16, i16, $c));
                files.push(write_one!(format!("u16-{comp}.tif"), Gray16, u16, $c));
                files.push(write_one!(format!("i32-{comp}.tif"), GrayI32, i32, $c));
                files.push(write_one!(format!("f32-{comp}.tif"), Gray32Float, f32, $c));
                files.push(write_one!(format!("f64-{comp}.tif"), Gray64Float, f64, $c));
            }};
        }
        match k {
            0 => all!(Uncompressed),
            1 => all!(Lzw),
            2 => all!(Deflate::default()),
            _ => all!(Packbits),
        }
    }
    assert_eq!(files.len(), 20);
    for f in &files {
        let d = noe::terrain::dem::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!((d.cols, d.rows, d.voids), (w as usize, h as usize, 1), "{}", f.display());
        // Pixel-is-area: the first sample centre is half a cell in from the tiepoint corner.
        assert!((d.x0 - 10.25).abs() < 1e-12 && (d.y0 - 49.875).abs() < 1e-12, "{}", f.display());
        for r in 0..h {
            for c in 0..w {
                if (r, c) != (0, 5) {
                    assert_eq!(d.data[(r * w + c) as usize] as f64, value(c, r), "{} ({r}, {c})", f.display());
                }
            }
        }
        // The NoData sample is filled from its neighbours (row 0: left, right, below).
        let fill = (value(4, 0) + value(6, 0) + value(5, 1)) / 3.0;
        assert!((d.data[5] as f64 - fill).abs() < 1e-4, "{}: {}", f.display(), d.data[5]);
        let win = noe::terrain::dem::Window { c0: 3, c1: 17, r0: 6, r1: 16 };
        let part = noe::terrain::dem::read_window(f, |_| Ok(Some(win))).unwrap();
        for r in 0..10 {
            for c in 0..14 {
                assert_eq!(part.data[r * 14 + c] as f64, value(c as u32 + 3, r as u32 + 6), "{} window", f.display());
            }
        }
    }
}

/// Case 3 over the real DEM, both models, a small GA: vehicle 2 arrives 2.00 ± 0.02 s after
/// vehicle 1, both within 1 ft of the target (PROBLEM.md §9's case 3).
#[test]
fn case3_on_real_terrain_is_solved_by_both_models() {
    if !have_shared() {
        return;
    }
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::{plan, Options, Select};
    for model in [noe::scenario::Model::Simplified, noe::scenario::Model::Ltp] {
        let pb =
            load_from_root("coordinated-arrival", noe::problem::Overrides { model: Some(model), ..Default::default() });
        let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
        let opts = Options {
            seed: 2,
            population: 1024,
            generations: 6,
            select: Select::Paper,
            polish: 2,
            ga_coarsen: 8,
            islands: 8,
            screen: 16,
            patience: 4,
            deadline: None,
            prune: true,
            homotopy: true,
            rough_first: false,
            w_continuation: true,
        };
        let seeds: Vec<Vec<f64>> =
            noe::problem::value::decoupled_genes(&pb, &noe::problem::value::fields(&pb)).into_iter().collect();
        let r = plan(&pb, &mut ev, &opts, &seeds, |_| {}).unwrap();
        let o = &r.outcome;
        assert!(r.feasible, "{model:?}: {o:?}");
        assert!((o.arrival[1] - o.arrival[0] - 2.0).abs() <= 0.02, "{model:?}: {:?}", o.arrival);
        assert!(o.miss[0] <= 1.0 && o.miss[1] <= 1.0, "{model:?}: {:?}", o.miss);
    }
}

/// The alone search scans its one unknown (`search::scan`): over a real mountain tile every
/// seed gives the same alone path, it arrives, and its cost is T(start) to within the
/// isotropic LTP ground speed's error, (1 + |∇h|²)^(1/4) − 1: 2.2 % at a slope of 0.3.
#[test]
fn the_alone_scan_gives_one_answer_for_every_seed_near_the_value_function() {
    if !have_shared() {
        return;
    }
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::{plan, Select};
    let pb = load_from_root("mountain-white", Default::default());
    let fields = noe::problem::value::fields(&pb);
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    for i in 0..2 {
        let single = pb.alone(i).unwrap();
        let start = pb.scenario.vehicles[i].start;
        let t_start = fields[i].at(start[0], start[1]);
        let mut c1 = Vec::new();
        for seed in [1, 2] {
            let opts = common::search_options(seed, 256, 12, Select::Cost, 2, 8, true);
            let r = plan(&single, &mut ev, &opts, &[], |_| {}).unwrap();
            assert!(r.feasible && r.outcome.arrived[0], "vehicle {i} seed {seed}: {:?}", r.outcome);
            c1.push(r.outcome.c1);
        }
        assert_eq!(c1[0].to_bits(), c1[1].to_bits(), "vehicle {i}: {c1:?}");
        assert!((c1[0] / t_start - 1.0).abs() < 0.022, "vehicle {i}: c1 {} against T(start) {t_start}", c1[0]);
    }
}
