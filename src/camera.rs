//! Cameras: the glTF perspective (pinhole) and orthographic projections, an optional
//! thin lens for depth of field (glTF has none: `--aperture`, `--focus-distance`), and
//! what light tracing needs of them: importance, its pdf and world point → raster;
//! and which camera a render of a scene uses (`choose`).
//!
//! The thin lens: a ray leaves a point uniformly chosen on the lens disk (area
//! A_lens, in the plane through `origin` facing `forward`) towards the point of the
//! focal plane (distance `focus_distance` along `forward`) that the pinhole ray of its
//! raster position reaches, so what lies on the focal plane stays sharp. Its
//! importance per lens area is the pinhole's divided by A_lens and its lens points have
//! the density 1/A_lens, so wherever a lens point is sampled the two cancel: the
//! functions here return the pinhole's importance and direction pdf for the ray's
//! actual direction, evaluated from the lens point the caller gives.

use glam::{Mat4, Vec2, Vec3A};

use crate::accel::{Ray, RayQuery};
use crate::error::SetupError;
use crate::scene::{Bounds, CameraDesc, Projection, Scene};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraKind {
    /// Half extents of the image plane at distance 1.
    Perspective { tan_half_x: f32, tan_half_y: f32 },
    /// Half extents of the view volume in metres.
    Orthographic { half_x: f32, half_y: f32 },
}

/// A thin lens: radius (half the aperture) and focus distance, both in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    pub radius: f32,
    pub focus_distance: f32,
}

#[derive(Clone, Debug)]
pub struct Camera {
    pub kind: CameraKind,
    /// None: a pinhole.
    pub lens: Option<Lens>,
    pub origin: Vec3A,
    pub right: Vec3A,
    pub up: Vec3A,
    /// The viewing direction (camera −Z).
    pub forward: Vec3A,
    pub width: u32,
    pub height: u32,
    pub name: String,
}

/// Resolves the image size: what the user gave, else the camera's aspect ratio with a
/// default width.
pub fn image_size(
    desc: Option<&CameraDesc>,
    width: Option<u32>,
    height: Option<u32>,
) -> (u32, u32) {
    const DEFAULT_WIDTH: u32 = 512;
    let aspect = match desc.map(|d| d.projection) {
        Some(Projection::Perspective {
            aspect: Some(a), ..
        }) if a > 0.0 && a.is_finite() => a,
        Some(Projection::Orthographic { xmag, ymag }) => (xmag / ymag).abs(),
        _ => 1.0,
    };
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((w as f32 / aspect).round() as u32).max(1)),
        (None, Some(h)) => (((h as f32 * aspect).round() as u32).max(1), h),
        (None, None) => (
            DEFAULT_WIDTH,
            ((DEFAULT_WIDTH as f32 / aspect).round() as u32).max(1),
        ),
    }
}

/// The camera a render of a scene uses, and whether it was made up for it.
pub struct ChosenCamera {
    pub camera: Camera,
    /// The scene has no camera: this one frames its bounding box from +Z.
    pub framed: bool,
}

/// The glTF camera `index` of `scene` (default: the first it reaches; or, when it has
/// none, one framing its bounds from +Z) at the resolution asked for ([`image_size`]).
pub fn choose(
    scene: &Scene,
    index: Option<usize>,
    width: Option<u32>,
    height: Option<u32>,
) -> Result<ChosenCamera, SetupError> {
    let desc = match index {
        Some(i) => Some(
            scene
                .cameras
                .get(i)
                .ok_or_else(|| SetupError::NoSuchCamera {
                    file: scene.source.clone(),
                    index: i,
                    count: scene.cameras.len(),
                })?,
        ),
        None => scene.cameras.first(),
    };
    let (w, h) = image_size(desc, width, height);
    Ok(match desc {
        Some(d) => ChosenCamera {
            camera: Camera::from_desc(d, w, h),
            framed: false,
        },
        None => ChosenCamera {
            camera: Camera::auto_frame(&scene.bounds(), w, h),
            framed: true,
        },
    })
}

impl Camera {
    /// A camera from the file. The projection follows the image's aspect ratio, with
    /// the file's vertical field of view.
    pub fn from_desc(desc: &CameraDesc, width: u32, height: u32) -> Camera {
        let aspect = width as f32 / height as f32;
        let kind = match desc.projection {
            Projection::Perspective { yfov, .. } => {
                let tan_half_y = (0.5 * yfov).tan();
                CameraKind::Perspective {
                    tan_half_x: tan_half_y * aspect,
                    tan_half_y,
                }
            }
            Projection::Orthographic { ymag, .. } => CameraKind::Orthographic {
                half_x: ymag.abs() * aspect,
                half_y: ymag.abs(),
            },
        };
        Self::from_matrix(kind, desc.transform, width, height, desc.name.clone())
    }

