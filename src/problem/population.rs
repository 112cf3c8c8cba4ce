//! A population of candidates: read from a parameter CSV, or drawn by the optimizer.

use std::path::Path;

use super::params::{Params, StartGeometry};
use crate::error::{Error, Result};

/// Which columns a parameter file uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Columns {
    /// `s1..s{n-1},psi1..psin` (`s,psi1,psi2` for two vehicles; `psi1` for one).
    Compact,
    /// The paper's `lambda_x1,psi1,psi2` (two vehicles).
    Paper,
}

/// The compact header for n vehicles.
fn compact_header(n: usize) -> Vec<String> {
    (1..n).map(|i| format!("s{i}")).chain((1..=n).map(|i| format!("psi{i}"))).collect()
}

/// Reads candidates from a CSV with header `s1..s{N-1},psi1..psiN` (radians; shares on the
/// simplex, the last vehicle's share 1 − the others'), or for two vehicles `s,psi1,psi2` or
/// the paper's `lambda_x1,psi1,psi2`, or `psi1` for one vehicle. Errors name the file and line.
pub fn read_params_csv(path: &Path, geom: &StartGeometry) -> Result<Vec<Params>> {
    let text = crate::files::read_text(path, "parameter file")?;
    parse_params_csv(&text, path, geom)
}

pub fn parse_params_csv(text: &str, path: &Path, geom: &StartGeometry) -> Result<Vec<Params>> {
    let bad = |line: usize, message: String| Error::Params { path: path.to_path_buf(), line, message };
    let n = geom.n;
    let mut rdr =
        csv::ReaderBuilder::new().trim(csv::Trim::All).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| bad(1, format!("cannot read the header: {e}")))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let compact = compact_header(n);
    let cols = if header == compact || (n == 2 && header == ["s", "psi1", "psi2"]) {
        Columns::Compact
    } else if n == 2 && header == ["lambda_x1", "psi1", "psi2"] {
        Columns::Paper
    } else {
        let other = if n == 2 { " (or `s,psi1,psi2`, or the paper's `lambda_x1,psi1,psi2`)" } else { "" };
        return Err(bad(
            1,
            format!(
                "header `{}`: the scenario has {n} vehicle(s), so the header is `{}`{other}",
                header.join(","),
                compact.join(",")
            ),
        ));
    };
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
            bad(line, format!("malformed row: {e}"))
        })?;
        let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
        if rec.len() != header.len() {
            return Err(bad(line, format!("{} fields, expected {} ({})", rec.len(), header.len(), header.join(","))));
        }
        let mut v = Vec::with_capacity(header.len());
        for (k, field) in rec.iter().enumerate() {
            let x = field
                .parse::<f64>()
                .map_err(|_| bad(line, format!("column `{}`: `{field}` is not a number", header[k])))?;
            if !x.is_finite() {
                return Err(bad(line, format!("column `{}` is {x}; parameters must be finite", header[k])));
            }
            v.push(x);
        }
        let p = match cols {
            Columns::Compact => Params::new(&v[..n - 1], &v[n - 1..]),
            Columns::Paper => geom.from_paper(v[0], v[1], v[2]).map_err(|e| bad(line, e.to_string()))?,
        };
        p.validate().map_err(|e| bad(line, e.to_string()))?;
        out.push(p);
    }
    if out.is_empty() {
        return Err(bad(1, "no candidates: add at least one row under the header".into()));
    }
    Ok(out)
}

/// A reproducible population spread over the GA box (s ∈ (0.02, 0.98), headings in
/// [−π, π)), from the same generator family as the GA (ChaCha8).
pub fn random_population(geom: &StartGeometry, n: usize, seed: u64) -> Vec<Params> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let pi = std::f64::consts::PI;
    let nv = geom.n;
    (0..n)
        .map(|_| match nv {
            1 => {
                let (_, u1, _): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
                Params::alone(-pi + 2.0 * pi * u1)
            }
            2 => {
                let (u0, u1, u2): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
                Params::pair(0.02 + 0.96 * u0, -pi + 2.0 * pi * u1, -pi + 2.0 * pi * u2)
            }
            _ => {
                // Shares uniform on the simplex (normalised exponentials), kept off its faces.
                let e: Vec<f64> = (0..nv).map(|_| 0.02 - (1.0 - rng.gen::<f64>()).ln()).collect();
                let sum: f64 = e.iter().sum();
                let shares: Vec<f64> = e[..nv - 1].iter().map(|v| v / sum).collect();
                let psi: Vec<f64> = (0..nv).map(|_| -pi + 2.0 * pi * rng.gen::<f64>()).collect();
                Params::new(&shares, &psi)
            }
        })
        .collect()
}
