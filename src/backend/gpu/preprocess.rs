//! A small preprocessor for WGSL (as vello's): `#import shared/x` is replaced by the text of
//! `shaders/shared/x.wgsl` (or of a generated module), each module at most once; then
//! [`specialise`] makes the vehicle count a constant and unrolls `#for` blocks. Used by
//! `build.rs` and by tests; naga validates every result in `translate`. Every directive that is
//! not understood, and every pattern that must be replaced but is missing, is an error: a
//! silent miss would leave a kernel that naga still validates but that computes the wrong
//! vehicle count.

use std::collections::HashSet;
use std::path::Path;

/// The line that [`specialise`] turns into a constant (exactly once per kernel).
pub const NV_OVERRIDE: &str = "override NV: u32 = 2u;";

/// Expands the imports of `source`; `root` is the `shaders/` directory, and `generated`
/// holds modules made by the build (name, text), found before files of the same name.
pub fn preprocess(source: &str, root: &Path, generated: &[(&str, String)]) -> Result<String, String> {
    let mut seen = HashSet::new();
    let mut out = String::new();
    expand(source, root, generated, &mut seen, &mut out, 0)?;
    Ok(out)
}

fn expand(
    source: &str,
    root: &Path,
    generated: &[(&str, String)],
    seen: &mut HashSet<String>,
    out: &mut String,
    depth: usize,
) -> Result<(), String> {
    if depth > 16 {
        return Err("#import nested more than 16 deep".into());
    }
    for (k, line) in source.lines().enumerate() {
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix("#import") {
            let name = name.trim();
            if name.is_empty() || name.contains(char::is_whitespace) {
                return Err(format!(
                    "line {}: `{trimmed}`: `#import` takes one module name such as shared/types",
                    k + 1
                ));
            }
            if seen.insert(name.to_string()) {
                let text = match generated.iter().find(|(n, _)| *n == name) {
                    Some((_, text)) => text.clone(),
                    None => {
                        let path = root.join(format!("{name}.wgsl"));
                        std::fs::read_to_string(&path)
                            .map_err(|e| format!("line {}: #import {name}: {}: {e}", k + 1, path.display()))?
                    }
                };
                out.push_str(&format!("// ---- begin {name} ----\n"));
                expand(&text, root, generated, seen, out, depth + 1)?;
                out.push_str(&format!("// ---- end {name} ----\n"));
            }
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(())
}

/// Specialises an expanded kernel for `nv` vehicles: the line [`NV_OVERRIDE`] becomes
/// `const NV: u32 = <nv>u;` and every `#for i in A..B` … `#endfor` block is unrolled, each
/// copy opening with `let i = <value>u;` (A is a number or `j+1` for an enclosing loop's j;
/// B is a number or NV). Unrolled loops keep every per-vehicle index constant, so drivers
/// keep the state in registers instead of indexing private arrays lane by lane (llvmpipe
/// did not unroll them itself). Errors: the override missing or repeated, a malformed or
/// unclosed `#for`, a stray `#endfor`, any other `#` directive.
pub fn specialise(source: &str, nv: u32) -> Result<String, String> {
    if nv == 0 {
        return Err("specialise: the vehicle count must be at least 1".into());
    }
    match source.matches(NV_OVERRIDE).count() {
        1 => {}
        0 => return Err(format!("specialise: `{NV_OVERRIDE}` is missing, so the vehicle count cannot be set")),
        c => return Err(format!("specialise: `{NV_OVERRIDE}` appears {c} times; it must appear once")),
    }
    let text = source.replace(NV_OVERRIDE, &format!("const NV: u32 = {nv}u;"));
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::new();
    unroll(&lines, 0, nv, &mut Vec::new(), &mut out)?;
    Ok(out)
}

fn unroll(
    lines: &[&str],
    first: usize,
    nv: u32,
    vars: &mut Vec<(String, u32)>,
    out: &mut String,
) -> Result<(), String> {
    let mut k = 0;
    while k < lines.len() {
        let t = lines[k].trim();
        let at = first + k + 1;
        if let Some(rest) = t.strip_prefix("#for ") {
            let (var, range) = rest.split_once(" in ").ok_or_else(|| format!("line {at}: bad #for: `{t}`"))?;
            let var = var.trim();
            if var.is_empty() || !var.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(format!("line {at}: bad #for variable in `{t}`"));
            }
            let (a, b) = range.split_once("..").ok_or_else(|| format!("line {at}: bad #for range: `{t}`"))?;
            let number = |s: &str| s.trim().parse::<u32>().map_err(|e| format!("line {at}: `{t}`: {e}"));
            let start = match a.split_once('+') {
                Some((v, off)) => {
                    let base = vars
                        .iter()
                        .rev()
                        .find(|(n, _)| n == v.trim())
                        .ok_or_else(|| format!("line {at}: `{t}`: {} is not an enclosing #for variable", v.trim()))?
                        .1;
                    base + number(off)?
                }
                None => number(a)?,
            };
            let end = if b.trim() == "NV" { nv } else { number(b)? };
            // The body runs to the matching #endfor.
            let mut depth = 1;
            let mut j = k + 1;
            while j < lines.len() {
                let tj = lines[j].trim();
                if tj.starts_with("#for ") {
                    depth += 1;
                } else if tj == "#endfor" {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                j += 1;
            }
            if j == lines.len() {
                return Err(format!("line {at}: #for {var} without #endfor"));
            }
            let body = &lines[k + 1..j];
            // The body is one `{ … }` block: the binding goes right inside it.
            match body.first() {
                Some(open) if open.trim() == "{" => {}
                _ => return Err(format!("line {at}: the body of #for {var} must open with a line holding `{{`")),
            }
            for v in start..end {
                vars.push((var.to_string(), v));
                out.push_str(body[0]);
                out.push('\n');
                out.push_str(&format!("let {var} = {v}u;\n"));
                unroll(&body[1..], first + k + 2, nv, vars, out)?;
                vars.pop();
            }
            k = j + 1;
        } else if t.starts_with('#') {
            return Err(format!("line {at}: `{t}` is not a directive the preprocessor knows (#import, #for, #endfor)"));
        } else {
            out.push_str(lines[k]);
            out.push('\n');
            k += 1;
        }
    }
    Ok(())
}

/// The precision a kernel variant integrates in (its own enum: build.rs includes this file
/// without the rest of the crate).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KernelPrecision {
    F32,
    F64,
}

impl KernelPrecision {
    pub fn name(self) -> &'static str {
        match self {
            KernelPrecision::F32 => "f32",
            KernelPrecision::F64 => "f64",
        }
    }

    /// Machine epsilon (the CPU kernels' `T::epsilon()`), for the generated constants.
    pub fn epsilon(self) -> f64 {
        match self {
            KernelPrecision::F32 => f32::EPSILON as f64,
            KernelPrecision::F64 => f64::EPSILON,
        }
    }

    /// The modules that make a kernel this precision: `shared/precision` (the type `real`
    /// every shared module computes in) and `shared/terrain_rows` (how the terrain's row
    /// cubics are bound at group 0, binding 1 and read). In f32 the row cubics are an
    /// RGBA32F read-only storage texture (llvmpipe's fast image path); texture formats hold
    /// no f64, so the f64 kernels read them from a storage buffer of `vec4<f64>`, row-major
    /// with the texture's width (ny − 1 cells, `P.vmax`).
    pub fn modules(self) -> [(&'static str, String); 2] {
        match self {
            KernelPrecision::F32 => [
                ("shared/precision", "alias real = f32;\n".to_string()),
                (
                    "shared/terrain_rows",
                    "@group(0) @binding(1) var terrain_tex: texture_storage_2d<rgba32float, read>;\n\n\
                     fn terrain_row(col: i32, row: i32) -> vec4<real> {\n    \
                     return textureLoad(terrain_tex, vec2<i32>(col, row));\n}\n"
                        .to_string(),
                ),
            ],
            KernelPrecision::F64 => [
                ("shared/precision", "alias real = f64;\n".to_string()),
                (
                    "shared/terrain_rows",
                    "@group(0) @binding(1) var<storage, read> terrain_rows: array<vec4<f64>>;\n\n\
                     fn terrain_row(col: i32, row: i32) -> vec4<real> {\n    \
                     return terrain_rows[u32(row) * u32(P.vmax) + u32(col)];\n}\n"
                        .to_string(),
                ),
            ],
        }
    }
}
