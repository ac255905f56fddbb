//! `halfway bench` end to end: a two-budget run on a small image writes the CSV, the
//! JSON, the plot, the crops and every image, with numbers that agree with the images
//! it wrote; a second run reuses the cached reference; bad input fails cleanly.

mod common;

use std::path::Path;
use std::process::Output;

use common::{halfway, stderr};

const CORNELL: &str = "scenes/cornell-box/cornell-box.gltf";

fn bench(out: &Path, integrators: &str, spp: &str) -> Output {
    halfway(&[
        "bench",
        CORNELL,
        "--reference",
        "auto",
        "--reference-spp",
        "128",
        "--width",
        "32",
        "--spp",
        spp,
        "--integrators",
        integrators,
        "--out",
        out.to_str().unwrap(),
    ])
}

fn column(header: &str, name: &str) -> usize {
    header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn a_two_budget_bench_writes_its_files_and_numbers_that_match_its_images() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let o = bench(&out, "pt,bdpt", "4,16");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("reference: rendering 128 spp of bdpt/power"),
        "{err}"
    );

    // The Markdown summary on standard output: a row per configuration and budget.
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    for row in ["| pt/power | 4 spp |", "| bdpt/power | 16 spp |"] {
        assert!(table.contains(row), "{table}");
    }

    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5, "{csv}");
    let header = lines[0];
    let c = |name| column(header, name);
    let reference = out
        .read_dir()
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains("reference-auto-"))
        .expect("the auto reference is kept");
    let (_, _, ref_px) = common::read_exr(&reference);
    let mut seen = Vec::new();
    for line in &lines[1..] {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), header.split(',').count(), "{line}");
        let num = |name| f[c(name)].parse::<f64>().unwrap();
        let (spp, budget) = (num("spp"), num("budget"));
        assert_eq!(f[c("budget_kind")], "spp");
        assert_eq!(spp, budget, "{line}");
        // One camera ray per sample; the total is the sum of the kinds.
        assert_eq!(num("rays_camera"), spp * 32.0 * 32.0, "{line}");
        assert_eq!(
            num("rays_total"),
            num("rays_camera") + num("rays_extension") + num("rays_shadow")
        );
        assert!(num("rays_shadow") > 0.0 && num("rays_extension") > 0.0);
        let (rel, secs) = (num("relmse"), num("render_s"));
        assert!(rel > 0.0 && rel.is_finite() && secs > 0.0, "{line}");
        let eff = num("efficiency");
        // The CSV rounds the time to microseconds and the ratios to 7 digits: a
        // millisecond render's rounding alone is 10⁻⁴ of its time.
        let tol = 0.5e-6 / secs + 2e-6;
        assert!((eff * rel * secs - 1.0).abs() < tol, "{line}");
        let mrays = num("rays_total") / secs / 1e6;
        assert!(
            (num("mrays_per_s") - mrays).abs() < 1e-3 * mrays.max(1.0),
            "{line}"
        );
        assert!(num("load_s") >= 0.0 && num("build_s") >= 0.0);
        // The error is that of the image it wrote, against the reference it kept.
        let config = f[c("config")].replace('/', "-");
        let image = out
            .join("images")
            .join(format!("{config}_{budget}spp_r0.exr"));
        let (w, h, px) = common::read_exr(&image);
        assert_eq!((w, h), (32, 32));
        let measured = halfway::stats::rel_mse(&px, &ref_px);
        assert!((measured - rel).abs() <= 1e-5 * rel, "{measured} vs {rel}");
        seen.push((f[c("config")].to_string(), budget as u32));
    }
    seen.sort();
    assert_eq!(
        seen,
        [
            ("bdpt/power".to_string(), 4),
            ("bdpt/power".to_string(), 16),
            ("pt/power".to_string(), 4),
            ("pt/power".to_string(), 16)
        ]
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 4);
    assert_eq!(json["summary"].as_array().unwrap().len(), 4);
    assert_eq!(json["resolution"], serde_json::json!([32, 32]));
    let noise = json["reference_noise_relmse"].as_f64().unwrap();
    assert!(noise > 0.0 && noise < 0.1, "{noise}");
    assert!(json["peak_memory_bytes"].as_u64().unwrap() > 1 << 20);

    let plot = image::open(out.join("error.png")).unwrap();
    assert_eq!((plot.width(), plot.height()), (900, 600));
    // Two configurations and the reference, 32-pixel crops magnified 7× to 224.
    let crops = image::open(out.join("crops.png")).unwrap();
    assert_eq!((crops.width(), crops.height()), (3 * 224 + 4 * 8, 224 + 48));

    // Run again: the reference comes from the folder, not from a new render.
    let o = bench(&out, "pt", "2");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cached by an earlier run"),
        "{}",
        stderr(&o)
    );
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
}

#[test]
fn a_time_budget_is_spent_in_whole_passes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let reference = dir.path().join("ref.exr");
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        reference.to_str().unwrap(),
        "--width",
        "24",
        "--spp",
        "8",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = halfway(&[
        "bench",
        CORNELL,
        "--reference",
        reference.to_str().unwrap(),
        "--width",
        "24",
        "--time",
        "0.3",
        "--integrators",
        "pt",
        "--weights",
        "nee",
        "--repeats",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    let c = |name| column(lines[0], name);
    let mut seeds = Vec::new();
    for l in &lines[1..] {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(
            (f[c("config")], f[c("budget_kind")], f[c("budget")]),
            ("pt/nee", "seconds", "0.3")
        );
        assert!(f[c("render_s")].parse::<f64>().unwrap() >= 0.3, "{l}");
        assert!(f[c("spp")].parse::<u32>().unwrap() >= 1, "{l}");
        seeds.push(f[c("seed")].to_string());
    }
    assert_ne!(seeds[0], seeds[1], "repeats use independent seeds");
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    // Two repeats: the relMSE is given with its standard error.
    assert!(
        table.contains("| pt/nee | 0.3 s | 2 |") && table.contains(" ± "),
        "{table}"
    );
}

#[test]
fn bad_bench_input_fails_naming_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let small = dir.path().join("small.exr");
    assert!(halfway(&[
        "render",
        CORNELL,
        "-o",
        small.to_str().unwrap(),
        "--width",
        "16",
        "--spp",
        "1",
        "-q"
    ])
    .status
    .success());
    let o_dir = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, i32, &str)> = vec![
        (vec!["--reference", "no-such.exr"], 1, "no-such.exr"),
        (
            vec!["--reference", small.to_str().unwrap(), "--width", "24"],
            1,
            "the reference is 16×16, the bench renders 24×24",
        ),
        (
            vec!["--reference", "auto", "--time", "1", "--spp", "4"],
            2,
            "cannot be used with",
        ),
        (
            vec!["--reference", "auto", "--time", "0"],
            2,
            "positive number of seconds",
        ),
        (
            vec![
                "--reference",
                "auto",
                "--width",
                "24",
                "--crop",
                "0,0,30,30",
            ],
            1,
            "--crop 0,0,30,30: outside the 24×24 image",
        ),
        (vec!["--reference", "auto", "--crop", "1,2,3"], 2, "X,Y,W,H"),
    ];
    for (extra, code, message) in cases {
        let mut args = vec!["bench", CORNELL, "--out", o_dir, "--spp", "1"];
        if extra.contains(&"--spp") || extra.contains(&"--time") {
            args.truncate(4);
        }
        args.extend_from_slice(&extra);
        let o = halfway(&args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    // An output folder that is a file.
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let o = halfway(&[
        "bench",
        CORNELL,
        "--reference",
        "auto",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("a-file"), "{}", stderr(&o));
}
