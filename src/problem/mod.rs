//! A scenario made ready to integrate: its terrain built (once, shared), model and form
//! chosen, integration settings, and the start geometry the parameters map through.

pub mod params;
pub mod population;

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
}

impl Settings {
    pub fn from_scenario(s: &Scenario) -> Self {
        Settings {
            dt: s.integration.dt,
            t_max: s.integration.t_max,
            capture_radius: s.integration.capture_radius,
            collision_radius: s.integration.collision_radius,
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

    /// The problem of a scenario over a terrain already built.
    pub fn on(scenario: Scenario, terrain: Arc<Terrain>, o: Overrides) -> Result<Self> {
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
                    name: "--dt",
                    value: dt,
                    expected: "must lie in (0, 10] seconds".into(),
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
        s.requirements.arrival_gap = None;
        s.requirements.second_no_later = false;
        let o = Overrides { model: Some(self.model), form: Some(Form::Costate), dt: None };
        let mut pb = Self::on(s, self.terrain.clone(), o)?;
        pb.settings = self.settings;
        Ok(pb)
    }

    /// This problem with another repulsion weight W (continuation), over the same grid. The
    /// start geometry is taken again: L0 holds the collision term, so the parameters map to
    /// H(0) = 0 at this W.
    pub fn with_w(&self, w: f64) -> Self {
        let mut q = self.clone();
        q.scenario.cost.w = w;
        q.geom = StartGeometry::new(&q.scenario, &q.terrain, q.model).expect("the starts lie on the grid (checked at load)");
        q
    }
}
