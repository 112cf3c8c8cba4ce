//! Multiple shooting over rough terrain (issue 17 item 4's alternative to single shooting).
//! Over a rough DEM the costate equations are chaotic: on davos' 10 m grid a heading error
//! grows to a miss ~1e9 times larger over a 150-s flight, so Newton's basin about a hitting
//! extremal is far smaller than any start a search can give. Cut into segments of 16 grid
//! cells of flight each, the flight's growth per segment is a few fold: the unknowns are
//! the headings and the state (positions and costates of the vehicles still flying) at each
//! node, the equations are the matching conditions (each segment's end state = the next
//! node), each vehicle's signed miss at its arrival and, with the shares as unknowns too,
//! the transversality of each free arrival time but the last (the Hamiltonian of the
//! vehicles still flying is zero after it: `Outcome::h_after`, the conditions the polish's
//! minimum of J along the hitting set meets; where J's minimum is where two arrivals meet,
//! their difference in place of one: `Solution::arriving_together`), and each of the
//! scenario's arrival gaps, in place of the row of its pair's earlier vehicle (the gaps take
//! the shares' freedom, so with gaps the shares are unknowns). That system is square,
//! and Newton on it converges from the trajectory of a nearby problem (the same scenario over
//! smoothed terrain, `search::roughness`, followed down in σ). The CPU only, in f64: a solve
//! is a few hundred short segments, not a population, so the GPU kernels have no part in it.
//!
//! The answer is the nodes with the parameters: over rough ground the single shot of the
//! parameters alone does not reproduce the flight (on davos, misses of 87 and 3110 ft from
//! a multiple-shooting residual of 1e-10), so the plan carries its [`Nodes`] and the outputs
//! trace through them (`Nodes::trace`).

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::shoot::NOT_A_CLOSEST_APPROACH;
use crate::backend::cpu::{candidate_steps_add, evaluate_f64, integrate_launches_f64};
use crate::kernel::{
    initial_state, Dynamics, Flight, Landed, Launch, Outcome, Recorder, State, Status, Trace, TracePoint, C1, C2,
};
use crate::problem::{Params, Problem, Settings};
use crate::scenario::MAX_VEHICLES;

/// Newton stops when the weighted residual (scenario length units) is below this.
pub const MS_TOL: f64 = 1e-9;
/// A solve is accepted when its residual ends below this (far below a 1-ft miss).
const ACCEPT: f64 = 1e-6;
/// How long a solve goes on before it gives up.
#[derive(Clone, Copy, Debug)]
pub struct Effort {
    /// Jacobians at most.
    pub jacobians: usize,
    /// From the `window`-th Jacobian on, the solve stops where the residual is above `gain`
    /// times its value `window` Jacobians before (converging solves gain orders of magnitude
    /// a Jacobian by then).
    pub window: usize,
    pub gain: f64,
}

impl Effort {
    /// Following a solution to a nearby problem (`search::roughness`): a solve that has not
    /// converged soon is retried from a nearer σ, which costs less than going on.
    pub const FOLLOW: Effort = Effort { jacobians: 10, window: 2, gain: 0.5 };
    /// From a guess with no nearer problem to retry from (`search::descent`): damped steps
    /// that gain slowly at first are given time to reach Newton's basin.
    pub const FROM_GUESS: Effort = Effort { jacobians: 24, window: 5, gain: 0.9 };
    /// A step of J's descent along the hitting set (`search::shares`): a nearby point of a
    /// curve that may fold there; a solve that needs more than a few Jacobians is a step too
    /// far, which the descent halves.
    pub const STEP: Effort = Effort { jacobians: 3, window: 1, gain: 0.1 };
}
/// Grid cells of flight per segment: over davos' 10 m grid the pair's continuation got to
/// the DEM itself with 16, not with 32.
pub const CELLS_PER_SEGMENT: f64 = 16.0;

/// The nodes of a multiple-shooting answer: what the outputs need to fly it again.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Nodes {
    /// Node times t_1 < … < t_{M−1} (multiples of dt).
    pub times: Vec<f64>,
    /// The state at each node (the kernel's slots: positions relative to each start, then
    /// costates, per vehicle; the cost accumulators last).
    pub states: Vec<Vec<f64>>,
    /// Which vehicles fly at each node.
    pub flying: Vec<Vec<bool>>,
}

