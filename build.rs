//! Expands the `#import`s of every kernel in `shaders/` and specialises it for each vehicle
//! count (as `vello_shaders/build.rs` does). naga validates every variant where the library
//! translates it (`backend::gpu::translate`, run on all of them by `tests/shaders.rs`, then
//! SPIR-V and GLSL through their own validators) and again at pipeline creation; validating
//! here too needed naga as a build dependency, a second naga build (~50 s of a fresh CI
//! build on two cores) for a check those make. The module `shared/constants` is generated
//! here from `src/constants.rs`, the one source of the kernels' tolerances, budgets and
//! status codes.

#[path = "src/constants.rs"]
#[allow(dead_code)]
mod constants;
#[path = "src/backend/gpu/preprocess.rs"]
mod preprocess;

use std::path::PathBuf;

/// The kernels built in f64 too (the stage-test kernel's records are f32 words).
const F64_KERNELS: [&str; 1] = ["integrate"];

fn main() {
    use preprocess::KernelPrecision;
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("shaders");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed=shaders");
    println!("cargo:rerun-if-changed=src/constants.rs");
    println!("cargo:rerun-if-changed=src/backend/gpu/preprocess.rs");
    let mut kernels: Vec<_> = std::fs::read_dir(&root)
        .expect("shaders/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl"))
        .collect();
    kernels.sort();
    for path in kernels {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&path).unwrap();
        let stem = name.trim_end_matches(".wgsl");
        for precision in [KernelPrecision::F32, KernelPrecision::F64] {
            if precision == KernelPrecision::F64 && !F64_KERNELS.contains(&stem) {
                continue;
            }
            let mut generated = vec![("shared/constants", constants::wgsl(precision.epsilon()))];
            generated.extend(precision.modules());
            let full = match preprocess::preprocess(&text, &root, &generated) {
                Ok(s) => s,
                Err(e) => panic!("shaders/{name}: {e}"),
            };
            // One variant per vehicle count (the per-vehicle loops unrolled).
            for nv in 1..=constants::MAX_VEHICLES as u32 {
                let what = format!("shaders/{name} ({}, NV = {nv})", precision.name());
                let variant = match preprocess::specialise(&full, nv) {
                    Ok(s) => s,
                    Err(e) => panic!("{what}: {e}"),
                };
                let vname = format!("{stem}.{}.nv{nv}.wgsl", precision.name());
                std::fs::write(out.join(&vname), variant).unwrap();
            }
        }
    }
}
