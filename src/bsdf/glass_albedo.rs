//! The rough dielectric's multiple scattering. Lobe G (Walter et al. 2007) scatters
//! once off the microfacets: what one facet sends into another is lost, a few percent
//! at roughness 0.3 and a fifth at grazing views of roughness 1, so a white rough glass
//! would render darker than its smooth limit. Its directional albedos E(cos θ,
//! roughness) from outside, from inside and as a thin wall are tabulated per ior, and
//! a diffuse-like lobe proportional to (1 − E(o))·(1 − E(i)) (Kulla and Conty 2017's
//! form) returns what single scattering misses. Its split between reflection and
//! transmission keeps the BSDF reciprocal with the η² of refraction, and every
//! direction's albedo (importance transport) is exactly what the table says is missing
//! plus E: 1 for white glass.
//!
//! With n the glass's ior, m = 1 − Ē the cosine-weighted mean loss of a side (Ē =
//! 2∫E(μ)μ dμ) and ε(μ) = 1 − E(μ), the lobe's value for importance transport is
//! - outside to outside: `A ε_out(μo) ε_out(μi) / π`,
//! - outside to inside: `n² K ε_out(μo) ε_in(μi) / π`,
//! - inside to inside: `C ε_in(μo) ε_in(μi) / π`,
//! - inside to outside: `K ε_in(μo) ε_out(μi) / π`,
//!
//! with `A m_out + n² K m_in = 1` and `C m_in + K m_out = 1` (each side's albedo
//! restored) and K chosen so that the share transmitted from outside is single
//! scattering's own, T̄_out / Ē_out. A thin wall splits one symmetric lobe by its
//! single scattering's reflected share.

use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;
use std::sync::{OnceLock, RwLock};

use super::fresnel;
use super::microfacet::Ggx;
use super::DELTA_ALPHA;

/// Grid columns, regular in √cos θ (the albedos fall fastest at grazing).
const COLS: usize = 32;
/// Grid rows, regular in √roughness (smooth glass changes fastest with roughness).
const ROWS: usize = 32;
/// Each entry is an n × n midpoint grid over the visible normals.
const QUADRATURE: usize = 48;
/// Below this mean loss a side has nothing to restore.
const NO_LOSS: f32 = 1e-6;

/// Which of the tables a direction's loss is read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Outside,
    Inside,
    Thin,
}

/// The tables of one ior: E from outside (η = ior), from inside (η = 1/ior, total
/// internal reflection included) and of a thin wall (its transmission is the
/// reflection mirrored), each `ROWS × COLS`; and per row the cosine-weighted means of
/// each and of the outside's transmitted part, computed from the interpolated rows so
/// that the lobe restores exactly what a lookup says is missing.
pub struct GlassAlbedo {
    ior: f32,
    e_out: Vec<f32>,
    e_in: Vec<f32>,
    e_thin: Vec<f32>,
    mean_e_out: Vec<f32>,
    mean_t_out: Vec<f32>,
    mean_e_in: Vec<f32>,
    mean_e_thin: Vec<f32>,
    /// Per side, the distributions the lobe samples its cosines from.
    loss_out: LossDistribution,
    loss_in: LossDistribution,
    loss_thin: LossDistribution,
}

/// Per row, a density over μ = cos θ piecewise constant on the grid's cells
/// (`[x_c², x_{c+1}²]`), proportional there to ∫ (1 − E(μ)) μ dμ: the lobe's
/// directions follow its value times the cosine, so that its sample weights stay
/// near 1 however the loss peaks at grazing.
struct LossDistribution {
    /// `ROWS × (COLS − 1)`: each row's cumulative cell probabilities.
    cdf: Vec<f32>,
    /// `ROWS × (COLS − 1)`: the density in μ on each cell.
    density: Vec<f32>,
}

/// The μ boundaries of grid cell `c`.
#[inline]
fn cell_bounds(c: usize) -> (f32, f32) {
    let x0 = c as f32 / (COLS - 1) as f32;
    let x1 = (c + 1) as f32 / (COLS - 1) as f32;
    (x0 * x0, x1 * x1)
}