/// The segment layout and the unknowns of one multiple-shooting solution.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Shares fixed, headings solved.
    pub params: Params,
    /// Node times t_1 < … < t_{M−1} (multiples of dt); segment 0 runs from t = 0 to t_1, the
    /// last from t_{M−1} to the last arrival.
    pub times: Vec<f64>,
    /// The state at each node (positions relative to each start, as the kernel's).
    pub nodes: Vec<State<f64>>,
    /// Which vehicles fly at each node: the layout, fixed during a solve.
    pub flying: Vec<[bool; MAX_VEHICLES]>,
    /// The flight through the nodes, one outcome (arrivals, costs, separation).
    pub outcome: Outcome,
    /// The weighted residual at the end.
    pub residual: f64,
    /// The last Jacobian taken (the next solve's chord steps start with it).
    pub jacobian: Option<std::sync::Arc<DMatrix<f64>>>,
    /// Whether the shares are solved for (with the transversality rows) or held (where J
    /// has no stationary point along the hitting set near the start).
    pub free_shares: bool,
    /// With free shares: two vehicles that arrive together, the difference of their arrival
    /// times the row in place of the transversality row of the first of them to arrive
    /// ([`Solution::arriving_together`]).
    pub together: Option<[usize; 2]>,
}

impl Solution {
    /// The nodes, for the plan and its outputs.
    pub fn nodes(&self) -> Nodes {
        let n = self.params.n;
        Nodes {
            times: self.times.clone(),
            states: self.nodes.iter().map(|y| y.to_vec()).collect(),
            flying: self.flying.iter().map(|f| f[..n].to_vec()).collect(),
        }
    }
}

impl Nodes {
    /// The flight of `params` through these nodes over `pb`, traced (every `every` steps,
    /// and every arrival) as `output::paths::trace` traces a single shot.
    pub fn trace(&self, pb: &Problem, params: &Params, every: u64) -> Vec<TracePoint> {
        let mut tr = Trace::new(every);
        self.fly(pb, params, &mut tr);
        tr.points
    }

    /// The outcome of the flight of `params` through these nodes over `pb` (`noe eval
    /// --result`): the plan's answer flown again.
    pub fn outcome(&self, pb: &Problem, params: &Params) -> Outcome {
        self.fly(pb, params, &mut ())
    }

    /// The flight through the nodes, each segment from its node's state (the layout checked
    /// where the nodes were read: `output::replay`).
    fn fly<R: Recorder<f64>>(&self, pb: &Problem, params: &Params, rec: &mut R) -> Outcome {
        let sol = self.layout(params, Outcome::new(params.n));
        let sys = System::new(pb, params, sol.times.clone(), sol.flying.clone(), false, None);
        let u = sys.unknowns_of(&sol);
        sys.chain(&u, &sol.nodes, rec)
    }

    /// A solution's layout through these nodes, its shares free, with `outcome` as its
    /// flight.
    fn layout(&self, params: &Params, outcome: Outcome) -> Solution {
        Solution {
            params: *params,
            times: self.times.clone(),
            nodes: self.states.iter().map(|v| std::array::from_fn(|j| v[j])).collect(),
            flying: self.flying.iter().map(|f| std::array::from_fn(|i| f.get(i).copied().unwrap_or(false))).collect(),
            outcome,
            residual: f64::NAN,
            jacobian: None,
            free_shares: true,
            together: None,
        }
    }

    /// The solution these nodes are of, flown over `pb` (a solve from a plan's answer).
    pub fn solution(&self, pb: &Problem, params: &Params) -> Solution {
        self.layout(params, self.outcome(pb, params))
    }
}

fn max_speed(pb: &Problem) -> f64 {
    pb.scenario.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max)
}

/// A segment's end.
type End = Landed<f64>;

/// Integrates from state y at t0 (vehicles `active` flying, outcome so far `out`) up to t1
/// (or, for the last segment, `None`, to the end of the flight).
#[allow(clippy::too_many_arguments)]
fn run<R: Recorder<f64>>(
    dy: &Dynamics<f64>,
    set: &Settings,
    y: State<f64>,
    t0: f64,
    t1: Option<f64>,
    active: [bool; MAX_VEHICLES],
    out: Outcome,
    rec: &mut R,
) -> End {
    let s = Settings { t_max: t1.unwrap_or(set.t_max), ..*set };
    let mut f = Flight::resume(dy, &s, y, t0, active, out);
    let steps0 = f.ln.steps[0];
    f.fly_to_end(dy, &s, rec, dy.shape());
    candidate_steps_add(f.out.steps - steps0);
    f.landed()
}

/// An outcome with the vehicles not `active` marked as arrived (so a resumed flight numbers
/// its arrivals on), nothing else flown.
fn fresh(n: usize, active: &[bool; MAX_VEHICLES]) -> Outcome {
    let mut o = Outcome::new(n);
    for i in 0..n {
        o.arrived[i] = !active[i];
    }
    o
}

/// The slots of node k's unknowns: positions and costates of the vehicles flying there.
fn slots_of(flying: &[bool; MAX_VEHICLES], n: usize) -> Vec<usize> {
    (0..n).filter(|&i| flying[i]).flat_map(|i| 4 * i..4 * i + 4).collect()
}

