//! The environment as an emitter at infinity: radiance by direction from an
//! equirectangular image (or one uniform colour), and directions sampled in proportion
//! to luminance × solid angle with the density the lookup implies.
//!
//! The mapping is the one the Khronos glTF sample viewer and Blender use for a
//! panorama, in glTF's frame (+Y up): the image's top row is the zenith (+Y), its
//! middle column faces +X, and the columns sweep towards +Z: a direction `d` reads the
//! image at `u = 1/2 + atan2(d.z, d.x) / 2π` and `v = acos(d.y) / π` (from the top).
//! `benches/env_orientation.py` checks it against a render by Blender's Cycles.
//! A rotation by `φ` turns the whole environment right-handedly about +Y: the
//! image's +X then faces `(cos φ, 0, −sin φ)`.
//!
//! Lookups are constant over each texel (nearest), and the sampling density is
//! piecewise constant over the same texels in (u, v): the solid-angle density of a
//! direction is `p(u, v) / (2π² sin θ)`, computed from the direction by the same
//! mapping the lookup uses, so a sampled direction and a looked-up one agree exactly.

use std::f32::consts::PI;

use glam::{Vec2, Vec3A};

use crate::sampling::{uniform_sphere, Distribution2D};
use crate::scene::environment::EnvironmentImage;

/// Radiance from every direction at infinity.
#[derive(Clone, Debug)]
pub struct Environment {
    kind: Kind,
    /// What it was made from, for reports: a file, a colour, the built-in studio.
    pub source: String,
    /// The time its sampling tables took to build.
    pub build_time: std::time::Duration,
    /// Mean luminance over the sphere (by solid angle).
    mean_luminance: f32,
    /// cos φ and sin φ of the rotation about +Y.
    rotation: (f32, f32),
}

#[derive(Clone, Debug)]
enum Kind {
    Uniform(Vec3A),
    Map {
        width: u32,
        height: u32,
        /// Radiance (the image times the strength), row 0 at the zenith.
        texels: Vec<Vec3A>,
        distribution: Distribution2D,
    },
}

