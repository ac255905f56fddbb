//! Watertight ray–triangle intersection (Woop, Benthin and Wald, JCGT 2013): the ray is
//! sheared so it points along +z, edge functions are evaluated in 2D, and ties fall
//! back to double precision, so a ray through a shared edge or vertex hits at least
//! one of the triangles that share it.

use glam::{Vec3, Vec3A};

/// Per-ray constants of the shear transform. The permutation and shear are folded
/// into three row vectors, so that `x = row_x · (p − o)` is the paper's
/// `p[kx] − Sx·p[kz]` exactly (the other products are by exact zeros and ones) without
/// indexing by a run-time axis.
#[derive(Clone, Copy, Debug)]
pub struct RayShear {
    pub origin: Vec3A,
    row_x: Vec3A,
    row_y: Vec3A,
    row_z: Vec3A,
}

impl RayShear {
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3) -> RayShear {
        let a = dir.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding: swap when the dominant direction is negative.
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = dir[kz];
        let (sx, sy, sz) = (dir[kx] / dz, dir[ky] / dz, 1.0 / dz);
        let mut row_x = [0.0f32; 3];
        let mut row_y = [0.0f32; 3];
        let mut row_z = [0.0f32; 3];
        row_x[kx] = 1.0;
        row_x[kz] = -sx;
        row_y[ky] = 1.0;
        row_y[kz] = -sy;
        row_z[kz] = sz;
        RayShear {
            origin: Vec3A::from(origin),
            row_x: Vec3A::from_array(row_x),
            row_y: Vec3A::from_array(row_y),
            row_z: Vec3A::from_array(row_z),
        }
    }
}

/// Returns (t, b1, b2) for a hit with `0 < t < t_max`.
#[inline(always)]
pub fn intersect(
    r: &RayShear,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
    t_max: f32,
) -> Option<(f32, f32, f32)> {
    let a = Vec3A::from(p0) - r.origin;
    let b = Vec3A::from(p1) - r.origin;
    let c = Vec3A::from(p2) - r.origin;
    // Sheared x and y of the three vertices; z is scaled later, only for hits.
    let ax = axis_dot(r.row_x, a);
    let ay = axis_dot(r.row_y, a);
    let bx = axis_dot(r.row_x, b);
    let by = axis_dot(r.row_y, b);
    let cx = axis_dot(r.row_x, c);
    let cy = axis_dot(r.row_y, c);
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        let (ax, ay, bx, by, cx, cy) = (
            ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
        );
        u = (cx * by - cy * bx) as f32;
        v = (ax * cy - ay * cx) as f32;
        w = (bx * ay - by * ax) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let az = axis_dot(r.row_z, a);
    let bz = axis_dot(r.row_z, b);
    let cz = axis_dot(r.row_z, c);
    let t_raw = u * az + v * bz + w * cz;
    // Behind the origin: the signs of t·det and det differ (cheap, before dividing).
    if (t_raw <= 0.0 && det > 0.0) || (t_raw >= 0.0 && det < 0.0) {
        return None;
    }
    // The range test is on the divided distance, so that every caller (any traversal
    // order, brute force) compares the same rounded numbers.
    let inv = 1.0 / det;
    let t = t_raw * inv;
    if !(t > 0.0 && t < t_max) {
        return None;
    }
    Some((t, v * inv, w * inv))
}

/// `row · v` summed in axis order, as the scalar formulation rounds.
#[inline(always)]
fn axis_dot(row: Vec3A, v: Vec3A) -> f32 {
    let m = row * v;
    m.x + m.y + m.z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_centre_with_right_barycentrics() {
        let r = RayShear::new(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, -1.0));
        let h = intersect(&r, Vec3::ZERO, Vec3::X, Vec3::Y, 10.0).unwrap();
        assert!((h.0 - 1.0).abs() < 1e-6);
        assert!((h.1 - 0.25).abs() < 1e-6 && (h.2 - 0.25).abs() < 1e-6);
        // Both sides hit.
        let r = RayShear::new(Vec3::new(0.25, 0.25, -1.0), Vec3::new(0.0, 0.0, 1.0));
        assert!(intersect(&r, Vec3::ZERO, Vec3::X, Vec3::Y, 10.0).is_some());
    }

    #[test]
    fn respects_range() {
        let r = RayShear::new(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert!(intersect(&r, Vec3::ZERO, Vec3::X, Vec3::Y, 0.999).is_none());
        let r = RayShear::new(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, 1.0));
        assert!(intersect(&r, Vec3::ZERO, Vec3::X, Vec3::Y, 10.0).is_none());
    }

    #[test]
    fn shared_edge_is_hit_by_one_of_two_triangles() {
        // Two triangles sharing the diagonal of a unit square; rays exactly on it.
        let (p0, p1, p2, p3) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        for i in 0..=100 {
            let s = i as f32 / 100.0;
            let r = RayShear::new(Vec3::new(s, s, 1.0), Vec3::new(0.0, 0.0, -1.0));
            let a = intersect(&r, p0, p1, p2, 10.0).is_some();
            let b = intersect(&r, p0, p2, p3, 10.0).is_some();
            assert!(a || b, "ray {i} leaked through the shared edge");
        }
    }
}
