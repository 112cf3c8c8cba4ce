// Shared types of the population kernels.
// Kept in sync with src/gpu/types.rs (`GpuProblem`, `GpuChunk`, `GpuState`, `GpuResult`);
// a test checks the sizes.

const MAXV: u32 = 4u;
const NS: u32 = 18u;
const C1: u32 = 16u;
const C2: u32 = 17u;

// Status codes: the order of `extremal::Status`.
const STATUS_OK: u32 = 0u;
const STATUS_COLLIDED: u32 = 1u;
const STATUS_SINGULAR: u32 = 2u;
const STATUS_LEFT_TERRAIN: u32 = 3u;
const STATUS_TIMEOUT: u32 = 4u;
const STATUS_RUNNING: u32 = 0xffffffffu;
// eval() returns this when the right-hand side is defined.
const NO_FAULT: u32 = 0xffffffffu;

const MODEL_SIMPLIFIED: u32 = 0u;
const MODEL_LTP: u32 = 1u;

struct Problem {
    n: u32,
    model: u32,
    needs_slope: u32, // the kernel reads the TERRAIN override; kept for the layout and dumps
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
    pad: u32,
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
    pad: f32,
    arrival: vec4<f32>,
    miss: vec4<f32>,
    final_xy: array<vec4<f32>, 2>,
    path: vec4<f32>,
}
