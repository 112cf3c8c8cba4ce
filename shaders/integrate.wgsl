// Population kernel: one candidate per invocation, the costate form with RK4 (PROBLEM.md §7).
// Mirrors src/kernel/integrate.rs: plain steps while nothing happens inside them, then the
// event step. Work is resumable: each pass runs at most `P.budget` iterations per candidate
// and keeps the rest of the flight in `states`, so no dispatch runs long enough to trip a
// driver watchdog.

#import shared/constants
#import shared/types
#import shared/problem
#import shared/terrain
#import shared/dynamics
#import shared/step
#import shared/events
#import shared/locate
#import shared/refine
#import shared/separation
#import shared/apply
#import shared/prune
#import shared/event_step

@group(0) @binding(2) var<storage, read> init: array<vec4<real>>;
@group(0) @binding(3) var<storage, read_write> states: array<CandState>;
@group(0) @binding(4) var<storage, read_write> results: array<CandResult>;
@group(0) @binding(5) var<storage, read_write> running: atomic<u32>;
@group(1) @binding(0) var<uniform> chunk: Chunk;

// The flight at t = 0 from its initial costates (mirrors `Flight::start`).
fn start(idx: u32) {
    #for i in 0..NV
    {
        let l = init[idx * P.init_stride + i / 2u];
        F.y.v[i] = vec4<real>(0.0, 0.0, select(l.xy, l.zw, (i & 1u) == 1u));
    }
    #endfor
    F.y.c = vec2<real>(0.0);
    F.t_base = 0.0;
    F.since = 0u;
    F.alive = (1u << NV) - 1u;
    F.status = STATUS_RUNNING;
    F.steps = 0u;
    F.first_seen = 0u;
    clear_result();
    let ev = eval(F.y, F.alive);
    F.k = ev.d;
    if (ev.fault != NO_FAULT) {
        finish(F.y, 0.0, ev.fault);
        return;
    }
    #for i in 0..NV
    {
        #for j in i+1..NV
        {
            let d = P.offs[MAXV * i + j].xy + pos(F.y, i) - pos(F.y, j);
            R.min_sep = min(R.min_sep, sqrt(dot(d, d)));
        }
        #endfor
    }
    #endfor
}

// The flight where the last pass left it; false when it has ended.
fn resume(idx: u32) -> bool {
    let st = states[idx];
    if (st.status != STATUS_RUNNING) {
        return false;
    }
    R = results[idx];
    #for i in 0..NV
    {
        F.y.v[i] = vec4<real>(st.y[4u * i], st.y[4u * i + 1u], st.y[4u * i + 2u], st.y[4u * i + 3u]);
    }
    #endfor
    F.y.c = vec2<real>(st.y[C1V], st.y[C2V]);
    F.t_base = st.t;
    F.since = st.since;
    F.alive = st.alive;
    F.steps = st.steps;
    F.first_seen = st.first_seen;
    F.status = STATUS_RUNNING;
    let ev = eval(F.y, F.alive);
    F.k = ev.d;
    if (ev.fault != NO_FAULT) {
        finish(F.y, F.t_base + real(F.since) * P.dt, ev.fault);
    }
    return true;
}

fn store(idx: u32) {
    var st: CandState;
    #for i in 0..NV
    {
        st.y[4u * i] = F.y.v[i].x;
        st.y[4u * i + 1u] = F.y.v[i].y;
        st.y[4u * i + 2u] = F.y.v[i].z;
        st.y[4u * i + 3u] = F.y.v[i].w;
    }
    #endfor
    st.y[C1V] = F.y.c.x;
    st.y[C2V] = F.y.c.y;
    st.t = F.t_base;
    st.since = F.since;
    st.alive = F.alive;
    st.steps = F.steps;
    st.first_seen = F.first_seen;
    st.status = F.status;
    R.steps = F.steps;
    states[idx] = st;
    results[idx] = R;
}

// Workgroup size, set by the host (GpuContext::workgroup).
override WG: u32 = 64u;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    if (gid.x >= chunk.count) {
        return;
    }
    let idx = chunk.base + gid.x;
    if (P.first_pass != 0u) {
        start(idx);
    } else if (!resume(idx)) {
        return;
    }
    var iters = 0u;
    // Plain steps, kept apart from the event code: on SIMD drivers (llvmpipe) a branch in
    // the step loop costs its whole body whenever one lane takes it, and the event code
    // (Newton, bisection, roots: a dozen RK4 sub-steps) dwarfs a step. A lane whose step
    // holds an event leaves the loop; the event step below handles it once per pass. The
    // step is taken first and tested once: one exit per iteration, so the body runs under
    // one mask. A hopeless flight (shared/prune.wgsl) leaves too; the event step ends it.
    var min_d2 = REAL_MAX;
    loop {
        let t = F.t_base + real(F.since) * P.dt;
        let rk = rk4(F.y, F.k, P.dt, F.alive);
        let ev = eval(rk.y, F.alive);
        let fits = F.status == STATUS_RUNNING && iters < P.budget && !(P.t_max - t < P.dt);
        if (!fits || rk.fault != NO_FAULT || ev.fault != NO_FAULT || has_event(F.y, F.k, rk.y, ev.d, F.alive)
            || hopeless(F.y, F.alive)) {
            break;
        }
        min_d2 = accept(rk.y, ev.d, min_d2);
        iters = iters + 1u;
    }
    R.min_sep = min(R.min_sep, sqrt(min_d2));
    if (F.status == STATUS_RUNNING && iters < P.budget) {
        event_step();
    }
    store(idx);
    if (F.status == STATUS_RUNNING) {
        atomicAdd(&running, 1u);
    }
}
