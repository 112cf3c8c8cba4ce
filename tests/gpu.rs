//! GPU kernels against the CPU kernels (as vello_tests/compare_gpu_cpu.rs does): explicit
//! tolerances, both sides dumped to a file the failure names. Under CI=true a missing
//! adapter fails the test; elsewhere it is skipped with the reason printed.

mod common;

use std::io::Write;

use common::*;
use noe::kernel::{Outcome, Status};
use noe::problem::population::random_population;
use noe::problem::Params;
use noe::problem::{Overrides, Problem};
use noe::scenario::Model;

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
        let why = differences(g, c, tol);
        if !why.is_empty() {
            bad.push(format!("#{k} {:?}: {}", pop[k], why.join("; ")));
        }
    }
    // At most 0.5 % outside the bound: a few well-separated candidates still amplify
    // last-bit differences beyond it (seen: 1 of 760 LTP-over-hills candidates, 0.2 ft).
    if !bad.is_empty() {
        let path = dump(name, pop, gpu, cpu);
        eprintln!(
            "{name}: {} of {compared} outside the bound (both sides in {path}):\n{}",
            bad.len(),
            bad[..bad.len().min(10)].join("\n")
        );
        assert!(
            bad.len() * 200 <= compared,
            "{name}: {} of {compared} candidates differ (both sides in {path})",
            bad.len()
        );
    }
    compared
}

fn differences(g: &Outcome, c: &Outcome, tol: &Tol) -> Vec<String> {
    let mut why = Vec::new();
    if g.status != c.status {
        why.push(format!("status {:?} vs {:?}", g.status, c.status));
    }
    for i in 0..c.n {
        if (g.arrival[i] - c.arrival[i]).abs() > tol.arrival {
            why.push(format!("arrival[{i}] {} vs {}", g.arrival[i], c.arrival[i]));
        }
        let mt = tol.miss_abs.max(tol.miss_rel_path * c.path_length[i]);
        // Off the grid the "miss" is the range where a stage point first left it, found
        // by bisection on stage geometry; the exit time is compared, not that range.
        let left = c.status == Status::LeftTerrain && !c.arrived[i];
        if !left && (g.miss[i] - c.miss[i]).abs() > mt {
            why.push(format!("miss[{i}] {} vs {} (tol {mt})", g.miss[i], c.miss[i]));
        }
    }
    if c.n > 1 && (g.min_separation - c.min_separation).abs() > tol.sep {
        why.push(format!("min_separation {} vs {}", g.min_separation, c.min_separation));
    }
    why
}

/// The outcomes with the candidates f32 itself cannot resolve to the bound (`ok` false)
/// marked as collisions (separation 0), which `compare` leaves out.
fn beyond_f32_left_out(v: &[Outcome], ok: &[bool]) -> Vec<Outcome> {
    v.iter()
        .zip(ok)
        .map(|(o, &ok)| {
            let mut o = *o;
            if !ok {
                o.min_separation = 0.0;
            }
            o
        })
        .collect()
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
        let c64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
        let c32 = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
        // Issue bounds for f32 against f64: the f32 state carries ~1e-7 relative error per
        // step, grown by the dynamics over a few thousand steps.
        let f64_tol = Tol { arrival: 0.01, miss_abs: 0.1, miss_rel_path: 2e-5, sep: 0.1 };
        // Candidates that f32 arithmetic itself cannot resolve to the f64 bound (the CPU's
        // f32 kernel misses it too) are compared against that f32 kernel below instead.
        let f32_ok: Vec<bool> = c32.iter().zip(&c64).map(|(a, b)| differences(a, b, &f64_tol).is_empty()).collect();
        let excluded = f32_ok.iter().zip(&c64).filter(|(ok, c)| !**ok && c.min_separation >= 10.0).count();
        let keep = |v: &[Outcome]| beyond_f32_left_out(v, &f32_ok);
        let n64 = compare(&format!("{name}-f64"), &pop, &keep(&gpu), &keep(&c64), &c64, &f64_tol);
        eprintln!("{name}: {excluded} candidates beyond f32's reach of the f64 bound (CPU f32 misses it too)");
        assert!(excluded * 20 <= pop.len(), "{name}: {excluded} candidates beyond f32's reach; more than 5 %");
        // Against the CPU's own f32 kernel. Not tighter: measured on lavapipe over 1024
        // candidates of each case, GPU − CPU f32 differences (max arrival 7.4e-3 s, miss
        // 0.40 ft, separation 0.33 ft in case 1) are the size of CPU f32 − CPU f64 ones
        // (7.1e-3 s, 0.39 ft, 0.51 ft): the driver's compiler rewrites inexact float
        // expressions (NIR's algebraic passes fold and refactor them; llvmpipe emits no
        // FMAs, seen in its JIT code), and those last-bit differences are amplified by the
        // dynamics exactly as f32's own rounding is. So the same bound applies.
        let n32 = compare(&format!("{name}-f32"), &pop, &keep(&gpu), &keep(&c32), &c64, &f64_tol);
        assert!(n64 >= 500 && n32 >= 500, "{name}: only {n64}/{n32} candidates kept 10 ft");
        let ok = gpu.iter().filter(|o| o.status == Status::Ok).count();
        eprintln!("{name}: {n64} compared, {ok} ok on the GPU");
    }
}

