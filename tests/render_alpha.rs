//! Alpha (`alphaMode` MASK and BLEND) on rendered results.
//!
//! - Closed form: a camera looks at an emitter of radiance Le through a black,
//!   non-reflecting plane in three strips: BLEND with α = 0.3 (the camera sees
//!   0.7·Le), MASK with α = 0.4 below its cutoff 0.5 (a hole: Le) and MASK with
//!   α = 0.6 (opaque: 0). The emitter is BLEND with α = 0.5, which halves all three.
//!   `pt`, `lt` and `bdpt` must give it per block within noise; with alpha ignored
//!   every pixel would be 0, and with the emitter's coverage ignored where light
//!   sampling picks a point, `lt` would be twice too bright.
//! - Blender's corpus files: the MASK plane's cut-outs and the BLEND plane's
//!   texture alpha reproduce the coverage predicted texel by texel.

mod common;

use glam::{Mat4, Vec3, Vec4};
use halfway::accel::Backend;
use halfway::integrator::IntegratorKind;
use halfway::render::RenderSettings;
use halfway::scene::{AlphaMode, CameraDesc, LoadOptions, Material, Projection, Scene};
use halfway::stats::student_t_quantile;

const SIZE: u32 = 24;

/// The strips' (mode, α) from left to right, and what each lets through.
const STRIPS: [(AlphaMode, f32, f64); 3] = [
    (AlphaMode::Blend, 0.3, 0.7),
    (AlphaMode::Mask, 0.4, 1.0),
    (AlphaMode::Mask, 0.6, 0.0),
];

/// The emitter is itself blended: a ray that reaches it stops with probability
/// 0.5, and a point that light sampling picks on it emits half its radiance.
const EMITTER_ALPHA: f32 = 0.5;

fn strips_scene() -> Scene {
    let mut s = Scene::empty("alpha strips");
    s.materials.push(Material {
        name: "emitter".into(),
        base_color: Vec4::new(0.0, 0.0, 0.0, EMITTER_ALPHA),
        emissive: Vec3::ONE,
        alpha_mode: AlphaMode::Blend,
        ..Default::default()
    });
    let v = Vec3::new;
    common::add_triangles(
        &mut s,
        "emitter",
        &[
            [v(-4.0, -4.0, -2.0), v(4.0, -4.0, -2.0), v(4.0, 4.0, -2.0)],
            [v(-4.0, -4.0, -2.0), v(4.0, 4.0, -2.0), v(-4.0, 4.0, -2.0)],
        ],
        0,
    );
    // The camera sees x ∈ [−1.5, 1.5] at z = 0; each strip is one third of it.
    for (i, (mode, alpha, _)) in STRIPS.into_iter().enumerate() {
        s.materials.push(Material {
            name: format!("strip {i}"),
            base_color: Vec4::new(0.0, 0.0, 0.0, alpha),
            metallic: 0.0,
            specular: 0.0,
            alpha_mode: mode,
            alpha_cutoff: 0.5,
            double_sided: true,
            ..Default::default()
        });
        let (x0, x1) = (-1.5 + i as f32, -0.5 + i as f32);
        let (x0, x1) = (
            if i == 0 { -4.0 } else { x0 },
            if i == 2 { 4.0 } else { x1 },
        );
        common::add_triangles(
            &mut s,
            "strip",
            &[
                [v(x0, -4.0, 0.0), v(x1, -4.0, 0.0), v(x1, 4.0, 0.0)],
                [v(x0, -4.0, 0.0), v(x1, 4.0, 0.0), v(x0, 4.0, 0.0)],
            ],
            i as u32 + 1,
        );
    }
    // From z = 5 a field of view of 2·atan(1.5/5) spans x ∈ [−1.5, 1.5] at z = 0.
    s.cameras.push(CameraDesc {
        name: "front".into(),
        projection: Projection::Perspective {
            yfov: 2.0 * (1.5f32 / 5.0).atan(),
            aspect: Some(1.0),
        },
        transform: Mat4::from_translation(v(0.0, 0.0, 5.0)),
    });
    s
}

