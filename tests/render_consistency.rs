//! Unbiasedness across estimators: on the public scene, a caustic scene and a glossy
//! scene, `pt` and `bdpt` under every weighting and `lt` converge to the same image.
//!
//! Each configuration renders K independent images (distinct seeds); per block and
//! channel, its mean is compared with `bdpt --weights power`'s by Welch's t (standard
//! errors as `common::mean_se_pooled` explains), judged
//! against Student's t with K − 1 degrees of freedom (never more than Welch's) and a
//! Bonferroni correction over every block, channel and configuration of the scene.
//! Light tracing cannot sample paths whose first vertex is a mirror or smooth glass, so
//! for `lt` the blocks where the camera sees such a surface are left out.
//!
//! Checked by hand once: with the s ≥ 2, t ≥ 2 joins dropped in `bdpt.rs`, the caustic
//! and glossy tests fail for every configuration (max |t| from 12 to 290 against a
//! limit of 7.3), the baseline itself having lost those paths' share.
//!
//! Every render here uses the built-in BVH, so the Embree build would only repeat
//! them (a third of CI's time): they run in the default build. The Embree backend's
//! own render check is in `tests/embree.rs`.
#![cfg(not(feature = "embree"))]

mod common;

use halfway::accel::Backend;
use halfway::integrator::pool::{Estimator, FixedChoice};
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::RenderSettings;
use halfway::scene::Scene;
use halfway::stats::student_t_quantile;

const WEIGHTS: [Weights; 4] = [
    Weights::Power,
    Weights::Balance,
    Weights::Nee,
    Weights::Paper,
];

/// Every scene renders K images of SIZE² at SPP samples per pixel, judged in blocks
/// of BLOCK² pixels.
const SIZE: u32 = 64;
const SPP: u32 = 16;
const K: u32 = 16;
const BLOCK: usize = 16;

