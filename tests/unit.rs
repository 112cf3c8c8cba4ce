//! The library's unit tests, one module per library module (kept out of the library so that
//! `cargo test --release` compiles the library once).

mod geo {
    use noe::geo::*;

    #[test]
    fn utm_round_trip_and_the_central_meridian() {
        let tm = TransverseMercator::utm(31, true);
        // On the equator at the central meridian: the false origin.
        let (e, n) = tm.forward(0.0, 3.0);
        assert!((e - 500_000.0).abs() < 1e-6 && n.abs() < 1e-6, "{e} {n}");
        // At 45° N on the central meridian: k0 × the WGS 84 meridian arc 4 984 944.378 m.
        let (_, n) = tm.forward(45.0, 3.0);
        assert!((n - 0.9996 * 4_984_944.378).abs() < 0.01, "{n}");
        for (lat, lon) in [(46.8f64, 9.8f64), (-45.5, -65.5), (32.6, -97.4), (0.1, 5.9)] {
            let zone = ((lon + 180.0) / 6.0).floor() as u8 + 1;
            let tm = TransverseMercator::utm(zone, lat >= 0.0);
            let (e, n) = tm.forward(lat, lon);
            let (la, lo) = tm.inverse(e, n);
            assert!((la - lat).abs() < 1e-9 && (lo - lon).abs() < 1e-9, "{lat},{lon} → {la},{lo}");
        }
    }
}

mod preprocess {
    use noe::backend::gpu::preprocess::*;

    const KERNEL: &str = "override NV: u32 = 2u;\nfn f() {\n#for i in 0..NV\n{\n  x[i] = 1.0;\n#for j in i+1..NV\n{\n  y[i][j] = 2.0;\n}\n#endfor\n}\n#endfor\n}\n";

    #[test]
    fn unrolls_loops_for_each_vehicle_count() {
        for nv in 1..=4u32 {
            let s = specialise(KERNEL, nv).unwrap();
            assert!(s.contains(&format!("const NV: u32 = {nv}u;")), "{s}");
            assert_eq!(s.matches("x[i] = 1.0;").count(), nv as usize);
            assert_eq!(s.matches("y[i][j] = 2.0;").count(), (nv * (nv - 1) / 2) as usize);
            assert!(!s.contains("#for") && !s.contains("#endfor") && !s.contains("override NV"));
        }
    }

    #[test]
    fn a_missing_or_repeated_override_is_an_error() {
        let e = specialise(&KERNEL.replace(NV_OVERRIDE, "override NV: u32 = 3u;"), 2).unwrap_err();
        assert!(e.contains("missing"), "{e}");
        let e = specialise(&format!("{KERNEL}{NV_OVERRIDE}\n"), 2).unwrap_err();
        assert!(e.contains("2 times"), "{e}");
        assert!(specialise(KERNEL, 0).is_err());
    }

    #[test]
    fn malformed_directives_are_errors_naming_the_line() {
        let cases = [
            ("#for i in 0..NV\n{\n}\n", "without #endfor"),
            ("#for i 0..NV\n{\n}\n#endfor\n", "bad #for"),
            ("#for i in 0-NV\n{\n}\n#endfor\n", "bad #for range"),
            ("#for i in k+1..NV\n{\n}\n#endfor\n", "not an enclosing"),
            ("#for i in 0..NV\nx = 1;\n#endfor\n", "must open"),
            ("#endfor\n", "not a directive"),
            ("#include shared/x\n", "not a directive"),
        ];
        for (body, want) in cases {
            let e = specialise(&format!("{NV_OVERRIDE}\n{body}"), 2).unwrap_err();
            assert!(e.contains(want) && e.contains("line "), "{body:?}: {e}");
        }
    }

