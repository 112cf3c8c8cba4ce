// Test kernel: each stage of the integrator on given inputs, one record per invocation, so
// that tests/gpu_stages.rs compares every stage with its CPU twin (src/kernel/*). Input and
// output are flat arrays of 32-bit words (f32 as bits); the record layouts are those of
// src/backend/gpu/stages.rs.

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

@group(0) @binding(2) var<storage, read> input: array<u32>;
@group(0) @binding(3) var<storage, read_write> output: array<u32>;

override WG: u32 = 64u;

fn inf(k: u32) -> f32 {
    return bitcast<f32>(input[k]);
}

fn outf(k: u32, v: f32) {
    output[k] = bitcast<u32>(v);
}

fn read_st(base: u32) -> St {
    var y: St;
    #for i in 0..NV
    {
        y.v[i] = vec4<f32>(inf(base + 4u * i), inf(base + 4u * i + 1u), inf(base + 4u * i + 2u), inf(base + 4u * i + 3u));
    }
    #endfor
    y.c = vec2<f32>(inf(base + C1), inf(base + C2));
    return y;
}

fn write_st(base: u32, y: St) {
    for (var j = 0u; j < NS; j = j + 1u) {
        outf(base + j, 0.0);
    }
    #for i in 0..NV
    {
        outf(base + 4u * i, y.v[i].x);
        outf(base + 4u * i + 1u, y.v[i].y);
        outf(base + 4u * i + 2u, y.v[i].z);
        outf(base + 4u * i + 3u, y.v[i].w);
    }
    #endfor
    outf(base + C1, y.c.x);
    outf(base + C2, y.c.y);
}

// Whether invocation `gid` has a record of `stride` output words.
fn has_record(gid: u32, stride: u32) -> bool {
    return gid < arrayLength(&output) / stride;
}

// In: state (NS) and alive. Out: d (NS), fault, lag.
@compute @workgroup_size(WG)
fn test_rhs(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    if (!has_record(gid.x, NS + 2u)) {
        return;
    }
    let i0 = gid.x * (NS + 1u);
    let o0 = gid.x * (NS + 2u);
    let ev = eval(read_st(i0), input[i0 + NS]);
    write_st(o0, ev.d);
    output[o0 + NS] = ev.fault;
    outf(o0 + NS + 1u, ev.lag);
}

// In: u, v, hess. Out: h, hx, hy, hxx, hxy, hyy, ok.
@compute @workgroup_size(WG)
fn test_terrain(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    if (!has_record(gid.x, 7u)) {
        return;
    }
    let i0 = gid.x * 3u;
    let o0 = gid.x * 7u;
    let s = terrain_sample(inf(i0), inf(i0 + 1u), input[i0 + 2u] != 0u);
    outf(o0, s.h);
    outf(o0 + 1u, s.hx);
    outf(o0 + 2u, s.hy);
    outf(o0 + 3u, s.hxx);
    outf(o0 + 4u, s.hxy);
    outf(o0 + 5u, s.hyy);
    output[o0 + 6u] = select(0u, 1u, s.ok);
}

// In: p0, v0, p1, v1, h, tau. Out: p, v.
@compute @workgroup_size(WG)
fn test_hermite(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    if (!has_record(gid.x, 4u)) {
        return;
    }
    let i0 = gid.x * 10u;
    let o0 = gid.x * 4u;
    let q = hermite(vec2<f32>(inf(i0), inf(i0 + 1u)), vec2<f32>(inf(i0 + 2u), inf(i0 + 3u)), vec2<f32>(inf(i0 + 4u), inf(i0 + 5u)), vec2<f32>(inf(i0 + 6u), inf(i0 + 7u)), inf(i0 + 8u), inf(i0 + 9u));
    outf(o0, q.p.x);
    outf(o0 + 1u, q.p.y);
    outf(o0 + 2u, q.v.x);
    outf(o0 + 3u, q.v.y);
}

// In: kind, c, p0, v0, p1, v1, h, f0, hi, fhi. Out: the root.
@compute @workgroup_size(WG)
fn test_bracket(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    if (!has_record(gid.x, 1u)) {
        return;
    }
    let i0 = gid.x * 14u;
    let r = bracket_root(input[i0], inf(i0 + 1u), vec2<f32>(inf(i0 + 2u), inf(i0 + 3u)), vec2<f32>(inf(i0 + 4u), inf(i0 + 5u)), vec2<f32>(inf(i0 + 6u), inf(i0 + 7u)), vec2<f32>(inf(i0 + 8u), inf(i0 + 9u)), inf(i0 + 10u), inf(i0 + 11u), inf(i0 + 12u), inf(i0 + 13u));
    outf(gid.x, r);
}

// In: y (NS), k (NS), t_base, since, alive, steps, first_seen. Out: the flight after one
// event step — y (NS), k (NS), t_base, since, alive, steps, first_seen, status — then the
// result's status, arrived, min_sep, c1, c2, h_after, h_set, arrival (MAXV), miss (MAXV),
// path (MAXV).
@compute @workgroup_size(WG)
fn test_event_step(@builtin(global_invocation_id) gid: vec3<u32>) {
    P = problem;
    let out_stride = 2u * NS + 13u + 3u * MAXV;
    if (!has_record(gid.x, out_stride)) {
        return;
    }
    let i0 = gid.x * (2u * NS + 5u);
    let o0 = gid.x * out_stride;
    F.y = read_st(i0);
    F.k = read_st(i0 + NS);
    F.t_base = inf(i0 + 2u * NS);
    F.since = input[i0 + 2u * NS + 1u];
    F.alive = input[i0 + 2u * NS + 2u];
    F.steps = input[i0 + 2u * NS + 3u];
    F.first_seen = input[i0 + 2u * NS + 4u];
    F.status = STATUS_RUNNING;
    clear_result();
    event_step();
    write_st(o0, F.y);
    write_st(o0 + NS, F.k);
    let b = o0 + 2u * NS;
    outf(b, F.t_base);
    output[b + 1u] = F.since;
    output[b + 2u] = F.alive;
    output[b + 3u] = F.steps;
    output[b + 4u] = F.first_seen;
    output[b + 5u] = F.status;
    output[b + 6u] = R.status;
    output[b + 7u] = R.arrived;
    outf(b + 8u, R.min_sep);
    outf(b + 9u, R.c1);
    outf(b + 10u, R.c2);
    outf(b + 11u, R.h_after);
    outf(b + 12u, R.h_set);
    for (var i = 0u; i < MAXV; i = i + 1u) {
        var a = 0.0;
        var m = 0.0;
        var p = 0.0;
        if (i < NV) {
            a = R.arrival[i];
            m = R.miss[i];
            p = R.path[i];
        }
        outf(b + 13u + i, a);
        outf(b + 13u + MAXV + i, m);
        outf(b + 13u + 2u * MAXV + i, p);
    }
}
