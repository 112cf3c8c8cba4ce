//! Physics checks of the core engine (issue: core engine). Each test can fail when the
//! equations or the integrator are wrong; tolerances are stated where they are used.

mod common;

use common::*;
use noe::kernel::dynamics::{ltp_a_b, ltp_basis_gradients, Dynamics, Eval};
use noe::kernel::{initial_state, integrate, Outcome, Recorder, Status};
use noe::kernel::{State, NS};
use noe::problem::population::random_population;
use noe::problem::Params;
use noe::problem::{Overrides, Problem};
use noe::scenario::{Form, Model, MAX_VEHICLES};
use proptest::prelude::*;

fn run(pb: &Problem, p: &Params) -> Outcome {
    integrate(&Dynamics::<f64>::of(&pb), initial_state::<f64>(&pb.geom, p, pb.form), &pb.settings, &mut ())
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn ltp_equals_simplified_on_flat_ground() {
    let simp = load("collision-avoidance", Overrides { model: Some(Model::Simplified), ..Default::default() });
    let ltp = load("collision-avoidance", Overrides { model: Some(Model::Ltp), ..Default::default() });
    let pop = random_population(&simp.geom, 64, 7);
    // On flat ground the kernels take the exact flat sample; `sampled` forces the LTP model
    // through the B-spline terrain path (slopes and curvatures from the interpolant).
    let mut sampled = Dynamics::<f64>::of(&ltp);
    sampled.needs_slope = true;
    for p in &pop {
        let c = integrate(&sampled, initial_state::<f64>(&ltp.geom, p, ltp.form), &ltp.settings, &mut ());
        for (a, b) in [(run(&simp, p), run(&ltp, p)), (run(&simp, p), c)] {
            check_same(p, &a, &b);
        }
    }
}

fn check_same(p: &Params, a: &Outcome, b: &Outcome) {
    assert_eq!(a.status, b.status, "{p:?}");
    for i in 0..2 {
        // f64 throughout; only rounding may differ: 1e-12 relative.
        assert!(rel(a.arrival[i], b.arrival[i]) <= 1e-12, "{p:?}: {a:?} vs {b:?}");
        assert!(rel(a.miss[i], b.miss[i]) <= 1e-12 || (a.miss[i] - b.miss[i]).abs() < 1e-9);
        for k in 0..2 {
            assert!(rel(a.final_pos[i][k], b.final_pos[i][k]) <= 1e-12);
        }
    }
    assert!(rel(a.c1, b.c1) <= 1e-12 && rel(a.c2, b.c2) <= 1e-12);
    assert!(rel(a.min_separation, b.min_separation) <= 1e-12);
}

/// A terrain of hills for the derivative checks.
fn hills() -> Problem {
    from_text(HILLS_LTP, Overrides::default())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The interpolant's gradient and Hessian against central differences of its height.
    /// Step 1e-3 ft on a 25 ft grid: truncation ~ (1e-3)² × h''' ≈ 1e-9, rounding
    /// ~ 1e-16 × 100 / 1e-3 = 1e-11; tolerance 1e-6 in slope, 1e-6 ft⁻¹ in curvature.
    #[test]
    fn terrain_derivatives_match_central_differences(x in 0.0f64..1500.0, y in 200.0f64..2000.0) {
        let pb = hills();
        let t = &pb.terrain;
        let s = t.sample(x, y).unwrap();
        let e = 1e-3;
        let hx = (t.height(x + e, y).unwrap() - t.height(x - e, y).unwrap()) / (2.0 * e);
        let hy = (t.height(x, y + e).unwrap() - t.height(x, y - e).unwrap()) / (2.0 * e);
        prop_assert!((s.hx - hx).abs() < 1e-6, "hx {} vs {}", s.hx, hx);
        prop_assert!((s.hy - hy).abs() < 1e-6, "hy {} vs {}", s.hy, hy);
        let g = |x: f64, y: f64| { let s = t.sample(x, y).unwrap(); (s.hx, s.hy) };
        let (gxp, gxm, gyp, gym) = (g(x + e, y), g(x - e, y), g(x, y + e), g(x, y - e));
        prop_assert!((s.hxx - (gxp.0 - gxm.0) / (2.0 * e)).abs() < 1e-6);
        prop_assert!((s.hxy - (gxp.1 - gxm.1) / (2.0 * e)).abs() < 1e-6);
        prop_assert!((s.hxy - (gyp.0 - gym.0) / (2.0 * e)).abs() < 1e-6);
        prop_assert!((s.hyy - (gyp.1 - gym.1) / (2.0 * e)).abs() < 1e-6);
    }

    /// ∇a and ∇b of PROBLEM.md §4 against central differences of a(λ, p(x,y), q(x,y)) and b.
    #[test]
    fn ltp_basis_gradients_match_central_differences(
        x in 100.0f64..1400.0, y in 300.0f64..1900.0, lx in -1.0f64..1.0, ly in -1.0f64..1.0,
    ) {
        let pb = hills();
        let t = &pb.terrain;
        let s = t.sample(x, y).unwrap();
        let (ga, gb) = ltp_basis_gradients(lx, ly, &s);
        let e = 1e-3;
        let ab = |x: f64, y: f64| { let s = t.sample(x, y).unwrap(); ltp_a_b(lx, ly, s.hx, s.hy) };
        let (xp, xm, yp, ym) = (ab(x + e, y), ab(x - e, y), ab(x, y + e), ab(x, y - e));
        let tol = 1e-7 * (1.0 + lx.abs() + ly.abs());
        prop_assert!((ga[0] - (xp.0 - xm.0) / (2.0 * e)).abs() < tol, "a_x {} vs {}", ga[0], (xp.0 - xm.0) / (2.0 * e));
        prop_assert!((ga[1] - (yp.0 - ym.0) / (2.0 * e)).abs() < tol);
        prop_assert!((gb[0] - (xp.1 - xm.1) / (2.0 * e)).abs() < tol, "b_x {} vs {}", gb[0], (xp.1 - xm.1) / (2.0 * e));
        prop_assert!((gb[1] - (yp.1 - ym.1) / (2.0 * e)).abs() < tol);
    }

    /// The partials a_p, b_p, b_q themselves, on steep slopes (|p|, |q| ≤ 3), through
    /// a terrain that is a plane of those slopes.
    #[test]
    fn ltp_partials_match_central_differences(p in -3.0f64..3.0, q in -3.0f64..3.0, lx in -1.0f64..1.0, ly in -1.0f64..1.0) {
        // With fxx = 1, fxy = 0, fyy = 0: ∇a = (a_p, 0), ∇b = (b_p, 0); with fxy = 1: (0, a_p), (b_q, b_p).
        let mut s = noe::terrain::TerrainSample { h: 0.0, hx: p, hy: q, hxx: 1.0, hxy: 0.0, hyy: 0.0 };
        let (ga, gb) = ltp_basis_gradients(lx, ly, &s);
        s.hxx = 0.0; s.hxy = 1.0;
        let (_, gb2) = ltp_basis_gradients(lx, ly, &s);
        let e = 1e-5;
        let (ap, bp) = { let (a1, b1) = ltp_a_b(lx, ly, p + e, q); let (a0, b0) = ltp_a_b(lx, ly, p - e, q); ((a1 - a0) / (2.0 * e), (b1 - b0) / (2.0 * e)) };
        let bq = { let (_, b1) = ltp_a_b(lx, ly, p, q + e); let (_, b0) = ltp_a_b(lx, ly, p, q - e); (b1 - b0) / (2.0 * e) };
        prop_assert!((ga[0] - ap).abs() < 1e-8, "a_p {} vs {}", ga[0], ap);
        prop_assert!((gb[0] - bp).abs() < 1e-8, "b_p {} vs {}", gb[0], bp);
        prop_assert!((gb2[0] - bq).abs() < 1e-8, "b_q {} vs {}", gb2[0], bq);
    }

    /// The costate equations are −∂H/∂p at fixed headings (envelope theorem): checked for
    /// both models over hills, with masking and the collision term, by central differences
    /// of H in each vehicle's position.
    #[test]
    fn costate_rates_are_minus_dh_dp(
        s in 0.1f64..0.9, psi1 in -3.1f64..3.1, psi2 in -3.1f64..3.1,
        dx in -300.0f64..300.0, dy in -300.0f64..300.0, ltp in proptest::bool::ANY,
    ) {
        let model = if ltp { Model::Ltp } else { Model::Simplified };
        let pb = from_text(HILLS_LTP, Overrides { model: Some(model), ..Default::default() });
        let d = Dynamics::<f64>::of(&pb);
        let mut y: State<f64> = initial_state(&pb.geom, &Params::pair(s, psi1, psi2), Form::Costate);
        y[0] += dx; y[1] += dy; // move vehicle 1 off its start
        let mut active = [false; MAX_VEHICLES];
        active[..2].fill(true);
        let e = d.eval(&y, &active).unwrap();
        // H at fixed headings, as a function of the positions.
        let h_fixed = |yy: &State<f64>| -> f64 {
            let mut h = d.running_cost(yy, &active).unwrap();
            for i in 0..2 {
                let ts = d.terrain_at::<false>(i, yy[4 * i], yy[4 * i + 1]).unwrap();
                let (e1, e2) = d.basis(ts.hx, ts.hy);
                let [c, sn] = e.heading[i];
                let v = [d.speed[i] * (c * e1[0] + sn * e2[0]), d.speed[i] * (c * e1[1] + sn * e2[1])];
                h += yy[4 * i + 2] * v[0] + yy[4 * i + 3] * v[1];
            }
            h
        };
        let step = 1e-3;
        for k in [0usize, 1, 4, 5] {
            let (mut yp, mut ym) = (y, y);
            yp[k] += step; ym[k] -= step;
            let fd = -(h_fixed(&yp) - h_fixed(&ym)) / (2.0 * step);
            let got = e.d[k + 2];
            let tol = 1e-6 * (1.0 + got.abs());
            prop_assert!((got - fd).abs() < tol, "slot {k}: λ̇ {got} vs −∂H/∂p {fd}");
        }
    }
}

/// Records max |H| while all fly, and the drift of H after the first arrival.
struct HamiltonianLog<'a> {
    dy: &'a Dynamics<'a, f64>,
    max_all: f64,
    after: Option<(f64, f64)>, // (value at first point, max drift)
    min_sep_ok: bool,
}
impl Recorder<f64> for HamiltonianLog<'_> {
    const ACTIVE: bool = true;
    fn record(&mut self, _t: f64, _d: &Dynamics<f64>, y: &State<f64>, _e: &Eval<f64>, active: &[bool; MAX_VEHICLES]) {
        let h = self.dy.hamiltonian(y, active).unwrap();
        if active[..self.dy.n].iter().all(|&a| a) {
            self.max_all = self.max_all.max(h.abs());
        } else if active.iter().any(|&a| a) {
            match &mut self.after {
                None => self.after = Some((h, 0.0)),
                Some((h0, drift)) => *drift = drift.max((h - *h0).abs()),
            }
        }
        let _ = self.min_sep_ok;
    }
}

