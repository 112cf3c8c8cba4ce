//! A scenario made ready to integrate: its terrain built (once, shared), model and form
//! chosen, integration settings, and the start geometry the parameters map through.

pub mod density;
pub mod params;
pub mod population;
pub mod value;

use std::path::Path;
use std::sync::Arc;

pub use params::{Params, StartGeometry};

use crate::error::{Error, Result};
use crate::scenario::{Form, Model, Scenario, Vehicle};
use crate::terrain::Terrain;

/// Command-line overrides of a scenario's choices.
#[derive(Clone, Copy, Debug, Default)]
pub struct Overrides {
    pub model: Option<Model>,
    pub form: Option<Form>,
    pub dt: Option<f64>,
}

/// Integration settings (from the scenario, overridable on the command line).
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub dt: f64,
    pub t_max: f64,
    pub capture_radius: f64,
    pub collision_radius: f64,
    /// The early stop of hopeless candidates (`kernel::prune`); `None` integrates every
    /// candidate to its end.
    pub prune: Option<Prune>,
}

/// A batch's early stop: a candidate stops (status `pruned`) once its selected cost so far,
/// c1 + `c2_weight`·c2, plus `rate[i]` times the range of any vehicle i still flying exceeds
/// `above`. With [`Prune::rates`] that sum is a lower bound on the GA's objective of the
/// finished flight, so a pruned candidate is one that would have ranked above `above`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prune {
    pub above: f64,
    pub c2_weight: f64,
    pub rate: [f64; crate::constants::MAX_VEHICLES],
}

impl Prune {
    /// Lower-bound rates of cost to go per unit of range: while vehicle i flies, the cost
    /// density (its time part shared by all) is at least the problem's least density L_min
    /// (`density::least_density`), and it flies at least (r − m)/V_i more seconds to arrive
    /// with miss m (its ground speed is at most its airspeed in both models); the GA charges
    /// a miss at ≥ 1 per unit, so with rate = L_min/V_i ≤ 1, cost so far + rate·r is below
    /// the objective. The 0.9 covers the B-spline's overshoot of the lowest sample and RK4's
    /// quadrature error.
    pub fn rates(pb: &Problem) -> [f64; crate::constants::MAX_VEHICLES] {
        let least = density::least_density(&pb.scenario, &pb.terrain).density.max(0.0);
        let mut rate = [0.0; crate::constants::MAX_VEHICLES];
        for (r, v) in rate.iter_mut().zip(&pb.scenario.vehicles) {
            *r = (0.9 * least / v.speed).min(1.0);
        }
        rate
    }
}

impl Settings {
    pub fn from_scenario(s: &Scenario) -> Self {
        Settings {
            dt: s.integration.dt,
            t_max: s.integration.t_max,
            capture_radius: s.integration.capture_radius,
            collision_radius: s.integration.collision_radius,
            prune: None,
        }
    }
}

/// A problem: cheap to clone (the terrain is shared), so the coarse GA step and every
/// continuation step are copies with other settings over the same grid.
#[derive(Clone, Debug)]
pub struct Problem {
    pub scenario: Scenario,
    pub terrain: Arc<Terrain>,
    pub model: Model,
    pub form: Form,
    pub settings: Settings,
    pub geom: StartGeometry,
}

impl Problem {
    pub fn load(path: &Path, o: Overrides) -> Result<Self> {
        Self::new(Scenario::load(path)?, o)
    }

    /// Builds the scenario's terrain and the problem over it.
    pub fn new(scenario: Scenario, o: Overrides) -> Result<Self> {
        let terrain = Arc::new(crate::terrain::build::build(&scenario)?);
        Self::on(scenario, terrain, o)
    }

    /// The problem of a scenario over a terrain already built. `h_ref = "min"` takes the
    /// grid's lowest height; a cost density that reaches zero on the grid is refused, one
    /// below the floor draws a warning (`density::check_density`).
    pub fn on(mut scenario: Scenario, terrain: Arc<Terrain>, o: Overrides) -> Result<Self> {
        if scenario.cost.h_ref_is_min {
            scenario.cost.h_ref = terrain.min_max().0;
        }
        density::check_density(&scenario, &terrain)?;
        Self::over(scenario, terrain, o)
    }

