//! The separation of every pair over a step, from the Hermite interpolant of their relative
//! position: the least separation and the fraction where a collision begins. Mirrored by
//! shaders/shared/separation.wgsl.

use super::dynamics::Dynamics;
use super::events::{bracket_root, dot, hermite, inside_circle, range_rate};
use super::step::StepEnds;
use crate::problem::Settings;
use crate::real::Real;
use crate::scenario::MAX_VEHICLES;

/// Over the fraction [0, lim] of the step (lim < 1 when a vehicle arrives inside it): lowers
/// `min_separation` to the least separation of every flying pair, and returns the first
/// fraction at which a pair comes within the collision radius (2 when none does).
pub fn separation<T: Real>(
    dy: &Dynamics<T>,
    set: &Settings,
    act: &[bool; MAX_VEHICLES],
    st: &StepEnds<T>,
    lim: T,
    min_separation: &mut f64,
) -> T {
    let rcol = T::c(set.collision_radius);
    let rcol2 = rcol * rcol;
    let h = st.h;
    let mut tau_col = T::c(2.0);
    for i in 0..dy.n {
        if !act[i] {
            continue;
        }
        for j in i + 1..dy.n {
            if !act[j] {
                continue;
            }
            let off = dy.start_offset[i][j];
            let ((pi0, pi1), (pj0, pj1)) = (st.pos(i), st.pos(j));
            let ((vi0, vi1), (vj0, vj1)) = (st.vel(i), st.vel(j));
            let d0 = [off[0] + pi0[0] - pj0[0], off[1] + pi0[1] - pj0[1]];
            let d1 = [off[0] + pi1[0] - pj1[0], off[1] + pi1[1] - pj1[1]];
            let w0 = [vi0[0] - vj0[0], vi0[1] - vj0[1]];
            let w1 = [vi1[0] - vj1[0], vi1[1] - vj1[1]];
            let (dl, wl) = if lim < T::one() { hermite(d0, w0, d1, w1, h, lim) } else { (d1, w1) };
            let (mut dmin2, mut at) = (dot(dl, dl), lim);
            let (g0, g_end) = (dot(d0, w0), dot(dl, wl));
            if g0 < T::zero() && g_end > T::zero() {
                let tm = bracket_root(|s| range_rate(d0, w0, d1, w1, h, s), g0, lim, g_end);
                let (p, _) = hermite(d0, w0, d1, w1, h, tm);
                if dot(p, p) < dmin2 {
                    dmin2 = dot(p, p);
                    at = tm;
                }
            }
            *min_separation = min_separation.min(dmin2.sqrt().to_f64());
            if dmin2 < rcol2 {
                let d02 = dot(d0, d0);
                let tc = if d02 <= rcol2 {
                    T::zero()
                } else {
                    bracket_root(|s| inside_circle(rcol2, d0, w0, d1, w1, h, s), rcol2 - d02, at, rcol2 - dmin2)
                };
                tau_col = tau_col.min(tc);
            }
        }
    }
    tau_col
}
