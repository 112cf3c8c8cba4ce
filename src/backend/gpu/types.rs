//! Host twins of the WGSL structs. Kept in sync with shaders/shared/types.wgsl; the test
//! `gpu_struct_sizes_match_wgsl` checks the sizes and offsets against naga's layout.

use bytemuck::{Pod, Zeroable};

/// `Problem` (uniform).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuProblem {
    pub n: u32,
    pub model: u32,
    pub needs_slope: u32,
    pub count: u32,
    pub k: f32,
    pub w: f32,
    pub h_ref: f32,
    pub inv_h_scale: f32,
    pub dt: f32,
    pub t_max: f32,
    pub rc2: f32,
    pub rcol2: f32,
    pub inv_dx: f32,
    pub inv_dy: f32,
    pub umax: f32,
    pub vmax: f32,
    pub h_flat: f32,
    pub budget: u32,
    pub first_pass: u32,
    pub init_stride: u32,
    pub speed: [f32; 4],
    pub veh: [[f32; 4]; 4],
    pub offs: [[f32; 4]; 16],
}

/// `Chunk` (uniform, dynamic offset).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuChunk {
    pub base: u32,
    pub count: u32,
    pub pad: [u32; 2],
}

/// `CandState` (storage, GPU only).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuState {
    pub y: [f32; 18],
    pub t: f32,
    pub alive: u32,
    pub status: u32,
    pub steps: u32,
    pub first_seen: u32,
    pub since: u32,
}

/// `CandResult` (storage, read back).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuResult {
    pub status: u32,
    pub steps: u32,
    pub arrived: u32,
    pub min_sep: f32,
    pub c1: f32,
    pub c2: f32,
    pub h_after: f32,
    pub h_set: f32,
    pub arrival: [f32; 4],
    pub miss: [f32; 4],
    pub final_xy: [[f32; 4]; 2],
    pub path: [f32; 4],
}

/// Dynamic-offset stride of the chunk table (the WebGPU minimum alignment).
pub const CHUNK_STRIDE: u64 = 256;
