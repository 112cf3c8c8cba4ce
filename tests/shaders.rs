//! Every GPU kernel variant translates for every driver wgpu runs on (`noe shaders`): naga's
//! SPIR-V validated by `spirv-val` (Debian's spirv-tools), its GLSL ES 3.10 compute by
//! `glslangValidator` (glslang-tools); HLSL and MSL must translate (no validator for them
//! runs on Linux: dxc and Apple's metal compiler are not packaged). Under CI=true a missing
//! validator fails; elsewhere the validation is skipped with the reason printed.

use std::path::Path;
use std::process::Command;

fn tool(name: &str) -> bool {
    let found = Command::new(name).arg("--version").output().is_ok();
    if !found {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and `{name}` is missing: apt-get install spirv-tools glslang-tools");
        }
        eprintln!("SKIPPED validating with {name}: not installed (apt-get install spirv-tools glslang-tools)");
    }
    found
}

fn files(dir: &Path, ext: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    v
}

#[test]
fn every_kernel_variant_translates_and_validates() {
    let d = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_noe")).args(["shaders", "--out"]).arg(d.path()).output().unwrap();
    assert!(out.status.success(), "noe shaders failed: {}", String::from_utf8_lossy(&out.stderr));
    let list: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // (the population kernel in f32 and f64, the stage kernel in f32) × 8 vehicle counts × 2
    // models × flat or sampled terrain.
    let list = list.as_array().unwrap();
    assert_eq!(list.len(), 96);
    let (spv, comp) = (files(d.path(), "spv"), files(d.path(), "comp"));
    assert_eq!(files(d.path(), "wgsl").len(), 96);
    assert_eq!(files(d.path(), "hlsl").len(), spv.len(), "one HLSL per entry point");
    // f64 is written for the drivers with doubles (SPIR-V, HLSL) and says why not the others.
    let f64_spv = spv.iter().filter(|p| p.to_string_lossy().contains(".f64.")).count();
    assert_eq!(f64_spv, 32);
    let f64_listed = list.iter().filter(|v| v["variant"].as_str().unwrap().ends_with(".f64")).collect::<Vec<_>>();
    assert_eq!(f64_listed.len(), 32);
    assert!(f64_listed.iter().all(|v| v["not_for"].as_array().is_some_and(|a| a.len() == 2)));
    assert_eq!(files(d.path(), "metal").len(), spv.len() - f64_spv, "one MSL per f32 entry point");
    assert!(spv.len() >= 96 && comp.len() == spv.len() - f64_spv);
    // Every file through its validator, on all cores: (the file, the validator's complaint).
    use rayon::prelude::*;
    let check = |files: &[std::path::PathBuf], cmd: &str, args: &[&str]| -> Vec<String> {
        files
            .par_iter()
            .filter_map(|f| {
                let o = Command::new(cmd).args(args).arg(f).output().unwrap();
                (!o.status.success()).then(|| {
                    let text = String::from_utf8_lossy(&o.stdout) + String::from_utf8_lossy(&o.stderr);
                    let first: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).take(3).collect();
                    format!("{}: {}", f.display(), first.join(" | "))
                })
            })
            .collect()
    };
    let mut bad = Vec::new();
    if tool("spirv-val") {
        bad.extend(check(&spv, "spirv-val", &["--target-env", "vulkan1.0"]));
    }
    if tool("glslangValidator") {
        bad.extend(check(&comp, "glslangValidator", &["-S", "comp"]));
    }
    assert!(bad.is_empty(), "{} translations rejected:\n{}", bad.len(), bad[..bad.len().min(5)].join("\n"));
}
