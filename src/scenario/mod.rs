//! Scenarios: the TOML files in `scenarios/`, read strictly (unknown keys and out-of-range
//! values are errors that name the key and the allowed range), then validated into typed form.

use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use crate::constants::MAX_VEHICLES;
use crate::error::{Error, Result};
use crate::geo::Crs;

/// Most RK4 steps a flight may take (t_max / dt), for the scenario's dt and `--dt` alike.
pub const MAX_STEPS: f64 = 1e8;

/// Most samples per side of a terrain grid (+2 padding): WebGPU's guaranteed
/// max_texture_dimension_2d, so one grid serves the GPU and the CPU alike.
pub const MAX_GRID_SIDE: usize = 8192 - 2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// Local level kinematics, ẋ = V cos ψ, ẏ = V sin ψ (paper eqs 3–6).
    Simplified,
    /// Velocity in the terrain's tangent plane (paper eqs 1–2, 24–26).
    Ltp,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Form {
    /// State (x, y, λx, λy) per vehicle, headings from the minimum principle (the reference).
    Costate,
    /// The paper's reduced 7-ODE form (simplified model, two vehicles), singular at cos ψ1 = 0.
    Paper,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Simplified => "simplified",
            Model::Ltp => "ltp",
        }
    }
}
impl Form {
    pub fn name(self) -> &'static str {
        match self {
            Form::Costate => "costate",
            Form::Paper => "paper",
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    description: Option<String>,
    units: Option<String>,
    model: Option<Model>,
    form: Option<Form>,
    cost: RawCost,
    integration: Option<RawIntegration>,
    requirements: Option<RawRequirements>,
    terrain: RawTerrain,
    vehicles: Vec<RawVehicle>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCost {
    #[serde(rename = "K")]
    k: f64,
    #[serde(rename = "W")]
    w: f64,
    h_ref: Option<RawHeight>,
    h_scale: Option<f64>,
}

/// A height, or a word for one (`h_ref = "min"`).
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum RawHeight {
    Value(f64),
    Word(String),
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntegration {
    dt: Option<f64>,
    t_max: Option<f64>,
    capture_radius: Option<f64>,
    collision_radius: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRequirements {
    min_separation: Option<f64>,
    miss: Option<f64>,
    arrival_gap: Option<f64>,
    second_no_later: Option<bool>,
    /// [[i, j, g], …]: vehicle j arrives g seconds after vehicle i (1-based).
    arrival_gaps: Option<Vec<(i64, i64, f64)>>,
    /// [[i, j], …]: vehicle i arrives no later than vehicle j (1-based).
    no_later_than: Option<Vec<(i64, i64)>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHill {
    x: f64,
    y: f64,
    height: f64,
    sigma: Option<f64>,
    sigma_x: Option<f64>,
    sigma_y: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerrain {
    kind: String,
    /// Grid spacing in the scenario's unit (`resolution` is the same key).
    #[serde(alias = "resolution")]
    spacing: Option<f64>,
    /// Gaussian smoothing of the resampled grid: σ in the scenario's unit (0: none).
    smoothing: Option<f64>,
    margin: Option<f64>,
    h0: Option<f64>,
    gx: Option<f64>,
    gy: Option<f64>,
    #[serde(default)]
    hills: Vec<RawHill>,
    /// Explicit region [x_min, x_max, y_min, y_max] instead of the starts and targets ± margin.
    extent: Option<[f64; 4]>,
    /// kind = "file": the DEM, and the local origin as a geographic point [lat, lon] or a
    /// point [easting, northing] of the DEM's projected CRS.
    file: Option<String>,
    origin: Option<[f64; 2]>,
    origin_projected: Option<[f64; 2]>,
    /// The DEM's CRS as "EPSG:n", for files that carry none (ESRI grids) or to override it.
    crs: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    name: Option<String>,
    start: [f64; 2],
    target: [f64; 2],
    speed: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Vehicle {
    pub name: String,
    pub start: [f64; 2],
    pub target: [f64; 2],
    pub speed: f64,
}

impl Vehicle {
    /// Straight-line lower bound on the flight time.
    pub fn straight_time(&self) -> f64 {
        let (dx, dy) = (self.target[0] - self.start[0], self.target[1] - self.start[1]);
        dx.hypot(dy) / self.speed
    }
}

/// The cost of PROBLEM.md §3: L = (1−K) + K Σ f̂ + W Σ 1/d, with f̂ = (h − h_ref)/h_scale the
/// masking height: how far a vehicle flies above the reference height, in units of h_scale.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Cost {
    pub k: f64,
    pub w: f64,
    /// The reference height (the scenario's unit); with `h_ref = "min"` the lowest height of
    /// the terrain grid, set when the problem is built over it.
    pub h_ref: f64,
    /// `h_ref = "min"`: the reference is the grid's lowest height.
    pub h_ref_is_min: bool,
    pub h_scale: f64,
}

impl Cost {
    /// The cost density of one vehicle alone at height h: (1 − K) + K (h − h_ref)/h_scale.
    pub fn density(&self, h: f64) -> f64 {
        (1.0 - self.k) + self.k * (h - self.h_ref) / self.h_scale
    }
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Integration {
    pub dt: f64,
    pub t_max: f64,
    pub capture_radius: f64,
    pub collision_radius: f64,
}

/// A coordinated arrival: vehicle `then` arrives `seconds` after vehicle `first` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Gap {
    pub first: usize,
    pub then: usize,
    pub seconds: f64,
}

/// An arrival order: vehicle `early` arrives no later than vehicle `late` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Order {
    pub early: usize,
    pub late: usize,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Requirements {
    /// Required minimum separation of every pair for a feasible answer.
    pub min_separation: f64,
    /// Largest miss distance that counts as reaching a target.
    pub miss: f64,
    /// Coordinated arrivals (`arrival_gaps`; `arrival_gap = g` is [[1, 2, g]]), each met to
    /// within [`GAP_TOLERANCE`].
    pub gaps: Vec<Gap>,
    /// Arrival orders (`no_later_than`; `second_no_later = true` is [[2, 1]]).
    pub orders: Vec<Order>,
}

/// How closely a coordinated arrival's gap must be met (seconds).
pub const GAP_TOLERANCE: f64 = 0.02;

#[derive(Clone, Debug)]
pub enum TerrainSpec {
    Flat,
    Plane {
        h0: f64,
        gx: f64,
        gy: f64,
    },
    Hills(Vec<Hill>),
    /// A DEM resampled into the local frame about its origin.
    File {
        path: PathBuf,
        origin: Origin,
        crs: Option<Crs>,
    },
}

/// Where the local frame's (0, 0) lies on a DEM.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Origin {
    /// [lat, lon] in degrees (a geographic or UTM DEM).
    Geographic([f64; 2]),
    /// [easting, northing] in the DEM's projected metres.
    Projected([f64; 2]),
}

#[derive(Clone, Copy, Debug)]
pub struct Hill {
    pub x: f64,
    pub y: f64,
    pub height: f64,
    pub sigma_x: f64,
    pub sigma_y: f64,
}

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub path: PathBuf,
    pub name: String,
    pub description: String,
    pub units: String,
    pub model: Model,
    pub form: Form,
    pub cost: Cost,
    pub integration: Integration,
    pub requirements: Requirements,
    pub terrain_spec: TerrainSpec,
    pub spacing: f64,
    /// Gaussian σ applied to the grid (scenario unit; 0: none).
    pub smoothing: f64,
    pub margin: f64,
    pub extent: Option<[f64; 4]>,
    pub vehicles: Vec<Vehicle>,
}

struct Check<'a> {
    path: &'a Path,
}

impl Check<'_> {
    fn range(&self, key: &str, v: f64, ok: bool, expected: &str) -> Result<f64> {
        if ok && v.is_finite() {
            Ok(v)
        } else {
            Err(Error::OutOfRange {
                path: self.path.to_path_buf(),
                key: key.to_string(),
                value: format!("{v}"),
                expected: expected.to_string(),
            })
        }
    }
    fn msg(&self, m: impl Into<String>) -> Error {
        Error::Scenario { path: self.path.to_path_buf(), message: m.into() }
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::files::read_text(path, "scenario")?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; `path` is used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let raw: RawScenario = toml::from_str(text)
            .map_err(|e| Error::Scenario { path: path.to_path_buf(), message: e.to_string().trim_end().to_string() })?;
        let c = Check { path };
        if let Some(e) = raw.terrain.extent {
            for v in e {
                c.range("terrain.extent", v, true, "must be finite")?;
            }
            if !(e[0] < e[1] && e[2] < e[3]) {
                return Err(c.msg(format!("terrain.extent = {e:?}: expected [x_min, x_max, y_min, y_max] with x_min < x_max and y_min < y_max")));
            }
        }
        let k = c.range("cost.K", raw.cost.k, (0.0..=1.0).contains(&raw.cost.k), "must lie in [0, 1]")?;
        let w =
            c.range("cost.W", raw.cost.w, raw.cost.w >= 0.0, "must be ≥ 0 (squared length of the wanted separation)")?;
        let (h_ref, h_ref_is_min) = match raw.cost.h_ref {
            None => (0.0, false),
            Some(RawHeight::Value(v)) => {
                (c.range("cost.h_ref", v, true, "must be finite (a height, or \"min\")")?, false)
            }
            Some(RawHeight::Word(w)) if w == "min" => (0.0, true),
            Some(RawHeight::Word(w)) => {
                return Err(Error::OutOfRange {
                    path: path.to_path_buf(),
                    key: "cost.h_ref".into(),
                    value: format!("\"{w}\""),
                    expected: "must be a height in the scenario's unit, or \"min\" for the terrain's lowest height"
                        .into(),
                })
            }
        };
        let h_scale = raw.cost.h_scale.unwrap_or(1.0);
        c.range("cost.h_scale", h_scale, h_scale > 0.0, "must be > 0")?;

        let ri = raw.integration.unwrap_or_default();
        let dt = ri.dt.unwrap_or(0.01);
        c.range("integration.dt", dt, dt > 0.0 && dt <= 10.0, "must lie in (0, 10] seconds")?;
        let t_max = ri.t_max.unwrap_or(120.0);
        c.range(
            "integration.t_max",
            t_max,
            t_max > 0.0 && t_max / dt <= MAX_STEPS,
            "must be > 0 and at most 1e8 steps of dt",
        )?;
        if dt > t_max {
            return Err(Error::OutOfRange {
                path: path.to_path_buf(),
                key: "integration.dt".into(),
                value: format!("{dt}"),
                expected: format!(
                    "is longer than integration.t_max = {t_max} s: not one step fits; make dt smaller than t_max"
                ),
            });
        }
        let capture_radius = ri.capture_radius.unwrap_or(0.0);
        c.range(
            "integration.capture_radius",
            capture_radius,
            capture_radius >= 0.0,
            "must be ≥ 0 (0: arrival by closest approach alone)",
        )?;
        let collision_radius = ri.collision_radius.unwrap_or(1.0);
        c.range("integration.collision_radius", collision_radius, collision_radius >= 0.0, "must be ≥ 0")?;

        let rr = raw.requirements.unwrap_or_default();
        let min_separation = rr.min_separation.unwrap_or(30.0);
        c.range("requirements.min_separation", min_separation, min_separation >= 0.0, "must be ≥ 0")?;
        let miss = rr.miss.unwrap_or(1.0);
        c.range("requirements.miss", miss, miss > 0.0, "must be > 0")?;
        let nveh = raw.vehicles.len();
        if nveh == 0 || nveh > MAX_VEHICLES {
            return Err(c.msg(format!(
                "{nveh} [[vehicles]] tables; between 1 and {MAX_VEHICLES} are supported (the kernels hold {MAX_VEHICLES} vehicles)"
            )));
        }
        // Arrival gaps and orders, the shorthands for two vehicles first.
        if (rr.arrival_gap.is_some() || rr.second_no_later == Some(true)) && nveh < 2 {
            return Err(c.msg("requirements.arrival_gap and second_no_later need two vehicles"));
        }
        let vehicle = |key: &str, v: i64| -> Result<usize> {
            if v >= 1 && v as usize <= nveh {
                Ok(v as usize - 1)
            } else {
                Err(Error::OutOfRange {
                    path: path.to_path_buf(),
                    key: key.into(),
                    value: format!("{v}"),
                    expected: format!("names no vehicle: the scenario has vehicles 1 to {nveh} (in the order of its [[vehicles]] tables)"),
                })
            }
        };
        let mut gaps: Vec<Gap> = Vec::new();
        if let Some(g) = rr.arrival_gap {
            gaps.push(Gap { first: 0, then: 1, seconds: g });
        }
        for (k, &(a, b, g)) in rr.arrival_gaps.iter().flatten().enumerate() {
            let key = format!("requirements.arrival_gaps[{k}]");
            gaps.push(Gap { first: vehicle(&key, a)?, then: vehicle(&key, b)?, seconds: g });
        }
        let mut orders: Vec<Order> = Vec::new();
        if rr.second_no_later == Some(true) {
            orders.push(Order { early: 1, late: 0 });
        }
        for (k, &(a, b)) in rr.no_later_than.iter().flatten().enumerate() {
            let key = format!("requirements.no_later_than[{k}]");
            orders.push(Order { early: vehicle(&key, a)?, late: vehicle(&key, b)? });
        }
        for (k, g) in gaps.iter().enumerate() {
            let key = format!("requirements.arrival_gaps[{k}]");
            c.range(
                &key,
                g.seconds,
                g.seconds.abs() < t_max,
                "the gap must be smaller in size than integration.t_max",
            )?;
            if g.first == g.then {
                return Err(c.msg(format!("{key}: a gap between vehicle {} and itself", g.first + 1)));
            }
        }
        // The hitting set has dimension n − 1 (PROBLEM.md §10); each gap is one more equation.
        if gaps.len() >= nveh.max(1) {
            return Err(c.msg(format!(
                "requirements.arrival_gaps: {} gaps for {nveh} vehicles; at most {} can hold at once (each gap is an equation on the {}-dimensional set of hitting extremals); drop the redundant ones",
                gaps.len(),
                nveh.saturating_sub(1),
                nveh.saturating_sub(1)
            )));
        }
        // The search holds each order as a bit of a 32-bit mask.
        if orders.len() > 32 {
            return Err(c.msg(format!(
                "requirements.no_later_than: {} orders; at most 32 are supported (drop duplicates and those implied by others)",
                orders.len()
            )));
        }
        for (k, o) in orders.iter().enumerate() {
            if o.early == o.late {
                return Err(c.msg(format!("requirements.no_later_than[{k}]: vehicle {} and itself", o.early + 1)));
            }
        }
        let mut vehicles = Vec::with_capacity(nveh);
        for (i, v) in raw.vehicles.into_iter().enumerate() {
            let key = |f: &str| format!("vehicles[{i}].{f}");
            c.range(&key("speed"), v.speed, v.speed > 0.0, "must be > 0")?;
            for (f, p) in [("start", v.start), ("target", v.target)] {
                c.range(&key(f), p[0], true, "must be finite")?;
                c.range(&key(f), p[1], true, "must be finite")?;
            }
            if v.start == v.target {
                return Err(c.msg(format!("{} equals {}: nothing to fly", key("start"), key("target"))));
            }
            let vehicle = Vehicle {
                name: v.name.unwrap_or_else(|| format!("{}", i + 1)),
                start: v.start,
                target: v.target,
                speed: v.speed,
            };
            if vehicle.straight_time() > t_max {
                return Err(c.msg(format!(
                    "{}: the straight line to its target ({:.0} {}) takes {:.1} s at {} {}/s, more than integration.t_max = {t_max} s, so no path can arrive; raise t_max",
                    key("target"),
                    vehicle.straight_time() * v.speed,
                    raw.units.as_deref().unwrap_or("ft"),
                    vehicle.straight_time(),
                    v.speed,
                    raw.units.as_deref().unwrap_or("ft"),
                )));
            }
            vehicles.push(vehicle);
        }
        // Starts closer than the collision radius (or the same) begin in a collision: the
        // collision term W/d² is infinite there.
        for i in 0..vehicles.len() {
            for j in i + 1..vehicles.len() {
                let (a, b) = (vehicles[i].start, vehicles[j].start);
                let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                if d <= collision_radius || d == 0.0 {
                    return Err(c.msg(format!(
                        "vehicles[{i}].start and vehicles[{j}].start are {d} apart, not more than integration.collision_radius = {collision_radius}: the flight would begin in a collision; move them apart"
                    )));
                }
            }
        }

        let t = &raw.terrain;
        let spacing = t.spacing.unwrap_or(20.0);
        c.range("terrain.spacing", spacing, spacing > 0.0, "must be > 0")?;
        let smoothing = t.smoothing.unwrap_or(0.0);
        c.range(
            "terrain.smoothing",
            smoothing,
            smoothing >= 0.0,
            "must be ≥ 0 (Gaussian σ in the scenario's unit; 0: none)",
        )?;
        let margin = t.margin.unwrap_or(1000.0);
        c.range("terrain.margin", margin, margin >= 0.0, "must be ≥ 0")?;
        let only = |key: &str, present: bool, kind: &str| -> Result<()> {
            if present {
                Err(c.msg(format!("terrain.{key} is only used with terrain.kind = \"{kind}\"; remove it")))
            } else {
                Ok(())
            }
        };
        let terrain_spec = match t.kind.as_str() {
            "flat" => {
                only("h0", t.h0.is_some(), "plane")?;
                only("gx", t.gx.is_some(), "plane")?;
                only("gy", t.gy.is_some(), "plane")?;
                only("hills", !t.hills.is_empty(), "hills")?;
                TerrainSpec::Flat
            }
            "plane" => {
                only("hills", !t.hills.is_empty(), "hills")?;
                let h0 = t.h0.unwrap_or(0.0);
                let gx = t.gx.unwrap_or(0.0);
                let gy = t.gy.unwrap_or(0.0);
                for (k, v) in [("terrain.h0", h0), ("terrain.gx", gx), ("terrain.gy", gy)] {
                    c.range(k, v, true, "must be finite")?;
                }
                TerrainSpec::Plane { h0, gx, gy }
            }
            "hills" => {
                only("gx", t.gx.is_some(), "plane")?;
                only("gy", t.gy.is_some(), "plane")?;
                if t.hills.is_empty() {
                    return Err(c.msg("terrain.kind = \"hills\" needs at least one [[terrain.hills]] table"));
                }
                let mut hills = Vec::new();
                for (i, h) in t.hills.iter().enumerate() {
                    let key = |f: &str| format!("terrain.hills[{i}].{f}");
                    let (sx, sy) = match (h.sigma, h.sigma_x, h.sigma_y) {
                        (Some(s), None, None) => (s, s),
                        (None, Some(sx), Some(sy)) => (sx, sy),
                        _ => {
                            return Err(
                                c.msg(format!("{}: give either sigma, or both sigma_x and sigma_y", key("sigma")))
                            )
                        }
                    };
                    c.range(&key("sigma_x"), sx, sx > 0.0, "must be > 0")?;
                    c.range(&key("sigma_y"), sy, sy > 0.0, "must be > 0")?;
                    c.range(&key("height"), h.height, true, "must be finite")?;
                    c.range(&key("x"), h.x, true, "must be finite")?;
                    c.range(&key("y"), h.y, true, "must be finite")?;
                    hills.push(Hill { x: h.x, y: h.y, height: h.height, sigma_x: sx, sigma_y: sy });
                }
                TerrainSpec::Hills(hills)
            }
            "file" => {
                let f =
                    t.file.as_ref().ok_or_else(|| c.msg("terrain.kind = \"file\" needs terrain.file (a DEM path)"))?;
                let origin = match (t.origin, t.origin_projected) {
                    (Some(o), None) => {
                        c.range("terrain.origin", o[0], o[0].abs() < 89.0, "latitude must lie in (−89°, 89°)")?;
                        c.range("terrain.origin", o[1], o[1].abs() <= 180.0, "longitude must lie in [−180°, 180°]")?;
                        Origin::Geographic(o)
                    }
                    (None, Some(o)) => {
                        c.range("terrain.origin_projected", o[0], true, "must be finite")?;
                        c.range("terrain.origin_projected", o[1], true, "must be finite")?;
                        Origin::Projected(o)
                    }
                    _ => {
                        return Err(c.msg(
                            "terrain.kind = \"file\" needs exactly one of terrain.origin = [lat, lon] or terrain.origin_projected = [easting, northing] (the local (0, 0))",
                        ))
                    }
                };
                let crs = match &t.crs {
                    None => None,
                    Some(text) => Some(Crs::parse(text).ok_or_else(|| Error::OutOfRange {
                        path: path.to_path_buf(),
                        key: "terrain.crs".into(),
                        value: format!("\"{text}\""),
                        expected: "must read \"EPSG:<code>\", e.g. \"EPSG:4326\" or \"EPSG:32617\"".into(),
                    })?),
                };
                // A relative path is tried from the working directory (the project root),
                // then beside the scenario; the error names both.
                let p = PathBuf::from(f);
                let beside = path.parent().map(|d| d.join(&p)).unwrap_or_else(|| p.clone());
                let path_found = if p.is_absolute() || p.exists() {
                    p.clone()
                } else if beside.exists() {
                    beside.clone()
                } else {
                    return Err(c.msg(format!(
                        "terrain.file = \"{f}\" not found (tried {} and {}); run from the project root or give an absolute path",
                        p.display(),
                        beside.display()
                    )));
                };
                TerrainSpec::File { path: path_found, origin, crs }
            }
            other => {
                return Err(c.msg(format!(
                    "terrain.kind = \"{other}\" is unknown; use \"flat\", \"plane\", \"hills\" or \"file\""
                )))
            }
        };

        let units = raw.units.clone().unwrap_or_else(|| "ft".into());
        if units != "ft" && units != "m" {
            return Err(Error::OutOfRange {
                path: path.to_path_buf(),
                key: "units".into(),
                value: format!("\"{units}\""),
                expected: "must be \"ft\" or \"m\" (lengths, heights and speeds of the scenario)".into(),
            });
        }
        let form = raw.form.unwrap_or(Form::Costate);
        let model = raw.model.unwrap_or(Model::Simplified);
        Ok(Scenario {
            path: path.to_path_buf(),
            name: raw
                .name
                .unwrap_or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
            description: raw.description.unwrap_or_default(),
            units,
            model,
            form,
            cost: Cost { k, w, h_ref, h_ref_is_min, h_scale },
            integration: Integration { dt, t_max, capture_radius, collision_radius },
            requirements: Requirements { min_separation, miss, gaps, orders },
            terrain_spec,
            spacing,
            smoothing,
            margin,
            extent: raw.terrain.extent,
            vehicles,
        })
    }

    /// The region the synthetic terrain covers: the starts and targets plus the margin.
    pub fn region(&self) -> (f64, f64, f64, f64) {
        if let Some(e) = self.extent {
            return (e[0], e[1], e[2], e[3]);
        }
        let mut r = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for v in &self.vehicles {
            for p in [v.start, v.target] {
                r = (r.0.min(p[0]), r.1.max(p[0]), r.2.min(p[1]), r.3.max(p[1]));
            }
        }
        let m = self.margin;
        (r.0 - m, r.1 + m, r.2 - m, r.3 + m)
    }

    /// Metres per scenario unit.
    pub fn unit_m(&self) -> f64 {
        if self.units == "ft" {
            0.3048
        } else {
            1.0
        }
    }
}