/// Luminance of linear Rec.709 RGB.
#[inline]
fn luminance(c: Vec3A) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Environment {
    /// One radiance from every direction.
    pub fn uniform(radiance: Vec3A) -> Environment {
        Environment {
            kind: Kind::Uniform(radiance),
            source: format!("uniform {}, {}, {}", radiance.x, radiance.y, radiance.z),
            build_time: std::time::Duration::ZERO,
            mean_luminance: luminance(radiance),
            rotation: (1.0, 0.0),
        }
    }

    /// The image scaled by `strength` and turned `rotate_degrees` about +Y; None when
    /// no texel has luminance (nothing to sample: such a map is refused when read).
    pub fn from_image(
        image: &EnvironmentImage,
        strength: f32,
        rotate_degrees: f32,
    ) -> Option<Environment> {
        let start = std::time::Instant::now();
        let (w, h) = (image.width as usize, image.height as usize);
        let texels: Vec<Vec3A> = image
            .texels
            .iter()
            .map(|t| Vec3A::from_array(*t) * strength)
            .collect();
        // Each texel's weight: its luminance times its solid angle's sin θ (at the
        // row's centre), so that bright texels near the poles, which cover little of
        // the sphere, are not oversampled.
        let weights: Vec<f32> = texels
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                let theta = PI * ((i / w) as f32 + 0.5) / h as f32;
                luminance(t).max(0.0) * theta.sin()
            })
            .collect();
        let distribution = Distribution2D::new(&weights, w, h)?;
        // Σ luminance · sin θ · Δθ · Δφ over 4π.
        let total: f64 = weights.iter().map(|&x| x as f64).sum();
        let texel = (PI as f64 / h as f64) * (2.0 * PI as f64 / w as f64);
        let mean_luminance = (total * texel / (4.0 * PI as f64)) as f32;
        let phi = rotate_degrees.to_radians();
        Some(Environment {
            source: String::new(),
            build_time: start.elapsed(),
            mean_luminance,
            kind: Kind::Map {
                width: image.width,
                height: image.height,
                texels,
                distribution,
            },
            rotation: (phi.cos(), phi.sin()),
        })
    }

    /// The image's frame from the world's: the rotation undone.
    #[inline]
    fn to_image_frame(&self, d: Vec3A) -> Vec3A {
        let (c, s) = self.rotation;
        Vec3A::new(c * d.x - s * d.z, d.y, s * d.x + c * d.z)
    }

    /// The world's frame from the image's: a right-handed turn by φ about +Y.
    #[inline]
    fn to_world(&self, d: Vec3A) -> Vec3A {
        let (c, s) = self.rotation;
        Vec3A::new(c * d.x + s * d.z, d.y, -s * d.x + c * d.z)
    }

    /// The image coordinates (u, v from the top, both in [0, 1]) of a unit direction in
    /// the image's frame, and sin θ there.
    #[inline]
    fn uv(d: Vec3A) -> (Vec2, f32) {
        // θ and sin θ from the distance to the axis, which keeps their precision at
        // the poles (where 1 − y² rounds to zero).
        let r = (d.x * d.x + d.z * d.z).sqrt();
        let u = 0.5 + d.z.atan2(d.x) * (0.5 / PI);
        let v = r.atan2(d.y) * (1.0 / PI);
        (Vec2::new(u.clamp(0.0, 1.0), v.clamp(0.0, 1.0)), r)
    }

    /// The unit direction in the image's frame at image coordinates (u, v).
    #[inline]
    fn direction(uv: Vec2) -> Vec3A {
        let phi = (uv.x - 0.5) * 2.0 * PI;
        let theta = uv.y * PI;
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        Vec3A::new(st * cp, ct, st * sp)
    }

    /// Radiance arriving from direction `d` (unit, pointing away from the scene).
    pub fn radiance(&self, d: Vec3A) -> Vec3A {
        match &self.kind {
            Kind::Uniform(l) => *l,
            Kind::Map {
                width,
                height,
                texels,
                distribution,
            } => {
                let (uv, _) = Environment::uv(self.to_image_frame(d));
                let (x, y) = distribution.cell(uv);
                debug_assert!(x < *width as usize && y < *height as usize);
                texels[y * *width as usize + x]
            }
        }
    }

    /// The solid-angle density with which `sample` returns direction `d`.
    pub fn pdf(&self, d: Vec3A) -> f32 {
        match &self.kind {
            Kind::Uniform(_) => 1.0 / (4.0 * PI),
            Kind::Map { distribution, .. } => {
                let (uv, sin_theta) = Environment::uv(self.to_image_frame(d));
                if sin_theta <= 0.0 {
                    return 0.0;
                }
                distribution.pdf(uv) / (2.0 * PI * PI * sin_theta)
            }
        }
    }

    /// A direction towards the environment, its radiance and its solid-angle density;
    /// None where the sample falls on a pole, which has no solid angle.
    pub fn sample(&self, u: Vec2) -> Option<(Vec3A, Vec3A, f32)> {
        let d = match &self.kind {
            Kind::Uniform(_) => uniform_sphere(u),
            Kind::Map { distribution, .. } => {
                let (mut uv, _) = distribution.sample(u);
                let cell = distribution.cell(uv);
                let mut d = Environment::direction(uv);
                // Rounding in the round trip through the direction can cross into a
                // neighbouring texel at a texel's edge; such a sample moves a hair
                // towards its texel's centre, so that its lookup finds the texel it was
                // sampled from.
                for _ in 0..4 {
                    if distribution.cell(Environment::uv(d).0) == cell {
                        break;
                    }
                    let centre = distribution.cell_centre(cell);
                    uv += (centre - uv) * 1e-3;
                    d = Environment::direction(uv);
                }
                self.to_world(d)
            }
        };
        // The density from the direction, as `pdf` computes it for any other.
        let pdf = self.pdf(d);
        (pdf > 0.0).then(|| (d, self.radiance(d), pdf))
    }

    /// The irradiance a plane would receive from a uniform environment of this one's
    /// mean luminance: π × that mean. Weighs the environment against directional
    /// lights when a light is chosen.
    pub fn irradiance_scale(&self) -> f32 {
        PI * self.mean_luminance
    }

    /// A hash of everything that decides its radiance (texels or colour, rotation),
    /// for caches of images rendered under it.
    pub fn fingerprint(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
        match &self.kind {
            Kind::Uniform(l) => bits(*l).hash(&mut h),
            Kind::Map {
                width,
                height,
                texels,
                ..
            } => {
                (width, height).hash(&mut h);
                for t in texels {
                    bits(*t).hash(&mut h);
                }
            }
        }
        (self.rotation.0.to_bits(), self.rotation.1.to_bits()).hash(&mut h);
        h.finish()
    }

    /// Adds what determines this environment's radiance (every texel, the rotation) to
    /// a split render's fingerprint: unlike `fingerprint`, the same on every build.
    pub fn digest_into(&self, d: &mut sha2::Sha256) {
        use sha2::Digest;
        let mut add = |v: Vec3A| {
            for c in v.to_array() {
                d.update(c.to_bits().to_le_bytes());
            }
        };
        match &self.kind {
            Kind::Uniform(l) => add(*l),
            Kind::Map {
                width,
                height,
                texels,
                ..
            } => {
                // A map's size is an integer no radiance has.
                add(Vec3A::splat(f32::from_bits(u32::MAX)));
                add(Vec3A::new(*width as f32, *height as f32, 0.0));
                for t in texels {
                    add(*t);
                }
            }
        }
        add(Vec3A::new(self.rotation.0, self.rotation.1, 0.0));
    }

    /// The built-in neutral studio: a soft overhead light, a key, a fill and a rim
    /// softbox, a dim grey surround and a grey floor bounce below the horizon (the
    /// neutral rooms web viewers light glTF models with). Procedural, 256 × 128.
    pub fn studio() -> Environment {
        Environment::studio_turned(1.0, 0.0)
    }

    /// The studio scaled by `strength` and turned `rotate_degrees` about +Y.
    pub fn studio_turned(strength: f32, rotate_degrees: f32) -> Environment {
        let mut env = Environment::from_image(&studio_image(256, 128), strength, rotate_degrees)
            .expect("the studio emits");
        env.source = "built-in studio".into();
        env
    }

    /// One line for `info` and the render summary: its source, size, memory and the
    /// time its sampling tables took.
    pub fn describe(&self) -> String {
        let rotation = self.rotation.1.atan2(self.rotation.0).to_degrees();
        let turned = if rotation.abs() > 1e-3 {
            format!(", turned {rotation:.1}° about +Y")
        } else {
            String::new()
        };
        match &self.kind {
            Kind::Uniform(_) => format!("{} (uniform)", self.source),
            Kind::Map { width, height, .. } => format!(
                "{}: {width}×{height} texels, mean luminance {:.4}{turned}; {:.1} MiB (texels and sampling tables), tables built in {:.1} ms",
                self.source,
                self.mean_luminance,
                self.bytes() as f64 / (1 << 20) as f64,
                self.build_time.as_secs_f64() * 1e3
            ),
        }
    }

    /// The memory its texels and sampling tables hold.
    pub fn bytes(&self) -> usize {
        match &self.kind {
            Kind::Uniform(_) => 0,
            Kind::Map {
                texels,
                distribution,
                ..
            } => texels.len() * std::mem::size_of::<Vec3A>() + distribution.bytes(),
        }
    }
}

