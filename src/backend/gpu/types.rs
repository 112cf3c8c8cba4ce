//! Host twins of the WGSL structs, kept in sync with shaders/shared/types.wgsl; the test
//! `gpu_struct_sizes_match_wgsl` checks them against naga's layout for every vehicle count
//! and both precisions. `Problem` and `Chunk` are fixed per precision; `CandState` and
//! `CandResult` hold NV-long arrays, so their sizes and offsets are functions of the vehicle
//! count and of the precision's width ([`state_size`], [`ResultLayout`]).

use bytemuck::{Pod, Zeroable};

use crate::constants::MAX_VEHICLES;
use crate::kernel::Dynamics;
use crate::problem::Problem;
use crate::real::Real;
use crate::scenario::Model;

use super::Precision;

/// `Problem` (uniform) in precision `$r`. WGSL aligns `speed` (an array of vec4) to 16 bytes
/// in f32 and 32 in f64: `pad` holds the 4 (f32) or 8 (f64) bytes before it, which repr(C) would
/// not insert (its arrays align to their scalar).
macro_rules! problem_block {
    ($name:ident, $r:ty, $pad:literal) => {
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Pod, Zeroable)]
        pub struct $name {
            pub n: u32,
            pub model: u32,
            pub needs_slope: u32,
            pub count: u32,
            pub k: $r,
            pub w: $r,
            pub h_ref: $r,
            pub inv_h_scale: $r,
            pub dt: $r,
            pub t_max: $r,
            pub rc2: $r,
            pub rcol2: $r,
            pub inv_dx: $r,
            pub inv_dy: $r,
            pub umax: $r,
            pub vmax: $r,
            pub h_flat: $r,
            pub prune_above: $r,
            pub prune_c2: $r,
            pub budget: u32,
            pub first_pass: u32,
            pub init_stride: u32,
            pub prune: u32,
            pub pad: [u32; $pad],
            /// Vehicle i's speed at [i / 4][i % 4].
            pub speed: [[$r; 4]; 2],
            /// Vehicle i's squared early-stop rate (`kernel::prune`) at [i / 4][i % 4].
            pub prune_rate2: [[$r; 4]; 2],
            pub veh: [[$r; 4]; MAX_VEHICLES],
            /// start_i − start_j at MAX_VEHICLES · i + j.
            pub offs: [[$r; 4]; MAX_VEHICLES * MAX_VEHICLES],
        }

        impl ProblemBlock for $name {
            fn set_pass(&mut self, count: u32, first_pass: bool) {
                self.count = count;
                self.first_pass = first_pass as u32;
            }
        }

        impl $name {
            /// The block from the dynamics in the kernel's precision (the same rounding as
            /// the CPU kernel of that precision).
            pub fn of(pb: &Problem, dy: &Dynamics<$r>, budget: u32, init_stride: u32) -> Self {
                let c = |x: f64| <$r>::c(x);
                let mut p: Self = Zeroable::zeroed();
                p.n = dy.n as u32;
                p.model = (dy.model == Model::Ltp) as u32;
                p.needs_slope = dy.needs_slope as u32;
                p.k = dy.k;
                p.w = dy.w;
                p.h_ref = dy.h_ref;
                p.inv_h_scale = dy.inv_h_scale;
                p.dt = c(pb.settings.dt);
                p.t_max = c(pb.settings.t_max);
                p.rc2 = c(pb.settings.capture_radius * pb.settings.capture_radius);
                let rcol = c(pb.settings.collision_radius);
                p.rcol2 = rcol * rcol;
                p.inv_dx = dy.inv_dx;
                p.inv_dy = dy.inv_dy;
                p.umax = c((pb.terrain.nx - 1) as f64);
                p.vmax = c((pb.terrain.ny - 1) as f64);
                p.h_flat = c(pb.terrain.heights[0]);
                p.budget = budget;
                p.init_stride = init_stride;
                if let Some(b) = &dy.prune {
                    p.prune = 1;
                    p.prune_above = b.above;
                    p.prune_c2 = b.c2_weight;
                    for i in 0..dy.n {
                        p.prune_rate2[i / 4][i % 4] = b.rate2[i];
                    }
                }
                for i in 0..dy.n {
                    p.speed[i / 4][i % 4] = dy.speed[i];
                    p.veh[i] = [dy.target[i][0], dy.target[i][1], dy.start_grid[i][0], dy.start_grid[i][1]];
                    for j in 0..dy.n {
                        p.offs[MAX_VEHICLES * i + j] =
                            [dy.start_offset[i][j][0], dy.start_offset[i][j][1], c(0.0), c(0.0)];
                    }
                }
                p
            }
        }
    };
}

