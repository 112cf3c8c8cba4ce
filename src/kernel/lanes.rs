//! The CPU batch kernel: [`L`] candidates per block in structure-of-arrays form
//! ([`Lanes`]), so the plain RK4 step — the hot loop, written once in `kernel::step` and
//! `kernel::dynamics` — runs as vector instructions (SSE2 everywhere; AVX2 or AVX-512 when
//! the CPU has them, chosen at run time). A lane whose step holds an event (arrival, close
//! pass, collision, fault, t_max) is handed to its candidate's [`Flight`] for that event
//! step and reloaded after it, so every lane's numbers are the scalar kernel's bit for bit.
//!
//! The kernel is compiled once per shape (vehicle count, model, whether the terrain is
//! sampled, form; [`LaneKernel`] lists them), so every loop over vehicles and slots has
//! constant bounds and the branches on the shape vanish.

use super::dynamics::{Dynamics, Shape};
use super::flight::{Flight, Landed, Launch};
use super::outcome::Outcome;
use super::state::{State, NS};
use super::step::{accept, step, Lanes, Scratch};
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// Lanes per block: 16 f32 fill an AVX-512 register, 16 f64 two (two independent chains
/// hide the latency of the square roots and divisions).
pub const L: usize = 16;

/// Integrates candidates through the lane kernel; results in input order.
pub fn integrate<T: LaneKernel>(dy: &Dynamics<T>, y0s: &[State<T>], set: &Settings) -> Vec<Outcome> {
    let flights: Vec<Launch<T>> = y0s.iter().map(|&y| Launch::Start(y)).collect();
    T::integrate_lanes(dy, &flights, set).into_iter().map(|l| l.out).collect()
}

/// Integrates flights (from their start or resumed segments) through the lane kernel, each
/// up to its own t_max; where each ended, in input order.
pub fn integrate_launches<T: LaneKernel>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings) -> Vec<Landed<T>> {
    T::integrate_lanes(dy, flights, set)
}

/// The dispatch on the CPU's vector instructions, for one precision.
#[inline(always)]
fn by_cpu<T: LaneKernel>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings) -> Vec<Landed<T>> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the features the shapes are compiled for.
            return unsafe { T::by_shape::<Avx512>(dy, flights, set) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { T::by_shape::<Avx2>(dy, flights, set) };
        }
        // Without AVX2 (CPUs before 2013): the kernel compiled for any shape.
        run_any(dy, flights, set)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        on_baseline(dy, flights, set)
    }
}

/// The kernel's shapes compiled for the target's baseline instructions ([`Baseline`]): what
/// CPUs other than x86-64 run. Generic, so on x86-64, where nothing calls it, it is
/// type-checked with the rest but not compiled to machine code
/// (`tests/physics.rs::the_baseline_instruction_set_integrates_as_the_dispatched_kernel`
/// runs one of its shapes there).
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn on_baseline<T: LaneKernel>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings) -> Vec<Landed<T>> {
    // SAFETY: the baseline needs no features.
    unsafe { T::by_shape::<Baseline>(dy, flights, set) }
}

/// An instruction set the kernel's shapes are compiled for. Each shape of each set is a
/// function of its own ([`run`] inlined into one carrying the set's `target_feature`), so the
/// build spreads them over its codegen units instead of inlining every shape into one
/// function per set.
pub trait Isa {
    /// # Safety
    /// The CPU has the instruction set's features.
    unsafe fn run<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
        dy: &Dynamics<T>,
        flights: &[Launch<T>],
        set: &Settings,
    ) -> Vec<Landed<T>>;
}

#[cfg(target_arch = "x86_64")]
pub struct Avx512;
#[cfg(target_arch = "x86_64")]
pub struct Avx2;
/// No instructions beyond the target's own (SSE2 on x86-64, NEON on aarch64): defined on every
/// target, so the x86-64 build checks the code other CPUs run.
pub struct Baseline;

