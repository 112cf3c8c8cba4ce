//! Where populations are integrated: the CPU kernels ([`cpu`]) or the WGSL ones ([`gpu`]),
//! behind the [`Evaluator`] the rest of the program uses, chosen once and kept (the GPU
//! context is long-lived).

pub mod cpu;
pub mod gpu;

use crate::error::Result;
use crate::kernel::Outcome;
use crate::problem::{Params, Problem};
use gpu::GpuContext;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The CPU kernels (rayon over candidates).
    Cpu,
    /// The WGSL kernels through wgpu; fails when no adapter exists.
    Gpu,
    /// A hardware GPU adapter when there is one, else the CPU (says so on stderr).
    Auto,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

pub enum Evaluator {
    Cpu(Precision),
    Gpu(Box<GpuContext>),
}

impl Evaluator {
    /// Opens a backend. `auto` falls back to the CPU with one line on stderr saying why.
    pub fn open(kind: BackendKind, precision: Precision) -> Result<Self> {
        match kind {
            BackendKind::Cpu => Ok(Evaluator::Cpu(precision)),
            // f64 where the adapter has SHADER_F64, else an error naming it.
            BackendKind::Gpu => Ok(Evaluator::Gpu(Box::new(GpuContext::open(precision, None)?))),
            BackendKind::Auto => match GpuContext::open(precision, None) {
                // A software adapter (lavapipe) runs the kernels on these same CPU cores,
                // slower than the CPU kernels themselves (see the benchmarks): take those.
                Ok(g) if g.info.device_type == wgpu::DeviceType::Cpu => {
                    eprintln!(
                        "noe: only a software GPU adapter ({}); evaluating on the CPU, which is faster here",
                        g.adapter()
                    );
                    Ok(Evaluator::Cpu(precision))
                }
                Ok(g) => Ok(Evaluator::Gpu(Box::new(g))),
                Err(e) => {
                    eprintln!("noe: no GPU ({e}); evaluating on the CPU");
                    Ok(Evaluator::Cpu(precision))
                }
            },
        }
    }

    /// Opens a backend for `pb`'s populations. `auto` decides by measurement, not by the
    /// adapter's name: with an adapter, one calibration batch (at most 8192 of the plan's
    /// candidates, at most 200 steps, after a warm-up that builds the pipeline) is timed on
    /// each backend, the faster is taken, and one line on stderr says which and why.
    pub fn open_for(kind: BackendKind, precision: Precision, pb: &Problem, population: usize) -> Result<Self> {
        if kind != BackendKind::Auto {
            return Self::open(kind, precision);
        }
        let mut gpu = match GpuContext::open(precision, None) {
            Ok(g) => Evaluator::Gpu(Box::new(g)),
            Err(e) => {
                eprintln!("noe: no GPU ({e}); evaluating on the CPU");
                return Ok(Evaluator::Cpu(precision));
            }
        };
        let mut cpu = Evaluator::Cpu(precision);
        let mut q = pb.clone();
        q.settings.t_max = q.settings.t_max.min(200.0 * q.settings.dt);
        let pop = crate::problem::population::random_population(&q.geom, population.clamp(256, 8192), 7);
        let rate = |ev: &mut Evaluator| -> Result<f64> {
            ev.evaluate(&q, &pop[..256])?;
            let t0 = std::time::Instant::now();
            let steps: u64 = ev.evaluate(&q, &pop)?.iter().map(|o| o.steps).sum();
            Ok(steps as f64 / t0.elapsed().as_secs_f64().max(1e-9))
        };
        let g = rate(&mut gpu)?;
        let c = rate(&mut cpu)?;
        let adapter = gpu.adapter();
        let pick = if g > c { gpu } else { cpu };
        eprintln!(
            "noe: --backend auto: gpu {adapter} {:.1} M candidate-steps/s, cpu ({} threads) {:.1} M on a calibration batch of {} candidates; using the {}",
            g / 1e6,
            rayon::current_num_threads(),
            c / 1e6,
            pop.len(),
            pick.backend()
        );
        Ok(pick)
    }

    pub fn backend(&self) -> &'static str {
        match self {
            Evaluator::Cpu(_) => "cpu",
            Evaluator::Gpu(_) => "gpu",
        }
    }

    pub fn adapter(&self) -> String {
        match self {
            Evaluator::Cpu(_) => format!("cpu ({} threads)", rayon::current_num_threads()),
            Evaluator::Gpu(g) => g.adapter(),
        }
    }

    /// Whether populations run on a GPU that is not a software adapter.
    pub fn is_hardware_gpu(&self) -> bool {
        matches!(self, Evaluator::Gpu(g) if g.info.device_type != wgpu::DeviceType::Cpu)
    }

    pub fn precision(&self) -> Precision {
        match self {
            Evaluator::Cpu(p) => *p,
            Evaluator::Gpu(g) => g.precision,
        }
    }

    /// Evaluates every candidate, in order.
    pub fn evaluate(&mut self, pb: &Problem, pop: &[Params]) -> Result<Vec<Outcome>> {
        let out = match self {
            Evaluator::Cpu(Precision::F64) => cpu::evaluate::<f64>(pb, pop),
            Evaluator::Cpu(Precision::F32) => cpu::evaluate::<f32>(pb, pop),
            Evaluator::Gpu(g) => g.evaluate(pb, pop)?,
        };
        cpu::count_steps(&out);
        Ok(out)
    }
}