/// The f64 kernels (`--precision f64 --backend gpu`) against the CPU's f64 kernel, where the
/// adapter has SHADER_F64 (lavapipe's Vulkan does); elsewhere (GL, Metal) opening the f64
/// context is a clear error naming the adapter and the fix, which is checked instead.
#[test]
fn gpu_f64_matches_cpu_f64() {
    if gpu().is_none() {
        return;
    }
    let mut g = match noe::backend::gpu::GpuContext::open(noe::backend::Precision::F64, None) {
        Ok(g) => g,
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains("SHADER_F64") && msg.contains("--backend cpu"), "{msg}");
            eprintln!("no f64 on this adapter, as reported: {msg}");
            return;
        }
    };
    eprintln!("f64 GPU adapter: {}", g.adapter());
    // Bounds: f64's ε is 2.2e-16; measured on lavapipe over 512 candidates of each case the
    // differences are at most 1.6e-14 s in arrival, 6.8e-13 ft in miss, 5.5e-13 ft in
    // separation and 2.2e-15 relative in c1 (the GPU samples the terrain's row cubics, the
    // CPU's f64 kernel its coefficients and weights: last-bit differences, grown over the
    // flight). The bounds leave 10⁴ of room for drivers that contract into FMAs, and sit
    // seven orders below f32's (0.01 s, 0.1 ft).
    let (arrival, length, c1_rel) = (1e-9, 1e-8, 1e-12);
    let ltp = Overrides { model: Some(Model::Ltp), ..Default::default() };
    let mut all = cases();
    // Three vehicles, not eight: llvmpipe's f64 code for NV = 8 (LTP) runs one pass of 512
    // candidates past the 120-s wait (f64 lanes are half as wide and its registers spill).
    all.push(("ltp-hills-3", from_text(&hills_with(3), ltp)));
    for (name, pb) in all {
        let pop = random_population(&pb.geom, 512, 23);
        let gpu = g.evaluate(&pb, &pop).unwrap();
        let c64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
        let mut worst = [0.0f64; 4];
        let mut bad = Vec::new();
        for (k, (a, b)) in gpu.iter().zip(&c64).enumerate() {
            if a.status != b.status {
                bad.push(format!("#{k}: status {:?} vs {:?}", a.status, b.status));
                continue;
            }
            // Inside the collision radius the singular term makes any last bit matter.
            if b.n > 1 && b.min_separation < 10.0 {
                continue;
            }
            let mut d = [0.0f64; 4];
            for i in 0..b.n {
                d[0] = d[0].max((a.arrival[i] - b.arrival[i]).abs());
                d[1] = d[1].max((a.miss[i] - b.miss[i]).abs());
            }
            d[2] = if b.n > 1 { (a.min_separation - b.min_separation).abs() } else { 0.0 };
            d[3] = (a.c1 - b.c1).abs() / b.c1.abs().max(1.0);
            if d[0] > arrival || d[1] > length || d[2] > length || d[3] > c1_rel {
                bad.push(format!(
                    "#{k}: Δarrival {:.2e}, Δmiss {:.2e}, Δsep {:.2e}, rel Δc1 {:.2e}",
                    d[0], d[1], d[2], d[3]
                ));
            }
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
        }
        eprintln!(
            "{name}: f64 GPU − CPU max |Δarrival| {:.2e} s, |Δmiss| {:.2e} ft, |Δsep| {:.2e} ft, rel Δc1 {:.2e}",
            worst[0], worst[1], worst[2], worst[3]
        );
        if !bad.is_empty() {
            let path = dump(&format!("{name}-gpu-f64"), &pop, &gpu, &c64);
            panic!(
                "{name}: {} of 512 outside the f64 bounds (both sides in {path}):\n{}",
                bad.len(),
                bad[..bad.len().min(10)].join("\n")
            );
        }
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
    // Five batches through the same buffers (the last one short).
    g.split.batch = 112;
    let b = g.evaluate(&pb, &pop).unwrap();
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x.same_bits(y), "candidate {k}: {x:?} vs {y:?}");
    }
}

