//! Meshes instanced in the acceleration structure (`--instancing`) against the same
//! instances copied into world space: the same hits, shaded the same, with both
//! backends; the loader's choice; and images.

mod common;

use glam::{Mat4, Quat, Vec3, Vec3A};
use halfway::accel::{self, Backend, Ray, RayQuery, NO_INSTANCE};
use halfway::scene::{split_instances, Instance, Instancing, Scene};
use halfway::shading::{instance_point, surface_hit, SurfaceHit};

fn backends() -> Vec<Backend> {
    vec![
        Backend::Bvh,
        #[cfg(feature = "embree")]
        Backend::Embree,
    ]
}

/// Each mesh of `file` placed by `transforms` (rotations, non-uniform scales and a
/// mirror among them), copied and instanced.
fn placed(file: &str, transforms: &[Mat4], blend: Option<f32>) -> (Scene, Scene) {
    let mut base = common::load(file);
    if let Some(alpha) = blend {
        for m in &mut base.materials {
            m.alpha_mode = halfway::scene::AlphaMode::Blend;
            m.base_color.w = alpha;
        }
    }
    let mut instances = Vec::new();
    for mesh in 0..base.meshes.len() as u32 {
        for (k, t) in transforms.iter().enumerate() {
            instances.push(Instance {
                mesh,
                node_name: format!("mesh {mesh} #{k}"),
                transform: *t,
            });
        }
    }
    let make = |policy| {
        let mut s = base.clone();
        s.instances = instances.clone();
        (s.geometry, s.instanced) = split_instances(&s.meshes, &s.instances, &s.materials, policy);
        s
    };
    let (copied, instanced) = (make(Instancing::Copy), make(Instancing::Accel));
    assert!(copied.instanced.is_empty());
    assert!(!instanced.instanced.is_empty(), "{file}");
    assert_eq!(instanced.triangle_count(), copied.triangle_count());
    (copied, instanced)
}

fn transforms() -> Vec<Mat4> {
    vec![
        Mat4::IDENTITY,
        Mat4::from_scale_rotation_translation(
            Vec3::new(0.5, 1.5, 1.0),
            Quat::from_euler(glam::EulerRot::XYZ, 0.3, 1.1, -0.4),
            Vec3::new(3.0, 0.5, -1.0),
        ),
        // A mirror: the winding turns.
        Mat4::from_scale_rotation_translation(
            Vec3::new(-1.0, 1.0, 1.0),
            Quat::from_rotation_y(0.7),
            Vec3::new(-3.0, 0.0, 0.5),
        ),
        Mat4::from_scale_rotation_translation(
            Vec3::splat(0.25),
            Quat::from_rotation_z(2.0),
            Vec3::new(0.0, 3.0, 2.0),
        ),
    ]
}

/// Rays from around the scene towards points inside its box.
fn rays(scene: &Scene, n: usize) -> Vec<Ray> {
    let b = scene.bounds();
    let (c, r) = (Vec3A::from(b.center()), 0.5 * b.extent().length());
    let mut u = common::unit_stream(0x2545_f491_4f6c_dd1d);
    (0..n)
        .map(|_| {
            let z = 2.0 * u() - 1.0;
            let phi = std::f32::consts::TAU * u();
            let s = (1.0 - z * z).sqrt();
            let o = c + 2.0 * r * Vec3A::new(s * phi.cos(), z, s * phi.sin());
            let target = c + r * 0.6 * Vec3A::new(u() - 0.5, u() - 0.5, u() - 0.5);
            Ray::new(o, target - o)
        })
        .collect()
}

fn close(a: Vec3A, b: Vec3A, tol: f32) -> bool {
    (a - b).length() <= tol
}

/// Compares what two points of one triangle shade with: point, normals, texture
/// coordinates, colour, material, to the rounding of the two ways of computing them
/// (relative to the scene's `size` for the point; 10⁻⁴ for the shading normal,
/// which renormalises an interpolation that may be short).
fn same_shading(a: &SurfaceHit, b: &SurfaceHit, size: f32) -> Result<(), String> {
    let ok = close(a.p, b.p, 1e-6 * size)
        && close(a.ng, b.ng, 1e-5)
        && close(a.ns, b.ns, 1e-4)
        && (a.uv[0] - b.uv[0]).length() < 1e-5
        && (a.color - b.color).length() < 1e-5
        && a.material == b.material;
    if ok {
        Ok(())
    } else {
        Err(format!("{a:?}\n  vs {b:?}"))
    }
}