/// A softbox of the studio: a rectangle in (azimuth, elevation) degrees with soft
/// edges, and its radiance.
struct Softbox {
    azimuth: f32,
    elevation: f32,
    half_width: f32,
    half_height: f32,
    radiance: f32,
}

/// The studio's texels (`Environment::studio`). Azimuth 0 faces +X and 90° +Z
/// (the mapping of this module); the key light sits front-left of a camera looking
/// down −Z from +Z, the fill opposite it, the rim behind the subject.
fn studio_image(w: u32, h: u32) -> EnvironmentImage {
    const BOXES: [Softbox; 3] = [
        // Key: front-left of the camera, above.
        Softbox {
            azimuth: 135.0,
            elevation: 35.0,
            half_width: 18.0,
            half_height: 14.0,
            radiance: 12.0,
        },
        // Fill: front-right, lower and dimmer.
        Softbox {
            azimuth: 30.0,
            elevation: 15.0,
            half_width: 22.0,
            half_height: 12.0,
            radiance: 4.0,
        },
        // Rim: behind the subject.
        Softbox {
            azimuth: -100.0,
            elevation: 40.0,
            half_width: 10.0,
            half_height: 16.0,
            radiance: 8.0,
        },
    ];
    // A smooth step over `soft` degrees outside a half-extent.
    let edge = |x: f32, half: f32| {
        let soft = 4.0;
        (1.0 - ((x.abs() - half) / soft).clamp(0.0, 1.0)).powi(2)
    };
    let mut texels = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let elevation = 90.0 - 180.0 * (y as f32 + 0.5) / h as f32;
        for x in 0..w {
            let azimuth = 360.0 * (x as f32 + 0.5) / w as f32 - 180.0;
            let l = if elevation < 0.0 {
                // The floor: grey, lit by the room, darker towards the nadir.
                0.18 + 0.12 * (1.0 + elevation / 90.0)
            } else {
                // The surround, brighter towards an overhead soft light.
                let overhead = 2.5 * (((elevation - 55.0) / 35.0).clamp(0.0, 1.0)).powi(2);
                let mut l = 0.35 + overhead;
                for b in &BOXES {
                    let mut da = azimuth - b.azimuth;
                    da -= 360.0 * (da / 360.0).round();
                    l += b.radiance
                        * edge(da * elevation.to_radians().cos(), b.half_width)
                        * edge(elevation - b.elevation, b.half_height);
                }
                l
            };
            texels.push([l, l, l]);
        }
    }
    EnvironmentImage {
        width: w,
        height: h,
        texels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{chi_square_test, test_rng as rng};

    /// A 32 × 16 map: black in the half facing −X (u < 1/4 or u > 3/4), a dim sky
    /// elsewhere, bright texels in the top and bottom rows (the poles) and a hot sun of
    /// one texel.
    fn test_map() -> EnvironmentImage {
        let (w, h) = (32u32, 16u32);
        let mut texels = vec![[0f32; 3]; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let u = (x as f32 + 0.5) / w as f32;
                let t = &mut texels[(y * w + x) as usize];
                if !(0.25..0.75).contains(&u) {
                    continue;
                }
                *t = if y == 0 || y == h - 1 {
                    [4.0, 4.0, 4.0]
                } else if (x, y) == (20, 5) {
                    [3000.0, 2800.0, 2500.0]
                } else {
                    [0.3, 0.5, 0.9]
                };
            }
        }
        EnvironmentImage {
            width: w,
            height: h,
            texels,
        }
    }

    /// Directions binned on a grid finer than the texels (2 × 4 bins a texel, by an
    /// independent computation of the image coordinates), against the count the
    /// density says: within a texel the density is uniform in (u, v), so a bin's share
    /// is `pdf · 2π² sin θ` at its centre times its area. Every sample's density is
    /// `pdf` of its direction, and none lands where the map is black.
    #[test]
    fn sampling_matches_pdf_chi_square() {
        let env = Environment::from_image(&test_map(), 1.5, 30.0).unwrap();
        let (nx, ny) = (64usize, 64usize);
        let turn = 30f64.to_radians();
        // The image coordinates of a world direction, in f64: the rotation undone,
        // then u from the azimuth and v from the polar angle.
        let coords = |d: Vec3A| {
            let (x, y, z) = (d.x as f64, d.y as f64, d.z as f64);
            let (xi, zi) = (
                turn.cos() * x - turn.sin() * z,
                turn.sin() * x + turn.cos() * z,
            );
            let u = 0.5 + zi.atan2(xi) / (2.0 * std::f64::consts::PI);
            let v = y.clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
            (u, v)
        };
        let n = 1_000_000;
        let mut hist = vec![0f64; nx * ny];
        let mut r = rng(3);
        for _ in 0..n {
            let (d, l, pdf) = env.sample(Vec2::new(r(), r())).unwrap();
            assert!((d.length() - 1.0).abs() < 1e-5);
            assert_eq!(pdf, env.pdf(d));
            assert_eq!(l, env.radiance(d));
            assert!(l.max_element() > 0.0, "a sample where the map is black");
            let (u, v) = coords(d);
            let i = ((u * nx as f64) as usize).min(nx - 1);
            let j = ((v * ny as f64) as usize).min(ny - 1);
            hist[j * nx + i] += 1.0;
        }
        let mut expected = vec![0f64; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let (u, v) = ((i as f32 + 0.5) / nx as f32, (j as f32 + 0.5) / ny as f32);
                let (phi, theta) = ((u - 0.5) * 2.0 * PI - 30f32.to_radians(), v * PI);
                // The bin's centre direction in the world: its azimuth turned by −30° about +Y
                // (right-handed turns take +X towards −Z).
                let d = Vec3A::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                );
                let p_uv = env.pdf(d) as f64 * 2.0 * (PI * PI) as f64 * theta.sin() as f64;
                expected[j * nx + i] = p_uv / (nx * ny) as f64 * n as f64;
            }
        }
        let p = chi_square_test(&hist, &expected, 5.0);
        assert!(p > 1e-3, "environment sampling chi-square p = {p}");
    }

    /// The pdf integrates to one over the sphere, and L/pdf is bounded for the map
    /// (luminance sampling), which is what keeps the sun from making fireflies.
    #[test]
    fn pdf_integrates_to_one() {
        let env = Environment::from_image(&test_map(), 1.0, 0.0).unwrap();
        let (nx, ny) = (512usize, 512usize);
        let mut sum = 0f64;
        for j in 0..ny {
            let y = 1.0 - 2.0 * (j as f32 + 0.5) / ny as f32;
            let s = (1.0 - y * y).sqrt();
            for i in 0..nx {
                let phi = (i as f32 + 0.5) / nx as f32 * 2.0 * PI;
                sum += env.pdf(Vec3A::new(s * phi.cos(), y, s * phi.sin())) as f64;
            }
        }
        let integral = sum * 4.0 * std::f64::consts::PI / (nx * ny) as f64;
        assert!((integral - 1.0).abs() < 0.01, "{integral}");
        let u = Environment::uniform(Vec3A::ONE);
        assert!((u.pdf(Vec3A::Y) * 4.0 * PI - 1.0).abs() < 1e-6);
        // A map of one colour is sampled about uniformly over the sphere (the weights'
        // sin θ), up to the variation of sin θ within a row of texels.
        let flat = EnvironmentImage {
            width: 64,
            height: 32,
            texels: vec![[0.5; 3]; 64 * 32],
        };
        let env = Environment::from_image(&flat, 1.0, 0.0).unwrap();
        for d in [
            Vec3A::X,
            Vec3A::new(0.3, 0.8, -0.52).normalize(),
            Vec3A::new(-0.6, -0.4, 0.69).normalize(),
        ] {
            assert!(
                (env.pdf(d) * 4.0 * PI - 1.0).abs() < 0.05,
                "{}",
                env.pdf(d) * 4.0 * PI
            );
        }
    }

    /// The mapping: the image's middle column faces +X, a quarter further +Z, its top
    /// row is +Y; a rotation about +Y turns them.
    #[test]
    fn mapping_follows_the_sample_viewer() {
        let (w, h) = (8u32, 4u32);
        let mut texels = vec![[1f32; 3]; (w * h) as usize];
        texels[(2 * w + 4) as usize] = [10.0, 0.0, 0.0]; // u ∈ [1/2, 5/8), just below the horizon
        texels[(w + 6) as usize] = [0.0, 10.0, 0.0]; // u ∈ [3/4, 7/8), above it
        texels[1] = [0.0, 0.0, 10.0]; // the top row: towards +Y
        let img = EnvironmentImage {
            width: w,
            height: h,
            texels,
        };
        let env = Environment::from_image(&img, 1.0, 0.0).unwrap();
        let dir = |az: f32, el: f32| {
            let (a, e) = (az.to_radians(), el.to_radians());
            Vec3A::new(e.cos() * a.cos(), e.sin(), e.cos() * a.sin())
        };
        // Azimuth measured from +X towards +Z.
        assert_eq!(env.radiance(dir(20.0, -20.0)).x, 10.0);
        assert_eq!(env.radiance(dir(100.0, 30.0)).y, 10.0);
        assert_eq!(env.radiance(dir(-110.0, 80.0)).z, 10.0);
        // Turned by 90° about +Y (+X to −Z), the red texel follows.
        let turned = Environment::from_image(&img, 1.0, 90.0).unwrap();
        let r = turned.to_world(dir(20.0, -20.0));
        assert_eq!(turned.radiance(r).x, 10.0);
        assert!((turned.to_world(Vec3A::X) - Vec3A::NEG_Z).length() < 1e-6);
    }

    /// The fingerprint that keys cached bench references tells environments apart
    /// by texels, strength, rotation and colour, and is the same for the same one.
    #[test]
    fn fingerprints_tell_environments_apart() {
        let map = test_map();
        let a = Environment::from_image(&map, 1.0, 0.0).unwrap();
        assert_eq!(
            a.fingerprint(),
            Environment::from_image(&map, 1.0, 0.0)
                .unwrap()
                .fingerprint()
        );
        for other in [
            Environment::from_image(&map, 2.0, 0.0).unwrap(),
            Environment::from_image(&map, 1.0, 10.0).unwrap(),
            Environment::uniform(Vec3A::ONE),
            Environment::studio(),
        ] {
            assert_ne!(a.fingerprint(), other.fingerprint());
        }
        assert_ne!(
            Environment::uniform(Vec3A::ONE).fingerprint(),
            Environment::uniform(Vec3A::splat(0.5)).fingerprint()
        );
    }

    /// The studio as described: brighter above than below (a grey floor), brightest
    /// in the key softbox (front-left of a camera looking down −Z, above), the fill
    /// front-right dimmer than the key, the rim behind, a soft light overhead.
    #[test]
    fn the_studio_is_lit_as_described() {
        let env = Environment::studio();
        let at = |azimuth: f32, elevation: f32| {
            let (a, e) = (azimuth.to_radians(), elevation.to_radians());
            luminance(env.radiance(Vec3A::new(e.cos() * a.cos(), e.sin(), e.cos() * a.sin())))
        };
        let (key, fill, rim) = (at(135.0, 35.0), at(30.0, 15.0), at(-100.0, 40.0));
        let (surround, floor, overhead) = (at(-20.0, 10.0), at(0.0, -30.0), at(0.0, 89.0));
        assert!(
            key > fill && fill > surround && rim > surround,
            "{key} {fill} {rim} {surround}"
        );
        assert!(
            overhead > surround && surround > floor && floor > 0.0,
            "{overhead} {floor}"
        );
        // The key lights from front-left: +Z (towards the camera) and −X.
        assert!(at(135.0, 35.0) > 10.0 * at(-45.0, 35.0));
    }
}
