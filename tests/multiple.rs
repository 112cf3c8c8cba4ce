//! Multiple shooting (`search::multiple`): on smooth ground it finds the polished single-shot
//! extremal again (same flight, transversality met), and over davos' 10 m DEM, where single
//! shooting finds no hitting extremal, it gives an alone path that arrives, traced through
//! its nodes. Started on a value function's descent path (`search::descent`) it is the
//! straight extremal over flat ground and follows a valley single shooting cannot. A point
//! polished at the GA's step is found at dt by nodes where single shooting loses it, and by
//! the polish's small budget at dt where it does not. From an extremal with its share held
//! off the minimum, the share descent (`search::shares`) comes down to it; with the
//! arrivals made equal instead of the transversality row, the solve finds the point of the
//! hitting curve where they meet.

mod common;

use noe::backend::cpu::evaluate_f64;
use noe::backend::{BackendKind, Evaluator, Precision};
use noe::search::multiple::{Solution, CELLS_PER_SEGMENT};
use noe::search::{
    plan,
    polish::{polish, Budget},
    Select,
};

/// Two vehicles over Gaussian hills (`common::hills_with(2)`, LTP) and the search's answer
/// there (seed 1, population 1024, 20 generations, `cost`, no homotopy), feasible.
fn searched_hills() -> (noe::problem::Problem, noe::search::Plan) {
    searched(common::from_text(&common::hills_with(2), Default::default()))
}

/// The search's answer over `pb` (seed 1, population 1024, 20 generations, `cost`, no
/// homotopy), feasible.
fn searched(pb: noe::problem::Problem) -> (noe::problem::Problem, noe::search::Plan) {
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 1024, 20, Select::Cost, 4, 16, false);
    let r = plan(&pb, &mut ev, &opts, &[], |_| {}).unwrap();
    assert!(r.feasible, "{:?}", r.outcome);
    (pb, r)
}

#[test]
fn on_smooth_ground_multiple_shooting_finds_the_polished_extremal_again() {
    // Two vehicles over Gaussian hills (LTP, K = 0.5): the polished J minimum along the
    // hitting curve, then multiple shooting from its own flight with the share free and
    // H after the first arrival = 0 as the extra equation.
    let (pb, r) = searched_hills();
    let polished = polish(&pb, &r.params, Select::Cost, Budget::rounds(40), None);
    let single = evaluate_f64(&pb, &polished.params);
    let start = Solution::along(&pb, &polished.params, CELLS_PER_SEGMENT).expect("a layout");
    assert!(start.times.len() >= 4, "{} nodes", start.times.len());
    let mut evals = 0;
    let ms = start.solve(&pb, &mut evals).expect("multiple shooting converges");
    let (j_ms, j_single) = (ms.outcome.c1 + ms.outcome.c2, single.c1 + single.c2);
    // The polish stops where J's slope along the curve is below 1e-5 J per radian; at the
    // curve's minimum J is flat to second order, so the two agree far closer than that.
    assert!((j_ms / j_single - 1.0).abs() < 1e-7, "J: multiple {j_ms} single {j_single}");
    // The transversality row is solved to the residual's tolerance (1e-9 ft over a segment
    // of ~1e3 ft: H ~ 1e-12); the polish's own H is only near zero.
    assert!(ms.outcome.h_after_first_arrival.abs() < 1e-9, "H {}", ms.outcome.h_after_first_arrival);
    for i in 0..2 {
        assert!(ms.outcome.miss[i] < 1e-6, "vehicle {i}: miss {}", ms.outcome.miss[i]);
        assert!((ms.params.psi[i] - polished.params.psi[i]).abs() < 1e-4, "{:?} {:?}", ms.params, polished.params);
    }
    // Over smooth ground the chain of segments is the single shot of its parameters.
    let again = evaluate_f64(&pb, &ms.params);
    for i in 0..2 {
        assert!((again.arrival[i] - ms.outcome.arrival[i]).abs() < 1e-6, "{again:?}\n{:?}", ms.outcome);
    }
    assert!((again.c1 / ms.outcome.c1 - 1.0).abs() < 1e-9);
}

