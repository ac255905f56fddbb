//! Ray throughput measurement (`halfway bench-rays`): generated meshes, incoherent
//! rays, closest-hit and any-hit, for each backend and thread count.

use std::fmt::Write;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::{Backend, Ray, RayQuery};
use crate::sampling::uniform_sphere;
use crate::scene::{Geometry, Mesh, Scene};

/// A bumpy closed sphere of about `triangles` triangles: an irregular but realistic
/// surface (varying triangle sizes and orientations, many overlapping boxes).
pub fn bumpy_sphere(triangles: u32) -> Geometry {
    let n = ((triangles as f64 / 2.0).sqrt().max(3.0)) as u32; // rings ≈ segments
    let (rings, segs) = (n, n);
    let mut mesh = Mesh {
        name: "bumpy sphere".into(),
        ..Default::default()
    };
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segs {
            let phi = 2.0 * std::f32::consts::PI * s as f32 / segs as f32;
            let d = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            // The bumps vanish at the poles, whose copies must coincide for the mesh to close.
            let bump = 1.0
                + theta.sin()
                    * (0.08 * (7.0 * phi).sin() * (5.0 * theta).sin()
                        + 0.03 * (23.0 * phi + 11.0 * theta).sin());
            mesh.positions.push(d * bump);
        }
    }
    for r in 0..rings {
        for s in 0..segs {
            let a = r * segs + s;
            let b = r * segs + (s + 1) % segs;
            let c = a + segs;
            let d = b + segs;
            if r != 0 {
                mesh.indices.push([a, c, b]);
            }
            if r != rings - 1 {
                mesh.indices.push([b, c, d]);
            }
        }
    }
    let n = mesh.indices.len();
    mesh.triangle_material = vec![0; n];
    mesh.triangle_smooth = vec![false; n];
    let mut scene = Scene::empty("generated");
    scene.add_mesh_instance(mesh, glam::Mat4::IDENTITY);
    scene.geometry
}

fn hash_rng(i: u32, k: u32) -> f32 {
    let h = crate::sampler::hash_combine(i, k);
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Incoherent rays: origins uniform in a box around the mesh, uniform directions; the
/// any-hit rays are segments between two such points.
pub fn random_rays(bounds_half: f32, count: u32) -> Vec<(Ray, f32, f32)> {
    (0..count)
        .map(|i| {
            let o = (Vec3::new(hash_rng(i, 1), hash_rng(i, 2), hash_rng(i, 3)) * 2.0 - Vec3::ONE)
                * bounds_half;
            let d = uniform_sphere(Vec2::new(hash_rng(i, 4), hash_rng(i, 5)));
            let q = (Vec3::new(hash_rng(i, 6), hash_rng(i, 7), hash_rng(i, 8)) * 2.0 - Vec3::ONE)
                * bounds_half;
            let len = (q - o).length();
            (Ray::new(o, d), len, 0.0)
        })
        .collect()
}

fn measure(accel: &dyn RayQuery, rays: &[(Ray, f32, f32)], threads: usize, any: bool) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        // Warm-up pass, then the timed one.
        let run = || {
            rays.par_chunks(4096)
                .map(|c| {
                    let mut hits = 0u32;
                    for (r, len, _) in c {
                        let h = if any {
                            accel.occluded(r, *len)
                        } else {
                            accel.intersect(r, f32::INFINITY).is_some()
                        };
                        hits += h as u32;
                    }
                    hits
                })
                .sum::<u32>()
        };
        std::hint::black_box(run());
        let t = Instant::now();
        std::hint::black_box(run());
        rays.len() as f64 / t.elapsed().as_secs_f64()
    })
}

pub fn run(triangles: &[u32], rays: u32, threads: &[usize]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| mesh | backend | build (s) | threads | closest-hit Mrays/s | any-hit Mrays/s |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    for &n in triangles {
        let g = bumpy_sphere(n);
        let rays = random_rays(1.3, rays);
        for backend in [Backend::Bvh] {
            let t = Instant::now();
            let accel = super::build(&g, backend);
            let build = t.elapsed().as_secs_f64();
            for &th in threads {
                let ch = measure(accel.as_ref(), &rays, th, false);
                let ah = measure(accel.as_ref(), &rays, th, true);
                let _ = writeln!(
                    out,
                    "| {} tris | {} | {:.3} | {} | {:.2} | {:.2} |",
                    g.triangle_count(),
                    accel.backend_name(),
                    build,
                    th,
                    ch / 1e6,
                    ah / 1e6
                );
            }
        }
    }
    out
}