#[test]
fn strips_pass_the_fraction_their_alpha_leaves() {
    let s = strips_scene();
    let n = SIZE as usize;
    // Each pixel column lies in one strip: SIZE is a multiple of 3.
    let expected: Vec<f64> = (0..n * n)
        .map(|i| STRIPS[(i % n) / (n / 3)].2 * EMITTER_ALPHA as f64)
        .collect();
    let (k, block) = (12u32, 4usize);
    let integrators = [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt];
    let tests = integrators.len() * (n / block) * (n / block);
    let limit = student_t_quantile(1e-3 / tests as f64, (k - 1) as f64);
    for (ii, integrator) in integrators.into_iter().enumerate() {
        let runs = common::render_runs(&s, SIZE, k, |i| RenderSettings {
            spp: Some(16),
            integrator,
            seed: 100 * ii as u32 + i,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        let mut strip_means = [0.0f64; 3];
        for (bi, (e, m, se)) in common::blocks_against_exact(&runs, 0, &expected, n, block)
            .into_iter()
            .enumerate()
        {
            strip_means[(bi % (n / block)) / (n / block / 3)] += m / (n / block * 2) as f64;
            // The exact 0 and Le strips have no noise at all: any difference fails.
            let t = if se > 0.0 {
                (m - e) / se
            } else if (m - e).abs() < 1e-6 {
                0.0
            } else {
                f64::INFINITY
            };
            worst = worst.max(t.abs());
        }
        eprintln!(
            "alpha strips, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2}); strip means {strip_means:.4?}"
        );
        assert!(worst < limit, "{integrator:?}: |t| {worst:.2}");
    }
}

/// Per pixel of an N² render with the first hit only: the mean over an 8 × 8 grid of
/// camera rays of `f` at what the ray sees first once alpha is applied, predicted
/// from the geometry without the alpha test and the coverage of each hit.
fn predicted(scene: &Scene, n: u32, emitted: impl Fn(u32) -> f32) -> Vec<f32> {
    let camera = common::camera(scene, n, n);
    let plain =
        halfway::accel::build_geometry(&scene.geometry, Backend::Bvh, None).expect("backend");
    let mut out = Vec::new();
    for y in 0..n {
        for x in 0..n {
            let mut sum = 0.0;
            for raster in common::pixel_grid(x, y, 8) {
                let mut ray = camera.generate_ray(raster);
                // Walk through the surfaces in order, each passed with 1 − coverage.
                let mut through = 1.0;
                for _ in 0..8 {
                    let Some(hit) = plain.query.intersect(&ray, f32::INFINITY) else {
                        break;
                    };
                    let sh = halfway::shading::surface_hit(scene, &hit);
                    let c = halfway::shading::coverage(scene, &sh);
                    sum += through * c * emitted(sh.material);
                    through *= 1.0 - c;
                    ray = halfway::shading::spawn_ray(sh.p, sh.ng, ray.dir, sh.scale);
                }
            }
            out.push(sum / 64.0);
        }
    }
    out
}

/// Renders the scene with the first hit only, and returns the red channel and the
/// squared errors against `with` and `without` (predictions with and without alpha).
fn first_hit_errors(scene: &Scene, n: u32, with: &[f32], without: &[f32]) -> (f64, f64) {
    let settings = RenderSettings {
        spp: Some(256),
        max_depth: Some(0),
        ..Default::default()
    };
    #[allow(unused_mut)]
    let mut backends = vec![Backend::Bvh];
    #[cfg(feature = "embree")]
    backends.push(Backend::Embree);
    let mut errors = (0.0, 0.0);
    for backend in backends {
        let r = common::render_scene(scene, n, n, &settings, backend);
        let (mut e_with, mut e_without) = (0.0f64, 0.0f64);
        for (i, px) in r.pixels.iter().enumerate() {
            e_with += (px[0] as f64 - with[i] as f64).powi(2);
            e_without += (px[0] as f64 - without[i] as f64).powi(2);
        }
        eprintln!(
            "{}: {backend:?}: squared error {e_with:.4} against the prediction with alpha, {e_without:.4} without",
            scene.source.display()
        );
        // The error left is the render's noise (a blended pixel's variance is
        // α(1 − α)/256 at 256 samples) and the prediction's 8 × 8 quadrature.
        assert!(e_with < 0.1 * e_without, "{e_with} vs {e_without}");
        errors = (e_with, e_without);
    }
    errors
}

/// Blender's MASK plane (cutoff 0.42, a texture whose alpha is 0 over two thirds of
/// it), made to emit white and seen from above: the cut-outs show the black
/// background, where a renderer ignoring alpha shows the whole plane.
#[test]
fn mask_cut_outs_show_the_background() {
    let path =
        common::root().join("tests/corpus/blender-roundtrip/01_alpha_mask/01_alpha_mask.gltf");
    let mut scene = halfway::scene::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(scene.materials[0].alpha_mode, AlphaMode::Mask);
    scene.materials[0].emissive = Vec3::ONE;
    scene.cameras = vec![CameraDesc {
        name: "above".into(),
        projection: Projection::Perspective {
            yfov: 0.8,
            aspect: Some(1.0),
        },
        transform: Mat4::look_at_rh(Vec3::new(0.0, 2.5, 0.0), Vec3::ZERO, Vec3::Z).inverse(),
    }];
    const N: u32 = 48;
    let with = predicted(&scene, N, |_| 1.0);
    let mut opaque = scene.clone();
    opaque.materials[0].alpha_mode = AlphaMode::Opaque;
    let without = predicted(&opaque, N, |_| 1.0);
    let holes = with
        .iter()
        .zip(&without)
        .filter(|(w, o)| **w < 0.5 * **o)
        .count();
    assert!(
        holes > (N * N / 10) as usize,
        "only {holes} pixels are cut out"
    );
    first_hit_errors(&scene, N, &with, &without);
}

/// Blender's BLEND plane (its texture's alpha 191/255) in front of the cube, with the
/// cube made to emit white and the plane not: seen by the first hit only, the cube
/// shows through the plane at 1 − α.
#[test]
fn blend_plane_shows_the_cube_through_it() {
    let path =
        common::root().join("tests/corpus/blender-roundtrip/01_alpha_blend/01_alpha_blend.gltf");
    let mut scene = halfway::scene::load(&path, &LoadOptions::default()).unwrap();
    let plane = scene
        .materials
        .iter()
        .position(|m| m.alpha_mode == AlphaMode::Blend)
        .expect("a BLEND material") as u32;
    for (i, m) in scene.materials.iter_mut().enumerate() {
        if i as u32 != plane {
            m.emissive = Vec3::ONE;
            m.double_sided = true;
        }
    }
    // Seen from beyond the plane, looking at the cube through it.
    scene.cameras = vec![CameraDesc {
        name: "behind the plane".into(),
        projection: Projection::Perspective {
            yfov: 0.45,
            aspect: Some(1.0),
        },
        transform: Mat4::look_at_rh(Vec3::splat(6.0), Vec3::ZERO, Vec3::Y).inverse(),
    }];
    const N: u32 = 48;
    let emitted = |m: u32| if m == plane { 0.0 } else { 1.0 };
    let with = predicted(&scene, N, emitted);
    let mut opaque = scene.clone();
    opaque.materials[plane as usize].alpha_mode = AlphaMode::Opaque;
    let without = predicted(&opaque, N, emitted);
    let veiled = with
        .iter()
        .zip(&without)
        .filter(|(w, o)| (**w - **o).abs() > 0.1)
        .count();
    assert!(
        veiled > (N * N / 20) as usize,
        "the plane covers only {veiled} pixels"
    );
    first_hit_errors(&scene, N, &with, &without);
}
