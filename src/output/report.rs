//! Outputs of `noe plan` and `noe eval`: result.json for machines, trajectories.csv and
//! .geojson for tools (QGIS), and the plot for people ([`super::plot`]).

use std::path::Path;

use serde_json::json;

use super::paths::{trace_plan, Path2};
use crate::error::{Error, Result};
use crate::files::{write_atomic, OutputSet};
use crate::kernel::{Outcome, TracePoint};
use crate::problem::{Params, Problem};
use crate::search::{Plan, Select};

/// One row of a trajectory CSV.
#[derive(serde::Serialize)]
struct Row<'a> {
    t: f64,
    vehicle: &'a str,
    x: f64,
    y: f64,
    h: f64,
    psi: f64,
}

/// A trajectory as CSV (t, vehicle name, x, y, h, psi), written whole.
pub fn write_csv(path: &Path, pb: &Problem, points: &[TracePoint]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for q in points {
        let row = Row { t: q.t, vehicle: &pb.scenario.vehicles[q.vehicle].name, x: q.x, y: q.y, h: q.h, psi: q.psi };
        w.serialize(row).map_err(|e| Error::Write { path: path.to_path_buf(), err: std::io::Error::other(e) })?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Write { path: path.to_path_buf(), err: e.into_error() })?;
    write_atomic(path, &bytes)
}

/// GeoJSON, one LineString per path with its properties. On georeferenced terrain the
/// coordinates are [lon, lat, h in metres] (RFC 7946), or [easting, northing, h in metres]
/// with a `crs` member naming the CRS when the DEM's projection cannot be inverted; on
/// synthetic terrain they are the local frame's [east y, north x, h] in the scenario's unit.
pub fn write_geojson(path: &Path, pb: &Problem, paths: &[Path2]) -> Result<()> {
    let frame = pb.terrain.frame.as_ref();
    let unit = pb.scenario.unit_m();
    let coords = |q: &TracePoint| -> [f64; 3] {
        match frame {
            Some(f) => {
                let [a, b] = f.to_output(q.x, q.y);
                [a, b, q.h * unit]
            }
            None => [q.y, q.x, q.h],
        }
    };
    let feats: Vec<serde_json::Value> = paths
        .iter()
        .map(|p| {
            serde_json::json!({
                "type": "Feature",
                "properties": {
                    "vehicle": p.vehicle + 1,
                    "name": pb.scenario.vehicles[p.vehicle].name,
                    "kind": if p.alone { "alone" } else { "coordinated" },
                    "arrival_s": p.arrival,
                    "units": if frame.is_some() { "m" } else { pb.scenario.units.as_str() },
                },
                "geometry": {
                    "type": "LineString",
                    "coordinates": p.points.iter().map(coords).collect::<Vec<_>>(),
                },
            })
        })
        .collect();
    let mut doc = serde_json::json!({
        "type": "FeatureCollection",
        "name": pb.scenario.name,
        "features": feats,
    });
    match frame {
        Some(f) => {
            let crs = f.output_crs();
            doc["coordinate_system"] = serde_json::json!(crs.describe());
            if crs != crate::geo::Crs::Geographic {
                if let Some(urn) = crs.urn() {
                    doc["crs"] = serde_json::json!({"type": "name", "properties": {"name": urn}});
                }
            }
        }
        None => {
            doc["coordinate_system"] = serde_json::json!(format!(
                "local level frame of the scenario (synthetic terrain): [east y, north x, height] in {}",
                pb.scenario.units
            ));
        }
    }
    write_atomic(path, serde_json::to_string_pretty(&doc).unwrap_or_default().as_bytes())
}

/// A finite number, or JSON null.
fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// A candidate's parameters as JSON: every vehicle's share and heading (radians), and for
/// one or two vehicles also the paper's names (s, psi1, psi2, lambda_x1).
pub fn params_json(pb: &Problem, p: &Params) -> serde_json::Value {
    let n = p.n;
    let mut v = json!({
        "shares": p.all_shares(),
        "psi": &p.psi[..n],
    });
    if n <= 2 {
        v["s"] = json!(p.s());
        v["psi1"] = json!(p.psi[0]);
        v["psi2"] = if n > 1 { json!(p.psi[1]) } else { serde_json::Value::Null };
        v["lambda_x1"] = json!(pb.geom.lambda_x1(p));
    }
    v
}

/// The Hamiltonian of the vehicles still flying after each arrival (n − 1 values).
fn h_after_json(o: &Outcome) -> Vec<serde_json::Value> {
    o.h_after[..o.n.saturating_sub(1)].iter().map(|&h| finite(h)).collect()
}

/// One candidate's outcome as JSON (`noe eval`'s line).
pub fn outcome_json(
    pb: &Problem,
    p: &Params,
    o: &Outcome,
    backend: &str,
    adapter: &str,
    precision: &str,
) -> serde_json::Value {
    let n = o.n;
    json!({
        "params": params_json(pb, p),
        "h_after_arrivals": h_after_json(o),
        "status": o.status.name(),
        "arrival_s": &o.arrival[..n],
        "arrived": &o.arrived[..n],
        "miss": &o.miss[..n],
        "min_separation": finite(o.min_separation),
        "c1": o.c1,
        "c2": o.c2,
        "J": o.c1 + o.c2,
        "final": &o.final_pos[..n],
        "path_length": &o.path_length[..n],
        "h_after_first_arrival": finite(o.h_after_first_arrival),
        "steps": o.steps,
        "model": pb.model.name(),
        "form": pb.form.name(),
        "precision": precision,
        "backend": backend,
        "adapter": adapter,
    })
}

