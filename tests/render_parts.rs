//! Renders split by samples and merged: the same image as the single render, to the
//! stated rounding, for every integrator and sampler; and every merge a user should
//! not get refused, naming the file.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::{halfway, stderr};
use halfway::accel::Backend;
use halfway::film::{self, AttrValue, Display, ImageInfo, Picture};
use halfway::integrator::IntegratorKind;
use halfway::parts::{self, SampleRanges, ROUNDING_BOUND};
use halfway::render::{RenderResult, RenderSettings};
use halfway::sampler::SamplerKind;
use halfway::scene::Scene;

const CORNELL: &str = "scenes/cornell-box/cornell-box.gltf";
const SIZE: u32 = 24;
const SPP: u32 = 12;

fn settings(
    integrator: IntegratorKind,
    sampler: SamplerKind,
    first: u32,
    count: u32,
) -> RenderSettings {
    RenderSettings {
        spp: Some(count),
        integrator,
        sampler,
        seed: 5,
        first_sample: first,
        sampler_spp: Some(SPP),
        ..Default::default()
    }
}

/// Writes a render as a part file, the way `render` does.
fn write_part(path: &Path, r: &RenderResult) {
    let mut info = ImageInfo::default();
    info.attributes
        .push(("halfway/spp".into(), AttrValue::Int(r.spp as i32)));
    let taken = SampleRanges::new(r.first_sample, r.first_sample + r.spp);
    parts::annotate(&mut info, &taken, "test", SPP);
    let picture = Picture::opaque(r.width, r.height, &r.pixels);
    film::write_image(path, picture, &info, Display::default()).unwrap();
}

fn merge_files(files: &[PathBuf], allow_gaps: bool) -> parts::Merged {
    let headers: Vec<_> = files
        .iter()
        .map(|f| parts::read_part_header(f).unwrap())
        .collect();
    parts::merge(&headers, allow_gaps).unwrap()
}

/// Every channel of every pixel within `bound` of the single render, relatively
/// (the values are never negative; zero stays exactly zero).
fn assert_close(what: &str, merged: &[[f32; 3]], single: &[[f32; 3]], bound: f64) {
    let mut worst = 0.0f64;
    for (i, (m, s)) in merged.iter().zip(single).enumerate() {
        for c in 0..3 {
            let (m, s) = (m[c] as f64, s[c] as f64);
            assert!(s >= 0.0, "{what}: a negative pixel value {s}");
            let d = (m - s).abs();
            assert!(
                d <= bound * s,
                "{what}: pixel {i} channel {c}: {m} against {s}"
            );
            if s > 0.0 {
                worst = worst.max(d / s);
            }
        }
    }
    eprintln!("{what}: worst relative difference {worst:.3e} (bound {bound:.3e})");
}

fn render(scene: &Scene, s: &RenderSettings) -> RenderResult {
    common::render_scene(scene, SIZE, SIZE, s, Backend::Bvh)
}

/// pt, lt (every sample's light walk splats anywhere in the image) and bdpt, with both
/// samplers: the single render of samples 0..12 against 3 uneven parts and 7 even ones,
/// and against merges of merges.
#[test]
fn split_renders_merge_to_the_single_render() {
    let scene = common::load(CORNELL);
    let dir = tempfile::tempdir().unwrap();
    for integrator in [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt] {
        for sampler in [SamplerKind::Stratified, SamplerKind::Sobol] {
            let what = format!("{}/{}", integrator.name(), sampler.name());
            let single = render(&scene, &settings(integrator, sampler, 0, SPP));
            let uneven = [(0, 2), (2, 7), (7, 12)];
            let even: Vec<(u32, u32)> = (1..=7).map(|k| parts::part_range(k, 7, SPP)).collect();
            for (name, split) in [("3 uneven", uneven.to_vec()), ("7 even", even)] {
                let files: Vec<PathBuf> = split
                    .iter()
                    .map(|&(a, b)| {
                        let r = render(&scene, &settings(integrator, sampler, a, b - a));
                        assert_eq!((r.first_sample, r.spp), (a, b - a));
                        let f = dir.path().join(format!(
                            "{}-{}-{a}.exr",
                            integrator.name(),
                            sampler.name()
                        ));
                        write_part(&f, &r);
                        f
                    })
                    .collect();
                let merged = merge_files(&files, false);
                assert_eq!(merged.ranges.to_text(), "0..12");
                assert_close(
                    &format!("{what}, {name} parts"),
                    &merged.pixels,
                    &single.pixels,
                    ROUNDING_BOUND,
                );
                // A merge is itself a part: merge the first parts, then the rest with it.
                let head = dir.path().join("head.exr");
                let m = merge_files(&files[..2], true);
                film::write_image(
                    &head,
                    Picture::opaque(m.width, m.height, &m.pixels),
                    &m.info,
                    Display::default(),
                )
                .unwrap();
                let mut again = vec![head];
                again.extend_from_slice(&files[2..]);
                let merged = merge_files(&again, false);
                // One more rounding, of the inner merge.
                let bound = ROUNDING_BOUND + 1.0 / (1u32 << 24) as f64;
                assert_close(
                    &format!("{what}, {name} parts, merged in two steps"),
                    &merged.pixels,
                    &single.pixels,
                    bound,
                );
            }
        }
    }
}

