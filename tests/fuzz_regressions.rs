//! Replays what fuzzing found (tests/fuzz-regressions/<target>/*) and the fuzz seeds
//! (fuzz/seeds/<target>/*) through the same harness the fuzz targets run: every input must
//! end in Ok or a clean error naming the file — never a panic.

#[path = "../fuzz/common/mod.rs"]
mod harness;

use std::path::PathBuf;

const TARGETS: [(&str, &str, Option<usize>); 4] = [
    ("hgt", "n44w072.hgt", Some(2_884_802)),
    ("dted", "e015_n42.dt2", None),
    ("asc", "grid.asc", None),
    ("geotiff", "dem.tif", None),
];

fn inputs(dir: &str, target: &str) -> Vec<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(dir).join(target);
    let mut v: Vec<PathBuf> = match std::fs::read_dir(&d) {
        Ok(r) => r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect(),
        Err(_) => Vec::new(),
    };
    v.sort();
    v
}

#[test]
fn every_regression_input_and_seed_ends_cleanly() {
    let mut n = 0;
    for (target, name, pad) in TARGETS {
        let seeds = inputs("fuzz/seeds", target);
        assert!(!seeds.is_empty(), "fuzz/seeds/{target} is empty");
        for p in seeds.iter().chain(inputs("tests/fuzz-regressions", target).iter()) {
            let data = std::fs::read(p).unwrap();
            // A panic here fails the test with the input's name in the message.
            let r = std::panic::catch_unwind(|| harness::run(name, &data, pad));
            assert!(r.is_ok(), "{} panicked", p.display());
            n += 1;
        }
    }
    assert!(n >= 8);
}

/// The seeds are valid files: each decodes as a whole.
#[test]
fn the_seeds_decode() {
    for (target, name, pad) in TARGETS {
        for p in inputs("fuzz/seeds", target) {
            let data = std::fs::read(&p).unwrap();
            let mut bytes = data[8..].to_vec();
            if let Some(n) = pad {
                bytes.resize(n, 0);
            }
            let r = noe::terrain::dem::parse(std::path::Path::new(name), name, bytes, |_| Ok(None));
            assert!(r.is_ok(), "{}: {}", p.display(), r.unwrap_err());
        }
    }
}
