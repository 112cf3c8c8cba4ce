//! The GPU backend: WGSL population kernels (`shaders/`) run through wgpu.
//!
//! A [`GpuContext`] is long-lived: it holds the device, the pipeline, the terrain texture and
//! the population buffers, and refills them with `queue.write_buffer` between GA generations.
//! The work is split in time (each pass runs at most `budget` RK4 iterations per candidate,
//! the flight resumes from `states` in the next pass) and in candidates (dispatch chunks of
//! at most `chunk` candidates; batches of at most `batch` candidates that also fit the
//! device's storage-binding limit), so no single dispatch runs long and device memory is
//! bounded, whatever the population or the flight time.

pub mod preprocess;
pub mod stages;
pub mod translate;
pub mod types;

use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use types::*;
use wgpu::util::DeviceExt;

use super::Precision;
pub use crate::constants::MAX_BUDGET;
use crate::error::{Error, Result};
use crate::kernel::{initial_state, Dynamics, Outcome, Status};
use crate::problem::{Params, Problem};
use crate::scenario::{Form, Model, MAX_VEHICLES};

/// A kernel's variant (`$p` is "f32" or "f64") for n vehicles after `#import` expansion and
/// unrolling (done and validated by build.rs).
macro_rules! kernel_variant {
    ($stem:literal, $p:literal, $n:expr) => {
        match $n {
            1 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv1.wgsl")),
            2 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv2.wgsl")),
            3 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv3.wgsl")),
            4 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv4.wgsl")),
            5 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv5.wgsl")),
            6 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv6.wgsl")),
            7 => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv7.wgsl")),
            _ => include_str!(concat!(env!("OUT_DIR"), "/", $stem, ".", $p, ".nv8.wgsl")),
        }
    };
}
pub(crate) use kernel_variant;

/// The population kernel for n vehicles in precision `p`.
pub fn integrate_wgsl(n: usize, p: Precision) -> &'static str {
    match p {
        Precision::F32 => kernel_variant!("integrate", "f32", n),
        Precision::F64 => kernel_variant!("integrate", "f64", n),
    }
}

/// How the work is split into dispatches.
#[derive(Clone, Copy, Debug)]
pub struct Split {
    /// Most RK4 loop iterations per candidate in one pass.
    pub budget: u32,
    /// Most candidates in one dispatch.
    pub chunk: u32,
    /// Most candidates on the device at once (`noe bench --device-batch`). A larger population
    /// runs batch after batch through the same buffers, so device memory (host RAM on
    /// lavapipe) stops growing at this size: 262144 × 224 B = 56 MiB of initial costates,
    /// states and results.
    pub batch: u32,
}

impl Default for Split {
    fn default() -> Self {
        // A batch of 262144 still fills a large discrete GPU (an H100 holds ~270 k resident
        // invocations) and is 64 k-candidate dispatch chunks four times over.
        Split { budget: 1024, chunk: 65536, batch: 1 << 18 }
    }
}

struct Buffers {
    capacity: usize,
    nv: usize,
    /// Candidates still flying after a pass (an atomic counter) and its read-back copy.
    running: wgpu::Buffer,
    running_read: wgpu::Buffer,
    init_stride: u32,
    init: wgpu::Buffer,
    _states: wgpu::Buffer,
    results: wgpu::Buffer,
    staging: wgpu::Buffer,
    chunks: wgpu::Buffer,
    chunk_capacity: usize,
    bind0: wgpu::BindGroup,
    bind1: wgpu::BindGroup,
}

/// The terrain's row cubics on the device: an RGBA32F texture for the f32 kernels, a
/// storage buffer of f64 for the f64 ones (shared/terrain_rows).
enum TerrainRows {
    Texture { _texture: wgpu::Texture, view: wgpu::TextureView },
    Buffer(wgpu::Buffer),
}

/// The terrain uploaded for one plan (known by `Terrain::id`).
struct DeviceTerrain {
    key: u64,
    rows: TerrainRows,
}

