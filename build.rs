//! Expands the `#import`s of every kernel in `shaders/`, specialises it for each vehicle count
//! and validates every variant with naga, so that a broken shader fails the build (as
//! `vello_shaders/build.rs` does). The module `shared/constants` is generated here from
//! `src/constants.rs`, the one source of the kernels' tolerances, budgets and status codes.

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
            let caps = match precision {
                KernelPrecision::F32 => naga::valid::Capabilities::default(),
                KernelPrecision::F64 => naga::valid::Capabilities::FLOAT64,
            };
            // One variant per vehicle count (the per-vehicle loops unrolled).
            for nv in 1..=constants::MAX_VEHICLES as u32 {
                let what = format!("shaders/{name} ({}, NV = {nv})", precision.name());
                let variant = match preprocess::specialise(&full, nv) {
                    Ok(s) => s,
                    Err(e) => panic!("{what}: {e}"),
                };
                let vname = format!("{stem}.{}.nv{nv}.wgsl", precision.name());
                let module = match naga::front::wgsl::parse_str(&variant) {
                    Ok(m) => m,
                    Err(e) => panic!("{what} does not parse:\n{}", e.emit_to_string_with_path(&variant, &vname)),
                };
                let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps);
                if let Err(e) = v.validate(&module) {
                    panic!("{what} does not validate:\n{}", e.emit_to_string_with_path(&variant, &vname));
                }
                std::fs::write(out.join(&vname), variant).unwrap();
            }
        }
    }
}