/// A part under a time budget takes what the budget allows; merged, it weighs by the
/// samples it took, and the result is the single render of the samples held.
#[test]
fn time_budgeted_parts_merge_by_their_samples() {
    let scene = common::load(CORNELL);
    let dir = tempfile::tempdir().unwrap();
    let a = render(
        &scene,
        &settings(IntegratorKind::Bdpt, SamplerKind::Stratified, 0, 3),
    );
    let timed = render(
        &scene,
        &RenderSettings {
            time_budget: Some(Duration::from_millis(30)),
            ..settings(IntegratorKind::Bdpt, SamplerKind::Stratified, 3, SPP - 3)
        },
    );
    assert!(
        timed.spp >= 1 && timed.spp <= SPP - 3,
        "{} samples",
        timed.spp
    );
    let (fa, fb) = (dir.path().join("a.exr"), dir.path().join("b.exr"));
    write_part(&fa, &a);
    write_part(&fb, &timed);
    let held = 3 + timed.spp;
    let merged = merge_files(&[fa, fb], held < SPP);
    assert_eq!(merged.ranges.to_text(), format!("0..{held}"));
    assert_eq!(merged.missing, (SPP - held) as u64);
    let single = render(
        &scene,
        &settings(IntegratorKind::Bdpt, SamplerKind::Stratified, 0, held),
    );
    assert_close(
        "time-budgeted part",
        &merged.pixels,
        &single.pixels,
        ROUNDING_BOUND,
    );
}

fn render_part(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    render_scene_part(CORNELL, dir, name, extra)
}