/// Scenario `name`, whose DEM lies in `../shared/terrain/{sub}`; `None` (the test skipped,
/// saying why) where that folder is missing, a failure under CI.
fn over_shared_terrain(sub: &str, name: &str) -> Option<noe::problem::Problem> {
    common::shared_terrain(sub, name)?;
    std::env::set_current_dir(common::root()).unwrap();
    Some(noe::problem::Problem::load(&common::scenario_path(name), Default::default()).unwrap())
}

#[test]
fn over_davos_dem_the_alone_path_arrives_by_multiple_shooting() {
    let Some(pb) = over_shared_terrain("geotiff", "davos") else {
        return;
    };
    let single = pb.alone(0).unwrap();
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 256, 12, Select::Cost, 2, 8, true);
    // Without the homotopy (single shooting over the DEM) the alone path does not arrive.
    let plain = plan(&single, &mut ev, &noe::search::Options { homotopy: false, ..opts }, &[], |_| {}).unwrap();
    assert!(!plain.feasible, "single shooting arrived: {:?}", plain.outcome);
    let r = plan(&single, &mut ev, &opts, &[], |_| {}).unwrap();
    assert!(r.feasible, "{:?}", r.outcome);
    assert_eq!(r.smoothing_reached, Some(Some(0.0)));
    // No screened heading hit over the DEM, so the homotopy ran without the polish first
    // (which ends infeasible there, as `plain` did).
    assert_eq!(r.phases.polish, 0.0, "the polish ran: {:?}", r.phases);
    let nodes = r.nodes.as_ref().expect("the answer flies through nodes");
    assert!(r.outcome.miss[0] < 1e-6, "miss {}", r.outcome.miss[0]);
    // The traced path (what the outputs draw) ends on the target, through the nodes.
    let pts = noe::output::paths::trace_plan(&single, &r, 5);
    let end = pts.last().expect("points");
    let target = single.scenario.vehicles[0].target;
    let d = ((end.x - target[0]).powi(2) + (end.y - target[1]).powi(2)).sqrt();
    assert!(d < 1e-3, "trace ends {d} from the target ({} nodes)", nodes.times.len());
    // The alone cost is within 1 % of the value function's T(start) (the FMM's
    // first-order error on this grid and the isotropic LTP speed: 0.3 % here).
    let fields = noe::problem::value::fields(&pb);
    let start = pb.scenario.vehicles[0].start;
    let t = fields[0].at(start[0], start[1]);
    assert!((r.outcome.c1 / t - 1.0).abs() < 0.01, "c1 {} against T(start) {t}", r.outcome.c1);
}

/// Multiple shooting from the value function's descent path (`search::descent`). Over flat
/// ground the path is the straight line and ∇T its exact costate, so the solve starts at the
/// extremal: the alone cost is L |target − start| / V (to 1e-9: RK4 on a straight line is
/// exact up to rounding) and T(start) matches it to the factored FMM's error (1e-4 here).
#[test]
fn over_flat_ground_the_descent_path_is_the_straight_extremal() {
    let pb = common::load("collision-avoidance", Default::default());
    assert!(pb.terrain.is_flat, "the test wants flat ground");
    let fields = noe::problem::value::fields(&pb);
    for i in 0..2 {
        let single = pb.alone(i).unwrap();
        let v = &pb.scenario.vehicles[i];
        let mut evals = 0;
        let ms = noe::search::descent::alone(&single, &fields[i], &mut evals).expect("the solve converges");
        let dist = ((v.target[0] - v.start[0]).powi(2) + (v.target[1] - v.start[1]).powi(2)).sqrt();
        let h = pb.terrain.height(v.start[0], v.start[1]).unwrap();
        let exact = pb.scenario.cost.density(h) * dist / v.speed;
        assert!(ms.outcome.miss[0] < 1e-6, "vehicle {i}: miss {}", ms.outcome.miss[0]);
        assert!((ms.outcome.c1 / exact - 1.0).abs() < 1e-9, "vehicle {i}: c1 {} exact {exact}", ms.outcome.c1);
        let t = fields[i].at(v.start[0], v.start[1]);
        assert!((t / exact - 1.0).abs() < 1e-4, "vehicle {i}: T(start) {t} exact {exact}");
        // The straight line's heading, to the solve's tolerance.
        let psi = (v.target[1] - v.start[1]).atan2(v.target[0] - v.start[0]);
        assert!((ms.params.psi[0] - psi).abs() < 1e-9, "vehicle {i}: ψ {} against {psi}", ms.params.psi[0]);
    }
}

