// Event location inside a step: cubic Hermite interpolation and a bracketed root.
// Mirrors `hermite`, `bracket_root`, `range_rate` and `inside_circle` (src/kernel/events.rs).

struct Herm {
    p: vec2<real>,
    v: vec2<real>,
}

fn hermite(p0: vec2<real>, v0: vec2<real>, p1: vec2<real>, v1: vec2<real>, h: real, tau: real) -> Herm {
    // In p1 − p0: h00 p0 + h01 p1 would cancel catastrophically in f32 (see events.rs).
    let t2 = tau * tau;
    let t3 = t2 * tau;
    let h10 = t3 - 2.0 * t2 + tau;
    let h01 = 3.0 * t2 - 2.0 * t3;
    let h11 = t3 - t2;
    let d10 = 3.0 * t2 - 4.0 * tau + 1.0;
    let d01 = 6.0 * (tau - t2);
    let d11 = 3.0 * t2 - 2.0 * tau;
    let dp = p1 - p0;
    var r: Herm;
    r.p = p0 + h01 * dp + h * (h10 * v0 + h11 * v1);
    r.v = d01 * dp / h + d10 * v0 + d11 * v1;
    return r;
}

// Event functions on the interpolant: kind 0 is the range rate p·p' (closest approach),
// kind 1 is c − |p|² (entering a circle of radius² c).
const RANGE_RATE: u32 = 0u;
const INSIDE_CIRCLE: u32 = 1u;

fn event_fn(kind: u32, c: real, p0: vec2<real>, v0: vec2<real>, p1: vec2<real>, v1: vec2<real>, h: real, s: real) -> real {
    let q = hermite(p0, v0, p1, v1, h, s);
    if (kind == RANGE_RATE) {
        return dot(q.p, q.v);
    }
    return c - dot(q.p, q.p);
}

// A root on [0, hi] with f(0) = f0 < 0 ≤ f(hi) = fhi (Illinois false position); the right end
// of the last bracket (the event has happened there).
fn bracket_root(kind: u32, c: real, p0: vec2<real>, v0: vec2<real>, p1: vec2<real>, v1: vec2<real>, h: real, f0: real, hi: real, fhi: real) -> real {
    var a: real = 0.0;
    var fa = f0;
    var b = hi;
    var fb = fhi;
    let tol = EPS * BRACKET_EPS;
    var side = 0;
    for (var it = 0u; it < BRACKET_ITERS; it = it + 1u) {
        if (b - a <= tol) {
            break;
        }
        let denom = fb - fa;
        var m = 0.5 * (a + b);
        if (denom > 0.0) {
            m = (a * fb - b * fa) / denom;
        }
        if (!(m > a && m < b)) {
            m = 0.5 * (a + b);
        }
        let fm = event_fn(kind, c, p0, v0, p1, v1, h, m);
        if (fm < 0.0) {
            a = m;
            fa = fm;
            if (side == -1) {
                fb = fb * 0.5;
            }
            side = -1;
        } else {
            b = m;
            fb = fm;
            if (side == 1) {
                fa = fa * 0.5;
            }
            side = 1;
        }
        if (fm == 0.0) {
            return m;
        }
    }
    return b;
}