impl DeviceTerrain {
    fn binding(&self) -> wgpu::BindingResource<'_> {
        match &self.rows {
            TerrainRows::Texture { view, .. } => wgpu::BindingResource::TextureView(view),
            TerrainRows::Buffer(b) => b.as_entire_binding(),
        }
    }
}

/// Device, pipeline and reusable buffers.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Seconds spent creating the shader module and pipeline.
    pub pipeline_seconds: f64,
    /// What the kernels integrate in (f64 only where the adapter has SHADER_F64).
    pub precision: Precision,
    pipeline_layout: wgpu::PipelineLayout,
    /// One pipeline per (vehicle count, LTP, terrain sampled): override constants of the
    /// kernel.
    pipelines: std::collections::HashMap<(usize, bool, bool), wgpu::ComputePipeline>,
    layout0: wgpu::BindGroupLayout,
    layout1: wgpu::BindGroupLayout,
    uniform: wgpu::Buffer,
    lost: Arc<AtomicBool>,
    buffers: Option<Buffers>,
    terrain: Option<DeviceTerrain>,
    pub split: Split,
}

/// Bindings 0 and 1 of group 0 in every kernel: the problem (uniform) and the terrain's row
/// cubics (in f32 a read-only storage texture, in f64 a read-only storage buffer; see
/// `upload_terrain`).
pub(crate) fn problem_entries(precision: Precision) -> [wgpu::BindGroupLayoutEntry; 2] {
    let rows = match precision {
        Precision::F32 => wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::ReadOnly,
            format: wgpu::TextureFormat::Rgba32Float,
            view_dimension: wgpu::TextureViewDimension::D2,
        },
        Precision::F64 => wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
    };
    [
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry { binding: 1, visibility: wgpu::ShaderStages::COMPUTE, ty: rows, count: None },
    ]
}

/// A storage buffer binding of group 0.
pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The Vulkan loader and Mesa's drivers look for a display server when an instance is
/// created, and libwayland prints `error: XDG_RUNTIME_DIR is invalid or not set` when there
/// is no session; noe draws nothing, so an empty runtime directory of its own (once per
/// process, before the first instance) silences them.
fn quiet_display_servers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
            let dir = std::env::temp_dir().join(format!("noe-runtime-{}", std::process::id()));
            if std::fs::create_dir_all(&dir).is_ok() {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        }
    });
}

/// The adapter's name and backend, for every output.
pub fn adapter_label(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {})", info.name, info.backend, info.driver)
}

impl GpuContext {
    /// Opens the adapter named by `WGPU_ADAPTER_NAME` (a case-insensitive substring, e.g.
    /// `llvmpipe`), else the default high-performance one.
    pub fn new() -> Result<Self> {
        Self::open(Precision::F32, None)
    }

    /// As [`GpuContext::new`] with kernels in `precision`: f64 needs the adapter's
    /// SHADER_F64 feature, and an adapter without it is `Error::Unsupported` naming it.
    pub fn open(precision: Precision, limits: Option<wgpu::Limits>) -> Result<Self> {
        pollster::block_on(Self::new_async(precision, limits))
    }

    /// As [`GpuContext::new`], the device opened with `limits` instead of the adapter's own
    /// (for example `wgpu::Limits::downlevel_defaults()`, what the weakest adapters offer):
    /// batches and the terrain texture are sized from these.
    pub fn with_limits(limits: wgpu::Limits) -> Result<Self> {
        Self::open(Precision::F32, Some(limits))
    }

