//! `noe shaders --out DIR`: every kernel variant the engine builds, as the expanded WGSL and
//! as naga's translations for the other drivers wgpu runs on — SPIR-V (Vulkan), GLSL ES 3.10
//! compute (GL / GLES), HLSL shader model 5.1 (DX12) and MSL 2.0 (Metal) — so that a variant
//! one backend's translator rejects is found on any machine, before a user on that driver
//! finds it. Each translation is of the module with its override constants applied, as
//! wgpu applies them when it builds the pipeline.

use std::path::{Path, PathBuf};

use naga::back::PipelineConstants;

use super::stages::stages_wgsl;
use super::{integrate_wgsl, Precision};
use crate::constants::MAX_VEHICLES;
use crate::error::{Error, Result};

/// One kernel variant: its file stem and its pipeline's override constants.
pub struct Variant {
    pub kernel: &'static str,
    pub nv: usize,
    pub ltp: bool,
    pub terrain: bool,
    pub precision: Precision,
}

impl Variant {
    /// Every variant the engine can build: each kernel × precision × vehicle count × model
    /// × whether the terrain is sampled. The population kernel is built in f32 and f64, the
    /// stage-test kernel (f32 records) in f32.
    pub fn all() -> Vec<Variant> {
        let mut v = Vec::new();
        for (kernel, precision) in
            [("integrate", Precision::F32), ("integrate", Precision::F64), ("stages", Precision::F32)]
        {
            for nv in 1..=MAX_VEHICLES {
                for ltp in [false, true] {
                    for terrain in [false, true] {
                        v.push(Variant { kernel, nv, ltp, terrain, precision });
                    }
                }
            }
        }
        v
    }

    pub fn stem(&self) -> String {
        format!(
            "{}.nv{}.{}.{}.{}",
            self.kernel,
            self.nv,
            if self.ltp { "ltp" } else { "simplified" },
            if self.terrain { "terrain" } else { "flat" },
            self.precision.name()
        )
    }

    fn wgsl(&self) -> &'static str {
        match self.kernel {
            "integrate" => integrate_wgsl(self.nv, self.precision),
            _ => stages_wgsl(self.nv),
        }
    }

    fn constants(&self, workgroup: u32) -> PipelineConstants {
        let mut c = PipelineConstants::default();
        c.insert("LTP".into(), self.ltp as u32 as f64);
        c.insert("TERRAIN".into(), self.terrain as u32 as f64);
        c.insert("WG".into(), workgroup as f64);
        c
    }
}

/// What one variant's translation wrote.
#[derive(Debug, serde::Serialize)]
pub struct Written {
    pub variant: String,
    pub entry_points: Vec<String>,
    pub files: Vec<PathBuf>,
    /// The drivers this variant is not written for, and why.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub not_for: Vec<String>,
}

/// Why the f64 variants have no GLSL and no MSL: wgpu offers SHADER_F64 on neither backend.
const NO_F64: [&str; 2] = [
    "GLSL ES 3.10: GLSL ES has no double type (wgpu's GL backend never offers SHADER_F64)",
    "MSL 2.0: Metal has no double type (wgpu's Metal backend never offers SHADER_F64)",
];

/// HLSL shader model 5.1 (DX12's floor in wgpu; doubles are core there).
fn hlsl(v: &Variant, m: &naga::Module, i: &naga::valid::ModuleInfo, entry: &str) -> Result<String> {
    let mut hlsl = String::new();
    let hopts = naga::back::hlsl::Options::default();
    let hpopts =
        naga::back::hlsl::PipelineOptions { entry_point: Some((naga::ShaderStage::Compute, entry.to_string())) };
    naga::back::hlsl::Writer::new(&mut hlsl, &hopts, &hpopts).write(m, i, None).map_err(|e| fail(v, "HLSL 5.1", e))?;
    Ok(hlsl)
}

fn fail(v: &Variant, what: &str, e: impl std::fmt::Display) -> Error {
    Error::Gpu(format!("kernel {} does not translate to {what}: {e}", v.stem()))
}