struct System<'a> {
    pb: &'a Problem,
    dy: Dynamics<'a, f64>,
    n: usize,
    /// Whether the shares are unknowns (with the transversality rows) or fixed.
    free_shares: bool,
    /// The pair whose arrival-time difference replaces a transversality row (`Solution`).
    together: Option<[usize; 2]>,
    /// The scenario's arrival gaps (`requirements.arrival_gap(s)`): each a row of its own
    /// after the segments' rows, in place of the transversality row of its pair's earlier
    /// vehicle; they make the shares unknowns whatever the solution holds.
    gaps: Vec<crate::scenario::Gap>,
    times: Vec<f64>,
    flying: Vec<[bool; MAX_VEHICLES]>,
    /// Per node: its unknown slots and where they start in the unknown vector.
    slots: Vec<Vec<usize>>,
    offset: Vec<usize>,
    unknowns: usize,
    /// Row weight of each slot (costates: the length a costate error turns into over a
    /// segment, per unit of relative error).
    weight: [f64; 4 * MAX_VEHICLES],
    /// The parameters the unknowns replace headings (and shares) of.
    given: Params,
}

/// Every vehicle flying.
fn all_flying(n: usize) -> [bool; MAX_VEHICLES] {
    let mut a = [false; MAX_VEHICLES];
    a[..n].fill(true);
    a
}

impl<'a> System<'a> {
    fn new(
        pb: &'a Problem,
        params: &Params,
        times: Vec<f64>,
        flying: Vec<[bool; MAX_VEHICLES]>,
        free_shares: bool,
        together: Option<[usize; 2]>,
    ) -> Self {
        let n = pb.scenario.vehicles.len();
        let gaps = if n > 1 { pb.scenario.requirements.gaps.clone() } else { Vec::new() };
        // A gap takes a share's freedom: held shares would leave it unmet.
        let free_shares = free_shares || !gaps.is_empty();
        let slots: Vec<Vec<usize>> = flying.iter().map(|f| slots_of(f, n)).collect();
        let mut offset = Vec::with_capacity(slots.len());
        let mut at = n + if free_shares { n - 1 } else { 0 };
        for s in &slots {
            offset.push(at);
            at += s.len();
        }
        let seg_len = times.first().copied().unwrap_or(pb.settings.t_max) * max_speed(pb);
        let mut weight = [1.0; 4 * MAX_VEHICLES];
        for i in 0..n {
            let lambda = pb.geom.l0 / pb.scenario.vehicles[i].speed;
            weight[4 * i + 2] = seg_len / lambda;
            weight[4 * i + 3] = seg_len / lambda;
        }
        System {
            dy: Dynamics::<f64>::of(pb),
            pb,
            n,
            free_shares,
            together: together.filter(|_| free_shares && gaps.is_empty()),
            gaps,
            times,
            flying,
            slots,
            offset,
            unknowns: at,
            weight,
            given: *params,
        }
    }

    /// The unknown vector of a solution: headings, (shares), node slots.
    fn unknowns_of(&self, sol: &Solution) -> Vec<f64> {
        let mut u: Vec<f64> = sol.params.psi[..self.n].to_vec();
        if self.free_shares {
            u.extend_from_slice(&sol.params.shares[..self.n - 1]);
        }
        for (k, slots) in self.slots.iter().enumerate() {
            u.extend(slots.iter().map(|&j| sol.nodes[k][j]));
        }
        u
    }

    fn params(&self, u: &[f64]) -> Params {
        let mut p = self.given;
        p.psi[..self.n].copy_from_slice(&u[..self.n]);
        if self.free_shares {
            p.shares[..self.n - 1].copy_from_slice(&u[self.n..2 * self.n - 1]);
        }
        p
    }

    /// Whether the shares stay on the open simplex.
    fn shares_ok(&self, u: &[f64]) -> bool {
        if !self.free_shares {
            return true;
        }
        let sh = &u[self.n..2 * self.n - 1];
        sh.iter().all(|&v| v > 0.0) && sh.iter().sum::<f64>() < 1.0
    }

    fn segments(&self) -> usize {
        self.times.len() + 1
    }

    /// The length a segment flies (the first one's duration at the fastest speed).
    fn seg_len(&self) -> f64 {
        self.times.first().copied().unwrap_or(self.pb.settings.t_max) * max_speed(self.pb)
    }

    /// Where segment s starts: its time and the vehicles flying.
    fn begins(&self, s: usize) -> (f64, [bool; MAX_VEHICLES]) {
        if s == 0 {
            (0.0, all_flying(self.n))
        } else {
            (self.times[s - 1], self.flying[s - 1])
        }
    }

