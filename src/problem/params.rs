//! The shooting unknowns (PROBLEM.md §6): the paper's (λx1, ψ1, ψ2) and the compact
//! (s, ψ1, ψ2), converted both ways, and the initial costates they define.

use crate::error::{Error, Result};
use crate::scenario::{Model, Scenario, MAX_VEHICLES};
use crate::terrain::{tangent_basis, Terrain};

/// Compact parameters: costate shares on the simplex and initial headings (radians).
/// Vehicle i starts with |λi|e = share(i) · L0 / Vi (PROBLEM.md §10). Only the first n − 1
/// shares are stored (the last is 1 − their sum): a candidate is 8 + 7·8 + 8·8 = 128 bytes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Params {
    pub n: usize,
    /// The first n − 1 shares.
    pub shares: [f64; MAX_VEHICLES - 1],
    pub psi: [f64; MAX_VEHICLES],
}

impl Params {
    /// n = psi.len() vehicles: the first n − 1 shares and every heading.
    pub fn new(shares: &[f64], psi: &[f64]) -> Self {
        let n = psi.len();
        debug_assert!(n >= 1 && n <= MAX_VEHICLES && shares.len() + 1 == n);
        let mut p = Params { n, shares: [0.0; MAX_VEHICLES - 1], psi: [0.0; MAX_VEHICLES] };
        p.shares[..n - 1].copy_from_slice(shares);
        p.psi[..n].copy_from_slice(psi);
        p
    }
    /// One vehicle: s = 1 and a heading.
    pub fn alone(psi: f64) -> Self {
        Self::new(&[], &[psi])
    }
    /// Two vehicles: shares (s, 1 − s).
    pub fn pair(s: f64, psi1: f64, psi2: f64) -> Self {
        Self::new(&[s], &[psi1, psi2])
    }
    /// The first share (two vehicles: the paper's s).
    pub fn s(&self) -> f64 {
        self.share(0)
    }
    /// Vehicle i's costate share; the last vehicle's is 1 − the others' (one vehicle: 1).
    pub fn share(&self, i: usize) -> f64 {
        if i + 1 < self.n {
            self.shares[i]
        } else {
            1.0 - self.shares[..self.n.saturating_sub(1)].iter().sum::<f64>()
        }
    }
    /// Every vehicle's share.
    pub fn all_shares(&self) -> Vec<f64> {
        (0..self.n).map(|i| self.share(i)).collect()
    }

    /// Checks shares and headings; a message names the bad one.
    pub fn validate(&self) -> Result<()> {
        for i in 0..self.n {
            if !self.psi[i].is_finite() {
                return Err(Error::BadParameter {
                    name: format!("psi{}", i + 1),
                    value: self.psi[i],
                    expected: "must be a finite angle in radians".into(),
                });
            }
        }
        for i in 0..self.n.saturating_sub(1) {
            let s = self.shares[i];
            if !(s > 0.0 && s < 1.0) {
                return Err(Error::BadParameter {
                    name: if self.n == 2 { "s".into() } else { format!("s{}", i + 1) },
                    value: s,
                    expected: "must lie in (0, 1): each vehicle needs a positive costate share".into(),
                });
            }
        }
        if self.n > 2 && !(self.share(self.n - 1) > 0.0) {
            return Err(Error::BadParameter {
                name: format!("s1 + … + s{}", self.n - 1),
                value: 1.0 - self.share(self.n - 1),
                expected: format!("must be below 1: vehicle {} takes the rest of the shares", self.n),
            });
        }
        Ok(())
    }
}

/// What the parameter maps need at t = 0: the running cost L0 and each start's e-basis.
#[derive(Clone, Debug)]
pub struct StartGeometry {
    pub n: usize,
    pub l0: f64,
    pub speed: [f64; MAX_VEHICLES],
    pub e1: [[f64; 2]; MAX_VEHICLES],
    pub e2: [[f64; 2]; MAX_VEHICLES],
}

