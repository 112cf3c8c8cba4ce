// Locating an event inside a step: where a flight leaves the terrain grid (`locate_exit`)
// and the earliest arrival (`locate_arrival`). Mirrors src/kernel/locate.rs.

// Vehicle `who`'s (x, y) slot of a state, `who` known only at run time. Selected among
// constant indices: one dynamic index into a variable makes llvmpipe keep the whole
// variable in scratch memory, read and written lane by lane (gathers) in every step.
fn xy_of(y: St, who: u32) -> vec2<real> {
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
fn target_of(who: u32) -> vec2<real> {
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

struct Exit {
    lo: real,
    y: St,
}

// Where the step of length h from (y, k) leaves the grid: bisection on the sub-step length.
// The last fraction that stays on the grid and the state there.
fn locate_exit(y: St, k: St, h: real, alive: u32) -> Exit {
    var lo: real = 0.0;
    var hi: real = 1.0;
    var ylo = y;
    for (var it = 0u; it < EXIT_BISECTIONS; it = it + 1u) {
        let mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) {
            break;
        }
        let rk = rk4(y, k, h * mid, alive);
        var inside = rk.fault;
        if (inside == NO_FAULT) {
            inside = eval(rk.y, alive).fault;
        }
        if (inside == NO_FAULT) {
            lo = mid;
            ylo = rk.y;
        } else {
            hi = mid;
        }
    }
    return Exit(lo, ylo);
}

// A located event: the vehicle (NONE when none) and the step fraction.
struct Located {
    who: u32,
    tau: real,
}

// The earliest arrival inside the step: where a vehicle enters the capture circle, or else
// where its range rate turns non-negative, on the Hermite interpolant of its step.
fn locate_arrival(st: StepEnds, alive: u32) -> Located {
    var best = Located(NONE, 2.0);
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            let tg = P.veh[i].xy;
            let r0 = pos(st.y, i) - tg;
            let r1 = pos(st.y1, i) - tg;
            let v0 = vel(st.k, i);
            let v1 = vel(st.k1, i);
            var found = false;
            var tau: real = 0.0;
            if (P.rc2 > 0.0 && dot(r0, r0) > P.rc2 && dot(r1, r1) <= P.rc2) {
                tau = bracket_root(INSIDE_CIRCLE, P.rc2, r0, v0, r1, v1, st.h, P.rc2 - dot(r0, r0), 1.0, P.rc2 - dot(r1, r1));
                found = true;
            }
            let g0 = dot(r0, v0);
            let g1 = dot(r1, v1);
            if (!found && g0 < 0.0 && g1 >= 0.0) {
                tau = bracket_root(RANGE_RATE, 0.0, r0, v0, r1, v1, st.h, g0, 1.0, g1);
                found = true;
            }
            if (found && tau < best.tau) {
                best = Located(i, tau);
            }
        }
    }
    #endfor
    return best;
}
