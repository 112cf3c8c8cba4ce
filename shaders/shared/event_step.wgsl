// The event step of one flight (mirrors `Flight::event_step`, src/kernel/integrate.rs),
// taken by the population kernel once per pass and by the stage tests.

// In stages: the early stop; t_max; the RK4 step (a fault
// ends the flight, leaving the grid located inside the step); the earliest arrival located
// and refined; the separation up to it; then the collision, the arrival or the whole step.
fn event_step() {
    let t = F.t_base + real(F.since) * P.dt;
    if (hopeless(F.y, F.alive)) {
        finish(F.y, t, STATUS_PRUNED);
        return;
    }
    let remaining = P.t_max - t;
    if (remaining <= P.dt * TIMEOUT_TOL) {
        finish(F.y, min(t, P.t_max), STATUS_TIMEOUT);
        return;
    }
    let h = min(P.dt, remaining);
    let rk = rk4(F.y, F.k, h, F.alive);
    var fault = rk.fault;
    var k1: St;
    if (fault == NO_FAULT) {
        let ev = eval(rk.y, F.alive);
        fault = ev.fault;
        k1 = ev.d;
    }
    if (fault == STATUS_LEFT_TERRAIN) {
        let ex = locate_exit(F.y, F.k, h, F.alive);
        finish(ex.y, t + h * ex.lo, STATUS_LEFT_TERRAIN);
        return;
    }
    if (fault != NO_FAULT) {
        finish(F.y, t, fault);
        return;
    }
    let st = StepEnds(F.y, F.k, rk.y, k1, h, t);
    // Refine the arrival time first, so that the separation below is taken up to it.
    let loc = locate_arrival(st, F.alive);
    var a = Arrival(1.0, st.y, NO_FAULT);
    if (loc.who != NONE) {
        a = refine_arrival(st, F.alive, loc.who, loc.tau);
        if (a.fault != NO_FAULT) {
            finish(F.y, t, a.fault);
            return;
        }
    }
    let tau_col = separation(st, F.alive, a.tau);
    if (tau_col <= 1.0) {
        apply_collision(st, tau_col);
    } else if (loc.who != NONE) {
        apply_arrival(st, loc.who, a);
    } else {
        apply_step(st);
    }
}
