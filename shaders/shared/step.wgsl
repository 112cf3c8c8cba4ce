// The plain step: the classical RK4 step, whether it holds an event, and taking it.
// Mirrors `rk4`, `has_event` and `accept` in src/kernel/step.rs.

struct Rk {
    y: St,
    fault: u32,
}

fn axpy(y: St, h: real, k: St) -> St {
    var o: St;
    #for i in 0..NV
    {
        o.v[i] = y.v[i] + h * k.v[i];
    }
    #endfor
    o.c = y.c + h * k.c;
    return o;
}

// One classical RK4 step of length h from (y, k = f(y)). A fault in a stage is the step's
// fault (the first one wins); the stages after it run on and their values are meaningless.
// No early return: on SIMD drivers a return inside the step loop masks everything after it.
fn rk4(y: St, k: St, h: real, alive: u32) -> Rk {
    var r: Rk;
    let half = 0.5 * h;
    var ev = eval(axpy(y, half, k), alive);
    var fault = ev.fault;
    var acc = axpy(k, 2.0, ev.d);
    ev = eval(axpy(y, half, ev.d), alive);
    fault = first_fault(fault, ev.fault);
    acc = axpy(acc, 2.0, ev.d);
    ev = eval(axpy(y, h, ev.d), alive);
    fault = first_fault(fault, ev.fault);
    r.y = axpy(y, h / 6.0, axpy(acc, 1.0, ev.d));
    r.fault = fault;
    return r;
}

fn speed_of(k: St, i: u32) -> real {
    return length(k.v[i].xy);
}

// Whether the step (y, k0) → (y1, k1) holds something the plain step does not handle: an
// arrival, a capture, a closest approach of a pair inside the step, or a collision.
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
                    let off = P.offs[MAXV * i + j].xy;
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

// Takes the flight's plain step to (y1, k1): path lengths, the least squared separation
// (its root is taken once after the plain steps: the root is monotone, so the minimum is the
// same), the state and the clock. Branch-free (selects), so the step loop runs under one
// mask. The end speed is not carried into the next step as on the CPU: that cost the LTP
// loop more in register spills than the root it saves.
fn accept(y1: St, k1: St, min_d2: real) -> real {
    var m = min_d2;
    #for i in 0..NV
    {
        R.path[i] = select(R.path[i], R.path[i] + 0.5 * P.dt * (speed_of(F.k, i) + speed_of(k1, i)), is_active(F.alive, i));
        #for j in i+1..NV
        {
            let d1 = P.offs[MAXV * i + j].xy + pos(y1, i) - pos(y1, j);
            m = select(m, min(m, dot(d1, d1)), is_active(F.alive, i) && is_active(F.alive, j));
        }
        #endfor
    }
    #endfor
    F.y = y1;
    F.k = k1;
    F.since = F.since + 1u;
    F.steps = F.steps + 1u;
    return m;
}
