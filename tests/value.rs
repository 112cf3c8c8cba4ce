//! The fast-marching value function (PROBLEM.md §11) against closed forms: a uniform cost
//! gives the Euclidean distance; a radial cost with a closed-form T; the convergence order
//! under grid refinement; the seed heading down −∇T.

mod common;

use noe::problem::value::{fast_march, ValueField};

/// Max |T − exact| over nodes at least `r_min` from the source, on an n × n grid of
/// spacing h over [0, L]², for slowness f(r) and exact T(r).
fn error(n: usize, h: f64, src: [f64; 2], f: &dyn Fn(f64) -> f64, exact: &dyn Fn(f64) -> f64, r_min: f64) -> f64 {
    let r = |x: f64, y: f64| ((x - src[0]).powi(2) + (y - src[1]).powi(2)).sqrt();
    let slow: Vec<f64> = (0..n * n).map(|k| f(r((k / n) as f64 * h, (k % n) as f64 * h))).collect();
    let v = fast_march(0.0, 0.0, h, h, n, n, &slow, src);
    let mut worst = 0.0f64;
    for k in 0..n * n {
        let (x, y) = ((k / n) as f64 * h, (k % n) as f64 * h);
        let d = r(x, y);
        if d >= r_min {
            worst = worst.max((v.t[k] - exact(d)).abs());
        }
    }
    worst
}

#[test]
fn uniform_cost_gives_the_euclidean_distance() {
    // 201² nodes of 1 unit, the source off the nodes. The factor T0 carries the source's
    // kink (without it the second-order scheme measured 0.235 here, first order in h);
    // measured 0.0196 at r up to 250 (8e-5 relative).
    let e = error(201, 1.0, [80.3, 60.7], &|_| 1.0, &|r| r, 3.0);
    eprintln!("uniform: max |T − r| = {e:.4}");
    assert!(e < 0.05, "max |T − r| = {e}");
}

/// T = R (exp(r/R) − 1) has |∇T| = exp(r/R): a cost that grows away from the target.
const R: f64 = 60.0;
fn radial_slowness(r: f64) -> f64 {
    (r / R).exp()
}
fn radial_exact(r: f64) -> f64 {
    R * ((r / R).exp() - 1.0)
}

#[test]
fn a_radial_cost_matches_its_closed_form_and_converges_under_refinement() {
    // The same 200 × 200 domain at h = 2, 1, 0.5; errors measured away from the source
    // (r ≥ 10), where the scheme's order shows.
    let src = [90.3, 110.7];
    let mut errs = Vec::new();
    for (n, h) in [(101, 2.0), (201, 1.0), (401, 0.5)] {
        let e = error(n, h, src, &radial_slowness, &radial_exact, 10.0);
        let t_far = radial_exact(((200.0 - src[0]).powi(2) + src[1].powi(2)).sqrt());
        eprintln!("radial h = {h}: max error {e:.4} (T up to {t_far:.0})");
        errs.push(e);
    }
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("observed orders {orders:?}");
    // Measured max errors 0.150, 0.045, 0.025 (orders 1.74, 0.87; the unfactored scheme
    // gave 0.41, 0.21, 0.11, orders 0.96, 0.93): at h = 1, 6e-5 of T's 746 at the far corner.
    assert!(errs[1] < 0.1, "{errs:?}");
    assert!(orders.iter().all(|&p| p > 0.8), "orders {orders:?} from errors {errs:?}");
}

