// Population kernel: one candidate per invocation, the costate form with RK4, arrival events
// located inside the step and the step split there, collisions, the terrain edge and t_max
// (PROBLEM.md §7). Mirrors `extremal::integrate` (src/extremal.rs) and its CPU twin
// `cpu::integrate_chunk`. Work is resumable: each pass runs at most `P.budget` loop
// iterations per candidate and keeps the rest of the flight in `states`, so no dispatch runs
// long enough to trip a driver watchdog.

#import shared/types

@group(0) @binding(0) var<uniform> problem: Problem;
// The problem, copied from the uniform buffer once at the top of `main`. llvmpipe reads a
// uniform with one scalar load only outside all control flow; inside a loop or branch
// every read becomes a bounds-checked 8-lane gather (the step loop had ~140 of them).
var<private> P: Problem;
@group(0) @binding(1) var terrain_tex: texture_storage_2d<rgba32float, read>;
@group(0) @binding(2) var<storage, read> init: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> states: array<CandState>;
@group(0) @binding(4) var<storage, read_write> results: array<CandResult>;
@group(0) @binding(5) var<storage, read_write> running: atomic<u32>;
@group(1) @binding(0) var<uniform> chunk: Chunk;

#import shared/terrain
#import shared/dynamics
#import shared/events

var<private> R: CandResult;

struct Rk {
    y: St,
    fault: u32,
}

// The first of two faults (NO_FAULT when neither).
fn first_fault(a: u32, b: u32) -> u32 {
    return select(a, b, a == NO_FAULT);
}

// One classical RK4 step from (y, k1 = f(y)). A fault in a stage is the step's fault (the
// first one wins); the stages after it run on and their values are meaningless. No early
// return: on SIMD drivers a return inside the step loop masks everything after it.
fn rk4(y: St, k1: St, h: f32, alive: u32) -> Rk {
    var r: Rk;
    let half = 0.5 * h;
    var ev = eval(axpy(y, half, k1), alive);
    var fault = ev.fault;
    var acc = axpy(k1, 2.0, ev.d);
    ev = eval(axpy(y, half, ev.d), alive);
    fault = first_fault(fault, ev.fault);
    acc = axpy(acc, 2.0, ev.d);
    ev = eval(axpy(y, h, ev.d), alive);
    fault = first_fault(fault, ev.fault);
    r.y = axpy(y, h / 6.0, axpy(acc, 1.0, ev.d));
    r.fault = fault;
    return r;
}

fn pos(y: St, i: u32) -> vec2<f32> {
    return y.v[i].xy;
}

fn vel(k: St, i: u32) -> vec2<f32> {
    return k.v[i].xy;
}

// Vehicle `who`'s (x, y) slot of a state, `who` known only at run time. Selected among
// constant indices: one dynamic index into a variable makes llvmpipe keep the whole
// variable in scratch memory, read and written lane by lane (gathers) in every step.
fn xy_of(y: St, who: u32) -> vec2<f32> {
    var r = y.v[0].xy;
    #for i in 1..NV
    {
        if (who == i) {
            r = y.v[i].xy;
        }
    }
    #endfor
    return r;
}

// Vehicle `who`'s target relative to its start (as `xy_of`).
fn target_of(who: u32) -> vec2<f32> {
    var r = P.veh[0].xy;
    #for i in 1..NV
    {
        if (who == i) {
            r = P.veh[i].xy;
        }
    }
    #endfor
    return r;
}

fn finish(y: St, t: f32, alive: u32, status: u32) {
    R.status = status;
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            R.arrival[i] = t;
            let r = pos(y, i) - P.veh[i].xy;
            R.miss[i] = sqrt(dot(r, r));
            set_final(i, pos(y, i));
        }
    }
    #endfor
    R.c1 = y.c.x;
    R.c2 = y.c.y;
}

fn set_final(i: u32, p: vec2<f32>) {
    // Relative to the start; the host adds the start in f64.
    if (i < 2u) {
        R.final_xy[0][2u * i] = p.x;
        R.final_xy[0][2u * i + 1u] = p.y;
    } else {
        R.final_xy[1][2u * (i - 2u)] = p.x;
        R.final_xy[1][2u * (i - 2u) + 1u] = p.y;
    }
}

