//! The command line as a user meets it: renders, determinism across thread counts,
//! and the exit code and message of each kind of failure.

mod common;

use std::path::Path;

use common::{command, halfway, stderr};

const CORNELL: &str = "scenes/cornell-box/cornell-box.gltf";

#[test]
fn render_writes_exr_and_png_with_attributes() {
    let dir = tempfile::tempdir().unwrap();
    let exr = dir.path().join("out.exr");
    let png = dir.path().join("out.png");
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        exr.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--spp",
        "2",
        "--width",
        "32",
        "--height",
        "32",
        "--sampler",
        "sobol",
        "--seed",
        "9",
        "--brdf",
        "phong",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 spp"), "summary line: {}", stderr(&o));
    let (w, h, px) = common::read_exr(&exr);
    assert_eq!((w, h), (32, 32));
    assert!(px.iter().flatten().all(|v| v.is_finite()));
    let attrs = halfway::film::read_exr_attributes(&exr).unwrap();
    let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    assert_eq!(get("halfway/spp").as_deref(), Some("2"));
    assert_eq!(get("halfway/integrator").as_deref(), Some("pt"));
    assert_eq!(get("halfway/weights").as_deref(), Some("power"));
    assert_eq!(get("halfway/sampler").as_deref(), Some("sobol"));
    assert_eq!(get("halfway/brdf").as_deref(), Some("phong"));
    assert_eq!(get("halfway/seed").as_deref(), Some("9"));
    assert!(get("halfway/renderTime").is_some() && get("halfway/version").is_some());
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (32, 32));
    // No temporary files left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

fn pixels_and_attrs(path: &Path) -> (Vec<u32>, Vec<(String, String)>) {
    let (_, _, px) = common::read_exr(path);
    let bits = px.iter().flatten().map(|v| v.to_bits()).collect();
    let mut attrs = halfway::film::read_exr_attributes(path).unwrap();
    attrs.retain(|(k, _)| k != "halfway/renderTime");
    attrs.sort();
    (bits, attrs)
}

#[test]
fn same_seed_same_image_for_any_thread_count() {
    // Bit-identical pixels and metadata (all but the render time) with 1 and 2 threads.
    let dir = tempfile::tempdir().unwrap();
    for (sampler, integrator) in [
        ("stratified", "pt"),
        ("sobol", "pt"),
        ("stratified", "lt"),
        ("stratified", "bdpt"),
    ] {
        let mut results = Vec::new();
        for threads in ["1", "2"] {
            let out = dir
                .path()
                .join(format!("{sampler}-{integrator}-{threads}.exr"));
            let o = halfway(&[
                "render",
                CORNELL,
                "-o",
                out.to_str().unwrap(),
                "--spp",
                "5",
                "--width",
                "40",
                "--height",
                "30",
                "--threads",
                threads,
                "--seed",
                "4",
                "--sampler",
                sampler,
                "--integrator",
                integrator,
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            results.push(pixels_and_attrs(&out));
        }
        assert!(
            results[0] == results[1],
            "{sampler}: images differ between 1 and 2 threads"
        );
    }
}

#[test]
fn time_budget_renders_whole_passes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--time",
        "0.5",
        "--width",
        "64",
        "--height",
        "64",
        "--integrator",
        "bdpt",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let attrs = halfway::film::read_exr_attributes(&out).unwrap();
    let attr = |name: &str| -> f64 {
        attrs
            .iter()
            .find(|(k, _)| k == name)
            .unwrap()
            .1
            .parse()
            .unwrap()
    };
    let (spp, secs) = (attr("halfway/spp"), attr("halfway/renderTime"));
    assert!(spp >= 1.0);
    // A pass here would be 64 spp (about 1–2 s of bdpt on 2 cores); passes sized to
    // the budget overshoot it by about one sample per pixel's time. The bound allows
    // three of those and 0.2 s for the thread pool and a slow spell.
    let per_spp = secs / spp;
    assert!(secs >= 0.5, "{secs} s");
    assert!(
        secs - 0.5 <= 3.0 * per_spp + 0.2,
        "{spp} spp in {secs} s overshoots a 0.5 s budget"
    );
}

/// `auto` says what it chose: on the summary line and in the EXR header.
#[test]
fn auto_reports_its_choice() {
    let dir = tempfile::tempdir().unwrap();
    let exr = dir.path().join("auto.exr");
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        exr.to_str().unwrap(),
        "--spp",
        "6",
        "--width",
        "48",
        "--height",
        "48",
        "--integrator",
        "auto",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stderr(&o)
        .lines()
        .find(|l| l.starts_with("halfway: auto: "))
        .map(str::to_string)
        .unwrap_or_else(|| panic!("no auto line: {}", stderr(&o)));
    assert!(
        line.contains("light subpaths per pixel sample") && line.contains("probes"),
        "{line}"
    );
    let attrs = halfway::film::read_exr_attributes(&exr).unwrap();
    let get = |k: &str| attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    assert_eq!(get("halfway/integrator").as_deref(), Some("auto"));
    let header = get("halfway/auto").expect("halfway/auto attribute");
    assert_eq!(line, format!("halfway: auto: {header}"));
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        vec!["render", CORNELL, "-o", "x.exr", "--spp", "zero"],
        vec!["render", CORNELL, "-o", "x.exr", "--integrator", "magic"],
        vec!["render", CORNELL, "-o", "x.exr", "--brdf", "blinn"],
        vec!["render", CORNELL],
        vec!["frobnicate"],
        vec!["render", CORNELL, "-o", "x.exr", "--time", "-3"],
        vec!["bench-rays", "--rays", "0"],
        vec!["bench-rays", "--threads", "0"],
        vec!["bench-rays", "--rounds", "0"],
    ] {
        let o = halfway(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).is_empty());
    }
}

