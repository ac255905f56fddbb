//! The environment as an emitter: the white furnace under a uniform environment, for
//! every integrator and weighting; the escaped camera rays and `--background`; and
//! what choosing between the environment and the scene's own emitters does.

mod common;

use glam::Vec3A;
use halfway::accel::Backend;
use halfway::environment::Environment;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::RenderSettings;
use halfway::scene::Scene;

const WEIGHTS: [Weights; 4] = [
    Weights::Power,
    Weights::Balance,
    Weights::Nee,
    Weights::Paper,
];

/// `scenes/env-furnace` with every material white Lambertian, or (`glass`) its
/// sphere of rough white glass (roughness 0.3, ior 1.5) kept: under radiance 1 from
/// every direction, every pixel is 1.
fn white_furnace(glass: bool) -> Scene {
    let mut scene = common::load("scenes/env-furnace/env-furnace.gltf");
    let white = scene
        .materials
        .iter()
        .position(|m| m.name == "white")
        .expect("the white material");
    let white = scene.materials[white].clone();
    for m in &mut scene.materials {
        if !(glass && m.name == "rough white glass") {
            *m = white.clone();
        }
    }
    scene
}

/// Mean and standard error of the mean over the pixels of one render (every pixel
/// estimates the same value, so their spread gives the error).
fn pixel_mean(pixels: &[[f32; 3]]) -> (f64, f64) {
    let v: Vec<f64> = pixels.iter().map(|p| p[1] as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Every integrator and weighting renders the white furnace as 1: the mean over the
/// image within its standard error (Bonferroni over the configurations), and every
/// 8 × 8 block likewise, so that no strategy's share can be missing or doubled in one
/// part of the image (the background seen directly, the floor, the sphere).
#[test]
fn white_furnace_renders_one_everywhere() {
    furnace_renders_one(&white_furnace(false), "lambertian", false);
}

/// The same with a rough white dielectric: its single scattering off the microfacets
/// loses the light that bounces between them (without the lobe that returns it, the
/// image's mean is 1 to 1.5% low), through every strategy that reaches the glass.
#[test]
fn white_rough_glass_furnace_renders_one_everywhere() {
    furnace_renders_one(&white_furnace(true), "rough glass", true);
}

fn furnace_renders_one(scene: &Scene, name: &str, glass: bool) {
    let mut configs = Vec::new();
    for integrator in [IntegratorKind::Pt, IntegratorKind::Bdpt] {
        for w in WEIGHTS {
            configs.push((integrator, w));
        }
    }
    configs.push((IntegratorKind::Lt, Weights::Power));
    let (size, block) = (32usize, 8usize);
    let tests = configs.len() * (1 + (size / block) * (size / block));
    let z = common::bonferroni_z(1e-3, tests);
    common::with_environment(Environment::uniform(Vec3A::ONE), || {
        for (ci, &(integrator, weights)) in configs.iter().enumerate() {
            let settings = RenderSettings {
                // The paper's weights give the light walk's joins to the first eye
                // vertex most of the light on diffuse surfaces: noisier, more samples.
                // Through the glass every strategy is noisier (next-event estimation
                // alone meets its glossy lobe with uniform sky directions).
                spp: Some(match (integrator, weights, glass) {
                    (IntegratorKind::Lt, _, false) => 128,
                    (IntegratorKind::Lt, _, true) => 1024,
                    (_, Weights::Paper, false) => 64,
                    (_, Weights::Paper, true) => 256,
                    (_, Weights::Nee, true) => 256,
                    (_, _, false) => 8,
                    (_, _, true) => 32,
                }),
                integrator,
                weights,
                seed: 17 + ci as u32,
                ..Default::default()
            };
            let r = common::render_scene(scene, size as u32, size as u32, &settings, Backend::Bvh);
            let what = format!("{name}, {}/{}", integrator.name(), weights.name());
            let (mean, se) = pixel_mean(&r.pixels);
            eprintln!("{what}: {mean:.5} ± {se:.5}");
            assert!((mean - 1.0).abs() < z * se, "{what}: mean {mean} ± {se}");
            // The paper's weights put the light on joins whose 1/r² is heavy-tailed
            // (more samples barely narrow it): a weaker bound for them. Through the
            // rough glass they also join vertices on both sides of its surface, a
            // hair apart, and ignore the light vertex's lobe (docs/algorithm.md §3):
            // the variance is unbounded where the spheres touch the floor, most of
            // the light there comes in rare joins, and only the whole image's mean is
            // checked, within its standard error.
            let power = if weights == Weights::Paper || (weights == Weights::Nee && glass) {
                0.03
            } else {
                0.02
            };
            let unbounded = weights == Weights::Paper && glass;
            if unbounded {
                continue;
            }
            assert!(
                se < power,
                "{what}: the test has no power (standard error {se})"
            );
            for by in (0..size).step_by(block) {
                for bx in (0..size).step_by(block) {
                    let px: Vec<[f32; 3]> = (by..by + block)
                        .flat_map(|y| (bx..bx + block).map(move |x| (x, y)))
                        .map(|(x, y)| r.pixels[y * size + x])
                        .collect();
                    let (m, s) = pixel_mean(&px);
                    // A block of identical pixels (the background seen by path
                    // tracing: exactly 1) has no spread.
                    assert!(
                        (m - 1.0).abs() < z * s + 1e-5,
                        "{what}: block ({bx}, {by}): {m} ± {s}"
                    );
                }
            }
        }
    });
}

/// Under the sky with its hot sun, a camera ray that escapes sees the map itself:
/// with `pt` the background pixels are the map's radiance in their direction exactly
/// (one strategy, weight 1), and `lt` (which sees it only through its light walk's
/// joins to the camera) converges to the same.
#[test]
fn escaped_camera_rays_see_the_environment() {
    let scene = common::load("scenes/env-object/env-object.gltf");
    let sky = common::sky(0.0);
    let size = 32u32;
    let camera = common::camera(&scene, size, size);
    let accel = halfway::accel::build(&scene, Backend::Bvh).unwrap();
    common::with_environment(sky.clone(), || {
        let settings = RenderSettings {
            spp: Some(4),
            seed: 3,
            ..Default::default()
        };
        let r = common::render_scene(&scene, size, size, &settings, Backend::Bvh);
        let lt = RenderSettings {
            spp: Some(4096),
            integrator: IntegratorKind::Lt,
            seed: 4,
            ..Default::default()
        };
        let lt = common::render_scene(&scene, size, size, &lt, Backend::Bvh);
        let mut ratios = Vec::new();
        let mut background = 0;
        for y in 0..size {
            for x in 0..size {
                // A pixel whose every sample escapes (its corners do) and where the
                // map barely varies (its corners see within 5% of the centre's
                // radiance): its value is that radiance.
                let at = |dx: f32, dy: f32| {
                    camera.generate_ray(glam::Vec2::new(x as f32 + dx, y as f32 + dy))
                };
                let want = sky.radiance(at(0.5, 0.5).dir.normalize());
                let plain = [(0.0, 0.0), (0.999, 0.0), (0.0, 0.999), (0.999, 0.999)]
                    .iter()
                    .all(|&(dx, dy)| {
                        let ray = at(dx, dy);
                        let seen = sky.radiance(ray.dir.normalize());
                        accel.query.intersect(&ray, f32::INFINITY).is_none()
                            && (seen - want).abs().max_element() <= 0.05 * want.max_element()
                    });
                if !plain {
                    continue;
                }
                background += 1;
                let got = Vec3A::from_array(r.pixels[(y * size + x) as usize]);
                assert!(
                    (got - want).abs().max_element() <= 0.05 * want.max_element() + 1e-6,
                    "pixel ({x}, {y}): {got} vs {want}"
                );
                let i = (y * size + x) as usize;
                ratios.push(lt.pixels[i][1] as f64 / want.y as f64);
            }
        }
        assert!(background > 100, "only {background} background pixels");
        // Light tracing sees the sky only through its joins to the camera (1, 1): its
        // background pixels' ratio to the map's radiance averages 1, within the
        // spread of those ratios.
        let n = ratios.len() as f64;
        let mean = ratios.iter().sum::<f64>() / n;
        let se = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        assert!((mean - 1.0).abs() < 4.0 * se, "lt: {mean} ± {se}");
        assert!(se < 0.01, "lt: the test has no power ({se})");
    });
}

/// `--background`: a colour replaces what camera rays see and nothing else (the
/// furnace's objects still receive the environment), transparent shows black there.
#[test]
fn background_replaces_only_what_camera_rays_see() {
    use halfway::integrator::{Background, RenderContext};
    let scene = white_furnace(false);
    let size = 24u32;
    let camera = common::camera(&scene, size, size);
    let accel = halfway::accel::build(&scene, Backend::Bvh).unwrap();
    let lights =
        halfway::lights::Lights::with_environment(&scene, Some(Environment::uniform(Vec3A::ONE)));
    let render = |background, integrator| {
        let ctx = RenderContext::new(&scene, accel.query.as_ref(), &lights, &camera)
            .with_background(background);
        let settings = RenderSettings {
            spp: Some(8),
            integrator,
            seed: 9,
            ..Default::default()
        };
        halfway::render::render(&ctx, &settings, &Default::default(), &|_| {})
            .unwrap()
            .pixels
    };
    for integrator in [IntegratorKind::Pt, IntegratorKind::Bdpt, IntegratorKind::Lt] {
        let red = render(Background::Color(Vec3A::new(1.0, 0.0, 0.0)), integrator);
        let clear = render(Background::Transparent, integrator);
        let (mut sky, mut object) = (0, 0);
        let (mut red_object, mut clear_object) = (0.0f64, 0.0f64);
        for y in 0..size {
            for x in 0..size {
                let i = (y * size + x) as usize;
                let ray = camera.generate_ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                let hit = accel.query.intersect(&ray, f32::INFINITY).is_some();
                let corners_agree = [(0.0, 0.0), (0.999, 0.999), (0.0, 0.999), (0.999, 0.0)]
                    .iter()
                    .all(|&(dx, dy)| {
                        let r = camera.generate_ray(glam::Vec2::new(x as f32 + dx, y as f32 + dy));
                        accel.query.intersect(&r, f32::INFINITY).is_some() == hit
                    });
                if !corners_agree {
                    continue;
                }
                if hit {
                    // The object is lit as before: red and transparent agree on it
                    // to within noise (both near 1 in green, which red leaves).
                    object += 1;
                    red_object += red[i][1] as f64;
                    clear_object += clear[i][1] as f64;
                } else {
                    sky += 1;
                    assert_eq!(red[i], [1.0, 0.0, 0.0], "{integrator:?} ({x}, {y})");
                    assert_eq!(clear[i], [0.0, 0.0, 0.0], "{integrator:?} ({x}, {y})");
                }
            }
        }
        assert!(sky > 50 && object > 50, "{integrator:?}: {sky} {object}");
        // The objects are lit by the environment as before (the furnace's 1, within
        // the noise of a few samples).
        for mean in [red_object / object as f64, clear_object / object as f64] {
            assert!(
                (mean - 1.0).abs() < 0.15,
                "{integrator:?}: objects at {mean}"
            );
        }
    }
}

/// The emitters at infinity get half the choices beside the scene's own, whatever
/// the scene's size; alone, they get all of them.
#[test]
fn the_environment_gets_a_fixed_share_of_emitter_choices() {
    use halfway::lights::{Lights, INFINITE_SHARE};
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let lights = Lights::with_environment(&scene, Some(Environment::uniform(Vec3A::ONE)));
    let k = lights.environment_emitter().expect("the environment emits");
    assert!(
        (lights.pmf(k) - INFINITE_SHARE).abs() < 1e-6,
        "{}",
        lights.pmf(k)
    );
    // By power alone, the sky's share is its flux through the disk against the
    // ceiling light's: more than half in the Cornell box, and growing with the scene.
    let by_power = halfway::lights::Lights::with_choice(
        &scene,
        Some(Environment::uniform(Vec3A::ONE)),
        halfway::lights::LightChoice::Power,
    );
    let env_power = {
        let r = by_power.disk.radius as f64;
        std::f64::consts::PI * r * r * std::f64::consts::PI
    };
    let want = env_power / (env_power + by_power.total_power);
    let got = by_power.pmf(k) as f64;
    assert!((got - want).abs() < 1e-4 && got > 0.5, "{got} vs {want}");
    let furnace = white_furnace(false);
    let lights = Lights::with_environment(&furnace, Some(Environment::uniform(Vec3A::ONE)));
    let k = lights.environment_emitter().unwrap();
    assert_eq!(lights.pmf(k), 1.0);
}
