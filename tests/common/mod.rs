//! Helpers shared by the rendering tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use halfway::accel::{self, Backend};
use halfway::camera::{image_size, Camera};
use halfway::integrator::RenderContext;
use halfway::lights::Lights;
use halfway::render::{render, RenderResult, RenderSettings};
use halfway::scene::{self, Scene};

/// The `halfway` binary with `args`, run from the project root.
pub fn command(args: &[&str]) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_halfway"));
    c.args(args).current_dir(root());
    c
}

pub fn halfway(args: &[&str]) -> std::process::Output {
    command(args).output().expect("run halfway")
}

pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn load(rel: &str) -> Scene {
    scene::load(&root().join(rel), &Default::default()).unwrap_or_else(|e| panic!("{e}"))
}

thread_local! {
    /// The thin lens (aperture, focus distance) that `camera` gives every camera it
    /// builds on this thread, if any: see `with_lens`.
    static LENS: std::cell::Cell<Option<(f32, f32)>> = const { std::cell::Cell::new(None) };
}

/// Runs `f` with a thin lens of diameter `aperture` focused at `focus` on every camera
/// `camera` builds (so on every render of this file's helpers).
#[allow(dead_code)]
pub fn with_lens<R>(aperture: f32, focus: f32, f: impl FnOnce() -> R) -> R {
    LENS.with(|l| l.set(Some((aperture, focus))));
    let r = f();
    LENS.with(|l| l.set(None));
    r
}

thread_local! {
    /// The environment that `render_scene` lights every scene with on this thread,
    /// if any: see `with_environment`.
    static ENV: std::cell::RefCell<Option<halfway::environment::Environment>> =
        const { std::cell::RefCell::new(None) };
}

/// Runs `f` with `env` lighting every render of this file's helpers.
#[allow(dead_code)]
pub fn with_environment<R>(env: halfway::environment::Environment, f: impl FnOnce() -> R) -> R {
    ENV.with(|e| *e.borrow_mut() = Some(env));
    let r = f();
    ENV.with(|e| *e.borrow_mut() = None);
    r
}

/// The shipped sky (`scenes/sky/sky.hdr`), turned `degrees` about +Y.
#[allow(dead_code)]
pub fn sky(degrees: f32) -> halfway::environment::Environment {
    let image = halfway::scene::environment::read(&root().join("scenes/sky/sky.hdr")).unwrap();
    halfway::environment::Environment::from_image(&image, 1.0, degrees).unwrap()
}

/// The scene's first camera (or automatic framing) at the size `image_size` resolves.
pub fn camera(scene: &Scene, width: u32, height: u32) -> Camera {
    let desc = scene.cameras.first();
    let (w, h) = image_size(desc, Some(width), Some(height));
    let c = match desc {
        Some(d) => Camera::from_desc(d, w, h),
        None => Camera::auto_frame(&scene.bounds(), w, h),
    };
    match LENS.with(|l| l.get()) {
        Some((aperture, focus)) => c.with_lens(aperture, focus).expect("lens"),
        None => c,
    }
}

/// The raster positions of a `g` × `g` grid of points at the centres of the cells of
/// pixel (x, y), row by row: the quadrature of the tests' per-pixel predictions.
#[allow(dead_code)]
pub fn pixel_grid(x: u32, y: u32, g: u32) -> impl Iterator<Item = glam::Vec2> {
    (0..g * g).map(move |k| {
        glam::Vec2::new(
            x as f32 + ((k % g) as f32 + 0.5) / g as f32,
            y as f32 + ((k / g) as f32 + 0.5) / g as f32,
        )
    })
}

/// Where `ray` meets the floor of the spot and directional scenes (the square
/// |x|, |z| ≤ 2 of the plane y = 0), if it does.
#[allow(dead_code)]
pub fn floor_hit(ray: &halfway::accel::Ray) -> Option<glam::Vec3> {
    let t = -ray.origin.y / ray.dir.y;
    let p = ray.origin + t * ray.dir;
    (t > 0.0 && p.x.abs() <= 2.0 && p.z.abs() <= 2.0).then_some(p.into())
}