/// Along a valley single shooting does not find the value route (transverse deviations grow
/// exponentially, so the headings that follow it form a basin far narrower than the scan's
/// 0.5°): on cumberland-crossing vehicle 1's scan arrives over the ridge, 20 % above
/// T(start); from the descent path multiple shooting follows the valley, within the FMM's
/// discretisation and isotropic-LTP error of T(start) (0.23 % measured; 1 % allowed).
#[test]
fn along_a_valley_the_alone_path_follows_the_value_route() {
    let Some(pb) = over_shared_terrain("asc", "cumberland-crossing") else {
        return;
    };
    let fields = noe::problem::value::fields(&pb);
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 256, 12, Select::Cost, 2, 8, true);
    let v = &pb.scenario.vehicles[0];
    let t = fields[0].at(v.start[0], v.start[1]);
    let (_, scan) = noe::search::alone::alone_path(&pb, 0, None, &mut ev, &opts).unwrap();
    assert!(scan.feasible, "{:?}", scan.outcome);
    assert!(scan.outcome.c1 > 1.1 * t, "the scan found the valley: c1 {} T(start) {t}", scan.outcome.c1);
    let (single, r) = noe::search::alone::alone_path(&pb, 0, Some(&fields[0]), &mut ev, &opts).unwrap();
    assert!(r.feasible, "{:?}", r.outcome);
    assert!((r.outcome.c1 / t - 1.0).abs() < 0.01, "c1 {} against T(start) {t}", r.outcome.c1);
    // The traced answer (a single shot where its heading, solved to ~1e-12 rad, flies the
    // valley to the target; else through its nodes) ends on the target.
    let pts = noe::output::paths::trace_plan(&single, &r, 5);
    let end = pts.last().expect("points");
    let d = ((end.x - v.target[0]).powi(2) + (end.y - v.target[1]).powi(2)).sqrt();
    assert!(d < 1e-3, "trace ends {d} from the target");
}

#[test]
fn over_smooth_hills_the_roughness_homotopy_comes_down_to_an_extremal_near_the_searchs_optimum() {
    // Where single shooting works, the homotopy (terrain smoothed by a twentieth of the
    // route at first, each start searched from that terrain's route seeds, two hits polished
    // and solved, the cheaper followed) must come down to the scenario's terrain on a hitting
    // extremal whose J is near the full search's answer there.
    let pb = common::from_text(&common::hills_with(2), Default::default());
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 1024, 20, Select::Cost, 4, 16, false);
    let seeds = noe::search::genes::route_seeds_fanned(&pb, &noe::problem::value::fields(&pb));
    let direct = plan(&pb, &mut ev, &opts, &seeds, |_| {}).unwrap();
    assert!(direct.feasible, "{:?}", direct.outcome);
    let r = noe::search::roughness::continue_in_roughness(&pb, &mut ev, &opts, noe::search::roughness::Start::Searched)
        .unwrap();
    assert_eq!(r.reached, Some(0.0));
    let a = r.answer.expect("an answer over the scenario's terrain");
    let (j_h, j_d) = (a.outcome.c1 + a.outcome.c2, direct.outcome.c1 + direct.outcome.c2);
    // Here the homotopy's extremal ends over the scenario's terrain with the shares held (J
    // 31.4746, arrivals near the kink of max tᵢ), the share descent (`search::shares`) takes
    // it to 31.4203 (arrivals 24.40 / 24.36 s), and the solve with the arrivals meeting to
    // 31.416838 (both 24.376579 s); the search without the homotopy (these options) ends in
    // another basin, J 43.9118 (`noe plan` on this scenario: 31.4168). Measured 2026-12-24;
    // the bound is what this fallback promises: no worse than the search's answer by more
    // than 0.5 %.
    assert!(j_h <= j_d * 1.005, "homotopy J {j_h} against the search's {j_d}");
    for i in 0..2 {
        assert!(a.outcome.arrived[i] && a.outcome.miss[i] < 1e-6, "vehicle {i}: {:?}", a.outcome);
    }
    // No H check: near the kink transversality does not hold (H after the first arrival
    // 0.081 at the answer).
}

