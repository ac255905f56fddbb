//! Stress: hostile geometry and lighting added to the public scene. Every case renders
//! with `pt`, `lt` and `bdpt` without NaN/Inf pixels and without samples rejected as
//! NaN/Inf at the source (`common::render_scene` asserts both); the cases that have an
//! exact counterpart are compared with it:
//! - emission scaled by 10⁸ or 10⁻⁸ renders the original image times that factor
//!   (same seed: the same paths, so equal to rounding);
//! - a camera inside a closed opaque box sees exactly nothing. This found a leak in
//!   `bdpt`: a join between the two sides of one zero-thickness wall runs within its
//!   plane, the sign of the join's direction against the normal is rounding noise,
//!   and the shadow ray's ends were offset by it, to the far side (about 10⁻¹⁷ of
//!   light per pixel through the walls; fixed by offsetting opaque ends to the side
//!   they were reached from, `Vertex::offset_side`).

mod common;

use glam::{Mat4, Vec3, Vec4};
use halfway::accel::Backend;
use halfway::integrator::IntegratorKind;
use halfway::render::{RenderResult, RenderSettings};
use halfway::scene::{Material, PunctualKind, PunctualLight, Scene};

const SIZE: u32 = 32;
const INTEGRATORS: [IntegratorKind; 3] =
    [IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt];

fn cornell() -> Scene {
    common::load("scenes/cornell-box/cornell-box.gltf")
}

fn render(scene: &Scene, integrator: IntegratorKind, spp: u32) -> RenderResult {
    let s = RenderSettings {
        spp: Some(spp),
        integrator,
        seed: 11,
        ..Default::default()
    };
    common::render_scene(scene, SIZE, SIZE, &s, Backend::Bvh)
}

fn add_material(scene: &mut Scene, m: Material) -> u32 {
    scene.materials.push(m);
    scene.materials.len() as u32 - 1
}

fn diffuse(c: f32) -> Material {
    Material {
        name: "stress diffuse".into(),
        base_color: Vec4::new(c, c, c, 1.0),
        metallic: 0.0,
        ..Default::default()
    }
}

fn emitter(radiance: f32) -> Material {
    Material {
        emissive: Vec3::splat(radiance),
        ..diffuse(0.5)
    }
}