    #[test]
    fn imports_expand_once_and_a_missing_module_is_an_error() {
        let dir = std::env::temp_dir().join(format!("noe-pre-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("shared")).unwrap();
        std::fs::write(dir.join("shared/a.wgsl"), "#import shared/gen\nconst A = 1;\n").unwrap();
        let gen = [("shared/gen", "const G = 2;\n".to_string())];
        let s = preprocess("#import shared/a\n#import shared/a\nfn main() {}\n", &dir, &gen).unwrap();
        assert_eq!(s.matches("const A = 1;").count(), 1);
        assert_eq!(s.matches("const G = 2;").count(), 1);
        let e = preprocess("#import shared/nope\n", &dir, &gen).unwrap_err();
        assert!(e.contains("shared/nope") && e.contains("line 1"), "{e}");
        assert!(preprocess("#import\n", &dir, &gen).unwrap_err().contains("one module name"));
        assert!(preprocess("#import a b\n", &dir, &gen).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

mod files {
    use noe::files::*;
    use std::path::Path;

    #[test]
    fn an_interrupted_set_leaves_the_old_one_and_a_committed_one_replaces_it() {
        let root = std::env::temp_dir().join(format!("noe-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let out = root.join("out");
        let owned = ["a.txt", "b.txt"];
        let set = OutputSet::begin(&out, &owned).unwrap();
        write_atomic(&set.path("a.txt"), b"old a").unwrap();
        write_atomic(&set.path("b.txt"), b"old b").unwrap();
        set.commit().unwrap();
        // A second run writes one file, then fails (dropped without a commit).
        {
            let set = OutputSet::begin(&out, &owned).unwrap();
            write_atomic(&set.path("a.txt"), b"new a").unwrap();
        }
        assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"old a");
        assert_eq!(std::fs::read(out.join("b.txt")).unwrap(), b"old b");
        // A whole run replaces the set, files it no longer writes included.
        let set = OutputSet::begin(&out, &owned).unwrap();
        write_atomic(&set.path("a.txt"), b"new a").unwrap();
        set.commit().unwrap();
        assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"new a");
        assert!(!out.join("b.txt").exists());
        // No temporary directory is left beside it.
        let left: Vec<_> = std::fs::read_dir(&root).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        // A directory holding other files is refused before anything is written.
        std::fs::write(out.join("notes.txt"), b"mine").unwrap();
        let e = OutputSet::begin(&out, &owned).err().unwrap().to_string();
        assert!(e.contains("notes.txt") && e.contains("new or empty directory"), "{e}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn inputs_that_are_not_regular_files_or_too_large_are_refused_without_reading() {
        let e = read_input(Path::new("/dev/zero"), "DEM", MAX_DEM_BYTES).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let e = read_input(Path::new("/tmp"), "scenario", MAX_TEXT_BYTES).unwrap_err().to_string();
        assert!(e.contains("a directory"), "{e}");
        let big = std::env::temp_dir().join(format!("noe-big-{}.toml", std::process::id()));
        std::fs::File::create(&big).unwrap().set_len(MAX_TEXT_BYTES + 1).unwrap();
        let e = read_input(&big, "scenario", MAX_TEXT_BYTES).unwrap_err().to_string();
        assert!(e.contains("more than the 67.1 MB"), "{e}");
        let _ = std::fs::remove_file(&big);
    }
}

mod terrain {
    use noe::terrain::bspline::{bspline_weights, row_cubic_at, row_cubic_of};
    use noe::terrain::Terrain;

    #[test]
    fn interpolates_the_samples() {
        let t = Terrain::from_fn(0.0, 90.0, 0.0, 70.0, 10.0, "test", |x, y| {
            (x * 0.05).sin() * 30.0 + (y * 0.07).cos() * 20.0
        })
        .unwrap();
        for ix in 0..t.nx {
            for iy in 0..t.ny {
                let h = t.sample_grid::<f64, false>(ix as f64, iy as f64).unwrap().h;
                let want = t.heights[ix * t.ny + iy];
                assert!((h - want).abs() < 1e-10, "({ix},{iy}): {h} vs {want}");
            }
        }
    }

    #[test]
    fn reproduces_a_plane_to_the_edges() {
        let t = Terrain::from_fn(-50.0, 50.0, 0.0, 80.0, 10.0, "plane", |x, y| 3.0 + 0.2 * x - 0.1 * y).unwrap();
        for &(x, y) in &[(-50.0, 0.0), (-47.3, 3.1), (0.0, 40.0), (49.9, 79.9), (50.0, 80.0)] {
            let s = t.sample(x, y).unwrap();
            assert!((s.h - (3.0 + 0.2 * x - 0.1 * y)).abs() < 1e-11);
            assert!((s.hx - 0.2).abs() < 1e-12 && (s.hy + 0.1).abs() < 1e-12);
            assert!(s.hxx.abs() < 1e-12 && s.hxy.abs() < 1e-12 && s.hyy.abs() < 1e-12);
        }
        assert!(t.sample(50.01, 10.0).is_none());
        assert!(t.sample(f64::NAN, 10.0).is_none());
    }

    #[test]
    fn row_cubics_are_the_weighted_sums() {
        // Σ_b w_b(t) c_b against the power basis, in f64: exact up to a few roundings.
        let c = [3.25, -1.5, 7.0, 0.125];
        let m = row_cubic_of(&c);
        for k in 0..=16 {
            let t = k as f64 / 16.0;
            let (w, dw, d2w) = bspline_weights(t);
            let dot = |w: [f64; 4]| w.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>();
            let (r0, r1, r2) = row_cubic_at::<f64, true>(m, t);
            assert!((r0 - dot(w)).abs() < 1e-13 && (r1 - dot(dw)).abs() < 1e-13 && (r2 - dot(d2w)).abs() < 1e-13);
        }
    }

    #[test]
    fn the_f32_row_cubic_form_matches_the_f64_weights() {
        // Heights of ±50 ft, gradients ≲ 0.5, curvatures ≲ 0.01 per ft (10 ft spacing). The
        // f32 form rounds each cubic coefficient once (relative 6e-8) and takes ~20 f32
        // operations per value, so a few ulp (1.2e-7 each) of the height scale, and the
        // derivatives the same relative to theirs per grid step (÷ dx, ÷ dx²). Seen: 2.1e-7
        // at most; the bound is 1e-6 (~8 ulp).
        let t = Terrain::from_fn(0.0, 300.0, 0.0, 200.0, 10.0, "test", |x, y| {
            (x * 0.05).sin() * 30.0 + (y * 0.07).cos() * 20.0
        })
        .unwrap();
        let mut worst = [0f64; 6];
        for k in 0..2000 {
            // A low-discrepancy walk over the grid, cell edges included.
            let u = ((k as f64 * 0.618_033_988_7) % 1.0) * (t.nx - 1) as f64;
            let v = ((k as f64 * 0.754_877_666_2) % 1.0) * (t.ny - 1) as f64;
            let b = t.sample_grid::<f32, true>(u as f32, v as f32).unwrap();
            // The f32 point itself moved by up to 2e-7 grid steps: compare at the f32 point.
            let a32 = t.sample_grid::<f64, true>(u as f32 as f64, v as f32 as f64).unwrap();
            let d = [
                (a32.h - b.h as f64).abs() / 50.0,
                (a32.hx - b.hx as f64).abs() * t.dx / 50.0,
                (a32.hy - b.hy as f64).abs() * t.dy / 50.0,
                (a32.hxx - b.hxx as f64).abs() * t.dx * t.dx / 50.0,
                (a32.hxy - b.hxy as f64).abs() * t.dx * t.dy / 50.0,
                (a32.hyy - b.hyy as f64).abs() * t.dy * t.dy / 50.0,
            ];
            for (w, d) in worst.iter_mut().zip(d) {
                *w = w.max(d);
            }
        }
        assert!(worst.iter().all(|&w| w < 1e-6), "relative errors (h, hx, hy, hxx, hxy, hyy): {worst:?}");
    }
}

mod params {
    use noe::problem::Params;

    /// A candidate costs 128 bytes beside its outcome: n, the first n − 1 of eight shares and
    /// eight headings.
    #[test]
    fn a_candidate_is_128_bytes_and_the_last_share_closes_the_simplex() {
        assert_eq!(std::mem::size_of::<Params>(), 128);
        let p = Params::pair(0.3, 0.1, 0.2);
        assert_eq!((p.share(0), p.share(1)), (0.3, 1.0 - 0.3));
        assert_eq!(Params::alone(0.5).share(0), 1.0);
        let q = Params::new(&[0.2, 0.3, 0.1], &[0.0, 1.0, 2.0, 3.0]);
        assert!((q.share(3) - 0.4).abs() < 1e-15);
        assert!(q.validate().is_ok());
        let bad = Params::new(&[0.5, 0.6], &[0.0, 1.0, 2.0]);
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("s1 + … + s2") && e.contains("vehicle 3"), "{e}");
    }
}

mod density {
    use noe::problem::density::*;
    use noe::scenario::Scenario;
    use noe::terrain::Terrain;

    fn scenario(k: f64, h_ref: f64, h_scale: f64) -> (Scenario, Terrain) {
        let text = format!(
            "[cost]\nK = {k}\nW = 0.0\nh_ref = {h_ref}\nh_scale = {h_scale}\n[terrain]\nkind = \"plane\"\nh0 = 990.0\ngx = 0.01\nspacing = 50.0\nmargin = 100.0\n[[vehicles]]\nstart = [0.0, 0.0]\ntarget = [1000.0, 0.0]\nspeed = 80.0\n"
        );
        let s = Scenario::parse(&text, std::path::Path::new("t.toml")).unwrap();
        let t = noe::terrain::build::build(&s).unwrap();
        (s, t)
    }

    #[test]
    fn each_fix_brings_the_least_density_to_the_floor() {
        let (s, t) = scenario(0.5, 1500.0, 300.0);
        let e = check_density(&s, &t).unwrap_err().to_string();
        let d = least_density(&s, &t);
        assert!(d.density < 0.0 && (d.height - 989.0).abs() < 1e-9, "{d:?}");
        // The numbers the message gives, applied one at a time.
        let num = |after: &str| -> f64 {
            let i = e.find(after).unwrap_or_else(|| panic!("{after} not in {e}")) + after.len();
            e[i..].split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-')).next().unwrap().parse().unwrap()
        };
        let mut c = s.cost;
        c.h_ref = num("h_ref ≤ ");
        assert!((c.density(d.height) - d.floor).abs() < 1e-3, "{}", c.density(d.height));
        let mut c = s.cost;
        c.k = num("K to ≤ ");
        assert!((c.density(d.height) - d.floor).abs() < 1e-3);
        let mut c = s.cost;
        c.h_scale = num("h_scale to ≥ ");
        assert!((c.density(d.height) - d.floor).abs() < 1e-3);
    }
}