#[test]
fn the_seed_heading_points_down_the_gradient() {
    // Flat ground, uniform cost: the heading at a start is the bearing to the target, to
    // 2e-3 rad (measured ≤ 2e-4 with the factored scheme; the unfactored one was 0.026 off
    // at 22 cells from the target).
    let n = 101;
    let v: ValueField = fast_march(0.0, 0.0, 10.0, 10.0, n, n, &vec![0.01; n * n], [700.0, 300.0]);
    let pb = common::load("collision-avoidance", Default::default());
    for p in [[100.0, 100.0], [900.0, 800.0], [500.0, 200.0]] {
        let g = v.gradient(p[0], p[1]);
        let psi = (-g[1]).atan2(-g[0]);
        let want = (300.0 - p[1]).atan2(700.0 - p[0]);
        assert!((psi - want).abs() < 2e-3, "at {p:?}: {psi} vs {want}");
        // T(start) ≈ distance × slowness.
        let d = ((700.0 - p[0]).powi(2) + (300.0 - p[1]).powi(2)).sqrt();
        assert!((v.at(p[0], p[1]) - 0.01 * d).abs() < 0.01 * 0.01 * d + 0.02, "T {} vs {}", v.at(p[0], p[1]), 0.01 * d);
    }
    // The problem's own fields: the straight line to each target on flat ground, and
    // T(start) = L × distance / V with the uniform density L.
    let f = noe::problem::value::fields(&pb);
    let l = pb.scenario.cost.density(pb.terrain.heights[0]);
    for (i, veh) in pb.scenario.vehicles.iter().enumerate() {
        let psi = f[i].heading(&pb.terrain, pb.model, veh.start).unwrap();
        let want = (veh.target[1] - veh.start[1]).atan2(veh.target[0] - veh.start[0]);
        assert!((psi - want).abs() < 0.01, "vehicle {i}: {psi} vs {want}");
        let d = ((veh.target[0] - veh.start[0]).powi(2) + (veh.target[1] - veh.start[1]).powi(2)).sqrt();
        let t = f[i].at(veh.start[0], veh.start[1]);
        let want = l * d / veh.speed;
        assert!((t - want).abs() < 2e-3 * want, "vehicle {i}: T {t} vs {want}");
    }
}

