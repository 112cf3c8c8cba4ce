//! Each stage of the WGSL integrator against its CPU twin in f32, on the same inputs
//! (shaders/stages.wgsl through `GpuContext::run_stage`): the right-hand side, the terrain
//! sample, the Hermite interpolant, the bracketed root, and one event step taken from real
//! flights. Both sides are f32 and run the same operations in the same order; what differs
//! is the driver's compiler, which may reassociate or fold inexact expressions (NIR's
//! algebraic passes), so each comparison allows a few ulp of the quantity's own scale, stated
//! where it is made. A failure dumps both sides to a file it names. Under CI=true a missing
//! adapter fails; elsewhere the tests are skipped with the reason printed.

mod common;

use std::io::Write;

use common::*;
use noe::backend::gpu::stages::{BRACKET, EVENT_STEP, HERMITE, RHS, TERRAIN};
use noe::constants::{NO_FAULT, STATUS_LEFT_TERRAIN, STATUS_RUNNING, STATUS_SINGULAR};
use noe::kernel::events::{bracket_root, hermite, inside_circle, range_rate};
use noe::kernel::flight::plain_until;
use noe::kernel::step::{step, Lanes, Scratch};
use noe::kernel::{initial_state, Dynamics, Fault, Flight, State, NS};
use noe::problem::{Overrides, Params, Problem, Settings};
use noe::scenario::{Model, MAX_VEHICLES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn f(x: f32) -> u32 {
    x.to_bits()
}

fn g(w: u32) -> f32 {
    f32::from_bits(w)
}

/// Writes both sides of a failed comparison and panics naming the file.
fn fail(name: &str, lines: &[String]) -> ! {
    let dir = std::env::temp_dir().join("noe-gpu-stages");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.txt"));
    let mut file = std::fs::File::create(&path).unwrap();
    for l in lines {
        writeln!(file, "{l}").unwrap();
    }
    panic!(
        "{name}: {} records differ beyond the bound; both sides in {}:\n{}",
        lines.len(),
        path.display(),
        lines[..lines.len().min(5)].join("\n")
    );
}

/// |a − b| within `rel` of the larger magnitude or of `scale`.
fn close(a: f32, b: f32, rel: f32, scale: f32) -> bool {
    (a == b) || (a - b).abs() <= rel * a.abs().max(b.abs()).max(scale)
}

fn problems() -> Vec<(&'static str, Problem)> {
    vec![
        ("case1", load("collision-avoidance", Overrides::default())),
        ("ltp-hills", from_text(HILLS_LTP, Overrides { model: Some(Model::Ltp), ..Default::default() })),
        ("hills-simplified", from_text(HILLS_LTP, Overrides { model: Some(Model::Simplified), ..Default::default() })),
    ]
}

/// Random states of a problem: positions over its grid (some off it), costates of the
/// initial magnitude (some zero: singular), random flying sets.
fn random_states(pb: &Problem, count: usize, seed: u64) -> Vec<(State<f32>, [bool; MAX_VEHICLES])> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t = &pb.terrain;
    let n = pb.scenario.vehicles.len();
    let scale = (pb.geom.l0 / pb.geom.speed[0]) as f32;
    (0..count)
        .map(|k| {
            let mut y = [0f32; NS];
            let mut act = [false; MAX_VEHICLES];
            for i in 0..n {
                let s = pb.scenario.vehicles[i].start;
                // 1 in 20 states puts a vehicle a little off the grid.
                let pad = if k % 20 == 7 { 0.05 } else { -0.02 };
                let x = t.x0 - pad * (t.x_max() - t.x0) + rng.gen::<f64>() * (1.0 + 2.0 * pad) * (t.x_max() - t.x0);
                let yy = t.y0 - pad * (t.y_max() - t.y0) + rng.gen::<f64>() * (1.0 + 2.0 * pad) * (t.y_max() - t.y0);
                y[4 * i] = (x - s[0]) as f32;
                y[4 * i + 1] = (yy - s[1]) as f32;
                let zero = k % 25 == 3 && i == 0;
                y[4 * i + 2] = if zero { 0.0 } else { scale * rng.gen_range(-1.0..1.0f32) };
                y[4 * i + 3] = if zero { 0.0 } else { scale * rng.gen_range(-1.0..1.0f32) };
                act[i] = rng.gen_bool(0.8) || i == 0;
            }
            (y, act)
        })
        .collect()
}

