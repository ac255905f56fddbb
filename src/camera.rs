//! Cameras: the glTF perspective (pinhole) and orthographic projections, and what light
//! tracing needs of them: importance, its pdf and world point → raster.

use glam::{Mat4, Vec2, Vec3};

use crate::accel::Ray;
use crate::scene::{Bounds, CameraDesc, Projection};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraKind {
    /// Half extents of the image plane at distance 1.
    Perspective { tan_half_x: f32, tan_half_y: f32 },
    /// Half extents of the view volume in metres.
    Orthographic { half_x: f32, half_y: f32 },
}

#[derive(Clone, Debug)]
pub struct Camera {
    pub kind: CameraKind,
    pub origin: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    /// The viewing direction (camera −Z).
    pub forward: Vec3,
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
        let forward = m.transform_vector3(-Vec3::Z).normalize();
        let up0 = m.transform_vector3(Vec3::Y);
        let right = forward.cross(up0).normalize();
        let up = right.cross(forward);
        Camera {
            kind,
            origin: m.transform_point3(Vec3::ZERO),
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
            (Vec3::ZERO, 1.0)
        } else {
            (bounds.center(), (0.5 * bounds.extent().length()).max(1e-3))
        };
        let half = (0.5 * yfov).tan().min((0.5 * yfov).tan() * aspect);
        let dist = radius / half.atan().sin();
        let m = Mat4::from_translation(center + Vec3::new(0.0, 0.0, dist));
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

    pub fn is_pinhole(&self) -> bool {
        matches!(self.kind, CameraKind::Perspective { .. })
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
    pub fn raster_of(&self, p: Vec3) -> Option<Vec2> {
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

    /// Importance We(ω) of the pinhole for a world direction leaving the camera,
    /// normalised so that each pixel's measurement is the mean radiance over its
    /// footprint: We = W·H / (A·cos⁴θ) inside the image, A the image-plane area at
    /// distance 1. Zero outside, and for the orthographic camera (a delta direction).
    pub fn importance(&self, dir: Vec3) -> f32 {
        if !self.is_pinhole() {
            return 0.0;
        }
        let cos = dir.dot(self.forward);
        if cos <= 0.0 || self.raster_of(self.origin + dir).is_none() {
            return 0.0;
        }
        let pixels = (self.width * self.height) as f32;
        pixels / (self.plane_area() * cos * cos * cos * cos)
    }

    /// Solid-angle pdf of `generate_ray` at a uniformly chosen raster point:
    /// 1 / (A·cos³θ). The position pdf is a delta (pinhole).
    pub fn pdf_direction(&self, dir: Vec3) -> f32 {
        if !self.is_pinhole() {
            return 0.0;
        }
        let cos = dir.dot(self.forward);
        if cos <= 0.0 || self.raster_of(self.origin + dir).is_none() {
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
            transform: Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0))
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
            sum += (c.importance(d) * cos / c.pdf_direction(d)) as f64;
        }
        let mean = sum / n as f64;
        assert!((mean - 64.0 * 32.0).abs() < 1e-2 * 64.0 * 32.0, "{mean}");
    }
}
