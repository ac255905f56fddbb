//! The Embree backend against the built-in BVH (run with `--features embree`).
#![cfg(feature = "embree")]

mod common;

use glam::{Vec2, Vec3};
use halfway::accel::bench::bumpy_sphere;
use halfway::accel::bvh::Bvh;
use halfway::accel::embree::{Device, EmbreeError, EmbreeOptions, EmbreeScene};
use halfway::accel::triangle::{self, RayShear};
use halfway::accel::{Backend, HitFilter, Ray, RayQuery};
use halfway::render::RenderSettings;
use halfway::sampling::uniform_sphere;
use halfway::scene::Geometry;
use std::sync::Arc;

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// How far inside its triangle a hit lies: the smallest barycentric. A ray through a
/// shared edge has one of them near 0 and may hit either neighbour.
fn edge_distance(u: f32, v: f32) -> f32 {
    u.min(v).min(1.0 - u - v)
}

fn compare_backends(name: &str, g: &Geometry, rays: usize, seed: u64) {
    compare_filtered(name, g, rays, seed, None);
}

/// Both backends with the same hit filter (or none) on the same random rays.
fn compare_filtered(
    name: &str,
    g: &Geometry,
    rays: usize,
    seed: u64,
    filter: Option<Arc<dyn HitFilter>>,
) -> Vec<(Ray, f32)> {
    let bvh = Bvh::build(g).with_filter(filter.clone());
    let embree =
        EmbreeScene::build_filtered(Device::new().unwrap(), g, EmbreeOptions::default(), filter)
            .unwrap();
    let mut shadow_rays = Vec::new();
    let b = g.bounds();
    let mut r = Rng(seed);
    let (mut hits, mut edge_ties, mut any_checked) = (0usize, 0usize, 0usize);
    for i in 0..rays {
        let o =
            b.min + (b.max - b.min) * Vec3::new(r.f(), r.f(), r.f()) * 1.2 - (b.max - b.min) * 0.1;
        let ray = Ray::new(o.into(), uniform_sphere(Vec2::new(r.f(), r.f())));
        let a = bvh.intersect(&ray, f32::INFINITY);
        let e = embree.intersect(&ray, f32::INFINITY);
        match (a, e) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                hits += 1;
                // Relative to the hit point's distance from the world origin, the scale of
                // the rounding in both tests (a hit close to a ray origin far from the
                // world origin has an absolute error set by the origin's coordinates).
                let scale = x.t.max(ray.origin.length());
                assert!(
                    (x.t - y.t).abs() <= 1e-5 * scale,
                    "{name}: ray {i}: distances {} vs {}",
                    x.t,
                    y.t
                );
                if x.prim != y.prim {
                    // Allowed only for a tie: the ray crosses an edge the two triangles
                    // share (a barycentric near 0), or two coincident surfaces (the
                    // built-in test hits Embree's triangle at the same distance too).
                    let at_edge = edge_distance(x.u, x.v).min(edge_distance(y.u, y.v)) < 1e-4;
                    let [p0, p1, p2] = g.triangle(y.prim);
                    let shear = RayShear::new(ray.origin.into(), ray.dir.into());
                    let coincident = triangle::intersect(&shear, p0, p1, p2, f32::INFINITY)
                        .is_some_and(|(t, _, _)| (t - x.t).abs() <= 1e-5 * scale);
                    assert!(
                        at_edge || coincident,
                        "{name}: ray {i}: triangles {} vs {} without a tie: {x:?} {y:?} {ray:?}",
                        x.prim,
                        y.prim
                    );
                    edge_ties += 1;
                }
            }
            _ => panic!("{name}: ray {i}: hit/miss differ: bvh {a:?}, embree {e:?}"),
        }
        if i % 4 == 0 {
            let t_max = r.f() * (b.max - b.min).length();
            assert_eq!(
                bvh.occluded(&ray, t_max),
                embree.occluded(&ray, t_max),
                "{name}: ray {i}: any-hit differs"
            );
            any_checked += 1;
            shadow_rays.push((ray, t_max));
        }
    }
    // The packet query (8 lanes per filter call) answers as the single rays do.
    let occluded = shadow_rays
        .iter()
        .filter(|(r, t)| bvh.occluded(r, *t))
        .count();
    assert_eq!(
        embree.occluded8(&shadow_rays) as usize,
        occluded,
        "{name}: rtcOccluded8 differs"
    );
    eprintln!("{name}: {rays} rays, {hits} hits, {edge_ties} ties, {any_checked} any-hit checks");
    assert!(hits > rays / 10, "{name}: too few hits to mean anything");
    shadow_rays
}