#[test]
fn a_quarter_million_candidates_in_one_call() {
    let Some(mut g) = gpu() else { return };
    let mut pb = load("collision-avoidance", Overrides::default());
    // Ten steps each keeps this quick on lavapipe; the split into batches, chunks and
    // dispatch groups is what is exercised.
    pb.settings.t_max = 10.0 * pb.settings.dt;
    let pop = random_population(&pb.geom, 262_144, 8);
    let out = g.evaluate(&pb, &pop).unwrap();
    assert_eq!(out.len(), pop.len());
    // Spot-check against the CPU f32 kernel at both ends and the middle.
    let idx: Vec<usize> = (0..64).chain(131_040..131_104).chain(262_080..262_144).collect();
    let sample: Vec<Params> = idx.iter().map(|&k| pop[k]).collect();
    let cpu = noe::backend::cpu::evaluate::<f32>(&pb, &sample);
    for (j, &k) in idx.iter().enumerate() {
        assert_eq!(out[k].status, cpu[j].status, "candidate {k}");
        assert!((out[k].c1 - cpu[j].c1).abs() < 1e-4, "candidate {k}: c1 {} vs {}", out[k].c1, cpu[j].c1);
    }
}

#[test]
fn a_terrain_larger_than_the_texture_limit_is_refused() {
    let Some(mut g) = gpu() else { return };
    // The case-1 grid is 72×101 coefficients; pretend the adapter allows only 64.
    g.limits.max_texture_dimension_2d = 64;
    let pb = load("collision-avoidance", Overrides::default());
    let err = g.evaluate(&pb, &random_population(&pb.geom, 4, 1)).unwrap_err().to_string();
    assert!(err.contains("texture") && err.contains("terrain.spacing"), "{err}");
}

/// One to eight vehicles over hills (LTP for every count, the simplified model for 1, 2 and
/// 3, which keeps the test's kernels at eleven: the model is a pipeline constant of one
/// source, so LTP at 8 runs the eight-vehicle unrolling both models share): the GPU's
/// NV-sized kernel variant against the CPU kernels at the same bounds as the two-vehicle
/// cases above (the GPU is compared with CPU f32 where f32 itself reaches the f64 bound, as
/// there). With a cold shader cache lavapipe's compile time grows faster than the kernel
/// (2026-12-18, one thread: 1–5 vehicles 43 s in all, 6: 47 s, 7: 66 s, 8: 103 s), so three
/// tests, which the harness runs on two threads: the eight-vehicle kernel beside the rest.
#[test]
fn gpu_matches_cpu_for_eight_vehicles() {
    gpu_matches_cpu_for_vehicle_counts(8..=8);
}