#[test]
fn a_basin_the_scenario_dt_loses_is_solved_there_by_nodes() {
    // gabon-crossing's best basin (J 263.88, found by the GA on seeds 1 and 2): polished at
    // the GA's step (8 × dt), then its flight there cut into nodes and solved at dt with the
    // shares held (`search::at_dt_by_nodes`, the plan's fallback where single shooting at dt
    // loses such a point: on seed 2 it missed by 75 ft there and nothing closed it).
    let Some(pb) = over_shared_terrain("srtm", "gabon-crossing") else { return };
    let rough = noe::search::at_step_factor(&pb, 8);
    let start = noe::search::genes::from_genes(&[0.6901329194379683, 0.09515237357227946, 2.561177721332461]);
    let near = polish(&rough, &start, Select::Cost, Budget::rounds(40), None);
    assert!(noe::search::feasible(&rough, &near.outcome), "{:?}", near.outcome);
    let mut evals = 0;
    let s = noe::search::at_dt_by_nodes(&pb, &rough, &near.params, Select::Cost, None, &mut evals)
        .expect("the nodes solve at dt");
    assert!(noe::search::feasible(&pb, &s.outcome), "{:?}", s.outcome);
    assert!(!s.times.is_empty(), "an answer by nodes");
    // RK4's error at 8 × dt moves J by ~1e-5 of itself here (263.8833 at 8 × dt, 263.8840
    // at dt); 1e-4 also bounds the second-order loss of the held shares.
    let (j, j_rough) = (s.outcome.c1 + s.outcome.c2, near.outcome.c1 + near.outcome.c2);
    assert!((j / j_rough - 1.0).abs() < 1e-4, "J at dt {j}, at 8 × dt {j_rough}");
    for i in 0..2 {
        assert!(s.outcome.miss[i] < 1.0, "vehicle {i}: miss {}", s.outcome.miss[i]);
    }
}

#[test]
fn the_small_budget_at_dt_from_a_minimum_at_the_gas_step_reaches_the_full_polishs_answer() {
    // `Budget::from_minimum` (the plan's polish at dt of a point polished at the GA's step):
    // on case 1 that minimum moves at dt by the step's RK4 error only, so the small budget
    // ends where the full one does. 1e-9 of J: the polish's stopping slope (1e-5 J per rad,
    // curvature ~1e3 per rad²) moves J by ~1e-10 of itself.
    let pb = common::load("collision-avoidance", Default::default());
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let answer =
        plan(&pb, &mut ev, &common::search_options(1, 1024, 12, Select::Cost, 4, 16, false), &[], |_| {}).unwrap();
    let rough = noe::search::at_step_factor(&pb, 8);
    let near = polish(&rough, &answer.params, Select::Cost, Budget::rounds(40), None);
    assert!(noe::search::feasible(&rough, &near.outcome), "{:?}", near.outcome);
    let small = polish(&pb, &near.params, Select::Cost, Budget::from_minimum(), None);
    let full = polish(&pb, &near.params, Select::Cost, Budget::rounds(40), None);
    let j = |p: &noe::search::polish::Polished| p.outcome.c1 + p.outcome.c2;
    assert!(noe::search::feasible(&pb, &small.outcome), "{:?}", small.outcome);
    assert!((j(&small) / j(&full) - 1.0).abs() < 1e-9, "J small budget {} full {}", j(&small), j(&full));
    assert!(small.evaluations <= full.evaluations, "{} > {}", small.evaluations, full.evaluations);
}

