//! The real `noe` binary on temporary files: outputs and bad input.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn noe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_noe")).args(args).output().expect("runs noe")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scenario(name: &str) -> String {
    common::scenario_path(name).display().to_string()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn eval_prints_one_json_object_per_candidate_in_order() {
    let d = tempfile::tempdir().unwrap();
    let csv = write(d.path(), "p.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n0.7,-1.0,-1.3\n");
    let trace = d.path().join("trace");
    let o = noe(&["eval", &scenario("collision-avoidance"), "--params", &csv, "--trace", trace.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> =
        String::from_utf8(o.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["params"]["psi1"], -2.0);
    assert_eq!(lines[1]["params"]["psi1"], -1.0);
    for l in &lines {
        for key in ["arrival_s", "arrived", "miss", "min_separation", "c1", "c2", "final", "status", "adapter"] {
            assert!(!l[key].is_null(), "missing {key} in {l}");
        }
        assert!(l["params"]["lambda_x1"].is_number());
    }
    let t = std::fs::read_to_string(trace.join("candidate_1.csv")).unwrap();
    assert!(t.starts_with("t,vehicle,x,y,h,psi\n") && t.lines().count() > 10);
}

#[test]
fn paper_parameters_give_the_same_candidate() {
    let d = tempfile::tempdir().unwrap();
    let csv = write(d.path(), "p.csv", "s,psi1,psi2\n0.7,-1.0,-1.3\n");
    let o = noe(&["eval", &scenario("collision-avoidance"), "--params", &csv]);
    let a: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let lx = a["params"]["lambda_x1"].as_f64().unwrap();
    let csv2 = write(d.path(), "q.csv", &format!("lambda_x1,psi1,psi2\n{lx:.17e},-1.0,-1.3\n"));
    let o = noe(&["eval", &scenario("collision-avoidance"), "--params", &csv2]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (sa, sb) = (a["params"]["s"].as_f64().unwrap(), b["params"]["s"].as_f64().unwrap());
    assert!((sa - sb).abs() < 1e-12);
    assert_eq!(a["arrival_s"], b["arrival_s"]);
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let o = noe(args);
    assert!(!o.status.success(), "expected failure: {args:?}");
    let e = stderr(&o);
    assert!(!e.contains("panicked"), "panic: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks {n:?}: {e}");
    }
}

#[test]
fn malformed_csv_row_names_the_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let csv = write(d.path(), "bad.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n0.5,oops,1\n");
    fails_with(&["eval", &scenario("collision-avoidance"), "--params", &csv], &["bad.csv", "line 3", "psi1", "oops"]);
    let csv = write(d.path(), "short.csv", "s,psi1,psi2\n0.5,-2.0\n");
    fails_with(&["eval", &scenario("collision-avoidance"), "--params", &csv], &["short.csv", "line 2"]);
    let csv = write(d.path(), "hdr.csv", "a,b,c\n1,2,3\n");
    fails_with(&["eval", &scenario("collision-avoidance"), "--params", &csv], &["hdr.csv", "line 1", "s,psi1,psi2"]);
}

#[test]
fn nan_or_out_of_range_parameter_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let csv = write(d.path(), "nan.csv", "s,psi1,psi2\n0.5,NaN,0.1\n");
    fails_with(&["eval", &scenario("collision-avoidance"), "--params", &csv], &["nan.csv", "line 2", "psi1", "finite"]);
    let csv = write(d.path(), "s.csv", "s,psi1,psi2\n1.5,0.0,0.1\n");
    fails_with(&["eval", &scenario("collision-avoidance"), "--params", &csv], &["s.csv", "line 2", "(0, 1)"]);
}

#[test]
fn unknown_scenario_key_is_named() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::scenario_path("collision-avoidance"))
        .unwrap()
        .replace("K = 0.0", "K = 0.0\nKK = 3.0");
    let sc = write(d.path(), "typo.toml", &text);
    let csv = write(d.path(), "p.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n");
    fails_with(&["eval", &sc, "--params", &csv], &["typo.toml", "KK"]);
    let text =
        std::fs::read_to_string(common::scenario_path("collision-avoidance")).unwrap().replace("K = 0.0", "K = 1.5");
    let sc = write(d.path(), "range.toml", &text);
    fails_with(&["eval", &sc, "--params", &csv], &["range.toml", "cost.K", "[0, 1]"]);
}

#[test]
fn start_outside_the_terrain_is_an_error_at_load() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::scenario_path("collision-avoidance"))
        .unwrap()
        .replace("margin = 1500.0", "extent = [0.0, 2000.0, 0.0, 1650.0]");
    let sc = write(d.path(), "outside.toml", &text);
    let csv = write(d.path(), "p.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n");
    fails_with(&["eval", &sc, "--params", &csv], &["outside.toml", "vehicles[0].start", "outside the terrain"]);
}

#[test]
fn paper_form_needs_the_simplified_model() {
    let d = tempfile::tempdir().unwrap();
    let csv = write(d.path(), "p.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n");
    fails_with(
        &["eval", &scenario("coordinated-arrival-hills"), "--params", &csv, "--form", "paper"],
        &["--form paper", "simplified"],
    );
    fails_with(&["eval", &scenario("missing-file"), "--params", &csv], &["missing-file.toml"]);
}

#[test]
fn terrain_render_draws_a_png_of_a_scenario_or_a_dem() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("hills.png");
    let o = noe(&[
        "terrain",
        "render",
        &scenario("coordinated-arrival-hills"),
        "--out",
        out.to_str().unwrap(),
        "--size",
        "300",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // 300 px on the longer side; the hills' region is square.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 300);
    assert!(String::from_utf8_lossy(&o.stdout).contains("contours every"));
    let dem = common::root().join("../shared/terrain/asc/jacksboro_fault_dem.asc");
    if dem.exists() {
        let out = d.path().join("dem.png");
        let o = noe(&["terrain", "render", dem.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        // The drawn (resampled) heights lie within the DEM's 236…1076 m.
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let range = text.split(" px, ").nth(1).and_then(|r| r.split(" m,").next()).unwrap();
        let (lo, hi) = range.split_once('…').unwrap();
        let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
        assert!(lo >= 236.0 && hi <= 1076.0 && hi - lo > 700.0, "{text}");
    }
    let missing = d.path().join("nope.hgt");
    let o = noe(&["terrain", "render", missing.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("nope.hgt"), "{}", stderr(&o));
    // The earlier PNG is left as it was.
    assert_eq!(std::fs::read(&out).unwrap(), png);
}

#[test]
fn terrain_info_of_a_scenario_reports_the_grid_it_builds() {
    let o = noe(&["terrain", "info", &scenario("coordinated-arrival-hills")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Region: starts/targets 10000…15000 ft ± 3000 ft margin at 100 ft → 111 samples a side.
    assert_eq!(v["grid"], serde_json::json!([111, 111]));
    assert_eq!(v["spacing"], serde_json::json!([100.0, 100.0]));
    assert!(v["frame"].is_null(), "synthetic terrain has no georeference");
}