    fn from_matrix(kind: CameraKind, m: Mat4, width: u32, height: u32, name: String) -> Camera {
        // Scale in a camera's node transform must not stretch rays: orthonormalise.
        let forward = m.transform_vector3a(-Vec3A::Z).normalize();
        let up0 = m.transform_vector3a(Vec3A::Y);
        let right = forward.cross(up0).normalize();
        let up = right.cross(forward);
        Camera {
            kind,
            lens: None,
            origin: m.transform_point3a(Vec3A::ZERO),
            right,
            up,
            forward,
            width,
            height,
            name,
        }
    }

    /// Frames the bounding box from +Z with a 40° vertical field of view.
    pub fn auto_frame(bounds: &Bounds, width: u32, height: u32) -> Camera {
        let yfov = 40f32.to_radians();
        let aspect = width as f32 / height as f32;
        let (center, radius) = if bounds.is_empty() {
            (Vec3A::ZERO, 1.0)
        } else {
            (
                bounds.center().into(),
                (0.5 * bounds.extent().length()).max(1e-3),
            )
        };
        let half = (0.5 * yfov).tan().min((0.5 * yfov).tan() * aspect);
        let dist = radius / half.atan().sin();
        let m = Mat4::from_translation((center + Vec3A::new(0.0, 0.0, dist)).into());
        let tan_half_y = (0.5 * yfov).tan();
        Self::from_matrix(
            CameraKind::Perspective {
                tan_half_x: tan_half_y * aspect,
                tan_half_y,
            },
            m,
            width,
            height,
            "automatic framing".into(),
        )
    }

    /// The primary ray through raster position `raster` (pixels; (0,0) is the top-left
    /// corner of the image).
    #[inline]
    pub fn generate_ray(&self, raster: Vec2) -> Ray {
        let ndc = Vec2::new(
            2.0 * raster.x / self.width as f32 - 1.0,
            1.0 - 2.0 * raster.y / self.height as f32,
        );
        match self.kind {
            CameraKind::Perspective {
                tan_half_x,
                tan_half_y,
            } => {
                let d = self.forward
                    + self.right * (ndc.x * tan_half_x)
                    + self.up * (ndc.y * tan_half_y);
                Ray::new(self.origin, d.normalize())
            }
            CameraKind::Orthographic { half_x, half_y } => Ray::new(
                self.origin + self.right * (ndc.x * half_x) + self.up * (ndc.y * half_y),
                self.forward,
            ),
        }
    }

    /// A thin lens of diameter `aperture` focused at `focus_distance` (metres), for
    /// a perspective camera; an aperture of 0 keeps the pinhole.
    pub fn with_lens(mut self, aperture: f32, focus_distance: f32) -> Result<Camera, String> {
        if !(aperture >= 0.0 && aperture.is_finite()) {
            return Err(format!(
                "--aperture {aperture}: must be a finite size ≥ 0 in metres"
            ));
        }
        if !(focus_distance > 0.0 && focus_distance.is_finite()) {
            return Err(format!(
                "--focus-distance {focus_distance}: must be a positive distance in metres"
            ));
        }
        if aperture > 0.0 && !self.is_perspective() {
            return Err("--aperture: an orthographic camera has no lens".into());
        }
        self.lens = (aperture > 0.0).then_some(Lens {
            radius: 0.5 * aperture,
            focus_distance,
        });
        Ok(self)
    }

    /// Where a lens focuses unless told: the distance along the view direction to the
    /// first surface the image centre sees, or to the centre of `bounds` when it sees
    /// none.
    pub fn autofocus_distance(&self, accel: &dyn RayQuery, bounds: &Bounds) -> f32 {
        let centre = Vec2::new(self.width as f32, self.height as f32) * 0.5;
        let ray = self.generate_ray(centre);
        match accel.intersect(&ray, f32::INFINITY) {
            Some(hit) => hit.t * ray.dir.dot(self.forward),
            None => (Vec3A::from(bounds.center()) - self.origin).dot(self.forward),
        }
    }

    /// Light can be joined to a perspective camera (pinhole or thin lens), not to an
    /// orthographic one (a delta direction).
    pub fn is_perspective(&self) -> bool {
        matches!(self.kind, CameraKind::Perspective { .. })
    }

