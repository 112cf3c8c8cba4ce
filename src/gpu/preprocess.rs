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
