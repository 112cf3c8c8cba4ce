// Shared types of the kernels. The host twins of `Problem`, `Chunk`, `CandState` and
// `CandResult` are in src/backend/gpu/types.rs (kept in sync; a test checks the sizes and
// offsets against naga's layout). `St` mirrors src/kernel/state.rs.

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
    speed: vec4<f32>,
    // Per vehicle: (target.x − start.x, target.y − start.y, start u, start v).
    veh: array<vec4<f32>, 4>,
    // start_i − start_j in .xy at index 4 i + j.
    offs: array<vec4<f32>, 16>,
}

struct Chunk {
    base: u32,
    count: u32,
    pad0: u32,
    pad1: u32,
}

// Integration state carried between passes (GPU only).
struct CandState {
    y: array<f32, 18>,
    t: f32,
    alive: u32,
    status: u32,
    steps: u32,
    first_seen: u32,
    since: u32,
}

// What is read back.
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
    arrival: vec4<f32>,
    miss: vec4<f32>,
    final_xy: array<vec4<f32>, 2>,
    path: vec4<f32>,
}

// The state: one vec4 (x, y, λx, λy) per vehicle (the CPU's slots 4i..4i+4) and (c1, c2).
struct St {
    v: array<vec4<f32>, 4>,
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
