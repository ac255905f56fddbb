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
            (Ray::new(o.into(), d), (q - o).length())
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

/// One backend of the table: its row label, build time and query loop.
struct Backend<'a> {
    label: &'static str,
    build: f64,
    trace: Box<TraceFn<'a>>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The benchmark table: for each mesh and thread count, closest-hit and any-hit rays
/// per second of each backend, and (with Embree) ratios to raw Embree. The backends are
/// measured in `rounds` interleaved rounds, each in a rotated order, because a shared
/// machine drifts in speed by tens of percent over a minute: a rate is the median over
/// the rounds, and a ratio the median of each round's own ratio.
pub fn run(triangles: &[u32], rays: u32, threads: &[usize], rounds: usize) -> String {
    let rounds = rounds.max(1);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Medians of {rounds} interleaved round(s); a ratio is the median of the rounds' ratios.\n"
    );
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
        let tri = g.triangle_count();
        for &th in threads {
            for any in [false, true] {
                let query = if any { "any-hit" } else { "closest-hit" };
                // Closest-hit rays are unbounded; any-hit ones are the segments.
                let queries: Vec<(Ray, f32)> = if any {
                    rays.clone()
                } else {
                    rays.iter().map(|(r, _)| (*r, f32::INFINITY)).collect()
                };
                let built_in = Backend {
                    label: "built-in BVH",
                    build: bvh_build,
                    trace: Box::new(through_interface(&bvh, any)),
                };
                #[cfg(not(feature = "embree"))]
                let backends = [built_in];
                // The first backend is the one the ratios divide by.
                #[cfg(feature = "embree")]
                let backends = {
                    let eb = embree.build_time.as_secs_f64();
                    let (robust, fast) = (&embree, &embree_fast);
                    let mut backends = vec![
                        Backend {
                            label: "raw Embree (rtc*1)",
                            build: eb,
                            trace: Box::new(move |c| robust.raw_loop(c, any)),
                        },
                        Backend {
                            label: "raw Embree, robust flag off",
                            build: embree_fast.build_time.as_secs_f64(),
                            trace: Box::new(move |c| fast.raw_loop(c, any)),
                        },
                        Backend {
                            label: "Embree via RayQuery",
                            build: eb,
                            trace: Box::new(through_interface(robust, any)),
                        },
                    ];
                    if any {
                        backends.push(Backend {
                            label: "raw Embree rtcOccluded8",
                            build: eb,
                            trace: Box::new(move |c| robust.occluded8(c)),
                        });
                    }
                    backends.push(built_in);
                    backends
                };
                let mut rates = vec![Vec::with_capacity(rounds); backends.len()];
                for r in 0..rounds {
                    for k in 0..backends.len() {
                        let b = (k + r) % backends.len();
                        rates[b].push(measure(&queries, th, &*backends[b].trace));
                    }
                }
                for (b, backend) in backends.iter().enumerate() {
                    let rate = median(rates[b].clone()) / 1e6;
                    let ratio = if cfg!(feature = "embree") {
                        let per_round = rates[b].iter().zip(&rates[0]).map(|(x, raw)| x / raw);
                        format!("{:.2}", median(per_round.collect()))
                    } else {
                        "(no Embree in this build)".to_string()
                    };
                    let _ = writeln!(
                        out,
                        "| {tri} | {th} | {query} | {} | {:.3} | {rate:.2} | {ratio} |",
                        backend.label, backend.build
                    );
                }
            }
        }
    }
    out
}
