//! Warping functions from the unit square, the alias table, MIS heuristics and the
//! orthonormal frame used by the BSDFs.

use glam::{Vec2, Vec3A};
use std::f32::consts::{FRAC_1_PI, PI};

/// An orthonormal basis around `n` (Duff et al. 2017, branchless).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub s: Vec3A,
    pub t: Vec3A,
    pub n: Vec3A,
}

impl Frame {
    pub fn from_normal(n: Vec3A) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            s: Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            t: Vec3A::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }
    /// A frame whose first axis follows `tangent` projected onto the plane of `n`.
    pub fn from_normal_tangent(n: Vec3A, tangent: Vec3A) -> Frame {
        let s = (tangent - n * n.dot(tangent)).normalize_or_zero();
        if s == Vec3A::ZERO || !s.is_finite() {
            return Frame::from_normal(n);
        }
        Frame {
            s,
            t: n.cross(s),
            n,
        }
    }
    #[inline]
    pub fn to_local(&self, v: Vec3A) -> Vec3A {
        Vec3A::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
    #[inline]
    pub fn to_world(&self, v: Vec3A) -> Vec3A {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

#[inline]
pub fn concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, PI / 4.0 * (o.y / o.x))
    } else {
        (o.y, PI / 2.0 - PI / 4.0 * (o.x / o.y))
    };
    r * Vec2::new(theta.cos(), theta.sin())
}

/// Cosine-weighted direction on the +z hemisphere; pdf = cos θ / π.
#[inline]
pub fn cosine_hemisphere(u: Vec2) -> Vec3A {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3A::new(d.x, d.y, z)
}

#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere; pdf = 1 / 4π.
#[inline]
pub fn uniform_sphere(u: Vec2) -> Vec3A {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3A::new(r * phi.cos(), r * phi.sin(), z)
}

pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Uniform direction in the cone of directions within θ_max of +z (cos θ ≥
/// `cos_max`); pdf = [`uniform_cone_pdf`].
#[inline]
pub fn uniform_cone(u: Vec2, cos_max: f32) -> Vec3A {
    let z = 1.0 - u.x * (1.0 - cos_max);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3A::new(r * phi.cos(), r * phi.sin(), z)
}

#[inline]
pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (2.0 * PI * (1.0 - cos_max))
}

/// Uniform barycentrics (b1, b2) on a triangle (Heitz 2019, low distortion).
#[inline]
pub fn uniform_triangle(u: Vec2) -> (f32, f32) {
    let (b0, b1);
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    // Returned as the weights of the second and third vertex.
    (b1, 1.0 - b0 - b1)
}

/// Veach's power heuristic with β = 2, for `nf` samples of pdf `f` against `g`.
#[inline]
pub fn power_heuristic(f: f32, g: f32) -> f32 {
    let (f2, g2) = (f * f, g * g);
    if f2.is_infinite() {
        return 1.0;
    }
    if f2 + g2 == 0.0 {
        0.0
    } else {
        f2 / (f2 + g2)
    }
}

/// Walker's alias method (Vose's construction): O(1) sampling of a discrete
/// distribution.
#[derive(Clone, Debug, Default)]
pub struct AliasTable {
    prob: Vec<f32>,
    alias: Vec<u32>,
    pmf: Vec<f32>,
    total: f64,
}