    async fn new_async(precision: Precision, want: Option<wgpu::Limits>) -> Result<Self> {
        quiet_display_servers();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(want) if !want.is_empty() => {
                let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&want.to_lowercase()))
                    .ok_or_else(|| {
                        Error::Gpu(format!("WGPU_ADAPTER_NAME={want} matches no adapter; found {names:?}"))
                    })?
            }
            _ => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    ..Default::default()
                })
                .await
                .map_err(|e| {
                    Error::Gpu(format!(
                        "no GPU adapter: {e} (install mesa-vulkan-drivers for lavapipe, or use --backend cpu)"
                    ))
                })?,
        };
        let info = adapter.get_info();
        let limits = want.unwrap_or_else(|| adapter.limits());
        let features = match precision {
            Precision::F32 => wgpu::Features::empty(),
            Precision::F64 if adapter.features().contains(wgpu::Features::SHADER_F64) => wgpu::Features::SHADER_F64,
            Precision::F64 => {
                return Err(Error::Unsupported {
                    what: format!("--precision f64 on {}", adapter_label(&info)),
                    fix: "this adapter has no SHADER_F64 (Metal and GL never do); use --precision f32 on it, or --backend cpu for f64".into(),
                })
            }
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("noe"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::Gpu(format!("cannot open {}: {e}", info.name)))?;
        let lost = Arc::new(AtomicBool::new(false));
        let flag = lost.clone();
        device.set_device_lost_callback(move |_reason, _msg| flag.store(true, Ordering::SeqCst));

        let t0 = Instant::now();
        let layout0 = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("problem"),
            entries: &[
                problem_entries(precision)[0],
                problem_entries(precision)[1],
                storage_entry(2, true),
                storage_entry(3, false),
                storage_entry(4, false),
                storage_entry(5, false),
            ],
        });
        let layout1 = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("chunk"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<GpuChunk>() as u64),
                },
                count: None,
            }],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("integrate"),
            bind_group_layouts: &[Some(&layout0), Some(&layout1)],
            immediate_size: 0,
        });
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("problem"),
            size: problem_size(precision) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut ctx = GpuContext {
            device,
            queue,
            info,
            limits,
            pipeline_seconds: 0.0,
            precision,
            pipeline_layout: pl,
            pipelines: Default::default(),
            layout0,
            layout1,
            uniform,
            lost,
            buffers: None,
            terrain: None,
            split: Split::default(),
        };
        // The two-vehicle simplified pipeline up front, so its creation is timed apart.
        ctx.pipeline(2, false, false)?;
        ctx.pipeline_seconds += t0.elapsed().as_secs_f64();
        Ok(ctx)
    }

    /// The pipeline specialised for `n` vehicles, the model and whether the terrain is
    /// sampled (created once, then cached).
    /// A shader or limit the driver rejects is `Error::Gpu` naming the adapter and the
    /// kernel (an error scope around the creation), never wgpu's uncaptured-error panic.
    fn pipeline(&mut self, n: usize, ltp: bool, terrain: bool) -> Result<wgpu::ComputePipeline> {
        if let Some(p) = self.pipelines.get(&(n, ltp, terrain)) {
            return Ok(p.clone());
        }
        let t0 = Instant::now();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("integrate.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(integrate_wgsl(n, self.precision))),
        });
        let constants =
            [("LTP", ltp as u32 as f64), ("TERRAIN", terrain as u32 as f64), ("WG", self.workgroup() as f64)];
        let p = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("integrate"),
            layout: Some(&self.pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!(
                "{} rejected the kernel integrate.wgsl ({}, NV = {n}, LTP = {ltp}, TERRAIN = {terrain}): {e}",
                adapter_label(&self.info),
                self.precision.name()
            )));
        }
        // Pipeline creation is lazy on some drivers: wait for it so the timing is honest.
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
        if !self.pipelines.is_empty() {
            self.pipeline_seconds += t0.elapsed().as_secs_f64();
        }
        self.pipelines.insert((n, ltp, terrain), p.clone());
        Ok(p)
    }

    /// Invocations per workgroup (the kernel's `WG` override).
    pub fn workgroup(&self) -> u32 {
        64
    }

    pub fn adapter(&self) -> String {
        adapter_label(&self.info)
    }

    /// Most candidates one batch can hold under the device's buffer limits.
    pub fn max_batch(&self) -> usize {
        let bind = self.limits.max_storage_buffer_binding_size as u64;
        let buf = self.limits.max_buffer_size;
        let p = self.precision;
        let per = state_size(MAX_VEHICLES, p).max(ResultLayout::for_nv(MAX_VEHICLES, p).bytes) as u64;
        (bind.min(buf) / per) as usize
    }

    /// Uploads the B-spline coefficients as an RGBA32F texture whose texel (col, row) holds
    /// the cubic of padded row `row` on cell `col` (`Terrain::row_cubics_f32`, the CPU f32
    /// kernels' form), so the kernel needs no y weights (LTP over hills: 5896 -> 5067
    /// instructions in llvmpipe's step loop): one fetch per row of a 4 × 4 stencil
    /// instead of four (on llvmpipe each fetch is a call into the texture function, and four
    /// times fewer of them made LTP over hills ~2× faster). 16 bytes per grid sample. Bound
    /// as a read-only storage texture: `textureLoad` on it takes llvmpipe's image path, 1.7×
    /// faster again than the sampled-texture fetch (LTP over hills 8–10 → 14–16.5 M/s under
    /// the same load); it is still a texture, with the same texels.
    fn upload_terrain(&mut self, pb: &Problem) -> Result<()> {
        let t = &pb.terrain;
        // Padded grid: (nx + 2) rows; a stencil starts at cells 0 ..= ny − 2 along y (the
        // cell index is clamped to ny − 2), one row cubic per cell.
        let ph = t.nx + 2;
        let (w, h) = ((t.ny - 1) as u32, ph as u32);
        // The terrain is known by its identity: a plan shares one grid across all its work.
        let key = t.id;
        if self.terrain.as_ref().is_some_and(|x| x.key == key) {
            return Ok(());
        }
        let max = self.limits.max_texture_dimension_2d;
        if self.precision == Precision::F32 && (w > max || h > max) {
            return Err(Error::Gpu(format!(
                "the terrain grid needs a {w}×{h} texture but {} allows at most {max}×{max}; increase terrain.spacing or use --backend cpu",
                self.info.name
            )));
        }
        let rows = match self.precision {
            Precision::F32 => {
                // The CPU f32 kernels' row cubics, texel for texel (the same layout).
                let packed = &t.row_cubics_f32;
                debug_assert_eq!(packed.len(), w as usize * ph * 4);
                let texture = self.device.create_texture_with_data(
                    &self.queue,
                    &wgpu::TextureDescriptor {
                        label: Some("terrain coefficients, four per texel"),
                        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                        mip_level_count: 1,
                        sample_count: 1,
                        dimension: wgpu::TextureDimension::D2,
                        format: wgpu::TextureFormat::Rgba32Float,
                        usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_DST,
                        view_formats: &[],
                    },
                    wgpu::util::TextureDataOrder::LayerMajor,
                    bytemuck::cast_slice(packed),
                );
                let view = texture.create_view(&Default::default());
                TerrainRows::Texture { _texture: texture, view }
            }
            Precision::F64 => {
                // Texture formats hold no f64: the same layout in a storage buffer.
                let bytes = w as u64 * ph as u64 * 32;
                let max = (self.limits.max_storage_buffer_binding_size as u64).min(self.limits.max_buffer_size);
                if bytes > max {
                    return Err(Error::Gpu(format!(
                        "the terrain grid's f64 row cubics need {bytes} bytes but {} binds at most {max}; increase terrain.spacing, use --precision f32 or --backend cpu",
                        self.info.name
                    )));
                }
                let rows = t.row_cubics_f64();
                let buffer = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("terrain row cubics (f64)"),
                    contents: bytemuck::cast_slice(&rows),
                    usage: wgpu::BufferUsages::STORAGE,
                });
                TerrainRows::Buffer(buffer)
            }
        };
        self.terrain = Some(DeviceTerrain { key, rows });
        self.buffers = None; // bind groups refer to the old view
        Ok(())
    }

    /// Buffers for `count` candidates of `nv` vehicles (the state and result layouts depend
    /// on the vehicle count).
    fn ensure_buffers(&mut self, count: usize, nv: usize, init_stride: u32, chunks: usize) {
        if let Some(b) = &self.buffers {
            if b.capacity >= count && b.nv == nv && b.init_stride == init_stride && b.chunk_capacity >= chunks {
                return;
            }
        }
        let cap = count.next_power_of_two().max(256).min(self.max_batch().max(count));
        let chunk_capacity = chunks.max(1).next_power_of_two();
        let d = &self.device;
        let mk = |label, size: u64, usage| {
            d.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        let p = self.precision;
        let init = mk("init", (cap * init_stride as usize * 4 * real_bytes(p)) as u64, U::STORAGE | U::COPY_DST);
        let states = mk("states", (cap * state_size(nv, p)) as u64, U::STORAGE);
        let layout = ResultLayout::for_nv(nv, p);
        let rsize = (cap * layout.bytes) as u64;
        let results = mk("results", rsize, U::STORAGE | U::COPY_SRC);
        // The read-back goes through a staging buffer of at most PIECE results, piece by
        // piece, straight into the outcomes: host memory stays at the outcomes themselves,
        // not two more copies of every result (staging + a Vec<GpuResult>: 224 B/candidate).
        let staging = mk("staging", (cap.min(PIECE) * layout.bytes) as u64, U::MAP_READ | U::COPY_DST);
        let chunk_buf = mk("chunks", chunk_capacity as u64 * CHUNK_STRIDE, U::UNIFORM | U::COPY_DST);
        let running = mk("running", 4, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let running_read = mk("running read-back", 4, U::MAP_READ | U::COPY_DST);
        let rows = self.terrain.as_ref().expect("terrain uploaded first").binding();
        let bind0 = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("problem"),
            layout: &self.layout0,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: self.uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: rows },
                wgpu::BindGroupEntry { binding: 2, resource: init.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: states.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: results.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: running.as_entire_binding() },
            ],
        });
        let bind1 = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("chunk"),
            layout: &self.layout1,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &chunk_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<GpuChunk>() as u64),
                }),
            }],
        });
        self.buffers = Some(Buffers {
            running,
            running_read,
            capacity: cap,
            nv,
            init_stride,
            init,
            _states: states,
            results,
            staging,
            chunks: chunk_buf,
            chunk_capacity,
            bind0,
            bind1,
        });
    }

    /// Integrates a population (costate form, in the context's precision) and returns one
    /// outcome per candidate.
    pub fn evaluate(&mut self, pb: &Problem, pop: &[Params]) -> Result<Vec<Outcome>> {
        if pb.form != Form::Costate {
            return Err(Error::Unsupported {
                what: "--form paper on the GPU".into(),
                fix: "the kernels integrate the costate form; use --backend cpu for the paper's 7-ODE form".into(),
            });
        }
        if self.lost.load(Ordering::SeqCst) {
            return Err(Error::Gpu(format!(
                "the device {} was lost; restart noe or use --backend cpu",
                self.info.name
            )));
        }
        self.upload_terrain(pb)?;
        let batch = self.max_batch().min(self.split.batch as usize).max(1);
        let mut out = Vec::with_capacity(pop.len());
        for part in pop.chunks(batch) {
            match self.precision {
                Precision::F32 => self.evaluate_batch::<f32>(pb, part, &mut out)?,
                Precision::F64 => self.evaluate_batch::<f64>(pb, part, &mut out)?,
            }
        }
        Ok(out)
    }

    /// Appends the outcomes of one batch to `out` (one vector for all batches: 280 B per
    /// candidate once, not twice).
    fn evaluate_batch<R: GpuReal>(&mut self, pb: &Problem, pop: &[Params], out: &mut Vec<Outcome>) -> Result<()> {
        let dy = Dynamics::<R>::of(pb);
        let n = dy.n;
        let init_stride = n.div_ceil(2) as u32;
        let max_groups = self.limits.max_compute_workgroups_per_dimension.max(1);
        let wg = self.workgroup();
        let chunk = self.split.chunk.clamp(wg, max_groups.saturating_mul(wg)) as usize;
        let nchunks = pop.len().div_ceil(chunk);
        self.ensure_buffers(pop.len(), n, init_stride, nchunks);
        // llvmpipe (lavapipe) counts the iterations of loops nested in a shader's outermost
        // loop against one limit of 65535 and silently breaks out when it is reached (seen,
        // before the per-vehicle loops were unrolled and the event code moved out of the
        // step loop: passes of 600 steps cut some candidates mid-step).
        let budget = self.split.budget.clamp(1, MAX_BUDGET);
        let mut prob = R::block(pb, &dy, budget, init_stride);
        let pipeline = self.pipeline(n, pb.model == Model::Ltp, dy.needs_slope)?;

        // Initial costates in the kernel's precision, packed two vehicles per vec4, built and uploaded PIECE
        // candidates at a time, so this vector does not grow with the population; each
        // submit hands that piece's wgpu staging copy to the queue.
        let b = self.buffers.as_ref().unwrap();
        let stride = init_stride as usize * 4;
        let mut init = vec![R::zero(); pop.len().min(PIECE) * stride];
        for (piece, part) in pop.chunks(PIECE).enumerate() {
            let init = &mut init[..part.len() * stride];
            for (k, p) in part.iter().enumerate() {
                let y = initial_state::<R>(&pb.geom, p, Form::Costate);
                for i in 0..n {
                    init[k * stride + 2 * i] = y[4 * i + 2];
                    init[k * stride + 2 * i + 1] = y[4 * i + 3];
                }
            }
            let offset = (piece * PIECE * stride * std::mem::size_of::<R>()) as u64;
            self.queue.write_buffer(&b.init, offset, bytemuck::cast_slice(init));
            self.queue.submit([]);
        }
        drop(init);
        let mut table = vec![0u8; nchunks * CHUNK_STRIDE as usize];
        for c in 0..nchunks {
            let base = c * chunk;
            let ch = GpuChunk { base: base as u32, count: (pop.len() - base).min(chunk) as u32, pad: [0; 2] };
            let o = c * CHUNK_STRIDE as usize;
            table[o..o + 16].copy_from_slice(bytemuck::bytes_of(&ch));
        }
        self.queue.write_buffer(&b.chunks, 0, &table);

        // A pass runs up to `budget` plain steps and one general (event) step per candidate;
        // passes go on until no candidate is still flying. The bound on passes is a guard
        // against a kernel that never finishes (each pass advances every flying candidate
        // by at least one step or one event).
        let steps = (pb.settings.t_max / pb.settings.dt).ceil() as u64;
        let max_passes = steps + 16 * (n * n) as u64 + 16;
        let mut pass = 0u64;
        loop {
            prob.set_pass(pop.len() as u32, pass == 0);
            // The first pass's encoding and dispatch are checked (an error scope): a limit
            // the dispatch breaks is an error naming the adapter; later passes repeat it.
            let scope = (pass == 0).then(|| self.device.push_error_scope(wgpu::ErrorFilter::Validation));
            self.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&prob));
            self.queue.write_buffer(&b.running, 0, bytemuck::bytes_of(&0u32));
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut cp = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("integrate"),
                    timestamp_writes: None,
                });
                cp.set_pipeline(&pipeline);
                cp.set_bind_group(0, &b.bind0, &[]);
                for c in 0..nchunks {
                    let count = (pop.len() - c * chunk).min(chunk) as u32;
                    cp.set_bind_group(1, &b.bind1, &[(c as u64 * CHUNK_STRIDE) as u32]);
                    cp.dispatch_workgroups(count.div_ceil(wg), 1, 1);
                }
            }
            enc.copy_buffer_to_buffer(&b.running, 0, &b.running_read, 0, 4);
            self.queue.submit([enc.finish()]);
            if let Some(e) = scope.and_then(|s| pollster::block_on(s.pop())) {
                return Err(Error::Gpu(format!(
                    "{} rejected the dispatch of integrate.wgsl ({}, NV = {n}, {} candidates in chunks of {chunk}): {e}",
                    adapter_label(&self.info),
                    R::NAME,
                    pop.len()
                )));
            }
            // One pass in flight at a time: the queue never holds more than one pass of work.
            let slice = b.running_read.slice(..);
            slice.map_async(wgpu::MapMode::Read, |_| {});
            self.wait()?;
            let running = {
                let view =
                    slice.get_mapped_range().map_err(|e| Error::Gpu(format!("reading the pass counter: {e}")))?;
                *bytemuck::from_bytes::<u32>(&view)
            };
            b.running_read.unmap();
            pass += 1;
            if running == 0 {
                break;
            }
            if pass >= max_passes {
                return Err(Error::Gpu(format!(
                    "{running} candidates still flying after {pass} passes (internal error)"
                )));
            }
        }
        let layout = ResultLayout::for_nv(n, R::PRECISION);
        let size = layout.bytes as u64;
        for start in (0..pop.len()).step_by(PIECE) {
            let bytes = (pop.len() - start).min(PIECE) as u64 * size;
            let mut enc = self.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&b.results, start as u64 * size, &b.staging, 0, bytes);
            self.queue.submit([enc.finish()]);
            let slice = b.staging.slice(..bytes);
            slice.map_async(wgpu::MapMode::Read, |_| {});
            self.wait()?;
            // Unmapped on every path: a staging buffer left mapped would fail the next batch.
            let converted = match slice.get_mapped_range() {
                Ok(view) => {
                    view.chunks_exact(layout.bytes).try_for_each(|r| outcome::<R>(&dy, &layout, r).map(|o| out.push(o)))
                }
                Err(e) => Err(Error::Gpu(format!("reading results back: {e}"))),
            };
            b.staging.unmap();
            converted?;
        }
        Ok(())
    }

    fn wait(&self) -> Result<()> {
        let r =
            self.device.poll(wgpu::PollType::Wait { submission_index: None, timeout: Some(Duration::from_secs(120)) });
        if self.lost.load(Ordering::SeqCst) {
            return Err(Error::Gpu(format!(
                "the device {} was lost during the batch; use --backend cpu or a smaller population",
                self.info.name
            )));
        }
        r.map(|_| ()).map_err(|e| Error::Gpu(format!("waiting for {}: {e}", self.info.name)))
    }
}

