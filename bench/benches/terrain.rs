//! Large real tiles (criterion): a full 3601×3601 1″ tile, gzipped (SRTM S46W066, DTED
//! e015_n42), opened, cropped to a scenario's region and resampled into its local frame:
//! `Problem::load` of scenarios/large-tile-*.toml, the path `noe plan` takes. Also the whole
//! tile decoded (`noe terrain info FILE`). Needs ../shared/terrain beside the checkout.

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use noe::problem::{Overrides, Problem};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bench(c: &mut Criterion) {
    if !root().join("../shared/terrain").is_dir() {
        eprintln!("SKIPPED: ../shared/terrain is missing (the large tiles live there)");
        return;
    }
    // Scenario paths are relative to the project root.
    std::env::set_current_dir(root()).unwrap();
    let mut g = c.benchmark_group("large-tile");
    g.sample_size(10);
    for name in ["large-tile-srtm1", "large-tile-dted2"] {
        let path = root().join("scenarios").join(format!("{name}.toml"));
        g.bench_function(format!("{name}/open-crop-resample"), |b| {
            b.iter(|| Problem::load(&path, Overrides::default()).unwrap())
        });
    }
    for f in ["srtm/S46W066.hgt.gz", "dted/e015_n42.dt2.gz"] {
        let p = root().join("../shared/terrain").join(f);
        g.bench_function(format!("{}/decode-whole", Path::new(f).file_name().unwrap().to_string_lossy()), |b| {
            b.iter(|| noe::terrain::dem::read(&p).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
