//! The `noe` command line.

mod cli;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Parser;
use serde_json::json;

use cli::{BenchArgs, Cli, Command, EvalArgs, ModelArgs, PlanArgs};
use noe::backend::{Evaluator, Precision};
use noe::kernel::{initial_state, integrate, Dynamics, Outcome, Trace};
use noe::problem::{Overrides, Params, Problem};

fn overrides(m: &ModelArgs) -> Overrides {
    Overrides { model: m.model, form: m.form, dt: m.dt }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Eval(a) => eval(a),
        Command::Bench(a) => bench(a),
        Command::Plan(a) => plan(a),
        Command::Terrain(cli::TerrainCommand::Info { file }) => terrain_info(&file),
        Command::Terrain(cli::TerrainCommand::Render { input, out, size }) => render(&input, &out, size),
    };
    match r {
        Ok(code) => code,
        Err(err) => {
            eprintln!("noe: error: {err:#}");
            ExitCode::from(2)
        }
    }
}

/// A DEM's header and statistics, or the grid a scenario builds (its DEM window opened,
/// cropped and resampled into the local frame).
fn terrain_info(input: &Path) -> anyhow::Result<ExitCode> {
    let info = if input.extension().is_some_and(|e| e == "toml") {
        let t0 = Instant::now();
        let pb = Problem::load(input, Overrides::default())?;
        let t = &pb.terrain;
        let (lo, hi) = t.min_max();
        json!({
            "scenario": input.display().to_string(),
            "source": t.source,
            "grid": [t.nx, t.ny],
            "spacing": [t.dx, t.dy],
            "region_x": [t.x0, t.x_max()],
            "region_y": [t.y0, t.y_max()],
            "units": pb.scenario.units,
            "min": lo,
            "max": hi,
            "frame": t.frame,
            "seconds": t0.elapsed().as_secs_f64(),
        })
    } else {
        let d = noe::terrain::dem::read(input)?;
        if d.voids > 0 {
            eprintln!(
                "noe: warning: {}: {} void (NoData) samples, filled by repeated averaging of their valid neighbours",
                input.display(),
                d.voids
            );
        }
        d.info()
    };
    println!("{}", serde_json::to_string_pretty(&info).unwrap());
    Ok(ExitCode::SUCCESS)
}

fn render(input: &Path, out: &Path, size: u32) -> anyhow::Result<ExitCode> {
    let is_scenario = input.extension().is_some_and(|e| e == "toml");
    let r = if is_scenario {
        noe::output::render::render_scenario(input, out, size)
    } else {
        noe::output::render::render_file(input, out, size)
    }?;
    println!(
        "wrote {} ({}×{} px, {:.1}…{:.1} m, contours every {} m)",
        out.display(),
        r.width,
        r.height,
        r.min_m,
        r.max_m,
        r.contour_interval_m
    );
    Ok(ExitCode::SUCCESS)
}

fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn outcome_json(
    pb: &Problem,
    p: &Params,
    o: &Outcome,
    backend: &str,
    adapter: &str,
    precision: &str,
) -> serde_json::Value {
    let n = o.n;
    json!({
        "params": {
            "s": p.s(),
            "psi1": p.psi[0],
            "psi2": if n > 1 { json!(p.psi[1]) } else { serde_json::Value::Null },
            "lambda_x1": pb.geom.lambda_x1(p),
        },
        "status": o.status.name(),
        "arrival_s": &o.arrival[..n],
        "arrived": &o.arrived[..n],
        "miss": &o.miss[..n],
        "min_separation": finite(o.min_separation),
        "c1": o.c1,
        "c2": o.c2,
        "J": o.c1 + o.c2,
        "final": &o.final_pos[..n],
        "path_length": &o.path_length[..n],
        "h_after_first_arrival": finite(o.h_after_first_arrival),
        "steps": o.steps,
        "model": pb.model.name(),
        "form": pb.form.name(),
        "precision": precision,
        "backend": backend,
        "adapter": adapter,
    })
}