/// The hostile variants: (name, scene).
fn hostile_scenes() -> Vec<(&'static str, Scene)> {
    let mut out = Vec::new();

    // Slivers: 300 needles 1 long and 1e-6 wide, across the room.
    let mut s = cornell();
    let m = add_material(&mut s, diffuse(0.7));
    let tris: Vec<[Vec3; 3]> = (0..300)
        .map(|i| {
            let f = i as f32 / 300.0;
            let a = Vec3::new(
                -0.9 + 1.8 * f,
                0.05 + 1.8 * (f * 7.3).fract(),
                -0.8 + 1.6 * (f * 3.7).fract(),
            );
            let dir =
                Vec3::new((f * 11.0).sin(), (f * 5.0).cos(), (f * 13.0).sin()).normalize() * 0.5;
            [a, a + dir, a + dir + Vec3::new(1e-6, 0.0, 1e-6)]
        })
        .collect();
    common::add_triangles(&mut s, "slivers", &tris, m);
    out.push(("sliver triangles", s));

    // Emitters of near-zero area, one extremely bright, next to a very dim large one.
    let mut s = cornell();
    let bright = add_material(&mut s, emitter(1e8));
    let dim = add_material(&mut s, emitter(1e-8));
    // Over the open floor, facing down: 1.6 W against the ceiling light's 7.8 W.
    let c = Vec3::new(-0.3, 1.5, 0.5);
    common::add_triangles(
        &mut s,
        "tiny bright emitter",
        &[[
            c,
            c + Vec3::new(1e-4, 0.0, 0.0),
            c + Vec3::new(0.0, 0.0, 1e-4),
        ]],
        bright,
    );
    let d = Vec3::new(-0.8, 0.2, -0.5);
    common::add_triangles(
        &mut s,
        "huge dim emitter",
        &[[
            d,
            d + Vec3::new(0.6, 0.0, 0.0),
            d + Vec3::new(0.0, 0.6, 0.0),
        ]],
        dim,
    );
    out.push(("emitters of 1e8 (area 5e-9) and 1e-8 (area 0.18)", s));

    // Coincident and overlapping surfaces: the floor twice with another material, and
    // a quad crossing the short box.
    let mut s = cornell();
    let m = add_material(&mut s, diffuse(0.2));
    let y = s.geometry.bounds().min.y;
    let (a, b, c2, e) = (
        Vec3::new(-1.0, y, -1.0),
        Vec3::new(1.0, y, -1.0),
        Vec3::new(1.0, y, 1.0),
        Vec3::new(-1.0, y, 1.0),
    );
    common::add_triangles(&mut s, "coincident floor", &[[a, c2, b], [a, e, c2]], m);
    let (p, q) = (Vec3::new(0.0, 0.0, -0.2), Vec3::new(0.8, 0.9, 0.6));
    common::add_triangles(
        &mut s,
        "overlapping quad",
        &[
            [p, Vec3::new(q.x, p.y, q.z), q],
            [p, q, Vec3::new(p.x, q.y, p.z)],
        ],
        m,
    );
    out.push(("coincident and overlapping surfaces", s));

    // Inverted and inconsistent normals: every triangle but the light's wound
    // backwards (the light would face away), smooth vertex normals pointing every way.
    let mut s = cornell();
    let materials = s.materials.clone();
    for mesh in &mut s.meshes {
        if mesh
            .triangle_material
            .iter()
            .any(|&m| materials[m as usize].is_emissive())
        {
            continue;
        }
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
        let n = mesh.positions.len();
        mesh.normals = Some(
            (0..n)
                .map(|i| Vec3::new((i as f32 * 1.7).sin(), (i as f32 * 2.3).cos(), 0.3).normalize())
                .collect(),
        );
        mesh.triangle_smooth = vec![true; mesh.indices.len()];
    }
    s.geometry = halfway::scene::flatten(&s.meshes, &s.instances);
    out.push(("inverted winding, inconsistent vertex normals", s));

    // A point light exactly on the floor, and a spot light inside the tall box's wall.
    let mut s = cornell();
    let y = s.geometry.bounds().min.y;
    s.punctual_lights.push(PunctualLight {
        name: "on the floor".into(),
        kind: PunctualKind::Point,
        position: Vec3::new(-0.4, y, 0.4),
        direction: -Vec3::Z,
        intensity: Vec3::splat(2.0),
        range: None,
    });
    out.push(("point light on a surface", s));

    // Long specular chains: two facing near-perfect mirrors the camera looks between.
    let mut s = cornell();
    let mirror = add_material(
        &mut s,
        Material {
            name: "stress mirror".into(),
            base_color: Vec4::new(0.97, 0.97, 0.97, 1.0),
            metallic: 1.0,
            roughness: 0.0,
            ..Default::default()
        },
    );
    for x in [-0.95f32, 0.95] {
        let quad = |z0: f32, z1: f32| {
            [
                [
                    Vec3::new(x, 0.1, z0),
                    Vec3::new(x, 1.9, z0),
                    Vec3::new(x, 1.9, z1),
                ],
                [
                    Vec3::new(x, 0.1, z0),
                    Vec3::new(x, 1.9, z1),
                    Vec3::new(x, 0.1, z1),
                ],
            ]
        };
        common::add_triangles(&mut s, "facing mirror", &quad(-0.9, 0.9), mirror);
    }
    out.push(("facing mirrors (chains of dozens of bounces)", s));

    // A normal map pointing every way, half of its texels below the surface, on every
    // wall and box.
    let mut s = cornell();
    let texels = (0..64 * 64u32)
        .map(|i| {
            let h =
                |k: u32| (halfway::sampler::hash32(i * 3 + k) as f32 / u32::MAX as f32) * 2.0 - 1.0;
            common::encode_normal(Vec3::new(h(0), h(1), h(2)).normalize_or(Vec3::Z))
        })
        .collect();
    common::with_normal_map(&mut s, 64, texels, 3.0);
    out.push(("normal map pointing every way, half below the surface", s));

    // Zero-area and near-zero-area emitters: collinear corners, one point three
    // times, and triangles of area 5·10⁻³¹ (radiance 10³⁰: 1.6 W, as bright as a small
    // lamp) and 5·10⁻⁴¹ (a denormal area, radiance 10³⁸), all facing down near the
    // ceiling. Their coordinates sit near x = z = 0, where f32 resolves such sizes.
    let mut s = cornell();
    let zero = add_material(&mut s, emitter(1.0));
    let near_point = add_material(&mut s, emitter(1e30));
    let denormal = add_material(&mut s, emitter(1e38));
    let a = Vec3::new(0.0, 1.5, 0.0);
    common::add_triangles(
        &mut s,
        "zero-area emitters",
        &[
            [
                a,
                a + Vec3::new(0.2, 0.0, 0.0),
                a + Vec3::new(0.4, 0.0, 0.0),
            ],
            [a, a, a],
        ],
        zero,
    );
    for (size, m) in [(1e-15f32, near_point), (1e-20, denormal)] {
        common::add_triangles(
            &mut s,
            "near-zero-area emitter",
            &[[
                a,
                a + Vec3::new(size, 0.0, 0.0),
                a + Vec3::new(0.0, 0.0, size),
            ]],
            m,
        );
    }
    out.push((
        "emitters of area 0, 5e-31 (radiance 1e30) and 5e-41 (1e38)",
        s,
    ));

    // A long glass chain: twelve glass slabs (24 refracting interfaces) and six
    // thin-walled sheets across the middle of the view.
    let mut s = cornell();
    let glass = add_material(&mut s, glass_material(1.5, true));
    let sheet = add_material(&mut s, glass_material(1.5, false));
    for k in 0..12 {
        let z = 0.6 - 0.08 * k as f32;
        common::add_box(
            &mut s,
            Vec3::new(-0.5, 0.4, z - 0.03),
            Vec3::new(0.5, 1.4, z),
            glass,
        );
    }
    for k in 0..6 {
        let z = -0.45 - 0.06 * k as f32;
        common::add_triangles(
            &mut s,
            "glass sheet",
            &quad_z(-0.45, 0.3, 0.45, 1.5, z),
            sheet,
        );
    }
    out.push(("glass chain: 12 slabs and 6 sheets (30+ interfaces)", s));
    out
}