/// Renders with the scene's first camera (or automatic framing) and checks that no
/// pixel is NaN or infinite and no sample was rejected.
pub fn render_scene(
    scene: &Scene,
    width: u32,
    height: u32,
    settings: &RenderSettings,
    backend: Backend,
) -> RenderResult {
    let camera = camera(scene, width, height);
    let lights = Lights::with_environment(scene, ENV.with(|e| e.borrow().clone()));
    let accel = accel::build(scene, backend).expect("backend");
    let ctx = RenderContext::new(scene, accel.query.as_ref(), &lights, &camera);
    let r = render(&ctx, settings, &AtomicBool::new(false), &|_| {}).expect("render");
    assert!(
        r.pixels.iter().flatten().all(|v| v.is_finite()),
        "NaN or Inf pixel"
    );
    assert_eq!(r.rejected_samples, 0, "samples rejected as NaN/Inf");
    r
}

pub fn read_exr(path: &Path) -> (u32, u32, Vec<[f32; 3]>) {
    halfway::film::read_exr(path).unwrap()
}

/// Block-wise z-scores of `image` against `reference`: for each block and channel, the
/// difference of the block means divided by its standard error, which combines the
/// render's per-pixel variance estimate and the reference's own noise.
pub fn block_z_scores(
    image: &[[f32; 3]],
    variance: &[[f32; 3]],
    reference: &[[f32; 3]],
    reference_relmse: f64,
    width: usize,
    block: usize,
) -> Vec<f64> {
    let height = image.len() / width;
    let mut z = Vec::new();
    for by in (0..height).step_by(block) {
        for bx in (0..width).step_by(block) {
            for c in 0..3 {
                let (mut d, mut var, mut n) = (0.0f64, 0.0f64, 0.0f64);
                for y in by..(by + block).min(height) {
                    for x in bx..(bx + block).min(width) {
                        let i = y * width + x;
                        let r = reference[i][c] as f64;
                        d += image[i][c] as f64 - r;
                        // relMSE noise of the reference, per pixel: σ² ≈ relMSE·(r² + 0.01).
                        var += variance[i][c] as f64 + reference_relmse * (r * r + 0.01);
                        n += 1.0;
                    }
                }
                let se = var.sqrt() / n;
                let mean_d = d / n;
                z.push(if se > 0.0 {
                    mean_d / se
                } else if mean_d == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                });
            }
        }
    }
    z
}

/// The two-sided normal quantile for a Bonferroni-corrected family of `m` tests at
/// overall level `alpha` (bisection on the complementary error function).
pub fn bonferroni_z(alpha: f64, m: usize) -> f64 {
    let target = alpha / m as f64;
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if erfc(mid / std::f64::consts::SQRT_2) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

fn erfc(x: f64) -> f64 {
    // Q(1/2, x²) = erfc(x) for x ≥ 0.
    halfway::stats::gamma_q(0.5, x * x)
}

/// For each pixel of a `width`×`height` render with the scene's first camera: whether
/// any of a few camera rays through it first hits a surface whose BSDF is purely delta
/// (mirror, smooth glass). Light tracing (t = 1) cannot sample those pixels' paths.
pub fn sees_delta_surface(scene: &Scene, width: u32, height: u32) -> Vec<bool> {
    use glam::Vec2;
    let camera = camera(scene, width, height);
    let accel = accel::build(scene, Backend::Bvh).expect("backend");
    let mut out = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let offsets = [
                (0.5, 0.5),
                (0.01, 0.01),
                (0.99, 0.01),
                (0.01, 0.99),
                (0.99, 0.99),
            ];
            out.push(offsets.iter().any(|&(dx, dy)| {
                let ray = camera.generate_ray(Vec2::new(x as f32 + dx, y as f32 + dy));
                accel
                    .query
                    .intersect(&ray, f32::INFINITY)
                    .is_some_and(|hit| {
                        let sh = halfway::shading::surface_hit(scene, &hit);
                        halfway::shading::bsdf_at(scene, &sh).is_delta()
                    })
            }));
        }
    }
    out
}

/// Mean and standard error of the mean of independent estimates.
pub fn mean_se(v: &[f64]) -> (f64, f64) {
    let k = v.len() as f64;
    let m = v.iter().sum::<f64>() / k;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1.0);
    (m, (var / k).sqrt())
}