problem_block!(GpuProblem, f32, 1);
problem_block!(GpuProblem64, f64, 2);

/// What a pass changes in the problem block.
pub trait ProblemBlock: Pod {
    fn set_pass(&mut self, count: u32, first_pass: bool);
}

/// A precision the kernels run in, with its problem block.
pub trait GpuReal: Real + Pod {
    const PRECISION: Precision;
    type Block: ProblemBlock;
    fn block(pb: &Problem, dy: &Dynamics<Self>, budget: u32, init_stride: u32) -> Self::Block;
}

impl GpuReal for f32 {
    const PRECISION: Precision = Precision::F32;
    type Block = GpuProblem;
    fn block(pb: &Problem, dy: &Dynamics<f32>, budget: u32, init_stride: u32) -> GpuProblem {
        GpuProblem::of(pb, dy, budget, init_stride)
    }
}

impl GpuReal for f64 {
    const PRECISION: Precision = Precision::F64;
    type Block = GpuProblem64;
    fn block(pb: &Problem, dy: &Dynamics<f64>, budget: u32, init_stride: u32) -> GpuProblem64 {
        GpuProblem64::of(pb, dy, budget, init_stride)
    }
}

/// Bytes of one real in precision `p`.
pub fn real_bytes(p: Precision) -> usize {
    match p {
        Precision::F32 => 4,
        Precision::F64 => 8,
    }
}

/// Bytes of the problem block in precision `p`.
pub fn problem_size(p: Precision) -> usize {
    match p {
        Precision::F32 => std::mem::size_of::<GpuProblem>(),
        Precision::F64 => std::mem::size_of::<GpuProblem64>(),
    }
}

/// `Chunk` (uniform, dynamic offset).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuChunk {
    pub base: u32,
    pub count: u32,
    pub pad: [u32; 2],
}

/// Bytes of a `CandState` for `nv` vehicles in precision `p`: 4 nv + 2 reals, then the
/// real t, then alive, status, steps, first_seen, since (u32); the struct rounds up to the
/// real's alignment.
pub fn state_size(nv: usize, p: Precision) -> usize {
    let b = real_bytes(p);
    (b * (4 * nv + 2) + b + 5 * 4).next_multiple_of(b)
}

/// Byte offsets of a `CandResult` for `nv` vehicles in precision `p`: status, steps,
/// arrived (u32), then the reals min_sep, c1, c2, h_after, h_set (aligned to the real), then
/// arrival, miss and path (nv each) and final_xy (nv vec2, aligned to two reals); the
/// struct's size rounds up to that alignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResultLayout {
    /// Bytes of one real.
    pub real: usize,
    pub min_sep: usize,
    pub arrival: usize,
    pub miss: usize,
    pub path: usize,
    pub final_xy: usize,
    /// Bytes in all.
    pub bytes: usize,
}

impl ResultLayout {
    pub fn for_nv(nv: usize, p: Precision) -> Self {
        let b = real_bytes(p);
        let min_sep = 12usize.next_multiple_of(b);
        let arrival = min_sep + 5 * b;
        let (miss, path) = (arrival + nv * b, arrival + 2 * nv * b);
        let final_xy = (arrival + 3 * nv * b).next_multiple_of(2 * b);
        ResultLayout {
            real: b,
            min_sep,
            arrival,
            miss,
            path,
            final_xy,
            bytes: (final_xy + 2 * nv * b).next_multiple_of(2 * b),
        }
    }
}

/// Dynamic-offset stride of the chunk table (the WebGPU minimum alignment).
pub const CHUNK_STRIDE: u64 = 256;