#[test]
fn bench_rays_prints_one_row_per_backend_and_query() {
    let o = halfway(&[
        "bench-rays",
        "--triangles",
        "2000",
        "--rays",
        "20000",
        "--threads",
        "1",
        "--rounds",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(out.contains("Medians of 2 interleaved round(s)"), "{out}");
    for query in ["closest-hit", "any-hit"] {
        let row = out
            .lines()
            .find(|l| l.contains(query) && l.contains("built-in BVH"))
            .unwrap_or_else(|| panic!("no built-in BVH row for {query}: {out}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let rate: f64 = cells[6].parse().unwrap();
        assert!(rate > 0.0 && rate.is_finite(), "{row}");
        if cfg!(feature = "embree") {
            let ratio: f64 = cells[7].parse().unwrap();
            assert!(ratio > 0.0 && ratio.is_finite(), "{row}");
            assert!(
                out.contains(&format!("| {query} | raw Embree (rtc*1) |")),
                "{out}"
            );
        }
    }
}

#[test]
fn a_bad_lens_exits_1_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.exr");
    for (args, option) in [
        (vec!["--aperture", "-0.1"], "--aperture"),
        (
            vec!["--aperture", "0.1", "--focus-distance", "0"],
            "--focus-distance",
        ),
    ] {
        let mut all = vec!["render", CORNELL, "-o", out.to_str().unwrap(), "--spp", "1"];
        all.extend(args);
        let o = halfway(&all);
        assert_eq!(o.status.code(), Some(1), "{all:?}");
        let e = stderr(&o);
        assert!(e.contains(option) && !e.contains("panicked"), "{e}");
        assert!(!out.exists());
    }
}

#[test]
fn missing_scene_exits_1_naming_it() {
    let o = halfway(&[
        "render",
        "no/such/scene.gltf",
        "-o",
        "/tmp/halfway-never.exr",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("no/such/scene.gltf") && !e.contains("panicked"),
        "{e}"
    );
    let o = halfway(&["info", "no/such/scene.gltf"]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn unwritable_output_exits_1_before_rendering() {
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        "/nonexistent-dir/out.exr",
        "--spp",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("/nonexistent-dir/out.exr") && e.contains("cannot write"),
        "{e}"
    );
    let o = halfway(&["render", CORNELL, "-o", "/tmp/out.tiff", "--spp", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("unsupported output format"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_output_that_fails_after_the_render_is_rescued() {
    // The output folder exists when the render starts and is gone when it ends: the
    // image cannot go where it was asked, nor beside it, so it goes to the temporary
    // folder (TMPDIR), named in the error, and the exit code is 1.
    let dir = tempfile::tempdir().unwrap();
    let doomed = dir.path().join("doomed");
    std::fs::create_dir(&doomed).unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let out = doomed.join("r.png");
    let child = command(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--time",
        "3",
        "--width",
        "32",
        "--height",
        "32",
    ])
    .env("TMPDIR", &tmp)
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    std::fs::remove_dir_all(&doomed).unwrap();
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let rescued: Vec<_> = std::fs::read_dir(&tmp)
        .unwrap()
        .map(|f| f.unwrap().path())
        .collect();
    assert_eq!(rescued.len(), 1, "{e}");
    let saved = &rescued[0];
    assert!(
        e.contains(out.to_str().unwrap()) && e.contains(saved.to_str().unwrap()),
        "{e}"
    );
    assert!(saved.extension().unwrap() == "exr", "{}", saved.display());
    let (w, h, px) = common::read_exr(saved);
    assert_eq!((w, h), (32, 32));
    assert!(px.iter().flatten().all(|v| v.is_finite()) && px.iter().flatten().any(|&v| v > 0.0));
    let attrs = halfway::film::read_exr_attributes(saved).unwrap();
    assert!(attrs.iter().any(|(k, v)| k == "halfway/spp" && v != "0"));
}

#[test]
fn a_failed_render_keeps_the_previous_image() {
    // A render that fails (here: a camera the scene lacks) exits 1 with the reason and
    // leaves the file it would have replaced untouched.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.exr");
    std::fs::write(&out, b"previous").unwrap();
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--camera",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--camera 5"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).unwrap(), b"previous");
}

#[test]
fn info_describes_the_scene() {
    let o = halfway(&["info", CORNELL]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    let backend = format!(
        "backend      {}",
        halfway::accel::Backend::default_for_build().name()
    );
    for needle in [
        "5168 triangles",
        "lambertian",
        "mirror",
        "2 emissive triangles",
        "camera 0",
        backend.as_str(),
        "KHR_materials_emissive_strength",
        "loading",
    ] {
        assert!(s.contains(needle), "info lacks '{needle}':\n{s}");
    }
}

#[test]
fn interrupt_saves_the_samples_taken() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("i.exr");
    let child = command(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--spp",
        "1000000",
        "--width",
        "64",
        "--height",
        "64",
    ])
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("INTERRUPTED"), "{}", stderr(&o));
    let attrs = halfway::film::read_exr_attributes(&out).unwrap();
    let get = |k: &str| {
        attrs
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.clone())
            .unwrap()
    };
    assert_eq!(get("halfway/interrupted"), "true");
    let spp: u32 = get("halfway/spp").parse().unwrap();
    assert!(spp > 0 && spp < 1_000_000);
    let (_, _, px) = common::read_exr(&out);
    assert!(px.iter().flatten().all(|v| v.is_finite()) && px.iter().flatten().any(|&v| v > 0.0));
}

#[test]
fn write_strategies_writes_every_strategy_weighted_and_unweighted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("img.exr");
    let st = dir.path().join("strategies");
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--integrator",
        "bdpt",
        "--spp",
        "1",
        "--width",
        "16",
        "--write-strategies",
        st.to_str().unwrap(),
        "--strategy-depth",
        "2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Path lengths n = 2..4: 2 + 3 + 4 strategies, two images each.
    let mut names: Vec<String> = std::fs::read_dir(&st)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names.len(), 18, "{names:?}");
    for n in 2..=4 {
        for t in 1..=n {
            let s = n - t;
            for name in [
                format!("s{s}_t{t}.exr"),
                format!("s{s}_t{t}_unweighted.exr"),
            ] {
                assert!(names.contains(&name), "{name} missing: {names:?}");
            }
        }
    }
    let (_, attrs) = pixels_and_attrs(&st.join("s1_t2.exr"));
    assert!(
        attrs
            .iter()
            .any(|(k, v)| k == "halfway/strategy" && v.contains("1,2")),
        "{attrs:?}"
    );

    // A folder that cannot be created fails before rendering.
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--write-strategies",
        "/proc/no/such/dir",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--write-strategies"), "{}", stderr(&o));

    // Films that cannot fit are refused before anything is allocated.
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--width",
        "4096",
        "--write-strategies",
        st.to_str().unwrap(),
        "--strategy-depth",
        "8",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("would need"), "{}", stderr(&o));
    let o = halfway(&[
        "render",
        CORNELL,
        "-o",
        out.to_str().unwrap(),
        "--width",
        "65536",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("film would need"), "{}", stderr(&o));
}

/// Every error path of the command line says each cause once: no part of the message
/// (between ": ") comes twice, as it did when an error both quoted its cause and
/// reported it as its source.
#[test]
fn error_messages_say_each_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    std::fs::write(d("bad.gltf"), b"{ not json").unwrap();
    std::fs::write(d("a-file"), b"x").unwrap();
    std::fs::write(d("bad.exr"), b"not an exr").unwrap();
    let out = d("x.exr");
    let cases: Vec<Vec<String>> = [
        vec!["render", "no/such/scene.gltf", "-o", &out],
        vec!["info", "no/such/scene.gltf"],
        vec!["render", &d("bad.gltf"), "-o", &out],
        vec!["render", CORNELL, "-o", "/nonexistent-dir/out.exr"],
        vec!["render", CORNELL, "-o", &d("x.tiff")],
        vec!["render", CORNELL, "-o", &d("a-file/x.exr")],
        vec!["render", CORNELL, "-o", &out, "--camera", "5"],
        vec!["render", CORNELL, "-o", &out, "--aperture", "-1"],
        vec![
            "render",
            CORNELL,
            "-o",
            &out,
            "--write-strategies",
            &d("a-file"),
        ],
        vec![
            "bench",
            "no/such/scene.gltf",
            "--reference",
            "auto",
            "--out",
            &d("b"),
        ],
        vec![
            "bench",
            CORNELL,
            "--reference",
            &d("missing.exr"),
            "--out",
            &d("b"),
        ],
        vec![
            "bench",
            CORNELL,
            "--reference",
            &d("bad.exr"),
            "--out",
            &d("b"),
        ],
        vec![
            "bench",
            CORNELL,
            "--reference",
            "auto",
            "--out",
            &d("a-file"),
        ],
        vec!["compare", &d("missing.exr"), &d("bad.exr")],
    ]
    .iter()
    .map(|c| c.iter().map(|s| s.to_string()).collect())
    .collect();
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = halfway(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let e = stderr(&o);
        let line = e
            .lines()
            .find_map(|l| l.strip_prefix("halfway: error: "))
            .unwrap_or_else(|| panic!("{args:?}: no error line in {e}"));
        let parts: Vec<&str> = line.split(": ").map(str::trim).collect();
        for (i, p) in parts.iter().enumerate() {
            assert!(
                !parts[i + 1..].contains(p),
                "{args:?}: '{p}' said twice in: {line}"
            );
        }
    }
}