    /// The point of the lens at sample `u` (uniform by area); the origin for a pinhole.
    pub fn lens_point(&self, u: Vec2) -> Vec3A {
        match self.lens {
            None => self.origin,
            Some(l) => {
                let d = crate::sampling::concentric_disk(u) * l.radius;
                self.origin + self.right * d.x + self.up * d.y
            }
        }
    }

    /// The primary ray through `raster` from the lens point at sample `u_lens`.
    pub fn generate_lens_ray(&self, raster: Vec2, u_lens: Vec2) -> Ray {
        let chief = self.generate_ray(raster);
        let Some(l) = self.lens else {
            return chief;
        };
        let focus = chief.at(l.focus_distance / chief.dir.dot(self.forward));
        let from = self.lens_point(u_lens);
        Ray::new(from, (focus - from).normalize())
    }

    /// Raster position of world point `p` seen from camera point `from` (a lens point,
    /// or the origin): where the ray from `from` through `p` crosses the focal plane.
    pub fn raster_from(&self, from: Vec3A, p: Vec3A) -> Option<Vec2> {
        match self.lens {
            None => self.raster_of(p),
            Some(l) => {
                let d = p - from;
                let z = d.dot(self.forward);
                if z <= 0.0 {
                    return None;
                }
                self.raster_of(from + d * (l.focus_distance / z))
            }
        }
    }

    /// Area of the image plane at distance 1 (perspective).
    fn plane_area(&self) -> f32 {
        match self.kind {
            CameraKind::Perspective {
                tan_half_x,
                tan_half_y,
            } => 4.0 * tan_half_x * tan_half_y,
            CameraKind::Orthographic { half_x, half_y } => 4.0 * half_x * half_y,
        }
    }

    /// Raster position of a world point seen by the camera, if it is in the image.
    pub fn raster_of(&self, p: Vec3A) -> Option<Vec2> {
        match self.kind {
            CameraKind::Perspective {
                tan_half_x,
                tan_half_y,
            } => {
                let d = p - self.origin;
                let z = d.dot(self.forward);
                if z <= 0.0 {
                    return None;
                }
                let x = d.dot(self.right) / (z * tan_half_x);
                let y = d.dot(self.up) / (z * tan_half_y);
                self.ndc_to_raster(x, y)
            }
            CameraKind::Orthographic { half_x, half_y } => {
                let d = p - self.origin;
                if d.dot(self.forward) <= 0.0 {
                    return None;
                }
                self.ndc_to_raster(d.dot(self.right) / half_x, d.dot(self.up) / half_y)
            }
        }
    }

    fn ndc_to_raster(&self, x: f32, y: f32) -> Option<Vec2> {
        let r = Vec2::new(
            (x + 1.0) * 0.5 * self.width as f32,
            (1.0 - y) * 0.5 * self.height as f32,
        );
        (r.x >= 0.0 && r.y >= 0.0 && r.x < self.width as f32 && r.y < self.height as f32)
            .then_some(r)
    }

    /// Importance We(ω) of the pinhole for a world direction leaving the camera point
    /// `from` (the origin, or a lens point: see the module comment), normalised so
    /// that each pixel's measurement is the mean radiance over its footprint:
    /// We = W·H / (A·cos⁴θ) inside the image, A the image-plane area at distance 1.
    /// Zero outside, and for the orthographic camera (a delta direction).
    pub fn importance(&self, from: Vec3A, dir: Vec3A) -> f32 {
        if !self.is_perspective() {
            return 0.0;
        }
        let cos = dir.dot(self.forward);
        if cos <= 0.0 || self.raster_from(from, from + dir).is_none() {
            return 0.0;
        }
        let pixels = (self.width * self.height) as f32;
        pixels / (self.plane_area() * cos * cos * cos * cos)
    }

