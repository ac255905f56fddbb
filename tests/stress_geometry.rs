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
use halfway::scene::{Material, Mesh, PunctualKind, PunctualLight, Scene};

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

/// Adds flat-shaded triangles (each three points) with one material.
fn add_triangles(scene: &mut Scene, name: &str, tris: &[[Vec3; 3]], material: u32) {
    let mesh = Mesh {
        name: name.into(),
        positions: tris.iter().flatten().copied().collect(),
        indices: (0..tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect(),
        triangle_material: vec![material; tris.len()],
        triangle_smooth: vec![false; tris.len()],
        ..Default::default()
    };
    scene.add_mesh_instance(mesh, Mat4::IDENTITY);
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
    add_triangles(&mut s, "slivers", &tris, m);
    out.push(("sliver triangles", s));

    // Emitters of near-zero area, one extremely bright, next to a very dim large one.
    let mut s = cornell();
    let bright = add_material(&mut s, emitter(1e8));
    let dim = add_material(&mut s, emitter(1e-8));
    // Over the open floor, facing down: 1.6 W against the ceiling light's 7.8 W.
    let c = Vec3::new(-0.3, 1.5, 0.5);
    add_triangles(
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
    add_triangles(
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
    add_triangles(&mut s, "coincident floor", &[[a, c2, b], [a, e, c2]], m);
    let (p, q) = (Vec3::new(0.0, 0.0, -0.2), Vec3::new(0.8, 0.9, 0.6));
    add_triangles(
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
        add_triangles(&mut s, "facing mirror", &quad(-0.9, 0.9), mirror);
    }
    out.push(("facing mirrors (chains of dozens of bounces)", s));
    out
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
}