#[test]
fn from_a_held_extremal_the_share_descent_comes_down_to_the_searchs_minimum() {
    // Two vehicles over Gaussian hills: the search's minimum of J along the hitting curve,
    // then a hitting extremal of the same layout with the share held 0.05 away from it (J 3 %
    // higher), descended by held solves (`search::shares`) until a step finds J rising, and
    // finished by the transversality Newton.
    let (pb, r) = searched_hills();
    let j_min = r.outcome.c1 + r.outcome.c2;
    let mut evals = 0;
    // Walked there in steps of 0.01, on whichever side the held solves converge.
    let at_min = Solution::along(&pb, &r.params, CELLS_PER_SEGMENT).expect("a layout").with_free_shares(false);
    let walk = |d: f64, evals: &mut u64| {
        let mut s = at_min.clone();
        for _ in 0..5 {
            s.params.shares[0] += d;
            s = s.solve(&pb, evals)?;
        }
        Some(s)
    };
    let off = walk(0.01, &mut evals).or_else(|| walk(-0.01, &mut evals)).expect("held solves 0.05 away");
    let j_off = off.outcome.c1 + off.outcome.c2;
    assert!(j_off > j_min * (1.0 + 1e-3), "J {j_off} held 0.05 away, {j_min} at the minimum");
    let down = noe::search::shares::descend(&pb, &off, Select::Cost, None, &mut evals);
    let j = down.outcome.c1 + down.outcome.c2;
    // The Newton finish solves the transversality row (H after the first arrival = 0 to the
    // residual's 1e-9), the search's minimum: J flat there to second order, so the polish's
    // stopping slope (1e-5 J per rad) leaves the two within 1e-9 of J.
    assert!(down.free_shares, "the transversality Newton finished the descent");
    assert!((j / j_min - 1.0).abs() < 1e-9, "descended J {j}, the search's {j_min} (from {j_off})");
    assert!(down.outcome.h_after_first_arrival.abs() < 1e-9, "H {}", down.outcome.h_after_first_arrival);
    assert!(noe::search::feasible(&pb, &down.outcome), "{:?}", down.outcome);
    for i in 0..2 {
        assert!(down.outcome.miss[i] < 1e-6, "vehicle {i}: miss {}", down.outcome.miss[i]);
    }
}

#[test]
fn where_the_polish_sticks_over_rough_ground_the_descent_by_nodes_goes_on() {
    // A held-out two-vehicle crossing of the Cumberland DEM (tests/scenarios/h2417-01.toml,
    // from `bench/held_out.py 2417 DIR --vehicles 2`): a hit of the screen at the GA's step
    // where a miss moves by ~2e8 ft per radian of a heading (1e-9 rad of ψ2 moves vehicle
    // 2's by 0.19 ft). The single-shooting polish of c1 takes no step from it (neither side
    // of its gradient's 1e-6 step shoots back onto the hitting curve) and says so; `--select
    // paper` answered with that point until 2026-12-25, c1 281.745918, above the c1 of the
    // `cost` answer's own point (281.330686). Cut into nodes and descended by held solves
    // (`search::shares`), c1 comes down to 280.971198, the minimum the polish reaches from
    // that `cost` point (280.971189: the descent stops at share steps of 1e-3, 9e-6 above
    // it). Deterministic on the CPU: the bound, 1e-5, covers a compiler's last bits.
    if common::shared_terrain("asc/jacksboro_fault_dem.asc", "the stuck polish's descent").is_none() {
        return;
    }
    let scenario = common::root().join("tests/scenarios/h2417-01.toml");
    let pb = noe::problem::Problem::load(&scenario, Default::default()).unwrap_or_else(|e| panic!("{e}"));
    let rough = noe::search::at_step_factor(&pb, 8);
    let hit = noe::search::genes::from_genes(&[0.6567655948510966, -1.073310595692183, 2.0390821772224976]);
    let stuck = polish(&rough, &hit, Select::Paper, Budget::rounds(noe::search::polish::ROUNDS), None);
    assert!(stuck.stuck, "the polish moved: c1 {}", stuck.outcome.c1);
    assert_eq!(stuck.params.psi[..2], hit.psi[..2], "a stuck polish stays where it started");
    // At dt its single shot misses (so the plan solves it there by nodes, as
    // `search::at_dt_by_nodes` does): held, the old answer; descended, the new one.
    let at_dt = evaluate_f64(&pb, &hit);
    assert!(!noe::search::feasible(&pb, &at_dt), "{at_dt:?}");
    let mut evals = 0;
    let held = Solution::along(&rough, &hit, CELLS_PER_SEGMENT)
        .expect("a layout")
        .with_free_shares(false)
        .solve_with(&pb, &mut evals, noe::search::multiple::Effort::FROM_GUESS)
        .expect("the held solve converges");
    assert!((held.outcome.c1 - 281.745918).abs() < 1e-5, "held c1 {}", held.outcome.c1);
    let down = noe::search::at_dt_by_nodes(&pb, &rough, &hit, Select::Paper, None, &mut evals).expect("a solve");
    assert!(noe::search::feasible(&pb, &down.outcome), "{:?}", down.outcome);
    assert!((down.outcome.c1 - 280.971198).abs() < 1e-5, "descended c1 {} (from {})", down.outcome.c1, held.outcome.c1);
}