/// Candidates headed roughly at their targets (±0.3 rad), so that most arrivals are real
/// closest approaches to the targets, and random costate shares.
fn aimed_population(pb: &Problem, count: usize, seed: u64) -> Vec<Params> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let v = &pb.scenario.vehicles;
    let aim = |i: usize| (v[i].target[1] - v[i].start[1]).atan2(v[i].target[0] - v[i].start[0]);
    (0..count)
        .map(|_| {
            let mut p = Params::pair(rng.gen_range(0.05..0.95), 0.0, 0.0);
            for i in 0..2 {
                p.psi[i] = aim(i) + rng.gen_range(-0.3..0.3);
            }
            p
        })
        .collect()
}

/// The f32 flight's state in f64 (the right-hand side re-evaluated there), for the f64 twin
/// of an event step.
fn in_f64(dy: &Dynamics<f64>, set: &Settings, f: &Flight<f32>) -> Flight<f64> {
    let y: State<f64> = f.y().map(|v| v as f64);
    let act = f.active();
    let mut ln = Lanes::<f64, 1>::empty();
    ln.y = y.map(|v| [v]);
    ln.act = act.map(|a| [a]);
    ln.k = dy.eval(&y, &act).map(|e| e.d).unwrap_or([0.0; NS]).map(|v| [v]);
    ln.since = f.ln.since;
    ln.steps = f.ln.steps;
    let mut out = noe::kernel::Outcome::new(dy.n);
    out.arrived = f.out.arrived;
    Flight {
        ln,
        out,
        t_base: f.t_base,
        until: plain_until(f.t_base, f.ln.since[0], set),
        first_arrival_seen: f.first_arrival_seen,
        done: false,
    }
}

fn alive_bits(act: &[bool; MAX_VEHICLES]) -> u32 {
    act.iter().enumerate().map(|(i, &a)| (a as u32) << i).sum()
}

#[test]
fn the_right_hand_side_matches_the_cpu() {
    let Some(mut gpu) = gpu() else { return };
    for (name, pb) in problems() {
        let states = random_states(&pb, 2000, 3);
        let input: Vec<u32> =
            states.iter().flat_map(|(y, act)| y.iter().map(|&v| f(v)).chain([alive_bits(act)])).collect();
        let out = gpu.run_stage(&pb, "test_rhs", RHS, &input).unwrap();
        let dy = Dynamics::<f32>::of(&pb);
        let mut bad = Vec::new();
        let mut faults = [0usize; 2];
        for (k, (y, act)) in states.iter().enumerate() {
            let o = &out[k * RHS.1..(k + 1) * RHS.1];
            let cpu = dy.eval(y, act);
            let fault = o[NS];
            match cpu {
                Err(e) => {
                    let want = if e == Fault::LeftTerrain { STATUS_LEFT_TERRAIN } else { STATUS_SINGULAR };
                    faults[(e == Fault::Singular) as usize] += 1;
                    if fault != want {
                        bad.push(format!("#{k} {y:?} {act:?}: cpu {e:?}, gpu fault {fault}"));
                    }
                }
                Ok(e) => {
                    if fault != NO_FAULT {
                        bad.push(format!("#{k}: cpu ok, gpu fault {fault}"));
                        continue;
                    }
                    // ~30 dependent f32 operations per slot: 30 ulp (3.6e-6) of the slot's
                    // magnitude, or of the largest |d| of its kind when it nearly cancels.
                    let pscale = (0..NS).step_by(4).map(|j| e.d[j].abs()).fold(0.0, f32::max);
                    let lscale =
                        (2..NS - 2).step_by(4).chain((3..NS - 2).step_by(4)).map(|j| e.d[j].abs()).fold(0.0, f32::max);
                    for j in 0..NS {
                        let scale = if j >= NS - 2 {
                            e.d[j].abs()
                        } else if j % 4 < 2 {
                            pscale
                        } else {
                            lscale
                        };
                        if !close(g(o[j]), e.d[j], 4e-6, scale) {
                            bad.push(format!("#{k} slot {j}: gpu {} cpu {} (state {y:?}, {act:?})", g(o[j]), e.d[j]));
                        }
                    }
                    if !close(g(o[NS + 1]), e.lag, 4e-6, 1.0) {
                        bad.push(format!("#{k} lag: gpu {} cpu {}", g(o[NS + 1]), e.lag));
                    }
                }
            }
        }
        eprintln!("{name}: {} states, {} off the grid, {} singular", states.len(), faults[0], faults[1]);
        assert!(faults[0] > 10 && faults[1] > 10, "{name}: the sample should hold both faults");
        if !bad.is_empty() {
            fail(&format!("rhs-{name}"), &bad);
        }
    }
}

