//! Host twins of the WGSL structs, kept in sync with shaders/shared/types.wgsl; the test
//! `gpu_struct_sizes_match_wgsl` checks them against naga's layout for every vehicle count.
//! `Problem` and `Chunk` are fixed; `CandState` and `CandResult` hold NV-long arrays, so
//! their sizes and offsets are functions of the vehicle count ([`state_size`],
//! [`ResultLayout`]).

use bytemuck::{Pod, Zeroable};

use crate::constants::MAX_VEHICLES;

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
    /// Vehicle i's speed at [i / 4][i % 4].
    pub speed: [[f32; 4]; 2],
    pub veh: [[f32; 4]; MAX_VEHICLES],
    /// start_i − start_j at MAX_VEHICLES · i + j.
    pub offs: [[f32; 4]; MAX_VEHICLES * MAX_VEHICLES],
}

/// `Chunk` (uniform, dynamic offset).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuChunk {
    pub base: u32,
    pub count: u32,
    pub pad: [u32; 2],
}

/// Bytes of a `CandState` for `nv` vehicles: 4 nv + 2 slots, then t, alive, status, steps,
/// first_seen, since.
pub fn state_size(nv: usize) -> usize {
    4 * (4 * nv + 2) + 6 * 4
}

/// Word offsets of a `CandResult` for `nv` vehicles: status, steps, arrived, min_sep, c1,
/// c2, h_after, h_set, then arrival, miss and path (nv each) and final_xy (nv vec2, 8-byte
/// aligned); the struct's size rounds up to its 8-byte alignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResultLayout {
    pub arrival: usize,
    pub miss: usize,
    pub path: usize,
    pub final_xy: usize,
    /// Words in all.
    pub words: usize,
}

impl ResultLayout {
    pub fn for_nv(nv: usize) -> Self {
        let (arrival, miss, path) = (8, 8 + nv, 8 + 2 * nv);
        let final_xy = (8 + 3 * nv).next_multiple_of(2);
        ResultLayout { arrival, miss, path, final_xy, words: (final_xy + 2 * nv).next_multiple_of(2) }
    }
    pub fn bytes(&self) -> usize {
        4 * self.words
    }
}

/// Dynamic-offset stride of the chunk table (the WebGPU minimum alignment).
pub const CHUNK_STRIDE: u64 = 256;
