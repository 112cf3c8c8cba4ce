//! A small `#import` preprocessor for WGSL (as vello does): a line `#import shared/x` is
//! replaced by the text of `shaders/shared/x.wgsl`, each file at most once. Used by
//! `build.rs` (which validates the result with naga) and by tests.

use std::collections::HashSet;
use std::path::Path;

/// Expands the imports of `source`; `root` is the `shaders/` directory.
pub fn preprocess(source: &str, root: &Path) -> Result<String, String> {
    let mut seen = HashSet::new();
    let mut out = String::new();
    expand(source, root, &mut seen, &mut out, 0)?;
    Ok(out)
}

fn expand(source: &str, root: &Path, seen: &mut HashSet<String>, out: &mut String, depth: usize) -> Result<(), String> {
    if depth > 16 {
        return Err("#import nested more than 16 deep".into());
    }
    for (k, line) in source.lines().enumerate() {
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix("#import") {
            let name = name.trim();
            if name.is_empty() {
                return Err(format!("line {}: `#import` needs a name such as shared/types", k + 1));
            }
            if seen.insert(name.to_string()) {
                let path = root.join(format!("{name}.wgsl"));
                let text =
                    std::fs::read_to_string(&path).map_err(|e| format!("#import {name}: {}: {e}", path.display()))?;
                out.push_str(&format!("// ---- begin {name} ----\n"));
                expand(&text, root, seen, out, depth + 1)?;
                out.push_str(&format!("// ---- end {name} ----\n"));
            }
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(())
}

/// Specialises an expanded kernel for `nv` vehicles: `override NV` becomes a constant and
/// every `#for i in A..NV` … `#endfor` block is unrolled, each copy opening with
/// `let i = <value>u;` (A is a number or `j+1` for an enclosing loop's j). Unrolled loops
/// keep every per-vehicle index constant, so drivers keep the state in registers instead
/// of indexing private arrays lane by lane (llvmpipe did not unroll them itself).
pub fn specialise(source: &str, nv: u32) -> Result<String, String> {
    let text = source.replace("override NV: u32 = 2u;", &format!("const NV: u32 = {nv}u;"));
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::new();
    unroll(&lines, nv, &mut Vec::new(), &mut out)?;
    Ok(out)
}

fn unroll(lines: &[&str], nv: u32, vars: &mut Vec<(String, u32)>, out: &mut String) -> Result<(), String> {
    let mut k = 0;
    while k < lines.len() {
        let t = lines[k].trim();
        if let Some(rest) = t.strip_prefix("#for ") {
            let (var, range) = rest.split_once(" in ").ok_or_else(|| format!("bad #for: {t}"))?;
            let (a, b) = range.split_once("..").ok_or_else(|| format!("bad #for range: {t}"))?;
            let start = match a.split_once('+') {
                Some((v, off)) => {
                    let base =
                        vars.iter().rev().find(|(n, _)| n == v.trim()).ok_or_else(|| format!("#for: unknown {v}"))?.1;
                    base + off.trim().parse::<u32>().map_err(|e| format!("#for: {e}"))?
                }
                None => a.trim().parse::<u32>().map_err(|e| format!("#for: {e}"))?,
            };
            let end = if b.trim() == "NV" { nv } else { b.trim().parse::<u32>().map_err(|e| format!("#for: {e}"))? };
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
                return Err(format!("#for {var} without #endfor"));
            }
            let body = &lines[k + 1..j];
            for v in start..end {
                vars.push((var.trim().to_string(), v));
                // The body is one `{ … }` block: the binding goes right inside it.
                if let Some((first, rest)) = body.split_first() {
                    out.push_str(first);
                    out.push('\n');
                    out.push_str(&format!("let {} = {v}u;\n", var.trim()));
                    unroll(rest, nv, vars, out)?;
                }
                vars.pop();
            }
            k = j + 1;
        } else {
            out.push_str(lines[k]);
            out.push('\n');
            k += 1;
        }
    }
    Ok(())
}