#[test]
fn backends_agree_on_a_million_rays() {
    let cornell = common::load("scenes/cornell-box/cornell-box.gltf").geometry;
    let furnace = common::load("scenes/furnace/furnace.gltf").geometry;
    compare_backends("cornell box", &cornell, 400_000, 1);
    compare_backends("furnace", &furnace, 200_000, 2);
    compare_backends("bumpy sphere 200k", &bumpy_sphere(200_000), 400_000, 3);
}

/// With the alpha test installed (a BLEND box and a MASK quad of checker holes in the
/// Cornell box) both backends make the same decisions: the stochastic one is a hash
/// of the ray and the triangle, so the answers must agree as without alpha. And the
/// filter does act: some rays that the unfiltered scene stops pass.
#[test]
fn backends_agree_with_the_alpha_test() {
    let scene = common::cornell_with_alpha();
    let filter: Arc<dyn HitFilter> =
        Arc::new(halfway::accel::alpha::AlphaTest::from_scene(&scene).expect("alpha materials"));
    let shadow = compare_filtered(
        "cornell box with alpha",
        &scene.geometry,
        300_000,
        4,
        Some(filter),
    );
    let plain = Bvh::build(&scene.geometry);
    let filtered = halfway::accel::build(&scene, Backend::Bvh).unwrap();
    let passed = shadow
        .iter()
        .filter(|(r, t)| plain.occluded(r, *t) && !filtered.query.occluded(r, *t))
        .count();
    eprintln!(
        "{passed} of {} shadow rays pass only through alpha",
        shadow.len()
    );
    // The rays start anywhere in (and around) the closed room, with random lengths:
    // only a few cross the box or the quad's holes before anything else (576 here).
    assert!(passed > shadow.len() / 500);
}

#[test]
fn same_render_with_both_backends_agrees_within_noise() {
    // Independent seeds, so the two images are independent estimates; their block
    // differences are judged against the sum of both variances.
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let run = |backend, seed| {
        let s = RenderSettings {
            spp: Some(64),
            seed,
            ..Default::default()
        };
        common::render_scene(&scene, 256, 256, &s, backend)
    };
    let a = run(Backend::Bvh, 21);
    let b = run(Backend::Embree, 22);
    let var: Vec<[f32; 3]> = a
        .variance
        .iter()
        .zip(&b.variance)
        .map(|(x, y)| [x[0] + y[0], x[1] + y[1], x[2] + y[2]])
        .collect();
    let z = common::block_z_scores(&a.pixels, &var, &b.pixels, 0.0, 256, 64);
    let limit = common::bonferroni_z(1e-3, z.len());
    let worst = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mean_sq = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
    eprintln!("max |z| {worst:.2} (limit {limit:.2}), mean z² {mean_sq:.3}");
    assert!(
        worst < limit,
        "backends differ by {worst:.2} standard errors"
    );
    assert!(mean_sq < 1.0 + 5.0 * (2.0 / z.len() as f64).sqrt());
}

#[test]
fn malformed_geometry_is_an_error_not_a_crash() {
    let tri = [[0u32, 1, 2]];
    let nan = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
    assert!(matches!(
        EmbreeScene::from_triangles(&nan, &tri),
        Err(EmbreeError::NonFiniteVertex { index: 1 })
    ));
    let inf = [Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::INFINITY, 0.0)];
    assert!(matches!(
        EmbreeScene::from_triangles(&inf, &tri),
        Err(EmbreeError::NonFiniteVertex { index: 2 })
    ));
    assert!(matches!(
        EmbreeScene::from_triangles(&[Vec3::ZERO; 3], &[]),
        Err(EmbreeError::NoTriangles)
    ));
    let bad = [[0u32, 1, 7]];
    assert!(matches!(
        EmbreeScene::from_triangles(&[Vec3::ZERO, Vec3::X, Vec3::Y], &bad),
        Err(EmbreeError::IndexOutOfRange { vertex: 7, .. })
    ));
    // A scene with no triangles at all is legal: every ray misses.
    let empty = EmbreeScene::build(
        Device::new().unwrap(),
        &Geometry::default(),
        EmbreeOptions::default(),
    )
    .unwrap();
    let ray = Ray::new(Vec3::ZERO.into(), Vec3::X.into());
    assert!(empty.intersect(&ray, f32::INFINITY).is_none() && !empty.occluded(&ray, 1.0));
}