/// The seeds' offset: HALFWAY_TEST_SEED reruns the test on other seeds (to see how
/// often it fails by chance).
fn seed_base() -> u32 {
    std::env::var("HALFWAY_TEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

fn check_scene(path: &str) {
    check(path, &common::load(path));
}

fn check(path: &str, scene: &Scene) {
    check_configs(path, scene, &[]);
}

/// As `check`, leaving out the configurations in `skip`.
fn check_configs(path: &str, scene: &Scene, skip: &[(IntegratorKind, Weights)]) {
    let mut configs = vec![(IntegratorKind::Bdpt, Weights::Power)];
    for w in WEIGHTS {
        configs.push((IntegratorKind::Pt, w));
    }
    for w in &WEIGHTS[1..] {
        configs.push((IntegratorKind::Bdpt, *w));
    }
    configs.retain(|c| !skip.contains(c));
    configs.push((IntegratorKind::Lt, Weights::Power));
    let configs: Vec<_> = configs
        .into_iter()
        .map(|(i, w)| (i, w, Estimator::default()))
        .collect();
    check_estimators(path, scene, &configs);
}

/// The estimators of `configs` (integrator, weighting, sample counts) against the
/// first (`bdpt/power` with the paper's estimator, but for `check_auto`'s mirror).
fn check_estimators(path: &str, scene: &Scene, configs: &[(IntegratorKind, Weights, Estimator)]) {
    let (size, spp, k, block) = (SIZE, SPP, K, BLOCK);
    let n = size as usize;
    // Per configuration, per block·channel: the K estimates.
    let estimates: Vec<Vec<Vec<(f64, f64)>>> = configs
        .iter()
        .enumerate()
        .map(|(ci, &(integrator, weights, estimator))| {
            common::block_estimates(scene, size, block, k, |i| RenderSettings {
                spp: Some(spp),
                integrator,
                weights,
                estimator,
                seed: seed_base() + 1000 * ci as u32 + i,
                ..Default::default()
            })
        })
        .collect();

    let delta = common::sees_delta_surface(scene, size, size);
    let blocks_per_row = n / block;
    let lt_usable = |b: usize| {
        let (bx, by) = ((b / 3) % blocks_per_row, (b / 3) / blocks_per_row);
        (by * block..(by + 1) * block)
            .all(|y| (bx * block..(bx + 1) * block).all(|x| !delta[y * n + x]))
    };
    let tests: Vec<(usize, usize)> = (1..configs.len())
        .flat_map(|ci| (0..estimates[0].len()).map(move |b| (ci, b)))
        .filter(|&(ci, b)| configs[ci].0 != IntegratorKind::Lt || lt_usable(b))
        .collect();
    let limit = student_t_quantile(1e-3 / tests.len() as f64, (k - 1) as f64);
    let mut worst = vec![0.0f64; configs.len()];
    for &(ci, b) in &tests {
        let (m0, se0) = common::mean_se_pooled(&estimates[0][b]);
        let (m, se) = common::mean_se_pooled(&estimates[ci][b]);
        let (t, _) = common::welch(m, se, k as usize, m0, se0, k as usize);
        if t.abs() > worst[ci] {
            worst[ci] = t.abs();
            if std::env::var_os("HALFWAY_TEST_VERBOSE").is_some() {
                eprintln!("  config {ci} block {b}: {m:.5} ± {se:.5} vs {m0:.5} ± {se0:.5}");
            }
        }
    }
    let lt_blocks = (0..estimates[0].len()).filter(|&b| lt_usable(b)).count();
    let baseline = format!("{}/{}", configs[0].0.name(), configs[0].1.name());
    for (ci, &(integrator, weights, estimator)) in configs.iter().enumerate().skip(1) {
        eprintln!(
            "{path}: {}/{} {} vs {baseline}: max |t| {:.2} (limit {limit:.2})",
            integrator.name(),
            weights.name(),
            describe(integrator, &estimator),
            worst[ci]
        );
    }
    eprintln!(
        "{path}: lt judged on {lt_blocks} of {} block·channels",
        estimates[0].len()
    );
    let has_lt = configs.iter().any(|c| c.0 == IntegratorKind::Lt);
    assert!(
        lt_blocks > 0 || !has_lt,
        "no block is free of delta surfaces"
    );
    for (ci, &(integrator, weights, estimator)) in configs.iter().enumerate().skip(1) {
        assert!(
            worst[ci] < limit,
            "{path}: {}/{} {} differs from {baseline} by {:.2} standard errors (limit {limit:.2})",
            integrator.name(),
            weights.name(),
            describe(integrator, &estimator),
            worst[ci]
        );
    }
}

fn describe(integrator: IntegratorKind, e: &Estimator) -> String {
    if let Some(f) = e.auto_fixed {
        return format!("(masks {:?} at {} light paths)", f.masks, f.light_paths);
    }
    if integrator == IntegratorKind::Auto {
        return "(its own choice)".into();
    }
    match e.joins {
        Some(n) => format!("({} light paths, {n} joins)", e.light_paths),
        None => format!("({} light paths, all joins)", e.light_paths),
    }
}

/// The sample counts of the estimator (`--light-paths`, `--joins`): the pass's light
/// subpaths pooled, joins chosen among their vertices, the heuristics weighted with
/// the counts and the raw weightings without; and `auto`'s technique masks region by
/// region and its probe passes; all unbiased, so they agree with the paper's
/// estimator. (The caustic scene agrees too, worst |t| 2.6 against 6.9,
/// checked by hand; CI leaves it out for time.)
fn check_sample_counts(path: &str) {
    let counts = |light_paths, joins| Estimator {
        light_paths,
        joins,
        ..Default::default()
    };
    // `auto` with its probes and a fixed mixture of technique masks after them
    // (the image's four regions: path tracing, and with light tracing, joins or
    // both), and with its own choice.
    let fixed = |masks, light_paths| Estimator {
        auto_fixed: Some(FixedChoice { masks, light_paths }),
        ..Default::default()
    };
    let configs = [
        (IntegratorKind::Bdpt, Weights::Power, Estimator::default()),
        (IntegratorKind::Bdpt, Weights::Power, counts(0.25, None)),
        (IntegratorKind::Bdpt, Weights::Balance, counts(2.0, Some(3))),
        (IntegratorKind::Bdpt, Weights::Paper, counts(0.5, Some(2))),
        (
            IntegratorKind::Auto,
            Weights::Power,
            fixed([0, 2, 1, 3], 0.25),
        ),
        (
            IntegratorKind::Auto,
            Weights::Balance,
            fixed([3, 1, 2, 0], 2.0),
        ),
        (IntegratorKind::Auto, Weights::Power, Estimator::default()),
    ];
    check_estimators(path, &common::load(path), &configs);
}

/// `auto` with its own probes and choice on shipped scene `name`, against bdpt/power
/// (against vcm on the mirror caustic, whose caustic only merging converges on at this
/// budget; where `auto` merges it is consistent as vcm is, with the same radii). A
/// scene without lights is lit by the studio, as `render` lights it.
fn check_auto(name: &str) {
    let path = format!("scenes/{name}/{name}.gltf");
    let scene = common::load(&path);
    let baseline = if name == "mirror-caustic" {
        IntegratorKind::Vcm
    } else {
        IntegratorKind::Bdpt
    };
    let configs = [
        (baseline, Weights::Power, Estimator::default()),
        (IntegratorKind::Auto, Weights::Power, Estimator::default()),
    ];
    if halfway::lights::Lights::build(&scene).is_empty() {
        common::with_environment(halfway::environment::Environment::studio(), || {
            check_estimators(&path, &scene, &configs)
        });
    } else {
        check_estimators(&path, &scene, &configs);
    }
}

#[test]
fn auto_is_unbiased_on_the_spot_scene() {
    check_auto("spot");
}

#[test]
fn auto_is_unbiased_on_the_glossy_scene() {
    check_auto("glossy");
}

#[test]
fn auto_is_unbiased_on_the_caustic_scene() {
    check_auto("caustic");
}

#[test]
fn auto_is_consistent_on_the_mirror_caustic() {
    check_auto("mirror-caustic");
}

#[test]
fn auto_is_unbiased_in_the_furnace() {
    check_auto("furnace");
}

#[test]
fn auto_is_unbiased_in_the_directly_lit_room() {
    check_auto("room-direct");
}

#[test]
fn auto_is_unbiased_in_the_indirectly_lit_room() {
    check_auto("room-indirect");
}

#[test]
fn auto_is_unbiased_in_the_environment_furnace() {
    check_auto("env-furnace");
}

#[test]
fn auto_is_unbiased_on_the_environment_object() {
    check_auto("env-object");
}

#[test]
fn auto_is_unbiased_in_the_environment_interior() {
    check_auto("env-interior");
}

#[test]
fn sample_counts_are_unbiased_on_the_cornell_box() {
    check_sample_counts("scenes/cornell-box/cornell-box.gltf");
}

#[test]
fn estimators_agree_on_the_cornell_box() {
    check_scene("scenes/cornell-box/cornell-box.gltf");
}

#[test]
fn estimators_agree_on_the_caustic_scene() {
    check_scene("scenes/caustic/caustic.gltf");
}

#[test]
fn estimators_agree_on_the_glossy_scene() {
    check_scene("scenes/glossy/glossy.gltf");
}

/// Normal maps (a field of bumps tilting the shading normal by up to 55°, with a band
/// of texels that point below the surface) on every wall and box: the shading normals
/// make the BSDF non-symmetric, and light tracing and the light-walk strategies agree
/// with path tracing only through the adjoint correction (docs/algorithm.md §5).
///
/// Checked by hand once: with the correction's factor set to 1, `lt` differs from
/// `bdpt/power` by 155 standard errors and `pt` by 111 (limit 7.3).
#[test]
fn estimators_agree_on_a_normal_mapped_cornell_box() {
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let n = 32;
    let texels = (0..n * n)
        .map(|i| {
            let (x, y) = ((i % n) as f32 / n as f32, (i / n) as f32 / n as f32);
            let tau = std::f32::consts::TAU;
            // The gradient of sin(τx)·sin(τy), steep enough to tilt by up to 55°.
            let (dx, dy) = (
                (tau * x).cos() * (tau * y).sin(),
                (tau * x).sin() * (tau * y).cos(),
            );
            let below = (0.45..0.55).contains(&y);
            let n = glam::Vec3::new(-1.4 * dx, -1.4 * dy, if below { -0.3 } else { 1.0 });
            common::encode_normal(n.normalize())
        })
        .collect();
    common::with_normal_map(&mut scene, n as u32, texels, 2.0);
    check("normal-mapped cornell-box", &scene);
}

/// The Cornell box without its front wall, lit by its ceiling light and by a
/// directional light shining in through the opening (a delta direction: next-event
/// estimation along it, light walks from a disk covering the scene).
#[test]
fn estimators_agree_on_a_room_lit_by_a_directional_light() {
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    scene.instances.retain(|i| i.node_name != "wall_front");
    scene.geometry = halfway::scene::flatten(&scene.meshes, &scene.instances);
    scene.punctual_lights.push(halfway::scene::PunctualLight {
        name: "sun".into(),
        kind: halfway::scene::PunctualKind::Directional,
        position: glam::Vec3::ZERO,
        direction: glam::Vec3::new(0.25, -0.45, -1.0).normalize(),
        intensity: glam::Vec3::new(1.2, 1.0, 0.8),
        range: None,
    });
    check("cornell-box, open, directional light", &scene);
}

/// The Cornell box whose ceiling light is textured (a bright disc on a dim ground):
/// light points are sampled by radiance, and every strategy must find the same
/// density for them (`Lights::pdf_pos`) for the weights to sum to one.
#[test]
fn estimators_agree_under_a_textured_emitter() {
    check(
        "cornell-box, textured light",
        &common::cornell_with_textured_light(),
    );
}

/// An object under the shipped sky (a sun of 0.75° radius and 5000 times the sky's
/// radiance): eye paths that escape, next-event estimation of the map, light walks
/// from the scene's disk and their joins to the camera, with a mirror and a glass
/// sphere in view (whose pixels light tracing cannot render, and is not judged on).
/// Path tracing is left out here: the sun reflected by the mirror onto the diffuse
/// sphere and the ground is a path it finds only by hitting the sun after the mirror,
/// once in millions of samples, so its estimates are heavy-tailed and their means
/// sit low in those blocks (3 to 5% at this budget, 7 to 10 standard errors that
/// underestimate themselves); `estimators_agree_under_a_softer_sun` judges it.
#[test]
fn estimators_agree_under_an_hdr_sky() {
    let scene = common::load("scenes/env-object/env-object.gltf");
    let skip: Vec<(IntegratorKind, Weights)> =
        WEIGHTS.iter().map(|&w| (IntegratorKind::Pt, w)).collect();
    common::with_environment(common::sky(0.0), || {
        check_configs("env-object, sky", &scene, &skip)
    });
}

/// The same object, every estimator path tracing included, under a map whose sun
/// path tracing can find through the mirror: 3° in radius, 400 times the sky.
#[test]
fn estimators_agree_under_a_softer_sun() {
    let scene = common::load("scenes/env-object/env-object.gltf");
    let (w, h) = (128u32, 64u32);
    let sun = glam::Vec3::new(
        35f32.to_radians().cos() * 45f32.to_radians().cos(),
        35f32.to_radians().sin(),
        35f32.to_radians().cos() * 45f32.to_radians().sin(),
    );
    let texels = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let phi = (x as f32 + 0.5) / w as f32 * std::f32::consts::TAU - std::f32::consts::PI;
            let theta = (y as f32 + 0.5) / h as f32 * std::f32::consts::PI;
            let d = glam::Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            if d.dot(sun) > 3f32.to_radians().cos() {
                [200.0, 190.0, 170.0]
            } else if d.y > 0.0 {
                [0.3 + 0.2 * d.y, 0.45 + 0.2 * d.y, 0.8]
            } else {
                [0.2, 0.18, 0.15]
            }
        })
        .collect();
    let image = halfway::scene::environment::EnvironmentImage {
        width: w,
        height: h,
        texels,
    };
    let env = halfway::environment::Environment::from_image(&image, 1.0, 0.0).unwrap();
    common::with_environment(env, || check("env-object, softer sun", &scene));
}

