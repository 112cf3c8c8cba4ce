//! Multiple shooting (`search::multiple`): on smooth ground it finds the polished single-shot
//! extremal again (same flight, transversality met), and over davos' 10 m DEM, where single
//! shooting finds no hitting extremal, it gives an alone path that arrives, traced through
//! its nodes.

mod common;

use noe::backend::cpu::evaluate_f64;
use noe::backend::{BackendKind, Evaluator, Precision};
use noe::search::multiple::{Solution, CELLS_PER_SEGMENT};
use noe::search::{plan, polish::polish, Select};

#[test]
fn on_smooth_ground_multiple_shooting_finds_the_polished_extremal_again() {
    // Two vehicles over Gaussian hills (LTP, K = 0.5): the polished J minimum along the
    // hitting curve, then multiple shooting from its own flight with the share free and
    // H after the first arrival = 0 as the extra equation.
    let pb = common::from_text(&common::hills_with(2), Default::default());
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 1024, 20, Select::Cost, 4, 16, false);
    let r = plan(&pb, &mut ev, &opts, &[], |_| {}).unwrap();
    assert!(r.feasible, "{:?}", r.outcome);
    let polished = polish(&pb, &r.params, Select::Cost, 40, None);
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

#[test]
fn over_davos_dem_the_alone_path_arrives_by_multiple_shooting() {
    let dir = common::root().join("../shared/terrain/geotiff");
    if !dir.is_dir() {
        assert!(std::env::var("CI").is_err(), "CI: ../shared/terrain is missing");
        eprintln!("skipped: ../shared/terrain is not here");
        return;
    }
    std::env::set_current_dir(common::root()).unwrap();
    let pb = noe::problem::Problem::load(&common::scenario_path("davos"), Default::default()).unwrap();
    let single = pb.alone(0).unwrap();
    let mut ev = Evaluator::open(BackendKind::Cpu, Precision::F32).unwrap();
    let opts = common::search_options(1, 256, 12, Select::Cost, 2, 8, true);
    // Without the homotopy (single shooting over the DEM) the alone path does not arrive.
    let plain = plan(&single, &mut ev, &noe::search::Options { homotopy: false, ..opts }, &[], |_| {}).unwrap();
    assert!(!plain.feasible, "single shooting arrived: {:?}", plain.outcome);
    let r = plan(&single, &mut ev, &opts, &[], |_| {}).unwrap();
    assert!(r.feasible, "{:?}", r.outcome);
    assert_eq!(r.smoothing_reached, Some(Some(0.0)));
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