#[test]
fn robust_mode_is_watertight_on_edges() {
    // The same edge-and-vertex rays as the BVH's watertightness test.
    let g = bumpy_sphere(20_000);
    let embree = EmbreeScene::build(Device::new().unwrap(), &g, EmbreeOptions::default()).unwrap();
    let mut r = Rng(7);
    let center = Vec3::new(1e-3, -2e-3, 3e-3);
    let mut leaks = [0usize; 4];
    for i in 0..200_000usize {
        let [a, b, c] = g.triangle(((i / 4) % g.triangle_count()) as u32);
        let target = match i % 4 {
            0 => a,
            1 => a + (b - a) * r.f(),
            2 => b + (c - b) * r.f(),
            _ => c + (a - c) * r.f(),
        };
        if embree
            .intersect(
                &Ray::new(center.into(), (target - center).into()),
                f32::INFINITY,
            )
            .is_none()
        {
            leaks[i % 4] += 1;
        }
    }
    // Measured: Embree 3.13's robust mode is watertight on edges but lets about 0.7%
    // of rays aimed exactly at a vertex through (the built-in BVH lets none through,
    // see tests/bvh.rs). Edges must be exact; vertex leaks are bounded and reported.
    eprintln!(
        "Embree robust mode: leaks at vertices {}, on edges {:?} (of 50000 each)",
        leaks[0],
        &leaks[1..]
    );
    assert_eq!(leaks[1..], [0; 3], "leaks on edges");
    assert!(
        leaks[0] < 50_000 / 100,
        "vertex leaks {} above 1%",
        leaks[0]
    );
}

#[test]
fn cli_uses_embree_by_default_and_reports_it() {
    let o = common::halfway(&["info", "scenes/cornell-box/cornell-box.gltf"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("backend      embree"));
}

/// The raw replay answers the recorded queries as the renderer's own queries did: the
/// same hits, closest-hit queries bounded by their own t_max included.
#[test]
fn raw_replay_answers_recorded_queries_as_the_render_did() {
    use halfway::accel::replay::RecordingQuery;
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let accel = halfway::accel::build(&scene, Backend::Embree).unwrap();
    let recorder = RecordingQuery::new(accel.query.as_ref(), 20_000);
    let camera = common::camera(&scene, 24, 24);
    let lights = halfway::lights::Lights::build(&scene);
    let ctx = halfway::integrator::RenderContext::new(&scene, &recorder, &lights, &camera);
    let settings = RenderSettings {
        spp: Some(8),
        integrator: halfway::integrator::IntegratorKind::Bdpt,
        threads: 1,
        ..RenderSettings::default()
    };
    let cancel = std::sync::atomic::AtomicBool::new(false);
    halfway::render::render(&ctx, &settings, &cancel, &|_| {}).unwrap();
    let (closest, any) = recorder.into_queries();
    assert_eq!((closest.len(), any.len()), (20_000, 20_000));
    let raw = EmbreeScene::build(
        Device::new().unwrap(),
        &scene.geometry,
        EmbreeOptions::default(),
    )
    .unwrap();
    let through = |rays: &[(Ray, f32)], any: bool| -> u32 {
        rays.iter()
            .map(|(r, t)| {
                if any {
                    accel.query.occluded(r, *t) as u32
                } else {
                    accel.query.intersect(r, *t).is_some() as u32
                }
            })
            .sum()
    };
    assert_eq!(raw.raw_loop(&closest, false), through(&closest, false));
    assert_eq!(raw.raw_loop(&any, true), through(&any, true));
    let rate = halfway::accel::replay::RawReplay::new(&scene.geometry)
        .unwrap()
        .rate(&closest, &any, 1);
    assert!(rate.closest > 0.0 && rate.any > 0.0);
    assert!(rate.mixed >= rate.closest.min(rate.any) && rate.mixed <= rate.closest.max(rate.any));
}

#[test]
fn bench_measures_the_renderer_against_raw_embree() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::command(&[
        "bench",
        "scenes/cornell-box/cornell-box.gltf",
        "--reference",
        "auto",
        "--reference-spp",
        "16",
        "--width",
        "24",
        "--spp",
        "4",
        "--integrators",
        "pt",
        "--repeats",
        "2",
        "--raw-embree",
        "--out",
    ])
    .arg(dir.path())
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("bench.json")).unwrap())
            .unwrap();
    let c = &json["raw_embree"][0];
    assert_eq!(c["config"], "pt/power");
    let share = c["share"].as_f64().unwrap();
    // The renderer does everything raw Embree does and more: it cannot be much faster.
    assert!(share > 0.0 && share < 1.5, "{share}");
    assert!(c["queries_replayed"]["closest"].as_u64().unwrap() > 1000);
    // One ratio per run, each against the replay made right after it.
    let per_run: Vec<f64> = c["share_per_run"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(per_run.len(), 2);
    assert!(per_run.iter().all(|&r| r > 0.0 && r < 1.5), "{per_run:?}");
    let median = c["share_per_run_median"].as_f64().unwrap();
    assert!((median - 0.5 * (per_run[0] + per_run[1])).abs() < 1e-12);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("| pt/power |")
            && table.contains("renderer / raw")
            && table.contains("each run / the replay after it"),
        "{table}"
    );
}
