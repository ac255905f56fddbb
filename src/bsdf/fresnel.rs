//! Fresnel terms: the glTF specification's Schlick form, and the exact unpolarised
//! dielectric equations used for transmitting materials.

use glam::Vec3A;

#[inline]
pub fn schlick(f0: Vec3A, cos: f32) -> Vec3A {
    let m = (1.0 - cos.abs()).clamp(0.0, 1.0);
    let m5 = (m * m) * (m * m) * m;
    f0 + (Vec3A::ONE - f0) * m5
}

/// Reflectance of a smooth dielectric interface. `cos_i` is measured against the
/// normal on the incident side's hemisphere when positive; `eta` = n_transmitted /
/// n_incident for that orientation. Returns 1 under total internal reflection.
pub fn dielectric(cos_i: f32, eta: f32) -> f32 {
    dielectric_f64(cos_i as f64, eta as f64) as f32
}

/// `dielectric` in f64: near the critical angle cos θt = √(1 − sin²θt) cancels.
pub fn dielectric_f64(cos_i: f64, eta: f64) -> f64 {
    let (cos_i, eta) = if cos_i < 0.0 {
        (-cos_i, 1.0 / eta)
    } else {
        (cos_i, eta)
    };
    let cos_i = cos_i.min(1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

/// Refracts `wo` (pointing away from the surface, on the side of `n`) through an
/// interface of relative index `eta` = n_t / n_i. None under total internal reflection.
pub fn refract(wo: Vec3A, n: Vec3A, eta: f32) -> Option<Vec3A> {
    let cos_i = wo.dot(n);
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(-wo / eta + (cos_i / eta - cos_t) * n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_and_tir() {
        let f = dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        // From inside glass beyond the critical angle (41.8°).
        assert_eq!(dielectric(-(50f32.to_radians().cos()), 1.5), 1.0);
        assert!(dielectric(0.0001, 1.5) > 0.99);
    }

    #[test]
    fn refraction_obeys_snell() {
        let wo = Vec3A::new(0.6, 0.0, 0.8);
        let wt = refract(wo, Vec3A::Z, 1.5).unwrap();
        let sin_i = 0.6;
        let sin_t = wt.x.abs() / wt.length();
        assert!((sin_i - 1.5 * sin_t).abs() < 1e-5);
        assert!(wt.z < 0.0 && (wt.length() - 1.0).abs() < 1e-5);
    }
}