/// Welch's t statistic and its Welch–Satterthwaite degrees of freedom for two
/// independent means with standard errors `se_a` and `se_b` from `ka` and `kb` samples.
pub fn welch(m_a: f64, se_a: f64, ka: usize, m_b: f64, se_b: f64, kb: usize) -> (f64, f64) {
    let (va, vb) = (se_a * se_a, se_b * se_b);
    let se = (va + vb).sqrt();
    let t = if se > 0.0 {
        (m_a - m_b) / se
    } else if m_a == m_b {
        0.0
    } else {
        f64::INFINITY
    };
    let dof = if va + vb > 0.0 {
        (va + vb).powi(2) / (va * va / (ka as f64 - 1.0) + vb * vb / (kb as f64 - 1.0))
    } else {
        (ka + kb - 2) as f64
    };
    (t, dof)
}

/// Per block and channel: the block's mean and the variance of that mean estimated
/// from the render's own samples (the film's per-pixel variance; it leaves out the
/// splats' share, so it is a lower bound for `lt` and `bdpt`).
pub fn block_means(r: &RenderResult, size: usize, block: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let npix = (block * block) as f64;
    for by in (0..size).step_by(block) {
        for bx in (0..size).step_by(block) {
            for c in 0..3 {
                let (mut s, mut var) = (0.0f64, 0.0f64);
                for y in by..by + block {
                    for x in bx..bx + block {
                        s += r.pixels[y * size + x][c] as f64;
                        var += r.variance[y * size + x][c] as f64;
                    }
                }
                out.push((s / npix, var / (npix * npix)));
            }
        }
    }
    out
}

/// Mean and standard error over the K renders. The standard error is the larger of
/// the spread between renders and the renders' own sample variance: with rare bright
/// paths (path tracing a caustic) K renders often all miss them and the spread alone
/// underestimates the error, while the sample variance over every sample does not.
pub fn mean_se_pooled(v: &[(f64, f64)]) -> (f64, f64) {
    let means: Vec<f64> = v.iter().map(|x| x.0).collect();
    let (m, se_between) = mean_se(&means);
    let k = v.len() as f64;
    let se_within = (v.iter().map(|x| x.1).sum::<f64>() / (k * k)).sqrt();
    (m, se_between.max(se_within))
}

/// Renders `scene` K times (`settings(k)` for k = 0 … K−1, each with its own seed) at
/// `size`² and returns, per block·channel of `block_means`, the K (mean, variance)
/// pairs.
pub fn block_estimates(
    scene: &Scene,
    size: u32,
    block: usize,
    k: u32,
    settings: impl Fn(u32) -> RenderSettings,
) -> Vec<Vec<(f64, f64)>> {
    let runs: Vec<Vec<(f64, f64)>> = (0..k)
        .map(|i| {
            let r = render_scene(scene, size, size, &settings(i), Backend::Bvh);
            block_means(&r, size as usize, block)
        })
        .collect();
    (0..runs[0].len())
        .map(|b| runs.iter().map(|r| r[b]).collect())
        .collect()
}

