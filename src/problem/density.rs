//! The cost density a vehicle pays per second, L = (1 − K) + K f̂(h) with f̂ = (h − h_ref)/h_scale
//! (PROBLEM.md §3, §11), at its least over the terrain grid. Where L ≤ 0 the problem has no
//! minimum (time spent there lowers the cost: a vehicle gains by loitering), and a value
//! function needs L > 0; so a scenario whose least density is not positive is refused before
//! any work, and one whose least density is small draws a warning.

use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::terrain::Terrain;

/// The least cost density the problem needs: a twentieth of the time weight 1 − K, and at
/// least 0.01 (so that K = 1, pure masking, still needs f̂ ≥ 0.01 everywhere).
pub fn density_floor(k: f64) -> f64 {
    (0.05 * (1.0 - k)).max(0.01)
}

/// The least cost density over the grid and where it lies.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LeastDensity {
    /// The least L.
    pub density: f64,
    /// The height there (the scenario's unit) and its place in the local frame.
    pub height: f64,
    pub x: f64,
    pub y: f64,
    /// [lat, lon] of that place on a geographic or UTM DEM.
    pub lat_lon: Option<[f64; 2]>,
    /// The documented floor ([`density_floor`]).
    pub floor: f64,
}

/// The least cost density over the terrain grid (every sample the vehicles can reach).
pub fn least_density(s: &Scenario, t: &Terrain) -> LeastDensity {
    let (k, _) = t
        .heights
        .iter()
        .enumerate()
        .fold((0, f64::INFINITY), |(bk, bh), (k, &h)| if h < bh { (k, h) } else { (bk, bh) });
    let height = t.heights[k];
    let (x, y) = (t.x0 + (k / t.ny) as f64 * t.dx, t.y0 + (k % t.ny) as f64 * t.dy);
    let lat_lon = t.frame.as_ref().and_then(|f| f.to_geographic(x, y)).map(|(a, b)| [a, b]);
    LeastDensity { density: s.cost.density(height), height, x, y, lat_lon, floor: density_floor(s.cost.k) }
}

/// Refuses a scenario whose cost density reaches zero or below somewhere on its grid, with
/// the values that would fix it; warns on stderr when it is positive but below the floor.
pub fn check_density(s: &Scenario, t: &Terrain) -> Result<LeastDensity> {
    let d = least_density(s, t);
    if d.density > 0.0 && d.density >= d.floor {
        return Ok(d);
    }
    let c = &s.cost;
    let u = &s.units;
    let place = match d.lat_lon {
        Some([a, b]) => format!("at x = {:.0}, y = {:.0} {u} ({a:.5}°, {b:.5}°)", d.x, d.y),
        None => format!("at x = {:.0}, y = {:.0} {u}", d.x, d.y),
    };
    // Each fix on its own brings the least density to the floor.
    let mut fixes = vec![format!(
        "set cost.h_ref ≤ {:.1} (or h_ref = \"min\", the lowest height)",
        d.height - c.h_scale * (d.floor - (1.0 - c.k)) / c.k.max(1e-300)
    )];
    let fhat = (d.height - c.h_ref) / c.h_scale;
    if fhat < 1.0 {
        fixes.push(format!("lower cost.K to ≤ {:.4}", (1.0 - d.floor) / (1.0 - fhat)));
    }
    if 1.0 - c.k > d.floor && d.height < c.h_ref {
        fixes.push(format!("raise cost.h_scale to ≥ {:.1}", c.k * (c.h_ref - d.height) / ((1.0 - c.k) - d.floor)));
    }
    let what = format!(
        "the cost density L = (1 − K) + K (h − h_ref)/h_scale is {:.4} at the terrain's lowest height, {:.1} {u} {place} (K = {}, h_ref = {}, h_scale = {})",
        d.density, d.height, c.k, c.h_ref, c.h_scale
    );
    if d.density <= 0.0 {
        return Err(Error::Scenario {
            path: s.path.clone(),
            message: format!(
                "{what}: where L ≤ 0 time spent lowers the cost, so the problem has no minimum (a vehicle gains by loitering); to make L ≥ {:.3} everywhere, {}",
                d.floor,
                fixes.join(", or ")
            ),
        });
    }
    eprintln!(
        "noe: warning: {}: {what}, below the floor {:.3}: the search may favour slow, low paths; {}",
        s.path.display(),
        d.floor,
        fixes.join(", or ")
    );
    Ok(d)
}