#[test]
fn gpu_matches_cpu_for_one_to_five_vehicles() {
    gpu_matches_cpu_for_vehicle_counts(1..=5);
}

#[test]
fn gpu_matches_cpu_for_six_and_seven_vehicles() {
    gpu_matches_cpu_for_vehicle_counts(6..=7);
}

fn gpu_matches_cpu_for_vehicle_counts(counts: std::ops::RangeInclusive<usize>) {
    let Some(mut g) = gpu() else { return };
    let tol = Tol { arrival: 0.01, miss_abs: 0.1, miss_rel_path: 2e-5, sep: 0.1 };
    // NOE_GPU_MAX_VEHICLES caps the counts: llvmpipe's GL driver takes minutes to compile
    // the unrolled kernels of many vehicles (.ci/run's GL pass uses 3; Vulkan runs all 8).
    let max: usize = std::env::var("NOE_GPU_MAX_VEHICLES").ok().and_then(|v| v.parse().ok()).unwrap_or(8);
    if max < *counts.end() {
        eprintln!("NOE_GPU_MAX_VEHICLES = {max}: vehicle counts above it are not compared on this run");
    }
    for n in counts.filter(|&n| n <= max.min(noe::scenario::MAX_VEHICLES)) {
        let models: &[Model] = if n <= 3 { &[Model::Simplified, Model::Ltp] } else { &[Model::Ltp] };
        for &model in models {
            let mut pb = from_text(&hills_with(n), Overrides { model: Some(model), ..Default::default() });
            // 15 s of flight (the circle's diameter takes ~13 s) at dt = 0.02 (750 steps)
            // keeps the sixteen kernels quick on lavapipe.
            pb.settings.t_max = 15.0;
            pb.settings.dt = 0.02;
            let pop = random_population(&pb.geom, 256, 31 + n as u64);
            let gpu = g.evaluate(&pb, &pop).unwrap();
            let c64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
            let c32 = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
            let f32_ok: Vec<bool> = c32.iter().zip(&c64).map(|(a, b)| differences(a, b, &tol).is_empty()).collect();
            let keep = |v: &[Outcome]| beyond_f32_left_out(v, &f32_ok);
            let name = format!("n{n}-{model:?}");
            let compared = compare(&format!("{name}-f32"), &pop, &keep(&gpu), &keep(&c32), &c64, &tol);
            let same_status = gpu.iter().zip(&c32).filter(|(a, b)| a.status == b.status).count();
            eprintln!("{name}: {compared} compared, {same_status}/256 same status");
            assert!(compared >= 32, "{name}: only {compared} candidates kept 10 ft and a well-conditioned arrival");
            assert!(same_status * 100 >= 256 * 97, "{name}: statuses differ on {} of 256", 256 - same_status);
        }
    }
}