#[test]
fn the_terrain_sample_matches_the_cpu() {
    let Some(mut gpu) = gpu() else { return };
    let pb = from_text(HILLS_LTP, Overrides::default());
    let t = &pb.terrain;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut pts: Vec<(f32, f32, bool)> = (0..3000)
        .map(|k| {
            let (u, v) = (rng.gen::<f32>() * (t.nx - 1) as f32, rng.gen::<f32>() * (t.ny - 1) as f32);
            // Every fourth on a grid line, where the cell index changes.
            let (u, v) = if k % 4 == 0 { (u.floor(), v.floor()) } else { (u, v) };
            (u, v, k % 2 == 0)
        })
        .collect();
    pts.extend([
        (0.0, 0.0, true),
        ((t.nx - 1) as f32, (t.ny - 1) as f32, true),
        (-0.5, 3.0, true),
        (3.0, t.ny as f32, false),
    ]);
    let input: Vec<u32> = pts.iter().flat_map(|&(u, v, hess)| [f(u), f(v), hess as u32]).collect();
    let out = gpu.run_stage(&pb, "test_terrain", TERRAIN, &input).unwrap();
    let (lo, hi) = t.min_max();
    let hs = (hi - lo).max(1.0) as f32;
    let mut bad = Vec::new();
    for (k, &(u, v, hess)) in pts.iter().enumerate() {
        let o = &out[k * 7..(k + 1) * 7];
        let cpu = if hess { t.sample_grid::<f32, true>(u, v) } else { t.sample_grid::<f32, false>(u, v) };
        match cpu {
            None => {
                if o[6] != 0 {
                    bad.push(format!("#{k} ({u}, {v}): cpu off the grid, gpu on it"));
                }
            }
            Some(s) => {
                // ~20 f32 operations per value: 1e-6 of the height range per grid step
                // (÷ dx per derivative order), as the f32-vs-f64 form check allows.
                let (dx, dy) = (t.dx as f32, t.dy as f32);
                let want = [s.h, s.hx, s.hy, s.hxx, s.hxy, s.hyy];
                let scale = [hs, hs / dx, hs / dy, hs / (dx * dx), hs / (dx * dy), hs / (dy * dy)];
                for j in 0..6 {
                    if !close(g(o[j]), want[j], 1e-6, scale[j]) {
                        bad.push(format!("#{k} ({u}, {v}) value {j}: gpu {} cpu {}", g(o[j]), want[j]));
                    }
                }
                if o[6] != 1 {
                    bad.push(format!("#{k} ({u}, {v}): cpu on the grid, gpu off it"));
                }
            }
        }
    }
    if !bad.is_empty() {
        fail("terrain", &bad);
    }
}

