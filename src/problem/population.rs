//! A population of candidates: read from a parameter CSV, or drawn by the optimizer.

use std::path::Path;

use super::params::{Params, StartGeometry};
use crate::error::{Error, Result};

/// Which columns a parameter file uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Columns {
    Compact,
    Paper,
    Alone,
}

/// Reads candidates from a CSV with header `s,psi1,psi2`, `lambda_x1,psi1,psi2` (radians), or
/// `psi1` alone for single-vehicle scenarios. Errors name the file and line.
pub fn read_params_csv(path: &Path, geom: &StartGeometry) -> Result<Vec<Params>> {
    let text = crate::files::read_text(path, "parameter file")?;
    parse_params_csv(&text, path, geom)
}

pub fn parse_params_csv(text: &str, path: &Path, geom: &StartGeometry) -> Result<Vec<Params>> {
    let bad = |line: usize, message: String| Error::Params { path: path.to_path_buf(), line, message };
    let mut rdr =
        csv::ReaderBuilder::new().trim(csv::Trim::All).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| bad(1, format!("cannot read the header: {e}")))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let cols = match header.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["s", "psi1", "psi2"] => Columns::Compact,
        ["lambda_x1", "psi1", "psi2"] => Columns::Paper,
        ["psi1"] => Columns::Alone,
        other => {
            return Err(bad(
                1,
                format!(
                "header {:?}: expected `s,psi1,psi2` or `lambda_x1,psi1,psi2` (two vehicles) or `psi1` (one vehicle)",
                other.join(",")
            ),
            ))
        }
    };
    let want_n = if cols == Columns::Alone { 1 } else { 2 };
    if want_n != geom.n {
        return Err(bad(
            1,
            format!("header {:?} is for {want_n} vehicle(s) but the scenario has {}", header.join(","), geom.n),
        ));
    }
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
        let mut v = [0.0; 3];
        for (k, field) in rec.iter().enumerate() {
            v[k] = field
                .parse::<f64>()
                .map_err(|_| bad(line, format!("column `{}`: `{field}` is not a number", header[k])))?;
            if !v[k].is_finite() {
                return Err(bad(line, format!("column `{}` is {}; parameters must be finite", header[k], v[k])));
            }
        }
        let p = match cols {
            Columns::Compact => Params::pair(v[0], v[1], v[2]),
            Columns::Paper => geom.from_paper(v[0], v[1], v[2]).map_err(|e| bad(line, e.to_string()))?,
            Columns::Alone => Params::alone(v[0]),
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
    (0..n)
        .map(|_| {
            let (u0, u1, u2): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
            if geom.n == 1 {
                Params::alone(-pi + 2.0 * pi * u1)
            } else {
                Params::pair(0.02 + 0.96 * u0, -pi + 2.0 * pi * u1, -pi + 2.0 * pi * u2)
            }
        })
        .collect()
}