    /// The problem over a terrain whose cost density has been checked.
    fn over(scenario: Scenario, terrain: Arc<Terrain>, o: Overrides) -> Result<Self> {
        let model = o.model.unwrap_or(scenario.model);
        let form = o.form.unwrap_or(scenario.form);
        if form == Form::Paper && (model != Model::Simplified || scenario.vehicles.len() != 2) {
            return Err(Error::Unsupported {
                what: format!(
                    "--form paper with the {} model and {} vehicle(s)",
                    model.name(),
                    scenario.vehicles.len()
                ),
                fix: "the paper's 7-ODE form is the simplified model with two vehicles; use --form costate".into(),
            });
        }
        let mut settings = Settings::from_scenario(&scenario);
        if let Some(dt) = o.dt {
            if !(dt > 0.0 && dt <= 10.0) {
                return Err(Error::BadParameter {
                    name: "--dt".into(),
                    value: dt,
                    expected: "must lie in (0, 10] seconds".into(),
                });
            }
            if settings.t_max / dt > crate::scenario::MAX_STEPS {
                return Err(Error::BadParameter {
                    name: "--dt".into(),
                    value: dt,
                    expected: format!(
                        "integration.t_max = {} s would take {:.1e} steps; at most 1e8 are allowed (--dt ≥ {:.1e})",
                        settings.t_max,
                        settings.t_max / dt,
                        settings.t_max / crate::scenario::MAX_STEPS
                    ),
                });
            }
            if dt > settings.t_max {
                return Err(Error::BadParameter {
                    name: "--dt".into(),
                    value: dt,
                    expected: format!("is longer than integration.t_max = {} s: not one step fits", settings.t_max),
                });
            }
            settings.dt = dt;
        }
        let geom = StartGeometry::new(&scenario, &terrain, model)?;
        Ok(Problem { scenario, terrain, model, form, settings, geom })
    }

    /// One vehicle of this problem flying alone over the same grid, in the costate form
    /// (the paper's 7-ODE form is a two-vehicle form; PROBLEM.md §5), with no requirement
    /// that concerns other vehicles.
    pub fn alone(&self, i: usize) -> Result<Self> {
        let mut s = self.scenario.clone();
        let v: Vehicle = s.vehicles[i].clone();
        s.vehicles = vec![v];
        s.requirements.gaps.clear();
        s.requirements.orders.clear();
        let o = Overrides { model: Some(self.model), form: Some(Form::Costate), dt: None };
        // The same terrain and cost: checked when this problem was built.
        let mut pb = Self::over(s, self.terrain.clone(), o)?;
        pb.settings = self.settings;
        Ok(pb)
    }

    /// This problem over another grid of the same region (the roughness homotopy's smoothed
    /// copies): the start geometry is taken again. The cost density needs no new check: a
    /// Gaussian-smoothed grid lies between the heights of the one it smooths, and L is
    /// linear in the height.
    pub fn with_terrain(&self, terrain: Arc<Terrain>) -> Self {
        let mut q = self.clone();
        q.terrain = terrain;
        q.geom =
            StartGeometry::new(&q.scenario, &q.terrain, q.model).expect("the starts lie on the grid (checked at load)");
        q
    }

    /// This problem with its arrival gaps replaced by the orders they imply (each gap's pair
    /// arrives in the gap's order, at any interval): the plan the continuation in their
    /// seconds starts from (`search::gaps`).
    pub fn gaps_as_orders(&self) -> Self {
        let mut q = self.clone();
        let rq = &mut q.scenario.requirements;
        for g in std::mem::take(&mut rq.gaps) {
            let (early, late) = if g.seconds >= 0.0 { (g.first, g.then) } else { (g.then, g.first) };
            rq.orders.push(crate::scenario::Order { early, late });
        }
        q
    }

    /// This problem with its arrival gaps asked at `seconds` instead (one per gap, in order).
    pub fn with_gap_seconds(&self, seconds: &[f64]) -> Self {
        let mut q = self.clone();
        for (g, &s) in q.scenario.requirements.gaps.iter_mut().zip(seconds) {
            g.seconds = s;
        }
        q
    }

    /// This problem with another repulsion weight W (continuation), over the same grid. The
    /// start geometry is taken again: L0 holds the collision term, so the parameters map to
    /// H(0) = 0 at this W.
    pub fn with_w(&self, w: f64) -> Self {
        let mut q = self.clone();
        q.scenario.cost.w = w;
        q.geom =
            StartGeometry::new(&q.scenario, &q.terrain, q.model).expect("the starts lie on the grid (checked at load)");
        q
    }
}