/// Every ray hits the instanced scene where it hits the copies (but for a few that
/// graze an edge), at the same distance and the same triangle, which shades the same
/// at the same barycentrics: smooth and
/// normal-mapped meshes with tangents, through rotations, non-uniform scales and a
/// mirror; with each backend, and the two backends agree hit for hit.
#[test]
fn instanced_hits_shade_as_their_copies() {
    let suzanne = "tests/corpus/blender-roundtrip/02_suzanne/02_suzanne.gltf";
    for (file, blend) in [
        (suzanne, None),
        (
            "tests/corpus/blender-roundtrip/01_textured_sphere/01_textured_sphere.gltf",
            None,
        ),
        (
            "tests/corpus/blender-roundtrip/01_color_attribute/01_color_attribute.gltf",
            None,
        ),
        (
            "tests/corpus/blender-roundtrip/01_alpha_mask/01_alpha_mask.gltf",
            None,
        ),
        (
            "tests/corpus/blender-roundtrip/01_alpha_blend/01_alpha_blend.gltf",
            None,
        ),
        (suzanne, Some(0.5)),
    ] {
        let (copied, instanced) = placed(file, &transforms(), blend);
        let size = copied.bounds().extent().length();
        // Where each copy's triangles start (the copies are in the placements' order).
        let mut first = vec![0u32];
        for i in &copied.instances {
            let n = copied.meshes[i.mesh as usize].indices.len() as u32;
            first.push(first.last().unwrap() + n);
        }
        let rays = rays(&copied, 20_000);
        let mut per_backend: Vec<Vec<Option<accel::Hit>>> = Vec::new();
        for backend in backends() {
            let a = accel::build(&copied, backend).unwrap();
            let b = accel::build(&instanced, backend).unwrap();
            let (mut hits, mut disagree) = (0usize, 0usize);
            let mut got = Vec::new();
            if blend.is_some() {
                // Half of each surface lets a ray through, decided by a hash of the
                // triangle's id, which differs between a copy and an instance: the
                // same fractions of rays pass, not the same rays.
                let count = |q: &dyn RayQuery| {
                    rays.iter()
                        .filter(|r| q.intersect(r, f32::INFINITY).is_some())
                        .count() as f64
                };
                let (na, nb) = (count(a.query.as_ref()), count(b.query.as_ref()));
                assert!(
                    (na - nb).abs() <= 5.0 * (na + nb).sqrt(),
                    "{file}: {na} {nb} hits"
                );
                per_backend.push(
                    rays.iter()
                        .map(|r| b.query.intersect(r, f32::INFINITY))
                        .collect(),
                );
                continue;
            }
            for ray in &rays {
                let (ha, hb) = (
                    a.query.intersect(ray, f32::INFINITY),
                    b.query.intersect(ray, f32::INFINITY),
                );
                got.push(hb);
                assert_eq!(
                    a.query.occluded(ray, f32::INFINITY),
                    ha.is_some(),
                    "{file}: copies' any-hit"
                );
                match (ha, hb) {
                    (Some(ha), Some(hb)) => {
                        hits += 1;
                        assert_eq!(ha.inst, NO_INSTANCE);
                        assert!(b.query.occluded(ray, f32::INFINITY));
                        assert!(!b.query.occluded(ray, hb.t * 0.999), "{file}: nearer hit");
                        let inst = first.partition_point(|&f| f <= ha.prim) as u32 - 1;
                        let local = ha.prim - first[inst as usize];
                        if hb.inst == NO_INSTANCE {
                            // An emitting mesh: copied in both.
                            assert_eq!((ha.prim, ha.t), (hb.prim, hb.t));
                            continue;
                        }
                        if (inst, local) != (hb.inst, hb.prim) {
                            // A neighbour across an edge.
                            disagree += 1;
                            continue;
                        }
                        let rel = (ha.t - hb.t).abs() / ha.t;
                        assert!(rel < 1e-4, "{file}: distances {} and {}", ha.t, hb.t);
                        let sa = surface_hit(&copied, &ha);
                        assert!(close(sa.p, surface_hit(&instanced, &hb).p, 1e-4 * size));
                        // A mirrored copy has its second and third vertex swapped.
                        let mirror = instanced.instanced.placements[inst as usize].mirror;
                        let (b1, b2) = if mirror { (ha.v, ha.u) } else { (ha.u, ha.v) };
                        let sb = instance_point(&instanced, inst, local, b1, b2);
                        if let Err(e) = same_shading(&sa, &sb, size) {
                            panic!("{file} ({}): {e}", backend.name());
                        }
                    }
                    (None, None) => {}
                    _ => disagree += 1,
                }
            }
            assert!(hits > rays.len() / 20, "{file}: only {hits} hits");
            assert!(
                disagree * 1000 <= rays.len(),
                "{file} ({}): {disagree} rays of {} disagree",
                backend.name(),
                rays.len()
            );
            per_backend.push(got);
        }
        if let [bvh, embree] = &per_backend[..] {
            let mut differ = 0;
            for (a, b) in bvh.iter().zip(embree) {
                match (a, b) {
                    (Some(a), Some(b)) if a.inst == b.inst && a.prim == b.prim => {
                        assert!((a.t - b.t).abs() <= 1e-4 * a.t, "{file}: {a:?} {b:?}")
                    }
                    (None, None) => {}
                    _ => differ += 1,
                }
            }
            // The alpha hash is of the world-space query in both: the same decisions.
            assert!(
                differ * 1000 <= rays.len(),
                "{file}: bvh and embree differ on {differ} rays"
            );
        }
    }
}