/// Gives every mesh per-corner texture coordinates and tangents from a planar
/// projection of each triangle, and every non-emitting material the normal map
/// `texels` (`size`², linear RGBA8, repeating, `tiles` repeats per unit of length).
/// The tangent is the x axis projected onto the triangle's plane (z where the
/// triangle faces along x), so on axis-aligned walls the whole frame is exact; the
/// bitangent is n × t (handedness 1) and v runs against it, as glTF's v runs down
/// the image while the map's +Y is up. Vertex normals are dropped (flat shading).
pub fn with_normal_map(scene: &mut Scene, size: u32, texels: Vec<[u8; 4]>, tiles: f32) {
    use glam::{Vec2, Vec3};
    use halfway::scene::texture::{Texels, Texture, TextureRef, Wrap};
    scene.textures.push(Texture {
        name: "test normal map".into(),
        width: size,
        height: size,
        srgb: false,
        texels: Texels::Rgba8(texels),
        wrap_s: Wrap::Repeat,
        wrap_t: Wrap::Repeat,
        nearest: false,
    });
    let texture = scene.textures.len() as u32 - 1;
    for m in scene.materials.iter_mut().filter(|m| !m.is_emissive()) {
        m.normal_tex = Some(TextureRef {
            texture,
            texcoord: 0,
            transform: None,
        });
        m.normal_scale = 1.0;
    }
    for mesh in &mut scene.meshes {
        let (mut p, mut uv, mut tan) = (Vec::new(), Vec::new(), Vec::new());
        for tri in &mesh.indices {
            let c = tri.map(|i| mesh.positions[i as usize]);
            let n = (c[1] - c[0]).cross(c[2] - c[0]).normalize_or_zero();
            let axis = if n.x.abs() < 0.9 { Vec3::X } else { Vec3::Z };
            let t = (axis - n * n.dot(axis)).normalize_or_zero();
            let b = n.cross(t);
            for q in c {
                p.push(q);
                uv.push(Vec2::new(q.dot(t), -q.dot(b)) * tiles);
                tan.push(t.extend(1.0));
            }
        }
        let n = mesh.indices.len() as u32;
        mesh.indices = (0..n).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        mesh.positions = p;
        mesh.uv0 = Some(uv);
        mesh.tangents = Some(tan);
        mesh.normals = None;
        mesh.colors = None;
        mesh.uv1 = None;
        mesh.triangle_smooth = vec![false; n as usize];
    }
    scene.geometry = halfway::scene::flatten(&scene.meshes, &scene.instances);
}

/// A tangent-space normal encoded as glTF stores it (`(n + 1) / 2` in RGB).
pub fn encode_normal(n: glam::Vec3) -> [u8; 4] {
    let e = |x: f32| ((x.clamp(-1.0, 1.0) * 0.5 + 0.5) * 255.0).round() as u8;
    [e(n.x), e(n.y), e(n.z), 255]
}

/// The Cornell box with its ceiling light's emission textured: a 64² map, dim (sRGB
/// 99, 0.125 linear) but for a bright disc (1.0) near one corner, over texture
/// coordinates spanning the light.
pub fn cornell_with_textured_light() -> Scene {
    cornell_with_light_texture(99)
}

