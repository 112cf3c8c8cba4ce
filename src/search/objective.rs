//! The cost of PROBLEM.md §8 and the scenario's requirements, in one place: what `--select`
//! minimises ([`selected_cost`]), how far an outcome falls short of the inequalities
//! ([`shortfalls`]), whether it is feasible ([`feasible`]), the GA's ranking ([`objective`])
//! and the polish's charged cost ([`charged_cost`]).

use crate::kernel::{Outcome, Status};
use crate::problem::Problem;
use crate::scenario::GAP_TOLERANCE;

/// How the answer is chosen among feasible hitting extremals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Select {
    /// As the paper (§8): lowest c1 = ∫(1−K) + K Σ f̂ dt.
    Paper,
    /// Lowest J = c1 + c2, the optimum of the optimal-control problem.
    Cost,
}

/// How far an outcome falls short of the required minimum separation (length units; 0 when
/// met, and for one vehicle).
pub fn separation_shortfall(pb: &Problem, o: &Outcome) -> f64 {
    if o.n < 2 {
        return 0.0;
    }
    (pb.scenario.requirements.min_separation - o.min_separation).max(0.0)
}

/// How late each required arrival order is (seconds, 0 when met), in the scenario's order.
pub fn lateness<'a>(pb: &'a Problem, o: &'a Outcome) -> impl Iterator<Item = f64> + 'a {
    pb.scenario.requirements.orders.iter().map(|r| (o.arrival[r.early] - o.arrival[r.late]).max(0.0))
}

/// How far each coordinated arrival's gap is off (seconds, signed).
pub fn gap_errors<'a>(pb: &'a Problem, o: &'a Outcome) -> impl Iterator<Item = f64> + 'a {
    pb.scenario.requirements.gaps.iter().map(|g| o.arrival[g.then] - o.arrival[g.first] - g.seconds)
}

/// The objective the GA ranks by: misses (linear plus a small quadratic part), the
/// separation shortfall, coordinated-arrival and ordering terms, plus the selected cost.
/// Outcomes that did not arrive get a large constant plus their misses, so the GA still sees
/// a slope; pruned ones (`kernel::prune`) get ∞.
pub fn objective(pb: &Problem, o: &Outcome, select: Select) -> f64 {
    let n = o.n;
    let misses: f64 = o.miss[..n].iter().sum();
    // A pruned flight ranks below every finished one (its cost passed the threshold).
    if o.status == Status::Pruned {
        return f64::INFINITY;
    }
    if o.status != Status::Ok {
        return 1e6 + misses;
    }
    // Misses enter linearly (an exact penalty: 1 per length unit is far above what a unit
    // of miss is worth in c1 or J, ~1/V), so near the hitting set the GA ranks by the cost
    // itself rather than by which candidate comes closest; the quadratic part keeps far
    // misses, which cut the flight short and so carry a small cost, ranked last.
    let mut f: f64 = o.miss[..n].iter().map(|m| m + 0.01 * m * m).sum();
    if n > 1 {
        let short = separation_shortfall(pb, o);
        f += 100.0 * short * short;
        for g in gap_errors(pb, o) {
            f += 1e4 * g * g;
        }
        for late in lateness(pb, o) {
            f += 1e4 * late * late;
        }
    }
    f + selected_cost(o, select)
}

/// Whether an outcome meets the scenario's requirements (§8).
pub fn feasible(pb: &Problem, o: &Outcome) -> bool {
    let rq = &pb.scenario.requirements;
    let n = o.n;
    o.status == Status::Ok
        && o.miss[..n].iter().all(|&m| m <= rq.miss)
        && (n < 2 || o.min_separation >= rq.min_separation)
        && gap_errors(pb, o).all(|g| g.abs() <= GAP_TOLERANCE)
        && lateness(pb, o).all(|l| l <= 0.0)
}

/// The cost `--select` minimises, as §8 defines it (no penalties).
pub fn selected_cost(o: &Outcome, select: Select) -> f64 {
    match select {
        Select::Paper => o.c1,
        Select::Cost => o.c1 + o.c2,
    }
}

/// The selected cost with inactive inequalities charged quadratically (1e4 per ft² or s²).
pub fn charged_cost(pb: &Problem, o: &Outcome, select: Select) -> f64 {
    let short = separation_shortfall(pb, o);
    let late: f64 = lateness(pb, o).map(|l| l * l).sum();
    selected_cost(o, select) + 1e4 * (short * short + late)
}
