//! A plan's answer read back from its `result.json` (`noe eval --result`): the parameters,
//! and the multiple-shooting nodes where the answer flies through them (rough ground, where
//! the single shot of the parameters alone does not reproduce it), checked against the
//! scenario they are flown over.

use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};
use crate::kernel::{state::NS, Outcome};
use crate::problem::{Params, Problem};
use crate::scenario::Form;
use crate::search::multiple::Nodes;

/// A plan's answer as its result.json gives it.
#[derive(Clone, Debug)]
pub struct Answer {
    pub params: Params,
    pub nodes: Option<Nodes>,
}

impl Answer {
    /// The answer flown over `pb`: through its nodes where it has them, else its single shot
    /// (CPU, f64: what the plan reports).
    pub fn fly(&self, pb: &Problem) -> Outcome {
        match &self.nodes {
            Some(nodes) => nodes.outcome(pb, &self.params),
            None => crate::backend::cpu::evaluate_f64(pb, &self.params),
        }
    }

    /// That flight traced (every `every` steps, and every arrival).
    pub fn trace(&self, pb: &Problem, every: u64) -> Vec<crate::kernel::TracePoint> {
        match &self.nodes {
            Some(nodes) => nodes.trace(pb, &self.params, every),
            None => super::paths::trace(pb, &self.params, every),
        }
    }
}

/// Reads `path` (a `noe plan` result.json) for flying over `pb`: its `params` (`shares`,
/// `psi`) and its `multiple_shooting.nodes`, each checked (vehicle counts, the model and form
/// the plan ran with, finite numbers, increasing node times, a flying set that only loses
/// vehicles), with errors that name the field and the fix.
pub fn read_result(path: &Path, pb: &Problem) -> Result<Answer> {
    let text = crate::files::read_text(path, "result file")?;
    let bad = |message: String| Error::Input { path: path.to_path_buf(), message };
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| bad(format!("not JSON ({e}); give the result.json that `noe plan --out DIR` wrote")))?;
    let n = pb.scenario.vehicles.len();
    if let Some(theirs) = doc.get("scenario").and_then(Value::as_str).filter(|&s| s != pb.scenario.name) {
        return Err(bad(format!(
            "field `scenario` is \"{theirs}\": this is the plan of another scenario than \"{}\"; give the scenario it planned",
            pb.scenario.name
        )));
    }
    for (key, ours) in [("model", pb.model.name()), ("form", pb.form.name())] {
        match doc.get(key).and_then(Value::as_str) {
            Some(theirs) if theirs != ours => {
                return Err(bad(format!(
                    "field `{key}` is \"{theirs}\", but the scenario is flown as \"{ours}\": pass --{key} {theirs}, as the plan ran"
                )))
            }
            _ => {}
        }
    }
    let numbers = |key: &str, want: usize| -> Result<Vec<f64>> {
        let v = doc.get("params").and_then(|p| p.get(key)).and_then(Value::as_array).ok_or_else(|| {
            bad(format!("field `params.{key}` is missing: give the result.json that `noe plan --out DIR` wrote"))
        })?;
        let xs: Vec<f64> = v.iter().filter_map(Value::as_f64).filter(|x| x.is_finite()).collect();
        if xs.len() != v.len() || xs.len() != want {
            return Err(bad(format!(
                "field `params.{key}` has {} entries, not {want} finite numbers: the scenario has {n} vehicle(s); give the result of a plan of this scenario",
                v.len()
            )));
        }
        Ok(xs)
    };
    let (shares, psi) = (numbers("shares", n)?, numbers("psi", n)?);
    let params = Params::new(&shares[..n - 1], &psi);
    params.validate().map_err(|e| bad(format!("field `params`: {e}")))?;
    let nodes = match doc.get("multiple_shooting").and_then(|m| m.get("nodes")) {
        None | Some(Value::Null) => None,
        Some(v) => {
            let nodes: Nodes = serde_json::from_value(v.clone()).map_err(|e| {
                bad(format!("field `multiple_shooting.nodes` is not a node list ({e}); give the result.json that `noe plan --out DIR` wrote"))
            })?;
            check_nodes(&nodes, pb).map_err(|m| bad(format!("field `multiple_shooting.nodes`: {m}")))?;
            Some(nodes)
        }
    };
    if nodes.is_some() && pb.form != Form::Costate {
        return Err(bad(
            "field `multiple_shooting.nodes` holds costate-form states: fly it in the costate form (drop --form paper)"
                .into(),
        ));
    }
    Ok(Answer { params, nodes })
}

/// Why nodes cannot be flown over `pb`, if they cannot.
fn check_nodes(nodes: &Nodes, pb: &Problem) -> std::result::Result<(), String> {
    let n = pb.scenario.vehicles.len();
    let m = nodes.times.len();
    if nodes.states.len() != m || nodes.flying.len() != m {
        return Err(format!(
            "{m} node times but {} states and {} flying sets: one of each per node",
            nodes.states.len(),
            nodes.flying.len()
        ));
    }
    let t_max = pb.settings.t_max;
    let mut before = 0.0;
    for (k, &t) in nodes.times.iter().enumerate() {
        if !(t.is_finite() && t > before && t < t_max) {
            return Err(format!("time {k} = {t}: node times increase from 0 and stay below t_max = {t_max} s"));
        }
        before = t;
    }
    let mut flew = vec![true; n];
    for (k, (y, f)) in nodes.states.iter().zip(&nodes.flying).enumerate() {
        if y.len() != NS || !y.iter().all(|v| v.is_finite()) {
            return Err(format!("state {k} has {} entries: {NS} finite numbers each", y.len()));
        }
        if f.len() != n {
            return Err(format!("flying set {k} has {} entries: the scenario has {n} vehicle(s)", f.len()));
        }
        if !f.iter().any(|&v| v) || f.iter().zip(&flew).any(|(&now, &then)| now && !then) {
            return Err(format!(
                "flying set {k} = {f:?}: some vehicle flies at every node, and an arrived vehicle does not fly again"
            ));
        }
        flew.clone_from(f);
    }
    Ok(())
}
