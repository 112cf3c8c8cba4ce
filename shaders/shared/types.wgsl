// Shared types of the kernels, in the kernel's precision `real`: f32, or f64 where the
// adapter has SHADER_F64 (the generated module shared/precision; see `precision_modules` in
// src/backend/gpu/preprocess.rs). The host twins of `Problem`, `Chunk`, `CandState` and
// `CandResult` are in src/backend/gpu/types.rs (kept in sync; a test checks the sizes and
// offsets against naga's layout for both precisions). `St` mirrors src/kernel/state.rs.

#import shared/precision

// The vehicle count: a constant of each kernel variant, set by the preprocessor
// (src/backend/gpu/preprocess.rs), so every per-vehicle array below is NV long and every
// per-vehicle loop unrolled.
override NV: u32 = 2u;
// The GPU's own state vector (`CandState`): 4 slots per vehicle, then c1 and c2. (The stage
// tests' records use the host's MAXV-long layout, NS/C1/C2.)
const NSV: u32 = 4u * NV + 2u;
const C1V: u32 = 4u * NV;
const C2V: u32 = 4u * NV + 1u;

const MODEL_SIMPLIFIED: u32 = 0u;
const MODEL_LTP: u32 = 1u;
// No vehicle (an index that no #for reaches).
const NONE: u32 = 99u;
// A bound above every finite value the kernels compare with (f32's largest, in either precision).
const REAL_MAX: real = 3.4028235e38;

struct Problem {
    n: u32,
    model: u32,
    needs_slope: u32, // the kernels read the TERRAIN override; kept for the layout and dumps
    count: u32,
    k: real,
    w: real,
    h_ref: real,
    inv_h_scale: real,
    dt: real,
    t_max: real,
    rc2: real,
    rcol2: real,
    inv_dx: real,
    inv_dy: real,
    umax: real,
    vmax: real,
    h_flat: real,
    // The early stop (shared/prune.wgsl): the threshold, the weight of c2 in the selected cost.
    prune_above: real,
    prune_c2: real,
    budget: u32,
    first_pass: u32,
    init_stride: u32,
    // 1 when the batch has an early stop.
    prune: u32,
    // Vehicle i's speed in speed[i / 4][i % 4].
    speed: array<vec4<real>, 2>,
    // Vehicle i's squared lower-bound rate of cost to go per unit of range, likewise.
    prune_rate2: array<vec4<real>, 2>,
    // Per vehicle: (target.x − start.x, target.y − start.y, start u, start v).
    veh: array<vec4<real>, MAXV>,
    // start_i − start_j in .xy at index MAXV i + j.
    offs: array<vec4<real>, 64>,
}

struct Chunk {
    base: u32,
    count: u32,
    pad0: u32,
    pad1: u32,
}

// Integration state carried between passes (GPU only; its size depends on NV).
struct CandState {
    y: array<real, NSV>,
    t: real,
    alive: u32,
    status: u32,
    steps: u32,
    first_seen: u32,
    since: u32,
}

// What is read back (its layout depends on NV: src/backend/gpu/types.rs `ResultLayout`).
struct CandResult {
    status: u32,
    steps: u32,
    arrived: u32,
    min_sep: real,
    c1: real,
    c2: real,
    h_after: real,
    // 1 once h_after holds the Hamiltonian after the first arrival.
    h_set: real,
    arrival: array<real, NV>,
    miss: array<real, NV>,
    path: array<real, NV>,
    // Relative to each start; the host adds the start in f64.
    final_xy: array<vec2<real>, NV>,
}

// The state: one vec4 (x, y, λx, λy) per vehicle (the CPU's slots 4i..4i+4) and (c1, c2).
struct St {
    v: array<vec4<real>, NV>,
    c: vec2<real>,
}

// The right-hand side at a state, the running cost, and NO_FAULT or the status that ends
// the candidate. Returned by value: drivers keep it in registers, where a private global
// was memory indexed lane by lane.
struct Ev {
    d: St,
    lag: real,
    fault: u32,
}

// One candidate's flight (mirrors src/kernel/flight.rs): the state, the right-hand side
// there, the clock (t_base + since·dt) and what still flies.
struct Flight {
    y: St,
    k: St,
    t_base: real,
    since: u32,
    alive: u32,
    steps: u32,
    first_seen: u32,
    status: u32,
}

// The ends of one step of length h from time t (mirrors `StepEnds`, src/kernel/step.rs).
struct StepEnds {
    y: St,
    k: St,
    y1: St,
    k1: St,
    h: real,
    t: real,
}

fn is_active(alive: u32, i: u32) -> bool {
    return ((alive >> i) & 1u) != 0u;
}

fn pos(y: St, i: u32) -> vec2<real> {
    return y.v[i].xy;
}

fn vel(k: St, i: u32) -> vec2<real> {
    return k.v[i].xy;
}

// The first of two faults (NO_FAULT when neither).
fn first_fault(a: u32, b: u32) -> u32 {
    return select(a, b, a == NO_FAULT);
}
