//! Command-line options (clap derive). Counts are bounded here (a zero or an absurd count is
//! a usage error, exit code 2); what depends on the scenario (memory, steps) is checked when
//! it is loaded (exit code 1).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
pub use noe::backend::{BackendKind as Backend, Precision};
use noe::scenario::{Form, Model};

/// Exit codes and the cost, for `noe --help`.
const AFTER_HELP: &str = "\
Exit codes: 0 success; 1 bad input (scenario, DEM, parameter file, a flag's value for this \
scenario) or a runtime error, with a message naming the file, the key and the fix; 2 usage \
(an unknown flag, a value out of its range); 3 `plan` found no feasible solution (its best \
candidate is still written).

Scenarios are TOML files (see scenarios/ and the README). The cost density a vehicle pays per \
second is L = (1 - K) + K f̂ with f̂ = (h - h_ref)/h_scale, the masking height: how far it flies \
above the reference height h_ref, in units of h_scale. L must stay positive over the whole \
terrain, or time spent low lowers the cost and the problem has no minimum: the region's lowest \
height is a safe h_ref, and `h_ref = \"min\"` takes exactly that. A scenario whose L reaches 0 \
is refused with the values that fix it.";

#[derive(Parser, Debug)]
#[command(
    name = "noe",
    version,
    about = "Nap-of-the-earth flight planning for several aircraft by indirect shooting",
    long_about = "noe plans coordinated terrain-following, terrain-masking flight for several \
constant-speed aircraft (Twigg, Calise & Johnson, AIAA 2005-7098). Each candidate is an extremal \
of the minimum principle fixed by a few initial values (s, psi1, psi2); populations of candidates \
are integrated in parallel, on the GPU or on the CPU.",
    after_help = AFTER_HELP
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Plan: each vehicle's value function by fast marching seeds a genetic algorithm over the
    /// N − 1 costate shares and N headings, Newton polish in f64, the answer chosen as --select
    /// says; writes result.json, trajectories.csv/.geojson, plot.svg/.png and value-N.png.
    #[command(after_help = AFTER_HELP)]
    Plan(PlanArgs),
    /// Integrate given candidates and print one JSON object per candidate.
    #[command(after_help = AFTER_HELP)]
    Eval(EvalArgs),
    /// Measure population throughput (RK4 candidate-steps per second).
    Bench(BenchArgs),
    /// Inspect or draw a DEM file (SRTM .hgt, DTED .dt0/1/2, ESRI .asc, GeoTIFF; optionally
    /// .gz) or a scenario's terrain.
    #[command(subcommand)]
    Terrain(TerrainCommand),
    /// Write every GPU kernel variant (kernel × vehicle count × model × flat or sampled
    /// terrain; f32) as the expanded WGSL and as naga's SPIR-V, GLSL ES 3.10 compute, HLSL 5.1
    /// and MSL 2.0, one file per entry point, and list them as JSON. A variant that does not
    /// translate is an error (exit 1).
    Shaders {
        /// Directory to write into (created).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The workgroup size the translations are specialised for.
        #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=1024))]
        workgroup: u32,
    },
}

#[derive(Subcommand, Debug)]
pub enum TerrainCommand {
    /// Format, size, CRS, bounds, pixel size, min/max and voids of a DEM, as JSON; given a
    /// scenario (.toml), the grid it builds (size, spacing, region, heights, georeference),
    /// its least cost density and where it lies, and the seconds it took to open, crop and
    /// resample the DEM.
    Info {
        /// A DEM file or a scenario TOML.
        file: PathBuf,
    },
    /// Draw a hillshade with hypsometric tint and contours as a PNG. Given a scenario (.toml),
    /// draw its terrain with the region dashed, starts as circles and targets as crosses
    /// (a DEM-backed scenario shows the DEM around the region).
    Render {
        /// A DEM file or a scenario TOML.
        input: PathBuf,
        /// The PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
        /// Pixels along the longer side.
        #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(64..=8192))]
        size: u32,
    },
}