impl LossDistribution {
    fn build(e: &[f32]) -> LossDistribution {
        let cells = COLS - 1;
        let (mut cdf, mut density) = (
            Vec::with_capacity(ROWS * cells),
            Vec::with_capacity(ROWS * cells),
        );
        for row in e.chunks(COLS) {
            let loss: Vec<f32> = row.iter().map(|v| (1.0 - v).max(0.0)).collect();
            let mut mass: Vec<f64> = (0..cells).map(|c| cell_integral(&loss, c)).collect();
            if mass.iter().sum::<f64>() <= 0.0 {
                // Nothing lost: any density serves (the lobe is never sampled).
                mass = (0..cells)
                    .map(|c| {
                        let (a, b) = cell_bounds(c);
                        (b * b - a * a) as f64
                    })
                    .collect();
            }
            let total: f64 = mass.iter().sum();
            let mut acc = 0.0f64;
            for (c, m) in mass.iter().enumerate() {
                acc += m / total;
                cdf.push(if c + 1 == cells { 1.0 } else { acc as f32 });
                let (a, b) = cell_bounds(c);
                density.push((m / total / (b - a) as f64) as f32);
            }
        }
        LossDistribution { cdf, density }
    }

    /// A cosine from row `r`.
    fn sample(&self, r: usize, u: f32) -> f32 {
        let cells = COLS - 1;
        let cdf = &self.cdf[r * cells..(r + 1) * cells];
        let c = cdf.partition_point(|&p| p <= u).min(cells - 1);
        let lo = if c == 0 { 0.0 } else { cdf[c - 1] };
        let t = if cdf[c] > lo {
            ((u - lo) / (cdf[c] - lo)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let (a, b) = cell_bounds(c);
        a + (b - a) * t
    }

    /// The density in μ of row `r` at `mu`.
    #[inline]
    fn density(&self, r: usize, mu: f32) -> f32 {
        let c = (col_coord(mu) as usize).min(COLS - 2);
        self.density[r * (COLS - 1) + c]
    }
}

/// ∫ loss(μ) μ dμ over grid cell `c`, the loss read by linear interpolation in x = √μ
/// (as lookups read it): 2∫ loss(x) x³ dx, by three-point Gauss–Legendre.
fn cell_integral(loss: &[f32], c: usize) -> f64 {
    let h = 1.0 / (COLS - 1) as f64;
    GAUSS3
        .iter()
        .map(|&(t, w)| {
            let x = (c as f64 + t) * h;
            let v = loss[c] as f64 * (1.0 - t) + loss[c + 1] as f64 * t;
            w * h * 2.0 * x * x * x * v
        })
        .sum()
}

/// Three-point Gauss–Legendre nodes and weights on [0, 1].
const GAUSS3: [(f64, f64); 3] = [
    (0.5 - 0.387_298_334_620_741_7, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.5 + 0.387_298_334_620_741_7, 5.0 / 18.0),
];

impl std::fmt::Debug for GlassAlbedo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GlassAlbedo(ior {})", self.ior)
    }
}

/// Single scattering's albedo from `cos_o` (importance transport, which carries no
/// 1/η²), by an n × n midpoint grid over the visible normals: each facet reflects
/// with its Fresnel weight and refracts (or, for a thin wall, passes the mirrored
/// reflection) with the rest, each weighing G2/G1 where the direction leaves on its
/// lobe's side. Returns (E, its transmitted part).
pub fn single_scattering_quadrature(
    cos_o: f32,
    roughness: f32,
    eta: f32,
    thin: bool,
    n: usize,
) -> (f32, f32) {
    let ggx = Ggx {
        alpha: (roughness * roughness).max(DELTA_ALPHA),
    };
    let s = (1.0 - cos_o * cos_o).max(0.0).sqrt();
    let o = Vec3A::new(s, 0.0, cos_o);
    let g1 = ggx.g1(o);
    let (mut r, mut t) = (0.0f64, 0.0f64);
    // The grid is regular in t = √(1 − u₁), weighted by du₁ = 2t dt: it crowds to
    // the rim of the projected disk, where the facets seen edge-on send the
    // reflection below the horizon within a sliver of u₁.
    let mut norm = 0.0f64;
    for a in 0..n {
        let t_ = (a as f64 + 0.5) / n as f64;
        let wa = 2.0 * t_;
        norm += wa * n as f64;
        for b in 0..n {
            let u = Vec2::new((1.0 - t_ * t_) as f32, (b as f32 + 0.5) / n as f32);
            let h = ggx.sample_visible_normal(o, u);
            let oh = o.dot(h);
            let f = fresnel::dielectric_f64(oh as f64, eta as f64);
            let reflected = 2.0 * oh * h - o;
            if reflected.z > 0.0 {
                let w = wa * (ggx.g2(o, reflected) / g1) as f64;
                r += f * w;
                if thin {
                    t += (1.0 - f) * w;
                }
            }
            if !thin {
                if let Some(i) = fresnel::refract(o, h, eta).filter(|i| i.z < 0.0) {
                    t += wa * (1.0 - f) * (ggx.g2(o, i) / g1) as f64;
                }
            }
        }
    }
    let nn = norm;
    (((r + t) / nn) as f32, (t / nn) as f32)
}