    /// The start state of segment s under the unknowns u.
    fn start(&self, u: &[f64], s: usize, base: &[State<f64>]) -> State<f64> {
        if s == 0 {
            return initial_state::<f64>(&self.pb.geom, &self.params(u), self.pb.form);
        }
        let mut y = base[s - 1];
        for (k, &j) in self.slots[s - 1].iter().enumerate() {
            y[j] = u[self.offset[s - 1] + k];
        }
        y
    }

    /// Segment s flown from state y, for the lane kernel: from its node's time and flying
    /// vehicles, nothing flown before, up to the next node (the last: to the flight's end).
    fn launch(&self, s: usize, y: State<f64>) -> Launch<f64> {
        let (t0, active) = self.begins(s);
        let t_max = self.times.get(s).copied().unwrap_or(self.pb.settings.t_max);
        Launch::Resume { y0: y, t0, t_max, active, out: fresh(self.n, &active) }
    }

    /// Segments flown together through the f64 lane kernel (its ends are the scalar
    /// flight's, bit for bit, several segments at once).
    fn fly(&self, launches: &[Launch<f64>]) -> Vec<End> {
        integrate_launches_f64(&self.dy, launches, &self.pb.settings)
    }

    /// The transversality rows of segment s's arrivals: one per arrival after which some
    /// vehicle still flies (entry k of `h_after` for the (k+1)-th arrival), by arrival.
    fn arrivals_in(&self, s: usize) -> (usize, usize) {
        let before = self.begins(s).1;
        let after = self.flying.get(s).copied().unwrap_or([false; MAX_VEHICLES]);
        let count = |a: &[bool; MAX_VEHICLES]| a[..self.n].iter().filter(|&&f| f).count();
        let (b, a) = (count(&before), count(&after));
        // Arrivals numbered n − b .. n − a (0-based); rows for those < n − 1.
        let first = self.n - b;
        let last = (self.n - a).min(self.n - 1);
        (first, last.max(first))
    }

    /// The rows segment s gives (its end's matching conditions, then the signed misses of
    /// the vehicles that arrive in it, by vehicle, then its transversality rows), or `None`
    /// where it ended otherwise than the layout says.
    fn rows(&self, s: usize, end: &End) -> Option<Vec<f64>> {
        let last = s + 1 == self.segments();
        let mut r = Vec::new();
        if last {
            if end.out.status != Status::Ok {
                return None;
            }
        } else {
            if end.out.status != Status::Timeout || end.active != self.flying[s] {
                return None;
            }
            r.extend(self.slots[s].iter().map(|&j| end.y[j] * self.weight[j]));
        }
        let before = self.begins(s).1;
        let o = &end.out;
        for i in 0..self.n {
            if before[i] && !end.active[i] {
                // As `shoot::residuals`: an arrival that is no closest approach is no hit.
                let kink = o.miss[i] > 2.0 * o.cross_track[i].abs() + NOT_A_CLOSEST_APPROACH;
                if !o.arrived[i] || !o.cross_track[i].is_finite() || kink {
                    return None;
                }
                r.push(o.cross_track[i]);
            }
        }
        if self.free_shares {
            let (a, b) = self.arrivals_in(s);
            let together = match self.together {
                Some(pair) => self.together_row(s, end, pair)?,
                None => None,
            };
            // With gaps, the segment's arrivals in time order: the k-th row is the (k − a)-th's.
            let mut arriving: Vec<usize> = Vec::new();
            if !self.gaps.is_empty() {
                arriving.extend((0..self.n).filter(|&i| before[i] && !end.active[i]));
                arriving.sort_by(|&p, &q| o.arrival[p].total_cmp(&o.arrival[q]));
            }
            for k in a..b {
                if arriving.get(k - a).is_some_and(|&i| self.gives_way(i)) {
                    continue;
                }
                match together {
                    Some((at, row)) if at == k => r.push(row),
                    _ => {
                        let h = o.h_after[k];
                        if !h.is_finite() {
                            return None;
                        }
                        r.push(h * self.seg_len());
                    }
                }
            }
        }
        Some(r)
    }

    /// The arrival-time row of `pair` in segment s: `Some(None)` where neither vehicle arrives
    /// in it, `Some(Some((k, row)))` where both do (k: the number of arrivals before the
    /// first of them, whose transversality row it replaces; the row: the difference in
    /// length units, at the faster one's speed), `None` where only one does (the row would
    /// depend on two segments, which the Jacobian's columns do not see).
    fn together_row(&self, s: usize, end: &End, [p, q]: [usize; 2]) -> Option<Option<(usize, f64)>> {
        let before = self.begins(s).1;
        let arrives = |i: usize| before[i] && !end.active[i];
        match (arrives(p), arrives(q)) {
            (false, false) => return Some(None),
            (true, true) => {}
            _ => return None,
        }
        let o = &end.out;
        let first = o.arrival[p].min(o.arrival[q]);
        let earlier = (0..self.n).filter(|&i| !before[i] || (arrives(i) && o.arrival[i] < first)).count();
        let speed = self.pb.scenario.vehicles[p].speed.max(self.pb.scenario.vehicles[q].speed);
        let row = (o.arrival[p] - o.arrival[q]) * speed;
        row.is_finite().then_some(Some((earlier, row)))
    }

