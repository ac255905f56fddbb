//! Motion blur (`--shutter`): the moving geometry's trees against brute force at the
//! ray's time, Embree's multi-segment motion blur against the built-in BVH, and the
//! command line (a still scene renders as without a shutter). The estimators'
//! agreement on a moving scene is in `render_consistency.rs`.

mod common;

use glam::{Vec3, Vec3A};
use halfway::accel::{self, Backend, Hit, Ray};
use halfway::scene::motion::{segment, set_sample_time};
use halfway::scene::Scene;

/// The Cornell box with its light sliding and growing and a box crossing under it,
/// over `steps` time steps.
fn moving_box(steps: usize) -> Scene {
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    common::add_box(
        &mut scene,
        Vec3::new(-0.2, 1.3, -0.2),
        Vec3::new(0.2, 1.45, 0.2),
        0,
    );
    let light = |p: Vec3, t: f32| p * Vec3::new(0.6 + 0.8 * t, 1.0, 1.0) + Vec3::X * (t - 0.5);
    let occluder = |p: Vec3, t: f32| p + Vec3::new(1.2 * t * t - 0.6, 0.3 * t, 0.2 * t);
    common::with_motion(
        &mut scene,
        steps,
        &[
            ("ceiling_light_emit", &light),
            ("ceiling_light_body", &light),
            ("box", &occluder),
        ],
    );
    scene
}

/// Rays from inside the room in every direction, deterministic.
fn rays(n: usize) -> Vec<Ray> {
    let mut u = common::unit_stream(0x9e37_79b9_7f4a_7c15);
    (0..n)
        .map(|_| {
            let o = Vec3A::new(1.8 * u() - 0.9, 1.9 * u() + 0.05, 3.8 * u() - 0.9);
            let d = Vec3A::new(u() - 0.5, u() - 0.5, u() - 0.5);
            Ray::new(o, d)
        })
        .collect()
}

/// The closest hit over every triangle at time `t`, each moving vertex interpolated.
fn brute_force(scene: &Scene, ray: &Ray, t: f32) -> Option<Hit> {
    let g = &scene.geometry;
    let m = g.motion.as_ref().unwrap();
    let mut shifted = g.clone();
    shifted.motion = None;
    for (i, p) in shifted.positions.iter_mut().enumerate() {
        *p = m.position(i, t);
    }
    halfway::accel::bvh::brute_force(&shifted, ray, f32::INFINITY)
}

/// At times on both segments, their ends and their shared step, the moving trees and
/// the still one beside them find the closest hit brute force finds over the
/// interpolated triangles; any-hit queries agree with them.
#[test]
fn moving_geometry_is_hit_where_it_is_at_the_ray_time() {
    let scene = moving_box(3);
    assert_eq!(segment(3, 0.5), (1, 0.0));
    let accel = accel::build(&scene, Backend::Bvh).unwrap();
    let rays = rays(4000);
    let mut moving_hits = 0;
    for t in [0.0, 0.2, 0.5, 0.77, 1.0] {
        set_sample_time(t);
        let mut differ = 0;
        for ray in &rays {
            let (got, want) = (
                accel.query.intersect(ray, f32::INFINITY),
                brute_force(&scene, ray, t),
            );
            assert_eq!(accel.query.occluded(ray, f32::INFINITY), got.is_some());
            match (got, want) {
                (Some(a), Some(b)) if a.prim == b.prim => {
                    assert!(
                        (a.t - b.t).abs() <= 1e-5 * b.t + 1e-6,
                        "time {t}: {a:?} {b:?}"
                    );
                    moving_hits +=
                        scene.geometry.motion.as_ref().unwrap().moving[a.prim as usize] as u32;
                }
                (None, None) => {}
                // Faces that coincide (the short box stands on the floor).
                (Some(a), Some(b)) if (a.t - b.t).abs() <= 1e-5 * b.t + 1e-6 => {}
                _ => differ += 1,
            }
        }
        // Only rays through a shared edge may pick the other triangle.
        assert!(differ <= 2, "time {t}: {differ} rays differ");
    }
    set_sample_time(0.0);
    assert!(moving_hits > 200, "{moving_hits}");
}

