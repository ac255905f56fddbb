//! Ray throughput measurement (`halfway bench-rays`): generated meshes, incoherent
//! rays, closest-hit and any-hit, for each backend and thread count.

use std::fmt::Write;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::{Ray, RayQuery};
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
    // One vertex per pole and `segs` per inner ring, so the surface is exactly closed.
    mesh.positions.push(Vec3::Y);
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segs {
            let phi = 2.0 * std::f32::consts::PI * s as f32 / segs as f32;
            let d = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let bump = 1.0
                + 0.08 * (7.0 * phi).sin() * (5.0 * theta).sin()
                + 0.03 * (23.0 * phi + 11.0 * theta).sin();
            mesh.positions.push(d * bump);
        }
    }
    let south = mesh.positions.len() as u32;
    mesh.positions.push(-Vec3::Y);
    let ring = |r: u32, s: u32| 1 + (r - 1) * segs + s % segs;
    for s in 0..segs {
        mesh.indices.push([0, ring(1, s + 1), ring(1, s)]);
        mesh.indices
            .push([south, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segs {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s),
                ring(r + 1, s + 1),
            );
            mesh.indices.push([a, b, c]);
            mesh.indices.push([b, d, c]);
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

/// Incoherent rays: origins uniform in a box around the mesh, uniform directions. The
/// any-hit rays are segments of random length (as shadow rays are); closest-hit rays
/// are unbounded.
pub fn random_rays(bounds_half: f32, count: u32) -> Vec<(Ray, f32)> {
    (0..count)
        .map(|i| {
            let o = (Vec3::new(hash_rng(i, 1), hash_rng(i, 2), hash_rng(i, 3)) * 2.0 - Vec3::ONE)
                * bounds_half;
            let d = uniform_sphere(Vec2::new(hash_rng(i, 4), hash_rng(i, 5)));
            let q = (Vec3::new(hash_rng(i, 6), hash_rng(i, 7), hash_rng(i, 8)) * 2.0 - Vec3::ONE)
                * bounds_half;
            (Ray::new(o, d), (q - o).length())
        })
        .collect()
}

/// Traces a chunk of (ray, segment length) pairs and counts the hits.
type TraceFn<'a> = dyn Fn(&[(Ray, f32)]) -> u32 + Sync + 'a;

/// Rays per second of `trace` over `rays` on `threads` threads (one warm-up pass).
pub(crate) fn measure(rays: &[(Ray, f32)], threads: usize, trace: &TraceFn) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .start_handler(|_| super::prepare_worker_thread())
        .build()
        .expect("thread pool");
    pool.install(|| {
        let run = || rays.par_chunks(4096).map(trace).sum::<u32>();
        std::hint::black_box(run());
        let t = Instant::now();
        std::hint::black_box(run());
        rays.len() as f64 / t.elapsed().as_secs_f64()
    })
}

fn through_interface(accel: &dyn RayQuery, any: bool) -> impl Fn(&[(Ray, f32)]) -> u32 + Sync + '_ {
    move |chunk| {
        let mut hits = 0;
        for (r, len) in chunk {
            let h = if any {
                accel.occluded(r, *len)
            } else {
                accel.intersect(r, f32::INFINITY).is_some()
            };
            hits += h as u32;
        }
        hits
    }
}

/// The benchmark table: for each mesh and thread count, closest-hit and any-hit rays
/// per second of each backend, and (with Embree) ratios to raw Embree.
pub fn run(triangles: &[u32], rays: u32, threads: &[usize]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| mesh | threads | query | backend | build (s) | Mrays/s | ratio to raw Embree |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for &n in triangles {
        let g = bumpy_sphere(n);
        let rays = random_rays(1.3, rays);
        let t = Instant::now();
        let bvh = super::bvh::Bvh::build(&g);
        let bvh_build = t.elapsed().as_secs_f64();
        #[cfg(feature = "embree")]
        let (embree, embree_fast) = {
            use super::embree::{Device, EmbreeOptions, EmbreeScene};
            let device = Device::new().expect("Embree device");
            let robust = EmbreeScene::build(device.clone(), &g, EmbreeOptions::default())
                .expect("Embree scene");
            let fast = EmbreeOptions {
                robust: false,
                ..EmbreeOptions::default()
            };
            (
                robust,
                EmbreeScene::build(device, &g, fast).expect("Embree scene"),
            )
        };
        for &th in threads {
            for any in [false, true] {
                let query = if any { "any-hit" } else { "closest-hit" };
                // Closest-hit rays are unbounded; any-hit ones are the segments.
                let queries: Vec<(Ray, f32)> = if any {
                    rays.clone()
                } else {
                    rays.iter().map(|(r, _)| (*r, f32::INFINITY)).collect()
                };
                let bvh_rate = measure(&queries, th, &through_interface(&bvh, any));
                #[cfg(feature = "embree")]
                {
                    let raw = measure(&queries, th, &|c| embree.raw_loop(c, any));
                    let wrapped = measure(&queries, th, &through_interface(&embree, any));
                    let eb = embree.build_time.as_secs_f64();
                    let tri = g.triangle_count();
                    let _ = writeln!(
                        out,
                        "| {tri} | {th} | {query} | raw Embree (rtc*1) | {eb:.3} | {:.2} | 1.00 |",
                        raw / 1e6
                    );
                    let fast = measure(&queries, th, &|c| embree_fast.raw_loop(c, any));
                    let fb = embree_fast.build_time.as_secs_f64();
                    let _ = writeln!(out, "| {tri} | {th} | {query} | raw Embree, robust flag off | {fb:.3} | {:.2} | {:.2} |", fast / 1e6, fast / raw);
                    let _ = writeln!(out, "| {tri} | {th} | {query} | Embree via RayQuery | {eb:.3} | {:.2} | {:.2} |", wrapped / 1e6, wrapped / raw);
                    if any {
                        let p8 = measure(&queries, th, &|c| embree.occluded8(c));
                        let _ = writeln!(out, "| {tri} | {th} | {query} | raw Embree rtcOccluded8 | {eb:.3} | {:.2} | {:.2} |", p8 / 1e6, p8 / raw);
                    }
                    let _ = writeln!(out, "| {tri} | {th} | {query} | built-in BVH | {bvh_build:.3} | {:.2} | {:.2} |", bvh_rate / 1e6, bvh_rate / raw);
                }
                #[cfg(not(feature = "embree"))]
                {
                    let _ = writeln!(
                        out,
                        "| {} | {th} | {query} | built-in BVH | {bvh_build:.3} | {:.2} | (no Embree in this build) |",
                        g.triangle_count(),
                        bvh_rate / 1e6
                    );
                }
            }
        }
    }
    out
}