fn glass_material(ior: f32, volume: bool) -> Material {
    Material {
        name: "stress glass".into(),
        base_color: Vec4::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        ior,
        thickness: if volume { 1.0 } else { 0.0 },
        ..Default::default()
    }
}

/// Two triangles in the plane z, facing +z, spanning [x0, x1] × [y0, y1].
fn quad_z(x0: f32, y0: f32, x1: f32, y1: f32, z: f32) -> [[Vec3; 3]; 2] {
    let v = |x, y| Vec3::new(x, y, z);
    [
        [v(x0, y0), v(x1, y0), v(x1, y1)],
        [v(x0, y0), v(x1, y1), v(x0, y1)],
    ]
}

#[test]
fn hostile_scenes_render_without_nan() {
    for (name, scene) in hostile_scenes() {
        for integrator in INTEGRATORS {
            let r = render(&scene, integrator, 8);
            let mean: f64 = r.pixels.iter().flatten().map(|&v| v as f64).sum::<f64>()
                / (3 * r.pixels.len()) as f64;
            eprintln!("{name}, {integrator:?}: mean {mean:.4}");
            assert!(
                mean.is_finite() && mean > 0.0,
                "{name}, {integrator:?}: mean {mean}"
            );
        }
    }
}

#[test]
fn scaled_emission_scales_the_image() {
    let base = cornell();
    for factor in [1e8f32, 1e-8] {
        let mut s = cornell();
        for m in &mut s.materials {
            m.emissive *= factor;
        }
        for integrator in INTEGRATORS {
            let a = render(&base, integrator, 4);
            let b = render(&s, integrator, 4);
            let mut worst = 0.0f64;
            for (pa, pb) in a.pixels.iter().zip(&b.pixels) {
                for c in 0..3 {
                    let (x, y) = (pa[c] as f64, pb[c] as f64 / factor as f64);
                    worst = worst.max((x - y).abs() / x.abs().max(1e-3));
                }
            }
            assert!(
                worst < 1e-4,
                "×{factor:e}, {integrator:?}: relative difference {worst:e}"
            );
        }
    }
}