fn hamiltonian_check(pb: &Problem, count: usize) {
    let d = Dynamics::<f64>::of(&pb);
    let mut checked = 0;
    for p in random_population(&pb.geom, 400, 3) {
        let o = run(pb, &p);
        if o.status != Status::Ok || o.min_separation < 50.0 {
            continue;
        }
        let mut log = HamiltonianLog { dy: &d, max_all: 0.0, after: None, min_sep_ok: true };
        integrate(&d, initial_state(&pb.geom, &p, pb.form), &pb.settings, &mut log);
        let bound = 1e-8 * pb.geom.l0;
        assert!(log.max_all <= bound, "{p:?}: max |H| = {:e} > {bound:e}", log.max_all);
        let (_, drift) = log.after.expect("a second vehicle flew on");
        assert!(drift <= bound, "{p:?}: H drift after the first arrival {drift:e} > {bound:e}");
        checked += 1;
        if checked == count {
            return;
        }
    }
    panic!("only {checked} candidates with separation ≥ 50 ft were found");
}

#[test]
fn hamiltonian_vanishes_along_extremals_case1() {
    hamiltonian_check(&load("collision-avoidance", Overrides { dt: Some(1e-3), ..Default::default() }), 5);
}

#[test]
fn hamiltonian_vanishes_along_extremals_ltp_hills() {
    hamiltonian_check(&from_text(HILLS_LTP, Overrides { dt: Some(1e-3), ..Default::default() }), 5);
}