/// Translates one variant into `dir` (created): `STEM.wgsl`, and per entry point
/// `STEM.ENTRY.spv`, `.comp` (GLSL), `.hlsl` and `.metal` (f64: `.spv` and `.hlsl`, the
/// drivers with doubles).
pub fn translate(v: &Variant, dir: &Path, workgroup: u32) -> Result<Written> {
    use naga::valid::{Capabilities, ValidationFlags, Validator};
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf> {
        let p = dir.join(name);
        crate::files::write_atomic(&p, bytes)?;
        Ok(p)
    };
    let src = v.wgsl();
    let module = naga::front::wgsl::parse_str(src).map_err(|e| fail(v, "naga IR", e.emit_to_string(src)))?;
    let caps = match v.precision {
        Precision::F32 => Capabilities::default(),
        Precision::F64 => Capabilities::FLOAT64,
    };
    let info = Validator::new(ValidationFlags::all(), caps)
        .validate(&module)
        .map_err(|e| fail(v, "naga IR (validation)", e.emit_to_string(src)))?;
    let mut files = vec![write(&format!("{}.wgsl", v.stem()), src.as_bytes())?];
    let constants = v.constants(workgroup);
    let mut entry_points = Vec::new();
    for ep in &module.entry_points {
        let name = ep.name.clone();
        entry_points.push(name.clone());
        let stage = naga::ShaderStage::Compute;
        let (m, i) =
            naga::back::pipeline_constants::process_overrides(&module, &info, Some((stage, &name)), &constants)
                .map_err(|e| fail(v, "its pipeline (override constants)", e))?;
        let base = format!("{}.{name}", v.stem());
        // SPIR-V 1.0 (what wgpu's Vulkan backend asks of naga by default).
        let spv = naga::back::spv::write_vec(
            &m,
            &i,
            &naga::back::spv::Options::default(),
            Some(&naga::back::spv::PipelineOptions { shader_stage: stage, entry_point: name.clone() }),
        )
        .map_err(|e| fail(v, "SPIR-V", e))?;
        files.push(write(&format!("{base}.spv"), bytemuck::cast_slice(&spv))?);
        if v.precision == Precision::F64 {
            // f64 runs where the adapter has SHADER_F64: Vulkan and DX12 only.
            files.push(write(&format!("{base}.hlsl"), hlsl(v, &m, &i, &name)?.as_bytes())?);
            continue;
        }
        // GLSL ES 3.10: the GL backend's floor for compute.
        let mut glsl = String::new();
        let opts = naga::back::glsl::Options {
            version: naga::back::glsl::Version::Embedded { version: 310, is_webgl: false },
            ..Default::default()
        };
        let popts =
            naga::back::glsl::PipelineOptions { shader_stage: stage, entry_point: name.clone(), multiview: None };
        naga::back::glsl::Writer::new(&mut glsl, &m, &i, &opts, &popts, naga::proc::BoundsCheckPolicies::default())
            .and_then(|mut w| w.write().map(|_| ()))
            .map_err(|e| fail(v, "GLSL ES 3.10", e))?;
        files.push(write(&format!("{base}.comp"), glsl.as_bytes())?);
        files.push(write(&format!("{base}.hlsl"), hlsl(v, &m, &i, &name)?.as_bytes())?);
        // MSL 2.0.
        let mopts = naga::back::msl::Options { lang_version: (2, 0), ..Default::default() };
        let mpopts =
            naga::back::msl::PipelineOptions { entry_point: Some((stage, name.clone())), ..Default::default() };
        let (msl, _) = naga::back::msl::write_string(&m, &i, &mopts, &mpopts).map_err(|e| fail(v, "MSL 2.0", e))?;
        files.push(write(&format!("{base}.metal"), msl.as_bytes())?);
    }
    let not_for = match v.precision {
        Precision::F32 => vec![],
        Precision::F64 => NO_F64.iter().map(|s| s.to_string()).collect(),
    };
    Ok(Written { variant: v.stem(), entry_points, files, not_for })
}

/// Every variant into `dir`.
pub fn translate_all(dir: &Path, workgroup: u32) -> Result<Vec<Written>> {
    std::fs::create_dir_all(dir).map_err(|err| Error::Write { path: dir.to_path_buf(), err })?;
    Variant::all().iter().map(|v| translate(v, dir, workgroup)).collect()
}
