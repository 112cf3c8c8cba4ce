//! DEM readers on the real files of ../shared/terrain (read in place, never copied).

use std::path::PathBuf;

fn shared(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/terrain").join(rel)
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
    let d = noe::dem::read(&shared("srtm/N44W072.hgt")).unwrap();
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
    let d = noe::dem::read(&shared("srtm/S46W066.hgt.gz")).unwrap();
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
    let d = noe::dem::read(&shared("asc/jacksboro_fault_dem.asc")).unwrap();
    assert_eq!((d.cols, d.rows, d.voids), (403, 344, 0));
    let (lo, hi) = d.min_max();
    assert_eq!((lo, hi), (236.0, 1076.0));
}

#[test]
fn truncated_or_foreign_files_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("N44W072.hgt");
    std::fs::write(&short, vec![0u8; 1000]).unwrap();
    let e = noe::dem::read(&short).unwrap_err().to_string();
    assert!(e.contains("N44W072.hgt") && e.contains("1000 bytes") && e.contains("truncated"), "{e}");
    let asc = dir.path().join("x.asc");
    std::fs::write(&asc, "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4 5\n").unwrap();
    let e = noe::dem::read(&asc).unwrap_err().to_string();
    assert!(e.contains("x.asc") && e.contains("5 samples"), "{e}");
    let gz = dir.path().join("y.hgt.gz");
    std::fs::write(&gz, b"not gzip").unwrap();
    assert!(noe::dem::read(&gz).unwrap_err().to_string().contains("gzip"));
    let other = dir.path().join("z.png");
    std::fs::write(&other, b"png").unwrap();
    assert!(noe::dem::read(&other).unwrap_err().to_string().contains("DEM format"));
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
    let d = noe::dem::read(&asc).unwrap();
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
        let d = noe::dem::read(&shared(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!((d.cols, d.rows, d.voids), (c, r, voids), "{f}");
        let (a, b) = d.min_max();
        // PROVENANCE.md rounds to 0.1 m or 0.01 m; voids are filled from their neighbours,
        // so the range stays inside the data's.
        assert!((a as f64 - lo).abs() < 0.06 && (b as f64 - hi).abs() < 0.06, "{f}: {a}..{b}");
    }
    // pysheds_dem.tif: 3″ cells, geographic.
    let d = noe::dem::read(&shared("geotiff/pysheds_dem.tif")).unwrap();
    assert_eq!(d.crs, noe::dem::Crs::Geographic);
    assert!((d.dx - 1.0 / 1200.0).abs() < 1e-12);
}

#[test]
fn dted_level2_gzipped() {
    if !have_shared() {
        return;
    }
    let d = noe::dem::read(&shared("dted/e015_n42.dt2.gz")).unwrap();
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
    let e = noe::dem::read(&cut).unwrap_err().to_string();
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
    let pb =
        noe::problem::Problem::load(&root.join("scenarios/coordinated-arrival-real.toml"), Default::default()).unwrap();
    let (lo, hi) = pb.terrain.min_max();
    // pysheds_dem.tif spans 147…298 m = 482…978 ft; this 5 km window lies inside that.
    assert!(lo > 482.0 - 1e-6 && hi < 978.0 + 1e-6 && hi > lo, "{lo}..{hi} ft");
    let text = std::fs::read_to_string(root.join("scenarios/coordinated-arrival-real.toml"))
        .unwrap()
        .replace("pysheds_dem.tif", "missing.tif");
    let e = noe::scenario::Scenario::parse(&text, std::path::Path::new("x.toml")).unwrap_err().to_string();
    assert!(e.contains("missing.tif") && e.contains("not found"), "{e}");
}