/// Random steps: a point and velocity at both ends, a step length and a fraction.
fn random_steps(n: usize, seed: u64) -> Vec<[f32; 10]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let h = rng.gen_range(0.001..0.1f32);
            let p0 = [rng.gen_range(-2000.0..2000.0f32), rng.gen_range(-2000.0..2000.0f32)];
            let v0 = [rng.gen_range(-100.0..100.0f32), rng.gen_range(-100.0..100.0f32)];
            let v1 = [v0[0] + rng.gen_range(-5.0..5.0f32), v0[1] + rng.gen_range(-5.0..5.0f32)];
            let p1 = [p0[0] + h * 0.5 * (v0[0] + v1[0]), p0[1] + h * 0.5 * (v0[1] + v1[1])];
            [p0[0], p0[1], v0[0], v0[1], p1[0], p1[1], v1[0], v1[1], h, rng.gen::<f32>()]
        })
        .collect()
}

#[test]
fn the_hermite_interpolant_matches_the_cpu() {
    let Some(mut gpu) = gpu() else { return };
    let pb = load("collision-avoidance", Overrides::default());
    let steps = random_steps(3000, 7);
    let input: Vec<u32> = steps.iter().flat_map(|s| s.map(f)).collect();
    let out = gpu.run_stage(&pb, "test_hermite", HERMITE, &input).unwrap();
    let mut bad = Vec::new();
    for (k, s) in steps.iter().enumerate() {
        let (p, v) = hermite([s[0], s[1]], [s[2], s[3]], [s[4], s[5]], [s[6], s[7]], s[8], s[9]);
        let o = &out[4 * k..4 * k + 4];
        // A dozen operations: 8 ulp of the point's and the velocity's magnitude.
        let (ps, vs) = (s[0].abs().max(s[1].abs()).max(1.0), s[2].abs().max(s[3].abs()).max(1.0));
        for (j, (want, scale)) in [(p[0], ps), (p[1], ps), (v[0], vs), (v[1], vs)].into_iter().enumerate() {
            if !close(g(o[j]), want, 1e-6, scale) {
                bad.push(format!("#{k} {s:?} value {j}: gpu {} cpu {want}", g(o[j])));
            }
        }
    }
    if !bad.is_empty() {
        fail("hermite", &bad);
    }
}

#[test]
fn the_bracketed_root_matches_the_cpu() {
    let Some(mut gpu) = gpu() else { return };
    let pb = load("collision-avoidance", Overrides::default());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Closest approaches (range rate from − to +) and circle entries, on steps through them.
    let mut recs: Vec<[f32; 14]> = Vec::new();
    while recs.len() < 2000 {
        let h = rng.gen_range(0.002..0.05f32);
        let v = [rng.gen_range(-100.0..100.0f32), rng.gen_range(-100.0..100.0f32)];
        let miss = rng.gen_range(-30.0..30.0f32);
        let tc = rng.gen_range(0.05..0.95f32);
        let sp = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1.0);
        let nrm = [-v[1] / sp * miss, v[0] / sp * miss];
        let p0 = [nrm[0] - v[0] * tc * h, nrm[1] - v[1] * tc * h];
        let p1 = [nrm[0] + v[0] * (1.0 - tc) * h, nrm[1] + v[1] * (1.0 - tc) * h];
        let kind = (recs.len() % 2) as u32;
        let c = if kind == 1 { (miss.abs() + 0.5 * sp * h * tc).powi(2) } else { 0.0 };
        let ev = |s: f32| if kind == 0 { range_rate(p0, v, p1, v, h, s) } else { inside_circle(c, p0, v, p1, v, h, s) };
        let (f0, f1) = (ev(0.0), ev(1.0));
        if !(f0 < 0.0 && f1 >= 0.0) {
            continue;
        }
        recs.push([f32::from_bits(kind), c, p0[0], p0[1], v[0], v[1], p1[0], p1[1], v[0], v[1], h, f0, 1.0, f1]);
    }
    let input: Vec<u32> = recs.iter().flat_map(|r| r.map(f)).collect();
    let out = gpu.run_stage(&pb, "test_bracket", BRACKET, &input).unwrap();
    let mut bad = Vec::new();
    for (k, r) in recs.iter().enumerate() {
        let (c, p0, v0, p1, v1, h) = (r[1], [r[2], r[3]], [r[4], r[5]], [r[6], r[7]], [r[8], r[9]], r[10]);
        let kind = r[0].to_bits();
        let ev =
            |s: f32| if kind == 0 { range_rate(p0, v0, p1, v1, h, s) } else { inside_circle(c, p0, v0, p1, v1, h, s) };
        let cpu = bracket_root(ev, r[11], r[12], r[13]);
        // The bracket closes to 8 f32 epsilons; beyond that, a root is known only to the
        // event function's own rounding: 16 ulp of its terms' magnitude over its slope per
        // unit fraction (a last-bit difference takes a different Illinois path there).
        let (pm, vm) = (p0[0].abs().max(p0[1].abs()).max(p1[0].abs()).max(p1[1].abs()), v0[0].abs().max(v0[1].abs()));
        let terms = if kind == 0 { 2.0 * pm * vm } else { c.max(2.0 * pm * pm) };
        let tol = 8.0 * f32::EPSILON + 16.0 * f32::EPSILON * terms / (r[13] - r[11]).abs();
        if (g(out[k]) - cpu).abs() > tol {
            bad.push(format!("#{k} kind {kind} {r:?}: gpu {} cpu {cpu}", g(out[k])));
        }
    }
    if !bad.is_empty() {
        fail("bracket", &bad);
    }
}

