//! A scenario made ready to integrate: terrain built, model and form chosen, start geometry.

use std::path::Path;

use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::extremal::Settings;
use crate::params::StartGeometry;
use crate::real::Real;
use crate::scenario::{Form, Model, Scenario};
use crate::terrain::Terrain;

/// Command-line overrides of a scenario's choices.
#[derive(Clone, Copy, Debug, Default)]
pub struct Overrides {
    pub model: Option<Model>,
    pub form: Option<Form>,
    pub dt: Option<f64>,
}

#[derive(Clone, Debug)]
pub struct Problem {
    pub scenario: Scenario,
    pub terrain: Terrain,
    pub model: Model,
    pub form: Form,
    pub settings: Settings,
    pub geom: StartGeometry,
}

impl Problem {
    pub fn load(path: &Path, o: Overrides) -> Result<Self> {
        Self::new(Scenario::load(path)?, o)
    }

    pub fn new(scenario: Scenario, o: Overrides) -> Result<Self> {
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
        let terrain = scenario.build_terrain()?;
        let geom = StartGeometry::new(&scenario, &terrain, model)?;
        Ok(Problem { scenario, terrain, model, form, settings, geom })
    }

    pub fn dynamics<T: Real>(&self) -> Dynamics<'_, T> {
        Dynamics::new(&self.scenario, &self.terrain, self.model, self.form)
    }
}