/// The paper's case 1 (two vehicles crossing over flat ground) and the search's answer there
/// (seed 1, population 1024, 20 generations, `cost`, no homotopy), feasible.
fn searched_case1() -> (noe::problem::Problem, noe::search::Plan) {
    searched(common::load("collision-avoidance", Default::default()))
}

#[test]
fn arriving_together_solves_the_hitting_extremal_whose_arrivals_meet() {
    // The paper's case 1 (two vehicles crossing over flat ground): from the search's J
    // minimum along the hitting curve (arrivals 20.9 and 27.0 s, both in the last segment),
    // the same layout solved with the share free and the difference of the arrival times in
    // place of the transversality row (`arriving_together`: where J's minimum is where two
    // arrivals meet, J has a kink there and the transversality row no solution near).
    let (pb, r) = searched_case1();
    let a = &r.outcome.arrival;
    assert!((a[0] - a[1]).abs() > 1.0, "arrivals {:?}", &a[..2]);
    let j_min = r.outcome.c1 + r.outcome.c2;
    let cut = Solution::along(&pb, &r.params, CELLS_PER_SEGMENT).expect("a layout");
    let mut evals = 0;
    let met = cut
        .arriving_together([0, 1])
        .solve_with(&pb, &mut evals, noe::search::multiple::Effort::FROM_GUESS)
        .expect("the arrivals meet on the hitting curve");
    let o = &met.outcome;
    // The row is solved to the residual's 1e-9 ft: the arrivals agree to 1e-9 ft at 80-90
    // ft/s.
    assert!((o.arrival[0] - o.arrival[1]).abs() < 1e-10, "arrivals {:?}", &o.arrival[..2]);
    for i in 0..2 {
        assert!(o.miss[i] < 1e-6, "vehicle {i}: miss {}", o.miss[i]);
    }
    // A point of the same hitting curve, seconds of arrival from its minimum: J above it.
    let j = o.c1 + o.c2;
    assert!(j > j_min * (1.0 + 1e-6), "J {j} where the arrivals meet, {j_min} at the curve's minimum");
    assert!(met.free_shares && met.together == Some([0, 1]));
    // Over flat ground the chain of segments is the single shot of its parameters.
    let again = evaluate_f64(&pb, &met.params);
    for i in 0..2 {
        assert!((again.arrival[i] - o.arrival[i]).abs() < 1e-6, "{again:?}\n{o:?}");
    }
}