/// Camera rays over a file with `EXT_mesh_gpu_instancing` (600 spheres): the same hits
/// instanced as copied.
#[test]
fn gpu_instanced_file_hits_as_copied() {
    let load = |instancing| {
        let options = halfway::scene::LoadOptions {
            instancing,
            ..Default::default()
        };
        halfway::scene::load(
            &common::root().join("tests/data/instancing/spheres.glb"),
            &options,
        )
        .unwrap()
    };
    let (copied, instanced) = (load(Instancing::Copy), load(Instancing::Accel));
    assert_eq!(instanced.instanced.placements.len(), 600);
    let camera = common::camera(&copied, 200, 150);
    for backend in backends() {
        let a = accel::build(&copied, backend).unwrap();
        let b = accel::build(&instanced, backend).unwrap();
        let (mut hits, mut differ) = (0, 0);
        for y in 0..150 {
            for x in 0..200 {
                let ray = camera.generate_ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                let (ha, hb) = (
                    a.query.intersect(&ray, f32::INFINITY),
                    b.query.intersect(&ray, f32::INFINITY),
                );
                match (ha, hb) {
                    (Some(ha), Some(hb)) if (ha.t - hb.t).abs() <= 1e-4 * ha.t => hits += 1,
                    (None, None) => {}
                    _ => differ += 1,
                }
            }
        }
        assert!(hits > 300 && differ <= 3, "{hits} hits, {differ} differ");
    }
}

/// `--instancing auto` instances the 600 spheres (their copies would pass a million
/// triangles) and `info` says so; `copy` copies them; a render of each is finite and
/// lit, and the same seed gives the same pixels but where a path's rounding took it
/// elsewhere: the paired differences' mean is within its noise.
#[test]
fn auto_instancing_and_info() {
    let file = "tests/data/instancing/spheres.glb";
    let auto = common::halfway(&["info", file]);
    assert!(auto.status.success(), "{}", common::stderr(&auto));
    let text = String::from_utf8_lossy(&auto.stdout);
    assert!(
        text.contains("instancing   600 placements of 1 meshes ('mesh 0'; 1740 triangles)"),
        "{text}"
    );
    assert!(text.contains("1044000 triangles in world space"), "{text}");
    let copy = common::halfway(&["info", file, "--instancing", "copy"]);
    assert!(!String::from_utf8_lossy(&copy.stdout).contains("placements"));
    let dir = tempfile::tempdir().unwrap();
    let mut images = Vec::new();
    for mode in ["copy", "accel"] {
        let out = dir.path().join(format!("{mode}.exr"));
        let o = common::halfway(&[
            "render",
            file,
            "--instancing",
            mode,
            "--spp",
            "16",
            "--width",
            "48",
            "--height",
            "32",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let (_, _, px) = common::read_exr(&out);
        assert!(px.iter().flatten().all(|v| v.is_finite()));
        let v: Vec<f64> = px
            .iter()
            .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
            .collect();
        assert!(v.iter().sum::<f64>() > 0.0, "{mode}: black");
        images.push(v);
    }
    let d: Vec<f64> = images[0]
        .iter()
        .zip(&images[1])
        .map(|(a, b)| a - b)
        .collect();
    let same = d.iter().filter(|&&x| x == 0.0).count();
    assert!(
        same * 2 > d.len(),
        "only {same} of {} pixels the same",
        d.len()
    );
    let (m, se) = common::mean_se(&d);
    assert!(
        m == 0.0 || m.abs() < 4.0 * se,
        "paired difference {m} ± {se}"
    );
}