/// Smallest |cos ψ1| while vehicle 1 flies.
struct MinCos(f64);
impl Recorder<f64> for MinCos {
    const ACTIVE: bool = true;
    fn record(&mut self, _t: f64, _d: &Dynamics<f64>, _y: &State<f64>, e: &Eval<f64>, active: &[bool; MAX_VEHICLES]) {
        if active[0] {
            self.0 = self.0.min(e.heading[0][0].abs());
        }
    }
}

/// Candidates of case 1 whose trajectory stays clear of cos ψ1 = 0 (|cos ψ1| ≥ 0.2: the
/// paper form divides λx1's error by cos ψ1) and of the collision singularity (≥ 50 ft).
fn paper_candidates(pb: &Problem) -> Vec<Params> {
    let d = Dynamics::<f64>::of(&pb);
    random_population(&pb.geom, 600, 11)
        .into_iter()
        .filter(|p| {
            let mut m = MinCos(1.0);
            let o = integrate(&d, initial_state(&pb.geom, p, Form::Costate), &pb.settings, &mut m);
            o.status == Status::Ok && o.min_separation > 50.0 && m.0 >= 0.2
        })
        .take(8)
        .collect()
}

/// Both positions at time `at` (a grid time for every dt used), if reached while both fly.
struct PositionsAt(f64, Option<[f64; 4]>);
impl Recorder<f64> for PositionsAt {
    const ACTIVE: bool = true;
    fn record(&mut self, t: f64, d: &Dynamics<f64>, y: &State<f64>, _e: &Eval<f64>, active: &[bool; MAX_VEHICLES]) {
        if (t - self.0).abs() < 1e-9 && active[0] && active[1] {
            let (p, q) = (d.position(y, 0), d.position(y, 1));
            self.1 = Some([p[0], p[1], q[0], q[1]]);
        }
    }
}