/// The files `noe plan` writes into its --out directory.
pub const PLAN_FILES: &[&str] = &[
    "result.json",
    "trajectories.csv",
    "trajectories.geojson",
    "plot.svg",
    "plot.png",
    "value-1.png",
    "value-2.png",
    "value-3.png",
    "value-4.png",
    "value-5.png",
    "value-6.png",
    "value-7.png",
    "value-8.png",
];

/// What a plan's outputs are made from.
pub struct PlanReport<'a> {
    pub pb: &'a Problem,
    pub plan: &'a Plan,
    /// Each vehicle alone: its problem and plan.
    pub alone: &'a [(Problem, Plan)],
    /// Each vehicle's value function, and the seconds fast marching took for all.
    pub fields: &'a [crate::problem::value::ValueField],
    pub fmm_seconds: f64,
    /// Wall seconds of the alone paths.
    pub alone_seconds: f64,
    /// Whether the GA started from the value functions' seed.
    pub value_seeded: bool,
    pub backend: &'a str,
    pub adapter: String,
    pub seed: u64,
    pub select: Select,
    pub seconds: f64,
    /// RK4 steps of all candidates the run integrated (alone paths, GA, screen, polish).
    pub candidate_steps: u64,
    /// The GA's population, and the mean flight's steps it was sized from (`None`: given by
    /// --population).
    pub population: usize,
    pub mean_flight_steps: Option<f64>,
    /// The GA's step factor (`--ga-coarsen`, or `search::budget::coarsening`).
    pub ga_coarsen: u32,
}

/// What [`write_plan`] made, beside the files: the summary for stdout.
pub struct Written {
    pub summary: String,
}