/// `impl Isa` for an instruction set: its shapes compiled with these target features.
macro_rules! isa {
    ($set:ty, $features:literal) => {
        impl Isa for $set {
            unsafe fn run<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
                dy: &Dynamics<T>,
                flights: &[Launch<T>],
                set: &Settings,
            ) -> Vec<Landed<T>> {
                #[target_feature(enable = $features)]
                #[inline(never)]
                unsafe fn shape<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
                    dy: &Dynamics<T>,
                    flights: &[Launch<T>],
                    set: &Settings,
                ) -> Vec<Landed<T>> {
                    run::<T, N, LTP, TERRAIN, PAPER>(dy, flights, set)
                }
                // SAFETY: the caller checked the features.
                unsafe { shape::<T, N, LTP, TERRAIN, PAPER>(dy, flights, set) }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
isa!(Avx512, "avx512f,avx2,avx");
#[cfg(target_arch = "x86_64")]
isa!(Avx2, "avx2,avx");

impl Isa for Baseline {
    // Each instance (one per shape) is a function of its own already: no features to add.
    #[inline(never)]
    unsafe fn run<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
        dy: &Dynamics<T>,
        flights: &[Launch<T>],
        set: &Settings,
    ) -> Vec<Landed<T>> {
        run::<T, N, LTP, TERRAIN, PAPER>(dy, flights, set)
    }
}

/// The precisions the lane kernel is compiled for, and for which shapes: every vehicle count
/// in f32 (the GA's precision), up to four in f64; other shapes take [`run_any`], the same
/// code with the shape a run-time value (correct and bit for bit the same, not vectorised).
/// Each compiled shape is a large function (its vehicle and pair loops unrolled), so the
/// list is what the build can afford.
///
/// [`LaneKernel::integrate_lanes`] is a plain (non-generic, never inlined) function of each
/// precision, so the kernel is compiled once, in this crate: a caller in another crate (a
/// test, a bench) that goes through the generic [`integrate`] calls it rather than compiling
/// every shape again (in release builds rustc does not share generic instances between
/// crates; two test crates each spent ~160 s compiling their own copy).
pub trait LaneKernel: Real {
    fn integrate_lanes(dy: &Dynamics<Self>, flights: &[Launch<Self>], set: &Settings) -> Vec<Landed<Self>>;
    /// One flight from its start through the scalar kernel's loop compiled for its shape
    /// ([`one`]; the scalar kernel's outcome bit for bit): the polish's and the shots' single
    /// evaluations, and batches too small for a block of lanes (`backend::cpu`).
    fn integrate_one(dy: &Dynamics<Self>, y0: State<Self>, set: &Settings) -> Outcome {
        Self::fly_one(dy, &Launch::Start(y0), set).out
    }
    /// One flight from its start or resumed (a segment of multiple shooting), through the
    /// scalar kernel's loop compiled for its shape as [`LaneKernel::integrate_one`]: where it
    /// ended, as the lane kernel's `integrate_launches` would end it, bit for bit.
    fn fly_one(dy: &Dynamics<Self>, flight: &Launch<Self>, set: &Settings) -> Landed<Self>;
    /// The compiled shape for this flight's.
    ///
    /// # Safety
    /// The CPU has `I`'s features.
    unsafe fn by_shape<I: Isa>(dy: &Dynamics<Self>, flights: &[Launch<Self>], set: &Settings) -> Vec<Landed<Self>>;
}

/// `impl LaneKernel` for a float type, its kernel compiled for the vehicle counts listed (each
/// count a shape per model and terrain), its single flight for the second list; other counts
/// take the run-time-shape kernels.
macro_rules! lane_kernel {
    ($t:ty, [$($n:literal)+], [$($one:literal)*]) => {
        impl LaneKernel for $t {
            #[inline(never)]
            fn integrate_lanes(dy: &Dynamics<$t>, flights: &[Launch<$t>], set: &Settings) -> Vec<Landed<$t>> {
                by_cpu(dy, flights, set)
            }

            #[inline(never)]
            fn fly_one(dy: &Dynamics<$t>, flight: &Launch<$t>, set: &Settings) -> Landed<$t> {
                let s = dy.shape();
                match s.n {
                    _ if s.paper => match s.terrain {
                        false => one::<$t, 2, false, false, true>(dy, flight, set),
                        true => one::<$t, 2, false, true, true>(dy, flight, set),
                    },
                    $($one => match (s.ltp, s.terrain) {
                        (false, false) => one::<$t, $one, false, false, false>(dy, flight, set),
                        (false, true) => one::<$t, $one, false, true, false>(dy, flight, set),
                        (true, false) => one::<$t, $one, true, false, false>(dy, flight, set),
                        (true, true) => one::<$t, $one, true, true, false>(dy, flight, set),
                    },)*
                    _ => fly_as(dy, flight, set, s),
                }
            }

            unsafe fn by_shape<I: Isa>(dy: &Dynamics<$t>, flights: &[Launch<$t>], set: &Settings) -> Vec<Landed<$t>> {
                let s = dy.shape();
                match s.n {
                    _ if s.paper => by_form::<$t, I>(dy, flights, set),
                    $($n => by_model::<$t, $n, I>(dy, flights, set),)+
                    _ => run_any(dy, flights, set),
                }
            }
        }
    };
}

// f64 (the screen's and the polish's shots) up to four vehicles; larger f64 counts take the
// run-time-shape kernel, bit for bit the same, for a smaller build. Single flights are f64's
// (the polish's trial points, one at a time): f32 flies them through the scalar kernel.
lane_kernel!(f32, [1 2 3 4 5 6 7 8], []);
lane_kernel!(f64, [1 2 3 4], [1 2 3 4]);

/// A single flight (from its start or resumed) compiled for one shape: the scalar kernel's
/// loop ([`super::integrate::integrate_as`]) with the shape a constant, so its vehicle and
/// pair loops are written out ([`Shape::written_out`]) and the branches on the shape vanish.
/// Compiled for the target's baseline instructions (no vector instructions to gain in one
/// lane).
#[inline(never)]
fn one<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
    dy: &Dynamics<T>,
    flight: &Launch<T>,
    set: &Settings,
) -> Landed<T> {
    let shape = Shape { n: N, ltp: LTP, terrain: TERRAIN, paper: PAPER, written_out: true };
    debug_assert_eq!(Shape { written_out: false, ..shape }, dy.shape());
    fly_as(dy, flight, set, shape)
}