/// The column coordinate of a cosine: √cos θ scaled to the grid.
#[inline]
fn col_coord(cos: f32) -> f32 {
    cos.clamp(0.0, 1.0).sqrt() * (COLS - 1) as f32
}

/// The row and the fraction towards the next for a roughness.
#[inline]
fn row_of(roughness: f32) -> (usize, f32) {
    let y = roughness.clamp(0.0, 1.0).sqrt() * (ROWS - 1) as f32;
    let r = (y as usize).min(ROWS - 2);
    (r, y - r as f32)
}

/// 2∫₀¹ E(μ) μ dμ of a row read by linear interpolation in x = √μ: 4∫ E(x) x³ dx,
/// exact per cell by three-point Gauss–Legendre (the integrand is a quintic there).
fn cosine_mean(row: &[f32]) -> f32 {
    (0..COLS - 1)
        .map(|c| 2.0 * cell_integral(row, c))
        .sum::<f64>() as f32
}

impl GlassAlbedo {
    fn build(ior: f32) -> GlassAlbedo {
        use rayon::prelude::*;
        let entries: Vec<[f32; 4]> = (0..ROWS * COLS)
            .into_par_iter()
            .map(|k| {
                let (r, c) = (k / COLS, k % COLS);
                let x = c as f32 / (COLS - 1) as f32;
                let cos = (x * x).max(1e-5);
                let y = r as f32 / (ROWS - 1) as f32;
                let rough = y * y;
                let (e_out, t_out) =
                    single_scattering_quadrature(cos, rough, ior, false, QUADRATURE);
                let (e_in, _) =
                    single_scattering_quadrature(cos, rough, 1.0 / ior, false, QUADRATURE);
                let (e_thin, _) = single_scattering_quadrature(cos, rough, ior, true, QUADRATURE);
                [e_out, t_out, e_in, e_thin]
            })
            .collect();
        let column = |j: usize| entries.iter().map(|e| e[j]).collect::<Vec<f32>>();
        let means = |v: &[f32]| v.chunks(COLS).map(cosine_mean).collect::<Vec<f32>>();
        let (e_out, t_out, e_in, e_thin) = (column(0), column(1), column(2), column(3));
        GlassAlbedo {
            ior,
            loss_out: LossDistribution::build(&e_out),
            loss_in: LossDistribution::build(&e_in),
            loss_thin: LossDistribution::build(&e_thin),
            mean_e_out: means(&e_out),
            mean_t_out: means(&t_out),
            mean_e_in: means(&e_in),
            mean_e_thin: means(&e_thin),
            e_out,
            e_in,
            e_thin,
        }
    }

