//! Fast marching (criterion): the value function on a 3601² grid (a whole 1″ tile's size)
//! of a varying cost, and on the cropped grid of a real-terrain scenario (the size
//! `noe plan` marches per vehicle).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use noe::problem::value::{fast_march, fields};
use noe::problem::{Overrides, Problem};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fast-march");
    g.sample_size(10);
    let n = 3601;
    let slow: Vec<f64> = (0..n * n)
        .map(|k| {
            let (i, j) = ((k / n) as f64, (k % n) as f64);
            1.0 + 0.5 * (i / 97.0).sin() * (j / 131.0).cos()
        })
        .collect();
    g.bench_function("3601x3601", |b| b.iter(|| fast_march(0.0, 0.0, 1.0, 1.0, n, n, &slow, [1800.3, 1200.7])));
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    if root.join("../shared/terrain").is_dir() {
        std::env::set_current_dir(&root).unwrap();
        let pb = Problem::load(&root.join("scenarios/coordinated-arrival.toml"), Overrides::default()).unwrap();
        let name = format!("coordinated-arrival {}x{} x2 vehicles", pb.terrain.nx, pb.terrain.ny);
        g.bench_function(name, |b| b.iter(|| fields(&pb)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