#[test]
fn camera_inside_a_closed_box_sees_nothing() {
    // The tall box is closed and opaque; from its centre no light reaches the camera.
    let mut s = cornell();
    let inst = s
        .instances
        .iter()
        .position(|i| i.node_name == "tall_box")
        .expect("tall box");
    let mesh = &s.meshes[s.instances[inst].mesh as usize];
    let t = s.instances[inst].transform;
    let (lo, hi) = mesh.positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| {
            let w = t.transform_point3(*p);
            (lo.min(w), hi.max(w))
        },
    );
    let centre = 0.5 * (lo + hi);
    s.cameras[0].transform = Mat4::from_translation(centre);
    for integrator in INTEGRATORS {
        let r = render(&s, integrator, 8);
        assert!(
            r.pixels.iter().flatten().all(|&v| v == 0.0),
            "{integrator:?}: light inside the closed box"
        );
    }
    // The same with every surface normal-mapped, most texels pointing below it: a
    // shading normal must not let light through the wall.
    let texels = (0..16 * 16u32)
        .map(|i| {
            let a = i as f32 * 0.7;
            common::encode_normal(Vec3::new(a.cos(), a.sin(), -0.6).normalize())
        })
        .collect();
    common::with_normal_map(&mut s, 16, texels, 5.0);
    for integrator in INTEGRATORS {
        let r = render(&s, integrator, 8);
        assert!(
            r.pixels.iter().flatten().all(|&v| v == 0.0),
            "{integrator:?}: light through normal-mapped walls"
        );
    }
}

/// The normal-map guard: a texel pointing below the surface is mirrored in the
/// geometric tangent plane. On the room without its boxes and sphere (every surface axis-aligned,
/// so the tangent frames are exact) a map whose blue channel is 0 everywhere renders,
/// sample for sample, the image of the same map with blue 255: nothing goes black and
/// nothing leaks.
#[test]
fn a_normal_map_below_the_surface_renders_as_its_mirror_image() {
    let mut room = cornell();
    let meshes = room.meshes.clone();
    room.instances.retain(|i| {
        let m = &meshes[i.mesh as usize];
        m.indices.iter().all(|t| {
            let [a, b, c] = t.map(|k| i.transform.transform_point3(m.positions[k as usize]));
            let n = (b - a).cross(c - a);
            n.to_array().iter().filter(|&&x| x == 0.0).count() == 2
        })
    });
    room.geometry = halfway::scene::flatten(&room.meshes, &room.instances);
    let map = |blue: u8| {
        let mut s = room.clone();
        let texels = (0..32 * 32u32)
            .map(|i| {
                let (x, y) = (i % 32, i / 32);
                [(x * 8) as u8, (255 - y * 8) as u8, blue, 255]
            })
            .collect();
        common::with_normal_map(&mut s, 32, texels, 2.0);
        s
    };
    let (above, below) = (map(255), map(0));
    for integrator in INTEGRATORS {
        let a = render(&above, integrator, 4);
        let b = render(&below, integrator, 4);
        let plain = render(&room, integrator, 4);
        assert_eq!(a.pixels, b.pixels, "{integrator:?}");
        // And the map does change the image (the test would notice it being ignored).
        assert_ne!(a.pixels, plain.pixels, "{integrator:?}");
    }
}

/// K renders of SIZE² at 16 spp, as 8×8-block estimates.
fn block_estimates(
    scene: &Scene,
    integrator: IntegratorKind,
    seed: u32,
    k: u32,
) -> Vec<Vec<(f64, f64)>> {
    common::block_estimates(scene, SIZE, 8, k, |i| RenderSettings {
        spp: Some(16),
        integrator,
        seed: seed + i,
        ..Default::default()
    })
}