#[test]
fn a_gap_row_holds_the_arrival_gap_with_the_shares_held_elsewhere() {
    // The paper's case 1 (flat ground) solved without a gap (arrivals ~6 s apart), then its
    // layout solved over the same scenario with `arrival_gap = 5 s`, from a solution whose
    // share is held: the gap takes the share's freedom (`System::gaps`), so the solve moves
    // the share and meets the gap instead of failing. For two vehicles the misses and the gap
    // are three equations in (s, ψ1, ψ2): single shooting onto them (`shoot_to`, the gap
    // among its residuals) from the same parameters lands on the same point.
    use noe::search::genes::{from_genes, genes};
    use noe::search::shoot::{shoot_to, Active};
    let (free, r) = searched_case1();
    let before = r.outcome.arrival[1] - r.outcome.arrival[0];
    assert!((before - 5.0).abs() > 0.5, "arrivals {:?}", &r.outcome.arrival[..2]);
    let mut pb = free.clone();
    pb.scenario.requirements.gaps = vec![noe::scenario::Gap { first: 0, then: 1, seconds: 5.0 }];
    let cut = Solution::along(&pb, &r.params, CELLS_PER_SEGMENT).expect("a layout");
    let mut evals = 0;
    let solved = cut
        .with_free_shares(false)
        .solve_with(&pb, &mut evals, noe::search::multiple::Effort::FROM_GUESS)
        .expect("the gap's row solves with the share held");
    let o = &solved.outcome;
    // Solved to the residual's 1e-9 ft at 90 ft/s: the gap to 1e-10 s.
    let gap = o.arrival[1] - o.arrival[0];
    assert!((gap - 5.0).abs() < 1e-10, "gap {gap} s (before {before} s)");
    for i in 0..2 {
        assert!(o.miss[i] < 1e-6, "vehicle {i}: miss {}", o.miss[i]);
    }
    assert!(noe::search::feasible(&pb, o), "{o:?}");
    assert!((solved.params.shares[0] - r.params.shares[0]).abs() > 1e-4, "the share moved");
    let mut shot_evals = 0;
    let hit = shoot_to(&pb, &genes(&r.params), Active::default(), 30, &mut shot_evals).expect("a single shot hits");
    let shot = from_genes(&hit.x);
    // Both solve the same equations to ~1e-9 ft; over ~20 s flights that is ~1e-9 in the
    // parameters, so 1e-7 leaves room for the two Newton paths' ends.
    assert!((shot.shares[0] - solved.params.shares[0]).abs() < 1e-7, "{shot:?}\n{:?}", solved.params);
    for i in 0..2 {
        assert!((shot.psi[i] - solved.params.psi[i]).abs() < 1e-7, "{shot:?}\n{:?}", solved.params);
    }
}

#[test]
fn the_gap_continuation_follows_the_plan_with_the_gaps_orders_to_the_asked_gap() {
    // The paper's case 1 (flat ground) planned without a gap arrives ~6 s apart; asked for
    // 3 s, the continuation in the gap's seconds (`gaps::continue_in_gaps`) follows that plan
    // from its own gap to 3 s, each step a multiple-shooting solve with the gap's row. Asked
    // for −3 s (the other order), it does not start: the way would pass through equal
    // arrival times.
    use noe::search::gaps::continue_in_gaps;
    let (free, r) = searched_case1();
    let own = r.outcome.arrival[1] - r.outcome.arrival[0];
    assert!(own > 4.0, "arrivals {:?}", &r.outcome.arrival[..2]);
    let mut pb = free.clone();
    pb.scenario.requirements.gaps = vec![noe::scenario::Gap { first: 0, then: 1, seconds: 3.0 }];
    let met = continue_in_gaps(&pb, &r, None);
    assert_eq!(met.from, vec![own]);
    assert!(met.not_started.is_none(), "{:?}", met.not_started);
    assert_eq!(met.reached, 1.0);
    let a = met.answer.expect("the continuation reaches the asked gap");
    let o = &a.outcome;
    // The last solve meets its rows to 1e-9 ft at 80–90 ft/s: the gap to ~1e-11 s; the
    // answer's single shot (flat ground flies it again) to the same within 1e-8 s.
    let gap = o.arrival[1] - o.arrival[0];
    assert!((gap - 3.0).abs() < 1e-8, "gap {gap} s (own {own} s)");
    for i in 0..2 {
        assert!(o.miss[i] < 1e-6, "vehicle {i}: miss {}", o.miss[i]);
    }
    assert!(noe::search::feasible(&pb, o), "{o:?}");
    pb.scenario.requirements.gaps[0].seconds = -3.0;
    let other = continue_in_gaps(&pb, &r, None);
    assert!(other.answer.is_none() && other.not_started.is_some(), "reached {}", other.reached);
}
