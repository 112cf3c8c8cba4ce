// Costate-form right-hand side for N vehicles, both models (PROBLEM.md §2–§4).
// Mirrors `rhs` in src/kernel/dynamics.rs (the paper's 7-ODE form is CPU-only).
//
// NV is made a constant and every `#for` over vehicles unrolled by the preprocessor
// (src/backend/gpu/preprocess.rs): llvmpipe caps the iterations of the loops nested in a
// shader's outer loop at 65535 per invocation, and unrolled loops do not count. The model
// LTP and whether the terrain is sampled are pipeline-overridable constants.

override LTP: bool = false;
// Whether the terrain enters the right-hand side (`Dynamics::needs_slope`). An override, not
// the uniform's flag: llvmpipe executes both sides of a branch on a uniform value, so with
// the flag case 1's flat ground still paid a texture fetch per vehicle and stage (a third of
// its time, from a profile of the JIT code).
override TERRAIN: bool = true;

fn terrain_rhs(i: u32, rx: real, ry: real) -> TerrainSample {
    let u = P.veh[i].z + rx * P.inv_dx;
    let v = P.veh[i].w + ry * P.inv_dy;
    if (TERRAIN) {
        return terrain_sample(u, v, LTP);
    }
    var s: TerrainSample;
    s.ok = u >= 0.0 && u <= P.umax && v >= 0.0 && v <= P.vmax;
    s.h = P.h_flat;
    return s;
}

// (a1², 1/a1, 1/a2), shared by the basis and its gradients (mirrors `ltp_roots`,
// src/terrain/bspline.rs).
fn ltp_roots(p: real, q: real) -> vec3<real> {
    let a1s = 1.0 + p * p;
    let a2s = a1s + q * q;
    return vec3<real>(a1s, 1.0 / sqrt(a1s), 1.0 / sqrt(a2s));
}

// ∇a and ∇b (PROBLEM.md §4), as (∇a, ∇b) in .xy and .zw (mirrors `ltp_basis_gradients`).
fn ltp_basis_gradients(lx: real, ly: real, ts: TerrainSample, roots: vec3<real>) -> vec4<real> {
    let p = ts.hx;
    let q = ts.hy;
    let a1s = roots.x;
    let r1 = roots.y;
    let r2 = roots.z;
    let a2s = a1s + q * q;
    let r12 = r1 * r2;
    let r13 = r1 * r1 * r1;
    let r23 = r2 * r2 * r2;
    let ap = -lx * p * r13;
    let bp = -lx * (q * r12 - p * p * q * (a1s + a2s) * (r13 * r23)) + ly * p * (q * q) * (r1 * r23);
    let bq = -(a1s * r1) * (lx * p + ly * q) * r23;
    return vec4<real>(ap * ts.hxx, ap * ts.hxy, bp * ts.hxx + bq * ts.hxy, bp * ts.hxy + bq * ts.hyy);
}

fn eval(y: St, alive: u32) -> Ev {
    var r: Ev;
    var d: St;
    var mask: real = 0.0;
    // Faults are recorded, not returned from inside the loop, so that the loop stays simple
    // enough for the driver to unroll; the first fault in vehicle order wins (as on the CPU).
    var fault = NO_FAULT;
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            let rx = y.v[i].x;
            let ry = y.v[i].y;
            let lx = y.v[i].z;
            let ly = y.v[i].w;
            let ts = terrain_rhs(i, rx, ry);
            if (!ts.ok && fault == NO_FAULT) {
                fault = STATUS_LEFT_TERRAIN;
            }
            mask = mask + (ts.h - P.h_ref) * P.inv_h_scale;
            let p = ts.hx;
            let q = ts.hy;
            var e1 = vec2<real>(1.0, 0.0);
            var e2 = vec2<real>(0.0, 1.0);
            var roots = vec3<real>(1.0);
            if (LTP) {
                roots = ltp_roots(p, q);
                e1 = vec2<real>(roots.y, 0.0);
                e2 = vec2<real>(-p * q * (roots.y * roots.z), roots.x * (roots.y * roots.z));
            }
            // The simplified model's basis is the identity: λ itself, not its products by 1
            // and 0 (as the CPU kernel, whose compiler keeps x·0 for IEEE zeros).
            var a = lx;
            var b = ly;
            if (LTP) {
                a = lx * e1.x + ly * e1.y;
                b = lx * e2.x + ly * e2.y;
            }
            let m2 = a * a + b * b;
            // `m2 > 0` is false for NaN too; the upper bound catches infinity.
            if ((!(m2 > 0.0) || !(m2 < 3.0e38)) && fault == NO_FAULT) {
                fault = STATUS_SINGULAR;
            }
            let inv_m = 1.0 / sqrt(m2);
            let c = -a * inv_m;
            let s = -b * inv_m;
            let v = P.speed[i / 4u][i % 4u];
            var dl = vec2<real>(-P.k * p * P.inv_h_scale, -P.k * q * P.inv_h_scale);
            if (LTP) {
                let g = ltp_basis_gradients(lx, ly, ts, roots);
                dl = dl - v * vec2<real>(c * g.x + s * g.z, c * g.y + s * g.w);
            }
            var vx = c;
            var vy = s;
            if (LTP) {
                vx = c * e1.x + s * e2.x;
                vy = c * e1.y + s * e2.y;
            }
            d.v[i] = vec4<real>(v * vx, v * vy, dl.x, dl.y);
        }
    }
    #endfor
    // Collision terms W/dij and their costate rates 2W (pi − pj)/dij².
    let two_w = 2.0 * P.w;
    var sum: real = 0.0;
    #for i in 0..NV
    {
        #for j in i+1..NV
        {
            if (is_active(alive, i) && is_active(alive, j)) {
                let dx = P.offs[MAXV * i + j].x + (y.v[i].x - y.v[j].x);
                let dy = P.offs[MAXV * i + j].y + (y.v[i].y - y.v[j].y);
                let dd = dx * dx + dy * dy;
                let inv = 1.0 / dd;
                sum = sum + inv;
                let f = two_w * inv * inv;
                d.v[i] = d.v[i] + vec4<real>(0.0, 0.0, f * dx, f * dy);
                d.v[j] = d.v[j] - vec4<real>(0.0, 0.0, f * dx, f * dy);
            }
        }
        #endfor
    }
    #endfor
    // On a fault the values are meaningless and the callers ignore them (no early return:
    // it would mask the rest of the function on SIMD drivers).
    let coll = P.w * sum;
    let time_and_mask = (1.0 - P.k) + P.k * mask;
    d.c = vec2<real>(time_and_mask, coll);
    r.d = d;
    r.lag = time_and_mask + coll;
    r.fault = fault;
    return r;
}

// H = L + Σ λi·vi, from eval at y.
fn hamiltonian(y: St, alive: u32, ev: Ev) -> real {
    var h = ev.lag;
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            h = h + dot(y.v[i].zw, ev.d.v[i].xy);
        }
    }
    #endfor
    return h;
}