/// Largest position difference between the two forms at t = 1 s (before any arrival).
fn max_form_difference(pb: &Problem, dt: f64, cands: &[Params]) -> f64 {
    let over = |form| {
        Problem::new(pb.scenario.clone(), Overrides { form: Some(form), dt: Some(dt), ..Default::default() }).unwrap()
    };
    let (c, p) = (over(Form::Costate), over(Form::Paper));
    let mut worst: f64 = 0.0;
    for q in cands {
        let at = |pb: &Problem| {
            let mut r = PositionsAt(1.0, None);
            integrate(&Dynamics::<f64>::of(&pb), initial_state(&pb.geom, q, pb.form), &pb.settings, &mut r);
            r.1.expect("both fly at t = 1 s")
        };
        let (a, b) = (at(&c), at(&p));
        for k in 0..4 {
            worst = worst.max((a[k] - b[k]).abs());
        }
    }
    worst
}

#[test]
fn paper_form_matches_costate_form_and_converges() {
    let pb = load("collision-avoidance", Overrides::default());
    let cands: Vec<Params> = paper_candidates(&pb)
        .into_iter()
        .filter(|p| {
            let o = run(&pb, p);
            o.arrival[0] > 1.1 && o.arrival[1] > 1.1
        })
        .collect();
    assert!(cands.len() >= 3, "only {} candidates away from the singularity", cands.len());
    let dt = pb.settings.dt;
    // Final states (arrival events included) agree within 1e-4 ft at the default dt.
    let (c, p) = (
        pb.clone(),
        Problem::new(pb.scenario.clone(), Overrides { form: Some(Form::Paper), ..Default::default() }).unwrap(),
    );
    for q in &cands {
        let (a, b) = (run(&c, q), run(&p, q));
        assert_eq!(a.status, b.status);
        for i in 0..2 {
            for k in 0..2 {
                assert!((a.final_pos[i][k] - b.final_pos[i][k]).abs() <= 1e-4, "{q:?}: {a:?} vs {b:?}");
            }
        }
    }
    // On the common step grid the difference is RK4's: ×1/16 per halving.
    // Seen: ratios 10.4, 12.4 above the default dt (pre-asymptotic, the collision term is
    // stiff at 300 ft), 14.3 and 15.2 from the default dt down.
    let seq: Vec<f64> = [1.0, 0.5, 0.25].iter().map(|k| max_form_difference(&pb, k * dt, &cands)).collect();
    eprintln!("form difference at t = 1 s for dt × 1, 1/2, 1/4: {seq:?}");
    assert!(seq[0] <= 1e-4, "forms differ by {:e} ft at dt = {dt}", seq[0]);
    for w in seq.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (13.0..=19.0).contains(&ratio),
            "difference {:e} → {:e} when dt halves: ratio {ratio:.2}, RK4 gives ≈ 16",
            w[0],
            w[1]
        );
    }
}

const ONE_FLAT: &str = r#"
[cost]
K = 0.0
W = 0.0
[integration]
dt = 0.01
t_max = 100.0
[terrain]
kind = "flat"
spacing = 50.0
margin = 200.0
[[vehicles]]
start = [100.0, 200.0]
target = [1300.0, 700.0]
speed = 85.0
"#;

#[test]
fn one_vehicle_flies_a_straight_line_on_flat_ground() {
    let pb = from_text(ONE_FLAT, Overrides::default());
    let psi = (500.0f64).atan2(1200.0);
    let o = run(&pb, &Params::alone(psi));
    let range = 1200.0f64.hypot(500.0);
    assert_eq!(o.status, Status::Ok);
    assert!((o.arrival[0] - range / 85.0).abs() < 1e-9, "arrival {} vs {}", o.arrival[0], range / 85.0);
    assert!(o.miss[0] < 1e-8, "miss {}", o.miss[0]);
    assert!((o.path_length[0] - range).abs() < 1e-7);
    // And off-line: a heading 0.1 rad off never turns (no costate dynamics when K = W = 0).
    let o = run(&pb, &Params::alone(psi + 0.1));
    let closest = range * 0.1f64.sin();
    assert!((o.miss[0] - closest).abs() < 1e-8, "miss {} vs {}", o.miss[0], closest);
    assert!((o.arrival[0] - range * 0.1f64.cos() / 85.0).abs() < 1e-9);
}

