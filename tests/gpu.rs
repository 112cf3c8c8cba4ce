//! GPU kernels against the CPU kernels (as vello_tests/compare_gpu_cpu.rs does): explicit
//! tolerances, both sides dumped to a file the failure names. Under CI=true a missing
//! adapter fails the test; elsewhere it is skipped with the reason printed.

mod common;

use std::io::Write;

use common::*;
use noe::extremal::{Outcome, Status};
use noe::gpu::GpuContext;
use noe::params::Params;
use noe::population::random_population;
use noe::problem::{Overrides, Problem};
use noe::scenario::Model;

fn gpu() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(g) => {
            eprintln!("GPU adapter: {}", g.adapter());
            Some(g)
        }
        Err(e) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true and no GPU adapter: {e}");
            }
            eprintln!("SKIPPED: no GPU adapter ({e}); install mesa-vulkan-drivers for lavapipe");
            None
        }
    }
}

/// Tolerances of one comparison.
struct Tol {
    arrival: f64,
    miss_abs: f64,
    miss_rel_path: f64,
    sep: f64,
}

fn dump(name: &str, pop: &[Params], a: &[Outcome], b: &[Outcome]) -> String {
    let dir = std::env::temp_dir().join("noe-gpu-cpu");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.txt"));
    let mut f = std::fs::File::create(&path).unwrap();
    for ((p, x), y) in pop.iter().zip(a).zip(b) {
        writeln!(f, "{p:?}\n  gpu {x:?}\n  cpu {y:?}").unwrap();
    }
    path.display().to_string()
}

/// Smallest arrival rate (d²r²/dt² / 2|v|²) below which an arrival time is ill-conditioned
/// in f32: at a grazing local minimum of the range (seen: rate 0.005 at 1569 ft from the
/// target) a heading error of 1e-7 rad moves the event by r·1e-7/(rate·V) ≈ 4e-4 s, and
/// every later state of the other vehicles with it (the collision term leaves at that time).
/// Such "arrivals" are at shallow range minima far from the target, never an answer.
const WELL_CONDITIONED_RATE: f64 = 0.05;

/// Compares outcomes of candidates away from the collision singularity (separation ≥ 10 ft)
/// and from ill-conditioned arrival events (rate ≥ WELL_CONDITIONED_RATE in the f64 reference).
fn compare(name: &str, pop: &[Params], gpu: &[Outcome], cpu: &[Outcome], reference: &[Outcome], tol: &Tol) -> usize {
    let mut compared = 0;
    let mut bad = Vec::new();
    for (k, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        if c.min_separation < 10.0 || g.min_separation < 10.0 {
            continue;
        }
        if reference[k].arrival_rate[..c.n].iter().any(|&r| r < WELL_CONDITIONED_RATE) {
            continue;
        }
        compared += 1;
        let mut why = Vec::new();
        if g.status != c.status {
            why.push(format!("status {:?} vs {:?}", g.status, c.status));
        }
        for i in 0..c.n {
            if (g.arrival[i] - c.arrival[i]).abs() > tol.arrival {
                why.push(format!("arrival[{i}] {} vs {}", g.arrival[i], c.arrival[i]));
            }
            let mt = tol.miss_abs.max(tol.miss_rel_path * c.path_length[i]);
            if (g.miss[i] - c.miss[i]).abs() > mt {
                why.push(format!("miss[{i}] {} vs {} (tol {mt})", g.miss[i], c.miss[i]));
            }
        }
        if c.n > 1 && (g.min_separation - c.min_separation).abs() > tol.sep {
            why.push(format!("min_separation {} vs {}", g.min_separation, c.min_separation));
        }
        if !why.is_empty() {
            bad.push(format!("#{k} {:?}: {}", pop[k], why.join("; ")));
        }
    }
    if !bad.is_empty() {
        let path = dump(name, pop, gpu, cpu);
        panic!("{name}: {} of {compared} candidates differ (both sides in {path}):\n{}", bad.len(), bad[..bad.len().min(10)].join("\n"));
    }
    compared
}

fn cases() -> Vec<(&'static str, Problem)> {
    vec![
        ("case1", load("collision-avoidance", Overrides::default())),
        ("case2", load("passing", Overrides::default())),
        ("ltp-hills", from_text(HILLS_LTP, Overrides { model: Some(Model::Ltp), ..Default::default() })),
    ]
}

#[test]
fn gpu_f32_matches_cpu_f64_and_f32() {
    let Some(mut g) = gpu() else { return };
    for (name, pb) in cases() {
        let pop = random_population(&pb.geom, 1024, 21);
        let gpu = g.evaluate(&pb, &pop).unwrap();
        let c64 = noe::cpu::evaluate::<f64>(&pb.dynamics(), &pb.geom, &pop, &pb.settings);
        let c32 = noe::cpu::evaluate::<f32>(&pb.dynamics(), &pb.geom, &pop, &pb.settings);
        // Issue bounds for f32 against f64: the f32 state carries ~1e-7 relative error per
        // step, grown by the dynamics over a few thousand steps.
        let n64 = compare(&format!("{name}-f64"), &pop, &gpu, &c64, &c64, &Tol { arrival: 0.01, miss_abs: 0.1, miss_rel_path: 2e-5, sep: 0.1 });
        // Against the CPU's own f32 kernel, the same operations in the same order: only
        // fused multiply-adds and the driver's sqrt/division rounding differ (≤ 1 ulp each),
        // so the bound is 10× tighter.
        let n32 = compare(&format!("{name}-f32"), &pop, &gpu, &c32, &c64, &Tol { arrival: 1e-3, miss_abs: 0.01, miss_rel_path: 2e-6, sep: 0.01 });
        assert!(n64 >= 500 && n32 >= 500, "{name}: only {n64}/{n32} candidates kept 10 ft");
        let ok = gpu.iter().filter(|o| o.status == Status::Ok).count();
        eprintln!("{name}: {n64} compared, {ok} ok on the GPU");
    }
}

#[test]
fn a_tiny_dispatch_budget_gives_identical_results() {
    let Some(mut g) = gpu() else { return };
    let mut pb = load("collision-avoidance", Overrides::default());
    // Short flights keep the 7-step passes few enough for lavapipe.
    pb.settings.t_max = 4.0;
    let pop = random_population(&pb.geom, 500, 4);
    let a = g.evaluate(&pb, &pop).unwrap();
    g.split.budget = 7;
    g.split.chunk = 64;
    let b = g.evaluate(&pb, &pop).unwrap();
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x.same_bits(y), "candidate {k}: {x:?} vs {y:?}");
    }
}
