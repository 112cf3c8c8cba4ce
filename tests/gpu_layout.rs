//! The host twins of the WGSL structs (src/backend/gpu/types.rs) have the sizes and member
//! offsets that naga computes for shaders/shared/types.wgsl, for every vehicle count.

use noe::backend::gpu::types::*;
use noe::constants::MAX_VEHICLES;

fn layout_of(nv: usize, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(noe::backend::gpu::integrate_wgsl(nv)).expect("kernel parses");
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

#[test]
fn gpu_struct_sizes_match_wgsl() {
    for nv in 1..=MAX_VEHICLES {
        for (name, size) in [
            ("Problem", std::mem::size_of::<GpuProblem>()),
            ("Chunk", std::mem::size_of::<GpuChunk>()),
            ("CandState", state_size(nv)),
            ("CandResult", ResultLayout::for_nv(nv).bytes()),
        ] {
            let (span, members) = layout_of(nv, name);
            assert_eq!(
                span as usize, size,
                "{name}, {nv} vehicles: WGSL {span} bytes, Rust {size}; members {members:?}"
            );
        }
        // Offsets that the scalar prefix must not shift.
        let (_, m) = layout_of(nv, "Problem");
        let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize;
        assert_eq!(off("budget"), std::mem::offset_of!(GpuProblem, budget));
        assert_eq!(off("speed"), std::mem::offset_of!(GpuProblem, speed));
        assert_eq!(off("veh"), std::mem::offset_of!(GpuProblem, veh));
        assert_eq!(off("offs"), std::mem::offset_of!(GpuProblem, offs));
        // The result's arrays, in words.
        let (_, m) = layout_of(nv, "CandResult");
        let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize / 4;
        let l = ResultLayout::for_nv(nv);
        assert_eq!(
            (off("arrival"), off("miss"), off("path"), off("final_xy")),
            (l.arrival, l.miss, l.path, l.final_xy),
            "{nv} vehicles"
        );
    }
}