#[test]
fn ltp_climb_along_a_plane_takes_the_closed_form_time() {
    let g = 0.3;
    let text = ONE_FLAT
        .replace("kind = \"flat\"", &format!("kind = \"plane\"\nh0 = 50.0\ngx = {g}\ngy = 0.0"))
        .replace("target = [1300.0, 700.0]", "target = [1300.0, 200.0]");
    let pb = from_text(&text, Overrides { model: Some(Model::Ltp), ..Default::default() });
    let o = run(&pb, &Params::alone(0.0));
    assert_eq!(o.status, Status::Ok);
    // Horizontal speed V/√(1+g²) along the gradient.
    let want = 1200.0 * (1.0f64 + g * g).sqrt() / 85.0;
    assert!((o.arrival[0] - want).abs() < 1e-9, "arrival {} vs {want}", o.arrival[0]);
    assert!(o.miss[0] < 1e-8);
    // The simplified model ignores the slope: range / V.
    let s = from_text(&text, Overrides { model: Some(Model::Simplified), ..Default::default() });
    assert!((run(&s, &Params::alone(0.0)).arrival[0] - 1200.0 / 85.0).abs() < 1e-9);
}

fn dt_halving(pb: &Problem) {
    let half = Problem::new(
        pb.scenario.clone(),
        Overrides { model: Some(pb.model), form: Some(pb.form), dt: Some(pb.settings.dt / 2.0) },
    )
    .unwrap();
    let mut checked = 0;
    for p in random_population(&pb.geom, 300, 5) {
        let a = run(pb, &p);
        if a.status != Status::Ok || a.min_separation < 50.0 {
            continue;
        }
        let b = run(&half, &p);
        assert_eq!(a.status, b.status);
        for i in 0..a.n {
            assert!(
                (a.arrival[i] - b.arrival[i]).abs() <= 1e-4,
                "{}: {p:?} arrival {} vs {}",
                pb.scenario.name,
                a.arrival[i],
                b.arrival[i]
            );
            assert!(
                (a.miss[i] - b.miss[i]).abs() <= 1e-3,
                "{}: {p:?} miss {} vs {}",
                pb.scenario.name,
                a.miss[i],
                b.miss[i]
            );
        }
        checked += 1;
        if checked == 6 {
            return;
        }
    }
    assert!(checked >= 3, "{}: only {checked} candidates kept ≥ 50 ft", pb.scenario.name);
}

#[test]
fn dt_halving_changes_little_at_the_default_step() {
    for name in
        ["collision-avoidance", "passing", "collision-avoidance-w1000", "passing-overtake", "coordinated-arrival-hills"]
    {
        for model in [Model::Simplified, Model::Ltp] {
            dt_halving(&load(name, Overrides { model: Some(model), ..Default::default() }));
        }
    }
}

#[test]
fn compact_and_paper_parameters_convert_both_ways() {
    for model in [Model::Simplified, Model::Ltp] {
        let pb = load("coordinated-arrival-hills", Overrides { model: Some(model), ..Default::default() });
        for p in random_population(&pb.geom, 50, 9) {
            if p.psi[0].cos().abs() < 1e-3 {
                continue;
            }
            let lx = pb.geom.lambda_x1(&p);
            let back = pb.geom.from_paper(lx, p.psi[0], p.psi[1]).unwrap();
            assert!((back.s() - p.s()).abs() < 1e-12, "{p:?} → {lx} → {back:?}");
            // The initial state satisfies H(0) = 0 and the minimum principle.
            let d = Dynamics::<f64>::of(&pb);
            let y = initial_state::<f64>(&pb.geom, &p, Form::Costate);
            let mut active = [false; MAX_VEHICLES];
            active[..2].fill(true);
            let h = d.hamiltonian(&y, &active).unwrap();
            assert!(h.abs() < 1e-12 * pb.geom.l0, "H(0) = {h}");
            let e = d.eval(&y, &active).unwrap();
            for i in 0..2 {
                assert!(
                    (e.heading[i][0] - p.psi[i].cos()).abs() < 1e-12
                        && (e.heading[i][1] - p.psi[i].sin()).abs() < 1e-12
                );
            }
        }
    }
}

#[test]
fn paper_form_reports_singular_at_cos_psi1_zero() {
    let pb = load("collision-avoidance", Overrides { form: Some(Form::Paper), ..Default::default() });
    // ψ1 = −1.2 turns through −90° within 0.25 s (seen in the costate form's trace).
    let o = run(&pb, &Params::pair(0.3, -1.2, -1.1));
    assert_eq!(o.status, Status::Singular);
    let c = load("collision-avoidance", Overrides::default());
    assert_ne!(run(&c, &Params::pair(0.3, -1.2, -1.1)).status, Status::Singular);
    let _ = NS;
}

#[test]
fn leaving_the_grid_is_reported() {
    let pb = from_text(ONE_FLAT, Overrides::default());
    // Straight away from the target, out of the 200 ft margin.
    let psi = (500.0f64).atan2(1200.0) + std::f64::consts::PI;
    let o = run(&pb, &Params::alone(psi));
    assert_eq!(o.status, Status::LeftTerrain);
    assert!(!o.arrived[0]);
}