/// Embree's multi-segment motion blur against the built-in trees: the same triangle
/// at the same distance for (nearly) every ray, at every time.
#[cfg(feature = "embree")]
#[test]
fn embree_motion_blur_agrees_with_the_bvh() {
    for steps in [2, 3, 5] {
        let scene = moving_box(steps);
        let bvh = accel::build(&scene, Backend::Bvh).unwrap();
        let embree = accel::build(&scene, Backend::Embree).unwrap();
        let rays = rays(4000);
        for t in [0.0, 0.13, 0.5, 0.61, 1.0] {
            set_sample_time(t);
            let mut differ = 0;
            for ray in &rays {
                let (a, b) = (
                    bvh.query.intersect(ray, f32::INFINITY),
                    embree.query.intersect(ray, f32::INFINITY),
                );
                assert_eq!(embree.query.occluded(ray, f32::INFINITY), b.is_some());
                match (a, b) {
                    (Some(a), Some(b)) if a.prim == b.prim => {
                        assert!(
                            (a.t - b.t).abs() <= 1e-4 * a.t + 1e-6,
                            "{steps} steps, time {t}: {a:?} {b:?}"
                        )
                    }
                    (None, None) => {}
                    // Faces that coincide (the short box stands on the floor).
                    (Some(a), Some(b)) if (a.t - b.t).abs() <= 1e-4 * a.t + 1e-6 => {}
                    _ => differ += 1,
                }
            }
            assert!(differ <= 4, "{steps} steps, time {t}: {differ} rays differ");
        }
    }
    set_sample_time(0.0);
}

fn render(args: &[&str], out: &std::path::Path) -> Vec<[f32; 3]> {
    let mut all = args.to_vec();
    all.extend([
        "--spp",
        "8",
        "--width",
        "40",
        "--height",
        "30",
        "-o",
        out.to_str().unwrap(),
    ]);
    let o = common::halfway(&all);
    assert!(o.status.success(), "{args:?}: {}", common::stderr(&o));
    let (_, _, px) = common::read_exr(out);
    assert!(px.iter().flatten().all(|v| v.is_finite()));
    px
}

/// A file without animations renders with a shutter exactly as without one; an
/// animated file whose shutter opens after its last keyframe renders as that frame;
/// and one whose shutter spans the motion renders blurred (neither end's frame),
/// with each backend, and `info` says what the shutter is.
#[test]
fn the_shutter_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name);
    let cornell = "scenes/cornell-box/cornell-box.gltf";
    let still = render(&["render", cornell], &at("still.exr"));
    let shut = render(&["render", cornell, "--shutter", "0,0.04"], &at("shut.exr"));
    assert_eq!(still, shut, "a still scene changes with the shutter");

    let rigged = "tests/data/animation/rigged.gltf";
    let frame = render(&["render", rigged, "--frame-time", "50"], &at("frame.exr"));
    let late = render(&["render", rigged, "--shutter", "50,51"], &at("late.exr"));
    assert_eq!(frame, late, "nothing moves after the last keyframe");

    let open = render(&["render", rigged, "--frame-time", "0"], &at("open.exr"));
    for accel in ["bvh", "embree"] {
        if accel == "embree" && !cfg!(feature = "embree") {
            continue;
        }
        let blur = render(
            &[
                "render",
                rigged,
                "--shutter",
                "0,1",
                "--motion-steps",
                "4",
                "--accel",
                accel,
            ],
            &at(&format!("blur-{accel}.exr")),
        );
        assert_ne!(blur, open, "{accel}: the shutter blurs nothing");
    }
    let info = common::halfway(&["info", rigged, "--shutter", "0,1", "--motion-steps", "4"]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("shutter 0 s to 1 s, 4 time steps"), "{text}");
    assert!(text.contains("moving"), "{text}");

    let bad = common::halfway(&[
        "render",
        rigged,
        "--shutter",
        "1,0",
        "-o",
        at("x.exr").to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(common::stderr(&bad).contains("not a shutter interval"));
    assert!(!at("x.exr").exists());
}