    /// The tables of `ior`, built on first use (about 0.3 s on 2 cores) and kept for
    /// the process: one per distinct ior a scene's rough glass has.
    pub fn of_ior(ior: f32) -> &'static GlassAlbedo {
        static TABLES: OnceLock<RwLock<Vec<&'static GlassAlbedo>>> = OnceLock::new();
        let tables = TABLES.get_or_init(|| RwLock::new(Vec::new()));
        let find = |v: &[&'static GlassAlbedo]| {
            v.iter().copied().find(|t| t.ior.to_bits() == ior.to_bits())
        };
        if let Some(t) = find(&tables.read().unwrap_or_else(|e| e.into_inner())) {
            return t;
        }
        let mut w = tables.write().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = find(&w) {
            return t;
        }
        // Leaked on purpose: a handful per process, read by every BSDF of the glass.
        let t: &'static GlassAlbedo = Box::leak(Box::new(GlassAlbedo::build(ior)));
        w.push(t);
        t
    }

    fn loss_distribution(&self, side: Side) -> &LossDistribution {
        match side {
            Side::Outside => &self.loss_out,
            Side::Inside => &self.loss_in,
            Side::Thin => &self.loss_thin,
        }
    }

    fn table(&self, side: Side) -> &[f32] {
        match side {
            Side::Outside => &self.e_out,
            Side::Inside => &self.e_in,
            Side::Thin => &self.e_thin,
        }
    }

    /// Single scattering's albedo from `cos` on `side` at a row position.
    #[inline]
    fn e(&self, side: Side, (r, fr): (usize, f32), cos: f32) -> f32 {
        let v = self.table(side);
        let x = col_coord(cos);
        let c = (x as usize).min(COLS - 2);
        let fx = x - c as f32;
        let at = |ri: usize| v[ri * COLS + c] * (1.0 - fx) + v[ri * COLS + c + 1] * fx;
        at(r) * (1.0 - fr) + at(r + 1) * fr
    }

    /// The lobe at `roughness` for a volume (`volume`) or a thin wall.
    pub fn lobe(&'static self, roughness: f32, volume: bool) -> GlassMs {
        let row = row_of(roughness);
        let lerp = |v: &[f32]| lerp_row(v, row);
        let n2 = self.ior * self.ior;
        let (mut a, mut c, mut k) = (0.0, 0.0, 0.0);
        let (m_out, m_in);
        if volume {
            let (e_out, e_in) = (lerp(&self.mean_e_out), lerp(&self.mean_e_in));
            (m_out, m_in) = (1.0 - e_out, 1.0 - e_in);
            let share = if e_out > 0.0 {
                (lerp(&self.mean_t_out) / e_out).clamp(0.0, 1.0)
            } else {
                0.0
            };
            if m_in > NO_LOSS {
                k = share / (n2 * m_in);
                if m_out > NO_LOSS {
                    k = k.min(1.0 / m_out);
                }
                c = (1.0 - k * m_out).max(0.0) / m_in;
            }
            if m_out > NO_LOSS {
                a = (1.0 - n2 * k * m_in).max(0.0) / m_out;
            }
        } else {
            let e = lerp(&self.mean_e_thin);
            let m = 1.0 - e;
            (m_out, m_in) = (m, m);
            if m > NO_LOSS && e > 0.0 {
                // The thin wall reflects what the outside's single scattering does.
                let reflected =
                    ((lerp(&self.mean_e_out) - lerp(&self.mean_t_out)) / e).clamp(0.0, 1.0);
                a = reflected / m;
                k = (1.0 - reflected) / m;
            }
        }
        GlassMs {
            table: self,
            row,
            volume,
            a,
            c,
            k,
            m_out,
            m_in,
        }
    }
}

/// The multiple-scattering lobe of one rough glass at one roughness (`GlassAlbedo::lobe`).
/// For a thin wall `a` and `k` are the reflected and transmitted coefficients of one
/// side (the two are alike), and `m_out`, `m_in` both its mean loss.
#[derive(Clone, Copy, Debug)]
pub struct GlassMs {
    table: &'static GlassAlbedo,
    row: (usize, f32),
    volume: bool,
    a: f32,
    c: f32,
    k: f32,
    /// The mean losses m = 1 − Ē of the outside and the inside.
    m_out: f32,
    m_in: f32,
}

/// The lobe seen from one direction (`GlassMs::from`).
#[derive(Clone, Copy, Debug)]
pub struct MsView {
    ms: GlassMs,
    /// The table of the outgoing direction's side, and of the other side.
    own: Side,
    other: Side,
    /// What single scattering misses from this direction, 1 − E(cos θo): the lobe's
    /// albedo, and the probability with which lobe G samples it.
    pub loss: f32,
    /// The coefficients of reflection and transmission from this side.
    reflect: f32,
    transmit: f32,
    /// The share of the lobe's energy that reflects.
    pub reflect_share: f32,
}

