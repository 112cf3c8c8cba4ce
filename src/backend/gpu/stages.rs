//! The stages of the WGSL integrator run one at a time on given records (shaders/stages.wgsl),
//! so that tests compare each stage with its CPU twin: the right-hand side, the terrain
//! sample, the Hermite interpolant, the bracketed root and one event step. Records are flat
//! 32-bit words (f32 as bits); their layouts are the `*_IN` / `*_OUT` strides below, in the
//! order the kernel's comments give.

use std::borrow::Cow;

use super::types::GpuProblem;
use super::{problem_entries, storage_entry, GpuContext, Precision};
use crate::constants::MAX_VEHICLES;
use crate::error::{Error, Result};
use crate::kernel::{Dynamics, NS};
use crate::problem::Problem;
use crate::scenario::Model;

/// Words per record of each entry point: (input, output).
pub const RHS: (usize, usize) = (NS + 1, NS + 2);
pub const TERRAIN: (usize, usize) = (3, 7);
pub const HERMITE: (usize, usize) = (10, 4);
pub const BRACKET: (usize, usize) = (14, 1);
pub const EVENT_STEP: (usize, usize) = (2 * NS + 5, 2 * NS + 6 + 7 + 3 * MAX_VEHICLES);

/// The stage kernel for n vehicles (expanded and validated by build.rs).
pub fn stages_wgsl(n: usize) -> &'static str {
    super::kernel_variant!("stages", "f32", n)
}

impl GpuContext {
    /// Runs `entry` of the stage kernel over `input` (records of `stride.0` words) for the
    /// problem's vehicle count, model and terrain; returns the output records.
    pub fn run_stage(&mut self, pb: &Problem, entry: &str, stride: (usize, usize), input: &[u32]) -> Result<Vec<u32>> {
        let records = input.len() / stride.0;
        if records == 0 || input.len() % stride.0 != 0 {
            return Err(Error::Gpu(format!(
                "{entry}: {} input words are not whole records of {}",
                input.len(),
                stride.0
            )));
        }
        if self.precision != Precision::F32 {
            return Err(Error::Unsupported {
                what: format!("the stage kernel on a {} context", self.precision.name()),
                fix: "its records are f32 words: open the context with GpuContext::new()".into(),
            });
        }
        self.upload_terrain(pb)?;
        let dy = Dynamics::<f32>::of(pb);
        let prob = GpuProblem::of(pb, &dy, 1, 1);
        self.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&prob));
        let d = &self.device;
        let [problem, terrain] = problem_entries(Precision::F32);
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("stages"),
            entries: &[problem, terrain, storage_entry(2, true), storage_entry(3, false)],
        });
        let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("stages"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("stages.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(stages_wgsl(dy.n))),
        });
        let constants = [("LTP", (pb.model == Model::Ltp) as u32 as f64), ("TERRAIN", dy.needs_slope as u32 as f64)];
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pl),
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        use wgpu::util::DeviceExt;
        use wgpu::BufferUsages as U;
        let inbuf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("stage input"),
            contents: bytemuck::cast_slice(input),
            usage: U::STORAGE,
        });
        let bytes = (records * stride.1 * 4) as u64;
        let outbuf = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("stage output"),
            size: bytes,
            usage: U::STORAGE | U::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("stage read-back"),
            size: bytes,
            usage: U::MAP_READ | U::COPY_DST,
            mapped_at_creation: false,
        });
        let rows = self.terrain.as_ref().expect("terrain uploaded").binding();
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("stages"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: self.uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: rows },
                wgpu::BindGroupEntry { binding: 2, resource: inbuf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: outbuf.as_entire_binding() },
            ],
        });
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut cp =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(entry), timestamp_writes: None });
            cp.set_pipeline(&pipeline);
            cp.set_bind_group(0, &bind, &[]);
            cp.dispatch_workgroups((records as u32).div_ceil(64), 1, 1);
        }
        enc.copy_buffer_to_buffer(&outbuf, 0, &staging, 0, bytes);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.wait()?;
        let out = {
            let view =
                slice.get_mapped_range().map_err(|e| Error::Gpu(format!("reading {entry}'s output back: {e}")))?;
            bytemuck::cast_slice::<u8, u32>(&view).to_vec()
        };
        staging.unmap();
        Ok(out)
    }
}
