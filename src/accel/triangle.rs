//! Watertight ray–triangle intersection (Woop, Benthin and Wald, JCGT 2013): the ray is
//! sheared so it points along +z, edge functions are evaluated in 2D, and ties fall
//! back to double precision, so a ray through a shared edge or vertex hits at least
//! one of the triangles that share it.

use glam::{Vec3, Vec3A, Vec4};

/// Per-ray constants of the shear transform: the axis permutation (kx, ky, kz) that
/// makes z the dominant direction, and the shear (Sx, Sy, Sz).
#[derive(Clone, Copy, Debug)]
pub struct RayShear {
    pub origin: Vec3A,
    k: [usize; 3],
    s: [f32; 3],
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
        RayShear {
            origin: Vec3A::from(origin),
            k: [kx, ky, kz],
            s: [sx, sy, sz],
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
    let [kx, ky, kz] = r.k;
    let [sx, sy, sz] = r.s;
    let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
    let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
    let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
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
    let t_raw = u * (sz * a[kz]) + v * (sz * b[kz]) + w * (sz * c[kz]);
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

/// Four triangles in structure-of-arrays form: `v[3 * i + axis]` holds coordinate
/// `axis` of vertex `i` of each lane. A leaf with fewer than four triangles repeats
/// its last one, which can only report the same hit again.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Tri4 {
    pub v: [[f32; 4]; 9],
    /// Scene triangle id of each lane.
    pub prim: [u32; 4],
}

impl Tri4 {
    /// Packs one to four triangles (`tris` must not be empty).
    pub fn pack(tris: &[([Vec3; 3], u32)]) -> Tri4 {
        debug_assert!(!tris.is_empty() && tris.len() <= 4);
        let mut out = Tri4 {
            v: [[0.0; 4]; 9],
            prim: [0; 4],
        };
        for lane in 0..4 {
            let (p, id) = tris[lane.min(tris.len() - 1)];
            for (i, vertex) in p.iter().enumerate() {
                for axis in 0..3 {
                    out.v[3 * i + axis][lane] = vertex[axis];
                }
            }
            out.prim[lane] = id;
        }
        out
    }

    pub fn triangle(&self, lane: usize) -> [Vec3; 3] {
        let vertex = |i: usize| {
            Vec3::new(
                self.v[3 * i][lane],
                self.v[3 * i + 1][lane],
                self.v[3 * i + 2][lane],
            )
        };
        [vertex(0), vertex(1), vertex(2)]
    }
}

/// Hits of one ray against four triangles: a lane bit mask and each lane's distance
/// and barycentrics (meaningful only where the mask is set).
pub struct Hits4 {
    pub mask: u32,
    pub t: [f32; 4],
    pub b1: [f32; 4],
    pub b2: [f32; 4],
}

/// `intersect` on four triangles at once. Every lane performs the scalar test's
/// operations in the same order (no fused multiply–adds in either), and lanes where an edge function is exactly zero go
/// to the scalar test (its double-precision fallback), so both give bit-identical
/// answers: a traversal may use either.
#[inline(always)]
pub fn intersect4(r: &RayShear, tri: &Tri4, t_max: f32) -> Hits4 {
    let [kx, ky, kz] = r.k;
    let o = [r.origin.x, r.origin.y, r.origin.z];
    let rel = |vertex: usize, axis: usize| {
        Vec4::from_array(tri.v[3 * vertex + axis]) - Vec4::splat(o[axis])
    };
    let (sx, sy, sz) = (
        Vec4::splat(r.s[0]),
        Vec4::splat(r.s[1]),
        Vec4::splat(r.s[2]),
    );
    let sheared = |vertex: usize| {
        let z = rel(vertex, kz);
        (rel(vertex, kx) - sx * z, rel(vertex, ky) - sy * z, z)
    };
    let (ax, ay, az) = sheared(0);
    let (bx, by, bz) = sheared(1);
    let (cx, cy, cz) = sheared(2);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let zero = Vec4::ZERO;
    let edge_zero = (u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero)).bitmask();
    let outside = (u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero))
        & (u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero));
    let det = u + v + w;
    let t_raw = u * (sz * az) + v * (sz * bz) + w * (sz * cz);
    let behind = (t_raw.cmple(zero) & det.cmpgt(zero)) | (t_raw.cmpge(zero) & det.cmplt(zero));
    let inv = Vec4::ONE / det;
    let t = t_raw * inv;
    let in_range = t.cmpgt(zero) & t.cmplt(Vec4::splat(t_max));
    let miss = outside | det.cmpeq(zero) | behind;
    let mut hits = Hits4 {
        mask: (in_range.bitmask() & !miss.bitmask()) & !edge_zero,
        t: t.to_array(),
        b1: (v * inv).to_array(),
        b2: (w * inv).to_array(),
    };
    if edge_zero != 0 {
        for lane in 0..4 {
            if edge_zero & (1 << lane) == 0 {
                continue;
            }
            let [p0, p1, p2] = tri.triangle(lane);
            if let Some((t, b1, b2)) = intersect(r, p0, p1, p2, t_max) {
                hits.mask |= 1 << lane;
                hits.t[lane] = t;
                hits.b1[lane] = b1;
                hits.b2[lane] = b2;
            }
        }
    }
    hits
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

    /// The four-wide test gives the scalar test's answers bit for bit, including on
    /// rays aimed exactly at vertices and edges (the double-precision lanes) and on
    /// partly filled packs.
    #[test]
    fn four_wide_test_matches_scalar_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut f = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut v3 = || Vec3::new(f(), f(), f()) * 2.0 - Vec3::ONE;
        let (mut hits, mut exact) = (0, 0);
        for i in 0..20_000 {
            let tris: Vec<([Vec3; 3], u32)> = (0..1 + i % 4)
                .map(|k| ([v3(), v3(), v3()], k as u32))
                .collect();
            let origin = v3() * 3.0;
            // Every third ray aims exactly at a vertex or an edge midpoint.
            let [a, b, _] = tris[0].0;
            let target = match i % 3 {
                0 => a,
                1 => a + (b - a) * 0.5,
                _ => v3(),
            };
            let dir = if i % 7 == 0 {
                // Axis-aligned directions, where shear terms vanish.
                let mut d = Vec3::ZERO;
                d[i % 3] = if i % 2 == 0 { -1.0 } else { 1.0 };
                d
            } else {
                target - origin
            };
            let t_max = if i % 5 == 0 { 0.7 } else { f32::INFINITY };
            let r = RayShear::new(origin, dir);
            let pack = Tri4::pack(&tris);
            let wide = intersect4(&r, &pack, t_max);
            for lane in 0..4 {
                let [p0, p1, p2] = tris[lane.min(tris.len() - 1)].0;
                let scalar = intersect(&r, p0, p1, p2, t_max);
                let lane_hit = wide.mask & (1 << lane) != 0;
                assert_eq!(lane_hit, scalar.is_some(), "ray {i} lane {lane}");
                if let Some((t, b1, b2)) = scalar {
                    hits += 1;
                    let got = (wide.t[lane], wide.b1[lane], wide.b2[lane]);
                    assert_eq!(
                        (t.to_bits(), b1.to_bits(), b2.to_bits()),
                        (got.0.to_bits(), got.1.to_bits(), got.2.to_bits()),
                        "ray {i} lane {lane}"
                    );
                    exact += (b1 == 0.0 || b2 == 0.0 || b1 + b2 == 1.0) as u32;
                }
            }
        }
        assert!(
            hits > 10_000 && exact > 100,
            "{hits} hits, {exact} on edges"
        );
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