/// The lane-interleaved CPU kernel (the batch path) gives the scalar kernel's results bit for
/// bit, in both precisions, on case 1 (arrivals, close passes, collisions), LTP over hills
/// (terrain, leaving the grid), the paper form (singular candidates), and one to eight
/// vehicles over hills in both models (the kernel is compiled once per vehicle count for
/// N ≤ 8 in f32 and N ≤ 4 in f64; the rest take the run-time-shape kernel).
#[test]
fn lane_kernel_matches_the_scalar_kernel_bit_for_bit() {
    let mut cases = vec![
        common::load("collision-avoidance", Default::default()),
        hills(),
        common::load("collision-avoidance", Overrides { form: Some(noe::scenario::Form::Paper), ..Default::default() }),
        from_text(ONE_FLAT, Overrides::default()),
    ];
    for n in 1..=noe::constants::MAX_VEHICLES {
        for model in [Model::Simplified, Model::Ltp] {
            cases.push(from_text(&common::hills_with(n), Overrides { model: Some(model), ..Default::default() }));
        }
    }
    for pb in &cases {
        // 101 candidates: not a multiple of the lane count, so lanes run empty at the end.
        let pop = noe::problem::population::random_population(&pb.geom, 101, 11);
        let a = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
        let b = noe::backend::cpu::evaluate_scalar::<f64>(&pb, &pop);
        let c = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
        let d = noe::backend::cpu::evaluate_scalar::<f32>(&pb, &pop);
        let mut statuses = std::collections::BTreeSet::new();
        for k in 0..pop.len() {
            assert!(a[k].same_bits(&b[k]), "f64 candidate {k}: {:?} vs {:?}", a[k], b[k]);
            assert!(c[k].same_bits(&d[k]), "f32 candidate {k}: {:?} vs {:?}", c[k], d[k]);
            statuses.insert(a[k].status.name());
        }
        assert!(statuses.len() >= 2, "the sample should mix outcomes: {statuses:?}");
    }
}

/// The CPU batch evaluator gives the scalar kernel's bits whatever the batch's size: too few
/// for a block of lanes to end sooner (`cpu::through_lanes`: on two threads up to 15) go
/// through the scalar kernel one task each, more through one block of lanes, blocks split
/// over the threads, or chunks; every size from 1 to 40
/// crosses those paths on one or two threads. Three LTP vehicles over hills in f64
/// (the screen's and the polish's shape past two vehicles) and eight in f32 (the GA's largest).
#[test]
fn batches_of_every_size_give_the_scalar_kernels_bits() {
    let same = |what: &str, got: &[noe::kernel::Outcome], want: &[noe::kernel::Outcome]| {
        for k in 0..got.len() {
            assert!(got[k].same_bits(&want[k]), "{what}, candidate {k}: {:?} vs {:?}", got[k], want[k]);
        }
    };
    for (n, f64_too) in [(3, true), (8, false)] {
        let pb = from_text(&common::hills_with(n), Overrides { model: Some(Model::Ltp), ..Default::default() });
        let pop = noe::problem::population::random_population(&pb.geom, 40, 5);
        let b = noe::backend::cpu::evaluate_scalar::<f64>(&pb, &pop);
        let d = noe::backend::cpu::evaluate_scalar::<f32>(&pb, &pop);
        for len in 1..=pop.len() {
            let c = noe::backend::cpu::evaluate::<f32>(&pb, &pop[..len]);
            assert_eq!(c.len(), len);
            same(&format!("{n} vehicles, f32, batch of {len}"), &c, &d);
            if f64_too {
                let a = noe::backend::cpu::evaluate::<f64>(&pb, &pop[..len]);
                same(&format!("{n} vehicles, f64, batch of {len}"), &a, &b);
            }
        }
    }
}

/// A single f64 flight (`cpu::evaluate_f64`, the polish's evaluation: the scalar kernel's loop
/// compiled per shape, `kernel::lanes::LaneKernel::integrate_one`) gives the scalar kernel's
/// bits: one to four vehicles in both models over hills, two on flat ground and in the paper's
/// 7-ODE form (shapes it is compiled for), and five (a run-time shape).
#[test]
fn single_flights_give_the_scalar_kernels_bits() {
    let mut problems: Vec<(String, Problem)> = Vec::new();
    for n in 1..=5 {
        for model in [Model::Simplified, Model::Ltp] {
            let o = Overrides { model: Some(model), ..Default::default() };
            problems.push((format!("{n} vehicles over hills, {model:?}"), from_text(&common::hills_with(n), o)));
        }
    }
    problems.push(("collision-avoidance, flat".into(), load("collision-avoidance", Overrides::default())));
    let paper = Overrides { form: Some(Form::Paper), ..Default::default() };
    problems.push(("collision-avoidance, the paper form".into(), load("collision-avoidance", paper)));
    for (what, pb) in &problems {
        let pop = random_population(&pb.geom, 24, 3);
        let want = noe::backend::cpu::evaluate_scalar::<f64>(pb, &pop);
        for (k, p) in pop.iter().enumerate() {
            let got = noe::backend::cpu::evaluate_f64(pb, p);
            assert!(got.same_bits(&want[k]), "{what}, candidate {k}: {got:?} vs {:?}", want[k]);
        }
    }
}