    /// Solid-angle pdf of `generate_lens_ray` at a uniformly chosen raster point, of
    /// direction `dir` from camera point `from`: 1 / (A·cos³θ) (the focal plane's
    /// uniform density seen from the lens point). The position pdf is a delta
    /// (pinhole) or uniform on the lens, the same for every strategy.
    pub fn pdf_direction(&self, from: Vec3A, dir: Vec3A) -> f32 {
        if !self.is_perspective() {
            return 0.0;
        }
        let cos = dir.dot(self.forward);
        if cos <= 0.0 || self.raster_from(from, from + dir).is_none() {
            return 0.0;
        }
        1.0 / (self.plane_area() * cos * cos * cos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        let desc = CameraDesc {
            name: "c".into(),
            projection: Projection::Perspective {
                yfov: 0.8,
                aspect: None,
            },
            transform: Mat4::from_translation(glam::Vec3::new(1.0, 2.0, 3.0))
                * Mat4::from_rotation_y(0.3),
        };
        Camera::from_desc(&desc, 64, 32)
    }

    #[test]
    fn raster_round_trip() {
        let c = cam();
        for (x, y) in [(0.5, 0.5), (10.25, 7.75), (63.5, 31.5), (32.0, 16.0)] {
            let r = c.generate_ray(Vec2::new(x, y));
            let back = c.raster_of(r.at(5.0)).unwrap();
            assert!((back - Vec2::new(x, y)).length() < 1e-3, "{back}");
        }
        // Top-left pixel looks up and to the left.
        let r = c.generate_ray(Vec2::new(0.0, 0.0));
        assert!(r.dir.dot(c.up) > 0.0 && r.dir.dot(c.right) < 0.0);
    }

    #[test]
    fn importance_integrates_to_pixel_count_over_the_pdf() {
        // E[We/pdf] over directions drawn by the camera = W·H·(∫ over pixel)… i.e.
        // We/pdf_dir = pixels / cos θ, and ∫ We cos dω = pixels.
        let c = cam();
        let mut sum = 0.0f64;
        let n = 64 * 32 * 4;
        for i in 0..n {
            let x = (i % 128) as f32 / 2.0 + 0.25;
            let y = (i / 128) as f32 / 2.0 + 0.25;
            let d = c.generate_ray(Vec2::new(x, y)).dir;
            let cos = d.dot(c.forward);
            sum += (c.importance(c.origin, d) * cos / c.pdf_direction(c.origin, d)) as f64;
        }
        let mean = sum / n as f64;
        assert!((mean - 64.0 * 32.0).abs() < 1e-2 * 64.0 * 32.0, "{mean}");
    }

    #[test]
    fn lens_rays_meet_on_the_focal_plane() {
        let c = cam().with_lens(0.2, 3.0).unwrap();
        let raster = Vec2::new(20.25, 9.5);
        let chief = c.generate_ray(raster);
        let focus = chief.at(3.0 / chief.dir.dot(c.forward));
        for (i, u) in [(0.1, 0.2), (0.9, 0.5), (0.5, 0.99), (0.3, 0.7)]
            .into_iter()
            .enumerate()
        {
            let r = c.generate_lens_ray(raster, Vec2::new(u.0, u.1));
            let l = Vec2::new(
                (r.origin - c.origin).dot(c.right),
                (r.origin - c.origin).dot(c.up),
            );
            assert!(l.length() <= 0.1 + 1e-6, "lens point {i} off the lens: {l}");
            assert!((r.origin - c.origin).dot(c.forward).abs() < 1e-6);
            let t = (focus - r.origin).dot(r.dir);
            assert!(
                (r.at(t) - focus).length() < 1e-4,
                "ray {i} misses the focus"
            );
            // Any point on it maps back to the same raster position from its lens point.
            let back = c.raster_from(r.origin, r.at(7.0)).unwrap();
            assert!((back - raster).length() < 1e-3, "{back}");
        }
        assert!(cam().with_lens(-1.0, 1.0).is_err());
        assert!(cam().with_lens(0.1, 0.0).is_err());
        assert_eq!(cam().with_lens(0.0, 1.0).unwrap().lens, None);
    }

    #[test]
    fn lens_importance_integrates_to_pixel_count_over_the_pdf() {
        // As for the pinhole, from lens points: E[We·cos/pdf_dir] = pixels.
        let c = cam().with_lens(0.3, 2.0).unwrap();
        let mut sum = 0.0f64;
        let n = 64 * 32 * 4;
        for i in 0..n {
            let raster = Vec2::new((i % 128) as f32 / 2.0 + 0.25, (i / 128) as f32 / 2.0 + 0.25);
            let u = Vec2::new(((i * 7) % 97) as f32 / 97.0, ((i * 13) % 89) as f32 / 89.0);
            let r = c.generate_lens_ray(raster, u);
            let cos = r.dir.dot(c.forward);
            let pdf = c.pdf_direction(r.origin, r.dir);
            assert!(pdf > 0.0, "a generated ray has no density");
            sum += (c.importance(r.origin, r.dir) * cos / pdf) as f64;
        }
        let mean = sum / n as f64;
        assert!((mean - 64.0 * 32.0).abs() < 1e-2 * 64.0 * 32.0, "{mean}");
    }
}