impl AliasTable {
    /// Weights must be finite and non-negative; an all-zero table samples nothing.
    pub fn new(weights: &[f32]) -> AliasTable {
        let n = weights.len();
        let total: f64 = weights.iter().map(|&w| w.max(0.0) as f64).sum();
        if n == 0 || total <= 0.0 {
            return AliasTable {
                prob: Vec::new(),
                alias: Vec::new(),
                pmf: vec![0.0; n],
                total: 0.0,
            };
        }
        let pmf: Vec<f32> = weights
            .iter()
            .map(|&w| (w.max(0.0) as f64 / total) as f32)
            .collect();
        let mut scaled: Vec<f64> = weights
            .iter()
            .map(|&w| w.max(0.0) as f64 / total * n as f64)
            .collect();
        let mut prob = vec![1.0f32; n];
        let mut alias: Vec<u32> = (0..n as u32).collect();
        let mut small: Vec<usize> = Vec::new();
        let mut large: Vec<usize> = Vec::new();
        for (i, &p) in scaled.iter().enumerate() {
            if p < 1.0 {
                small.push(i)
            } else {
                large.push(i)
            }
        }
        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            prob[s] = scaled[s] as f32;
            alias[s] = l as u32;
            scaled[l] -= 1.0 - scaled[s];
            if scaled[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // Leftovers are 1 up to rounding.
        for i in small.into_iter().chain(large) {
            prob[i] = 1.0;
        }
        AliasTable {
            prob,
            alias,
            pmf,
            total,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.prob.is_empty()
    }
    pub fn len(&self) -> usize {
        self.pmf.len()
    }
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Samples an index with one uniform number (its fractional part is reused).
    #[inline]
    pub fn sample(&self, u: f32) -> Option<(usize, f32)> {
        self.sample_remap(u).map(|(k, pmf, _)| (k, pmf))
    }

    /// Like `sample`, and also a uniform number in [0, 1) for further use, independent
    /// of the index chosen (the position within the chosen column's part).
    #[inline]
    pub fn sample_remap(&self, u: f32) -> Option<(usize, f32, f32)> {
        if self.prob.is_empty() {
            return None;
        }
        let n = self.prob.len();
        let x = u * n as f32;
        let i = (x as usize).min(n - 1);
        let frac = x - i as f32;
        let p = self.prob[i];
        let (k, r) = if frac < p {
            (i, frac / p)
        } else {
            (self.alias[i] as usize, (frac - p) / (1.0 - p))
        };
        Some((k, self.pmf[k], r.clamp(0.0, 1.0 - f32::EPSILON / 2.0)))
    }

    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf[i]
    }
}

/// A piecewise-constant density over the unit square, constant on each of `nu × nv`
/// cells (row `v`, column `u`, row 0 at v = 0): a marginal alias table over the rows
/// and one conditional table per row, so a sample costs O(1). Its density at a point is
/// that of the point's cell, the same number `sample` returns for it, so a sampled
/// point and a looked-up one agree exactly.
#[derive(Clone, Debug, Default)]
pub struct Distribution2D {
    nu: usize,
    nv: usize,
    rows: AliasTable,
    columns: Vec<AliasTable>,
}

impl Distribution2D {
    /// From cell weights in row order (`weights[v · nu + u]`), finite and non-negative;
    /// None when they sum to zero.
    pub fn new(weights: &[f32], nu: usize, nv: usize) -> Option<Distribution2D> {
        assert_eq!(weights.len(), nu * nv, "one weight per cell");
        let columns: Vec<AliasTable> = weights.chunks(nu.max(1)).map(AliasTable::new).collect();
        let row_sums: Vec<f32> = columns.iter().map(|c| c.total() as f32).collect();
        let rows = AliasTable::new(&row_sums);
        (!rows.is_empty()).then_some(Distribution2D {
            nu,
            nv,
            rows,
            columns,
        })
    }

    /// A point of the unit square and its density there.
    #[inline]
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        // The row table is not empty (`new`), and a chosen row has weight.
        let (v, pv, rv) = self.rows.sample_remap(u.y).unwrap_or((0, 0.0, 0.0));
        let (c, pu, ru) = self.columns[v].sample_remap(u.x).unwrap_or((0, 0.0, 0.0));
        let p = Vec2::new(in_cell(c, ru, self.nu), in_cell(v, rv, self.nv));
        (p, pv * pu * (self.nu * self.nv) as f32)
    }

    /// The density at a point of the unit square (that of its cell).
    #[inline]
    pub fn pdf(&self, p: Vec2) -> f32 {
        let (c, v) = self.cell(p);
        self.rows.pmf(v) * self.columns[v].pmf(c) * (self.nu * self.nv) as f32
    }

    /// The cell (column, row) holding `p`; points outside the square clamp to its edge.
    #[inline]
    pub fn cell(&self, p: Vec2) -> (usize, usize) {
        let idx = |x: f32, n: usize| ((x * n as f32) as isize).clamp(0, n as isize - 1) as usize;
        (idx(p.x, self.nu), idx(p.y, self.nv))
    }

    /// The centre of cell (column, row).
    #[inline]
    pub fn cell_centre(&self, (c, v): (usize, usize)) -> Vec2 {
        Vec2::new(
            (c as f32 + 0.5) / self.nu as f32,
            (v as f32 + 0.5) / self.nv as f32,
        )
    }

