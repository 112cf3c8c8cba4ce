//! What a candidate's flight ended with: its [`Status`] and [`Outcome`] (the GPU's twin is
//! `CandResult` in shaders/shared/types.wgsl).

use super::dynamics::Fault;
use crate::constants::{
    STATUS_COLLIDED, STATUS_LEFT_TERRAIN, STATUS_OK, STATUS_PRUNED, STATUS_SINGULAR, STATUS_TIMEOUT,
};
use crate::scenario::MAX_VEHICLES;

/// How a candidate's flight ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every vehicle reached its closest approach (or capture radius) to its target.
    Ok,
    /// Two vehicles came closer than the collision radius.
    Collided,
    /// The heading became undefined (|λ|e = 0, or the paper form's cos ψ1 → 0).
    Singular,
    /// A vehicle flew off the terrain grid.
    LeftTerrain,
    /// t_max passed before every vehicle arrived.
    Timeout,
    /// Stopped early: its cost so far plus a lower bound on its cost to go passed the
    /// batch's threshold, so it ranks below every finished candidate (`kernel::prune`).
    Pruned,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Collided => "collided",
            Status::Singular => "singular",
            Status::LeftTerrain => "left_terrain",
            Status::Timeout => "timeout",
            Status::Pruned => "pruned",
        }
    }
    /// Numeric code shared with the WGSL kernels (`src/constants.rs`).
    pub fn code(self) -> u32 {
        match self {
            Status::Ok => STATUS_OK,
            Status::Collided => STATUS_COLLIDED,
            Status::Singular => STATUS_SINGULAR,
            Status::LeftTerrain => STATUS_LEFT_TERRAIN,
            Status::Timeout => STATUS_TIMEOUT,
            Status::Pruned => STATUS_PRUNED,
        }
    }
    pub fn from_code(c: u32) -> Option<Self> {
        [Status::Ok, Status::Collided, Status::Singular, Status::LeftTerrain, Status::Timeout, Status::Pruned]
            .into_iter()
            .find(|s| s.code() == c)
    }
    pub fn from_fault(f: Fault) -> Self {
        match f {
            Fault::LeftTerrain => Status::LeftTerrain,
            Fault::Singular => Status::Singular,
        }
    }
}

/// The result of one candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub status: Status,
    pub n: usize,
    /// Arrival time of each vehicle (t at the end of its flight when it did not arrive).
    pub arrival: [f64; MAX_VEHICLES],
    pub arrived: [bool; MAX_VEHICLES],
    /// Range to the target at arrival (or at the end).
    pub miss: [f64; MAX_VEHICLES],
    /// Smallest separation while at least two vehicles fly (∞ for one vehicle).
    pub min_separation: f64,
    pub c1: f64,
    pub c2: f64,
    pub final_pos: [[f64; 2]; MAX_VEHICLES],
    /// Horizontal path length of each vehicle.
    pub path_length: [f64; MAX_VEHICLES],
    /// Accepted RK4 steps (event sub-steps included).
    pub steps: u64,
    /// Rate of the range rate at each arrival over the speed squared, d²r²/dt² / (2 |v|²):
    /// 1 for a straight pass, → 0 at a grazing local minimum, where the arrival time is
    /// ill-conditioned (f32 headings, ~1e-7 rad, then move it by ~1e-7 r/(rate · V)).
    /// NaN where not measured (no arrival, or the GPU).
    pub arrival_rate: [f64; MAX_VEHICLES],
    /// Signed miss at arrival: (v̂ × (p − T)), positive with the target on the right of the
    /// track. Smooth through zero, unlike the miss, so shooting can solve for it (NaN where
    /// no arrival happened).
    pub cross_track: [f64; MAX_VEHICLES],
    /// Hamiltonian of the vehicles still flying just after the first arrival (costate form;
    /// NaN when there was none). Zero here is the transversality condition for J.
    pub h_after_first_arrival: f64,
    /// The same after each arrival in turn (entry k: after the (k+1)-th, while some still fly;
    /// costate form; NaN elsewhere): each free arrival time's transversality condition.
    pub h_after: [f64; MAX_VEHICLES],
}

impl Outcome {
    /// An empty outcome for `n` vehicles (status Ok, nothing flown yet).
    pub fn new(n: usize) -> Self {
        Outcome {
            status: Status::Ok,
            n,
            arrival: [0.0; MAX_VEHICLES],
            arrived: [false; MAX_VEHICLES],
            miss: [0.0; MAX_VEHICLES],
            min_separation: f64::INFINITY,
            c1: 0.0,
            c2: 0.0,
            final_pos: [[0.0; 2]; MAX_VEHICLES],
            path_length: [0.0; MAX_VEHICLES],
            steps: 0,
            arrival_rate: [f64::NAN; MAX_VEHICLES],
            cross_track: [f64::NAN; MAX_VEHICLES],
            h_after_first_arrival: f64::NAN,
            h_after: [f64::NAN; MAX_VEHICLES],
        }
    }
    /// Equality with NaN equal to NaN (bit for bit), for determinism checks.
    pub fn same_bits(&self, o: &Outcome) -> bool {
        let f = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        self.status == o.status
            && self.n == o.n
            && self.arrived == o.arrived
            && self.steps == o.steps
            && f(&self.arrival, &o.arrival)
            && f(&self.miss, &o.miss)
            && f(&self.path_length, &o.path_length)
            && f(&self.arrival_rate, &o.arrival_rate)
            && f(&self.cross_track, &o.cross_track)
            && f(
                &[self.min_separation, self.c1, self.c2, self.h_after_first_arrival],
                &[o.min_separation, o.c1, o.c2, o.h_after_first_arrival],
            )
            && f(&self.h_after, &o.h_after)
            && self.final_pos.iter().zip(&o.final_pos).all(|(a, b)| f(a, b))
    }
}