/// Candidates per upload and read-back piece (1.75 MiB of result staging).
const PIECE: usize = 1 << 14;

/// One candidate's outcome from its `CandResult` bytes.
fn outcome<R: GpuReal>(dy: &Dynamics<R>, layout: &ResultLayout, r: &[u8]) -> Result<Outcome> {
    let word = |o: usize| bytemuck::pod_read_unaligned::<u32>(&r[o..o + 4]);
    let real = |o: usize| bytemuck::pod_read_unaligned::<R>(&r[o..o + layout.real]).to_f64();
    let (status, steps, arrived) = (word(0), word(4), word(8));
    let b = layout.real;
    let f = |k: usize| real(layout.min_sep + k * b);
    let status = Status::from_code(status).ok_or_else(|| {
        Error::Gpu(format!(
            "a candidate ended with status code {status:#x} after {steps} steps: the passes ran out (internal error)"
        ))
    })?;
    let n = dy.n;
    let mut o = Outcome::new(n);
    o.status = status;
    o.steps = steps as u64;
    o.min_separation = if n > 1 { f(0) } else { f64::INFINITY };
    o.c1 = f(1);
    o.c2 = f(2);
    o.h_after_first_arrival = if f(4) == 1.0 { f(3) } else { f64::NAN };
    for i in 0..n {
        o.arrival[i] = real(layout.arrival + i * b);
        o.arrived[i] = (arrived >> i) & 1 == 1;
        o.miss[i] = real(layout.miss + i * b);
        o.path_length[i] = real(layout.path + i * b);
        let rel = [real(layout.final_xy + 2 * i * b), real(layout.final_xy + (2 * i + 1) * b)];
        o.final_pos[i] = [dy.starts[i][0] + rel[0], dy.starts[i][1] + rel[1]];
    }
    Ok(o)
}