/// The same object under a uniform environment.
#[test]
fn estimators_agree_under_a_uniform_environment() {
    let scene = common::load("scenes/env-object/env-object.gltf");
    let env = halfway::environment::Environment::uniform(glam::Vec3A::new(0.8, 0.9, 1.0));
    common::with_environment(env, || check("env-object, uniform", &scene));
}

/// The Cornell box without its front wall, lit by its ceiling light and by the sky
/// through the opening: the emitter choice divides between the scene's light and the
/// environment, and every strategy must weigh both the same way.
#[test]
fn estimators_agree_with_the_sky_beside_a_scene_light() {
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    scene.instances.retain(|i| i.node_name != "wall_front");
    scene.geometry = halfway::scene::flatten(&scene.meshes, &scene.instances);
    // Turned by −45° (azimuth 45° to 90°), so that the sun shines in through the
    // opening (+Z).
    common::with_environment(common::sky(-45.0), || {
        check("cornell-box, open, sky", &scene)
    });
}

/// Light tracing gives every path weight one whatever the weighting: the images are
/// identical, sample for sample.
#[test]
fn light_tracing_ignores_the_weighting() {
    let scene = common::load("scenes/glossy/glossy.gltf");
    let render = |weights| {
        let s = RenderSettings {
            spp: Some(2),
            integrator: IntegratorKind::Lt,
            weights,
            seed: 5,
            ..Default::default()
        };
        common::render_scene(&scene, 32, 32, &s, Backend::Bvh).pixels
    };
    let base = render(Weights::Power);
    for w in &WEIGHTS[1..] {
        assert_eq!(render(*w), base, "{w:?}");
    }
}