impl StartGeometry {
    /// The running cost at the starts and each start's e-basis. L0 is the kernel's running
    /// cost at t = 0, in the kernel's order of operations (`Dynamics::running_cost`): the
    /// masking sum, then (1 − K) + K·mask, then W Σ 1/d² over the pairs.
    pub fn new(s: &Scenario, terrain: &Terrain, model: Model) -> Result<Self> {
        let n = s.vehicles.len();
        let c = &s.cost;
        // The kernels take the terrain's slope only where it enters (Dynamics::needs_slope);
        // elsewhere the flat sample, whose height is the grid's first.
        let needs_slope = !terrain.is_flat && (model == Model::Ltp || c.k != 0.0);
        let mut g = StartGeometry {
            n,
            l0: 0.0,
            speed: [0.0; MAX_VEHICLES],
            e1: [[0.0; 2]; MAX_VEHICLES],
            e2: [[0.0; 2]; MAX_VEHICLES],
        };
        let mut mask = 0.0;
        let inv_h_scale = 1.0 / c.h_scale;
        for (i, v) in s.vehicles.iter().enumerate() {
            let (u, w) = terrain.grid_coords(v.start[0], v.start[1]);
            let ts = terrain
                .sample_grid::<f64, false>(u, w)
                .ok_or_else(|| Error::Terrain(format!("start of vehicle {} lies off the terrain grid", i + 1)))?;
            let h = if needs_slope { ts.h } else { terrain.heights[0] };
            mask += (h - c.h_ref) * inv_h_scale;
            (g.e1[i], g.e2[i]) = match model {
                Model::Simplified => ([1.0, 0.0], [0.0, 1.0]),
                Model::Ltp => tangent_basis(ts.hx, ts.hy),
            };
            g.speed[i] = v.speed;
        }
        let mut sum = 0.0;
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (s.vehicles[i].start, s.vehicles[j].start);
                let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
                sum += 1.0 / (dx * dx + dy * dy);
            }
        }
        g.l0 = (1.0 - c.k) + c.k * mask + c.w * sum;
        Ok(g)
    }

    /// Initial costate λi (horizontal components) of vehicle i.
    pub fn costate(&self, p: &Params, i: usize) -> [f64; 2] {
        let m = p.share(i) * self.l0 / self.speed[i];
        let (a, b) = (-m * p.psi[i].cos(), -m * p.psi[i].sin());
        // Solve (λ·e1, λ·e2) = (a, b); e1 = (e1x, 0).
        let (e1, e2) = (self.e1[i], self.e2[i]);
        let lx = a / e1[0];
        let ly = (b - lx * e2[0]) / e2[1];
        [lx, ly]
    }

    /// The paper's λx1 for compact parameters.
    pub fn lambda_x1(&self, p: &Params) -> f64 {
        self.costate(p, 0)[0]
    }

    /// Compact parameters from the paper's (λx1, ψ1, ψ2).
    pub fn from_paper(&self, lambda_x1: f64, psi1: f64, psi2: f64) -> Result<Params> {
        for (name, v) in [("lambda_x1", lambda_x1), ("psi1", psi1), ("psi2", psi2)] {
            if !v.is_finite() {
                return Err(Error::BadParameter { name: name.into(), value: v, expected: "must be finite".into() });
            }
        }
        let c = psi1.cos();
        if c.abs() < 1e-12 {
            return Err(Error::BadParameter {
                name: "psi1".into(),
                value: psi1,
                expected: "cos ψ1 = 0: λx1 cannot fix |λ1| there (the paper form's singularity); use s instead".into(),
            });
        }
        // a = λx1 e1x = −|λ1|e cos ψ1.
        let m1 = -lambda_x1 * self.e1[0][0] / c;
        let s = m1 * self.speed[0] / self.l0;
        if self.n == 1 {
            if (s - 1.0).abs() > 1e-9 {
                return Err(Error::BadParameter {
                    name: "lambda_x1".into(),
                    value: lambda_x1,
                    expected: format!("alone, H(0) = 0 fixes λx1 = {}", -self.l0 * c / (self.speed[0] * self.e1[0][0])),
                });
            }
            return Ok(Params::alone(psi1));
        }
        let p = Params::pair(s, psi1, psi2);
        if !(s > 0.0 && s < 1.0) {
            return Err(Error::BadParameter {
                name: "lambda_x1".into(),
                value: lambda_x1,
                expected: format!(
                    "gives s = {s:.6}; with ψ1 = {psi1} it must have the sign of −cos ψ1 and |λx1| < {:.6}",
                    (self.l0 / self.speed[0] * c / self.e1[0][0]).abs()
                ),
            });
        }
        Ok(p)
    }
}
