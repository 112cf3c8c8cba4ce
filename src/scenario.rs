//! Scenarios: the TOML files in `scenarios/`, read strictly (unknown keys and out-of-range
//! values are errors that name the key and the allowed range), then validated into typed form.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::terrain::Terrain;

/// Most vehicles a scenario may have (the kernels keep per-vehicle state in fixed arrays).
pub const MAX_VEHICLES: usize = 4;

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
    h_ref: Option<f64>,
    h_scale: Option<f64>,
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
    spacing: Option<f64>,
    margin: Option<f64>,
    h0: Option<f64>,
    gx: Option<f64>,
    gy: Option<f64>,
    #[serde(default)]
    hills: Vec<RawHill>,
    /// Explicit region [x_min, x_max, y_min, y_max] instead of the starts and targets ± margin.
    extent: Option<[f64; 4]>,
    /// kind = "file": the DEM, and the geographic point [lat, lon] of the local origin.
    file: Option<String>,
    origin: Option<[f64; 2]>,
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

/// The cost of PROBLEM.md §3: L = (1−K) + K Σ f̂ + W Σ 1/d, f̂ = (h − h_ref)/h_scale.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Cost {
    pub k: f64,
    pub w: f64,
    pub h_ref: f64,
    pub h_scale: f64,
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Integration {
    pub dt: f64,
    pub t_max: f64,
    pub capture_radius: f64,
    pub collision_radius: f64,
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Requirements {
    /// Required minimum separation for a feasible answer.
    pub min_separation: f64,
    /// Largest miss distance that counts as reaching a target.
    pub miss: f64,
    /// Coordinated arrival: vehicle 2 arrives this long after vehicle 1.
    pub arrival_gap: Option<f64>,
    /// Vehicle 2 must arrive no later than vehicle 1 (overtaking).
    pub second_no_later: bool,
}

#[derive(Clone, Debug)]
pub enum TerrainSpec {
    Flat,
    Plane {
        h0: f64,
        gx: f64,
        gy: f64,
    },
    Hills(Vec<Hill>),
    /// A geographic DEM resampled into the local frame around `origin` = [lat, lon].
    File {
        path: PathBuf,
        origin: [f64; 2],
    },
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
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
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
        let h_ref = raw.cost.h_ref.unwrap_or(0.0);
        c.range("cost.h_ref", h_ref, true, "must be finite")?;
        let h_scale = raw.cost.h_scale.unwrap_or(1.0);
        c.range("cost.h_scale", h_scale, h_scale > 0.0, "must be > 0")?;

        let ri = raw.integration.unwrap_or_default();
        let dt = ri.dt.unwrap_or(0.01);
        c.range("integration.dt", dt, dt > 0.0 && dt <= 10.0, "must lie in (0, 10] seconds")?;
        let t_max = ri.t_max.unwrap_or(120.0);
        c.range(
            "integration.t_max",
            t_max,
            t_max > 0.0 && t_max / dt <= 1e8,
            "must be > 0 and at most 1e8 steps of dt",
        )?;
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
        if let Some(g) = rr.arrival_gap {
            c.range("requirements.arrival_gap", g, g.abs() < t_max, "must be smaller in size than integration.t_max")?;
        }

        let nveh = raw.vehicles.len();
        if nveh == 0 || nveh > MAX_VEHICLES {
            return Err(c.msg(format!("{nveh} [[vehicles]] tables; between 1 and {MAX_VEHICLES} are supported")));
        }
        if (rr.arrival_gap.is_some() || rr.second_no_later == Some(true)) && nveh < 2 {
            return Err(c.msg("requirements.arrival_gap and second_no_later need two vehicles"));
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
            vehicles.push(Vehicle {
                name: v.name.unwrap_or_else(|| format!("{}", i + 1)),
                start: v.start,
                target: v.target,
                speed: v.speed,
            });
        }

        let t = &raw.terrain;
        let spacing = t.spacing.unwrap_or(20.0);
        c.range("terrain.spacing", spacing, spacing > 0.0, "must be > 0")?;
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
                let origin = t.origin.ok_or_else(|| {
                    c.msg("terrain.kind = \"file\" needs terrain.origin = [lat, lon] of the local (0, 0)")
                })?;
                c.range("terrain.origin", origin[0], origin[0].abs() < 89.0, "latitude must lie in (−89°, 89°)")?;
                c.range("terrain.origin", origin[1], origin[1].abs() <= 180.0, "longitude must lie in [−180°, 180°]")?;
                // A relative path is tried beside the scenario, then from the working
                // directory (the project root); the error names both.
                let p = PathBuf::from(f);
                let beside = path.parent().map(|d| d.join(&p)).unwrap_or_else(|| p.clone());
                let path_found = if p.is_absolute() || p.exists() {
                    p.clone()
                } else if beside.exists() {
                    beside.clone()
                } else {
                    return Err(c.msg(format!(
                        "terrain.file = \"{f}\" not found (tried {} and {})",
                        p.display(),
                        beside.display()
                    )));
                };
                TerrainSpec::File { path: path_found, origin }
            }
            other => {
                return Err(c.msg(format!(
                    "terrain.kind = \"{other}\" is unknown; use \"flat\", \"plane\", \"hills\" or \"file\""
                )))
            }
        };

        let form = raw.form.unwrap_or(Form::Costate);
        let model = raw.model.unwrap_or(Model::Simplified);
        Ok(Scenario {
            path: path.to_path_buf(),
            name: raw
                .name
                .unwrap_or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
            description: raw.description.unwrap_or_default(),
            units: raw.units.unwrap_or_else(|| "ft".into()),
            model,
            form,
            cost: Cost { k, w, h_ref, h_scale },
            integration: Integration { dt, t_max, capture_radius, collision_radius },
            requirements: Requirements {
                min_separation,
                miss,
                arrival_gap: rr.arrival_gap,
                second_no_later: rr.second_no_later.unwrap_or(false),
            },
            terrain_spec,
            spacing,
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

    /// Builds the terrain grid; every start and target must lie on it.
    pub fn build_terrain(&self) -> Result<Terrain> {
        let (x0, x1, y0, y1) = self.region();
        let s = self.spacing;
        let terrain = match &self.terrain_spec {
            TerrainSpec::Flat => Terrain::from_fn(x0, x1, y0, y1, s, "flat", |_, _| 0.0)?,
            TerrainSpec::Plane { h0, gx, gy } => {
                let (h0, gx, gy) = (*h0, *gx, *gy);
                Terrain::from_fn(x0, x1, y0, y1, s, "plane", move |x, y| h0 + gx * x + gy * y)?
            }
            TerrainSpec::File { path, origin } => {
                let dem = crate::dem::read(path)?;
                if dem.crs != crate::dem::Crs::Geographic {
                    return Err(Error::Unsupported {
                        what: format!("{}: a DEM in a projected or unknown CRS", path.display()),
                        fix: "use a geographic (EPSG:4326) DEM for now".into(),
                    });
                }
                // Local level frame: x north, y east, in the scenario's unit, about origin.
                let unit = if self.units == "ft" { 0.3048 } else { 1.0 };
                let r_earth = 6_371_008.8;
                let (lat0, lon0) = (origin[0], origin[1]);
                let coslat = lat0.to_radians().cos();
                let outside = std::cell::Cell::new(false);
                let t = Terrain::from_fn(x0, x1, y0, y1, s, path.display().to_string(), |x, y| {
                    let lat = lat0 + (x * unit / r_earth).to_degrees();
                    let lon = lon0 + (y * unit / (r_earth * coslat)).to_degrees();
                    match dem.bilinear(lon, lat) {
                        Some(h) => h / unit,
                        None => {
                            outside.set(true);
                            0.0
                        }
                    }
                })?;
                if outside.get() {
                    return Err(Error::OutOfRange {
                        path: self.path.clone(),
                        key: "terrain.origin".into(),
                        value: format!("{origin:?}"),
                        expected: format!(
                            "puts the scenario's region outside {} (bounds W,S,E,N {:?})",
                            path.display(),
                            dem.bounds()
                        ),
                    });
                }
                t
            }
            TerrainSpec::Hills(hills) => Terrain::from_fn(x0, x1, y0, y1, s, "hills", |x, y| {
                hills
                    .iter()
                    .map(|h| {
                        let (u, v) = ((x - h.x) / h.sigma_x, (y - h.y) / h.sigma_y);
                        h.height * (-0.5 * (u * u + v * v)).exp()
                    })
                    .sum()
            })?,
        };
        let cells = terrain.nx * terrain.ny;
        if cells > 100_000_000 {
            return Err(Error::OutOfRange {
                path: self.path.clone(),
                key: "terrain.spacing".into(),
                value: format!("{s}"),
                expected: format!("gives {cells} samples; increase the spacing or reduce terrain.margin"),
            });
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            for (what, p) in [("start", v.start), ("target", v.target)] {
                if !terrain.contains(p[0], p[1]) {
                    return Err(Error::OutOfRange {
                        path: self.path.clone(),
                        key: format!("vehicles[{i}].{what}"),
                        value: format!("({}, {})", p[0], p[1]),
                        expected: format!(
                            "lies outside the terrain x ∈ [{}, {}], y ∈ [{}, {}]",
                            terrain.x0,
                            terrain.x_max(),
                            terrain.y0,
                            terrain.y_max()
                        ),
                    });
                }
            }
        }
        Ok(terrain)
    }
}