/// `render` of 16², 6 spp of bdpt with the `extra` options, into `dir/name`.
fn render_scene_part(scene: &str, dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec![
        "render",
        scene,
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "6",
        "--integrator",
        "bdpt",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = halfway(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

fn merge_refused(parts: &[&Path], expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("merged.exr");
    let mut args = vec!["merge".to_string()];
    args.extend(parts.iter().map(|p| p.to_str().unwrap().to_string()));
    args.extend(["-o".into(), out.to_str().unwrap().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = halfway(&refs);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains(expect), "expected {expect:?} in: {e}");
    assert!(!out.exists(), "a refused merge wrote its output");
}

/// The command line: parts merge; mismatched settings, overlaps, duplicates, a gap, a
/// truncated part and another model version are refused, each naming the file.
#[test]
fn merge_refuses_what_does_not_belong_together() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p1 = render_part(d, "p1.exr", &["--part", "1/3"]);
    let p2 = render_part(d, "p2.exr", &["--part", "2/3"]);
    let p3 = render_part(d, "p3.exr", &["--samples", "4..6"]);
    let whole = render_part(d, "whole.exr", &[]);
    let out = d.join("merged.exr");
    let png = d.join("merged.png");
    let o = halfway(&[
        "merge",
        p1.to_str().unwrap(),
        p2.to_str().unwrap(),
        p3.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("samples 0..6"), "{}", stderr(&o));
    let (_, _, merged) = common::read_exr(&out);
    let (_, _, single) = common::read_exr(&whole);
    assert_close("command line, 3 parts", &merged, &single, ROUNDING_BOUND);
    assert!(png.exists());

    // Another seed: another render.
    let other = render_part(d, "seed.exr", &["--part", "3/3", "--seed", "1"]);
    merge_refused(
        &[&p1, &p2, &other],
        "seed.exr: a different scene or different settings from",
    );
    // Another scene.
    let spot = render_scene_part("scenes/spot/spot.gltf", d, "spot.exr", &["--part", "3/3"]);
    merge_refused(
        &[&p1, &p2, &spot],
        "spot.exr: a different scene or different settings",
    );
    merge_refused(&[&p1, &p2, &whole], "both hold samples");
    merge_refused(
        &[&p1, &p2, &p3, &p2],
        "p2.exr both hold samples 2..4 (the same part twice?)",
    );
    merge_refused(
        &[&p1, &p3],
        "samples missing from the parts: 2 of 6 per pixel (2..4)",
    );
    let o = halfway(&[
        "merge",
        p1.to_str().unwrap(),
        p3.to_str().unwrap(),
        "--allow-gaps",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 of 6 missing"), "{}", stderr(&o));

    // Truncated.
    let bytes = std::fs::read(&p3).unwrap();
    let cut = d.join("cut.exr");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    merge_refused(&[&p1, &p2, &cut], "cut.exr: cannot read");
    // A whole render's EXR without the part attributes (an older build's) is no part.
    let plain = d.join("plain.exr");
    let (w, h, px) = common::read_exr(&p3);
    film::write_image(
        &plain,
        Picture::opaque(w, h, &px),
        &ImageInfo::default(),
        Display::default(),
    )
    .unwrap();
    merge_refused(
        &[&p1, &p2, &plain],
        "plain.exr: not a part of a halfway render",
    );
    // Another model version.
    let mut info = ImageInfo::default();
    for (k, v) in halfway::film::read_exr_attributes(&p3).unwrap() {
        let value = match k.as_str() {
            "halfway/modelVersion" => AttrValue::Int(parts::MODEL_VERSION + 1),
            "halfway/sppTotal" | "halfway/spp" => AttrValue::Int(v.parse().unwrap()),
            _ => AttrValue::Text(v),
        };
        info.attributes.push((k, value));
    }
    let old = d.join("old.exr");
    film::write_image(&old, Picture::opaque(w, h, &px), &info, Display::default()).unwrap();
    merge_refused(&[&p1, &p2, &old], "old.exr: made by model version");
}

#[test]
fn split_options_are_checked_before_the_render() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.exr");
    let png = dir.path().join("p.png");
    for (args, expect) in [
        (
            vec!["--part", "1/2", "-o", out.to_str().unwrap()],
            "needs --spp",
        ),
        (
            vec!["--samples", "0..4", "-o", out.to_str().unwrap()],
            "needs --spp",
        ),
        (
            vec![
                "--spp",
                "4",
                "--samples",
                "2..8",
                "-o",
                out.to_str().unwrap(),
            ],
            "reaches beyond --spp 4",
        ),
        (
            vec!["--spp", "2", "--part", "1/3", "-o", out.to_str().unwrap()],
            "holds no sample",
        ),
        (
            vec!["--spp", "4", "--part", "1/2", "-o", png.to_str().unwrap()],
            "is written as .exr",
        ),
    ] {
        let mut all = vec!["render", CORNELL, "--width", "8", "--height", "8"];
        all.extend_from_slice(&args);
        let o = halfway(&all);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
        assert!(!out.exists() && !png.exists());
    }
    for (args, expect) in [
        (["--part", "0/2"], "K must be between 1 and N"),
        (["--samples", "4..4"], "END must be above FIRST"),
    ] {
        let mut all = vec!["render", CORNELL, "--spp", "8", "-o", out.to_str().unwrap()];
        all.extend_from_slice(&args);
        let o = halfway(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}

/// A part killed mid-render (SIGKILL: no handler runs) leaves no file that merge
/// accepts: the output is written by renaming a finished temporary file.
#[test]
fn a_killed_part_leaves_nothing_merge_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.exr");
    let mut child = Command::new(env!("CARGO_BIN_EXE_halfway"))
        .args([
            "render",
            CORNELL,
            "--width",
            "64",
            "--height",
            "64",
            "--spp",
            "100000",
            "--integrator",
            "bdpt",
            "--part",
            "1/2",
            "-q",
            "-o",
            out.to_str().unwrap(),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the render ended before it was killed"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.exists(), "a killed part left its output");
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let p = e.unwrap().path();
        assert!(
            parts::read_part_header(&p).is_err(),
            "{} is left and reads as a part",
            p.display()
        );
    }
}

/// A damaged part is never a panic (merge reads files from other machines): cut short
/// anywhere, it is refused naming the file; with a byte changed anywhere, refused or
/// merged.
#[test]
fn damaged_parts_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = render_part(d, "good.exr", &["--part", "1/2"]);
    let other = render_part(d, "other.exr", &["--part", "2/2"]);
    let bytes = std::fs::read(&good).unwrap();
    let bad = d.join("bad.exr");
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut refused = 0;
    for k in 0..400 {
        let mut b = bytes.clone();
        if k < 200 {
            b.truncate((next() % bytes.len() as u64) as usize);
        } else {
            let at = (next() % bytes.len() as u64) as usize;
            b[at] ^= 1 + (next() % 255) as u8;
        }
        std::fs::write(&bad, &b).unwrap();
        let result = parts::read_part_header(&bad).and_then(|h| {
            let o = parts::read_part_header(&other)?;
            parts::merge(&[h, o], true)
        });
        match result {
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains("bad.exr"), "{e}");
            }
            Ok(m) => {
                assert!(
                    k >= 200,
                    "a part cut to {} of {} bytes merged",
                    b.len(),
                    bytes.len()
                );
                assert_eq!(m.pixels.len(), 16 * 16)
            }
        }
    }
    // Every cut is caught; a changed byte only where it breaks the header or the
    // compressed stream (a changed pixel value cannot be).
    assert!(refused > 200, "only {refused} of 400 refused");
}