impl GlassMs {
    /// The lobe from a direction of cosine `cos_o` (> 0), outside the glass unless
    /// `inside` (a thin wall has no inside).
    #[inline]
    pub fn from(&self, cos_o: f32, inside: bool) -> MsView {
        let t = self.table;
        let n2 = t.ior * t.ior;
        let (own, other, reflect, transmit, m_own, m_other) = if !self.volume {
            (
                Side::Thin,
                Side::Thin,
                self.a,
                self.k,
                self.m_out,
                self.m_out,
            )
        } else if inside {
            (
                Side::Inside,
                Side::Outside,
                self.c,
                self.k,
                self.m_in,
                self.m_out,
            )
        } else {
            (
                Side::Outside,
                Side::Inside,
                self.a,
                n2 * self.k,
                self.m_out,
                self.m_in,
            )
        };
        let loss = (1.0 - t.e(own, self.row, cos_o)).clamp(0.0, 1.0);
        let (er, et) = (reflect * m_own, transmit * m_other);
        let reflect_share = if er + et > 0.0 { er / (er + et) } else { 1.0 };
        MsView {
            ms: *self,
            own,
            other,
            loss: if er + et > 0.0 { loss } else { 0.0 },
            reflect: reflect * loss * FRAC_1_PI,
            transmit: transmit * loss * FRAC_1_PI,
            reflect_share,
        }
    }
}

#[inline]
fn lerp_row(v: &[f32], (r, fr): (usize, f32)) -> f32 {
    v[r] * (1.0 - fr) + v[r + 1] * fr
}

impl MsView {
    /// The lobe's value for importance transport (white: the caller tints the
    /// transmission and applies refraction's 1/η² to radiance) towards a direction of
    /// cosine `cos_i` (negative: transmitted).
    #[inline]
    pub fn value(&self, cos_i: f32) -> f32 {
        let t = self.ms.table;
        if cos_i > 0.0 {
            self.reflect * (1.0 - t.e(self.own, self.ms.row, cos_i)).max(0.0)
        } else {
            self.transmit * (1.0 - t.e(self.other, self.ms.row, -cos_i)).max(0.0)
        }
    }

    /// The solid-angle density with which lobe G samples the lobe towards `cos_i`
    /// (negative: transmitted), times `loss`: the side by its energy share, the cosine
    /// from that side's loss distribution (a mixture of the two rows about the
    /// roughness), the azimuth uniform.
    #[inline]
    pub fn pdf(&self, cos_i: f32) -> f32 {
        let (share, side) = if cos_i > 0.0 {
            (self.reflect_share, self.own)
        } else {
            (1.0 - self.reflect_share, self.other)
        };
        if share <= 0.0 || self.loss <= 0.0 {
            return 0.0;
        }
        let d = self.ms.table.loss_distribution(side);
        let (r, fr) = self.ms.row;
        let mu = cos_i.abs();
        let p_mu = d.density(r, mu) * (1.0 - fr) + d.density(r + 1, mu) * fr;
        self.loss * share * p_mu * (0.5 * FRAC_1_PI)
    }

    /// A direction of the lobe in the local frame (+z the outgoing side), from
    /// `u_side` (uniform; below `reflect_share` it reflects) and `u`.
    pub fn sample(&self, u_side: f32, u: Vec2) -> Vec3A {
        let reflect = u_side < self.reflect_share;
        let (side, u_row) = if reflect {
            (self.own, u_side / self.reflect_share)
        } else {
            (
                self.other,
                (u_side - self.reflect_share) / (1.0 - self.reflect_share),
            )
        };
        let (r, fr) = self.ms.row;
        let row = if u_row < 1.0 - fr { r } else { r + 1 };
        let mu = self.ms.table.loss_distribution(side).sample(row, u.x);
        let s = (1.0 - mu * mu).max(0.0).sqrt();
        let phi = 2.0 * std::f32::consts::PI * u.y;
        let z = if reflect { mu } else { -mu };
        Vec3A::new(s * phi.cos(), s * phi.sin(), z)
    }
}
