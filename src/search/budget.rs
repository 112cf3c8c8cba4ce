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
/// Flights sampled to measure a flight's length.
pub const SAMPLE: usize = 256;

/// The size: a power of two in [floor, 65536], where the floor is 4096 for one or two
/// vehicles and 16384 beyond (the hitting set of N vehicles has N − 1 dimensions to search);
/// also the mean steps per sampled flight.
pub fn population(coarse: &Problem, hardware_gpu: bool) -> (usize, f64) {
    let sample = random_population(&coarse.geom, SAMPLE, 7);
    let flights: Vec<Outcome> = crate::backend::cpu::evaluate::<f32>(coarse, &sample);
    let mean = flights.iter().map(|o| o.steps as f64).sum::<f64>() / SAMPLE as f64;
    let budget = if hardware_gpu { GPU_STEPS } else { CPU_STEPS };
    let floor = if coarse.scenario.vehicles.len() > 2 { 16384 } else { 4096 };
    let want = (budget / mean.max(1.0)).max(1.0);
    let pow2 = 1usize << (want.log2().floor() as u32).min(16);
    (pow2.clamp(floor, 65536), mean)
}
