//! Georeference: coordinate reference systems of DEMs, UTM (transverse Mercator on WGS 84),
//! and the scenario's local level frame tied to the Earth at an origin.
//!
//! The local frame is the flat-Earth (equirectangular) frame about the origin, with the
//! WGS 84 meridian and prime-vertical radii at the origin's latitude: north x ↦ Δφ = x / M,
//! east y ↦ Δλ = y / (N cos φ₀). Over a case's 10 km its departure from a true tangent plane
//! is a few metres, far below one 3″ DEM cell (~90 m); heights stay the DEM's (above the geoid).

use serde::Serialize;

/// WGS 84 semi-major axis (m) and flattening.
pub const WGS84_A: f64 = 6_378_137.0;
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Coordinate reference of a DEM.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Crs {
    /// Geographic WGS 84 (EPSG:4326 or a datum within metres of it), degrees.
    Geographic,
    /// UTM on WGS 84 (EPSG:326zz north, 327zz south; NAD83 269zz read as the same), metres.
    Utm { zone: u8, north: bool, epsg: u32 },
    /// Another projected CRS (metres after the file's unit is applied); noe cannot invert it,
    /// so a scenario gives its origin as a projected point and outputs carry these coordinates.
    Projected { epsg: Option<u32> },
    /// No CRS in the file (ESRI grids); a scenario may state one with `terrain.crs`.
    Unknown,
}

impl Crs {
    /// From an EPSG code: 4326 (and 4269 NAD83, 4258 ETRS89: within metres of WGS 84),
    /// UTM zones, else a projected CRS known by its code alone.
    pub fn from_epsg(code: u32) -> Crs {
        match code {
            4326 | 4269 | 4258 | 4979 => Crs::Geographic,
            32601..=32660 => Crs::Utm { zone: (code - 32600) as u8, north: true, epsg: code },
            32701..=32760 => Crs::Utm { zone: (code - 32700) as u8, north: false, epsg: code },
            26901..=26923 => Crs::Utm { zone: (code - 26900) as u8, north: true, epsg: code },
            _ => Crs::Projected { epsg: Some(code) },
        }
    }

    /// Parses "EPSG:4326" (the form a scenario's `terrain.crs` takes).
    pub fn parse(s: &str) -> Option<Crs> {
        let code = s.trim().strip_prefix("EPSG:").or_else(|| s.trim().strip_prefix("epsg:"))?;
        code.parse().ok().map(Crs::from_epsg)
    }

    /// "EPSG:4326 (WGS 84, degrees)" and the like, for reports.
    pub fn describe(&self) -> String {
        match self {
            Crs::Geographic => "EPSG:4326 (WGS 84, degrees)".into(),
            Crs::Utm { zone, north, epsg } => {
                format!("EPSG:{epsg} (UTM zone {zone}{}, metres)", if *north { "N" } else { "S" })
            }
            Crs::Projected { epsg: Some(c) } => format!("EPSG:{c} (projected, metres)"),
            Crs::Projected { epsg: None } => "projected, user-defined (metres)".into(),
            Crs::Unknown => "unknown (file units; state it with terrain.crs)".into(),
        }
    }

    /// The name GeoJSON carries for coordinates in this CRS.
    pub fn urn(&self) -> Option<String> {
        match self {
            Crs::Geographic => Some("urn:ogc:def:crs:OGC:1.3:CRS84".into()),
            Crs::Utm { epsg, .. } | Crs::Projected { epsg: Some(epsg) } => {
                Some(format!("urn:ogc:def:crs:EPSG::{epsg}"))
            }
            _ => None,
        }
    }
}

/// Transverse Mercator on WGS 84 by Krüger's series to fourth order in n (Karney 2011):
/// sub-millimetre within a UTM zone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TransverseMercator {
    pub lon0_deg: f64,
    pub k0: f64,
    pub false_easting: f64,
    pub false_northing: f64,
}