/// Alpha: a BLEND box (α = 0.5) and a MASK quad of checker holes in the Cornell box.
/// Walks reach blended vertices with probability α and shadow rays pass them with
/// 1 − α, so every strategy and weighting must still give the same image.
#[test]
fn estimators_agree_with_alpha_blend_and_mask() {
    check("cornell-box with alpha", &common::cornell_with_alpha());
}

/// A thin lens (aperture 0.25 m, focused on the tall box 2.9 m away): eye rays leave
/// points spread over the lens, and light tracing joins every light vertex to a lens
/// point sampled for it, so the image is blurred the same way by every strategy.
#[test]
fn estimators_agree_through_a_thin_lens() {
    let scene = common::load("scenes/cornell-box/cornell-box.gltf");
    common::with_lens(0.25, 2.9, || check("cornell-box, thin lens", &scene));
}

/// The paper's BRDF (`--brdf phong`): the glossy scene's metals and plastics as
/// modified Phong lobes, joined, sampled and weighted by every strategy.
#[test]
fn estimators_agree_under_the_phong_brdf() {
    let mut scene = common::load("scenes/glossy/glossy.gltf");
    scene.brdf = halfway::bsdf::BrdfModel::Phong;
    check("glossy, phong", &scene);
}

/// Rough transmission (lobe G): the mirror sphere made rough glass bounding a volume
/// (roughness 0.3, ior 1.5, lightly absorbing) and the tall box a rough thin wall
/// (roughness 0.5). Joins now end on glass and pass through it, so every strategy
/// takes part, and all must agree.
///
/// Except `bdpt/paper`, which is unbiased here but does not converge within this
/// budget: the paper's weights give a join at a diffuse eye vertex its full weight
/// whatever the light vertex is, so the caustic through the sphere comes from joining
/// the floor to the point where the light left the glass, which lands in the narrow
/// lobe only rarely and then with a huge value. Measured: 9% low in the block under
/// the sphere at 16 and at 64 spp alike (|t| 11 and 20) while the seven others agreed;
/// split by strategy, the joins from a light vertex that left the glass carried 1/200
/// of the share light tracing gives those paths (23 of 6 735 such joins unoccluded).
/// At roughness 0.6 it agrees (|t| 2.95), at 0.5 it is at 5.8 of a limit of 7.3.
/// `pt/paper` has no joins and is judged.
#[test]
fn estimators_agree_with_rough_glass() {
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let mut glass = |node: &str, roughness: f32, volume: bool| {
        let mesh = scene
            .instances
            .iter()
            .find(|i| i.node_name == node)
            .expect("node")
            .mesh as usize;
        scene.materials.push(halfway::scene::Material {
            name: format!("rough glass {roughness}"),
            base_color: glam::Vec4::new(0.95, 0.95, 0.9, 1.0),
            metallic: 0.0,
            roughness,
            transmission: 1.0,
            thickness: if volume { 1.0 } else { 0.0 },
            attenuation_color: glam::Vec3::new(0.6, 0.8, 0.9),
            attenuation_distance: 1.0,
            ..Default::default()
        });
        let m = scene.materials.len() as u32 - 1;
        for t in &mut scene.meshes[mesh].triangle_material {
            *t = m;
        }
    };
    glass("mirror_sphere", 0.3, true);
    glass("tall_box", 0.5, false);
    scene.geometry = halfway::scene::flatten(&scene.meshes, &scene.instances);
    check_configs(
        "cornell-box with rough glass",
        &scene,
        &[(IntegratorKind::Bdpt, Weights::Paper)],
    );
}