/// Most worker threads a command may ask for.
pub const MAX_THREADS: u64 = 256;

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Scenario TOML file.
    pub scenario: PathBuf,
    /// Output directory: its set of outputs is replaced whole when the plan is written (a
    /// directory holding other files is refused before any work).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Random seed: the same seed gives the same result.json on the same backend.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// paper: lowest c1 among feasible hitting extremals; cost: lowest J = c1 + c2.
    #[arg(long, value_enum, default_value = "paper")]
    pub select: noe::search::Select,
    /// Where the GA's populations are integrated: cpu, gpu (fails without an adapter), or
    /// auto (times one calibration batch on the GPU and on the CPU and takes the faster).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Candidates per generation. Default: sized from the problem, ~1e6 candidate-steps per
    /// generation (×64 on a hardware GPU) over the mean flight's steps at the GA's dt, a power
    /// of two from 4096 to 65536; result.json says which.
    #[arg(long, value_parser = clap::value_parser!(u64).range(8..))]
    pub population: Option<u64>,
    /// Generations of the GA (each one batch of --population candidates).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub generations: u64,
    /// Distinct screened candidates polished in f64: c1 or J minimised along the hitting curve
    /// by Newton steps, every trial shot back onto the targets (each a few rounds, the best two
    /// of one or two vehicles then to the end).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub polish: u64,
    /// The GA's population is split into N islands that evolve apart, so that several basins
    /// survive to the polish (at most one island per 32 candidates).
    #[arg(long, default_value_t = 8, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub islands: u64,
    /// Distinct GA candidates shot onto the targets (at the GA's dt) and ranked by the
    /// selected cost there; the best --polish of them are polished.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub screen: u64,
    /// The GA, the screen and the polish's first stages integrate with N × the scenario's dt
    /// (they rank candidates and find basins; the answer is polished at the scenario's dt).
    /// 1: the scenario's dt throughout. Default: 8, halved until the fastest vehicle's step
    /// is at most half a terrain cell.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=16))]
    pub ga_coarsen: Option<u32>,
    /// The GA stops when its best cost has not improved for N generations (0: runs all
    /// --generations).
    #[arg(long, default_value_t = 4, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000))]
    pub patience: u64,
    /// Answer with the best found so far after S seconds of search (the GA stops at its next
    /// generation, the screen and the polish at their next round); the summary and
    /// result.json's `stopped` say so.
    #[arg(long, value_name = "S", value_parser = positive_seconds)]
    pub time_limit: Option<f64>,
    /// Integrate every GA candidate to its end: no early stop of the hopeless ones (those
    /// whose cost so far plus a lower bound on their cost to go passes the previous
    /// generation's median). The answer is the same; only the steps taken differ.
    #[arg(long)]
    pub no_prune: bool,
    /// Leave the value-function seeds out of the GA's first generation (the blind search,
    /// for comparison).
    #[arg(long)]
    pub no_value_seeds: bool,
    /// CPU threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_THREADS))]
    pub threads: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// A time limit: finite, positive, at most a day.
fn positive_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 86_400.0 {
        Ok(v)
    } else {
        Err(format!("{s}: must be a number of seconds in (0, 86400]"))
    }
}

#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// Equations of motion (default: the scenario's `model`).
    #[arg(long, value_enum)]
    pub model: Option<Model>,
    /// Costate form (reference) or the paper's reduced 7-ODE form (simplified, two vehicles).
    #[arg(long, value_enum)]
    pub form: Option<Form>,
    /// RK4 step in seconds (default: the scenario's integration.dt); at most 1e8 steps of it
    /// may fit in integration.t_max.
    #[arg(long)]
    pub dt: Option<f64>,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Scenario TOML file.
    pub scenario: PathBuf,
    /// CSV of candidates with header `s,psi1,psi2`, `lambda_x1,psi1,psi2` (radians) or `psi1`.
    #[arg(long, required_unless_present = "result", conflicts_with = "result")]
    pub params: Option<PathBuf>,
    /// A `noe plan` result.json: its answer flown again over the scenario, through its
    /// multiple-shooting nodes where it has them (rough ground, where the single shot of its
    /// parameters does not reproduce it), on the CPU in f64 as the plan reports it.
    #[arg(long, value_name = "FILE")]
    pub result: Option<PathBuf>,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Kernel precision. f64 on the GPU needs the adapter's SHADER_F64 (Vulkan, DX12; not GL
    /// or Metal): without it `--backend gpu` is an error and `auto` takes the CPU.
    #[arg(long, value_enum, default_value = "f64")]
    pub precision: Precision,
    /// Where the candidates are integrated.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: Backend,
    /// Write each candidate's sampled trajectory as DIR/candidate_N.csv (t,vehicle,x,y,h,psi).
    #[arg(long, value_name = "DIR")]
    pub trace: Option<PathBuf>,
    /// Keep every N-th step in traces.
    #[arg(long, default_value_t = 10, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub trace_every: u64,
    /// CPU threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_THREADS))]
    pub threads: Option<u64>,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario TOML file.
    pub scenario: PathBuf,
    /// Candidates per batch.
    #[arg(long, default_value_t = 65536, value_parser = clap::value_parser!(u64).range(1..))]
    pub population: u64,
    /// Most RK4 steps per candidate (t_max = steps × dt); candidates that arrive, collide or
    /// leave the terrain stop early, and only the steps run are counted.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub steps: u64,
    /// Where the candidates are integrated.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    /// Kernel precision. f64 on the GPU needs the adapter's SHADER_F64 (Vulkan, DX12; not GL
    /// or Metal): without it `--backend gpu` is an error.
    #[arg(long, value_enum, default_value = "f32")]
    pub precision: Precision,
    /// GPU: most RK4 iterations per candidate in one pass (the default is what `plan` runs).
    #[arg(long, default_value_t = noe::backend::gpu::Split::default().budget, value_parser = clap::value_parser!(u32).range(1..=noe::constants::MAX_BUDGET as i64))]
    pub budget: u32,
    /// GPU: most candidates on the device at once; a larger population runs through the same
    /// device buffers in turns (224 bytes of device memory per candidate on the device).
    #[arg(long, default_value_t = noe::backend::gpu::Split::default().batch, value_parser = clap::value_parser!(u32).range(1..))]
    pub device_batch: u32,
    /// Repeat the timed batch this many times and report the best.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,
    #[command(flatten)]
    pub model: ModelArgs,
    /// CPU threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_THREADS))]
    pub threads: Option<u64>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}
