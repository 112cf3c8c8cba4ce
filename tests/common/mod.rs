#![allow(dead_code)]
//! Shared helpers for the integration tests.

use std::path::{Path, PathBuf};

use noe::problem::{Overrides, Problem};
use noe::scenario::Scenario;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A path under `../shared/terrain/` (a file or a folder), or `None` where it is not here:
/// under `CI` that is a failure, elsewhere the skip says why (`what`: the part skipped).
pub fn shared_terrain(rel: &str, what: &str) -> Option<PathBuf> {
    let p = root().join("../shared/terrain").join(rel);
    if p.exists() {
        return Some(p);
    }
    assert!(std::env::var("CI").is_err(), "CI: {} is missing", p.display());
    eprintln!("skipped {what}: {} is not here", p.display());
    None
}

pub fn scenario_path(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.toml"))
}

pub fn load(name: &str, o: Overrides) -> Problem {
    Problem::load(&scenario_path(name), o).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A problem from scenario text (for variants made inside a test).
pub fn from_text(text: &str, o: Overrides) -> Problem {
    let s = Scenario::parse(text, Path::new("<test>")).unwrap_or_else(|e| panic!("{e}"));
    Problem::new(s, o).unwrap_or_else(|e| panic!("{e}"))
}

/// Scenario text of a named file with `from` replaced by `to` (panics when absent).
pub fn variant(name: &str, edits: &[(&str, &str)]) -> String {
    let mut s = std::fs::read_to_string(scenario_path(name)).unwrap();
    for (from, to) in edits {
        assert!(s.contains(from), "{from} not in {name}");
        s = s.replacen(from, to, 1);
    }
    s
}

pub const HILLS_LTP: &str = r#"
units = "ft"
model = "ltp"
[cost]
K = 0.3
W = 810000.0
h_scale = 100.0
[integration]
dt = 0.005
t_max = 40.0
[terrain]
kind = "hills"
spacing = 25.0
margin = 800.0
[[terrain.hills]]
x = 900.0
y = 1100.0
height = 120.0
sigma = 250.0
[[terrain.hills]]
x = 500.0
y = 800.0
height = 80.0
sigma_x = 150.0
sigma_y = 300.0
[[vehicles]]
start = [800.0, 1700.0]
target = [800.0, 100.0]
speed = 80.0
[[vehicles]]
start = [500.0, 1700.0]
target = [1000.0, 740.0]
speed = 90.0
"#;

/// The GPU context, or `None` with the reason printed; under CI=true a missing adapter fails.
pub fn gpu() -> Option<noe::backend::gpu::GpuContext> {
    match noe::backend::gpu::GpuContext::new() {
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

/// `HILLS_LTP`'s terrain and cost with `n` vehicles (1 ≤ n ≤ 8) that exchange sides of a
/// 600 ft circle around the hills (every straight path crosses near the middle), speeds
/// 80–101 ft/s so that arrivals differ.
pub fn hills_with(n: usize) -> String {
    let head = HILLS_LTP.split("[[vehicles]]").next().unwrap();
    let mut s = head.to_string();
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n.max(1) as f64 + 0.3;
        let (c, sn) = (a.cos(), a.sin());
        s += &format!(
            "[[vehicles]]\nstart = [{:.1}, {:.1}]\ntarget = [{:.1}, {:.1}]\nspeed = {:.1}\n",
            800.0 + 600.0 * c,
            1000.0 + 600.0 * sn,
            800.0 - 600.0 * c,
            1000.0 - 600.0 * sn,
            80.0 + 3.0 * i as f64
        );
    }
    s
}

/// The masking heights f̂ at the vehicles' starts, and L0 = (1 − K) + K Σ f̂ (no collision
/// term): what the role shares are made of.
pub fn start_masking(pb: &Problem) -> (Vec<f64>, f64) {
    let cost = &pb.scenario.cost;
    let fhat: Vec<f64> = pb
        .scenario
        .vehicles
        .iter()
        .map(|v| (pb.terrain.height(v.start[0], v.start[1]).unwrap() - cost.h_ref) / cost.h_scale)
        .collect();
    let l0 = (1.0 - cost.k) + cost.k * fhat.iter().sum::<f64>();
    (fhat, l0)
}

/// Search options for a plan in a test: 8 islands, GA at 8 × dt, a screen of `screen`, the
/// early stop on, patience 4, no deadline.
pub fn search_options(
    seed: u64,
    population: usize,
    generations: usize,
    select: noe::search::Select,
    polish: usize,
    screen: usize,
    homotopy: bool,
) -> noe::search::Options {
    noe::search::Options {
        seed,
        population,
        generations,
        select,
        polish,
        ga_coarsen: 8,
        islands: 8,
        screen,
        patience: 4,
        deadline: None,
        prune: true,
        homotopy,
        rough_first: false,
        w_continuation: true,
    }
}
