//! `noe plan` end to end on the CPU backend with small populations and fixed seeds.

mod common;

use std::process::Command;

fn plan(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_noe")).arg("plan").args(args).output().expect("runs noe")
}

fn result(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap()
}

/// `noe plan SCENARIO --out OUT` on the CPU backend, quiet, with a small population.
fn plan_cpu(
    scenario: &std::path::Path,
    out: &std::path::Path,
    population: u32,
    generations: u32,
    extra: &[&str],
) -> std::process::Output {
    let (pop, gens) = (population.to_string(), generations.to_string());
    let mut args = vec![scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", "cpu", "--quiet"];
    args.extend(["--population", &pop, "--generations", &gens]);
    args.extend(extra);
    plan(&args)
}

/// `result.json` of `noe plan` on the project scenario `name` (CPU, quiet, default search)
/// with `--select select --seed seed`; `None` where its shared terrain file `terrain` is not
/// here (`common::shared_terrain`).
fn plan_over_shared_terrain(name: &str, terrain: &str, select: &str, seed: &str) -> Option<serde_json::Value> {
    common::shared_terrain(terrain, &format!("the {name} plan"))?;
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    let sc = common::scenario_path(name);
    let args = [sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", "cpu", "--quiet"];
    let o = plan(&[&args[..], &["--select", select, "--seed", seed]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(result(&out))
}

#[test]
fn weak_repulsion_case1_is_solved_and_written() {
    let d = tempfile::tempdir().unwrap();
    let sc = common::scenario_path("collision-avoidance-w1000");
    let o = plan_cpu(&sc, d.path(), 1024, 10, &["--seed", "7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = result(d.path());
    assert_eq!(r["feasible"], true);
    let v = r["vehicles"].as_array().unwrap();
    let tf = v.iter().map(|x| x["arrival_s"].as_f64().unwrap()).fold(0.0, f64::max);
    // Straight-line bound 20.000 s; the issue asks tf ≤ 20.2 s with misses ≤ 1 ft.
    assert!(tf <= 20.2, "tf = {tf}");
    for x in v {
        assert!(x["miss"].as_f64().unwrap() <= 1.0);
        assert!(x["alone_arrival_s"].as_f64().unwrap() > 0.0);
    }
    assert!(r["min_separation"].as_f64().unwrap() >= 30.0);
    // Every evaluation flies at least a step (this case has no candidate that faults at t = 0).
    let (evals, steps) = (r["evaluations"].as_u64().unwrap(), r["candidate_steps"].as_u64().unwrap());
    assert!(evals > 0 && steps >= evals, "{evals} evaluations, {steps} candidate-steps");
    for f in ["trajectories.csv", "trajectories.geojson", "plot.svg"] {
        let text = std::fs::read_to_string(d.path().join(f)).unwrap();
        assert!(text.len() > 200, "{f} is nearly empty");
    }
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("trajectories.geojson")).unwrap()).unwrap();
    assert_eq!(gj["features"].as_array().unwrap().len(), 4, "two coordinated and two alone paths");
}

#[test]
fn the_same_seed_gives_the_same_result() {
    let sc = common::scenario_path("passing-overtake");
    let run = || {
        let d = tempfile::tempdir().unwrap();
        let o = plan_cpu(&sc, d.path(), 512, 5, &["--polish", "2", "--seed", "3"]);
        assert!(o.status.code().is_some());
        let mut r = result(d.path());
        // The run's timings are the only fields allowed to differ.
        for timing in ["seconds", "fast_marching_seconds", "phase_seconds"] {
            r.as_object_mut().unwrap().remove(timing);
        }
        r
    };
    assert_eq!(run(), run());
}

#[test]
fn an_unwritable_out_fails_before_any_work() {
    let sc = common::scenario_path("collision-avoidance");
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("sub");
    let t0 = std::time::Instant::now();
    let o = plan(&[sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", "cpu", "--quiet"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--out") && !e.contains("panicked"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 5.0, "it did work first");
}

#[test]
fn an_infeasible_scenario_reports_exit_code_3() {
    let d = tempfile::tempdir().unwrap();
    // The starts are 300 ft apart: no path keeps 1000 ft of separation.
    let text = std::fs::read_to_string(common::scenario_path("collision-avoidance-w1000"))
        .unwrap()
        .replace("min_separation = 30.0", "min_separation = 1000.0");
    let sc = d.path().join("short.toml");
    std::fs::write(&sc, text).unwrap();
    let out = d.path().join("out");
    let o = plan_cpu(&sc, &out, 256, 3, &["--polish", "1"]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no feasible solution"));
    assert_eq!(result(&out)["feasible"], false);
}

/// Case 2 at the paper's W (81/s of repulsion at the 100 ft start): the hitting set is thin
/// there, but shooting the screened GA candidates onto the targets reaches it (continuation
/// in W from 1000, which session 2 needed here, remains the fallback) — and must end feasible.
#[test]
fn passing_at_the_papers_w_is_solved() {
    let d = tempfile::tempdir().unwrap();
    let sc = common::scenario_path("passing");
    let o = plan_cpu(&sc, d.path(), 1024, 10, &["--seed", "5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = result(d.path());
    assert_eq!(r["feasible"], true);
    for v in r["vehicles"].as_array().unwrap() {
        assert!(v["miss"].as_f64().unwrap() <= 1.0, "{v}");
        assert_eq!(v["arrived"], true);
    }
    assert!(r["min_separation"].as_f64().unwrap() >= 30.0);
}

/// `--select cost` drives the hitting extremal to a stationary point of J along the hitting
/// curve, where the Hamiltonian of the vehicle still flying after the first arrival vanishes
/// (the transversality condition of the free first arrival time); `--select paper` stops
/// where c1 is least instead, with H ≠ 0 there. Each selection wins on its own measure.
#[test]
fn select_cost_meets_transversality_and_each_selection_wins_its_measure() {
    let sc = common::scenario_path("collision-avoidance");
    let run = |select: &str| {
        let d = tempfile::tempdir().unwrap();
        let o = plan_cpu(&sc, d.path(), 2048, 8, &["--seed", "1", "--select", select]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = result(d.path());
        assert_eq!(r["feasible"], true, "{r}");
        r
    };
    let (cost, paper) = (run("cost"), run("paper"));
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    // The polish stops where J's slope along the curve is ≤ 1e-5·J per radian (≈ 5e-4 at
    // J ≈ 48); H after the first arrival is then ~1e-6 (measured 6e-8 .. 4e-6 over ten
    // seeds at full size). 1e-3 leaves room and still fails the paper selection's −0.93.
    let h = f(&cost, "h_after_first_arrival");
    assert!(h.abs() <= 1e-3, "H after first arrival with --select cost: {h}");
    assert!(f(&paper, "h_after_first_arrival").abs() > 0.1, "the paper's choice is not J-stationary");
    // Each minimises its own measure over the same feasible set (1e-9: f64 round-off).
    assert!(f(&cost, "J") <= f(&paper, "J") + 1e-9, "J: cost {} vs paper {}", f(&cost, "J"), f(&paper, "J"));
    assert!(f(&paper, "c1") <= f(&cost, "c1") + 1e-9, "c1: paper {} vs cost {}", f(&paper, "c1"), f(&cost, "c1"));
}

/// `--form paper` plans with the paper's 7-ODE form for the pair (alone paths fly the costate
/// form: the 7-ODE form is a two-vehicle form). On case 1 every hitting extremal turns
/// vehicle 1 through ψ1 = −90°, the form's singularity (PROBLEM.md §5), so the honest
/// outcome is "no feasible solution" (exit code 3), not an error.
#[test]
fn the_paper_form_plans_and_reports_its_singularity() {
    let d = tempfile::tempdir().unwrap();
    let sc = common::scenario_path("collision-avoidance");
    let o = plan_cpu(&sc, d.path(), 256, 3, &["--polish", "1", "--form", "paper"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{err}");
    let r = result(d.path());
    assert_eq!(r["form"], "paper");
    assert_eq!(r["vehicles"].as_array().unwrap().len(), 2);
}

/// Four aircraft where every vehicle's flight time costs (K = 0.5 over a plane above h_ref):
/// the optimum of J is smooth, and `--select cost` lands on it with the transversality
/// condition after every arrival. Measured: |H| ≤ 1.6e-3 after each of the three arrivals on
/// seeds 1 and 2, both at J = 79.236894; the bound 1e-2 is 1/100 of the running cost (1 per
/// second), where an unconverged polish leaves 0.2–0.3 (crossing-four before the Newton steps).
#[test]
fn four_aircraft_reach_h_zero_after_every_arrival_where_the_optimum_is_smooth() {
    let d = tempfile::tempdir().unwrap();
    let sc = common::scenario_path("crossing-four-masked");
    let o = plan_cpu(&sc, d.path(), 16384, 12, &["--seed", "1", "--select", "cost"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = result(d.path());
    assert_eq!(r["feasible"], true);
    let h: Vec<f64> = r["h_after_arrivals"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(h.len(), 3, "{h:?}");
    assert!(h.iter().all(|v| v.abs() < 1e-2), "H after the arrivals {h:?}");
    let j = r["J"].as_f64().unwrap();
    assert!((j - 79.236894).abs() < 1e-4, "J = {j}");
}

/// Past two vehicles over terrain, with `--select cost`, the plan starts with the roughness
/// homotopy (its start screens the route seeds, no GA of its own) and, where that reaches the
/// scenario's terrain, runs no single-shooting search: a held-out three-vehicle crossing of
/// the Cumberland DEM (tests/scenarios/h2415-08.toml, from `bench/held_out.py 2415`) gives
/// one answer, bit for bit, on two seeds, the J the search and the homotopy beside it gave
/// until 2026-12-25 (410.441997 on seeds 1 and 2), and `result.json` says which search ran.
/// Deterministic on the CPU: the bound, 1e-5, covers a compiler's last bits.
#[test]
fn past_two_vehicles_over_terrain_the_homotopy_answers_first_the_same_on_every_seed() {
    if common::shared_terrain("asc/jacksboro_fault_dem.asc", "the three-vehicle homotopy-first plan").is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let sc = common::root().join("tests/scenarios/h2415-08.toml");
    let mut answers = Vec::new();
    for seed in ["1", "2"] {
        let out = d.path().join(seed);
        // The GA's size does not matter: it does not run.
        let o = plan_cpu(&sc, &out, 4096, 12, &["--seed", seed, "--select", "cost"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = result(&out);
        assert_eq!(r["feasible"], true, "seed {seed}");
        assert_eq!(r["smoothing_reached"]["on_scenario_terrain"], true, "seed {seed}");
        let stopped = r["stopped"].to_string();
        assert!(stopped.contains("ran first (past two vehicles") && stopped.contains("not run"), "{stopped}");
        let j = r["J"].as_f64().unwrap();
        assert!((j - 410.441997).abs() < 1e-5, "seed {seed}: J = {j}");
        answers.push((j, r["params"].clone(), r["evaluations"].clone()));
    }
    assert_eq!(answers[0], answers[1], "seeds 1 and 2");
}

/// The GA's early stop changes no ranking: with it and without it every generation ranks the
/// same candidates the same way (each objective above the previous generation's threshold
/// ranks last either way), so the islands, the history and everything after them are equal;
/// with it some flights stop early and fewer steps are taken.
#[test]
fn the_early_stop_gives_the_same_ga_with_fewer_steps() {
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::{ga, Options, Select};
    let cases = [
        ("case1", common::load("collision-avoidance", Default::default())),
        ("hills-ltp", common::from_text(common::HILLS_LTP, Default::default())),
    ];
    let mut total = 0;
    for (name, pb) in cases {
        for select in [Select::Paper, Select::Cost] {
            let run = |prune: bool| {
                let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
                let opts = Options {
                    seed: 3,
                    population: 2048,
                    generations: 20,
                    select,
                    polish: 2,
                    ga_coarsen: 8,
                    islands: 8,
                    screen: 16,
                    patience: 0,
                    deadline: None,
                    prune,
                    homotopy: false,
                    rough_first: false,
                    w_continuation: true,
                };
                let mut coarse = pb.clone();
                coarse.settings.dt *= 8.0;
                ga::evolve(&coarse, &mut ev, &opts, &[], &mut |_| {}).unwrap()
            };
            let (with, without) = (run(true), run(false));
            assert_eq!(with.history, without.history, "{name} {select:?}");
            assert_eq!(with.evaluations, without.evaluations, "{name} {select:?}");
            for (a, b) in with.ranked.iter().zip(&without.ranked) {
                for (x, y) in a.iter().zip(b) {
                    assert!(x.0.to_bits() == y.0.to_bits() && x.1 == y.1, "{name} {select:?}: {x:?} vs {y:?}");
                }
            }
            eprintln!("{name} {select:?}: {} flights pruned, steps {} -> {}", with.pruned, without.steps, with.steps);
            assert_eq!(without.pruned, 0);
            total += with.pruned;
            assert!(with.steps <= without.steps);
        }
    }
    assert!(total > 0, "nothing pruned in any case");
}

/// The GA's default step factor keeps the fastest vehicle's step within half a terrain
/// cell: 8 over flat ground and 150-ft grids (a step of 19 ft at 120 ft/s), 4 over davos'
/// 10 m grid (32.8 ft: 9.6 ft a step), and down to 1 where even dt steps over half a cell.
#[test]
fn the_gas_step_factor_follows_the_terrain_cell() {
    use noe::problem::Overrides;
    use noe::search::budget::coarsening;
    let o = Overrides::default;
    assert_eq!(coarsening(&common::load("collision-avoidance", o())), 8);
    assert_eq!(coarsening(&common::load("mountain-white", o())), 8);
    let davos = common::load("davos", o());
    assert_eq!(coarsening(&davos), 4);
    let step = |pb: &noe::problem::Problem, f: u32| {
        pb.scenario.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max) * pb.settings.dt * f as f64
    };
    let cell = davos.terrain.dx.min(davos.terrain.dy);
    assert!(step(&davos, 4) <= 0.5 * cell && step(&davos, 8) > 0.5 * cell);
    // At 4000 ft/s even dt (80 ft a step) is over half mountain-white's 150-ft cell.
    let fast = common::from_text(&common::variant("mountain-white", &[("speed = 120.0", "speed = 4000.0")]), o());
    assert_eq!(coarsening(&fast), 1);
}

/// The screen's lockstep shots (`shoot::shoot_all`: every shot's Jacobian points, then each
/// line-search round, one lane-kernel batch) land where each shot alone (`shoot_to`) lands,
/// bit for bit, with the same evaluation counts: over hills (LTP, two and three vehicles)
/// from the value functions' route seeds and random genes, hits and misses both.
#[test]
fn the_lockstep_screen_shoots_as_each_shot_alone() {
    use noe::problem::{population::random_population, value, Overrides};
    use noe::search::genes::{genes, route_seeds_fanned};
    use noe::search::shoot::{shoot_all, shoot_to, Active};
    for fine in [
        common::from_text(common::HILLS_LTP, Overrides::default()),
        common::from_text(&common::hills_with(3), Overrides::default()),
    ] {
        // At the GA's step, as the screen shoots.
        let pb = noe::search::at_step_factor(&fine, 8);
        let mut xs = route_seeds_fanned(&pb, &value::fields(&pb));
        xs.truncate(20);
        xs.extend(random_population(&pb.geom, 12, 3).iter().map(genes));
        let together = shoot_all(&pb, &xs, Active::default(), 20);
        let (mut hits, mut misses) = (0, 0);
        for (k, (x, (hit, evals))) in xs.iter().zip(&together).enumerate() {
            let mut alone_evals = 0;
            let alone = shoot_to(&pb, x, Active::default(), 20, &mut alone_evals);
            assert_eq!(*evals, alone_evals, "start {k}: evaluations");
            match (hit, &alone) {
                (Some(a), Some(b)) => {
                    assert!(a.x.iter().zip(&b.x).all(|(p, q)| p.to_bits() == q.to_bits()), "start {k}");
                    assert!(a.outcome.same_bits(&b.outcome), "start {k}: {:?} vs {:?}", a.outcome, b.outcome);
                    hits += 1;
                }
                (None, None) => misses += 1,
                _ => panic!("start {k}: lockstep hit {} alone hit {}", hit.is_some(), alone.is_some()),
            }
        }
        assert!(hits > 0 && misses > 0, "the sample should mix hits ({hits}) and misses ({misses})");
    }
}

/// `shoot::walk` follows the hitting manifold: from a hit towards another hit of the same
/// branch (the first one's shares moved by 0.01 and shot back), each step shot from the last
/// hit, it ends on that second hit (to 1e-6: each shot lands within its tolerance of the
/// manifold, the last one from a point within a step's chord of it); towards a point past the
/// box's edge it stops at its last hit inside, still a hit.
#[test]
fn the_walk_along_the_hitting_manifold_ends_at_its_target_or_at_its_last_hit() {
    use noe::problem::{value, Overrides};
    use noe::search::genes::{in_box, route_seeds_fanned};
    use noe::search::shoot::{residuals, shoot_to, walk, Active, SHOOT_TOL};
    let pb = noe::search::at_step_factor(&common::from_text(common::HILLS_LTP, Overrides::default()), 8);
    let targets = Active::default();
    let mut evals = 0;
    let hits = |x: &noe::search::shoot::Hit| {
        residuals(&pb, &x.outcome, targets).is_some_and(|r| r.iter().map(|v| v * v).sum::<f64>().sqrt() < SHOOT_TOL)
    };
    let seeds = route_seeds_fanned(&pb, &value::fields(&pb));
    let from = seeds.iter().find_map(|g| shoot_to(&pb, g, targets, 30, &mut evals)).expect("a route seed hits");
    let mut moved = from.x.clone();
    moved[0] += 0.01;
    let to = shoot_to(&pb, &moved, targets, 30, &mut evals).expect("the moved point shoots back");
    let end = walk(&pb, from.clone(), &to.x, 8, targets, &mut evals);
    assert!(hits(&end));
    let off = end.x.iter().zip(&to.x).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(off < 1e-6, "the walk ends {off} from its target: {:?} vs {:?}", end.x, to.x);
    // Towards shares of 1.5 (outside the box): the walk stops inside, at a hit past its start.
    let mut past = from.x.clone();
    past[0] = 1.5;
    let end = walk(&pb, from.clone(), &past, 8, targets, &mut evals);
    assert!(hits(&end) && in_box(&end.x), "{:?}", end.x);
    assert!(end.x[0] > from.x[0], "the walk did not move: {} from {}", end.x[0], from.x[0]);
}

#[test]
fn a_sparse_screen_over_rough_ground_keeps_the_roughness_homotopys_lower_optimum() {
    // Two crossing routes over the 20-ft hills of `geotiff/dem-hills.tiff`: `--select paper`
    // seed 1 screened 12 hits (with the 245 route seeds of before 2026-12-18), fewer than twice
    // the polish's 8 seeds. The polish of those hits ended at c1 32.203714 (J 37.2819 on
    // `cost`); the roughness homotopy (which for two vehicles runs whatever the screen hit)
    // finds c1 32.189148 / J 37.090486 with its shares held, which the share descent
    // (`search::shares`, since 2026-12-23) takes to c1 32.172770, J's minimum; for `paper` the
    // plan descends c1 from there (since 2026-12-25) to 32.172754; no hit costs less than that
    // at the screen, so the sparse screen's hits are not polished and that answer stands. The
    // plan is deterministic for the seed on the CPU; the bound, 4.2e-6, covers the
    // reference's rounding (5e-7) and a compiler's last bits, and is 1/7000 of the gap
    // between the two optima (3.09e-2).
    let Some(dem) = common::shared_terrain("geotiff/dem-hills.tiff", "the dem-hills plan") else { return };
    let d = tempfile::tempdir().unwrap();
    let sc = d.path().join("hills.toml");
    let text = format!(
        r#"name = "sparse-hills"
units = "ft"
model = "simplified"
[cost]
K = 0.6
W = 810000.0
h_ref = "min"
h_scale = 1000.0
[integration]
dt = 0.02
t_max = 200
[requirements]
min_separation = 30.0
miss = 1.0
[terrain]
kind = "file"
file = "{}"
origin = [39.4137, -87.5075]
margin = 600.0
[[vehicles]]
name = "1"
start = [0.0, 300.0]
target = [6000.0, 4700.0]
speed = 120.0
[[vehicles]]
name = "2"
start = [6000.0, 300.0]
target = [0.0, 4700.0]
speed = 120.0
"#,
        dem.display()
    );
    std::fs::write(&sc, text).unwrap();
    let out = d.path().join("o");
    let args = [sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--backend", "cpu", "--quiet"];
    let o = plan(&[&args[..], &["--select", "paper", "--seed", "1"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = result(&out);
    let c1 = r["c1"].as_f64().unwrap();
    assert_eq!(r["feasible"], true, "{r:#}");
    assert!(r["smoothing_reached"].is_object(), "the homotopy did not run: {:#}", r["smoothing_reached"]);
    assert!((c1 - 32.172754).abs() < 4.2e-6, "c1 {c1} (the polish of the hits: 32.203714; J's minimum: 32.172770)");
}

#[test]
fn the_roughness_homotopy_reaches_the_rough_dem_where_its_steps_settle_small() {
    // `davos-crossing-50ft` (the issue's rough-DEM case: no single shot flies the routes)
    // with `--select paper` seed 2: the followed extremal ends near an extra σ of 384 ft (a
    // fold: the steps settle at σ × 0.97–0.98 there), and the fresh start at 192 ft is
    // followed down to the DEM, 32 solves in all. With a GA of its own at each start (before
    // 2026-12-18) this seed took more than 40; capped at 40 it stopped at 39.6 ft, infeasible.
    // The starts screen the route seeds alone now, so every seed follows the same extremal:
    // seeds 1–3 `paper` and 1 `cost` gave J 192.175374 (192.143–192.175 with the GA). J's
    // bound, 1e-5, covers a compiler's last bits.
    let Some(r) = plan_over_shared_terrain("davos-crossing-50ft", "geotiff/davosdorf.tif", "paper", "2") else {
        return;
    };
    assert_eq!(r["feasible"], true, "{r:#}");
    assert_eq!(r["smoothing_reached"]["extra_sigma"], 0.0, "{:#}", r["smoothing_reached"]);
    let j = r["J"].as_f64().unwrap();
    assert!((j - 192.175374).abs() < 1e-5, "J {j}");
}

#[test]
fn two_vehicles_over_a_real_tile_take_the_roughness_homotopys_optimum_where_it_is_lower() {
    // `gabon-crossing` `--select cost` seed 1: the screen hits far more often than twice the
    // polish's seeds, and the polish of its hits ends at J 262.971589 (every seed, before the
    // homotopy ran beside the search for two vehicles); the homotopy, run beside it, follows
    // an extremal down from the coarsest terrain to J 256.083362, 2.6 % lower, with its shares
    // held, and the share descent (`search::shares`, since 2026-12-23) takes it to 256.077866,
    // where the arrivals are 2 ms apart; solved with them arriving together (since
    // 2026-12-24) it ends at 256.077761. The plan is deterministic for the seed on the CPU;
    // the bound, 1e-5, covers a compiler's last bits and is far below the 6.9 between the two
    // optima.
    let Some(r) = plan_over_shared_terrain("gabon-crossing", "srtm/N00E010.hgt", "cost", "1") else { return };
    assert_eq!(r["feasible"], true, "{r:#}");
    assert_eq!(r["smoothing_reached"]["extra_sigma"], 0.0, "{:#}", r["smoothing_reached"]);
    let j = r["J"].as_f64().unwrap();
    assert!((j - 256.077761).abs() < 1e-5, "J {j} (the polish of the screen's hits: 262.971589)");
}