/// A flight from its start or resumed, stepped to its end with the shape given (a start:
/// [`super::integrate::integrate_as`]'s steps).
#[inline(always)]
fn fly_as<T: Real>(dy: &Dynamics<T>, flight: &Launch<T>, set: &Settings, shape: Shape) -> Landed<T> {
    let (mut f, set) = flight.flight(dy, set);
    f.fly_to_end(dy, &set, &mut (), shape);
    f.landed()
}

/// The paper's 7-ODE form: two vehicles, the simplified model (`Problem::on`).
///
/// # Safety
/// As [`LaneKernel::by_shape`].
unsafe fn by_form<T: Real, I: Isa>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings) -> Vec<Landed<T>> {
    // SAFETY (both): `by_shape`'s caller checked I's features.
    match dy.shape().terrain {
        false => unsafe { I::run::<T, 2, false, false, true>(dy, flights, set) },
        true => unsafe { I::run::<T, 2, false, true, true>(dy, flights, set) },
    }
}

/// # Safety
/// As [`LaneKernel::by_shape`].
unsafe fn by_model<T: Real, const N: usize, I: Isa>(
    dy: &Dynamics<T>,
    flights: &[Launch<T>],
    set: &Settings,
) -> Vec<Landed<T>> {
    let s = dy.shape();
    // SAFETY (all): `by_shape`'s caller checked I's features.
    unsafe {
        match (s.ltp, s.terrain) {
            (false, false) => I::run::<T, N, false, false, false>(dy, flights, set),
            (false, true) => I::run::<T, N, false, true, false>(dy, flights, set),
            (true, false) => I::run::<T, N, true, false, false>(dy, flights, set),
            (true, true) => I::run::<T, N, true, true, false>(dy, flights, set),
        }
    }
}

/// The kernel for one shape, every branch on it resolved at compile time.
#[inline(always)]
fn run<T: Real, const N: usize, const LTP: bool, const TERRAIN: bool, const PAPER: bool>(
    dy: &Dynamics<T>,
    flights: &[Launch<T>],
    set: &Settings,
) -> Vec<Landed<T>> {
    let shape = Shape { n: N, ltp: LTP, terrain: TERRAIN, paper: PAPER, written_out: true };
    debug_assert_eq!(Shape { written_out: false, ..shape }, dy.shape());
    run_shape(dy, flights, set, shape)
}

/// The kernel with the shape a run-time value.
#[inline(never)]
fn run_any<T: Real>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings) -> Vec<Landed<T>> {
    run_shape(dy, flights, set, dy.shape())
}

/// Copies lane 0 of a flight into lane l of the block.
#[inline(always)]
fn load<T: Real>(ln: &mut Lanes<T, L>, l: usize, f: &Lanes<T, 1>) {
    for j in 0..NS {
        ln.y[j][l] = f.y[j][0];
        ln.k[j][l] = f.k[j][0];
    }
    for i in 0..MAX_VEHICLES {
        ln.act[i][l] = f.act[i][0];
        ln.path[i][l] = f.path[i][0];
        ln.speed[i][l] = f.speed[i][0];
    }
    ln.min_d2[l] = f.min_d2[0];
    ln.since[l] = f.since[0];
    ln.steps[l] = f.steps[0];
}

/// Copies lane l of the block into lane 0 of a flight.
#[inline(always)]
fn store<T: Real>(ln: &Lanes<T, L>, l: usize, f: &mut Lanes<T, 1>) {
    for j in 0..NS {
        f.y[j][0] = ln.y[j][l];
        f.k[j][0] = ln.k[j][l];
    }
    for i in 0..MAX_VEHICLES {
        f.act[i][0] = ln.act[i][l];
        f.path[i][0] = ln.path[i][l];
        f.speed[i][0] = ln.speed[i][l];
    }
    f.min_d2[0] = ln.min_d2[l];
    f.since[0] = ln.since[l];
    f.steps[0] = ln.steps[l];
}

