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

/// Runs `noe plan` on `toml` (seed 1, CPU) into `out` and returns its result.json.
fn plan_into(toml: &str, out: &Path) -> serde_json::Value {
    let o = noe(&["plan", toml, "--backend", "cpu", "--quiet", "--seed", "1", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap()
}

/// `noe eval --result` on a result and the scenario; its one JSON line.
fn replayed(toml: &str, result: &Path, more: &[&str]) -> serde_json::Value {
    let mut args = vec!["eval", toml, "--result", result.to_str().unwrap()];
    args.extend(more);
    let o = noe(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `noe eval --result` flies a plan's answer again. Over davos' 10 m DEM (one vehicle of
/// davos.toml) the answer is a multiple-shooting one: through its nodes the replay arrives
/// with the plan's J, and the single shot of the same parameters (`--params`) does not. J
/// to 1e-12 relative: the same segments flown by the same code from the same nodes, read back
/// from JSON (serde_json's parse may be 1 ulp off). A single-shot answer (the paper's case 1)
/// replays the same way. Bad results are refused, naming the field.
#[test]
fn eval_replays_a_plans_answer_through_its_nodes() {
    let d = tempfile::tempdir().unwrap();
    let j_of = |v: &serde_json::Value| v["J"].as_f64().unwrap();
    // The single-shot case.
    let case1 = scenario("collision-avoidance");
    let r = plan_into(&case1, &d.path().join("c1"));
    assert!(r["multiple_shooting"].is_null());
    let e = replayed(&case1, &d.path().join("c1/result.json"), &[]);
    assert!((j_of(&e) / j_of(&r) - 1.0).abs() < 1e-12, "{} against {}", e["J"], r["J"]);
    assert!(e["multiple_shooting_segments"].is_null());
    let Some(dem) = common::shared_terrain("geotiff/davosdorf.tif", "the davos part") else { return };
    let text = std::fs::read_to_string(common::scenario_path("davos")).unwrap();
    let one = text[..text.find("[[vehicles]]\nname = \"2\"").unwrap()]
        .replace("name = \"davos\"", "name = \"davos-one\"")
        .replace("../shared/terrain/geotiff/davosdorf.tif", dem.to_str().unwrap());
    let toml = write(d.path(), "davos-one.toml", &one);
    let out = d.path().join("out");
    let r = plan_into(&toml, &out);
    let segments = r["multiple_shooting"]["segments"].as_u64().expect("a multiple-shooting answer");
    assert!(segments > 1);
    let result = out.join("result.json");
    let trace = d.path().join("trace");
    let e = replayed(&toml, &result, &["--trace", trace.to_str().unwrap()]);
    assert_eq!(e["multiple_shooting_segments"].as_u64(), Some(segments));
    assert!((j_of(&e) / j_of(&r) - 1.0).abs() < 1e-12, "{} against {}", e["J"], r["J"]);
    assert_eq!(e["arrived"][0], true);
    assert!(e["miss"][0].as_f64().unwrap() < 1e-6, "{}", e["miss"]);
    // The trace ends on the target.
    let target = [12000.0, 14000.0];
    let t = std::fs::read_to_string(trace.join("candidate_0.csv")).unwrap();
    let last: Vec<f64> = t.lines().last().unwrap().split(',').skip(2).take(2).map(|v| v.parse().unwrap()).collect();
    assert!(((last[0] - target[0]).powi(2) + (last[1] - target[1]).powi(2)).sqrt() < 1e-3, "{last:?}");
    // The single shot of the parameters flies elsewhere.
    let p = &r["params"];
    let csv = write(d.path(), "p.csv", &format!("psi1\n{:.17e}\n", p["psi"][0].as_f64().unwrap()));
    let o = noe(&["eval", &toml, "--params", &csv]);
    assert!(o.status.success(), "{}", stderr(&o));
    let single: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let same = single["miss"][0].as_f64().is_some_and(|m| m < 1.0) && (j_of(&single) / j_of(&r) - 1.0).abs() < 1e-6;
    assert!(!same, "the single shot reproduces the answer: {single}");
    // Bad results: another scenario's, a node state cut short, both inputs at once.
    let o = noe(&["eval", &case1, "--result", result.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("field `scenario`"), "{}", stderr(&o));
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    doc["multiple_shooting"]["nodes"]["states"][3].as_array_mut().unwrap().pop();
    let cut = write(d.path(), "cut.json", &doc.to_string());
    let o = noe(&["eval", &toml, "--result", &cut]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("field `multiple_shooting.nodes`: state 3"), "{}", stderr(&o));
    let o = noe(&["eval", &toml, "--result", &cut, "--params", &csv]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