/// An emitter of area 5·10⁻³¹ (edges 10⁻¹⁵, where f32 squares underflow) and
/// radiance 10³⁰ renders as an ordinary small emitter of the same power and place
/// (edges 10⁻³, radiance 10²⁴), with `pt`, `lt` and `bdpt`: per block and channel
/// within noise (Welch, K renders each, Bonferroni over all). Before the lights
/// computed areas with a scaled cross product, its area was 0 and its 1.6 W were
/// silently dropped.
#[test]
fn a_near_zero_area_emitter_renders_as_a_small_one() {
    const K: u32 = 12;
    let with_emitter = |size: f32| {
        let mut s = cornell();
        let m = add_material(&mut s, emitter(1e30 * (1e-15 / size) * (1e-15 / size)));
        let a = Vec3::new(0.0, 1.5, 0.0);
        common::add_triangles(
            &mut s,
            "small emitter",
            &[[
                a,
                a + Vec3::new(size, 0.0, 0.0),
                a + Vec3::new(0.0, 0.0, size),
            ]],
            m,
        );
        s
    };
    let (tiny, small) = (with_emitter(1e-15), with_emitter(1e-3));
    let power = |s: &Scene| halfway::lights::Lights::build(s).total_power;
    let p0 = power(&cornell());
    for s in [&tiny, &small] {
        let added = power(s) - p0;
        // π · area · luminance = π · 5·10⁻³¹ · 10³⁰.
        assert!(
            (added / (std::f64::consts::PI * 0.5) - 1.0).abs() < 1e-3,
            "{added}"
        );
    }
    let tests = 3 * 3 * (SIZE as usize / 8).pow(2);
    let limit = halfway::stats::student_t_quantile(1e-3 / tests as f64, (K - 1) as f64);
    for (ii, integrator) in INTEGRATORS.into_iter().enumerate() {
        let seed = 1000 * ii as u32;
        let t = common::worst_welch_t(
            &block_estimates(&small, integrator, seed, K),
            &block_estimates(&tiny, integrator, seed + 100, K),
        );
        eprintln!("near-zero-area emitter, {integrator:?}: worst |t| {t:.2} (limit {limit:.2})");
        assert!(t < limit, "{integrator:?}: |t| {t:.2}");
    }
}

/// A camera inside glass. With ior 1 the glass is invisible and `pt` and `bdpt` render
/// the room's image within noise (Welch's t per block and channel, K renders each,
/// Bonferroni over all); light tracing reaches a camera inside smooth glass only
/// through a delta interface, which it cannot join, and sees exactly nothing. With
/// ior 1.5 all three render without NaN.
#[test]
fn a_camera_inside_glass() {
    const K: u32 = 12;
    let base = cornell();
    let eye = base.cameras[0].transform.transform_point3(Vec3::ZERO);
    let inside = |ior: f32| {
        let mut s = cornell();
        let g = add_material(&mut s, glass_material(ior, true));
        common::add_box(&mut s, eye - Vec3::splat(0.2), eye + Vec3::splat(0.2), g);
        s
    };
    let clear = inside(1.0);
    let lt = render(&clear, IntegratorKind::Lt, 4);
    assert!(
        lt.pixels.iter().flatten().all(|&v| v == 0.0),
        "lt through glass"
    );
    let dense = inside(1.5);
    for integrator in INTEGRATORS {
        render(&dense, integrator, 4);
    }
    let tests = 2 * 3 * (SIZE as usize / 8).pow(2);
    let limit = halfway::stats::student_t_quantile(1e-3 / tests as f64, (K - 1) as f64);
    for integrator in [IntegratorKind::Pt, IntegratorKind::Bdpt] {
        let worst = common::worst_welch_t(
            &block_estimates(&base, integrator, 100, K),
            &block_estimates(&clear, integrator, 200, K),
        );
        eprintln!(
            "camera inside ior-1 glass, {integrator:?}: worst |t| {worst:.2} (limit {limit:.2})"
        );
        assert!(worst < limit, "{integrator:?}: |t| {worst:.2}");
    }
}

