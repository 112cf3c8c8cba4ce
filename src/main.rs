//! The `noe` command line.

mod cli;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Parser;
use serde_json::json;

use cli::{Backend, BenchArgs, Cli, Command, EvalArgs, ModelArgs, Precision};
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

fn outcome_json(pb: &Problem, p: &Params, o: &Outcome, backend: &str, adapter: &str, precision: &str) -> serde_json::Value {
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
    let (outs, backend, adapter) = match a.backend {
        Backend::Cpu | Backend::Auto => {
            let outs = match a.precision {
                Precision::F64 => noe::cpu::evaluate::<f64>(&pb.dynamics(), &pb.geom, &pop, &pb.settings),
                Precision::F32 => noe::cpu::evaluate::<f32>(&pb.dynamics(), &pb.geom, &pop, &pb.settings),
            };
            (outs, "cpu", "cpu".to_string())
        }
        Backend::Gpu => bail!("the GPU backend is not built yet; use --backend cpu"),
    };
    let precision = match a.precision {
        Precision::F32 => "f32",
        Precision::F64 => "f64",
    };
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
    let run = |pop: &[Params]| -> Vec<Outcome> {
        match a.precision {
            Precision::F64 => noe::cpu::evaluate::<f64>(&pb.dynamics(), &pb.geom, pop, &pb.settings),
            Precision::F32 => noe::cpu::evaluate::<f32>(&pb.dynamics(), &pb.geom, pop, &pb.settings),
        }
    };
    // Warm-up on a slice, then the timed batch.
    run(&pop[..pop.len().min(1024)]);
    let t0 = Instant::now();
    let outs = run(&pop);
    let seconds = t0.elapsed().as_secs_f64();
    let steps: u64 = outs.iter().map(|o| o.steps).sum();
    let rate = steps as f64 / seconds;
    let threads = rayon::current_num_threads();
    let v = json!({
        "backend": "cpu",
        "adapter": "cpu",
        "model": pb.model.name(),
        "form": pb.form.name(),
        "precision": match a.precision { Precision::F32 => "f32", Precision::F64 => "f64" },
        "threads": threads,
        "population": a.population,
        "steps": a.steps,
        "candidate_steps": steps,
        "seconds": seconds,
        "candidate_steps_per_s": rate,
        "pipeline_seconds": 0.0,
    });
    if a.json {
        println!("{v}");
    } else {
        println!("backend   cpu ({threads} threads)\nmodel     {} / {}\npopulation {}\nsteps     {} (candidate-steps run: {steps})\nseconds   {seconds:.3}\nrate      {:.2} M candidate-steps/s", pb.model.name(), pb.form.name(), a.population, a.steps, rate / 1e6);
    }
    Ok(ExitCode::SUCCESS)
}
