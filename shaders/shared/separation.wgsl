// The separation of every pair over a step, from the Hermite interpolant of their relative
// position. Mirrors src/kernel/separation.rs.

// Over the fraction [0, lim] of the step: lowers R.min_sep to the least separation of every
// flying pair, and returns the first fraction at which a pair comes within the collision
// radius (2 when none does).
fn separation(st: StepEnds, alive: u32, lim: real) -> real {
    var tau_col: real = 2.0;
    let h = st.h;
    #for i in 0..NV
    {
        if (is_active(alive, i)) {
            #for j in i+1..NV
            {
                if (is_active(alive, j)) {
                    let off = P.offs[MAXV * i + j].xy;
                    let d0 = off + pos(st.y, i) - pos(st.y, j);
                    let d1 = off + pos(st.y1, i) - pos(st.y1, j);
                    let w0 = vel(st.k, i) - vel(st.k, j);
                    let w1 = vel(st.k1, i) - vel(st.k1, j);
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
                    // Not `gl`: naga names it `gl_1` in GLSL, a reserved prefix (glslang rejects it).
                    let g_end = dot(dl, wl);
                    if (g0 < 0.0 && g_end > 0.0) {
                        let tm = bracket_root(RANGE_RATE, 0.0, d0, w0, d1, w1, h, g0, lim, g_end);
                        let q = hermite(d0, w0, d1, w1, h, tm);
                        if (dot(q.p, q.p) < dmin2) {
                            dmin2 = dot(q.p, q.p);
                            at = tm;
                        }
                    }
                    R.min_sep = min(R.min_sep, sqrt(dmin2));
                    if (dmin2 < P.rcol2) {
                        let d02 = dot(d0, d0);
                        var tc: real = 0.0;
                        if (d02 > P.rcol2) {
                            tc = bracket_root(INSIDE_CIRCLE, P.rcol2, d0, w0, d1, w1, h, P.rcol2 - d02, at, P.rcol2 - dmin2);
                        }
                        tau_col = min(tau_col, tc);
                    }
                }
            }
            #endfor
        }
    }
    #endfor
    return tau_col;
}
