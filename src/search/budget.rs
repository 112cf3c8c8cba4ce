//! The GA's population sized from the problem (`noe plan` without `--population`): a fixed
//! number of candidate-steps per generation, divided by the mean steps of one flight at the
//! GA's step. The flight length is counted, not timed, on a fixed sample, so the size (and so
//! the answer for a seed) does not depend on the machine's load; a hardware GPU, which
//! integrates ~10² times as many steps a second as these CPU cores, gets a larger budget.

use crate::kernel::Outcome;
use crate::problem::population::random_population;
use crate::problem::Problem;

/// Candidate-steps per generation on the CPU (and a software adapter): 4096 flights of the
/// paper cases' ~230 steps (random candidates end early, at a closest approach), which find
/// their optimum from every seed tried.
pub const CPU_STEPS: f64 = 1.0e6;
/// The same on a hardware GPU.
pub const GPU_STEPS: f64 = 64.0 * CPU_STEPS;
/// The smallest sized population.
pub const FLOOR: usize = 4096;
/// Flights sampled to measure a flight's length.
pub const SAMPLE: usize = 256;

/// The size: a power of two in [`FLOOR`, 65536]; also the mean steps per sampled flight. The
/// floor is the same for every vehicle count: past two vehicles a floor of 16384 gave the
/// same answers as 4096 on `coordinated-arrival-three` and the three-vehicle N00E011
/// crossing, and no better ones on the crossings of four and eight (seeds 1–4), with a GA
/// three to four times as long (README, "N vehicles").
pub fn population(coarse: &Problem, hardware_gpu: bool) -> (usize, f64) {
    let sample = random_population(&coarse.geom, SAMPLE, 7);
    let flights: Vec<Outcome> = crate::backend::cpu::evaluate::<f32>(coarse, &sample);
    let mean = flights.iter().map(|o| o.steps as f64).sum::<f64>() / SAMPLE as f64;
    let budget = if hardware_gpu { GPU_STEPS } else { CPU_STEPS };
    let want = (budget / mean.max(1.0)).max(1.0);
    let pow2 = 1usize << (want.log2().floor() as u32).min(16);
    (pow2.clamp(FLOOR, 65536), mean)
}

/// The largest step factor [`coarsening`] allows.
pub const MAX_COARSEN: u32 = 8;

/// The GA's step factor (`--ga-coarsen` unset): [`MAX_COARSEN`], halved while the fastest
/// vehicle's step at it is longer than half a terrain cell. A coarse step steps over the
/// terrain's features, and the basins it ranks are then not the scenario's: over a 20-ft DEM
/// (dem-hills, 120 ft/s, dt 0.02) the GA at 8 × dt (19 ft a step) found J 38.68 on every
/// seed, at 4 × dt (9.6 ft) 37.28.
pub fn coarsening(pb: &Problem) -> u32 {
    if pb.terrain.is_flat {
        return MAX_COARSEN;
    }
    let cell = pb.terrain.dx.min(pb.terrain.dy);
    let fastest = pb.scenario.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max);
    let mut f = MAX_COARSEN;
    while f > 1 && fastest * pb.settings.dt * f as f64 > 0.5 * cell {
        f /= 2;
    }
    f
}