    /// Memory the tables hold.
    pub fn bytes(&self) -> usize {
        // Each table keeps a probability, an alias and a pmf per entry.
        (self.nu * self.nv + self.nv) * 12
            + self.columns.capacity() * std::mem::size_of::<AliasTable>()
    }
}

/// The coordinate `(i + r) / n` for `r` in [0, 1), moved by an ulp or two where rounding
/// puts it in a neighbouring cell, so that looking it up finds cell `i` again.
#[inline]
fn in_cell(i: usize, r: f32, n: usize) -> f32 {
    let mut x = (i as f32 + r) / n as f32;
    for _ in 0..4 {
        let k = (x * n as f32) as usize;
        if k == i {
            break;
        }
        x = f32::from_bits(if k > i {
            x.to_bits() - 1
        } else {
            x.to_bits() + 1
        });
    }
    x
}

/// A triangle cut into n² equal sub-triangles in barycentric coordinates (n per edge):
/// slot 2·(i·n + j) + upper for the cell (i, j) of (b1·n, b2·n), its lower triangle
/// (corners (i, j), (i+1, j), (i, j+1)) or, where i + j ≤ n − 2, its upper one
/// (corners (i+1, j+1), (i, j+1), (i+1, j)). The other slots are empty.
pub struct TriangleGrid {
    pub n: u32,
}

impl TriangleGrid {
    pub fn slots(&self) -> usize {
        2 * (self.n * self.n) as usize
    }

    /// Whether `slot` is one of the n² sub-triangles.
    pub fn valid(&self, slot: usize) -> bool {
        let (cell, upper) = (slot / 2, slot % 2 == 1);
        let (i, j) = (cell as u32 / self.n, cell as u32 % self.n);
        if upper {
            i + j + 2 <= self.n
        } else {
            i + j < self.n
        }
    }

    /// The corners of sub-triangle `slot` as (b1, b2).
    pub fn corners(&self, slot: usize) -> [Vec2; 3] {
        let (cell, upper) = (slot / 2, slot % 2 == 1);
        let (i, j) = ((cell as u32 / self.n) as f32, (cell as u32 % self.n) as f32);
        let s = 1.0 / self.n as f32;
        let v = |a: f32, b: f32| Vec2::new(a * s, b * s);
        if upper {
            [v(i + 1.0, j + 1.0), v(i, j + 1.0), v(i + 1.0, j)]
        } else {
            [v(i, j), v(i + 1.0, j), v(i, j + 1.0)]
        }
    }

    /// A point of sub-triangle `slot`, uniform in it.
    pub fn sample(&self, slot: usize, u: Vec2) -> Vec2 {
        let [a, b, c] = self.corners(slot);
        let (w1, w2) = uniform_triangle(u);
        a + w1 * (b - a) + w2 * (c - a)
    }