/// Connections whose vertices nearly touch: an emitting strip ten gaps high standing
/// on the floor with a gap of 10⁻², 10⁻⁴ or 10⁻⁶, seen from above (a view nine gaps
/// wide), direct light only (one scattering
/// event). Next-event estimation from a floor point at distance r from the emitter
/// carries cos·cos/r², unbounded as r → 0, and so does light tracing's join to the
/// camera; the power heuristic bounds them by the estimator itself: a strategy
/// weighted p_i² / Σ p_j² contributes f·p_i / Σ p_j² ≤ f / (2 p_k) for any other
/// strategy k, and for k the BSDF-sampled hit of the emitter f / p_k = ρ·Le (cosine
/// sampling of a Lambertian floor). So every weighted strategy but that one stays
/// below ρ·Le / 2 and that one below ρ·Le, whatever the gap; the balance heuristic
/// keeps them below ρ·Le. The unweighted estimates are checked to exceed the bound by
/// far (the spike is really there); no clamp is involved anywhere.
#[test]
fn near_touching_connections_are_bounded_by_the_weights() {
    use halfway::integrator::bdpt::{self, BdptScratch, Strategies};
    use halfway::integrator::{dims, RayStats, RenderContext, Weights};
    use halfway::sampler::{Sampler, SamplerKind};
    const SPP: u32 = 64;
    let (rho, le) = (0.8f32, 3.0f32);
    for gap in [1e-2f32, 1e-4, 1e-6] {
        let mut s = Scene::empty("near-touching");
        let floor = add_material(
            &mut s,
            Material {
                specular: 0.0,
                ..diffuse(rho)
            },
        );
        let light = add_material(&mut s, emitter(le));
        let v = Vec3::new;
        common::add_triangles(
            &mut s,
            "floor",
            &[
                [v(-1.0, 0.0, -1.0), v(-1.0, 0.0, 1.0), v(1.0, 0.0, 1.0)],
                [v(-1.0, 0.0, -1.0), v(1.0, 0.0, 1.0), v(1.0, 0.0, -1.0)],
            ],
            floor,
        );
        // In the plane x = 0, facing +x.
        // A strip ten gaps high and one unit long: every join to it nearly touches.
        let (y0, y1) = (gap, 11.0 * gap);
        common::add_triangles(
            &mut s,
            "standing emitter",
            &[
                [v(0.0, y0, -0.5), v(0.0, y1, -0.5), v(0.0, y1, 0.5)],
                [v(0.0, y0, -0.5), v(0.0, y1, 0.5), v(0.0, y0, 0.5)],
            ],
            light,
        );
        s.cameras.push(halfway::scene::CameraDesc {
            name: "above the contact".into(),
            projection: halfway::scene::Projection::Perspective {
                yfov: 0.3,
                aspect: Some(1.0),
            },
            // Looking straight down at x ∈ [0, 9·gap], from 30·gap above.
            transform: Mat4::look_at_rh(
                v(4.5 * gap, 30.0 * gap, 0.0),
                v(4.5 * gap, 0.0, 0.0),
                Vec3::Z,
            )
            .inverse(),
        });
        let camera = common::camera(&s, SIZE, SIZE);
        let lights = halfway::lights::Lights::build(&s);
        let accel = halfway::accel::build(&s, Backend::Bvh).unwrap();
        let ctx = RenderContext::new(&s, accel.query.as_ref(), &lights, &camera);
        // `nee` (light gathered by next-event estimation wherever it can join) has no
        // such bound: it shows the check can fail.
        for weights in [Weights::Power, Weights::Balance, Weights::Nee] {
            let strategies = Strategies {
                integrator: IntegratorKind::Bdpt,
                weights,
                max_depth: 1,
                record_depth: Some(1),
                light_walk: true,
            };
            let mut scratch = BdptScratch::default();
            let (mut splats, mut stats) = (Vec::new(), RayStats::default());
            let mut sampler = Sampler::new(SamplerKind::Stratified, 3, SPP);
            let (mut worst_weighted, mut worst_unweighted) = (0.0f32, 0.0f32);
            let mut joins = 0u64;
            for pixel in 0..SIZE * SIZE {
                let xy = glam::Vec2::new((pixel % SIZE) as f32, (pixel / SIZE) as f32);
                for i in 0..SPP {
                    sampler.start(pixel, i);
                    sampler.set_dimension(dims::PIXEL);
                    let raster = xy + sampler.next_2d();
                    splats.clear();
                    bdpt::sample(
                        &ctx,
                        &mut sampler,
                        raster,
                        strategies,
                        &mut scratch,
                        &mut splats,
                        &mut stats,
                    );
                    assert!(!scratch.nonfinite, "gap {gap}: non-finite estimate");
                    for r in scratch.records.iter().filter(|r| r.s + r.t == 3) {
                        // Splats are in units of the film times its pixel count (the
                        // film divides them by it: every light path may reach any pixel).
                        let scale = if r.t == 1 { (SIZE * SIZE) as f32 } else { 1.0 };
                        let w = r.weighted.max_element() / scale;
                        let bound = match (weights, r.s) {
                            (Weights::Power, 0) => rho * le,
                            (Weights::Power, _) => 0.5 * rho * le,
                            _ => rho * le,
                        };
                        assert!(
                            weights == Weights::Nee || w <= bound * (1.0 + 1e-4),
                            "gap {gap}, {weights:?}, strategy ({}, {}): {w} > {bound}",
                            r.s,
                            r.t
                        );
                        joins += (r.s > 0 && w > 0.0) as u64;
                        worst_weighted = worst_weighted.max(w / bound);
                        worst_unweighted = worst_unweighted.max(r.unweighted.max_element() / scale);
                    }
                }
            }
            eprintln!(
                "gap {gap:e}, {weights:?}: {joins} joins; largest weighted estimate {worst_weighted:.3} of its bound, largest unweighted {worst_unweighted:.3e} (ρ·Le = {})",
                rho * le
            );
            assert!(joins > 0, "gap {gap}: no join contributed");
            if weights == Weights::Nee && gap <= 1e-4 {
                assert!(worst_weighted > 100.0, "nee stayed bounded at gap {gap}");
            }
            if gap <= 1e-4 {
                assert!(
                    worst_unweighted > 100.0 * rho * le,
                    "gap {gap}: the unweighted estimates never spiked ({worst_unweighted})"
                );
            }
        }
    }
}