/// Numeric options refuse what they cannot mean, as usage errors or, for the lens,
/// naming the option, before anything is rendered.
#[test]
fn numeric_options_refuse_what_they_cannot_mean() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("x.png");
    let png = png.to_str().unwrap();
    let b = dir.path().join("b");
    let b = b.to_str().unwrap();
    let render = |extra: &[&'static str]| [&["render", CORNELL, "-o", png][..], extra].concat();
    let bench = |extra: &[&'static str]| {
        [
            &["bench", CORNELL, "--reference", "auto", "--out", b][..],
            extra,
        ]
        .concat()
    };
    let rays = |extra: &[&'static str]| [&["bench-rays"][..], extra].concat();
    for (args, code, needle) in [
        (render(&["--exposure", "nan"]), 2, "--exposure"),
        (render(&["--exposure", "inf"]), 2, "--exposure"),
        (render(&["--exposure", "1000"]), 2, "--exposure"),
        (bench(&["--exposure", "NaN"]), 2, "--exposure"),
        (rays(&["--triangles", "0"]), 2, "--triangles"),
        (rays(&["--triangles", "4000000000"]), 2, "--triangles"),
        (rays(&["--rays", "4000000000"]), 2, "--rays"),
        (rays(&["--threads", "100000"]), 2, "--threads"),
        (render(&["--time", "1e300"]), 2, "--time"),
        (bench(&["--time", "1e300"]), 2, "--time"),
        (render(&["--aperture", "nan"]), 1, "--aperture"),
        (render(&["--focus-distance", "nan"]), 1, "--focus-distance"),
        (render(&["--focus-distance", "-2"]), 1, "--focus-distance"),
        (render(&["--env-color", "1,2"]), 2, "--env-color"),
        (render(&["--env-color", "1,nan,1"]), 2, "--env-color"),
        (render(&["--env-color", "1,-1,1"]), 2, "--env-color"),
        (render(&["--env-strength", "0"]), 2, "--env-strength"),
        (render(&["--env-strength", "inf"]), 2, "--env-strength"),
        (render(&["--env-rotate", "nan"]), 2, "--env-rotate"),
        (render(&["--background", "grey"]), 2, "--background"),
        (
            render(&["--env", "scenes/sky/sky.hdr", "--env-color", "1,1,1"]),
            2,
            "--env",
        ),
        (bench(&["--env-color", "x"]), 2, "--env-color"),
        (
            render(&["--integrator", "auto", "--weights", "nee"]),
            1,
            "heuristics only",
        ),
        (
            render(&["--integrator", "auto", "--light-paths", "2"]),
            1,
            "auto chooses its own",
        ),
    ] {
        let o = halfway(&args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!Path::new(png).exists(), "{args:?} wrote an image");
    }
}

/// `--tonemap neutral` rolls highlights off below white where the default (`clamp`)
/// writes white (two stops up, the lit walls are above 1); the EXR is the same linear
/// image either way.
#[test]
fn tonemap_neutral_keeps_highlights_below_white() {
    let dir = tempfile::tempdir().unwrap();
    let mut white = Vec::new();
    let mut linear = Vec::new();
    for tonemap in ["clamp", "neutral"] {
        let png = dir.path().join(format!("{tonemap}.png"));
        let exr = dir.path().join(format!("{tonemap}.exr"));
        let o = halfway(&[
            "render",
            CORNELL,
            "-o",
            png.to_str().unwrap(),
            "-o",
            exr.to_str().unwrap(),
            "--spp",
            "1",
            "--width",
            "24",
            "--exposure",
            "2",
            "--tonemap",
            tonemap,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let img = image::open(&png).unwrap().to_rgb8();
        white.push(img.pixels().filter(|p| p.0.contains(&255)).count());
        linear.push(common::read_exr(&exr).2);
    }
    assert!(white[0] > 50 && white[1] < white[0] / 4, "{white:?}");
    assert_eq!(linear[0], linear[1]);
}

const ENV_OBJECT: &str = "scenes/env-object/env-object.gltf";

/// A scene without lights gets the built-in studio, with one note saying so, and
/// `info` describes it; `--env none` renders it black, without the note; a scene
/// with lights of its own gets no environment and no note.
#[test]
fn a_scene_without_lights_gets_the_studio() {
    let dir = tempfile::tempdir().unwrap();
    let exr = dir.path().join("x.exr");
    let exr_s = exr.to_str().unwrap();
    let args = [
        "render", ENV_OBJECT, "-o", exr_s, "--spp", "2", "--width", "32",
    ];
    let o = halfway(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let note = "lighting it with the built-in studio environment";
    assert_eq!(stderr(&o).matches(note).count(), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("environment: built-in studio: 256×128 texels"));
    let (_, _, lit) = common::read_exr(&exr);
    let mean = |p: &[[f32; 3]]| p.iter().map(|c| c[1] as f64).sum::<f64>() / p.len() as f64;
    assert!(mean(&lit) > 0.05, "{}", mean(&lit));

    let o = halfway(&[&args[..], &["--env", "none"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains(note), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no emitters: it renders black"),
        "{}",
        stderr(&o)
    );
    let (_, _, black) = common::read_exr(&exr);
    assert_eq!(mean(&black), 0.0);

    let o = halfway(&["info", ENV_OBJECT]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        text.contains("environment  built-in studio: 256×128 texels"),
        "{text}"
    );
    assert!(
        text.contains("MiB (texels and sampling tables), tables built in"),
        "{text}"
    );

    let o = halfway(&[
        "render", CORNELL, "-o", exr_s, "--spp", "1", "--width", "16",
    ]);
    assert!(o.status.success());
    assert!(!stderr(&o).contains("environment"), "{}", stderr(&o));
    let o = halfway(&["info", CORNELL]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("environment  none"));
}

/// `--env` with a map, a uniform colour, a rotation and a strength: `info` reports
/// what was asked for, and strength scales the image linearly (the same seed, twice
/// the radiance: twice every pixel).
#[test]
fn environment_options_take_effect() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.exr");
    let b = dir.path().join("b.exr");
    let o = halfway(&[
        "info",
        ENV_OBJECT,
        "--env",
        "scenes/sky/sky.hdr",
        "--env-rotate",
        "90",
    ]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        text.contains("environment  scenes/sky/sky.hdr: 512×256 texels")
            && text.contains("turned 90.0°"),
        "{text}"
    );
    let o = halfway(&["info", ENV_OBJECT, "--env-color", "0.5,0.6,0.7"]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("environment  uniform 0.5, 0.6, 0.7 (uniform)")
    );
    let render = |out: &Path, strength: &str| {
        let o = halfway(&[
            "render",
            ENV_OBJECT,
            "-o",
            out.to_str().unwrap(),
            "--spp",
            "2",
            "--width",
            "24",
            "--env",
            "scenes/sky/sky.hdr",
            "--env-strength",
            strength,
            "--integrator",
            "bdpt",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        common::read_exr(out).2
    };
    let (one, two) = (render(&a, "1"), render(&b, "2"));
    for (x, y) in one.iter().zip(&two) {
        for c in 0..3 {
            assert!(
                (2.0 * x[c] - y[c]).abs() <= 1e-4 * y[c].abs() + 1e-6,
                "{x:?} {y:?}"
            );
        }
    }
}

/// A bad environment file exits 1 naming it, writes nothing, never panics.
#[test]
fn a_bad_environment_exits_1_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("x.png");
    let truncated = dir.path().join("truncated.hdr");
    let sky = std::fs::read(common::root().join("scenes/sky/sky.hdr")).unwrap();
    std::fs::write(&truncated, &sky[..sky.len() / 2]).unwrap();
    let mislabelled = dir.path().join("sky.exr");
    std::fs::write(&mislabelled, &sky).unwrap();
    let black = dir.path().join("black.hdr");
    std::fs::write(
        &black,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 2\n\0\0\0\0\0\0\0\0",
    )
    .unwrap();
    for file in [
        dir.path().join("missing.hdr"),
        truncated,
        mislabelled,
        black,
        common::root().join(ENV_OBJECT),
    ] {
        let f = file.to_str().unwrap();
        let o = halfway(&["render", CORNELL, "-o", png.to_str().unwrap(), "--env", f]);
        assert_eq!(o.status.code(), Some(1), "{f}: {}", stderr(&o));
        assert!(stderr(&o).contains(f), "{f}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{f}: {}", stderr(&o));
        assert!(!png.exists());
    }
}

/// `--background transparent`: the EXR gains an alpha channel (RGBA, the colour
/// premultiplied as OpenEXR defines it) and the PNG too (RGBA, straight alpha):
/// alpha 0 where every camera ray leaves the scene, 1 where every one hits it. The
/// white furnace's objects keep the environment's light (about 1).
#[test]
fn a_transparent_background_writes_coverage_as_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let exr = dir.path().join("x.exr");
    let png = dir.path().join("x.png");
    for integrator in ["pt", "bdpt", "lt"] {
        let o = halfway(&[
            "render",
            "scenes/env-furnace/env-furnace.gltf",
            "--env-color",
            "1,1,1",
            "--background",
            "transparent",
            "--integrator",
            integrator,
            "--spp",
            "16",
            "--width",
            "32",
            "-o",
            exr.to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let image = exr::prelude::read_all_flat_layers_from_file(&exr).unwrap();
        let layer = &image.layer_data[0];
        let channel = |name: &str| {
            layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == name)
                .unwrap_or_else(|| panic!("{integrator}: no {name} channel"))
        };
        let (a, g) = (channel("A"), channel("G"));
        let rgba = image::open(&png).unwrap();
        assert_eq!(rgba.color(), image::ColorType::Rgba8, "{integrator}");
        let rgba = rgba.to_rgba8();
        let (mut clear, mut solid, mut clear_green) = (0, 0, 0.0f64);
        for i in 0..32 * 32 {
            let alpha = a.sample_data.value_by_flat_index(i).to_f32();
            let green = g.sample_data.value_by_flat_index(i).to_f32();
            let px = rgba.get_pixel(i as u32 % 32, i as u32 / 32);
            assert!((0.0..=1.0).contains(&alpha), "{integrator}: alpha {alpha}");
            assert_eq!(
                px[3],
                (alpha * 255.0).round() as u8,
                "{integrator} pixel {i}"
            );
            if alpha == 0.0 {
                // Light tracing's joins may still reach a pixel whose samples all
                // missed an edge of the object: little light, never the background.
                clear += 1;
                clear_green += green as f64;
            } else if alpha == 1.0 {
                solid += 1;
            }
        }
        assert!(
            clear > 100 && solid > 300,
            "{integrator}: {clear} clear, {solid} solid"
        );
        let clear_green = clear_green / clear as f64;
        assert!(
            clear_green < 0.01,
            "{integrator}: clear pixels at {clear_green}"
        );
    }
}