/// The same with the dim part's sRGB byte `dim`.
pub fn cornell_with_light_texture(dim: u8) -> Scene {
    use glam::Vec2;
    use halfway::scene::texture::{Texels, Texture, TextureRef, Wrap};
    let mut scene = load("scenes/cornell-box/cornell-box.gltf");
    let n = 64u32;
    let texels = (0..n * n)
        .map(|i| {
            let (x, y) = ((i % n) as f32 / n as f32, (i / n) as f32 / n as f32);
            let bright = (x - 0.25).powi(2) + (y - 0.3).powi(2) < 0.15f32.powi(2);
            let v = if bright { 255 } else { dim };
            [v, v, v, 255]
        })
        .collect();
    scene.textures.push(Texture {
        name: "light pattern".into(),
        width: n,
        height: n,
        srgb: true,
        texels: Texels::Rgba8(texels),
        wrap_s: Wrap::Clamp,
        wrap_t: Wrap::Clamp,
        nearest: false,
    });
    let texture = scene.textures.len() as u32 - 1;
    let inst = scene
        .instances
        .iter()
        .find(|i| i.node_name == "ceiling_light_emit")
        .expect("ceiling light");
    let mesh = &mut scene.meshes[inst.mesh as usize];
    let (lo, hi) = mesh.positions.iter().fold(
        (
            glam::Vec3::splat(f32::INFINITY),
            glam::Vec3::splat(f32::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    mesh.uv0 = Some(
        mesh.positions
            .iter()
            .map(|p| Vec2::new((p.x - lo.x) / (hi.x - lo.x), (p.z - lo.z) / (hi.z - lo.z)))
            .collect(),
    );
    let material = mesh.triangle_material[0] as usize;
    scene.materials[material].emissive_tex = Some(TextureRef {
        texture,
        texcoord: 0,
        transform: None,
    });
    scene.geometry = halfway::scene::flatten(&scene.meshes, &scene.instances);
    scene
}

/// Per block of `block`² pixels of an n × n image (row by row): the mean of
/// `expected` over the block, and the mean and standard error over the K `runs` of
/// their block means in `channel`.
pub fn blocks_against_exact(
    runs: &[Vec<[f32; 3]>],
    channel: usize,
    expected: &[f64],
    n: usize,
    block: usize,
) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    for by in 0..n / block {
        for bx in 0..n / block {
            let mean_of = |img: &dyn Fn(usize) -> f64| {
                let mut s = 0.0;
                for y in by * block..(by + 1) * block {
                    for x in bx * block..(bx + 1) * block {
                        s += img(y * n + x);
                    }
                }
                s / (block * block) as f64
            };
            let exact = mean_of(&|i| expected[i]);
            let v: Vec<f64> = runs
                .iter()
                .map(|r| mean_of(&|i| r[i][channel] as f64))
                .collect();
            let (m, se) = mean_se(&v);
            out.push((exact, m, se));
        }
    }
    out
}

/// Flat-shaded triangles (each three points) with one material, as one new mesh
/// instance.
pub fn add_triangles(scene: &mut Scene, name: &str, tris: &[[glam::Vec3; 3]], material: u32) {
    let mesh = halfway::scene::Mesh {
        name: name.into(),
        positions: tris.iter().flatten().copied().collect(),
        indices: (0..tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect(),
        triangle_material: vec![material; tris.len()],
        triangle_smooth: vec![false; tris.len()],
        ..Default::default()
    };
    scene.add_mesh_instance(mesh, glam::Mat4::IDENTITY);
}

/// A closed axis-aligned box, faces wound outwards, as one new mesh instance.
pub fn add_box(scene: &mut Scene, lo: glam::Vec3, hi: glam::Vec3, material: u32) {
    use glam::Vec3;
    let c = |i: u32| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    // Each face's corners counter-clockwise seen from outside: −z, +z, −y, +y, −x, +x.
    let faces = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris: Vec<[Vec3; 3]> = faces
        .iter()
        .flat_map(|f| [[c(f[0]), c(f[1]), c(f[2])], [c(f[0]), c(f[2]), c(f[3])]])
        .collect();
    add_triangles(scene, "box", &tris, material);
}

/// The worst |t| of Welch's test over the block·channels of two sets of K-render
/// block estimates (`block_estimates`), standard errors by `mean_se_pooled`.
pub fn worst_welch_t(a: &[Vec<(f64, f64)>], b: &[Vec<(f64, f64)>]) -> f64 {
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        let (ma, sa) = mean_se_pooled(x);
        let (mb, sb) = mean_se_pooled(y);
        worst = worst.max(welch(mb, sb, y.len(), ma, sa, x.len()).0.abs());
    }
    worst
}

/// The pixels of K renders of `size`² (`settings(k)` for k = 0 … K−1).
pub fn render_runs(
    scene: &Scene,
    size: u32,
    k: u32,
    settings: impl Fn(u32) -> RenderSettings,
) -> Vec<Vec<[f32; 3]>> {
    (0..k)
        .map(|i| render_scene(scene, size, size, &settings(i), Backend::Bvh).pixels)
        .collect()
}

/// A texture of `checks`² squares whose alpha alternates between 0 and 255 (colour
/// white), nearest-neighbour so the edges stay sharp.
pub fn checker_alpha_texture(scene: &mut Scene, checks: u32) -> u32 {
    use halfway::scene::texture::{Texels, Texture, Wrap};
    let n = 8 * checks;
    let texels = (0..n * n)
        .map(|i| {
            let (x, y) = ((i % n) / 8, (i / n) / 8);
            [255, 255, 255, if (x + y) % 2 == 0 { 255 } else { 0 }]
        })
        .collect();
    scene.textures.push(Texture {
        name: "alpha checker".into(),
        width: n,
        height: n,
        srgb: true,
        texels: Texels::Rgba8(texels),
        wrap_s: Wrap::Clamp,
        wrap_t: Wrap::Clamp,
        nearest: true,
    });
    scene.textures.len() as u32 - 1
}

/// The Cornell box with alpha: the tall box made a white diffuse BLEND material of
/// α = 0.5, and a double-sided MASK quad (a 4 × 4 checker of holes, cutoff 0.5)
/// standing across the room in front of the boxes.
pub fn cornell_with_alpha() -> Scene {
    use glam::{Vec2, Vec3, Vec4};
    use halfway::scene::{AlphaMode, Material, Mesh, TextureRef};
    let mut scene = load("scenes/cornell-box/cornell-box.gltf");
    scene.materials.push(Material {
        name: "blend white".into(),
        base_color: Vec4::new(0.8, 0.8, 0.8, 0.5),
        metallic: 0.0,
        specular: 0.0,
        alpha_mode: AlphaMode::Blend,
        ..Default::default()
    });
    let blend = scene.materials.len() as u32 - 1;
    let tall = scene
        .instances
        .iter()
        .find(|i| i.node_name == "tall_box")
        .expect("tall box")
        .mesh;
    for m in &mut scene.meshes[tall as usize].triangle_material {
        *m = blend;
    }
    let texture = checker_alpha_texture(&mut scene, 4);
    scene.materials.push(Material {
        name: "mask".into(),
        base_color: Vec4::new(0.3, 0.7, 0.9, 1.0),
        base_color_tex: Some(TextureRef {
            texture,
            texcoord: 0,
            transform: None,
        }),
        metallic: 0.0,
        specular: 0.0,
        alpha_mode: AlphaMode::Mask,
        alpha_cutoff: 0.5,
        double_sided: true,
        ..Default::default()
    });
    let mask = scene.materials.len() as u32 - 1;
    let (lo, hi, z) = (Vec2::new(-0.7, 0.1), Vec2::new(0.7, 1.5), 0.6);
    let quad = Mesh {
        name: "mask quad".into(),
        positions: vec![
            Vec3::new(lo.x, lo.y, z),
            Vec3::new(hi.x, lo.y, z),
            Vec3::new(hi.x, hi.y, z),
            Vec3::new(lo.x, hi.y, z),
        ],
        uv0: Some(vec![
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ]),
        indices: vec![[0, 1, 2], [0, 2, 3]],
        triangle_material: vec![mask; 2],
        triangle_smooth: vec![false; 2],
        ..Default::default()
    };
    scene.add_mesh_instance(quad, glam::Mat4::IDENTITY);
    scene
}

/// Where a vertex at p is at time t of the shutter.
pub type VertexPath = dyn Fn(glam::Vec3, f32) -> glam::Vec3;

/// Makes the instances named in `moves` move during the shutter: at time step k of
/// `steps` (time t = k / (steps − 1) of the shutter), a vertex at p of instance
/// `name` is at `f(p, t)`. The rest stays still.
pub fn with_motion(scene: &mut Scene, steps: usize, moves: &[(&str, &VertexPath)]) {
    use halfway::scene::motion::{Motion, MotionStep};
    let g = &scene.geometry;
    let mut vertex_offsets: Vec<Option<&VertexPath>> = Vec::new();
    for inst in &scene.instances {
        let n = scene.meshes[inst.mesh as usize].positions.len();
        let f = moves
            .iter()
            .find(|(m, _)| *m == inst.node_name)
            .map(|(_, f)| *f);
        vertex_offsets.extend(std::iter::repeat_n(f, n));
    }
    assert_eq!(vertex_offsets.len(), g.positions.len());
    assert!(
        moves
            .iter()
            .all(|(m, _)| scene.instances.iter().any(|i| i.node_name == *m)),
        "an instance to move is missing"
    );
    let step = |k: usize| MotionStep {
        positions: g
            .positions
            .iter()
            .zip(&vertex_offsets)
            .map(|(p, f)| match f {
                Some(f) => f(*p, k as f32 / (steps - 1) as f32),
                None => *p,
            })
            .collect(),
        normals: g.normals.clone(),
        tangents: g.tangents.clone(),
    };
    let steps: Vec<MotionStep> = (0..steps).map(step).collect();
    let moving = g
        .indices
        .iter()
        .map(|t| t.iter().any(|&i| vertex_offsets[i as usize].is_some()))
        .collect();
    scene.geometry.positions = steps[0].positions.clone();
    scene.geometry.motion = Some(Box::new(Motion {
        steps,
        moving,
        shutter: (0.0, 1.0),
    }));
}

/// A deterministic stream of uniform numbers in [0, 1) (xorshift64, 24 bits each)
/// from a nonzero `seed`, for the tests' ray sets.
pub fn unit_stream(seed: u64) -> impl FnMut() -> f32 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    }
}