/// The alternative-route seeds: over hills, a block per base — the decoupled candidate, then
/// for each vehicle arriving last its decoupled optimum with the others on their masking-only
/// (`Early`) or alone headings — each block its base and then the fan's heading offsets, one
/// vehicle at a time (for two vehicles at every base; for four only at a vehicle's first
/// base with that heading), shares unchanged; the bases' shares are each vehicle's own
/// density at its start over L0; on flat ground the bases alone.
#[test]
fn route_seeds_fan_the_headings_about_the_decoupled_candidates() {
    use noe::problem::value::{decoupled_genes, decoupled_genes_with_last, fields, fields_as, Role};
    use noe::search::genes::{distance, route_seeds_fanned, FAN};
    let turned =
        |a: f64, b: f64| (a - b + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let offsets: Vec<f64> = std::iter::once(0.0).chain(FAN).collect();
    for (text, n) in [(common::HILLS_LTP.to_string(), 2), (common::hills_with(4), 4)] {
        let pb = common::from_text(&text, Default::default());
        let f = fields(&pb);
        let early = fields_as(&pb, Role::Early);
        let mut bases = vec![decoupled_genes(&pb, &f).expect("a decoupled candidate over the hills")];
        for last in 0..n {
            for heading in [Role::Early, Role::Last] {
                let g = decoupled_genes_with_last(&pb, &f, &early, last, heading).expect("a candidate");
                if bases.iter().all(|b| distance(b, &g) > 1e-9) {
                    bases.push(g);
                }
            }
        }
        assert!(bases.len() > n, "{n} vehicles: the roles give distinct bases ({})", bases.len());
        // The role shares: s_i L0 is vehicle i's own density at its start.
        let cost = &pb.scenario.cost;
        let (fhat, l0) = common::start_masking(&pb);
        let g = decoupled_genes_with_last(&pb, &f, &early, n - 1, Role::Early).unwrap();
        for i in 0..n - 1 {
            let want = (cost.k * fhat[i]).max(1e-2 * (1.0 - cost.k)) / l0;
            assert!((g[i] - want).abs() < 1e-12 * (1.0 + want), "share {i}: {} vs {want}", g[i]);
        }
        // Each base, then the fan of each vehicle, one at a time: for two vehicles at every
        // base, past two only where the vehicle's heading differs from its heading at every
        // earlier base.
        let fans_at = |b: usize| -> usize {
            (0..n)
                .filter(|&i| n <= 2 || bases[..b].iter().all(|e| (e[n - 1 + i] - bases[b][n - 1 + i]).abs() >= 1e-9))
                .count()
        };
        let seeds = route_seeds_fanned(&pb, &f);
        let sizes: Vec<usize> = (0..bases.len()).map(|b| 1 + FAN.len() * fans_at(b)).collect();
        assert_eq!(seeds.len(), sizes.iter().sum::<usize>(), "{n} vehicles");
        if n > 2 {
            assert!(seeds.len() < bases.len() * (1 + FAN.len() * n), "{n} vehicles: repeated headings fanned once");
        }
        let mut at = 0;
        for (base, size) in bases.iter().zip(sizes) {
            let block = &seeds[at..at + size];
            at += size;
            assert_eq!(&block[0], base);
            for g in block {
                assert_eq!(g[..n - 1], base[..n - 1], "shares unchanged");
                let moved: Vec<f64> = (0..n).map(|i| turned(g[n - 1 + i], base[n - 1 + i])).collect();
                assert!(moved.iter().all(|d| offsets.iter().any(|o| (d - o).abs() < 1e-12)), "{moved:?}");
                assert!(moved.iter().filter(|d| d.abs() > 0.0).count() <= 1, "{moved:?}");
            }
        }
        let distinct: std::collections::BTreeSet<Vec<u64>> =
            seeds.iter().map(|g| g.iter().map(|v| v.to_bits()).collect()).collect();
        assert_eq!(distinct.len(), seeds.len(), "the seeds are distinct");
    }
    // Flat ground: the bases only, the decoupled candidate first.
    let flat = common::load("collision-avoidance", Default::default());
    let f = fields(&flat);
    let seeds = route_seeds_fanned(&flat, &f);
    assert_eq!(seeds[0], decoupled_genes(&flat, &f).unwrap());
    assert!(seeds.len() <= 5, "{seeds:?}");
}

/// At W = 0 the optimum of J decouples by arrival role (PROBLEM.md §7): the time term runs to
/// the last arrival, so transversality at the early vehicle's arrival zeroes its own part of
/// H, |λᵢ|Vᵢ = K f̂ᵢ, and its share at t = 0 is K f̂ᵢ(start) / L0 — the share the role seeds
/// (`decoupled_genes_with_last`) start from. Checked on the polished plan over the hills.
#[test]
fn at_w_zero_the_early_vehicles_share_is_its_masking_density_over_l0() {
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::{genes::route_seeds_fanned, plan, Select};
    // The hills' second route moved west of the first (300 ft apart or more), from the
    // flank of the hills (K f̂ = 0.2 there): no separation constraint binds, so the optimum is
    // the smooth decoupled one.
    let text = common::HILLS_LTP.replacen(
        "start = [500.0, 1700.0]\ntarget = [1000.0, 740.0]",
        "start = [500.0, 1100.0]\ntarget = [150.0, 200.0]",
        1,
    );
    assert_ne!(text, common::HILLS_LTP);
    let pb = common::from_text(&text, Default::default()).with_w(0.0);
    let seeds = route_seeds_fanned(&pb, &noe::problem::value::fields(&pb));
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 2048, 12, Select::Cost, 4, 16, false);
    let r = plan(&pb, &mut ev, &opts, &seeds, |_| {}).unwrap();
    let o = &r.outcome;
    assert!(r.feasible, "{o:?}");
    let early = if o.arrival[0] < o.arrival[1] { 0 } else { 1 };
    let cost = &pb.scenario.cost;
    let (fhat, l0) = common::start_masking(&pb);
    let want = cost.k * fhat[early] / l0;
    let got = r.params.share(early);
    // PROBLEM.md §11's shares Lᵢ(0) / Σ Lⱼ(0) (each vehicle on its alone cost) are farther off.
    let alone_density = |i: usize| (1.0 - cost.k) + cost.k * fhat[i];
    let section_11 = alone_density(early) / (alone_density(0) + alone_density(1));
    println!(
        "early vehicle {early}: share {got:.6} against K f̂ / L0 = {want:.6} (§11's {section_11:.6}); H after the first arrival {:.2e}",
        o.h_after_first_arrival
    );
    assert!((got - want).abs() < (got - section_11).abs(), "{got} nearer §11's {section_11} than {want}");
    // The polish stops with H ~1e-3 after the first arrival, which is the early vehicle's own
    // H, so its share is off by ~H/L0 (measured 0.6 %): 2 % holds that with room.
    assert!((got - want).abs() < 0.02 * want, "early vehicle {early}: share {got} against {want}");
}