/// Writes a plan's outputs into the output set (committed by the caller).
pub fn write_plan(set: &OutputSet, r: &PlanReport) -> Result<Written> {
    use std::fmt::Write as _;
    let (pb, result) = (r.pb, r.plan);
    let o = &result.outcome;
    let n = o.n;
    let names: Vec<&str> = pb.scenario.vehicles.iter().map(|v| v.name.as_str()).collect();
    let mut paths = Vec::new();
    let pts = trace_plan(pb, result, 5);
    for i in 0..n {
        paths.push(Path2 {
            vehicle: i,
            alone: false,
            arrival: o.arrival[i],
            points: pts.iter().filter(|q| q.vehicle == i).copied().collect(),
        });
    }
    for (i, (single, a)) in r.alone.iter().enumerate() {
        let mut p = trace_plan(single, a, 5);
        for q in &mut p {
            q.vehicle = i;
        }
        paths.push(Path2 { vehicle: i, alone: true, arrival: a.outcome.arrival[0], points: p });
    }
    write_csv(&set.path("trajectories.csv"), pb, &pts)?;
    write_geojson(&set.path("trajectories.geojson"), pb, &paths)?;
    let mut legend = vec![format!("{} ({}, {})", pb.scenario.name, pb.model.name(), r.backend)];
    if n > 1 {
        legend.push(format!("min separation {:.1} {}", o.min_separation, pb.scenario.units));
    }
    legend.push(if result.feasible { "feasible".into() } else { "NOT feasible".into() });
    // The plot and each vehicle's value map are rendered side by side (each is one thread's
    // rasterisation; together most of the outputs' time).
    let (plot, values) = rayon::join(
        || super::plot::write_plot(&set.path("plot.svg"), pb, &paths, &legend),
        || {
            use rayon::prelude::*;
            r.fields.par_iter().enumerate().try_for_each(|(i, f)| {
                super::plot::write_value_plot(&set.path(&format!("value-{}.png", i + 1)), pb, f, i, &paths)
            })
        },
    );
    plot?;
    values?;
    let miss_ok = pb.scenario.requirements.miss;
    // An alone path counts as arrived only when it reached its target (miss within the
    // requirement); else it has no arrival time.
    let alone_arrived = |a: &Plan| a.outcome.arrived[0] && a.outcome.miss[0] <= miss_ok;
    let vehicles: Vec<serde_json::Value> = (0..n)
        .map(|i| {
            let v = &pb.scenario.vehicles[i];
            let alone = r.alone.get(i).map(|(_, a)| a);
            json!({
                "name": names[i],
                "arrival_s": o.arrival[i],
                "miss": o.miss[i],
                "arrived": o.arrived[i],
                "alone_arrived": alone.map(alone_arrived),
                "alone_arrival_s": alone.filter(|a| alone_arrived(a)).map(|a| a.outcome.arrival[0]),
                "alone_miss": alone.map(|a| a.outcome.miss[0]),
                "alone_c1": alone.map(|a| a.outcome.c1),
                "value_at_start": r.fields.get(i).map(|f| finite(f.at(v.start[0], v.start[1]))),
                "path_length": o.path_length[i],
            })
        })
        .collect();
    let doc = json!({
        "scenario": pb.scenario.name,
        "model": pb.model.name(),
        "form": pb.form.name(),
        "backend": r.backend,
        "adapter": r.adapter,
        "seed": r.seed,
        "params": params_json(pb, &result.params),
        "requirements": &pb.scenario.requirements,
        "h_after_arrivals": h_after_json(o),
        "cost": {
            "K": pb.scenario.cost.k,
            "W": pb.scenario.cost.w,
            "h_ref": pb.scenario.cost.h_ref,
            "h_ref_is_min": pb.scenario.cost.h_ref_is_min,
            "h_scale": pb.scenario.cost.h_scale,
            "least_density": crate::problem::density::least_density(&pb.scenario, &pb.terrain).density,
        },
        "vehicles": vehicles,
        "min_separation": finite(o.min_separation),
        "c1": o.c1,
        "c2": o.c2,
        "J": o.c1 + o.c2,
        "h_after_first_arrival": finite(o.h_after_first_arrival),
        "status": o.status.name(),
        "select": r.select,
        "evaluations": result.evaluations,
        "candidate_steps": r.candidate_steps,
        "pruned": result.pruned,
        "population": r.population,
        "population_sized_from_mean_flight_steps": r.mean_flight_steps,
        "ga_coarsen": r.ga_coarsen,
        "value_seeded": r.value_seeded,
        "fast_marching_seconds": r.fmm_seconds,
        "phase_seconds": {
            "ga": result.phases.ga,
            "screen": result.phases.screen,
            "polish": result.phases.polish,
            "homotopy": result.phases.homotopy,
            "alone": r.alone_seconds,
        },
        "stopped": &result.stopped,
        "smoothing": pb.scenario.smoothing,
        "smoothing_reached": result.smoothing_reached.map(|r| match r {
            Some(extra) => json!({ "extra_sigma": extra, "on_scenario_terrain": extra == 0.0 }),
            None => json!({ "extra_sigma": null, "on_scenario_terrain": false }),
        }),
        "multiple_shooting": result.nodes.as_ref().map(|nd| json!({
            "segments": nd.times.len() + 1,
            "node_times": &nd.times,
            "nodes": nd,
            "note": "the answer flies through these nodes; the single shot of params alone does not reproduce it over this terrain (`noe eval SCENARIO --result result.json` flies it through them)",
        })),
        "alone_multiple_shooting": r.alone.iter().map(|(_, a)| a.nodes.as_ref().map(|nd| nd.times.len() + 1)).collect::<Vec<_>>(),
        "seconds": r.seconds,
        "feasible": result.feasible,
    });
    write_atomic(&set.path("result.json"), serde_json::to_string_pretty(&doc).unwrap_or_default().as_bytes())?;
    let mut s = String::new();
    let _ = writeln!(s, "{:<12} {:>10} {:>10} {:>12}", "vehicle", "arrival s", "miss", "alone s");
    for i in 0..n {
        let al = match r.alone.get(i) {
            Some((_, a)) if alone_arrived(a) => format!("{:.2}", a.outcome.arrival[0]),
            Some((_, a)) => format!("miss {:.0}", a.outcome.miss[0]),
            None => "-".into(),
        };
        let _ = writeln!(s, "{:<12} {:>10.3} {:>10.3} {:>12}", names[i], o.arrival[i], o.miss[i], al);
    }
    for why in &result.stopped {
        let _ = writeln!(s, "note: {why}");
    }
    match result.smoothing_reached {
        Some(Some(x)) if x > 0.0 => {
            let _ = writeln!(
                s,
                "note: the roughness homotopy reached terrain smoothed by σ = {x:.1} {} more than the scenario's, not the scenario's own terrain",
                pb.scenario.units
            );
        }
        Some(None) => {
            let _ = writeln!(s, "note: the roughness homotopy found no plan even over its coarsest smoothed terrain");
        }
        Some(Some(_)) if result.nodes.is_some() => {
            let nd = result.nodes.as_ref().map_or(0, |nd| nd.times.len() + 1);
            let _ = writeln!(
                s,
                "note: solved over the scenario's terrain by multiple shooting ({nd} segments); result.json has the nodes (`noe eval --result` flies them)"
            );
        }
        _ => {}
    }
    if n > 1 {
        let _ = writeln!(
            s,
            "min separation {:.2} {}   c1 {:.4}   c2 {:.4}   J {:.4}",
            o.min_separation,
            pb.scenario.units,
            o.c1,
            o.c2,
            o.c1 + o.c2
        );
    }
    let sized = match r.mean_flight_steps {
        Some(m) => format!("sized from {m:.0} steps a flight"),
        None => "--population".to_string(),
    };
    let _ = writeln!(
        s,
        "{} evaluations (population {}, {sized}) in {:.1} s on {}",
        result.evaluations, r.population, r.seconds, r.adapter
    );
    Ok(Written { summary: s })
}