/// A closed box of perfect mirrors that also emit (radiance Le, metallic 1, base colour
/// 1, roughness 0: Fresnel exactly 1), the camera inside: every walk bounces until the
/// depth cap, gathering Le at every surface it hits, so with a cap of d scattering
/// events every `pt` sample is exactly (d + 1)·Le, up to the rounding of the mirror's
/// throughput. Without a cap the walks stop at the renderer's 1024-bounce limit.
/// `bdpt` adds the light walks' joins from the emitting surface to the camera (the
/// mirrors are deltas, so nothing else joins): its mean is the same, within noise.
#[test]
fn a_closed_box_of_emitting_mirrors_counts_every_bounce() {
    let le = 0.25f32;
    let mut s = Scene::empty("mirror box");
    let m = add_material(
        &mut s,
        Material {
            name: "emitting mirror".into(),
            base_color: Vec4::ONE,
            metallic: 1.0,
            roughness: 0.0,
            emissive: Vec3::splat(le),
            ..Default::default()
        },
    );
    common::add_box(&mut s, Vec3::splat(-1.0), Vec3::new(1.3, 1.1, 0.9), m);
    // Faces inwards: the mirrors reflect and emit towards the inside.
    for mesh in &mut s.meshes {
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
    }
    s.geometry = halfway::scene::flatten(&s.meshes, &s.instances);
    s.cameras.push(halfway::scene::CameraDesc {
        name: "inside".into(),
        projection: halfway::scene::Projection::Perspective {
            yfov: 1.0,
            aspect: Some(1.0),
        },
        transform: Mat4::from_translation(Vec3::new(0.1, 0.05, 0.0)) * Mat4::from_rotation_y(0.4),
    });
    for (depth, expected) in [(Some(7u32), 8.0f32), (None, 1025.0)] {
        let settings = RenderSettings {
            spp: Some(2),
            integrator: IntegratorKind::Pt,
            max_depth: depth,
            seed: 3,
            ..Default::default()
        };
        let r = common::render_scene(&s, 16, 16, &settings, Backend::Bvh);
        let worst = r
            .pixels
            .iter()
            .flatten()
            .map(|&v| (v / (expected * le) - 1.0).abs())
            .fold(0.0f32, f32::max);
        eprintln!(
            "mirror box, pt, depth {depth:?}: worst relative deviation {worst:e}, {} rays",
            r.rays.total()
        );
        // A few ulps of throughput per bounce at most.
        assert!(worst < 1e-4, "depth {depth:?}: {worst:e}");
        assert_eq!(r.rays.total(), 16 * 16 * 2 * expected as u64);
    }
    // bdpt, depth 7: K renders' image means against 8·Le by Student's t.
    const K: u32 = 8;
    let means: Vec<f64> = (0..K)
        .map(|k| {
            let settings = RenderSettings {
                spp: Some(2),
                integrator: IntegratorKind::Bdpt,
                max_depth: Some(7),
                seed: 10 + k,
                ..Default::default()
            };
            let r = common::render_scene(&s, 16, 16, &settings, Backend::Bvh);
            r.pixels.iter().flatten().map(|&v| v as f64).sum::<f64>() / (3 * r.pixels.len()) as f64
        })
        .collect();
    let (m, se) = common::mean_se(&means);
    let t = (m - 8.0 * le as f64) / se.max(1e-12);
    let limit = halfway::stats::student_t_quantile(1e-3, (K - 1) as f64);
    eprintln!(
        "mirror box, bdpt, depth 7: mean {m:.5} ± {se:.5} against {}: |t| {:.2} (limit {limit:.2})",
        8.0 * le,
        t.abs()
    );
    assert!(t.abs() < limit, "bdpt: |t| {:.2}", t.abs());
}
