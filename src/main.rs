//! The `noe` command line. Exit codes: 0 success, 1 bad input or a runtime error, 2 usage
//! (clap's), 3 a plan with no feasible solution.

mod cli;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use serde_json::json;

use cli::{BenchArgs, Cli, Command, EvalArgs, ModelArgs, PlanArgs};
use noe::backend::{Evaluator, Precision};
use noe::files::OutputSet;
use noe::kernel::Outcome;
use noe::output::report;
use noe::problem::{Overrides, Params, Problem};

fn overrides(m: &ModelArgs) -> Overrides {
    Overrides { model: m.model, form: m.form, dt: m.dt }
}

/// The most memory a population may take, in bytes.
const MEMORY_LIMIT: u64 = 2_000_000_000;

/// A message cut for people: a line longer than any message of noe's own (an input may hold
/// a 100 MB line, which a parser's error echoes) keeps its first 200 characters.
fn cut(message: &str) -> String {
    const LONG: usize = 600;
    const KEEP: usize = 200;
    message
        .lines()
        .map(|l| match (l.char_indices().nth(LONG), l.char_indices().nth(KEEP)) {
            (Some(_), Some((i, _))) => format!("{}… ({} more characters)", &l[..i], l[i..].chars().count()),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Eval(a) => eval(a),
        Command::Bench(a) => bench(a),
        Command::Plan(a) => plan(a),
        Command::Shaders { out, workgroup } => shaders(&out, workgroup),
        Command::Terrain(cli::TerrainCommand::Info { file }) => terrain_info(&file),
        Command::Terrain(cli::TerrainCommand::Render { input, out, size }) => render(&input, &out, size),
    };
    match r {
        Ok(code) => code,
        Err(err) => {
            eprintln!("noe: error: {}", cut(&format!("{err:#}")));
            ExitCode::from(1)
        }
    }
}

/// Sets the worker threads of the CPU kernels.
fn threads(t: Option<u64>) -> anyhow::Result<()> {
    if let Some(t) = t {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t as usize)
            .build_global()
            .with_context(|| format!("--threads {t}: cannot start the thread pool"))?;
    }
    Ok(())
}

/// Refuses a population whose memory (bytes per candidate × candidates) passes the limit.
fn check_memory(what: &str, candidates: u64, per_candidate: u64) -> anyhow::Result<()> {
    let need = candidates.saturating_mul(per_candidate);
    if need > MEMORY_LIMIT {
        return Err(noe::Error::Memory {
            what: format!("{what} {candidates}"),
            need: noe::files::human(need),
            limit: noe::files::human(MEMORY_LIMIT),
            fix: format!("{per_candidate} bytes per candidate; use at most {}", MEMORY_LIMIT / per_candidate),
        }
        .into());
    }
    Ok(())
}

/// Bytes a candidate of a batch costs: its outcome and parameters, plus `extra`.
fn per_candidate(extra: usize) -> u64 {
    (std::mem::size_of::<Outcome>() + std::mem::size_of::<Params>() + extra) as u64
}

/// A DEM's header and statistics, or the grid a scenario builds (its DEM window opened,
/// cropped and resampled into the local frame).
fn terrain_info(input: &Path) -> anyhow::Result<ExitCode> {
    let info = if input.extension().is_some_and(|e| e == "toml") {
        let t0 = Instant::now();
        let pb = Problem::load(input, Overrides::default())?;
        report_h_ref(&pb);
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
            "h_ref": pb.scenario.cost.h_ref,
            "h_ref_is_min": pb.scenario.cost.h_ref_is_min,
            "least_cost_density": noe::problem::density::least_density(&pb.scenario, t),
            "frame": t.frame,
            "seconds": t0.elapsed().as_secs_f64(),
        })
    } else {
        let d = noe::terrain::dem::read(input)?;
        if let Some(w) = d.void_warning(input) {
            eprintln!("{w}");
        }
        d.info()
    };
    println!("{}", serde_json::to_string_pretty(&info)?);
    Ok(ExitCode::SUCCESS)
}

