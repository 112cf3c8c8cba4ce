// Refining an arrival time: Newton steps on the event function of the RK4 sub-step state,
// from the Hermite estimate. Mirrors src/kernel/refine.rs.

// A refined arrival: the step fraction, the state there, and NO_FAULT or the fault of a
// sub-step (the candidate's fault).
struct Arrival {
    tau: real,
    ye: St,
    fault: u32,
}

fn refine_arrival(st: StepEnds, alive: u32, who: u32, tau0: real) -> Arrival {
    let tg = target_of(who);
    let r0 = xy_of(st.y, who) - tg;
    let r1 = xy_of(st.y1, who) - tg;
    let v0 = xy_of(st.k, who);
    let v1 = xy_of(st.k1, who);
    let capture = P.rc2 > 0.0 && dot(r1, r1) <= P.rc2;
    let kind = select(RANGE_RATE, INSIDE_CIRCLE, capture);
    var a = Arrival(tau0, st.y, NO_FAULT);
    var converged = false;
    for (var it = 0u; it < REFINE_ITERS; it = it + 1u) {
        let rk = rk4(st.y, st.k, st.h * a.tau, alive);
        var fault = rk.fault;
        var ke: St;
        if (fault == NO_FAULT) {
            let ev = eval(rk.y, alive);
            fault = ev.fault;
            ke = ev.d;
        }
        if (fault != NO_FAULT) {
            a.fault = fault;
            return a;
        }
        a.ye = rk.y;
        let re = xy_of(a.ye, who) - tg;
        let ve = xy_of(ke, who);
        var g = dot(re, ve);
        if (capture) {
            g = P.rc2 - dot(re, re);
        }
        let ds = REFINE_SLOPE_STEP;
        let sl = (event_fn(kind, P.rc2, r0, v0, r1, v1, st.h, a.tau + ds) - event_fn(kind, P.rc2, r0, v0, r1, v1, st.h, a.tau - ds)) / (ds + ds);
        if (!(sl > 0.0)) {
            converged = true;
            break;
        }
        let next = clamp(a.tau - g / sl, 0.0, 1.0);
        let done = abs(next - a.tau) <= EPS * REFINE_EPS;
        a.tau = next;
        if (done) {
            converged = true;
            break;
        }
    }
    if (!converged) {
        // Not converged: the state at the last estimate (one more sub-step).
        let rk = rk4(st.y, st.k, st.h * a.tau, alive);
        a.fault = rk.fault;
        a.ye = rk.y;
    }
    return a;
}
