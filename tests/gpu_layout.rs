//! The host twins of the WGSL structs (src/gpu/types.rs) have the sizes and member offsets
//! that naga computes for shaders/shared/types.wgsl.

use noe::backend::gpu::types::*;

fn layout_of(name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(noe::backend::gpu::integrate_wgsl(2)).expect("kernel parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    for (h, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let _ = h;
                return (*span, members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect());
            }
        }
    }
    panic!("struct {name} not in the kernel");
}

#[test]
fn gpu_struct_sizes_match_wgsl() {
    for (name, size) in [
        ("Problem", std::mem::size_of::<GpuProblem>()),
        ("Chunk", std::mem::size_of::<GpuChunk>()),
        ("CandState", std::mem::size_of::<GpuState>()),
        ("CandResult", std::mem::size_of::<GpuResult>()),
    ] {
        let (span, members) = layout_of(name);
        assert_eq!(span as usize, size, "{name}: WGSL {span} bytes, Rust {size}; members {members:?}");
    }
    // Spot-check offsets that the scalar prefix must not shift.
    let (_, m) = layout_of("Problem");
    let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize;
    assert_eq!(off("budget"), std::mem::offset_of!(GpuProblem, budget));
    assert_eq!(off("speed"), std::mem::offset_of!(GpuProblem, speed));
    assert_eq!(off("veh"), std::mem::offset_of!(GpuProblem, veh));
    assert_eq!(off("offs"), std::mem::offset_of!(GpuProblem, offs));
    let (_, m) = layout_of("CandResult");
    let off = |f: &str| m.iter().find(|(n, _)| n == f).unwrap().1 as usize;
    assert_eq!(off("arrival"), std::mem::offset_of!(GpuResult, arrival));
    assert_eq!(off("final_xy"), std::mem::offset_of!(GpuResult, final_xy));
    assert_eq!(off("path"), std::mem::offset_of!(GpuResult, path));
}