    /// Row offsets: segment s's rows start at row_at[s].
    fn row_layout(&self) -> Vec<usize> {
        let mut at = 0;
        let mut v = Vec::new();
        for s in 0..self.segments() {
            v.push(at);
            let before = self.begins(s).1;
            let after = self.flying.get(s).copied().unwrap_or([false; MAX_VEHICLES]);
            if s + 1 < self.segments() {
                at += self.slots[s].len();
            }
            at += (0..self.n).filter(|&i| before[i] && !after[i]).count();
            if self.free_shares {
                let (a, b) = self.arrivals_in(s);
                // Less the rows that give way to gaps (the layout assumes none of those
                // vehicles arrives last; where one does, the rows differ and the solve fails).
                let giving = (0..self.n).filter(|&i| before[i] && !after[i] && self.gives_way(i)).count();
                at += (b - a).saturating_sub(giving);
            }
        }
        v.push(at);
        v
    }

    /// The weighted residual vector: each segment's rows minus the next node's weighted
    /// unknowns; `None` where a segment ended otherwise than the layout says or its rows are
    /// another layout's (a Newton step taking those panicked in the LU solve: two held-out
    /// one-target gap cases over the Cumberland tile).
    fn residual(&self, u: &[f64], base: &[State<f64>]) -> Option<Vec<f64>> {
        if !self.shares_ok(u) {
            return None;
        }
        let ends = self.fly(&self.launches_at(u, base));
        let parts: Vec<Option<Vec<f64>>> = ends.iter().enumerate().map(|(s, end)| self.rows(s, end)).collect();
        let mut r = Vec::new();
        for (s, p) in parts.into_iter().enumerate() {
            let mut p = p?;
            if s + 1 < self.segments() {
                for (k, &j) in self.slots[s].iter().enumerate() {
                    p[k] -= u[self.offset[s] + k] * self.weight[j];
                }
            }
            r.extend(p);
        }
        if !self.gaps.is_empty() {
            r.extend(self.gap_rows(&self.arrivals(&ends, None))?);
        }
        // Rows of another layout (with gaps, a vehicle that gives way arriving last in its
        // segment drops a row) are no residual of this square system.
        (r.len() == self.unknowns).then_some(r)
    }

    /// Every segment's launch at the unknowns u.
    fn launches_at(&self, u: &[f64], base: &[State<f64>]) -> Vec<Launch<f64>> {
        (0..self.segments()).map(|s| self.launch(s, self.start(u, s, base))).collect()
    }

    /// Each vehicle's arrival time, from the end of the segment it arrives in: `ends`, one per
    /// segment, or where `one` is `Some((s, end))`, segment s's from `end` instead.
    fn arrivals(&self, ends: &[End], one: Option<(usize, &End)>) -> [f64; MAX_VEHICLES] {
        let mut t = [f64::NAN; MAX_VEHICLES];
        for (s, end) in ends.iter().enumerate() {
            let end = match one {
                Some((k, e)) if k == s => e,
                _ => end,
            };
            let before = self.begins(s).1;
            for i in 0..self.n {
                if before[i] && !end.active[i] {
                    t[i] = end.out.arrival[i];
                }
            }
        }
        t
    }