struct Kruger {
    a_hat: f64,
    alpha: [f64; 4],
    beta: [f64; 4],
    delta: [f64; 4],
    e: f64,
}

fn kruger() -> Kruger {
    let n = WGS84_F / (2.0 - WGS84_F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    Kruger {
        a_hat: WGS84_A / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0),
        alpha: [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
            49561.0 * n4 / 161280.0,
        ],
        beta: [
            n / 2.0 - 2.0 * n2 / 3.0 + 37.0 * n3 / 96.0 - n4 / 360.0,
            n2 / 48.0 + n3 / 15.0 - 437.0 * n4 / 1440.0,
            17.0 * n3 / 480.0 - 37.0 * n4 / 840.0,
            4397.0 * n4 / 161280.0,
        ],
        delta: [
            2.0 * n - 2.0 * n2 / 3.0 - 2.0 * n3 + 116.0 * n4 / 45.0,
            7.0 * n2 / 3.0 - 8.0 * n3 / 5.0 - 227.0 * n4 / 45.0,
            56.0 * n3 / 15.0 - 136.0 * n4 / 35.0,
            4279.0 * n4 / 630.0,
        ],
        e: 2.0 * n.sqrt() / (1.0 + n),
    }
}

impl TransverseMercator {
    pub fn utm(zone: u8, north: bool) -> Self {
        TransverseMercator {
            lon0_deg: zone as f64 * 6.0 - 183.0,
            k0: 0.9996,
            false_easting: 500_000.0,
            false_northing: if north { 0.0 } else { 10_000_000.0 },
        }
    }

    /// (lat, lon) in degrees → (easting, northing) in metres.
    pub fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        let k = kruger();
        let (phi, dl) = (lat.to_radians(), (lon - self.lon0_deg).to_radians());
        let s = phi.sin();
        let t = (s.atanh() - k.e * (k.e * s).atanh()).sinh();
        let xi_p = t.atan2(dl.cos());
        let eta_p = (dl.sin() / (1.0 + t * t).sqrt()).atanh();
        let (mut xi, mut eta) = (xi_p, eta_p);
        for (j, a) in k.alpha.iter().enumerate() {
            let m = 2.0 * (j + 1) as f64;
            xi += a * (m * xi_p).sin() * (m * eta_p).cosh();
            eta += a * (m * xi_p).cos() * (m * eta_p).sinh();
        }
        (self.false_easting + self.k0 * k.a_hat * eta, self.false_northing + self.k0 * k.a_hat * xi)
    }

    /// (easting, northing) in metres → (lat, lon) in degrees.
    pub fn inverse(&self, easting: f64, northing: f64) -> (f64, f64) {
        let k = kruger();
        let xi = (northing - self.false_northing) / (self.k0 * k.a_hat);
        let eta = (easting - self.false_easting) / (self.k0 * k.a_hat);
        let (mut xi_p, mut eta_p) = (xi, eta);
        for (j, b) in k.beta.iter().enumerate() {
            let m = 2.0 * (j + 1) as f64;
            xi_p -= b * (m * xi).sin() * (m * eta).cosh();
            eta_p -= b * (m * xi).cos() * (m * eta).sinh();
        }
        let chi = (xi_p.sin() / eta_p.cosh()).asin();
        let mut phi = chi;
        for (j, d) in k.delta.iter().enumerate() {
            phi += d * (2.0 * (j + 1) as f64 * chi).sin();
        }
        let dl = eta_p.sinh().atan2(xi_p.cos());
        (phi.to_degrees(), self.lon0_deg + dl.to_degrees())
    }
}

/// The scenario's local level frame tied to a DEM's CRS: where local (x north, y east, in
/// the scenario's unit) falls in the DEM's coordinates, and on the Earth.
#[derive(Clone, Debug, Serialize)]
pub struct LocalFrame {
    /// The DEM's CRS.
    pub crs: Crs,
    /// Metres per scenario unit (0.3048 for ft).
    pub unit_m: f64,
    /// Geographic origin (degrees) and the radii there, when the CRS can be inverted.
    pub origin_geo: Option<(f64, f64)>,
    /// The origin in the DEM's projected coordinates (metres), when projected.
    pub origin_projected: Option<(f64, f64)>,
    radii: (f64, f64),
}

