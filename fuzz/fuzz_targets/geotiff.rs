//! Fuzzes the geotiff reader (noe::terrain::dem::parse with a geotiff file name).
#![no_main]

#[path = "../common/mod.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::run("dem.tif", data, None));