/// A diffuse plate and a diffuse cube inside a smooth, absorbing glass block on the
/// Cornell box's floor: every path to them refracts at least twice, so pt reaches
/// them through the light's refracted image and bdpt largely through light walks.
/// pt and bdpt once differed here (7.7σ at 32², K = 12, then 1.7–3.2 on other
/// seeds); at 64² and K = 16 the worst |t| was 3.8 over three seeds with the
/// plate alone and 3.7 over two with the cube (limit 7.2): a heavy tail, not a bias.
/// Joins with both ends inside the block are rare (a light walk must refract in
/// first), so this checks the walks through the glass more than those joins.
#[test]
fn estimators_agree_inside_a_glass_block() {
    use glam::{Vec3, Vec4};
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    scene.materials.push(halfway::scene::Material {
        name: "glass block".into(),
        base_color: Vec4::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        thickness: 1.0,
        // Strong: a path to the plate and out loses a third or more of its light.
        attenuation_color: Vec3::new(0.5, 0.7, 0.9),
        attenuation_distance: 0.3,
        ..Default::default()
    });
    let glass = scene.materials.len() as u32 - 1;
    scene.materials.push(halfway::scene::Material {
        name: "plate".into(),
        base_color: Vec4::new(0.8, 0.7, 0.3, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        double_sided: true,
        ..Default::default()
    });
    let plate = scene.materials.len() as u32 - 1;
    common::add_box(
        &mut scene,
        Vec3::new(-0.45, 0.01, 0.6),
        Vec3::new(0.35, 0.5, 1.4),
        glass,
    );
    let v = Vec3::new;
    common::add_triangles(
        &mut scene,
        "plate",
        &[
            [v(-0.3, 0.25, 0.75), v(0.2, 0.25, 0.75), v(0.2, 0.25, 1.25)],
            [v(-0.3, 0.25, 0.75), v(0.2, 0.25, 1.25), v(-0.3, 0.25, 1.25)],
        ],
        plate,
    );
    common::add_box(
        &mut scene,
        Vec3::new(0.05, 0.02, 0.8),
        Vec3::new(0.25, 0.2, 1.0),
        plate,
    );
    check_configs(
        "cornell-box with a plate in a glass block",
        &scene,
        &[(IntegratorKind::Bdpt, Weights::Paper)],
    );
}

/// Motion blur: the Cornell box's ceiling light slides along x and grows, and a box
/// slides across the room under it during the shutter (three time steps, so rays
/// cross segments). Every sample's walks and joins share one time, and the light's
/// density is its area at that time: each estimator converges to the same blurred
/// image. Checked by hand once: with the light walk at a time of its own, lt fails
/// (10 standard errors); with the light's area taken when the shutter opens, pt and
/// bdpt do (95).
/// Some weightings are left out to keep the test's time down; each of the three
/// integrators and three weightings is judged.
#[test]
fn estimators_agree_under_motion_blur() {
    use glam::Vec3;
    let mut scene = common::load("scenes/cornell-box/cornell-box.gltf");
    let plate = scene.materials.len() as u32;
    scene.materials.push(halfway::scene::Material {
        name: "occluder".into(),
        base_color: glam::Vec4::new(0.7, 0.7, 0.7, 1.0),
        metallic: 0.0,
        roughness: 0.6,
        ..Default::default()
    });
    common::add_box(
        &mut scene,
        Vec3::new(-0.2, 1.3, -0.2),
        Vec3::new(0.2, 1.45, 0.2),
        plate,
    );
    let centre = Vec3::new(0.0, 1.99, 0.0);
    let light = move |p: Vec3, t: f32| {
        let s = 0.6 + 0.8 * t;
        centre + (p - centre) * Vec3::new(s, 1.0, s) + Vec3::new(0.5 * t - 0.25, 0.0, 0.0)
    };
    // Faster, and not linear over the two segments.
    let occluder = |p: Vec3, t: f32| p + Vec3::new(1.2 * t * t - 0.6, 0.0, 0.2 * t);
    common::with_motion(
        &mut scene,
        3,
        &[
            ("ceiling_light_emit", &light),
            ("ceiling_light_body", &light),
            ("box", &occluder),
        ],
    );
    // A pooled estimator: every walk of a pass at the pass's time.
    let pooled = Estimator {
        light_paths: 0.5,
        joins: Some(2),
        ..Default::default()
    };
    let paper = Estimator::default();
    check_estimators(
        "cornell-box with a moving light and occluder",
        &scene,
        &[
            (IntegratorKind::Bdpt, Weights::Power, paper),
            (IntegratorKind::Pt, Weights::Power, paper),
            (IntegratorKind::Pt, Weights::Nee, paper),
            (IntegratorKind::Bdpt, Weights::Balance, paper),
            (IntegratorKind::Bdpt, Weights::Paper, paper),
            (IntegratorKind::Bdpt, Weights::Power, pooled),
            (IntegratorKind::Lt, Weights::Power, paper),
        ],
    );
}