/// The kernel compiled for the target's baseline instructions (`kernel::lanes::Baseline`, what
/// CPUs other than x86-64 run; the x86-64 dispatch takes AVX2 or AVX-512) integrates as the
/// dispatched kernel, bit for bit: one of its shapes (f64, two vehicles, the simplified model
/// over hills: the shape of most of a plan's f64 flights), so its code is built and run here.
#[test]
fn the_baseline_instruction_set_integrates_as_the_dispatched_kernel() {
    use noe::kernel::dynamics::Shape;
    use noe::kernel::flight::Launch;
    use noe::kernel::lanes::{integrate_launches, Baseline, Isa};
    let pb = from_text(&common::hills_with(2), Overrides { model: Some(Model::Simplified), ..Default::default() });
    let dy = Dynamics::<f64>::of(&pb);
    assert_eq!(dy.shape(), Shape { n: 2, ltp: false, terrain: true, paper: false, written_out: false });
    let pop = random_population(&pb.geom, 101, 7);
    let launches: Vec<Launch<f64>> =
        pop.iter().map(|p| Launch::Start(initial_state::<f64>(&pb.geom, p, pb.form))).collect();
    let dispatched = integrate_launches(&dy, &launches, &pb.settings);
    // SAFETY: the baseline needs no instructions beyond the target's own.
    let baseline = unsafe { <Baseline as Isa>::run::<f64, 2, false, true, false>(&dy, &launches, &pb.settings) };
    assert_eq!(baseline.len(), dispatched.len());
    let mut statuses = std::collections::BTreeSet::new();
    for (k, (a, b)) in baseline.iter().zip(&dispatched).enumerate() {
        let same_y = a.y.iter().zip(&b.y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same_y && a.out.same_bits(&b.out), "candidate {k}: baseline {a:?} vs dispatched {b:?}");
        statuses.insert(a.out.status.name());
    }
    assert!(statuses.len() >= 2, "the sample should mix outcomes: {statuses:?}");
}

/// Resumed flights (the segments of multiple shooting, `kernel::Launch::Resume`) through the
/// lane kernel, and one by one through the single flight compiled per shape
/// (`LaneKernel::fly_one`), end as the scalar flight resumed from the same state ends them,
/// bit for bit:
/// state, flying vehicles and outcome, for segments that time out at their node and for last
/// segments flown to the end (arrivals, misses, separations), in f64 over hills in both
/// models and for one to four vehicles (the compiled f64 shapes) and six (the run-time shape).
#[test]
fn lane_kernel_resumes_segments_as_the_scalar_flight() {
    use noe::kernel::flight::{Flight, Launch};
    let mut cases = vec![common::load("collision-avoidance", Default::default()), hills()];
    for n in [1, 2, 3, 4, 6] {
        for model in [Model::Simplified, Model::Ltp] {
            cases.push(from_text(&common::hills_with(n), Overrides { model: Some(model), ..Default::default() }));
        }
    }
    for pb in &cases {
        let dy = Dynamics::<f64>::of(pb);
        let dt = pb.settings.dt;
        let pop = random_population(&pb.geom, 61, 5);
        let mut launches = Vec::new();
        for (k, p) in pop.iter().enumerate() {
            // The state at a node: the flight from t = 0 stopped there.
            let t0 = (40 + 17 * (k % 5)) as f64 * dt;
            let to_node = noe::problem::Settings { t_max: t0, ..pb.settings };
            let mut f = Flight::start(&dy, &to_node, initial_state::<f64>(&pb.geom, p, pb.form), &mut ());
            while !f.done {
                f.step(&dy, &to_node, &mut ());
            }
            if f.out.status != Status::Timeout {
                continue;
            }
            let at = f.landed();
            let mut out = Outcome::new(dy.n);
            for i in 0..dy.n {
                out.arrived[i] = !at.active[i];
            }
            // A segment to the next node, or the last one to the flight's end.
            let t_max = if k % 3 == 0 { pb.settings.t_max } else { t0 + (25 + k % 7) as f64 * dt };
            launches.push(Launch::Resume { y0: at.y, t0, t_max, active: at.active, out });
        }
        assert!(launches.len() > 20, "most candidates fly past their node: {}", launches.len());
        let lanes = noe::kernel::lanes::integrate_launches(&dy, &launches, &pb.settings);
        let mut statuses = std::collections::BTreeSet::new();
        for (k, (l, got)) in launches.iter().zip(&lanes).enumerate() {
            let (mut f, own) = l.flight(&dy, &pb.settings);
            while !f.done {
                f.step(&dy, &own, &mut ());
            }
            let want = f.landed();
            let same = |got: &noe::kernel::Landed<f64>| {
                let same_y = want.y.iter().zip(&got.y).all(|(a, b)| a.to_bits() == b.to_bits());
                same_y && want.active == got.active && want.out.same_bits(&got.out)
            };
            assert!(same(got), "segment {k}: scalar {want:?} vs lanes {got:?}");
            // The single flight compiled per shape (small batches of segments, `backend::cpu`).
            let one = <f64 as noe::kernel::lanes::LaneKernel>::fly_one(&dy, l, &pb.settings);
            assert!(same(&one), "segment {k}: scalar {want:?} vs single flight {one:?}");
            statuses.insert(got.out.status.name());
        }
        assert!(statuses.len() >= 2, "the segments should mix timeouts and ends: {statuses:?}");
    }
}