/// Says which h_ref `h_ref = "min"` chose.
fn report_h_ref(pb: &Problem) {
    let c = &pb.scenario.cost;
    if c.h_ref_is_min {
        eprintln!("noe: h_ref = \"min\": {:.2} {} (the lowest height of the terrain grid)", c.h_ref, pb.scenario.units);
    }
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

fn eval(a: EvalArgs) -> anyhow::Result<ExitCode> {
    threads(a.threads)?;
    let pb = Problem::load(&a.scenario, overrides(&a.model))?;
    report_h_ref(&pb);
    if let Some(dir) = &a.trace {
        std::fs::create_dir_all(dir).map_err(|err| noe::Error::Write { path: dir.clone(), err })?;
    }
    if let Some(path) = &a.result {
        return replay(&pb, path, &a);
    }
    let params = a.params.as_ref().expect("clap requires --params without --result");
    let pop = noe::problem::population::read_params_csv(params, &pb.geom)?;
    let mut ev = Evaluator::open(a.backend, a.precision)?;
    let outs = ev.evaluate(&pb, &pop)?;
    let (backend, adapter, precision) = (ev.backend(), ev.adapter(), ev.precision().name());
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for (p, o) in pop.iter().zip(&outs) {
        writeln!(w, "{}", report::outcome_json(&pb, p, o, backend, &adapter, precision))?;
    }
    w.flush()?;
    if let Some(dir) = &a.trace {
        for (k, p) in pop.iter().enumerate() {
            let points = noe::output::paths::trace(&pb, p, a.trace_every);
            report::write_csv(&dir.join(format!("candidate_{k}.csv")), &pb, &points)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `noe eval --result`: a plan's answer flown again (through its nodes where it has them).
fn replay(pb: &Problem, path: &Path, a: &EvalArgs) -> anyhow::Result<ExitCode> {
    let answer = noe::output::replay::read_result(path, pb)?;
    let o = answer.fly(pb);
    let mut line = report::outcome_json(pb, &answer.params, &o, "cpu", "", "f64");
    line["multiple_shooting_segments"] = json!(answer.nodes.as_ref().map(|nd| nd.times.len() + 1));
    println!("{line}");
    if let Some(dir) = &a.trace {
        report::write_csv(&dir.join("candidate_0.csv"), pb, &answer.trace(pb, a.trace_every))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn bench(a: BenchArgs) -> anyhow::Result<ExitCode> {
    threads(a.threads)?;
    let mut pb = Problem::load(&a.scenario, overrides(&a.model))?;
    // The population runs through host chunks of at most HOST_CHUNK candidates (parameters
    // drawn per chunk, outcomes dropped after counting), so a bench of 16M candidates needs
    // one chunk's memory; only the evaluations are timed.
    const HOST_CHUNK: u64 = 1 << 20;
    // Twice the device check's largest bench: a typo (1e9) would otherwise run for hours.
    const MAX_BENCH_POPULATION: u64 = 1 << 25;
    if a.population > MAX_BENCH_POPULATION {
        return Err(noe::Error::BadParameter {
            name: "--population".into(),
            value: a.population as f64,
            expected: format!(
                "at most {MAX_BENCH_POPULATION} candidates per bench: in one block it would need about {} GB of memory, and streamed through host chunks of {HOST_CHUNK} it would run for hours; use at most {MAX_BENCH_POPULATION}",
                a.population.saturating_mul(per_candidate(0)) / 1_000_000_000
            ),
        }
        .into());
    }
    let chunk = a.population.min(HOST_CHUNK);
    check_memory("--population (one host chunk)", chunk, per_candidate(0))?;
    pb.settings.t_max = a.steps as f64 * pb.settings.dt;
    let mut ev = Evaluator::open(a.backend, a.precision)?;
    let pipeline_seconds = match &mut ev {
        Evaluator::Gpu(g) => {
            g.split.budget = a.budget;
            g.split.batch = a.device_batch;
            g.pipeline_seconds
        }
        Evaluator::Cpu(_) => 0.0,
    };
    let chunks: Vec<(u64, usize)> =
        (0..a.population.div_ceil(chunk)).map(|k| (k, (a.population - k * chunk).min(chunk) as usize)).collect();
    let draw = |k: u64, len: usize| noe::problem::population::random_population(&pb.geom, len, 1 + k);
    // Warm-up (buffers, terrain upload, caches), then the timed batches.
    let first = draw(0, chunks[0].1);
    ev.evaluate(&pb, &first[..first.len().min(4096)])?;
    let mut best = f64::INFINITY;
    let mut steps = 0u64;
    for _ in 0..a.repeat {
        let (mut seconds, mut run) = (0.0, 0u64);
        for &(k, len) in &chunks {
            let pop = if k == 0 { first.clone() } else { draw(k, len) };
            let t0 = Instant::now();
            let outs = ev.evaluate(&pb, &pop)?;
            seconds += t0.elapsed().as_secs_f64();
            run += outs.iter().map(|o| o.steps).sum::<u64>();
        }
        best = best.min(seconds);
        steps = run;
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
        println!("batch       {best:.3} s (best of {})", a.repeat);
        println!("throughput  {:.2} M candidate-steps/s", rate / 1e6);
    }
    Ok(ExitCode::SUCCESS)
}

fn shaders(out: &std::path::Path, workgroup: u32) -> anyhow::Result<ExitCode> {
    let written = noe::backend::gpu::translate::translate_all(out, workgroup)?;
    let files: usize = written.iter().map(|w| w.files.len()).sum();
    println!("{}", serde_json::to_string_pretty(&written)?);
    eprintln!("noe: {} variants, {files} files in {}", written.len(), out.display());
    Ok(ExitCode::SUCCESS)
}

fn plan(a: PlanArgs) -> anyhow::Result<ExitCode> {
    use noe::search::{self as optimize, Options, Progress};
    threads(a.threads)?;
    let pb = Problem::load(&a.scenario, overrides(&a.model))?;
    report_h_ref(&pb);
    // The GA holds each candidate's genes twice (the population and its ranking) beside its
    // outcome and parameters.
    let per = per_candidate(2 * (24 + 8 * 2 * noe::scenario::MAX_VEHICLES));
    if let Some(p) = a.population {
        check_memory("--population", p, per)?;
    }
    // An --out that cannot take the outputs fails before any work.
    let set = OutputSet::begin(&a.out, report::PLAN_FILES)?;
    let mut ev = Evaluator::open_for(a.backend, Precision::F32, &pb, a.population.unwrap_or(16384) as usize)?;
    let t0 = Instant::now();
    // Without --population, the size from the problem (the mean flight's steps at the GA's dt).
    let ga_coarsen = a.ga_coarsen.unwrap_or_else(|| noe::search::budget::coarsening(&pb));
    let (population, mean_flight_steps) = match a.population {
        Some(p) => (p as usize, None),
        None => {
            let coarse = noe::search::at_step_factor(&pb, ga_coarsen);
            let (p, mean) = noe::search::budget::population(&coarse, ev.is_hardware_gpu());
            check_memory("the sized population", p as u64, per)?;
            (p, Some(mean))
        }
    };
    // After the backend's calibration batch: only the plan's own steps count.
    let steps_at_start = noe::backend::cpu::candidate_steps();
    let bar = if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(a.generations) };
    bar.set_style(indicatif::ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} {msg}")?);
    bar.set_prefix("GA");
    let opts = Options {
        seed: a.seed,
        population,
        generations: a.generations as usize,
        select: a.select,
        polish: a.polish as usize,
        ga_coarsen,
        islands: a.islands as usize,
        screen: a.screen as usize,
        patience: a.patience as usize,
        deadline: a.time_limit.map(|s| t0 + std::time::Duration::from_secs_f64(s)),
        prune: !a.no_prune,
        homotopy: true,
        rough_first: false,
        w_continuation: true,
    };
    // Each vehicle's value function (fast marching): its decoupled optimum seeds the GA.
    let t_fmm = Instant::now();
    let fields = noe::problem::value::fields(&pb);
    let fmm_seconds = t_fmm.elapsed().as_secs_f64();
    // Alone paths: each vehicle on its own (one unknown, ψ), over the same grid, from the
    // heading down its value function's gradient (a small GA beside it, as before). First,
    // because they tell the plan about the terrain: where one needed the roughness homotopy
    // (no single shot flies that route here), the plan starts with it (davos: the
    // single-shooting search spent ~6 s finding nothing).
    let mut alone = Vec::new();
    let t_alone = Instant::now();
    bar.set_prefix("alone");
    bar.set_message("each vehicle on its own");
    if pb.scenario.vehicles.len() > 1 {
        let o = Options { population: 256, generations: 12, polish: 2, screen: 8, ..opts };
        let alone_of = |i: usize, ev: &mut Evaluator| {
            optimize::alone::alone_path(&pb, i, (!a.no_value_seeds).then_some(&fields[i]), ev, &o)
        };
        if let Evaluator::Cpu(precision) = ev {
            // On the CPU each vehicle's path on a thread of its own (each path alone is
            // deterministic, so the same paths either way).
            use rayon::prelude::*;
            alone = (0..pb.scenario.vehicles.len())
                .into_par_iter()
                .map(|i| alone_of(i, &mut Evaluator::Cpu(precision)))
                .collect::<noe::error::Result<Vec<_>>>()?;
        } else {
            for i in 0..pb.scenario.vehicles.len() {
                alone.push(alone_of(i, &mut ev)?);
            }
        }
    }
    let alone_seconds = t_alone.elapsed().as_secs_f64();
    bar.set_prefix("GA");
    bar.set_message("");
    let opts = Options { rough_first: alone.iter().any(|(_, r)| r.smoothing_reached.is_some()), ..opts };
    // The decoupled optima and their alternative routes, and the best near-hits of fixed
    // clouds about each where the single-shooting search runs.
    let value_seeds = (!a.no_value_seeds).then(|| noe::search::cloud::ValueSeeds::new(&pb, &fields));
    let seeds = value_seeds.as_ref().map_or(&[][..], |v| &v.routes[..]);
    let clouds = |ev: &mut Evaluator| match &value_seeds {
        Some(v) => v.clouds(&pb, ev, &opts),
        None => Ok((Vec::new(), 0)),
    };
    let result = optimize::plan_seeded(&pb, &mut ev, &opts, seeds, clouds, |p| match p {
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
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let written = report::write_plan(
        &set,
        &report::PlanReport {
            pb: &pb,
            plan: &result,
            alone: &alone,
            fields: &fields,
            fmm_seconds,
            alone_seconds,
            value_seeded: !seeds.is_empty(),
            backend: ev.backend(),
            adapter: ev.adapter(),
            seed: a.seed,
            select: a.select,
            seconds,
            candidate_steps: noe::backend::cpu::candidate_steps() - steps_at_start,
            population,
            mean_flight_steps,
            ga_coarsen,
        },
    )?;
    set.commit()?;
    print!("{}", written.summary);
    println!("outputs in {}", a.out.display());
    if !result.feasible {
        eprintln!("noe: no feasible solution found; the best candidate is in {}", a.out.join("result.json").display());
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}