    /// The gap rows: each gap's error, in length units at the later vehicle's speed (as
    /// `shoot::residuals`); `None` where a vehicle of one did not arrive.
    fn gap_rows(&self, arrival: &[f64; MAX_VEHICLES]) -> Option<Vec<f64>> {
        let speed = |i: usize| self.pb.scenario.vehicles[i].speed;
        let r: Vec<f64> =
            self.gaps.iter().map(|g| (arrival[g.then] - arrival[g.first] - g.seconds) * speed(g.then)).collect();
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    /// Whether vehicle i's transversality row gives way to a gap's (the earlier vehicle of
    /// its pair).
    fn gives_way(&self, i: usize) -> bool {
        self.gaps.iter().any(|g| i == if g.seconds >= 0.0 { g.first } else { g.then })
    }

    /// The Jacobian: a column per unknown, by central differences on the one segment it
    /// starts (headings and shares: the first), minus the identity on the node's own rows.
    /// Steps: 1e-6 rad and 1e-6 of a share; positions 1e-3 length units; costates 1e-6 of
    /// their scale.
    fn jacobian(&self, u: &[f64], base: &[State<f64>], rows: usize) -> Option<DMatrix<f64>> {
        let layout = self.row_layout();
        let gap_row0 = layout[self.segments()];
        if gap_row0 + self.gaps.len() != rows {
            return None;
        }
        let first_node = self.offset.first().copied().unwrap_or(self.unknowns);
        // Each column's segment and step, then both sides of every column flown at once.
        let steps: Vec<(usize, f64)> = (0..self.unknowns)
            .map(|c| {
                if c < first_node {
                    (0, 1e-6)
                } else {
                    let k = self.offset.iter().rposition(|&o| o <= c).expect("a node");
                    let j = self.slots[k][c - self.offset[k]];
                    (k + 1, if j % 4 < 2 { 1e-3 } else { 1e-6 * self.seg_len() / self.weight[j] })
                }
            })
            .collect();
        let mut launches = Vec::with_capacity(2 * self.unknowns);
        for (c, &(s, h)) in steps.iter().enumerate() {
            for side in [h, -h] {
                let mut a = u.to_vec();
                a[c] += side;
                launches.push(self.launch(s, self.start(&a, s, base)));
            }
        }
        let ends = self.fly(&launches);
        // The gaps' rows span segments: each column's change in them is its own segment's
        // arrivals against every other segment's at u.
        let at_u_ends: Vec<End> = if self.gaps.is_empty() { Vec::new() } else { self.fly(&self.launches_at(u, base)) };
        let gaps_at_u = if self.gaps.is_empty() { None } else { self.gap_rows(&self.arrivals(&at_u_ends, None)) };
        // Where one side's arrival crossed a node (no arrival in the segment), one-sided.
        let gap_col = |c: usize, s: usize, h: f64| -> Option<Vec<f64>> {
            let side = |e: &End| self.gap_rows(&self.arrivals(&at_u_ends, Some((s, e))));
            let (ga, gb, width) = match (side(&ends[2 * c]), side(&ends[2 * c + 1])) {
                (Some(a), Some(b)) => (a, b, 2.0 * h),
                (Some(a), None) => (a, gaps_at_u.clone()?, h),
                (None, Some(b)) => (gaps_at_u.clone()?, b, h),
                (None, None) => return None,
            };
            Some(ga.iter().zip(&gb).map(|(p, q)| (p - q) / width).collect())
        };
        let sides: Vec<(Option<Vec<f64>>, Option<Vec<f64>>)> = steps
            .par_iter()
            .enumerate()
            .map(|(c, &(s, _))| (self.rows(s, &ends[2 * c]), self.rows(s, &ends[2 * c + 1])))
            .collect();
        // Where one side changes the layout (an arrival across a node), the other side's
        // one-sided difference: its segment flown from u too (rare, so only those).
        let mut one_sided: Vec<usize> =
            (0..self.unknowns).filter(|&c| sides[c].0.is_some() != sides[c].1.is_some()).map(|c| steps[c].0).collect();
        one_sided.dedup();
        let at_u: Vec<(usize, Option<Vec<f64>>)> = {
            let from_u: Vec<Launch<f64>> = one_sided.iter().map(|&s| self.launch(s, self.start(u, s, base))).collect();
            one_sided.iter().zip(self.fly(&from_u)).map(|(&s, end)| (s, self.rows(s, &end))).collect()
        };
        let at = |s: usize| at_u.iter().find(|(t, _)| *t == s).and_then(|(_, r)| r.clone());
        let cols: Vec<Option<(usize, Vec<f64>)>> = sides
            .into_iter()
            .zip(&steps)
            .map(|((ra, rb), &(s, h))| {
                let (ra, rb, width) = match (ra, rb) {
                    (Some(ra), Some(rb)) => (ra, rb, 2.0 * h),
                    (Some(ra), None) => (ra, at(s)?, h),
                    (None, Some(rb)) => (at(s)?, rb, h),
                    (None, None) => return None,
                };
                (ra.len() == rb.len()).then_some(())?;
                Some((s, ra.iter().zip(&rb).map(|(p, q)| (p - q) / width).collect()))
            })
            .collect();
        let mut jac = DMatrix::<f64>::zeros(rows, self.unknowns);
        for (c, col) in cols.into_iter().enumerate() {
            let (s, v) = col?;
            // A column whose segment gives another layout's rows (see `residual`).
            if v.len() != layout[s + 1] - layout[s] {
                return None;
            }
            for (k, x) in v.into_iter().enumerate() {
                jac[(layout[s] + k, c)] = x;
            }
            if !self.gaps.is_empty() {
                for (k, x) in gap_col(c, s, steps[c].1)?.into_iter().enumerate() {
                    jac[(gap_row0 + k, c)] = x;
                }
            }
        }
        for (k, slots) in self.slots.iter().enumerate() {
            for (m, &j) in slots.iter().enumerate() {
                jac[(layout[k] + m, self.offset[k] + m)] -= self.weight[j];
            }
        }
        Some(jac)
    }

    /// The flight through the nodes in order, one outcome: each segment resumes from its
    /// node with the outcome so far, the cost accumulators carried from the segment before.
    fn chain<R: Recorder<f64>>(&self, u: &[f64], base: &[State<f64>], rec: &mut R) -> Outcome {
        let mut out = Outcome::new(self.n);
        let mut carried = (0.0, 0.0);
        for s in 0..self.segments() {
            let mut y = self.start(u, s, base);
            if s > 0 {
                y[C1] = carried.0;
                y[C2] = carried.1;
            }
            let (t0, active) = self.begins(s);
            let e = run(&self.dy, &self.pb.settings, y, t0, self.times.get(s).copied(), active, out, rec);
            carried = (e.y[C1], e.y[C2]);
            out = e.out;
            if s + 1 < self.segments() && out.status != Status::Timeout {
                return out;
            }
        }
        out
    }
}

impl Solution {
    /// The layout along the flight of `params` over `reference` (another problem over the
    /// same region, e.g. smoothed terrain, or this one): nodes every `segment_cells` grid
    /// cells of flight, none in the last half segment before the last arrival, each the
    /// reference's state there. `None` when the reference flight does not end with every
    /// vehicle arrived.
    pub fn along(reference: &Problem, params: &Params, segment_cells: f64) -> Option<Solution> {
        let n = reference.scenario.vehicles.len();
        let pb = reference;
        let cell = pb.terrain.dx.min(pb.terrain.dy);
        let dt = pb.settings.dt;
        let steps = ((segment_cells * cell / max_speed(pb)) / dt).round().max(1.0);
        let seg = steps * dt;
        let whole = evaluate_f64(pb, params);
        if whole.status != Status::Ok || !whole.arrived[..n].iter().all(|&a| a) {
            return None;
        }
        let last = whole.arrival[..n].iter().copied().fold(0.0, f64::max);
        let dy = Dynamics::<f64>::of(pb);
        let (mut times, mut nodes, mut flying) = (Vec::new(), Vec::new(), Vec::new());
        let mut y = initial_state::<f64>(&pb.geom, params, pb.form);
        let mut active = all_flying(n);
        let mut out = Outcome::new(n);
        let mut k = 1.0;
        while (k + 0.5) * seg < last {
            let e = run(&dy, &pb.settings, y, (k - 1.0) * seg, Some(k * seg), active, out, &mut ());
            if e.out.status != Status::Timeout {
                break;
            }
            // No node within a quarter segment of an arrival: there the arrival could move
            // across the node in a solve, changing the layout under it.
            if (0..n).all(|i| (whole.arrival[i] - k * seg).abs() > 0.25 * seg) {
                times.push(k * seg);
                nodes.push(e.y);
                flying.push(e.active);
            }
            // `Flight::resume` takes the outcome on (its Timeout status reset).
            (y, active, out) = (e.y, e.active, e.out);
            k += 1.0;
        }
        Some(Solution {
            params: *params,
            times,
            nodes,
            flying,
            outcome: whole,
            residual: f64::NAN,
            jacobian: None,
            free_shares: true,
            together: None,
        })
    }

