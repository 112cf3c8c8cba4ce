// Shared types of the kernels. The host twins of `Problem`, `Chunk`, `CandState` and
// `CandResult` are in src/backend/gpu/types.rs (kept in sync; a test checks the sizes and
// offsets against naga's layout). `St` mirrors src/kernel/state.rs.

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
const F32_MAX: f32 = 3.4028235e38;

struct Problem {
    n: u32,
    model: u32,
    needs_slope: u32, // the kernels read the TERRAIN override; kept for the layout and dumps
    count: u32,
    k: f32,
    w: f32,
    h_ref: f32,
    inv_h_scale: f32,
    dt: f32,
    t_max: f32,
    rc2: f32,
    rcol2: f32,
    inv_dx: f32,
    inv_dy: f32,
    umax: f32,
    vmax: f32,
    h_flat: f32,
    budget: u32,
    first_pass: u32,
    init_stride: u32,
    // Vehicle i's speed in speed[i / 4][i % 4].
    speed: array<vec4<f32>, 2>,
    // Per vehicle: (target.x − start.x, target.y − start.y, start u, start v).
    veh: array<vec4<f32>, MAXV>,
    // start_i − start_j in .xy at index MAXV i + j.
    offs: array<vec4<f32>, 64>,
}

struct Chunk {
    base: u32,
    count: u32,
    pad0: u32,
    pad1: u32,
}

// Integration state carried between passes (GPU only; its size depends on NV).
struct CandState {
    y: array<f32, NSV>,
    t: f32,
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
    min_sep: f32,
    c1: f32,
    c2: f32,
    h_after: f32,
    // 1 once h_after holds the Hamiltonian after the first arrival.
    h_set: f32,
    arrival: array<f32, NV>,
    miss: array<f32, NV>,
    path: array<f32, NV>,
    // Relative to each start; the host adds the start in f64.
    final_xy: array<vec2<f32>, NV>,
}

// The state: one vec4 (x, y, λx, λy) per vehicle (the CPU's slots 4i..4i+4) and (c1, c2).
struct St {
    v: array<vec4<f32>, NV>,
    c: vec2<f32>,
}

// The right-hand side at a state, the running cost, and NO_FAULT or the status that ends
// the candidate. Returned by value: drivers keep it in registers, where a private global
// was memory indexed lane by lane.
struct Ev {
    d: St,
    lag: f32,
    fault: u32,
}

// One candidate's flight (mirrors src/kernel/flight.rs): the state, the right-hand side
// there, the clock (t_base + since·dt) and what still flies.
struct Flight {
    y: St,
    k: St,
    t_base: f32,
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
    h: f32,
    t: f32,
}

fn is_active(alive: u32, i: u32) -> bool {
    return ((alive >> i) & 1u) != 0u;
}

fn pos(y: St, i: u32) -> vec2<f32> {
    return y.v[i].xy;
}

fn vel(k: St, i: u32) -> vec2<f32> {
    return k.v[i].xy;
}

// The first of two faults (NO_FAULT when neither).
fn first_fault(a: u32, b: u32) -> u32 {
    return select(a, b, a == NO_FAULT);
}