/// The driver: blocks of lanes take plain steps together, a lane with an event hands its
/// candidate to the flight's event step, a finished lane takes the next candidate.
#[inline(always)]
fn run_shape<T: Real>(dy: &Dynamics<T>, flights: &[Launch<T>], set: &Settings, shape: Shape) -> Vec<Landed<T>> {
    let mut out: Vec<Option<Landed<T>>> = vec![None; flights.len()];
    let mut next = 0usize;
    let mut ln = Box::new(Lanes::<T, L>::empty());
    let mut s = Box::new(Scratch::<T, L>::new());
    // The candidate in each lane, its flight (the event step's state) and the settings it
    // flies under (a segment's own t_max; the plain step takes only the common dt).
    let mut lanes: Vec<Option<(usize, Box<Flight<T>>, Settings)>> = (0..L).map(|_| None).collect();
    // Whether a lane may take plain steps, and up to which `since`.
    let mut live = [false; L];
    let mut until = [0u64; L];
    // A benign state for lanes without a candidate (heading defined, vehicles apart), so
    // their arithmetic stays ordinary numbers.
    let benign = {
        let mut b = [T::zero(); NS];
        for i in 0..shape.n {
            b[4 * i + 2] = -T::one();
        }
        b
    };
    // Puts the next candidate that does not finish at once into lane l; an emptied lane is
    // parked once (with no vehicle active its state stays ordinary numbers).
    let mut fill = |l: usize,
                    ln: &mut Lanes<T, L>,
                    out: &mut Vec<Option<Landed<T>>>|
     -> Option<(usize, Box<Flight<T>>, Settings)> {
        while next < flights.len() {
            let index = next;
            next += 1;
            let (f, own) = flights[index].flight(dy, set);
            if f.done {
                out[index] = Some(f.landed());
                continue;
            }
            load(ln, l, &f.ln);
            return Some((index, Box::new(f), own));
        }
        for i in 0..MAX_VEHICLES {
            ln.act[i][l] = false;
        }
        for j in 0..NS {
            ln.y[j][l] = benign[j];
            ln.k[j][l] = T::zero();
        }
        None
    };
    for l in 0..L {
        lanes[l] = fill(l, &mut ln, &mut out);
        if let Some((_, f, _)) = &lanes[l] {
            (live[l], until[l]) = (f.until.is_some(), f.until.unwrap_or(0));
        }
    }
    while lanes.iter().any(Option::is_some) {
        let mut plain = [false; L];
        for l in 0..L {
            plain[l] = live[l] & (ln.since[l] <= until[l]);
        }
        // A hopeless lane (`kernel::prune`) goes to its flight, whose event step ends it.
        if let Some(b) = &dy.prune {
            for l in 0..L {
                if plain[l] && super::prune::hopeless(b, shape.n, &dy.target, |j| ln.y[j][l], |i| ln.act[i][l]) {
                    plain[l] = false;
                }
            }
        }
        if plain.iter().any(|&p| p) {
            step(dy, shape, set, &ln, &mut s, &mut plain);
        }
        // Lanes with something else to do: their flight takes the state before this step.
        for l in 0..L {
            if !plain[l] {
                if let Some((_, f, _)) = &mut lanes[l] {
                    store(&ln, l, &mut f.ln);
                }
            }
        }
        // Every lane takes the step, without selects on `plain`: the others are reloaded
        // from their flights below.
        accept(dy, shape, set, &mut ln, &s);
        for l in 0..L {
            if plain[l] {
                continue;
            }
            let Some((index, mut f, own)) = lanes[l].take() else { continue };
            // Not `Flight::step`: its plain step would be this block's step of the lane again
            // (the same bits), found not plain again.
            f.event_step(dy, &own, &mut ());
            if f.done {
                out[index] = Some(f.landed());
                lanes[l] = fill(l, &mut ln, &mut out);
                live[l] = false;
                if let Some((_, g, _)) = &lanes[l] {
                    (live[l], until[l]) = (g.until.is_some(), g.until.unwrap_or(0));
                }
            } else {
                load(&mut ln, l, &f.ln);
                (live[l], until[l]) = (f.until.is_some(), f.until.unwrap_or(0));
                lanes[l] = Some((index, f, own));
            }
        }
    }
    out.into_iter().map(|o| o.expect("every candidate finishes")).collect()
}