/// The clouds about the decoupled bases (`search::cloud`). Over gabon-crossing, where a
/// base's own shot misses (a vehicle's cross-track moves ~2.5e7 ft per radian of its
/// heading), some pick shoots onto the hitting set in the basin of the best answer known
/// (vehicle 1 last: 262.97 at dt, its hits 262.8–263.9 at 8 × dt), below the vehicle-2-last
/// basin (265.02) that seeds 3–5 of the GA found without the clouds; the picks depend on the
/// problem only (the same for every `--seed`), one batch of CLOUD flights per base and spread.
/// Over flat ground, where the bases' shots hit, there are none.
#[test]
fn clouds_about_the_bases_reach_the_best_basin_where_the_miss_is_chaotic() {
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::cloud::{cloud_seeds, CLOUD, PICKS, SPREADS};
    use noe::search::{at_step_factor, genes::route_bases, shoot::screen_all, Select};
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let flat = common::load("collision-avoidance", Default::default());
    let f = noe::problem::value::fields(&flat);
    let flat_bases = route_bases(&flat, &f);
    assert!(!flat_bases.is_empty());
    assert_eq!(cloud_seeds(&flat, &flat_bases, &mut ev, Select::Cost).unwrap(), (Vec::new(), 0));
    if common::shared_terrain("srtm", "the gabon-crossing part").is_none() {
        return;
    }
    std::env::set_current_dir(common::root()).unwrap();
    let pb = noe::problem::Problem::load(&common::scenario_path("gabon-crossing"), Default::default()).unwrap();
    let coarse = at_step_factor(&pb, 8);
    let fields = noe::problem::value::fields(&pb);
    let bases = route_bases(&pb, &fields);
    let (picks, evaluations) = cloud_seeds(&coarse, &bases, &mut ev, Select::Cost).unwrap();
    let clouds = bases.len() * SPREADS.len();
    assert_eq!(evaluations, (clouds * CLOUD) as u64);
    assert!(!picks.is_empty() && picks.len() <= clouds * PICKS, "{} picks of {clouds} clouds", picks.len());
    let again = cloud_seeds(&coarse, &bases, &mut ev, Select::Cost).unwrap().0;
    assert_eq!(picks.len(), again.len());
    assert!(picks.iter().flatten().zip(again.iter().flatten()).all(|(a, b)| a.to_bits() == b.to_bits()));
    let best = screen_all(&coarse, &picks, Select::Cost)
        .into_iter()
        .filter_map(|(hit, _)| hit.map(|(cost, _)| cost))
        .fold(f64::INFINITY, f64::min);
    assert!(best < 264.0, "the clouds' best hit costs {best}: not the vehicle-1-last basin");
}

/// The wide clouds (`search::cloud::SPREADS`) reach a basin the narrow ones miss: over a
/// held-out two-vehicle crossing of N44W072 (tests/scenarios/h2418-07.toml), vehicle 1 down a
/// valley ~1700 ft from its route in the narrow clouds' basins, 0.05 rad of heading from the
/// bases. With the narrow clouds alone the plan's `paper` c1 was 302.747056 on seeds 1, 3, 4,
/// 6 and 304.79 or 304.42 on seeds 2, 5, 7, where the GA's picks missed that basin; with both
/// 302.747056 on each. At the GA's step the narrow picks' best hit has c1 305.97, the
/// wide ones' 303.18 (an f32 screen: a margin of 1 is ~100 times its rounding).
#[test]
fn wide_clouds_reach_a_basin_the_narrow_ones_miss() {
    use noe::backend::{BackendKind, Evaluator, Precision};
    use noe::search::cloud::{cloud_seeds, cloud_seeds_at, SPREADS};
    use noe::search::{at_step_factor, genes::route_bases, shoot::screen_all, Select};
    if common::shared_terrain("srtm/N44W072.hgt", "the wide-cloud check").is_none() {
        return;
    }
    std::env::set_current_dir(common::root()).unwrap();
    let pb =
        noe::problem::Problem::load(&common::root().join("tests/scenarios/h2418-07.toml"), Default::default()).unwrap();
    let coarse = at_step_factor(&pb, 8);
    let bases = route_bases(&pb, &noe::problem::value::fields(&pb));
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let best = |picks: &[Vec<f64>]| {
        screen_all(&coarse, picks, Select::Paper)
            .into_iter()
            .filter_map(|(hit, _)| hit.map(|(c1, _)| c1))
            .fold(f64::INFINITY, f64::min)
    };
    let narrow = best(&cloud_seeds_at(&coarse, &bases, &mut ev, Select::Paper, &SPREADS[..1]).unwrap().0);
    let (both, evaluations) = cloud_seeds(&coarse, &bases, &mut ev, Select::Paper).unwrap();
    assert_eq!(evaluations, (bases.len() * SPREADS.len() * noe::search::cloud::CLOUD) as u64);
    let both = best(&both);
    assert!(both < 304.0 && both < narrow - 1.0, "c1 of the best hit: {both} with the wide clouds, {narrow} without");
}
