//! The `noe` command line.

mod cli;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Parser;
use serde_json::json;

use cli::{BenchArgs, Cli, Command, EvalArgs, ModelArgs};
use noe::evaluator::Evaluator;
use noe::extremal::{integrate, Outcome, Trace};
use noe::params::Params;
use noe::problem::{Overrides, Problem};

fn overrides(m: &ModelArgs) -> Overrides {
    Overrides { model: m.model, form: m.form, dt: m.dt }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Eval(a) => eval(a),
        Command::Bench(a) => bench(a),
    };
    match r {
        Ok(code) => code,
        Err(err) => {
            eprintln!("noe: error: {err:#}");
            ExitCode::from(2)
        }
    }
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
    let pop = noe::population::read_params_csv(&a.params, &pb.geom)?;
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
    let dy = pb.dynamics::<f64>();
    let mut tr = Trace::new(every);
    integrate(&dy, pb.geom.initial_state::<f64>(p, pb.form), &pb.settings, &mut tr);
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
    let pop = noe::population::random_population(&pb.geom, a.population, 1);
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().ok();
    }
    let mut ev = Evaluator::open(a.backend, a.precision)?;
    let pipeline_seconds = match &mut ev {
        Evaluator::Gpu(g) => {
            g.split.budget = a.budget.max(1);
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
