//! Thin-lens depth of field against a closed form: a square emitter of radiance 1 on
//! a black background, out of focus. Each pixel sees the emitter through the part
//! of the lens from which the line towards the pixel's point on the focal plane
//! crosses the square: its value is that part's fraction of the lens area, averaged
//! over the pixel. The test integrates it by quadrature (lens and pixel, with the
//! plane intersected analytically, no renderer code), then judges `pt` (eye rays from
//! lens points) and `lt` (light vertices joined to lens points sampled for them) per
//! block within noise. A pinhole would render the square sharp: its blurred border
//! is where a camera join that ignored the lens would fail.

mod common;

use glam::{Mat4, Vec2, Vec3, Vec4};
use halfway::integrator::IntegratorKind;
use halfway::render::RenderSettings;
use halfway::scene::{CameraDesc, Material, Projection, Scene};
use halfway::stats::student_t_quantile;

const SIZE: u32 = 32;
const APERTURE: f32 = 0.4;
const FOCUS: f32 = 2.0;
/// The emitter: the square |x|, |y| ≤ HALF in the plane z = −DEPTH (the camera sits
/// at the origin and looks down −z).
const DEPTH: f32 = 4.0;
const HALF: f32 = 0.5;

fn scene() -> Scene {
    let mut s = Scene::empty("defocused square");
    s.materials.push(Material {
        name: "emitter".into(),
        base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
        emissive: Vec3::ONE,
        ..Default::default()
    });
    let (h, z) = (HALF, -DEPTH);
    let v = Vec3::new;
    common::add_triangles(
        &mut s,
        "emitter",
        &[
            [v(-h, -h, z), v(h, -h, z), v(h, h, z)],
            [v(-h, -h, z), v(h, h, z), v(-h, h, z)],
        ],
        0,
    );
    s.cameras.push(CameraDesc {
        name: "front".into(),
        projection: Projection::Perspective {
            yfov: 0.5,
            aspect: Some(1.0),
        },
        transform: Mat4::IDENTITY,
    });
    s
}

/// The closed form per pixel, by quadrature: 8 × 8 points per pixel, 24 × 24 strata
/// of the lens square mapped onto the disk (concentric), each line intersected with
/// the emitter's plane by hand.
fn expected(scene: &Scene) -> Vec<f64> {
    let camera = common::camera(scene, SIZE, SIZE);
    let (np, nl) = (8usize, 24usize);
    let mut out = Vec::new();
    for y in 0..SIZE {
        for x in 0..SIZE {
            let mut hits = 0usize;
            for raster in common::pixel_grid(x, y, np as u32) {
                // The pinhole ray's point on the focal plane z = −FOCUS.
                let chief = camera.generate_ray(raster);
                let focal = chief.origin + chief.dir * (FOCUS / -chief.dir.z);
                for k in 0..nl * nl {
                    let u = Vec2::new((k % nl) as f32 + 0.5, (k / nl) as f32 + 0.5) / nl as f32;
                    let d = halfway::sampling::concentric_disk(u) * (0.5 * APERTURE);
                    let lens = glam::Vec3A::new(d.x, d.y, 0.0);
                    let dir = focal - lens;
                    let p = lens + dir * (DEPTH / -dir.z);
                    if p.x.abs() <= HALF && p.y.abs() <= HALF {
                        hits += 1;
                    }
                }
            }
            out.push(hits as f64 / (np * np * nl * nl) as f64);
        }
    }
    out
}

#[test]
fn a_defocused_square_blurs_as_the_lens_predicts() {
    let s = scene();
    let exact = common::with_lens(APERTURE, FOCUS, || expected(&s));
    // The blur is there: a pinhole's sharp square is half-covered only at its edge
    // pixels, the lens spreads partial coverage over a band several pixels wide.
    let partial = exact.iter().filter(|&&e| e > 0.02 && e < 0.98).count();
    assert!(partial > 150, "only {partial} partly covered pixels");
    let (k, block) = (16u32, 4usize);
    let n = SIZE as usize;
    let integrators = [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt];
    let tests = integrators.len() * (n / block) * (n / block);
    let limit = student_t_quantile(1e-3 / tests as f64, (k - 1) as f64);
    for (ii, integrator) in integrators.into_iter().enumerate() {
        let runs = common::with_lens(APERTURE, FOCUS, || {
            common::render_runs(&s, SIZE, k, |i| RenderSettings {
                spp: Some(32),
                integrator,
                seed: 100 * ii as u32 + i,
                ..Default::default()
            })
        });
        let mut worst = 0.0f64;
        for (e, m, se) in common::blocks_against_exact(&runs, 0, &exact, n, block) {
            // The quadrature's own error (24² lens strata on a smooth edge): 10⁻³.
            let t = (m - e) / (se * se + 1e-6).sqrt();
            worst = worst.max(t.abs());
        }
        eprintln!("defocused square, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2})");
        assert!(worst < limit, "{integrator:?}: |t| {worst:.2}");
    }
}
