//! Fuzzes the hgt reader (noe::terrain::dem::parse with a hgt file name).
#![no_main]

#[path = "../common/mod.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| common::run("n44w072.hgt", data, Some(2_884_802)));