/// Meridian (M) and prime-vertical (N) radii of WGS 84 at a latitude (degrees).
pub fn radii(lat: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let s = lat.to_radians().sin();
    let w = 1.0 - e2 * s * s;
    (WGS84_A * (1.0 - e2) / (w * w.sqrt()), WGS84_A / w.sqrt())
}

impl LocalFrame {
    /// A frame about a geographic origin (lat, lon); needs a CRS noe can map to (geographic
    /// or UTM).
    pub fn at_geographic(crs: Crs, unit_m: f64, lat: f64, lon: f64) -> Option<Self> {
        let origin_projected = match &crs {
            Crs::Geographic => None,
            Crs::Utm { zone, north, .. } => Some(TransverseMercator::utm(*zone, *north).forward(lat, lon)),
            _ => return None,
        };
        Some(LocalFrame { crs, unit_m, origin_geo: Some((lat, lon)), origin_projected, radii: radii(lat) })
    }

    /// A frame about a projected origin (easting, northing). For UTM the origin is also
    /// placed on the Earth and x points to true north; for other projected CRSs x is grid
    /// north (their meridian convergence is not known to noe).
    pub fn at_projected(crs: Crs, unit_m: f64, easting: f64, northing: f64) -> Option<Self> {
        match &crs {
            Crs::Utm { zone, north, .. } => {
                let (lat, lon) = TransverseMercator::utm(*zone, *north).inverse(easting, northing);
                let mut f = Self::at_geographic(crs.clone(), unit_m, lat, lon)?;
                f.origin_projected = Some((easting, northing));
                Some(f)
            }
            Crs::Projected { .. } | Crs::Unknown => Some(LocalFrame {
                crs,
                unit_m,
                origin_geo: None,
                origin_projected: Some((easting, northing)),
                radii: (1.0, 1.0),
            }),
            Crs::Geographic => None,
        }
    }

    /// Local (x north, y east) → (lat, lon) degrees, when the frame is on the Earth.
    pub fn to_geographic(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (lat0, lon0) = self.origin_geo?;
        let (m, n) = self.radii;
        let lat = lat0 + (x * self.unit_m / m).to_degrees();
        let lon = lon0 + (y * self.unit_m / (n * lat0.to_radians().cos())).to_degrees();
        Some((lat, lon))
    }

    /// Local (x north, y east) → the DEM's coordinates (x = lon or easting, y = lat or northing).
    pub fn to_dem(&self, x: f64, y: f64) -> (f64, f64) {
        match &self.crs {
            Crs::Geographic => {
                let (lat, lon) = self.to_geographic(x, y).expect("a geographic frame has its origin");
                (lon, lat)
            }
            Crs::Utm { zone, north, .. } => {
                let (lat, lon) = self.to_geographic(x, y).expect("a UTM frame has its origin");
                TransverseMercator::utm(*zone, *north).forward(lat, lon)
            }
            Crs::Projected { .. } | Crs::Unknown => {
                let (e0, n0) = self.origin_projected.expect("a projected frame has its origin");
                (e0 + y * self.unit_m, n0 + x * self.unit_m)
            }
        }
    }

    /// Coordinates for GeoJSON: [lon, lat] when on the Earth, else the projected [E, N].
    pub fn to_output(&self, x: f64, y: f64) -> [f64; 2] {
        match self.to_geographic(x, y) {
            Some((lat, lon)) => [lon, lat],
            None => {
                let (e, n) = self.to_dem(x, y);
                [e, n]
            }
        }
    }

    /// The CRS of [`Self::to_output`]'s coordinates.
    pub fn output_crs(&self) -> Crs {
        if self.origin_geo.is_some() {
            Crs::Geographic
        } else {
            self.crs.clone()
        }
    }
}