/// A device with `wgpu::Limits::downlevel_defaults()` (what the weakest adapters offer: 128 MiB
/// storage bindings, 2048² textures, 256 invocations): batches shrink to fit and match the
/// CPU; a terrain wider than the texture limit is refused with the fix.
#[test]
fn downlevel_limits_shrink_the_batch_or_refuse_clearly() {
    if gpu().is_none() {
        return;
    }
    let limits = wgpu::Limits::downlevel_defaults();
    let mut g = noe::backend::gpu::GpuContext::with_limits(limits.clone()).unwrap();
    assert!(g.workgroup() <= limits.max_compute_invocations_per_workgroup);
    let per = noe::backend::gpu::types::state_size(noe::scenario::MAX_VEHICLES, noe::backend::Precision::F32) as u64;
    assert!(g.max_batch() as u64 * per <= limits.max_storage_buffer_binding_size as u64);
    let mut pb = load("collision-avoidance", Overrides::default());
    pb.settings.t_max = 4.0;
    let pop = random_population(&pb.geom, 600, 5);
    let out = g.evaluate(&pb, &pop).unwrap();
    let c32 = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
    let c64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
    // The bounds of the full-limits comparison above (GPU against CPU f32).
    let tol = Tol { arrival: 0.01, miss_abs: 0.1, miss_rel_path: 2e-5, sep: 0.1 };
    let compared = compare("downlevel", &pop, &out, &c32, &c64, &tol);
    assert!(compared >= 300, "only {compared} of 600 compared");
    let same = out.iter().zip(&c32).filter(|(a, b)| a.status == b.status).count();
    assert!(same * 100 >= 600 * 97, "statuses differ on {} of 600", 600 - same);
    // Hills over a region 2450 samples wide: more texels than 2048.
    let wide = HILLS_LTP.replace("spacing = 25.0", "spacing = 50.0").replace("margin = 800.0", "margin = 60000.0");
    let pb = from_text(&wide, Overrides::default());
    assert!(pb.terrain.nx.max(pb.terrain.ny) > 2048, "{}×{}", pb.terrain.nx, pb.terrain.ny);
    let err = g.evaluate(&pb, &random_population(&pb.geom, 4, 1)).unwrap_err().to_string();
    assert!(err.contains("texture") && err.contains("terrain.spacing"), "{err}");
}

/// The early stop (`kernel::prune`) on the GPU against the CPU's f32 kernel, at a threshold
/// of the 90th percentile of the finished flights' selected cost (most flights stop on the
/// way, not at their start): the same flights stop (all but 1 %: a flight whose bound
/// crosses the threshold within f32's last bits of it may stop one step apart), and the
/// flights neither side stops agree to the f32 bound of `gpu_f32_matches_cpu_f64_and_f32`.
#[test]
fn the_early_stop_stops_the_same_flights_on_the_gpu() {
    use noe::problem::Prune;
    let Some(mut g) = gpu() else { return };
    for (name, pb) in cases() {
        let pop = random_population(&pb.geom, 1024, 23);
        let free = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
        let mut costs: Vec<f64> = free.iter().filter(|o| o.status == Status::Ok).map(|o| o.c1 + o.c2).collect();
        costs.sort_by(f64::total_cmp);
        let mut q = pb.clone();
        let above = costs[costs.len() * 9 / 10];
        q.settings.prune = Some(Prune { above, c2_weight: 1.0, rate: Prune::rates(&pb) });
        let gpu = g.evaluate(&q, &pop).unwrap();
        let cpu = noe::backend::cpu::evaluate::<f32>(&q, &pop);
        let pruned = |v: &[Outcome]| v.iter().filter(|o| o.status == Status::Pruned).count();
        let on_the_way = cpu.iter().filter(|o| o.status == Status::Pruned && o.steps > 0).count();
        let apart =
            gpu.iter().zip(&cpu).filter(|(a, b)| (a.status == Status::Pruned) != (b.status == Status::Pruned)).count();
        eprintln!(
            "{name}: {} pruned on the GPU, {} on the CPU ({on_the_way} after their start), {apart} apart",
            pruned(&gpu),
            pruned(&cpu)
        );
        assert!(on_the_way > 0, "{name}: nothing pruned on the way");
        assert!(apart * 100 <= pop.len(), "{name}: {apart} flights pruned on one side only");
        // Where both finished, the usual comparison (a pruned side is left out as a collision).
        let both: Vec<bool> =
            gpu.iter().zip(&cpu).map(|(a, b)| a.status != Status::Pruned && b.status != Status::Pruned).collect();
        let tol = Tol { arrival: 0.01, miss_abs: 0.1, miss_rel_path: 2e-5, sep: 0.1 };
        let c64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
        compare(
            &format!("{name}-pruned"),
            &pop,
            &beyond_f32_left_out(&gpu, &both),
            &beyond_f32_left_out(&cpu, &both),
            &c64,
            &tol,
        );
    }
}
