// Applying what the event step found: a collision ends the flight, an arrival splits the
// step and removes the vehicle, otherwise the step is taken whole. Mirrors
// src/kernel/apply.rs (and `Flight::finish`, src/kernel/flight.rs).

fn set_final(i: u32, p: vec2<real>) {
    R.final_xy[i] = p;
}

// The result of a flight that has not begun.
fn clear_result() {
    R.status = STATUS_RUNNING;
    R.steps = 0u;
    R.arrived = 0u;
    R.min_sep = REAL_MAX;
    R.c1 = 0.0;
    R.c2 = 0.0;
    R.h_after = 0.0;
    R.h_set = 0.0;
    #for i in 0..NV
    {
        R.arrival[i] = 0.0;
        R.miss[i] = 0.0;
        R.path[i] = 0.0;
        R.final_xy[i] = vec2<real>(0.0);
    }
    #endfor
}

// Ends the flight at state y and time t: vehicles still flying get the time, range and
// position there.
fn finish(y: St, t: real, status: u32) {
    R.status = status;
    F.status = status;
    #for i in 0..NV
    {
        if (is_active(F.alive, i)) {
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

// The flight ends at the fraction tau_col where a pair came within the collision radius,
// integrated to it.
fn apply_collision(st: StepEnds, tau_col: real) {
    var yc = st.y;
    if (tau_col > 0.0) {
        let rk = rk4(st.y, st.k, st.h * tau_col, F.alive);
        if (rk.fault == NO_FAULT) {
            yc = rk.y;
        }
    }
    finish(yc, st.t + st.h * tau_col, STATUS_COLLIDED);
}

// Vehicle `who` arrives at the fraction a.tau: the step is split there, its arrival time,
// miss and position recorded, and the others fly on from the event's state; after the first
// arrival, the Hamiltonian of those still flying is recorded.
fn apply_arrival(st: StepEnds, who: u32, a: Arrival) {
    let he = st.h * a.tau;
    let te = st.t + he;
    // The right-hand side at the event, once: the path length over the partial step.
    let at = eval(a.ye, F.alive);
    #for i in 0..NV
    {
        if (is_active(F.alive, i)) {
            var b = speed_of(st.k, i);
            if (at.fault == NO_FAULT) {
                b = speed_of(at.d, i);
            }
            R.path[i] = R.path[i] + 0.5 * he * (speed_of(st.k, i) + b);
        }
    }
    #endfor
    #for i in 0..NV
    {
        if (who == i) {
            let r = pos(a.ye, i) - P.veh[i].xy;
            R.arrival[i] = te;
            R.miss[i] = sqrt(dot(r, r));
            set_final(i, pos(a.ye, i));
        }
    }
    #endfor
    R.arrived = R.arrived | (1u << who);
    F.alive = F.alive & ~(1u << who);
    F.steps = F.steps + 1u;
    F.y = a.ye;
    F.t_base = te;
    F.since = 0u;
    if (F.alive == 0u) {
        finish(F.y, te, STATUS_OK);
        return;
    }
    let ev = eval(F.y, F.alive);
    if (ev.fault != NO_FAULT) {
        finish(F.y, te, ev.fault);
        return;
    }
    F.k = ev.d;
    if (F.first_seen == 0u) {
        F.first_seen = 1u;
        R.h_after = hamiltonian(F.y, F.alive, ev);
        R.h_set = 1.0;
    }
}

// The step is taken whole (no arrival or collision inside it).
fn apply_step(st: StepEnds) {
    #for i in 0..NV
    {
        if (is_active(F.alive, i)) {
            R.path[i] = R.path[i] + 0.5 * st.h * (speed_of(st.k, i) + speed_of(st.k1, i));
        }
    }
    #endfor
    F.y = st.y1;
    F.k = st.k1;
    F.since = F.since + 1u;
    F.steps = F.steps + 1u;
}
