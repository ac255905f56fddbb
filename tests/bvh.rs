//! The built-in BVH against brute force, and watertightness of the triangle test.

mod common;

use glam::{Mat4, Vec2, Vec3};
use halfway::accel::bench::bumpy_sphere;
use halfway::accel::bvh::{brute_force, Bvh};
use halfway::accel::{Ray, RayQuery};
use halfway::sampling::uniform_sphere;
use halfway::scene::{Geometry, Mesh, Scene};

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn v3(&mut self) -> Vec3 {
        Vec3::new(self.f(), self.f(), self.f())
    }
    fn dir(&mut self) -> Vec3 {
        uniform_sphere(Vec2::new(self.f(), self.f())).into()
    }
}

fn soup(n: usize, seed: u64) -> Geometry {
    // Random triangles of mixed sizes, some thin slivers.
    let mut r = Rng(seed);
    let mut mesh = Mesh::default();
    for i in 0..n {
        let c = r.v3() * 4.0 - Vec3::splat(2.0);
        let s = if i % 7 == 0 { 0.5 } else { 0.08 };
        let a = c + (r.v3() - Vec3::splat(0.5)) * s;
        let b = c + (r.v3() - Vec3::splat(0.5)) * s;
        let d = if i % 11 == 0 {
            a + (b - a) * 0.5 + Vec3::splat(1e-4)
        } else {
            c + (r.v3() - Vec3::splat(0.5)) * s
        };
        let base = mesh.positions.len() as u32;
        mesh.positions.extend([a, b, d]);
        mesh.indices.push([base, base + 1, base + 2]);
    }
    mesh.triangle_material = vec![0; n];
    mesh.triangle_smooth = vec![false; n];
    let mut s = Scene::empty("soup");
    s.add_mesh_instance(mesh, Mat4::IDENTITY);
    s.geometry
}

/// Compares one ray; returns whether the two answers differ only by a tie.
fn agree(g: &Geometry, bvh: &Bvh, ray: &Ray, t_max: f32) -> Result<(), String> {
    let a = bvh.intersect(ray, t_max);
    let b = brute_force(g, ray, t_max);
    match (a, b) {
        (None, None) => {}
        (Some(x), Some(y)) => {
            // Same triangle, or another one at the same distance (a shared edge).
            if x.prim != y.prim && x.t != y.t {
                return Err(format!("{ray:?}: bvh {x:?} vs brute force {y:?}"));
            }
            if x.prim == y.prim && x.t != y.t {
                return Err(format!("{ray:?}: same triangle, different t"));
            }
        }
        _ => return Err(format!("{ray:?}: bvh {a:?} vs brute force {b:?}")),
    }
    if bvh.occluded(ray, t_max) != b.is_some() {
        return Err(format!("{ray:?}: any-hit disagrees with closest hit"));
    }
    Ok(())
}

fn meshes() -> Vec<(&'static str, Geometry)> {
    vec![
        ("bumpy sphere", bumpy_sphere(20_000)),
        ("triangle soup", soup(5_000, 7)),
        (
            "cornell box",
            common::load("scenes/cornell-box/cornell-box.gltf").geometry,
        ),
    ]
}

#[test]
fn bvh_matches_brute_force_on_random_rays() {
    for (name, g) in meshes() {
        let bvh = Bvh::build(&g);
        let b = g.bounds();
        let mut r = Rng(99);
        for i in 0..4000 {
            let o = b.min + (b.max - b.min) * (r.v3() * 1.4 - Vec3::splat(0.2));
            let t_max = if i % 3 == 0 {
                r.f() * 3.0
            } else {
                f32::INFINITY
            };
            let ray = Ray::new(o.into(), r.dir().into());
            agree(&g, &bvh, &ray, t_max).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}

#[test]
fn bvh_matches_brute_force_on_rays_starting_on_surfaces() {
    for (name, g) in meshes() {
        let bvh = Bvh::build(&g);
        let mut r = Rng(5);
        for _ in 0..3000 {
            let prim = (r.f() * g.triangle_count() as f32) as u32 % g.triangle_count() as u32;
            let [a, b, c] = g.triangle(prim);
            let (u, v) = halfway::sampling::uniform_triangle(Vec2::new(r.f(), r.f()));
            let o = a + u * (b - a) + v * (c - a);
            let ray = Ray::new(o.into(), r.dir().into());
            agree(&g, &bvh, &ray, f32::INFINITY).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}

#[test]
fn bvh_matches_brute_force_on_rays_parallel_to_faces() {
    // The Cornell box's walls are axis-aligned: rays along the axes, in and beside
    // the walls' planes, hit the boxes' zero-thickness bounds edge-on.
    let g = common::load("scenes/cornell-box/cornell-box.gltf").geometry;
    let bvh = Bvh::build(&g);
    let mut r = Rng(3);
    let planes = [0.0f32, 2.0, -1.0, 1.0];
    for i in 0..6000 {
        let axis = i % 3;
        let mut o = Vec3::new(r.f() * 2.0 - 1.0, r.f() * 2.0, r.f() * 2.0 - 1.0);
        o[(axis + 1) % 3] = planes[i % 4];
        let mut d = Vec3::ZERO;
        d[axis] = if i % 2 == 0 { 1.0 } else { -1.0 };
        agree(&g, &bvh, &Ray::new(o.into(), d.into()), f32::INFINITY).unwrap();
    }
}

#[test]
fn closed_mesh_is_watertight_at_edges_and_vertices() {
    // Rays from the centre aimed exactly at vertices and at points on shared edges
    // never escape the closed surface: 10⁶ rays, 0 leaks.
    let g = bumpy_sphere(20_000);
    let bvh = Bvh::build(&g);
    let mut r = Rng(1);
    let mut leaks = 0;
    let n = 1_000_000;
    let center = Vec3::new(1e-3, -2e-3, 3e-3);
    for i in 0..n {
        let prim = (i / 4) % g.triangle_count();
        let [a, b, c] = g.triangle(prim as u32);
        let target = match i % 4 {
            0 => a,
            1 => a + (b - a) * r.f(),
            2 => b + (c - b) * r.f(),
            _ => c + (a - c) * r.f(),
        };
        let ray = Ray::new(center.into(), (target - center).into());
        if bvh.intersect(&ray, f32::INFINITY).is_none() {
            leaks += 1;
        }
    }
    assert_eq!(leaks, 0, "{leaks} of {n} rays escaped");
}

#[test]
fn empty_geometry_answers_miss() {
    let g = Geometry::default();
    let bvh = Bvh::build(&g);
    let ray = Ray::new(Vec3::ZERO.into(), Vec3::X.into());
    assert!(bvh.intersect(&ray, f32::INFINITY).is_none());
    assert!(!bvh.occluded(&ray, f32::INFINITY));
}