    /// Newton on the matching conditions, the misses and (two or more vehicles) the
    /// transversality conditions over `pb`, from this solution's parameters and nodes, with
    /// Levenberg–Marquardt steps where the Newton direction gains nothing. `None` when it
    /// does not get below the acceptance.
    pub fn solve(&self, pb: &Problem, evals: &mut u64) -> Option<Solution> {
        self.solve_with(pb, evals, Effort::FOLLOW)
    }

    /// [`Solution::solve`] with the given effort.
    pub fn solve_with(&self, pb: &Problem, evals: &mut u64, effort: Effort) -> Option<Solution> {
        let n = pb.scenario.vehicles.len();
        let free = n > 1 && self.free_shares;
        let sys = System::new(pb, &self.params, self.times.clone(), self.flying.clone(), free, self.together);
        let base = &self.nodes;
        let mut u = sys.unknowns_of(self);
        let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let segs = sys.segments() as u64;
        *evals += 1;
        let mut r = sys.residual(&u, base)?;
        let mut at_jacobian: Vec<f64> = Vec::new();
        // The step u + scale·du is taken where its residual is below `gain` times the
        // current one.
        let take = |u: &mut Vec<f64>, r: &mut Vec<f64>, du: &DVector<f64>, scale: f64, gain: f64, evals: &mut u64| {
            let cand: Vec<f64> = u.iter().zip(du.iter()).map(|(a, d)| a + scale * d).collect();
            *evals += 1;
            match sys.residual(&cand, base) {
                Some(rc) if norm(&rc) < gain * norm(r) => {
                    (*u, *r) = (cand, rc);
                    true
                }
                _ => false,
            }
        };
        // The Jacobian held: the last solve's (the same layout, a nearby σ), then each one
        // taken. A chord step with it costs one pass over the segments, a new Jacobian about
        // two whole flights per node unknown; a new one is taken only where the chord step
        // does not halve the residual.
        let mut held: Option<(DMatrix<f64>, nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>)> = self
            .jacobian
            .as_deref()
            .filter(|j| j.nrows() == r.len() && j.ncols() == sys.unknowns)
            .map(|j| (j.clone(), j.clone().lu()));
        let mut jacobians = 0;
        while norm(&r) >= MS_TOL {
            if let Some((_, lu)) = &held {
                let rhs = DVector::from_vec(r.iter().map(|v| -v).collect());
                if lu.solve(&rhs).is_some_and(|du| take(&mut u, &mut r, &du, 1.0, 0.5, evals)) {
                    continue;
                }
            }
            let w = effort.window;
            if jacobians == effort.jacobians || (jacobians > w && norm(&r) > effort.gain * at_jacobian[jacobians - w]) {
                break;
            }
            at_jacobian.push(norm(&r));
            jacobians += 1;
            // Whole flights a Jacobian costs (with gaps, one more pass at the point).
            *evals += 2 * sys.unknowns as u64 / segs.max(1) + 1 + u64::from(!sys.gaps.is_empty());
            let jac = sys.jacobian(&u, base, r.len())?;
            let rhs = DVector::from_vec(r.iter().map(|v| -v).collect());
            let lu = jac.clone().lu();
            let du = match lu.solve(&rhs) {
                Some(d) => d,
                None => jac.clone().svd(true, true).solve(&rhs, 1e-14).ok()?,
            };
            let mut improved = false;
            let mut step = 1.0;
            for _ in 0..6 {
                if take(&mut u, &mut r, &du, step, 1.0, evals) {
                    improved = true;
                    break;
                }
                step *= 0.5;
            }
            // Where the Newton direction gains nothing, Levenberg–Marquardt steps, shorter
            // and turned towards the gradient as the damping grows.
            if !improved {
                let jtj = jac.transpose() * &jac;
                let g = jac.transpose() * &rhs;
                let mut mu = 1e-6;
                for _ in 0..8 {
                    let mut a = jtj.clone();
                    for d in 0..a.nrows() {
                        a[(d, d)] += mu * jtj[(d, d)].max(1e-12);
                    }
                    if a.cholesky().is_some_and(|c| take(&mut u, &mut r, &c.solve(&g), 1.0, 1.0, evals)) {
                        improved = true;
                        break;
                    }
                    mu *= 10.0;
                }
            }
            if !improved {
                break;
            }
            held = Some((jac, lu));
        }
        let residual = norm(&r);
        if residual >= ACCEPT {
            return None;
        }
        let params = sys.params(&u);
        let nodes: Vec<State<f64>> = (1..sys.segments()).map(|s| sys.start(&u, s, base)).collect();
        let outcome = sys.chain(&u, base, &mut ());
        Some(Solution {
            params,
            times: sys.times.clone(),
            nodes,
            flying: sys.flying.clone(),
            outcome,
            residual,
            jacobian: held.map(|(j, _)| std::sync::Arc::new(j)),
            free_shares: self.free_shares,
            together: sys.together,
        })
    }

    /// This layout with the shares held (`free: false`) or solved for with the
    /// transversality rows (`free: true`). Where the scenario has arrival gaps the shares
    /// are solved for either way (each gap's row takes one's freedom).
    pub fn with_free_shares(&self, free: bool) -> Solution {
        Solution { free_shares: free, together: None, jacobian: None, ..self.clone() }
    }

    /// This layout with the shares solved for and vehicles `pair` arriving together: the
    /// difference of their arrival times in place of the transversality row of the first of
    /// them to arrive. Where J's minimum along the hitting set is where two arrivals meet,
    /// J has a kink there and no stationary point: the transversality rows have no solution
    /// near, this system does. Where the pair arrives last that point is J's stationary
    /// point along the set where they meet (the other arrivals' rows are kept); the pair
    /// must arrive in one segment (else a solve fails at once).
    pub fn arriving_together(&self, pair: [usize; 2]) -> Solution {
        Solution { free_shares: true, together: Some(pair), jacobian: None, ..self.clone() }
    }

    /// The single shot of this solution's parameters over `pb` (whether the nodes are
    /// needed to fly it again).
    pub fn single_shot(&self, pb: &Problem) -> Outcome {
        evaluate_f64(pb, &self.params)
    }
}
