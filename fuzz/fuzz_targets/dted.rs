//! Fuzzes the dted reader (noe::terrain::dem::parse with a dted file name).
#![no_main]

#[path = "../common/mod.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::run("e015_n42.dt2", data, None));
