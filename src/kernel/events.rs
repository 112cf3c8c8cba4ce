//! Event location inside a step: cubic Hermite interpolation of a step and a bracketed root
//! of an event function on it. Mirrored by shaders/shared/events.wgsl (`hermite`,
//! `bracket_root`).

use crate::constants::{BRACKET_EPS, BRACKET_ITERS};
use crate::real::Real;

/// Cubic Hermite interpolation of a 2-D point over a step of length h, at fraction τ:
/// the point and its time derivative. Written in p1 − p0 (exact in floating point for
/// nearby points) because h00 p0 + h01 p1 and (d00 p0 + d01 p1)/h cancel catastrophically
/// in f32: 1500 ft from the target the latter lost 0.05 ft/s and moved an event by 0.09 of
/// a step.
#[inline(always)]
pub fn hermite<T: Real>(p0: [T; 2], v0: [T; 2], p1: [T; 2], v1: [T; 2], h: T, tau: T) -> ([T; 2], [T; 2]) {
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let (two, three) = (T::c(2.0), T::c(3.0));
    let h10 = t3 - two * t2 + tau;
    let h01 = three * t2 - two * t3;
    let h11 = t3 - t2;
    let d10 = three * t2 - T::c(4.0) * tau + T::one();
    let d01 = T::c(6.0) * (tau - t2);
    let d11 = three * t2 - two * tau;
    let mut p = [T::zero(); 2];
    let mut v = [T::zero(); 2];
    for k in 0..2 {
        let dp = p1[k] - p0[k];
        p[k] = p0[k] + h01 * dp + h * (h10 * v0[k] + h11 * v1[k]);
        v[k] = d01 * dp / h + d10 * v0[k] + d11 * v1[k];
    }
    (p, v)
}

/// A root of f on [0, hi] with f(0) = f0 < 0 ≤ f(hi) = fhi, by the Illinois false-position
/// method; the right end of the last bracket (where f ≥ 0: the event has happened there).
#[inline]
pub fn bracket_root<T: Real>(f: impl Fn(T) -> T, f0: T, hi: T, fhi: T) -> T {
    let (mut a, mut fa, mut b, mut fb) = (T::zero(), f0, hi, fhi);
    let tol = T::epsilon() * T::c(BRACKET_EPS);
    let mut side = 0i32;
    for _ in 0..BRACKET_ITERS {
        if b - a <= tol {
            break;
        }
        let denom = fb - fa;
        let mut c = if denom > T::zero() { (a * fb - b * fa) / denom } else { (a + b) * T::c(0.5) };
        if !(c > a && c < b) {
            c = (a + b) * T::c(0.5);
        }
        let fc = f(c);
        if fc < T::zero() {
            a = c;
            fa = fc;
            if side == -1 {
                fb = fb * T::c(0.5);
            }
            side = -1;
        } else {
            b = c;
            fb = fc;
            if side == 1 {
                fa = fa * T::c(0.5);
            }
            side = 1;
        }
        if fc == T::zero() {
            return c;
        }
    }
    b
}

/// The range-rate event function p·p' on the Hermite interpolant (closest approach: rises
/// through zero at the event).
#[inline(always)]
pub fn range_rate<T: Real>(p0: [T; 2], v0: [T; 2], p1: [T; 2], v1: [T; 2], h: T, s: T) -> T {
    let (p, v) = hermite(p0, v0, p1, v1, h, s);
    dot(p, v)
}

/// The capture event function c − |p|² on the interpolant (entering the circle of radius² c).
#[inline(always)]
pub fn inside_circle<T: Real>(c: T, p0: [T; 2], v0: [T; 2], p1: [T; 2], v1: [T; 2], h: T, s: T) -> T {
    let (p, _) = hermite(p0, v0, p1, v1, h, s);
    c - dot(p, p)
}

#[inline(always)]
pub fn dot<T: Real>(a: [T; 2], b: [T; 2]) -> T {
    a[0] * b[0] + a[1] * b[1]
}