#[test]
fn one_event_step_matches_the_cpu() {
    let Some(mut gpu) = gpu() else { return };
    for (name, pb) in problems() {
        let dy = Dynamics::<f32>::of(&pb);
        let dy64 = Dynamics::<f64>::of(&pb);
        let set = pb.settings;
        // The states before event steps of real flights, and the CPU's step from each, in f32
        // and (from the same state) in f64.
        let mut cases: Vec<(Flight<f32>, Flight<f32>, Flight<f64>)> = Vec::new();
        // Mostly candidates aimed at their targets (real arrivals), some at random headings
        // (flights that leave the grid).
        let pop = aimed_population(&pb, 250, 13)
            .into_iter()
            .chain(noe::problem::population::random_population(&pb.geom, 100, 17));
        for p in pop {
            let mut fl = Flight::start(&dy, &set, initial_state::<f32>(&pb.geom, &p, pb.form), &mut ());
            while !fl.done && cases.len() < 600 {
                let plain = fl.until.is_some_and(|u| fl.ln.since[0] <= u) && {
                    let mut s = Scratch::<f32, 1>::new();
                    let mut plain = [true];
                    step(&dy, dy.shape(), &set, &fl.ln, &mut s, &mut plain);
                    plain[0]
                };
                if !plain {
                    let mut before = fl;
                    // As the kernel's stage test starts it: no separation or path so far.
                    before.out.min_separation = f64::INFINITY;
                    before.ln.min_d2 = [f32::INFINITY];
                    before.ln.path = [[0.0]; MAX_VEHICLES];
                    let mut after = before;
                    after.event_step(&dy, &set, &mut ());
                    let mut after64 = in_f64(&dy64, &set, &before);
                    after64.event_step(&dy64, &set, &mut ());
                    cases.push((before, after, after64));
                }
                fl.step(&dy, &set, &mut ());
            }
        }
        let input: Vec<u32> = cases
            .iter()
            .flat_map(|(b, _, _)| {
                let (y, k) = (b.y(), b.k());
                y.map(f)
                    .into_iter()
                    .chain(k.map(f))
                    .chain([
                        f(b.t_base as f32),
                        b.ln.since[0] as u32,
                        alive_bits(&b.active()),
                        b.ln.steps[0] as u32,
                        b.first_arrival_seen as u32,
                    ])
                    .collect::<Vec<_>>()
            })
            .collect();
        let out = gpu.run_stage(&pb, "test_event_step", EVENT_STEP, &input).unwrap();
        let mut bad = Vec::new();
        let mut kinds = std::collections::BTreeMap::new();
        let mut ill = 0;
        for (c, (before, after, after64)) in cases.iter().enumerate() {
            let o = &out[c * EVENT_STEP.1..(c + 1) * EVENT_STEP.1];
            let b = 2 * NS;
            let n = pb.scenario.vehicles.len();
            let status = if after.done { after.out.status.code() } else { STATUS_RUNNING };
            let kind = if after.done {
                after.out.status.name()
            } else if after.active() != before.active() {
                "arrival"
            } else {
                "step"
            };
            *kinds.entry(kind).or_insert(0) += 1;
            // Where f32 itself cannot decide the step's outcome (its f64 twin ends it otherwise:
            // a grazing arrival or collision), the outcome's bits are noise: such steps are
            // counted, not compared.
            if after.done != after64.done
                || after.active() != after64.active()
                || (after.done && after.out.status != after64.out.status)
            {
                ill += 1;
                continue;
            }
            // The bounds: what the driver's last-bit differences can move, i.e. a few ulp of
            // the quantity plus 4 × how far the CPU's own f32 step lies from its f64 twin (the
            // same rounding, amplified by the same conditioning: a grazing arrival or a fast
            // turn inside the step moves both alike).
            let mut why = Vec::new();
            if o[b + 5] != status {
                why.push(format!("status gpu {} cpu {status}", o[b + 5]));
            }
            if o[b + 2] != alive_bits(&after.active()) {
                why.push(format!("alive gpu {} cpu {:?}", o[b + 2], after.active()));
            }
            if o[b + 3] as u64 != after.ln.steps[0] {
                why.push(format!("steps gpu {} cpu {}", o[b + 3], after.ln.steps[0]));
            }
            for i in 0..n {
                if before.active()[i] && (!after.active()[i] || after.done) {
                    // The GPU's clock is f32 (t_base + since·dt: ~1e-7 of t).
                    let (ga, ca, c64) = (g(o[b + 13 + i]) as f64, after.out.arrival[i], after64.out.arrival[i]);
                    let tol = 1e-5 + 2e-7 * ca + 4.0 * (ca - c64).abs();
                    if (ga - ca).abs() > tol {
                        why.push(format!("arrival[{i}] gpu {ga} cpu {ca} f64 {c64} (tol {tol:e})"));
                    }
                    let (gm, cm, m64) =
                        (g(o[b + 13 + MAX_VEHICLES + i]) as f64, after.out.miss[i], after64.out.miss[i]);
                    let tol = 1e-3 + 1e-6 * cm + 4.0 * (cm - m64).abs();
                    if (gm - cm).abs() > tol {
                        why.push(format!("miss[{i}] gpu {gm} cpu {cm} f64 {m64} (tol {tol:e})"));
                    }
                }
            }
            if !after.done {
                let (y, y64) = (after.y(), after64.y());
                for j in 0..NS {
                    let tol = 4e-6 * y[j].abs().max(1.0) + 4.0 * (y[j] as f64 - y64[j]).abs() as f32;
                    if (g(o[j]) - y[j]).abs() > tol {
                        why.push(format!("y[{j}] gpu {} cpu {} f64 {} (tol {tol:e})", g(o[j]), y[j], y64[j]));
                    }
                }
            }
            if !why.is_empty() {
                bad.push(format!(
                    "#{c} ({kind}) t_base {} since {}: {}",
                    before.t_base,
                    before.ln.since[0],
                    why.join("; ")
                ));
            }
        }
        eprintln!(
            "{name}: {} event steps: {kinds:?}; {ill} whose outcome f32 cannot decide; {} beyond the bound",
            cases.len(),
            bad.len()
        );
        assert!(ill * 10 <= cases.len(), "{name}: {ill} of {} event steps undecided in f32", cases.len());
        assert!(
            kinds.contains_key("arrival") && kinds.contains_key("left_terrain") && kinds.len() >= 4,
            "{name}: the sample should mix event kinds: {kinds:?}"
        );
        // One f32-vs-f64 difference samples the amplification once and can be small by chance
        // (seen: 2 of 535 case-1 steps whose f32 and f64 arrivals agree to 1e-7 s while the
        // GPU's lies 4e-5 s away, at ranges of ~1500 ft where the range rate's terms cancel);
        // at most 1 % may lie beyond the bound.
        if bad.len() * 100 > cases.len() - ill {
            fail(&format!("event-step-{name}"), &bad);
        }
    }
}
