// Terrain: interpolating uniform cubic B-spline over the padded coefficient grid.
// Mirrors the row-cubic form of `Terrain::sample_grid` (src/terrain/mod.rs): the same row
// cubics, weights, taps and order. Row cubic (col, row) holds the cubic (m0, m1, m2, m3) of
// padded row `row` on cell `col` (`Terrain::row_cubics_f32`, or `row_cubics_f64` for the f64
// kernels; uploaded by `upload_terrain` in src/backend/gpu/mod.rs), so one fetch
// (`terrain_row`) reads one row of the 4 × 4 stencil already summed along y: the row's value
// and y-derivatives are Horner steps in tv, with no y weights.

struct TerrainSample {
    h: real,
    hx: real,
    hy: real,
    hxx: real,
    hxy: real,
    hyy: real,
    ok: bool,
}

fn bspline_w(t: real) -> vec4<real> {
    let s = 1.0 - t;
    let t2 = t * t;
    let t3 = t2 * t;
    return vec4<real>(s * s * s, 3.0 * t3 - 6.0 * t2 + 4.0, -3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0, t3) * (1.0 / 6.0);
}

fn bspline_dw(t: real) -> vec4<real> {
    let s = 1.0 - t;
    let t2 = t * t;
    return vec4<real>(-s * s, 3.0 * t2 - 4.0 * t, -3.0 * t2 + 2.0 * t + 1.0, t2) * 0.5;
}

fn bspline_d2w(t: real) -> vec4<real> {
    return vec4<real>(1.0 - t, 3.0 * t - 2.0, -3.0 * t + 1.0, t);
}

fn terrain_sample(u: real, v: real, hess: bool) -> TerrainSample {
    var s: TerrainSample;
    s.ok = u >= 0.0 && u <= P.umax && v >= 0.0 && v <= P.vmax;
    if (!s.ok) {
        return s;
    }
    let iu = min(floor(u), P.umax - 1.0);
    let iv = min(floor(v), P.vmax - 1.0);
    let tu = u - iu;
    let tv = v - iv;
    let wu = bspline_w(tu);
    let dwu = bspline_dw(tu);
    let d2wu = bspline_d2w(tu);
    let bu = i32(iu);
    let bv = i32(iv);
    for (var a = 0; a < 4; a = a + 1) {
        // Row a of the stencil as the cubic m0 + m1 tv + m2 tv² + m3 tv³, in one fetch.
        let m = terrain_row(bv, bu + a);
        let m2x2 = m.z + m.z;
        let m3x3 = 3.0 * m.w;
        let r0 = ((m.w * tv + m.z) * tv + m.y) * tv + m.x;
        let r1 = (m3x3 * tv + m2x2) * tv + m.y;
        s.h = s.h + wu[a] * r0;
        s.hx = s.hx + dwu[a] * r0;
        s.hy = s.hy + wu[a] * r1;
        if (hess) {
            let r2 = (m3x3 + m3x3) * tv + m2x2;
            s.hxx = s.hxx + d2wu[a] * r0;
            s.hxy = s.hxy + dwu[a] * r1;
            s.hyy = s.hyy + wu[a] * r2;
        }
    }
    s.hx = s.hx * P.inv_dx;
    s.hy = s.hy * P.inv_dy;
    s.hxx = s.hxx * P.inv_dx * P.inv_dx;
    s.hxy = s.hxy * P.inv_dx * P.inv_dy;
    s.hyy = s.hyy * P.inv_dy * P.inv_dy;
    return s;
}
