//! Hostile and mistaken input, as a new user brings it: bad flags, absurd counts, devices and
//! huge files where a DEM or a scenario should be, gzip and TIFF bombs, voids, scenarios with
//! no optimum. Every case runs the real binary with a time limit and measures its peak
//! memory (wait4's ru_maxrss), and asserts the exit code (1 bad input, 2 usage, 0 where the
//! input is legal), a phrase of the message, no panic, no abort, no hang and at most 2 GB.
//! `NOE_HOSTILE_TABLE=FILE` writes the table (input, exit code, peak RSS, first line).

mod common;

use std::io::{Read, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What one run ended with.
struct Run {
    code: i32,
    stdout: String,
    stderr: String,
    rss_kb: i64,
    seconds: f64,
}

/// Runs noe with `args` for at most `limit` seconds (then kills it: a hang); the address
/// space is capped at 16 GiB so that a runaway allocation fails instead of swapping.
fn run(args: &[String], limit: f64, env_remove: &[&str], env: &[(&str, &str)]) -> Run {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_noe"));
    cmd.args(args).current_dir(common::root()).stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
    for k in env_remove {
        cmd.env_remove(k);
    }
    cmd.envs(env.iter().copied());
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit { rlim_cur: 16 << 30, rlim_max: 16 << 30 };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let t0 = Instant::now();
    let mut child = cmd.spawn().expect("runs noe");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let to = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    let te = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let pid = child.id() as libc::pid_t;
    let (status, rusage) = loop {
        let mut status = 0;
        // SAFETY: a zeroed rusage is a valid value; wait4 fills it.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: pid is our child; the pointers are to live locals.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut ru) };
        if r == pid {
            break (status, ru);
        }
        if t0.elapsed().as_secs_f64() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("hang: {args:?} ran past {limit} s");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        panic!("{args:?} was killed by signal {} (an abort?)", libc::WTERMSIG(status))
    };
    Run {
        code,
        stdout: String::from_utf8_lossy(&to.join().unwrap()).into_owned(),
        stderr: String::from_utf8_lossy(&te.join().unwrap()).into_owned(),
        rss_kb: rusage.ru_maxrss,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// One hostile input and what it must end with.
struct Case {
    name: String,
    args: Vec<String>,
    code: i32,
    phrases: Vec<String>,
    /// A phrase that must not appear.
    absent: Vec<String>,
    limit: f64,
    env_remove: Vec<&'static str>,
    env: Vec<(&'static str, &'static str)>,
}

fn case(name: &str, args: &[&str], code: i32, phrases: &[&str]) -> Case {
    Case {
        name: name.into(),
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        phrases: phrases.iter().map(|s| s.to_string()).collect(),
        absent: Vec::new(),
        limit: 30.0,
        env_remove: Vec::new(),
        env: Vec::new(),
    }
}

fn sc(name: &str) -> String {
    common::scenario_path(name).display().to_string()
}

fn shared(rel: &str) -> PathBuf {
    common::root().join("../shared/terrain").join(rel)
}

/// A scenario file from text.
fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Case 1's scenario text with edits (each `from` must be present).
fn case1(edits: &[(&str, &str)]) -> String {
    common::variant("collision-avoidance", edits)
}

/// A little-endian GeoTIFF of float32 samples in one strip: width × height declared, `strip`
/// as the strip's bytes, `compression` its method (1 none, 8 Deflate).
fn geotiff(width: u32, height: u32, compression: u16, strip: &[u8]) -> Vec<u8> {
    let short = |v: u16| v.to_le_bytes().to_vec();
    let long = |v: u32| v.to_le_bytes().to_vec();
    let mut tags: Vec<(u16, u16, u32, Vec<u8>)> = vec![
        (256, 4, 1, long(width)),
        (257, 4, 1, long(height)),
        (258, 3, 1, short(32)),
        (259, 3, 1, short(compression)),
        (262, 3, 1, short(1)),
        (273, 4, 1, vec![]),
        (277, 3, 1, short(1)),
        (278, 4, 1, long(height)),
        (279, 4, 1, long(strip.len() as u32)),
        (339, 3, 1, short(3)),
        (33550, 12, 3, [0.001f64, 0.001, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect()),
        (33922, 12, 6, [0.0f64, 0.0, 0.0, -97.5, 32.9, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect()),
        (34735, 3, 12, [1u16, 1, 0, 2, 1024, 0, 1, 2, 1025, 0, 1, 1].iter().flat_map(|v| v.to_le_bytes()).collect()),
    ];
    let extra_at = 8 + 2 + 12 * tags.len() as u32 + 4;
    let mut extra = Vec::new();
    let mut offsets = Vec::new();
    for (_, _, _, val) in &tags {
        if val.len() > 4 {
            offsets.push(Some(extra_at + extra.len() as u32));
            extra.extend_from_slice(val);
        } else {
            offsets.push(None);
        }
    }
    let data_at = extra_at + extra.len() as u32;
    tags[5].3 = long(data_at);
    let mut out = b"II*\0".to_vec();
    out.extend(long(8));
    out.extend(short(tags.len() as u16));
    for ((tag, ty, cnt, val), off) in tags.iter().zip(&offsets) {
        out.extend(short(*tag));
        out.extend(short(*ty));
        out.extend(long(*cnt));
        match off {
            Some(o) => out.extend(long(*o)),
            None => {
                let mut v = val.clone();
                v.resize(4, 0);
                out.extend(v);
            }
        }
    }
    out.extend(long(0));
    out.extend(extra);
    out.extend_from_slice(strip);
    out
}

/// An ESRI ASCII grid of `n × n` samples near Fort Worth (EPSG:4326 given by the scenario),
/// a share `void` of them NoData.
fn asc(n: usize, void: f64) -> String {
    let mut s = format!("ncols {n}\nnrows {n}\nxllcorner -97.5\nyllcorner 32.5\ncellsize 0.001\nNODATA_value -9999\n");
    for r in 0..n {
        let row: Vec<String> = (0..n)
            .map(|c| {
                if ((r * n + c) as f64) < void * (n * n) as f64 {
                    "-9999".into()
                } else {
                    format!("{}", 200 + (r + c) % 7)
                }
            })
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

/// A scenario over a DEM file near Fort Worth (EPSG:4326), 2000 ft routes.
fn over(dem: &str, extra_terrain: &str) -> String {
    format!(
        "units = \"ft\"\n[cost]\nK = 0.1\nW = 0.0\nh_ref = \"min\"\nh_scale = 100.0\n[integration]\ndt = 0.05\nt_max = 60.0\n[terrain]\nkind = \"file\"\nfile = \"{dem}\"\ncrs = \"EPSG:4326\"\norigin = [32.52, -97.48]\nspacing = 100.0\nmargin = 500.0\n{extra_terrain}\n[[vehicles]]\nstart = [1000.0, 1000.0]\ntarget = [3000.0, 1000.0]\nspeed = 80.0\n"
    )
}

#[test]
fn hostile_inputs_end_in_clear_errors_within_bounds() {
    let d = tempfile::tempdir().unwrap();
    let dp = d.path();
    let csv = write(dp, "p.csv", "s,psi1,psi2\n0.5,-2.0,-0.6\n");
    let out = dp.join("out").display().to_string();
    let c1 = sc("collision-avoidance");
    let mut cases: Vec<Case> = Vec::new();

    // Flags: counts, threads, memory, steps.
    let plan = |extra: &[&str]| -> Vec<String> {
        let mut v = vec![
            "plan".to_string(),
            c1.clone(),
            "--out".into(),
            out.clone(),
            "--backend".into(),
            "cpu".into(),
            "--quiet".into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let args = |v: Vec<String>| v;
    for (flag, value) in
        [("--population", "0"), ("--generations", "0"), ("--polish", "0"), ("--screen", "0"), ("--threads", "0")]
    {
        let mut c = case(&format!("plan {flag} {value}"), &[], 2, &[flag]);
        c.args = args(plan(&[flag, value]));
        cases.push(c);
    }
    cases.push(case("bench --repeat 0", &["bench", &c1, "--repeat", "0"], 2, &["--repeat"]));
    cases.push(case("bench --steps 0", &["bench", &c1, "--steps", "0"], 2, &["--steps"]));
    cases.push(case("bench --threads 100000", &["bench", &c1, "--threads", "100000"], 2, &["--threads", "256"]));
    cases.push(case("plan --population 1e9 (text)", &["plan", &c1, "--population", "1e9"], 2, &["--population"]));
    let mut c = case("plan --population 1000000000", &[], 1, &["needs about", "GB of memory", "use at most"]);
    c.args = plan(&["--population", "1000000000"]);
    cases.push(c);
    cases.push(case(
        "bench --population 1000000000",
        &["bench", &c1, "--population", "1000000000", "--backend", "cpu"],
        1,
        &["--population", "GB of memory", "use at most 33554432"],
    ));
    let mut c = case("plan --dt 1e-9", &[], 1, &["--dt", "1e8"]);
    c.args = plan(&["--dt", "1e-9"]);
    cases.push(c);
    cases.push(case("eval --dt 1e-9", &["eval", &c1, "--params", &csv, "--dt", "1e-9"], 1, &["--dt", "1e8"]));
    cases.push(case("eval --dt=0", &["eval", &c1, "--params", &csv, "--dt=0"], 1, &["--dt", "(0, 10]"]));
    cases.push(case("eval --dt 9 (one step in t_max)", &["eval", &c1, "--params", &csv, "--dt", "9.0"], 0, &[]));
    cases.push(case("unknown flag", &["plan", &c1, "--populaton", "8"], 2, &["--populaton"]));

    // Files that are not what they claim.
    cases.push(case(
        "scenario /dev/zero",
        &["eval", "/dev/zero", "--params", &csv],
        1,
        &["/dev/zero", "not a regular file"],
    ));
    cases.push(case("scenario is a directory", &["eval", dp.to_str().unwrap(), "--params", &csv], 1, &["a directory"]));
    cases.push(case(
        "params /dev/zero",
        &["eval", &c1, "--params", "/dev/zero"],
        1,
        &["/dev/zero", "not a regular file"],
    ));
    cases.push(case("terrain info /dev/urandom", &["terrain", "info", "/dev/urandom"], 1, &["not supported"]));
    let zero_hgt = dp.join("N44W072.hgt");
    std::os::unix::fs::symlink("/dev/zero", &zero_hgt).unwrap();
    cases.push(case(
        "DEM symlink to /dev/zero",
        &["terrain", "info", zero_hgt.to_str().unwrap()],
        1,
        &["not a regular file"],
    ));
    let big_txt = dp.join("huge.txt");
    std::fs::File::create(&big_txt).unwrap().set_len(3_000_000_000).unwrap();
    cases.push(case(
        "3 GB .txt DEM",
        &["terrain", "info", big_txt.to_str().unwrap()],
        1,
        &["DEM format", "not supported"],
    ));
    let big_hgt = dp.join("N10E010.hgt");
    std::fs::File::create(&big_hgt).unwrap().set_len(3_000_000_000).unwrap();
    cases.push(case("3 GB .hgt", &["terrain", "info", big_hgt.to_str().unwrap()], 1, &["3.0 GB", "more than the"]));
    let big_toml = dp.join("huge.toml");
    std::fs::File::create(&big_toml).unwrap().set_len(200_000_000).unwrap();
    cases.push(case("200 MB scenario", &["eval", big_toml.to_str().unwrap(), "--params", &csv], 1, &["more than the"]));
    let long_line = write(dp, "long.toml", &format!("name = \"{}", "x".repeat(20_000_000)));
    let mut c = case("a 20 MB line is cut", &["eval", &long_line, "--params", &csv], 1, &["more characters"]);
    c.limit = 60.0;
    cases.push(c);
    let mut c = case(
        "missing scenario: the OS error once",
        &["eval", "/nonexistent/x.toml", "--params", &csv],
        1,
        &["cannot read", "No such file"],
    );
    c.absent = vec!["No such file or directory (os error 2): No such file".into()];
    cases.push(c);
    let ro = "/proc/noe-cannot-write.png".to_string();
    cases.push(case(
        "render to /proc",
        &["terrain", "render", &sc("coordinated-arrival-hills"), "--out", &ro, "--size", "64"],
        1,
        &["cannot write"],
    ));
    let file = write(dp, "a-file", "x");
    cases.push(case(
        "--out under a file",
        &["plan", &c1, "--out", &format!("{file}/sub"), "--backend", "cpu", "--quiet"],
        1,
        &["--out", "cannot write beside it"],
    ));
    let foreign = dp.join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "keep").unwrap();
    cases.push(case(
        "--out holding other files",
        &["plan", &c1, "--out", foreign.to_str().unwrap(), "--backend", "cpu", "--quiet"],
        1,
        &["notes.txt", "new or empty directory"],
    ));

    // DEMs: bombs, voids, gzip members.
    let strip = {
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
        z.write_all(&vec![0u8; 4 << 20]).unwrap();
        z.finish().unwrap()
    };
    let bomb = dp.join("bomb.tif");
    std::fs::write(&bomb, geotiff(20000, 20000, 8, &strip)).unwrap();
    assert!(std::fs::metadata(&bomb).unwrap().len() < 20_000, "the bomb is small");
    cases.push(case(
        "Deflate TIFF declaring 20000² (whole)",
        &["terrain", "info", bomb.to_str().unwrap()],
        1,
        &["20000×20000", "samples"],
    ));
    let bomb_sc = write(dp, "bomb.toml", &over(bomb.to_str().unwrap(), ""));
    cases.push(case(
        "Deflate TIFF declaring 20000² (a window)",
        &["terrain", "info", &bomb_sc],
        1,
        &["decodes to", "re-save the file tiled"],
    ));
    let voids = write(dp, "voids.asc", &asc(60, 1.0));
    cases.push(case("all-NoData DEM", &["terrain", "info", &voids], 1, &["NoData", "no terrain there"]));
    let void_sc = write(dp, "voids.toml", &over(&voids, ""));
    cases.push(case("all-NoData scenario window", &["terrain", "info", &void_sc], 1, &["NoData"]));
    let mostly = write(dp, "mostly.asc", &asc(60, 0.62));
    cases.push(case(
        "mostly voids warns with the share",
        &["terrain", "info", &mostly],
        0,
        &["62.0 %", "most of this terrain is invented"],
    ));
    let multi = dp.join("multi.asc.gz");
    {
        let text = asc(60, 0.0);
        let (a, b) = text.split_at(text.len() / 2);
        let mut bytes = Vec::new();
        for part in [a, b] {
            let mut g = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
            g.write_all(part.as_bytes()).unwrap();
            bytes.extend(g.finish().unwrap());
        }
        std::fs::write(&multi, bytes).unwrap();
    }
    cases.push(case("multi-member gzip", &["terrain", "info", multi.to_str().unwrap()], 0, &["\"cols\": 60"]));
    if shared("srtm/N44W072.hgt").exists() {
        let fine =
            write(dp, "fine.toml", &common::variant("coordinated-arrival", &[("spacing = 100.0", "spacing = 10.0")]));
        cases.push(case(
            "spacing far below the DEM pixel",
            &["terrain", "info", &fine],
            1,
            &["of the DEM's pixel", "terrain.spacing ≥"],
        ));
        let typo =
            write(dp, "typo.toml", &common::variant("coordinated-arrival", &[("spacing = 100.0", "spacing = 0.001")]));
        cases.push(case(
            "spacing 0.001",
            &["terrain", "info", &typo],
            1,
            &["terrain.spacing", "set terrain.spacing ≥"],
        ));
        let wide =
            write(dp, "wide.toml", &common::variant("coordinated-arrival", &[("margin = 3000.0", "margin = 1e12")]));
        cases.push(case("margin 1e12 over a DEM", &["terrain", "info", &wide], 1, &["terrain.margin = 1000000000000"]));
    }
    let flat_wide = write(dp, "flatwide.toml", &case1(&[("margin = 1500.0", "margin = 1e12")]));
    cases.push(case(
        "margin 1e12 over flat ground",
        &["terrain", "info", &flat_wide],
        1,
        &["terrain.margin = 1000000000000", "set terrain.spacing ≥"],
    ));
    let flat_fine = write(dp, "flatfine.toml", &case1(&[("spacing = 50.0", "spacing = 0.001")]));
    cases.push(case("spacing 0.001 over flat ground", &["terrain", "info", &flat_fine], 1, &["set terrain.spacing ≥"]));

    // Scenarios: steps, starts, cost densities.
    let dt_big = write(dp, "dt.toml", &case1(&[("dt = 0.005", "dt = 9.0"), ("t_max = 60.0", "t_max = 8.0")]));
    cases.push(case(
        "dt longer than t_max",
        &["eval", &dt_big, "--params", &csv],
        1,
        &["integration.dt", "longer than integration.t_max"],
    ));
    let close = write(dp, "close.toml", &case1(&[("start = [500.0, 1700.0]", "start = [800.5, 1700.0]")]));
    cases.push(case(
        "starts closer than the collision radius",
        &["eval", &close, "--params", &csv],
        1,
        &["collision_radius", "move them apart"],
    ));
    let same = write(dp, "same.toml", &case1(&[("start = [500.0, 1700.0]", "start = [800.0, 1700.0]")]));
    cases.push(case("coincident starts", &["eval", &same, "--params", &csv], 1, &["are 0 apart"]));
    // N vehicles: too many, requirements naming vehicles that do not exist, a fourth start on the first.
    let eight = std::fs::read_to_string(common::scenario_path("crossing-eight")).unwrap();
    let ninth = "[[vehicles]]\nname = \"X\"\nstart = [0.0, 0.0]\ntarget = [100.0, 1400.0]\nspeed = 100.0\n";
    let nine = write(dp, "nine.toml", &format!("{eight}\n{ninth}"));
    cases.push(case("nine vehicles", &["terrain", "info", &nine], 1, &["9 [[vehicles]] tables", "between 1 and 8"]));
    let four = |edits: &[(&str, &str)]| common::variant("crossing-four", edits);
    let gap5 = write(dp, "gap5.toml", &four(&[("[requirements]", "[requirements]\narrival_gaps = [[1, 5, 2.0]]")]));
    cases.push(case(
        "a gap naming vehicle 5 of 4",
        &["terrain", "info", &gap5],
        1,
        &["requirements.arrival_gaps[0]` = 5", "names no vehicle", "vehicles 1 to 4"],
    ));
    let self_gap =
        write(dp, "gapself.toml", &four(&[("[requirements]", "[requirements]\narrival_gaps = [[2, 2, 2.0]]")]));
    cases.push(case(
        "a gap between a vehicle and itself",
        &["terrain", "info", &self_gap],
        1,
        &["vehicle 2 and itself"],
    ));
    let order0 = write(dp, "order0.toml", &four(&[("[requirements]", "[requirements]\nno_later_than = [[1, 0]]")]));
    cases.push(case(
        "an order naming vehicle 0",
        &["terrain", "info", &order0],
        1,
        &["no_later_than[0]` = 0", "names no vehicle"],
    ));
    let gaps4 = write(
        dp,
        "gaps4.toml",
        &four(&[(
            "[requirements]",
            "[requirements]\narrival_gaps = [[1, 2, 1.0], [2, 3, 1.0], [3, 4, 1.0], [1, 4, 3.0]]",
        )]),
    );
    cases.push(case(
        "four gaps for four vehicles",
        &["terrain", "info", &gaps4],
        1,
        &["4 gaps for 4 vehicles", "at most 3"],
    ));
    // Vehicle 4 starts on vehicle 1.
    let third = write(dp, "third.toml", &four(&[("start = [-0.0, -1500.0]", "start = [1500.0, 0.0]")]));
    cases.push(case("a fourth start on the first", &["terrain", "info", &third], 1, &["are 0 apart"]));
    let short = write(dp, "short.toml", &case1(&[("t_max = 60.0", "t_max = 5.0")]));
    cases.push(case(
        "an alone path that cannot arrive, before any search",
        &["plan", &short, "--out", &out, "--quiet"],
        1,
        &["straight line", "raise t_max"],
    ));
    let far = write(
        dp,
        "far.toml",
        &case1(&[
            ("target = [800.0, 100.0]", "target = [8.0e7, 100.0]"),
            ("dt = 0.005", "dt = 1.0"),
            ("t_max = 60.0", "t_max = 2.0e6"),
        ]),
    );
    let mut c = case("a far target", &["terrain", "info", &far], 1, &["terrain.spacing"]);
    c.absent = vec!["spacing smaller".into()];
    cases.push(c);
    let hills = |edits: &[(&str, &str)]| common::variant("coordinated-arrival-hills", edits);
    let negative = write(
        dp,
        "negative.toml",
        &hills(&[("K = 0.1", "K = 0.5"), ("h_ref = 0.0", "h_ref = 1500.0"), ("h_scale = 100.0", "h_scale = 300.0")]),
    );
    cases.push(case(
        "cost density below zero",
        &["terrain", "info", &negative],
        1,
        &["no minimum", "set cost.h_ref ≤", "lower cost.K", "raise cost.h_scale"],
    ));
    let k1 = write(dp, "k1.toml", &hills(&[("K = 0.1", "K = 1.0"), ("h_ref = 0.0", "h_ref = \"min\"")]));
    cases.push(case(
        "K = 1 with f̂ = 0 on the grid",
        &["terrain", "info", &k1],
        1,
        &["L = (1 − K) + K (h − h_ref)/h_scale is 0.0000", "no minimum"],
    ));
    let min = write(dp, "min.toml", &hills(&[("h_ref = 0.0", "h_ref = \"min\"")]));
    cases.push(case(
        "h_ref = \"min\" is accepted",
        &["terrain", "info", &min],
        0,
        &["h_ref = \"min\"", "lowest height"],
    ));
    let word = write(dp, "word.toml", &hills(&[("h_ref = 0.0", "h_ref = \"max\"")]));
    cases.push(case("h_ref = \"max\"", &["terrain", "info", &word], 1, &["cost.h_ref", "\"min\""]));
    let small = write(
        dp,
        "small.toml",
        &hills(&[("K = 0.1", "K = 0.995"), ("h_ref = 0.0", "h_ref = -1.0"), ("h_scale = 100.0", "h_scale = 1000.0")]),
    );
    cases.push(case(
        "a small positive cost density warns",
        &["terrain", "info", &small],
        0,
        &["warning", "below the floor"],
    ));

    // The paper's 7-ODE form across its singularity inside a step (issue: at dt = 0.005 this
    // candidate's ψ1 jumps over −90° between step ends).
    let paper = write(dp, "paper.csv", "s,psi1,psi2\n0.0790,-1.2916,-1.3701\n");
    cases.push(case(
        "the 7-ODE form across cos ψ1 = 0",
        &["eval", &c1, "--params", &paper, "--form", "paper"],
        0,
        &["\"status\":\"singular\""],
    ));

    // The GPU path: no display-server noise; f64 on an adapter without SHADER_F64 (GL) is an
    // error naming it, never f32 in silence.
    let mut c = case(
        "--precision f64 --backend gpu on GL (no SHADER_F64)",
        &["eval", &c1, "--params", &csv, "--precision", "f64", "--backend", "gpu"],
        1,
        &["f64", "SHADER_F64", "--backend cpu"],
    );
    c.env = vec![("WGPU_BACKEND", "gl")];
    cases.push(c);
    let mut c = case(
        "--backend auto without XDG_RUNTIME_DIR",
        &["bench", &c1, "--population", "64", "--steps", "10", "--repeat", "1", "--backend", "auto"],
        0,
        &[],
    );
    c.absent = vec!["XDG_RUNTIME_DIR".into()];
    c.env_remove = vec!["XDG_RUNTIME_DIR"];
    cases.push(c);

    let mut table =
        String::from("| input | exit | peak RSS (MB) | seconds | first line of the message |\n|---|---|---|---|---|\n");
    let mut failures = Vec::new();
    for c in &cases {
        let r = run(&c.args, c.limit, &c.env_remove, &c.env);
        let msg = if r.stderr.trim().is_empty() { &r.stdout } else { &r.stderr };
        let first = msg.lines().find(|l| !l.trim().is_empty()).unwrap_or("").chars().take(160).collect::<String>();
        table.push_str(&format!(
            "| {} | {} | {:.0} | {:.2} | {} |\n",
            c.name,
            r.code,
            r.rss_kb as f64 / 1024.0,
            r.seconds,
            first.replace('|', "\\|")
        ));
        let mut why = Vec::new();
        if r.code != c.code {
            why.push(format!("exit {} (want {})", r.code, c.code));
        }
        if msg.contains("panicked") || r.stderr.contains("panicked") {
            why.push("panicked".into());
        }
        for p in &c.phrases {
            if !r.stderr.contains(p.as_str()) && !r.stdout.contains(p.as_str()) {
                why.push(format!("lacks {p:?}"));
            }
        }
        for p in &c.absent {
            if r.stderr.contains(p.as_str()) {
                why.push(format!("holds {p:?}"));
            }
        }
        if r.rss_kb > 2_000_000 {
            why.push(format!("peak RSS {} MB", r.rss_kb / 1024));
        }
        if r.stderr.len() > 4000 {
            why.push(format!("{} bytes of stderr", r.stderr.len()));
        }
        if !why.is_empty() {
            failures.push(format!(
                "{}: {} — stderr: {}",
                c.name,
                why.join(", "),
                r.stderr.chars().take(400).collect::<String>()
            ));
        }
    }
    if let Ok(path) = std::env::var("NOE_HOSTILE_TABLE") {
        std::fs::write(path, &table).unwrap();
    }
    eprintln!("{table}");
    assert!(cases.len() >= 40, "the suite holds {} inputs", cases.len());
    assert!(
        failures.is_empty(),
        "{} of {} hostile inputs misbehaved:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
