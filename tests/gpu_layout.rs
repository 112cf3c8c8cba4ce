//! The host twins of the WGSL structs (src/backend/gpu/types.rs) have the sizes and member
//! offsets that naga computes for shaders/shared/types.wgsl, for every vehicle count and both
//! precisions.

use noe::backend::gpu::types::*;
use noe::backend::Precision;
use noe::constants::MAX_VEHICLES;

fn layout_of(nv: usize, p: Precision, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(noe::backend::gpu::integrate_wgsl(nv, p)).expect("kernel parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (*span, members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect());
            }
        }
    }
    panic!("struct {name} not in the kernel for {nv} vehicles");
}

/// Offsets of the problem block's members that its scalar prefix must not shift.
macro_rules! problem_offsets {
    ($ty:ty) => {
        [
            ("budget", std::mem::offset_of!($ty, budget)),
            ("prune", std::mem::offset_of!($ty, prune)),
            ("speed", std::mem::offset_of!($ty, speed)),
            ("prune_rate2", std::mem::offset_of!($ty, prune_rate2)),
            ("veh", std::mem::offset_of!($ty, veh)),
            ("offs", std::mem::offset_of!($ty, offs)),
        ]
    };
}

#[test]
fn gpu_struct_sizes_match_wgsl() {
    for p in [Precision::F32, Precision::F64] {
        let offsets = match p {
            Precision::F32 => problem_offsets!(GpuProblem),
            Precision::F64 => problem_offsets!(GpuProblem64),
        };
        for nv in 1..=MAX_VEHICLES {
            let what = format!("{nv} vehicles, {}", p.name());
            for (name, size) in [
                ("Problem", problem_size(p)),
                ("Chunk", std::mem::size_of::<GpuChunk>()),
                ("CandState", state_size(nv, p)),
                ("CandResult", ResultLayout::for_nv(nv, p).bytes),
            ] {
                let (span, members) = layout_of(nv, p, name);
                assert_eq!(span as usize, size, "{name}, {what}: WGSL {span} bytes, Rust {size}; members {members:?}");
            }
            let (_, m) = layout_of(nv, p, "Problem");
            let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize;
            for (field, rust) in offsets {
                assert_eq!(off(field), rust, "Problem.{field}, {what}");
            }
            // The result's members, in bytes.
            let (_, m) = layout_of(nv, p, "CandResult");
            let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize;
            let l = ResultLayout::for_nv(nv, p);
            assert_eq!(
                (off("min_sep"), off("arrival"), off("miss"), off("path"), off("final_xy")),
                (l.min_sep, l.arrival, l.miss, l.path, l.final_xy),
                "{what}"
            );
            assert_eq!(off("c1"), l.min_sep + l.real, "{what}");
            assert_eq!(off("h_set"), l.min_sep + 4 * l.real, "{what}");
        }
    }
}
