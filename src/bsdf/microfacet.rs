//! The GGX (Trowbridge–Reitz) microfacet distribution with height-correlated Smith
//! masking, and sampling of its visible normals (Heitz 2018). All in the local frame
//! (normal = +z).

use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Ggx {
    pub alpha: f32,
}

impl Ggx {
    #[inline]
    pub fn d(&self, h: Vec3A) -> f32 {
        let a2 = self.alpha * self.alpha;
        let c2 = h.z * h.z;
        let t = c2 * (a2 - 1.0) + 1.0;
        a2 / (PI * t * t)
    }

    #[inline]
    pub fn lambda(&self, w: Vec3A) -> f32 {
        let c2 = w.z * w.z;
        if c2 <= 0.0 {
            return f32::INFINITY;
        }
        let tan2 = ((1.0 - c2).max(0.0)) / c2;
        0.5 * (-1.0 + (1.0 + self.alpha * self.alpha * tan2).sqrt())
    }

    #[inline]
    pub fn g1(&self, w: Vec3A) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing G2.
    #[inline]
    pub fn g2(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// A visible normal for `wo` (wo.z > 0).
    pub fn sample_visible_normal(&self, wo: Vec3A, u: Vec2) -> Vec3A {
        let a = self.alpha;
        let vh = Vec3A::new(a * wo.x, a * wo.y, wo.z).normalize();
        let len2 = vh.x * vh.x + vh.y * vh.y;
        let t1 = if len2 > 0.0 {
            Vec3A::new(-vh.y, vh.x, 0.0) / len2.sqrt()
        } else {
            Vec3A::X
        };
        let t2 = vh.cross(t1);
        let r = u.x.sqrt();
        let phi = 2.0 * PI * u.y;
        let p1 = r * phi.cos();
        let mut p2 = r * phi.sin();
        let s = 0.5 * (1.0 + vh.z);
        p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
        let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
        Vec3A::new(a * nh.x, a * nh.y, nh.z.max(1e-7)).normalize()
    }

    /// Solid-angle pdf of the reflected direction `wi` when `h` is sampled from the
    /// visible normals of `wo`: D_wo(h) / (4 |wo·h|) = G1(wo)·D(h) / (4 cos θo).
    #[inline]
    pub fn pdf_reflect(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        let h = (wo + wi).normalize_or_zero();
        if wo.z <= 0.0 || h == Vec3A::ZERO || wo.dot(h) <= 0.0 {
            return 0.0;
        }
        self.g1(wo) * self.d(h) / (4.0 * wo.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projected_normal_distribution_integrates_to_one() {
        // ∫ D(h) cos θh dω = 1, by midpoint quadrature in (cos θ, φ).
        for alpha in [0.05f32, 0.3, 1.0] {
            let g = Ggx { alpha };
            let n = 4000;
            let mut sum = 0.0f64;
            for i in 0..n {
                // Substitute cos θ = 1 − x² to resolve the peak of narrow lobes.
                let x = (i as f64 + 0.5) / n as f64;
                let c = 1.0 - x * x;
                let jac = 2.0 * x;
                let s = (1.0 - c * c).max(0.0).sqrt();
                let h = Vec3A::new(s as f32, 0.0, c as f32);
                sum += g.d(h) as f64 * c * jac * 2.0 * std::f64::consts::PI / n as f64;
            }
            assert!((sum - 1.0).abs() < 2e-3, "alpha {alpha}: {sum}");
        }
    }
}