/// The early stop (`kernel::prune`) at thresholds of the finished flights' median and 90th
/// percentile of the selected cost:
/// the lane kernel and the scalar kernel stop the same flights at the same step (bit for bit,
/// f32 and f64); every flight it stops would have ended with a GA objective above the
/// threshold (the bound is a lower bound); every flight it does not stop ends exactly as
/// without it; and it stops some, saving steps.
#[test]
fn the_early_stop_only_stops_flights_that_end_above_the_threshold() {
    use noe::problem::Prune;
    use noe::search::{objective, Select};
    let cases = vec![
        ("case1", load("collision-avoidance", Default::default())),
        ("case2", load("passing", Default::default())),
        ("hills-ltp", hills()),
        ("hills-4-ltp", from_text(&hills_with(4), Overrides { model: Some(Model::Ltp), ..Default::default() })),
    ];
    for (name, pb) in cases {
        let pop = random_population(&pb.geom, 403, 5);
        let mut stopped_on_the_way = 0;
        // The flights without the early stop, the same for every threshold.
        let free = noe::backend::cpu::evaluate::<f32>(&pb, &pop);
        let free64 = noe::backend::cpu::evaluate::<f64>(&pb, &pop);
        for (select, quantile) in [(Select::Paper, 0.5), (Select::Cost, 0.5), (Select::Paper, 0.9), (Select::Cost, 0.9)]
        {
            let mut costs: Vec<f64> = free
                .iter()
                .filter(|o| o.status == Status::Ok)
                .map(|o| noe::search::objective::selected_cost(o, select))
                .collect();
            costs.sort_by(f64::total_cmp);
            let above = costs[(costs.len() as f64 * quantile) as usize];
            let mut q = pb.clone();
            let c2_weight = if select == Select::Cost { 1.0 } else { 0.0 };
            q.settings.prune = Some(Prune { above, c2_weight, rate: Prune::rates(&pb) });
            let a32 = noe::backend::cpu::evaluate::<f32>(&q, &pop);
            let b32 = noe::backend::cpu::evaluate_scalar::<f32>(&q, &pop);
            let a64 = noe::backend::cpu::evaluate::<f64>(&q, &pop);
            let b64 = noe::backend::cpu::evaluate_scalar::<f64>(&q, &pop);
            let (mut pruned, mut on_the_way) = (0, 0);
            for k in 0..pop.len() {
                assert!(a32[k].same_bits(&b32[k]), "{name} f32 #{k}: {:?} vs {:?}", a32[k], b32[k]);
                assert!(a64[k].same_bits(&b64[k]), "{name} f64 #{k}: {:?} vs {:?}", a64[k], b64[k]);
                for (with, without) in [(&a32[k], &free[k]), (&a64[k], &free64[k])] {
                    if with.status == Status::Pruned {
                        pruned += 1;
                        on_the_way += (with.steps > 0) as usize;
                        let f = objective(&pb, without, select);
                        assert!(f > above, "{name} #{k}: pruned, but its objective {f} is below {above}: {without:?}");
                        // (Equal when what was left was an event that takes no step: t_max, a fault.)
                        assert!(with.steps <= without.steps, "{name} #{k}");
                    } else {
                        assert!(with.same_bits(without), "{name} #{k}: not pruned, yet {with:?} vs {without:?}");
                    }
                }
            }
            let saved: u64 = free.iter().map(|o| o.steps).sum::<u64>() - a32.iter().map(|o| o.steps).sum::<u64>();
            eprintln!(
                "{name} {select:?} q{quantile}: threshold {above:.3}, {pruned} of {} flights pruned ({on_the_way} after their start), {saved} f32 steps saved",
                2 * pop.len()
            );
            assert!(pruned > 0, "{name} {select:?}: {above} stopped nothing");
            stopped_on_the_way += on_the_way;
        }
        // Some thresholds stop every flight at its start (case 1's c1: short flights with large
        // misses finish cheap); the others stop flights on the way.
        assert!(stopped_on_the_way > 0, "{name}: no flight stopped after its start");
    }
}