fn speed_of(k: St, i: u32) -> f32 {
    return length(k.v[i].xy);
}

// Whether the step (y, k0) → (y1, k1) holds something the plain step does not handle: an
// arrival, a capture, a closest approach of a pair inside the step, or a collision.
// Mirrors `Flight::has_event` (src/extremal.rs).
fn has_event(y: St, k0: St, y1: St, k1: St, alive: u32) -> bool {
    var ev = false;
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            let tg = P.veh[i].xy;
            let r0 = pos(y, i) - tg;
            let r1 = pos(y1, i) - tg;
            let g0 = dot(r0, vel(k0, i));
            let g1 = dot(r1, vel(k1, i));
            ev = ev || (g0 < 0.0 && g1 >= 0.0) || (P.rc2 > 0.0 && dot(r1, r1) <= P.rc2);
            #for j in i+1..NV
            {
                if (is_active(alive, j)) {
                    let off = P.offs[4u * i + j].xy;
                    let d0 = off + pos(y, i) - pos(y, j);
                    let d1 = off + pos(y1, i) - pos(y1, j);
                    let w0 = vel(k0, i) - vel(k0, j);
                    let w1 = vel(k1, i) - vel(k1, j);
                    ev = ev || (dot(d0, w0) < 0.0 && dot(d1, w1) > 0.0) || dot(d1, d1) < P.rcol2;
                }
            }
            #endfor
        }
    }
    #endfor
    return ev;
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
    var st: CandState;
    var y: St;
    if (P.first_pass != 0u) {
        #for i in 0..NV
        {
            let l = init[idx * P.init_stride + i / 2u];
            y.v[i] = vec4<f32>(0.0, 0.0, select(l.xy, l.zw, (i & 1u) == 1u));
        }
        #endfor
        st.t = 0.0;
        st.alive = (1u << NV) - 1u;
        st.status = STATUS_RUNNING;
        st.steps = 0u;
        st.first_seen = 0u;
        st.pad = 0u;
        R.status = STATUS_RUNNING;
        R.steps = 0u;
        R.arrived = 0u;
        R.min_sep = 3.4028235e38;
        R.c1 = 0.0;
        R.c2 = 0.0;
        R.h_after = 0.0;
        R.pad = 0.0;
        R.arrival = vec4<f32>(0.0);
        R.miss = vec4<f32>(0.0);
        R.final_xy[0] = vec4<f32>(0.0);
        R.final_xy[1] = vec4<f32>(0.0);
        R.path = vec4<f32>(0.0);
    } else {
        st = states[idx];
        if (st.status != STATUS_RUNNING) {
            return;
        }
        R = results[idx];
        #for i in 0..NV
        {
            y.v[i] = vec4<f32>(st.y[4u * i], st.y[4u * i + 1u], st.y[4u * i + 2u], st.y[4u * i + 3u]);
        }
        #endfor
        y.c = vec2<f32>(st.y[C1], st.y[C2]);
    }
    // Time as (time of the last event) + (steps since) × dt: one rounding, not thousands.
    var t_base = st.t;
    var since = st.pad;
    var alive = st.alive;
    var steps = st.steps;
    var first_seen = st.first_seen;
    var status = STATUS_RUNNING;

    var D: St;
    var LAG = 0.0;
    var RK_OUT: St;
    var f = NO_FAULT;
    {
        let ev = eval(y, alive);
        f = ev.fault;
        D = ev.d;
        LAG = ev.lag;
    }
    if (f != NO_FAULT) {
        finish(y, t_base + f32(since) * P.dt, alive, f);
        status = f;
    }
    var e0 = D;
    if (P.first_pass != 0u && status == STATUS_RUNNING) {
        #for i in 0..NV
        {
            #for j in i+1..NV
            {
                let d = P.offs[4u * i + j].xy + pos(y, i) - pos(y, j);
                R.min_sep = min(R.min_sep, sqrt(dot(d, d)));
            }
            #endfor
        }
        #endfor
    }
    let rcol2 = P.rcol2;
    var iters = 0u;
    // Plain steps, kept apart from the event code: on SIMD drivers (llvmpipe) a branch in
    // the step loop costs its whole body whenever one lane takes it, and the event code
    // (Newton, bisection, roots: a dozen RK4 sub-steps) dwarfs a step. A lane whose step
    // holds an event leaves the loop; the general step below handles it once per pass.
    // The step is taken first and tested once: one exit per iteration, so the body runs
    // under one mask (each early exit masked all the code after it, lane by lane). The
    // updates are selects, not branches, for the same reason. The least squared separation
    // takes its root once after the loop (the root is monotone, so the minimum is the same):
    // one square root fewer per pair and step. (Carrying the end speed into the next step,
    // as the CPU lanes do, cost more in the LTP loop's register spills than the root saved.)
    var min_d2 = 3.4028235e38;
    loop {
        let t = t_base + f32(since) * P.dt;
        let rk = rk4(y, e0, P.dt, alive);
        let ev = eval(rk.y, alive);
        let fits = status == STATUS_RUNNING && iters < P.budget && !(P.t_max - t < P.dt);
        if (!fits || rk.fault != NO_FAULT || ev.fault != NO_FAULT || has_event(y, e0, rk.y, ev.d, alive)) {
            break;
        }
        #for i in 0..NV
        {
            R.path[i] = select(R.path[i], R.path[i] + 0.5 * P.dt * (speed_of(e0, i) + speed_of(ev.d, i)), is_active(alive, i));
            #for j in i+1..NV
            {
                let d1 = P.offs[4u * i + j].xy + pos(rk.y, i) - pos(rk.y, j);
                min_d2 = select(min_d2, min(min_d2, dot(d1, d1)), is_active(alive, i) && is_active(alive, j));
            }
            #endfor
        }
        #endfor
        y = rk.y;
        e0 = ev.d;
        since = since + 1u;
        steps = steps + 1u;
        iters = iters + 1u;
    }
    R.min_sep = min(R.min_sep, sqrt(min_d2));
    // The general step: events located and split, faults, t_max (once per pass).
    loop {
        if (status != STATUS_RUNNING || iters >= P.budget) {
            break;
        }
        iters = iters + 1u;
        let t = t_base + f32(since) * P.dt;
        let remaining = P.t_max - t;
        if (remaining <= P.dt * 1e-6) {
            finish(y, min(t, P.t_max), alive, STATUS_TIMEOUT);
            status = STATUS_TIMEOUT;
            break;
        }
        let h = min(P.dt, remaining);
        {
            let rk = rk4(y, e0, h, alive);
            f = rk.fault;
            RK_OUT = rk.y;
        }
        if (f == NO_FAULT) {
            {
                let ev = eval(RK_OUT, alive);
                f = ev.fault;
                D = ev.d;
                LAG = ev.lag;
            }
        }
        if (f != NO_FAULT) {
            if (f == STATUS_LEFT_TERRAIN) {
                // Locate the exit inside the step (bisection on the sub-step length).
                var lo = 0.0;
                var hi = 1.0;
                var ylo = y;
                for (var it = 0; it < 30; it = it + 1) {
                    let mid = 0.5 * (lo + hi);
                    if (mid <= lo || mid >= hi) {
                        break;
                    }
                    var inside = NO_FAULT;
                    {
                        let rk = rk4(y, e0, h * mid, alive);
                        inside = rk.fault;
                        RK_OUT = rk.y;
                    }
                    if (inside == NO_FAULT) {
                        {
                            let ev = eval(RK_OUT, alive);
                            inside = ev.fault;
                            D = ev.d;
                            LAG = ev.lag;
                        }
                    }
                    if (inside == NO_FAULT) {
                        lo = mid;
                        ylo = RK_OUT;
                    } else {
                        hi = mid;
                    }
                }
                finish(ylo, t + h * lo, alive, f);
            } else {
                finish(y, t, alive, f);
            }
            status = f;
            break;
        }
        let y1 = RK_OUT;
        var e1 = D;

        // Arrivals: the earliest event fraction in (0, 1].
        var tau_ev = 2.0;
        var who = 99u;
        #for i in 0..NV
        {
            if (is_active(alive, i)) {
                let tg = P.veh[i].xy;
                let r0 = pos(y, i) - tg;
                let r1 = pos(y1, i) - tg;
                let v0 = vel(e0, i);
                let v1 = vel(e1, i);
                var found = false;
                var tau = 0.0;
                if (P.rc2 > 0.0 && dot(r0, r0) > P.rc2 && dot(r1, r1) <= P.rc2) {
                    tau = bracket_root(1u, P.rc2, r0, v0, r1, v1, h, P.rc2 - dot(r0, r0), 1.0, P.rc2 - dot(r1, r1));
                    found = true;
                }
                let g0 = dot(r0, v0);
                let g1 = dot(r1, v1);
                if (!found && g0 < 0.0 && g1 >= 0.0) {
                    tau = bracket_root(0u, 0.0, r0, v0, r1, v1, h, g0, 1.0, g1);
                    found = true;
                }
                if (found && tau < tau_ev) {
                    tau_ev = tau;
                    who = i;
                }
            }
        }
        #endfor
        // Refine the arrival time first, so that the separation below is taken up to it.
        var ye = y;
        if (who != 99u) {
            // Split the step at the arrival; Newton steps on the event function of the
            // RK4 sub-step state refine the Hermite estimate (as on the CPU).
            let tg = target_of(who);
            let r0 = xy_of(y, who) - tg;
            let r1 = xy_of(y1, who) - tg;
            let v0 = xy_of(e0, who);
            let v1 = xy_of(e1, who);
            let capture = P.rc2 > 0.0 && dot(r1, r1) <= P.rc2;
            let kind = select(0u, 1u, capture);
            var ok = false;
            var fault = NO_FAULT;
            for (var it = 0; it < 3; it = it + 1) {
                {
                    let rk = rk4(y, e0, h * tau_ev, alive);
                    fault = rk.fault;
                    RK_OUT = rk.y;
                }
                if (fault == NO_FAULT) {
                    ye = RK_OUT;
                    {
                        let ev = eval(ye, alive);
                        fault = ev.fault;
                        D = ev.d;
                        LAG = ev.lag;
                    }
                }
                if (fault != NO_FAULT) {
                    break;
                }
                let re = xy_of(ye, who) - tg;
                let ve = xy_of(D, who);
                // The event functions of event_fn: rising through zero at the event.
                var g = dot(re, ve);
                if (capture) {
                    g = P.rc2 - dot(re, re);
                }
                let ds = 1e-3;
                var sl = (event_fn(kind, P.rc2, r0, v0, r1, v1, h, tau_ev + ds) - event_fn(kind, P.rc2, r0, v0, r1, v1, h, tau_ev - ds)) / (ds + ds);
                if (!(sl > 0.0)) {
                    ok = true;
                    break;
                }
                let next = clamp(tau_ev - g / sl, 0.0, 1.0);
                let done = abs(next - tau_ev) <= 1.1920929e-7 * 4.0;
                tau_ev = next;
                if (done) {
                    ok = true;
                    break;
                }
            }
            if (fault != NO_FAULT) {
                finish(y, t, alive, fault);
                status = fault;
                break;
            }
            if (!ok) {
                let rk = rk4(y, e0, h * tau_ev, alive);
                RK_OUT = rk.y;
                if (rk.fault != NO_FAULT) {
                    finish(y, t, alive, STATUS_SINGULAR);
                    status = STATUS_SINGULAR;
                    break;
                }
                ye = RK_OUT;
            }
        }
        let lim = select(1.0, tau_ev, who != 99u);

        // Separation over [0, lim] of the step, from the Hermite interpolant of each pair.
        var tau_col = 2.0;
        #for i in 0..NV
        {
            if (is_active(alive, i)) {
                #for j in i+1..NV
                {
                    if (is_active(alive, j)) {
                        let off = P.offs[4u * i + j].xy;
                        let d0 = off + pos(y, i) - pos(y, j);
                        let d1 = off + pos(y1, i) - pos(y1, j);
                        let w0 = vel(e0, i) - vel(e0, j);
                        let w1 = vel(e1, i) - vel(e1, j);
                        var dl = d1;
                        var wl = w1;
                        if (lim < 1.0) {
                            let q = hermite(d0, w0, d1, w1, h, lim);
                            dl = q.p;
                            wl = q.v;
                        }
                        var dmin2 = dot(dl, dl);
                        var at = lim;
                        let g0 = dot(d0, w0);
                        let gl = dot(dl, wl);
                        if (g0 < 0.0 && gl > 0.0) {
                            let tm = bracket_root(0u, 0.0, d0, w0, d1, w1, h, g0, lim, gl);
                            let q = hermite(d0, w0, d1, w1, h, tm);
                            if (dot(q.p, q.p) < dmin2) {
                                dmin2 = dot(q.p, q.p);
                                at = tm;
                            }
                        }
                        R.min_sep = min(R.min_sep, sqrt(dmin2));
                        if (dmin2 < rcol2) {
                            let d02 = dot(d0, d0);
                            var tc = 0.0;
                            if (d02 > rcol2) {
                                tc = bracket_root(1u, rcol2, d0, w0, d1, w1, h, rcol2 - d02, at, rcol2 - dmin2);
                            }
                            tau_col = min(tau_col, tc);
                        }
                    }
                }
                #endfor
            }
        }
        #endfor

        if (tau_col <= 1.0) {
            var yc = y;
            if (tau_col > 0.0) {
                let rk = rk4(y, e0, h * tau_col, alive);
                RK_OUT = rk.y;
                if (rk.fault == NO_FAULT) {
                    yc = RK_OUT;
                }
            }
            finish(yc, t + h * tau_col, alive, STATUS_COLLIDED);
            status = STATUS_COLLIDED;
            break;
        }

        if (who != 99u) {
            let he = h * tau_ev;
            let te = t + he;
            {
                let ev = eval(ye, alive);
                f = ev.fault;
                D = ev.d;
                LAG = ev.lag;
            }
            let ke = D;
            #for i in 0..NV
            {
                if (is_active(alive, i)) {
                    var b = speed_of(e0, i);
                    if (f == NO_FAULT) {
                        b = speed_of(ke, i);
                    }
                    R.path[i] = R.path[i] + 0.5 * he * (speed_of(e0, i) + b);
                }
            }
            #endfor
            #for i in 0..NV
            {
                if (who == i) {
                    let r = pos(ye, i) - P.veh[i].xy;
                    R.arrival[i] = te;
                    R.miss[i] = sqrt(dot(r, r));
                    set_final(i, pos(ye, i));
                }
            }
            #endfor
            R.arrived = R.arrived | (1u << who);
            alive = alive & ~(1u << who);
            steps = steps + 1u;
            y = ye;
            t_base = te;
            since = 0u;
            if (alive == 0u) {
                finish(y, te, alive, STATUS_OK);
                status = STATUS_OK;
                break;
            }
            {
                let ev = eval(y, alive);
                f = ev.fault;
                D = ev.d;
                LAG = ev.lag;
            }
            if (f != NO_FAULT) {
                finish(y, te, alive, f);
                status = f;
                break;
            }
            e0 = D;
            if (first_seen == 0u) {
                first_seen = 1u;
                R.h_after = hamiltonian(y, alive, Ev(D, LAG, NO_FAULT));
                R.pad = 1.0;
            }
            break;
        }

        #for i in 0..NV
        {
            if (is_active(alive, i)) {
                R.path[i] = R.path[i] + 0.5 * h * (speed_of(e0, i) + speed_of(e1, i));
            }
        }
        #endfor
        y = y1;
        e0 = e1;
        since = since + 1u;
        steps = steps + 1u;
    
        break;
    }
    #for i in 0..NV
    {
        st.y[4u * i] = y.v[i].x;
        st.y[4u * i + 1u] = y.v[i].y;
        st.y[4u * i + 2u] = y.v[i].z;
        st.y[4u * i + 3u] = y.v[i].w;
    }
    #endfor
    st.y[C1] = y.c.x;
    st.y[C2] = y.c.y;
    st.t = t_base;
    st.pad = since;
    st.alive = alive;
    st.steps = steps;
    st.first_seen = first_seen;
    st.status = status;
    R.steps = steps;
    states[idx] = st;
    results[idx] = R;
    if (status == STATUS_RUNNING) {
        atomicAdd(&running, 1u);
    }
}