    /// The slot whose sub-triangle holds barycentrics `b` (points on shared edges go
    /// to either side; outside the triangle, the nearest cell's).
    pub fn slot_of(&self, b: Vec2) -> usize {
        let n = self.n as f32;
        let (u, v) = ((b.x * n).clamp(0.0, n), (b.y * n).clamp(0.0, n));
        let mut i = (u.floor() as u32).min(self.n - 1);
        let mut j = (v.floor() as u32).min(self.n - 1);
        while i + j > self.n - 1 {
            // On the hypotenuse at a cell corner: the cell below it.
            if i > j {
                i -= 1;
            } else {
                j -= 1;
            }
        }
        let upper = (u - i as f32) + (v - j as f32) > 1.0 && i + j + 2 <= self.n;
        2 * (i * self.n + j) as usize + upper as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{chi_square_test, test_rng as rng};

    /// A map with a bright spot, a black half and a row of zeros: a chi-square test of
    /// where samples land against the weights, the returned density against the
    /// looked-up one at the same point, and nothing in a cell of weight zero.
    #[test]
    fn distribution_2d_matches_its_weights_chi_square() {
        let (nu, nv) = (24usize, 12usize);
        let mut w = vec![0f32; nu * nv];
        for v in 0..nv {
            for u in 0..nu {
                w[v * nu + u] = if u >= nu / 2 || v == 3 {
                    0.0
                } else if (u, v) == (5, 7) {
                    500.0
                } else {
                    1.0 + (u * v % 7) as f32
                };
            }
        }
        let d = Distribution2D::new(&w, nu, nv).unwrap();
        let total: f64 = w.iter().map(|&x| x as f64).sum();
        let n = 600_000;
        let mut hist = vec![0f64; nu * nv];
        let mut r = rng(7);
        for _ in 0..n {
            let (p, pdf) = d.sample(Vec2::new(r(), r()));
            assert!(
                (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y),
                "{p}"
            );
            assert_eq!(pdf, d.pdf(p), "at {p}");
            let (cu, cv) = d.cell(p);
            assert!(
                w[cv * nu + cu] > 0.0,
                "a sample in an empty cell ({cu}, {cv})"
            );
            let want = w[cv * nu + cu] as f64 / total * (nu * nv) as f64;
            assert!(
                (pdf as f64 - want).abs() < 1e-4 * want,
                "{pdf} against {want}"
            );
            hist[cv * nu + cu] += 1.0;
        }
        let expected: Vec<f64> = w.iter().map(|&x| x as f64 / total * n as f64).collect();
        let p = chi_square_test(&hist, &expected, 5.0);
        assert!(p > 1e-3, "2D distribution chi-square p = {p}");
        assert!(Distribution2D::new(&[0.0; 6], 3, 2).is_none());
    }

    #[test]
    fn alias_table_matches_weights_chi_square() {
        let w = [1.0, 0.0, 3.0, 0.5, 7.0, 2.5, 0.01, 4.0];
        let t = AliasTable::new(&w);
        let mut r = rng(1);
        let n = 400_000;
        let mut hist = vec![0.0f64; w.len()];
        for _ in 0..n {
            let (k, p) = t.sample(r()).unwrap();
            assert!((p - t.pmf(k)).abs() < 1e-7);
            hist[k] += 1.0;
        }
        let total: f32 = w.iter().sum();
        let expected: Vec<f64> = w.iter().map(|&x| (x / total) as f64 * n as f64).collect();
        let p = chi_square_test(&hist, &expected, 5.0);
        assert!(p > 1e-3, "alias table chi-square p = {p}");
        assert_eq!(hist[1], 0.0);
    }

    #[test]
    fn cosine_hemisphere_chi_square() {
        // Bins in (cos θ, φ); expected mass of each bin integrates the pdf exactly.
        let (nt, np) = (10, 20);
        let mut hist = vec![0.0f64; nt * np];
        let n = 500_000;
        let mut r = rng(2);
        for _ in 0..n {
            let d = cosine_hemisphere(Vec2::new(r(), r()));
            assert!(d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-5);
            let i = ((d.z * nt as f32) as usize).min(nt - 1);
            let phi = d.y.atan2(d.x).rem_euclid(2.0 * PI);
            let j = ((phi / (2.0 * PI) * np as f32) as usize).min(np - 1);
            hist[i * np + j] += 1.0;
        }
        // ∫ cos/π dω over cos∈[a,b], φ-slice = (b² − a²)/2 / np·2 ... = (b²−a²)/np
        let mut expected = vec![0.0f64; nt * np];
        for i in 0..nt {
            let (a, b) = (i as f64 / nt as f64, (i + 1) as f64 / nt as f64);
            for j in 0..np {
                expected[i * np + j] = (b * b - a * a) / np as f64 * n as f64;
            }
        }
        let p = chi_square_test(&hist, &expected, 5.0);
        assert!(p > 1e-3, "p = {p}");
    }

    #[test]
    fn uniform_cone_chi_square() {
        // Bins in (cos θ, φ) over the cone; each holds solid angle Δcos·Δφ.
        let cos_max = 0.8f32;
        let (nt, np) = (10, 16);
        let mut hist = vec![0.0f64; nt * np];
        let n = 400_000;
        let mut r = rng(4);
        for _ in 0..n {
            let d = uniform_cone(Vec2::new(r(), r()), cos_max);
            assert!(d.z >= cos_max - 1e-6 && (d.length() - 1.0).abs() < 1e-5);
            let i = (((d.z - cos_max) / (1.0 - cos_max) * nt as f32) as usize).min(nt - 1);
            let phi = d.y.atan2(d.x).rem_euclid(2.0 * PI);
            let j = ((phi / (2.0 * PI) * np as f32) as usize).min(np - 1);
            hist[i * np + j] += 1.0;
        }
        let bin_solid_angle =
            (1.0 - cos_max as f64) / nt as f64 * 2.0 * std::f64::consts::PI / np as f64;
        let expected = vec![bin_solid_angle * uniform_cone_pdf(cos_max) as f64 * n as f64; nt * np];
        let total: f64 = expected.iter().sum();
        assert!(
            (total - n as f64).abs() < 1e-3 * n as f64,
            "pdf integrates to {}",
            total / n as f64
        );
        let p = chi_square_test(&hist, &expected, 5.0);
        assert!(p > 1e-3, "uniform cone chi-square p = {p}");
    }

    #[test]
    fn uniform_triangle_is_uniform() {
        let mut r = rng(3);
        // Split the triangle (0,0),(1,0),(0,1) into 4 congruent sub-triangles.
        let mut hist = [0.0f64; 4];
        let n = 200_000;
        for _ in 0..n {
            let (b1, b2) = uniform_triangle(Vec2::new(r(), r()));
            assert!(b1 >= 0.0 && b2 >= 0.0 && b1 + b2 <= 1.0 + 1e-6);
            let k = if b1 > 0.5 {
                0
            } else if b2 > 0.5 {
                1
            } else if b1 + b2 < 0.5 {
                2
            } else {
                3
            };
            hist[k] += 1.0;
        }
        let p = chi_square_test(&hist, &[n as f64 / 4.0; 4], 5.0);
        assert!(p > 1e-3, "p = {p}");
    }

    #[test]
    fn frame_is_orthonormal() {
        let mut r = rng(4);
        for _ in 0..1000 {
            let n = uniform_sphere(Vec2::new(r(), r()));
            let f = Frame::from_normal(n);
            assert!(
                f.s.dot(f.t).abs() < 1e-5 && f.s.dot(n).abs() < 1e-5 && f.t.dot(n).abs() < 1e-5
            );
            assert!((f.s.length() - 1.0).abs() < 1e-5 && (f.t.length() - 1.0).abs() < 1e-5);
            let v = Vec3A::new(0.3, -0.4, 0.5);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn triangle_grid_tiles_the_triangle() {
        for n in [1u32, 2, 5, 8] {
            let grid = TriangleGrid { n };
            let valid: Vec<usize> = (0..grid.slots()).filter(|&k| grid.valid(k)).collect();
            assert_eq!(valid.len(), (n * n) as usize);
            let mut next = rng(n as u64);
            for &slot in &valid {
                let [a, b, c] = grid.corners(slot);
                // Equal areas, inside the parent triangle.
                let area = 0.5 * (b - a).perp_dot(c - a).abs();
                assert!(
                    (area * (n * n) as f32 - 0.5).abs() < 1e-5,
                    "n {n} slot {slot}"
                );
                for _ in 0..50 {
                    let p = grid.sample(slot, Vec2::new(next(), next()));
                    assert!(p.x >= -1e-6 && p.y >= -1e-6 && p.x + p.y <= 1.0 + 1e-6);
                    // Interior points map back to their own slot.
                    let centre = (a + b + c) / 3.0;
                    let q = centre + 0.98 * (p - centre);
                    assert_eq!(grid.slot_of(q), slot, "n {n} point {q}");
                }
            }
            // Corners and edges of the parent map to valid slots.
            for p in [
                Vec2::ZERO,
                Vec2::X,
                Vec2::Y,
                Vec2::splat(0.5),
                Vec2::new(0.3, 0.7),
            ] {
                assert!(grid.valid(grid.slot_of(p)), "n {n} point {p}");
            }
        }
    }

    #[test]
    fn alias_remap_is_uniform_within_the_chosen_index() {
        let table = AliasTable::new(&[1.0, 3.0, 0.0, 2.0]);
        let mut next = rng(9);
        let (n, bins) = (200_000, 10);
        let mut hist = vec![vec![0.0f64; bins]; 4];
        for _ in 0..n {
            let (k, _, r) = table.sample_remap(next()).unwrap();
            assert!((0.0..1.0).contains(&r));
            hist[k][(r * bins as f32) as usize] += 1.0;
        }
        assert!(hist[2].iter().all(|&c| c == 0.0));
        for k in [0, 1, 3] {
            let total: f64 = hist[k].iter().sum();
            assert!((total / n as f64 - table.pmf(k) as f64).abs() < 0.01);
            let expected = vec![total / bins as f64; bins];
            let p = chi_square_test(&hist[k], &expected, 5.0);
            assert!(p > 1e-4, "index {k}: p = {p}");
        }
    }
}
