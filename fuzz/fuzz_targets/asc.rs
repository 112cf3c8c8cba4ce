//! Fuzzes the asc reader (noe::terrain::dem::parse with a asc file name).
#![no_main]

#[path = "../common/mod.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::run("grid.asc", data, None));