fn eval(a: EvalArgs) -> anyhow::Result<ExitCode> {
    let pb = Problem::load(&a.scenario, overrides(&a.model))?;
    let pop = noe::problem::population::read_params_csv(&a.params, &pb.geom)?;
    if let Some(dir) = &a.trace {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create trace directory {}", dir.display()))?;
    }
    let mut ev = Evaluator::open(a.backend, a.precision)?;
    let outs = ev.evaluate(&pb, &pop)?;
    let (backend, adapter, precision) = (ev.backend(), ev.adapter(), ev.precision().name());
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for (p, o) in pop.iter().zip(&outs) {
        writeln!(w, "{}", outcome_json(&pb, p, o, backend, &adapter, precision))?;
    }
    w.flush()?;
    if let Some(dir) = &a.trace {
        for (k, p) in pop.iter().enumerate() {
            write_trace(&pb, p, a.trace_every, &dir.join(format!("candidate_{k}.csv")))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Re-integrates one candidate in f64 with a recorder and writes t,vehicle,x,y,h,psi.
fn write_trace(pb: &Problem, p: &Params, every: u64, path: &Path) -> anyhow::Result<()> {
    let dy = Dynamics::<f64>::of(pb);
    let mut tr = Trace::new(every);
    integrate(&dy, initial_state::<f64>(&pb.geom, p, pb.form), &pb.settings, &mut tr);
    let mut s = String::from("t,vehicle,x,y,h,psi\n");
    for q in &tr.points {
        s.push_str(&format!("{:.6},{},{:.6},{:.6},{:.6},{:.8}\n", q.t, q.vehicle + 1, q.x, q.y, q.h, q.psi));
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

fn bench(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let mut pb = Problem::load(&a.scenario, overrides(&a.model))?;
    if a.population == 0 || a.steps == 0 {
        bail!("--population and --steps must be positive");
    }
    pb.settings.t_max = a.steps as f64 * pb.settings.dt;
    let pop = noe::problem::population::random_population(&pb.geom, a.population, 1);
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().ok();
    }
    let mut ev = Evaluator::open(a.backend, a.precision)?;
    let pipeline_seconds = match &mut ev {
        Evaluator::Gpu(g) => {
            g.split.budget = a.budget.max(1);
            g.split.batch = a.device_batch.max(1);
            g.pipeline_seconds
        }
        Evaluator::Cpu(_) => 0.0,
    };
    // Warm-up (buffers, terrain upload, caches), then the timed batches.
    ev.evaluate(&pb, &pop[..pop.len().min(4096)])?;
    let mut best = f64::INFINITY;
    let mut steps = 0u64;
    for _ in 0..a.repeat.max(1) {
        let t0 = Instant::now();
        let outs = ev.evaluate(&pb, &pop)?;
        best = best.min(t0.elapsed().as_secs_f64());
        steps = outs.iter().map(|o| o.steps).sum();
    }
    let rate = steps as f64 / best;
    let v = json!({
        "backend": ev.backend(),
        "adapter": ev.adapter(),
        "model": pb.model.name(),
        "form": pb.form.name(),
        "precision": ev.precision().name(),
        "threads": rayon::current_num_threads(),
        "population": a.population,
        "steps": a.steps,
        "candidate_steps": steps,
        "seconds": best,
        "candidate_steps_per_s": rate,
        "pipeline_seconds": pipeline_seconds,
    });
    if a.json {
        println!("{v}");
    } else {
        println!("backend     {} — {}", ev.backend(), ev.adapter());
        println!("model       {} / {} ({})", pb.model.name(), pb.form.name(), ev.precision().name());
        println!("population  {}   steps ≤ {}   candidate-steps run {steps}", a.population, a.steps);
        println!("pipeline    {pipeline_seconds:.3} s (created once)");
        println!("batch       {best:.3} s (best of {})", a.repeat.max(1));
        println!("throughput  {:.2} M candidate-steps/s", rate / 1e6);
    }
    Ok(ExitCode::SUCCESS)
}

fn plan(a: PlanArgs) -> anyhow::Result<ExitCode> {
    use noe::output::report::{self, Path2};
    use noe::search::{self as optimize, Options, Progress};
    let pb = Problem::load(&a.scenario, overrides(&a.model))?;
    // Fail on an unwritable --out before any work.
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("--out {}: cannot create the directory", a.out.display()))?;
    let probe = a.out.join(".noe-write-test");
    std::fs::write(&probe, b"").with_context(|| format!("--out {}: not writable", a.out.display()))?;
    let _ = std::fs::remove_file(&probe);
    let mut ev = Evaluator::open(a.backend, Precision::F32)?;
    let t0 = Instant::now();
    let bar =
        if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(a.generations as u64) };
    bar.set_style(indicatif::ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} {msg}").unwrap());
    bar.set_prefix("GA");
    let opts = Options {
        seed: a.seed,
        population: a.population,
        generations: a.generations,
        select: a.select,
        polish: a.polish,
        ga_coarsen: a.ga_coarsen,
        islands: a.islands as usize,
        screen: a.screen,
    };
    let result = optimize::plan(&pb, &mut ev, &opts, |p| match p {
        Progress::Generation(g, _, best) => {
            bar.set_position(g as u64);
            bar.set_message(format!("best {best:.4}"));
        }
        Progress::Polish(k, n) => {
            if k == 0 {
                bar.set_prefix("polish");
                bar.set_message("along the hitting curve");
                bar.set_length(n as u64);
            }
            bar.set_position(k as u64);
        }
    })?;
    // Alone paths: each vehicle on its own (one unknown, ψ).
    let mut alone = Vec::new();
    if pb.scenario.vehicles.len() > 1 {
        for i in 0..pb.scenario.vehicles.len() {
            // Over the pair's grid, in the costate form (the 7-ODE form is a two-vehicle form).
            let single = pb.alone(i)?;
            let o = Options { population: 256, generations: 12, polish: 2, screen: 8, ..opts };
            let r = optimize::plan(&single, &mut ev, &o, |_| {})?;
            alone.push((single, r));
        }
    }
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let o = &result.outcome;
    let n = o.n;
    let mut paths = Vec::new();
    let pts = report::trace(&pb, &result.params, 5);
    for i in 0..n {
        paths.push(Path2 {
            vehicle: i,
            alone: false,
            arrival: o.arrival[i],
            points: pts.iter().filter(|q| q.vehicle == i).copied().collect(),
        });
    }
    for (i, (single, r)) in alone.iter().enumerate() {
        let mut p = report::trace(single, &r.params, 5);
        for q in &mut p {
            q.vehicle = i;
        }
        paths.push(Path2 { vehicle: i, alone: true, arrival: r.outcome.arrival[0], points: p });
    }
    report::write_csv(&a.out.join("trajectories.csv"), &pts)?;
    report::write_geojson(&a.out.join("trajectories.geojson"), &pb, &paths)?;
    let mut legend = vec![format!("{} ({}, {})", pb.scenario.name, pb.model.name(), ev.backend())];
    for i in 0..n {
        legend.push(format!("vehicle {}: {:.2} s (dashed)", i + 1, o.arrival[i]));
    }
    for (i, (_, r)) in alone.iter().enumerate() {
        legend.push(format!("vehicle {} alone: {:.2} s (solid)", i + 1, r.outcome.arrival[0]));
    }
    if n > 1 {
        legend.push(format!("min separation {:.1} {}", o.min_separation, pb.scenario.units));
    }
    legend.push(if result.feasible { "feasible".into() } else { "NOT feasible".into() });
    report::write_svg(&a.out.join("plot.svg"), &pb, &paths, &legend)?;
    let vehicles: Vec<serde_json::Value> = (0..n)
        .map(|i| {
            json!({
                "arrival_s": o.arrival[i],
                "miss": o.miss[i],
                "arrived": o.arrived[i],
                "alone_arrival_s": alone.get(i).map(|(_, r)| r.outcome.arrival[0]),
                "path_length": o.path_length[i],
            })
        })
        .collect();
    let doc = json!({
        "scenario": pb.scenario.name,
        "model": pb.model.name(),
        "form": pb.form.name(),
        "backend": ev.backend(),
        "adapter": ev.adapter(),
        "seed": a.seed,
        "params": {
            "s": result.params.s(),
            "psi1": result.params.psi[0],
            "psi2": if n > 1 { json!(result.params.psi[1]) } else { serde_json::Value::Null },
            "lambda_x1": pb.geom.lambda_x1(&result.params),
        },
        "vehicles": vehicles,
        "min_separation": finite(o.min_separation),
        "c1": o.c1,
        "c2": o.c2,
        "J": o.c1 + o.c2,
        "h_after_first_arrival": finite(o.h_after_first_arrival),
        "status": o.status.name(),
        "select": a.select,
        "evaluations": result.evaluations,
        "seconds": seconds,
        "feasible": result.feasible,
    });
    let path = a.out.join("result.json");
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(&doc)?)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    println!("{:<10} {:>10} {:>10} {:>12}", "vehicle", "arrival s", "miss", "alone s");
    for i in 0..n {
        let al = alone.get(i).map(|(_, r)| format!("{:.2}", r.outcome.arrival[0])).unwrap_or_else(|| "-".into());
        println!("{:<10} {:>10.3} {:>10.3} {:>12}", i + 1, o.arrival[i], o.miss[i], al);
    }
    if n > 1 {
        println!(
            "min separation {:.2} {}   c1 {:.4}   c2 {:.4}   J {:.4}",
            o.min_separation,
            pb.scenario.units,
            o.c1,
            o.c2,
            o.c1 + o.c2
        );
    }
    println!(
        "{} evaluations in {seconds:.1} s on {}; outputs in {}",
        result.evaluations,
        ev.adapter(),
        a.out.display()
    );
    if !result.feasible {
        eprintln!("noe: no feasible solution found; the best candidate is in {}", path.display());
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}
