//! Population throughput (criterion): both backends, both models. `noe bench` gives the
//! same figure as candidate-steps per second for one configuration.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use noe::backend::{BackendKind, Evaluator, Precision};
use noe::problem::population::random_population;
use noe::problem::{Overrides, Problem};
use noe::scenario::Model;

fn problem(name: &str, model: Model, steps: f64) -> Problem {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios").join(format!("{name}.toml"));
    let mut pb = Problem::load(&path, Overrides { model: Some(model), ..Default::default() }).unwrap();
    pb.settings.t_max = steps * pb.settings.dt;
    pb
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("population");
    g.sample_size(10);
    let cases = [("collision-avoidance", Model::Simplified), ("coordinated-arrival-hills", Model::Ltp)];
    let mut backends = vec![("cpu-f32", Evaluator::Cpu(Precision::F32)), ("cpu-f64", Evaluator::Cpu(Precision::F64))];
    match Evaluator::open(BackendKind::Gpu, Precision::F32) {
        Ok(e) => backends.push(("gpu", e)),
        Err(e) => eprintln!("no GPU benchmark: {e}"),
    }
    for (name, model) in cases {
        let pb = problem(name, model, 200.0);
        let pop = random_population(&pb.geom, 4096, 1);
        for (label, ev) in backends.iter_mut() {
            let steps: u64 = ev.evaluate(&pb, &pop).unwrap().iter().map(|o| o.steps).sum();
            g.throughput(Throughput::Elements(steps));
            g.bench_function(format!("{name}/{}/{label}", model.name()), |b| {
                b.iter(|| ev.evaluate(&pb, &pop).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
