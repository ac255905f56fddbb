//! BSDFs: the glTF 2.0 core metallic-roughness model (specification Appendix B) with
//! `KHR_materials_specular`, `_ior` and `_transmission`, its delta limits (perfect
//! mirror, smooth glass) and the Lambertian limit (specular 0).
//!
//! Lobes, each sampled with a probability estimated from the outgoing direction:
//! - D: diffuse `(1 − s·F) · baseColor / π` of the opaque dielectric part (F the larger
//!   directional Schlick term of the two directions, see `eval`);
//! - S: GGX reflection, the dielectric layer (Schlick, f0 from ior and specular colour)
//!   plus the metal (Schlick, f0 = baseColor), when α ≥ [`DELTA_ALPHA`];
//! - R: delta reflection: the same layers when α < [`DELTA_ALPHA`], plus the reflection
//!   of the transmitting part (exact Fresnel);
//! - T: delta transmission of the transmitting part (exact Fresnel, refraction when the
//!   mesh bounds a volume, straight through when thin-walled);
//! - G: when α ≥ [`DELTA_ALPHA`], the transmitting part as a rough dielectric instead of
//!   R and T: GGX reflection and transmission through the microfacets (Walter et al.
//!   2007), exact Fresnel at the microfacet, refraction tinted by baseColor. A thin
//!   wall transmits the reflection lobe mirrored to the other side, whose smooth
//!   limit is straight through. Plus the light single scattering loses between the
//!   facets, returned by a diffuse-like lobe from tabulated albedos
//!   (`glass_albedo.rs`): a white rough dielectric conserves energy.
//!
//! With `--brdf phong` (`phong.rs`), D and S are the paper's modified Phong terms
//! instead, mapped from the same parameters, and R's opaque part reflects their ks.
//!
//! Directions are world-space unit vectors pointing away from the surface; `wo` is the
//! direction towards the previous vertex of the walk, `wi` the sampled or connecting
//! one. The cosine the integrators multiply by is `|wi · ns|`.

pub mod fresnel;
pub mod glass_albedo;
pub mod layers;
pub mod microfacet;
pub mod phong;

use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;

use crate::sampling::{cosine_hemisphere, Frame};
use glass_albedo::GlassAlbedo;
use layers::{Coat, Layers, Sheen};
use microfacet::Ggx;
pub use phong::{BrdfModel, Phong};

/// Below this GGX α (roughness ≈ 0.03) the specular lobes are treated as deltas.
pub const DELTA_ALPHA: f32 = 1e-3;

/// Which quantity a walk carries: radiance (eye walks) or importance (light walks).
/// They differ for refraction (the 1/η² scaling of radiance) and shading normals (the
/// adjoint correction of docs/algorithm.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    Radiance,
    Importance,
}

/// The material parameters at a surface point, textures already applied.
#[derive(Clone, Copy, Debug)]
pub struct BsdfParams {
    pub base_color: Vec3A,
    pub metallic: f32,
    pub roughness: f32,
    pub specular: f32,
    pub specular_color: Vec3A,
    pub ior: f32,
    pub transmission: f32,
    /// True when the mesh bounds a refracting volume (`KHR_materials_volume`).
    pub volume: bool,
    /// Reflect by the paper's modified Phong model instead (`--brdf phong`).
    pub phong: bool,
    /// `KHR_materials_sheen`: colour (zero: no sheen) and roughness.
    pub sheen_color: Vec3A,
    pub sheen_roughness: f32,
    /// `KHR_materials_clearcoat`: weight (zero: no coat) and roughness.
    pub clearcoat: f32,
    pub clearcoat_roughness: f32,
}

impl BsdfParams {
    /// The glTF default material's parameters with the given base colour and no
    /// extension.
    pub fn plain(base_color: Vec3A) -> BsdfParams {
        BsdfParams {
            base_color,
            metallic: 1.0,
            roughness: 1.0,
            specular: 1.0,
            specular_color: Vec3A::ONE,
            ior: 1.5,
            transmission: 0.0,
            volume: false,
            phong: false,
            sheen_color: Vec3A::ZERO,
            sheen_roughness: 0.0,
            clearcoat: 0.0,
            clearcoat_roughness: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3A,
    /// BSDF value; for delta lobes the value whose product with `|wi·ns|/pdf` is the
    /// lobe's weight.
    pub f: Vec3A,
    /// Solid-angle pdf, or the discrete lobe probability for delta lobes. (The walks
    /// take every density of a path record, the reverse ones included, from the
    /// stored points instead: `walk::surface_pdfs`.)
    pub pdf: f32,
    pub delta: bool,
    pub transmitted: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    pub frame: Frame,
    pub ng: Vec3A,
    base: Vec3A,
    metallic: f32,
    ggx: Ggx,
    rough: bool,
    specular: f32,
    f0: Vec3A,
    ior: f32,
    transmission: f32,
    volume: bool,
    /// The transmitting part is a rough dielectric (lobe G).
    rough_glass: bool,
    /// The albedo tables of lobe G's multiple scattering (when `rough_glass`); the
    /// lobe itself is made where it is used, to keep the common BSDF small.
    glass_albedo: Option<&'static GlassAlbedo>,
    /// `--brdf phong`: lobes D and S (and R's opaque part) are the modified Phong
    /// model's diffuse and glossy terms.
    phong: Option<Phong>,
    /// Sheen and clear coat over the rest (`layers.rs`), when the material has them.
    layers: Option<Layers>,
    /// Where the shading normal tilts from the geometric one: bent normals.
    tilt: Option<Tilt>,
    /// The clear coat's own normal, when it differs from the shading normal
    /// (`set_coat_normal`; zero otherwise: the coat is in the base's frames). Its
    /// frame is built where it is needed, to keep the common BSDF small.
    coat_normal: Vec3A,
    /// Only the diffuse lobe exists (metallic 0, specular 0, no transmission, no
    /// layers): the common case gets a short path through eval, pdf and sample.
    lambertian: bool,
    /// Every lobe is a delta (`is_delta`).
    delta_only: bool,
}

/// A bent shading normal keeps at least this fraction of each direction's geometric
/// cosine (`Bsdf::bend_angle`).
pub const KAPPA: f32 = 0.2;

/// The shading normal's tilt from the geometric normal. A tilted shading normal
/// leaves directions above the real surface but below its own plane (a steep normal
/// map at grazing views: black facets if they got nothing). Instead, for each pair of
/// directions the BSDF is evaluated at the shading normal turned towards the
/// geometric one just far enough that both keep [`KAPPA`] of their geometric cosine
/// (the same turn for (wo, wi) and (wi, wo): reciprocal); nothing turns where both
/// are well above the shading plane. Each direction samples the lobes in the frame
/// turned for it alone, plus, with probability `eps`, a lobe about the geometric
/// normal that reaches the rest of the hemisphere. Delta lobes keep the shading
/// normal itself.
#[derive(Clone, Copy, Debug)]
struct Tilt {
    /// The unit vector perpendicular to ns towards g, in their plane.
    u: Vec3A,
    /// The angle between ns and g.
    angle: f32,
    /// The geometric lobe's probability.
    eps: f32,
}

impl Tilt {
    /// None when the normals agree to within 10⁻⁴ rad: the wedge between the planes
    /// is then too thin to matter, and the BSDF is zero there.
    fn new(ns: Vec3A, ng: Vec3A) -> Option<Tilt> {
        let g = if ns.dot(ng) < 0.0 { -ng } else { ng };
        let cos = ns.dot(g);
        let u = g - ns * cos;
        let sin = u.length();
        // Most hits have no tilt: atan2(sin, cos) ≤ sin / cos, so below this the
        // angle is under the threshold without computing it.
        if sin < 0.99e-4 * cos {
            return None;
        }
        let angle = sin.atan2(cos);
        (angle > 1e-4 && angle.is_finite()).then(|| Tilt {
            u: u / sin,
            angle,
            eps: angle.min(0.25),
        })
    }
}

/// Whether `wi` is on the side of `frame`'s plane (relative to `wo`'s) that it is
/// on of the geometric surface: reflections above, transmissions below.
#[inline]
fn lobe_side_agrees(frame: &Frame, ng: Vec3A, wo: Vec3A, wi: Vec3A) -> bool {
    sides_agree(wo.dot(frame.n), wi.dot(frame.n), wo.dot(ng), wi.dot(ng))
}

/// `lobe_side_agrees` from the four cosines (shading `o`, `i`; geometric `go`, `gi`).
#[inline]
fn sides_agree(o: f32, i: f32, go: f32, gi: f32) -> bool {
    let shading = o * i;
    let geometric = go * gi;
    shading * geometric > 0.0
}

/// The cosines of `wo` and `wi` with the shading normal (`o`, `i`) and the geometric
/// one (`go`, `gi`), signed.
struct Cosines {
    o: f32,
    i: f32,
    go: f32,
    gi: f32,
}

impl Cosines {
    #[inline]
    fn new(b: &Bsdf, wo: Vec3A, wi: Vec3A) -> Cosines {
        Cosines {
            o: wo.dot(b.frame.n),
            i: wi.dot(b.frame.n),
            go: wo.dot(b.ng),
            gi: wi.dot(b.ng),
        }
    }
}

/// `wo` in a frame, flipped into +z, and the way back to world space.
struct LocalView<'a> {
    frame: &'a Frame,
    o: Vec3A,
    flip: bool,
}

impl<'a> LocalView<'a> {
    #[inline]
    fn new(frame: &'a Frame, wo: Vec3A) -> Self {
        let mut o = frame.to_local(wo);
        let flip = o.z < 0.0;
        if flip {
            o.z = -o.z;
        }
        LocalView { frame, o, flip }
    }

    /// A local direction of the flipped frame in world space.
    #[inline]
    fn to_world(&self, mut v: Vec3A) -> Vec3A {
        if self.flip {
            v.z = -v.z;
        }
        self.frame.to_world(v).normalize()
    }
}

/// `wo` and `wi` in `frame`, both flipped so that `wo` is in +z.
#[inline]
fn local_pair(frame: &Frame, wo: Vec3A, wi: Vec3A) -> (Vec3A, Vec3A) {
    let mut o = frame.to_local(wo);
    let mut i = frame.to_local(wi);
    if o.z < 0.0 {
        o.z = -o.z;
        i.z = -i.z;
    }
    (o, i)
}

#[inline]
fn mean(v: Vec3A) -> f32 {
    (v.x + v.y + v.z) * (1.0 / 3.0)
}

/// A microfacet of lobe G that joins two directions (`Bsdf::glass_normal`).
struct Facet {
    h: Vec3A,
    oh: f32,
    fresnel: f32,
    /// Refraction only: |i·h| / (i·h + o·h/η)², the Jacobian dωh/dωi of the
    /// generalised half vector (Walter et al. 2007, eq. 17).
    dh_di: f32,
}

#[derive(Clone, Copy, Debug, Default)]
struct LobeProbs {
    /// The lobe weights' sum before normalising: the base's albedo estimate.
    total: f32,
    d: f32,
    s: f32,
    g: f32,
    r: f32,
    t: f32,
}

impl Bsdf {
    /// `ns` is the shading normal, `ng` the geometric one (any orientation each).
    pub fn new(p: &BsdfParams, ns: Vec3A, ng: Vec3A) -> Bsdf {
        Bsdf::of_material(p).at_normals(ns, ng)
    }

    /// What `new` makes of the material parameters alone, at placeholder normals (+z):
    /// a material whose parameters do not vary over its surface is built once, then
    /// placed at each hit (`at_normals`).
    pub fn of_material(p: &BsdfParams) -> Bsdf {
        let alpha = p.roughness * p.roughness;
        let r = (p.ior - 1.0) / (p.ior + 1.0);
        let layers = Layers::new(
            Some(Sheen {
                color: p.sheen_color,
                roughness: p.sheen_roughness,
            }),
            Some(Coat {
                weight: p.clearcoat,
                roughness: p.clearcoat_roughness,
            }),
        );
        let mut bsdf = Bsdf {
            frame: Frame::from_normal(Vec3A::Z),
            tilt: None,
            coat_normal: Vec3A::ZERO,
            ng: Vec3A::Z,
            base: p.base_color,
            metallic: p.metallic,
            ggx: Ggx {
                alpha: alpha.max(DELTA_ALPHA),
            },
            rough: alpha >= DELTA_ALPHA,
            specular: p.specular,
            f0: (r * r * p.specular_color).min(Vec3A::ONE),
            ior: p.ior,
            transmission: p.transmission,
            volume: p.volume,
            rough_glass: alpha >= DELTA_ALPHA && p.transmission > 0.0 && p.metallic < 1.0,
            glass_albedo: None,
            phong: p.phong.then(|| {
                Phong::from_gltf(
                    p.base_color,
                    p.metallic,
                    p.transmission,
                    p.specular,
                    (r * r * p.specular_color).min(Vec3A::ONE),
                    alpha.max(DELTA_ALPHA),
                )
            }),
            lambertian: p.metallic == 0.0
                && p.specular == 0.0
                && p.transmission == 0.0
                && layers.is_none(),
            layers,
            delta_only: false,
        };
        bsdf.delta_only = bsdf.all_lobes_delta();
        if bsdf.rough_glass {
            bsdf.glass_albedo = Some(GlassAlbedo::of_ior(p.ior));
        }
        bsdf
    }

    /// This BSDF's material at a point of shading normal `ns` and geometric normal `ng`
    /// (any orientation each), without a coat normal of its own: `new` there.
    #[inline]
    pub fn at_normals(mut self, ns: Vec3A, ng: Vec3A) -> Bsdf {
        self.place_at_normals(ns, ng);
        self
    }

    /// `at_normals` in place.
    #[inline]
    pub fn place_at_normals(&mut self, ns: Vec3A, ng: Vec3A) {
        self.frame = Frame::from_normal(ns);
        self.tilt = Tilt::new(ns, ng);
        self.coat_normal = Vec3A::ZERO;
        self.ng = ng;
    }

    /// The clear coat's own normal (`KHR_materials_clearcoat` gives the coat the vertex
    /// normal, or its `clearcoatNormalTexture`, not the base's normal map). Where it
    /// differs from the shading normal the coat lobe is evaluated and sampled in its
    /// own frame, its cosine converted to the shading normal's as bent normals do.
    /// Unbent: where the coat normal leaves a direction below its plane though above
    /// the surface, the coat neither reflects nor holds back light from it, and it
    /// fades to that linearly over the last [`KAPPA`] of the direction's geometric
    /// cosine (`coat_view`), so that the base shows through instead of a black facet
    /// and nothing jumps at the coat's horizon.
    pub fn set_coat_normal(&mut self, nc: Vec3A) {
        let has_coat = self.layers.is_some_and(|l| l.has_coat());
        let nc = nc.normalize_or_zero();
        if has_coat && nc.is_finite() && nc.cross(self.frame.n).length() > 1e-4 {
            self.coat_normal = if nc.dot(self.ng) < 0.0 { -nc } else { nc };
        }
    }

    /// `self` with the coat's own normal (`set_coat_normal`).
    pub fn with_coat_normal(mut self, nc: Vec3A) -> Bsdf {
        self.set_coat_normal(nc);
        self
    }

    /// The coat's own frame, if it has one.
    #[inline]
    fn coat_frame(&self) -> Option<Frame> {
        (self.coat_normal != Vec3A::ZERO).then(|| Frame::from_normal(self.coat_normal))
    }

    /// For a direction `w`: its cosine at the coat's own normal on `w`'s side of the
    /// surface (negative below the coat's plane), and the coat's fade there,
    /// clamp(cos / (κ·|w·ng|), 0, 1), 1 wherever the coat normal keeps `w` as high as
    /// κ times its geometric cosine.
    #[inline]
    fn coat_view(&self, w: Vec3A) -> (f32, f32) {
        let g = w.dot(self.ng);
        let n = self.coat_normal;
        let cos = if g < 0.0 { -w.dot(n) } else { w.dot(n) };
        let fade = if g == 0.0 {
            0.0
        } else {
            (cos / (KAPPA * g.abs())).clamp(0.0, 1.0)
        };
        (cos, fade)
    }

    /// The coat's weighted albedo seen from `w` (what it reflects at most from there,
    /// and so what it holds back from the layers below); `cos` is `w`'s cosine in the
    /// frame the coat shares with the base, when it does.
    #[inline]
    fn coat_albedo_at(&self, l: &Layers, w: Vec3A, cos: f32) -> f32 {
        if self.coat_normal == Vec3A::ZERO {
            return l.coat_albedo(cos);
        }
        let (c, fade) = self.coat_view(w);
        if fade > 0.0 {
            fade * l.coat_albedo(c)
        } else {
            0.0
        }
    }

    /// The layers' lobe probabilities for outgoing `wo` at cosine `co` in the frame
    /// it samples in, the base's lobe-weight sum `total`.
    #[inline]
    fn layer_weights(&self, l: &Layers, wo: Vec3A, co: f32, total: f32) -> layers::LayerWeights {
        l.weights(co, self.coat_albedo_at(l, wo, co), total)
    }

    /// `wo` and `wi` in the coat's own frame (flipped so that `o.z > 0`) with their
    /// fades, when the coat can join them: both on one side of the surface and above
    /// the coat's plane there.
    #[inline]
    fn coat_pair(&self, fc: &Frame, wo: Vec3A, wi: Vec3A) -> Option<(Vec3A, Vec3A, f32, f32)> {
        if wo.dot(self.ng) * wi.dot(self.ng) <= 0.0 {
            return None;
        }
        let ((co, fo), (ci, fi)) = (self.coat_view(wo), self.coat_view(wi));
        if co <= 0.0 || ci <= 0.0 {
            return None;
        }
        let (o, i) = local_pair(fc, wo, wi);
        Some((o, i, fo, fi))
    }

    /// The coat lobe's value in its own frame, converted to the integrators' shading
    /// cosine |wi·ns| (and for importance, the adjoint at the coat normal).
    #[inline(never)]
    fn own_coat_value(
        &self,
        l: &Layers,
        fc: &Frame,
        wo: Vec3A,
        wi: Vec3A,
        mode: TransportMode,
    ) -> Vec3A {
        let Some((o, i, fade_o, fade_i)) = self.coat_pair(fc, wo, wi) else {
            return Vec3A::ZERO;
        };
        let cos_ns = wi.dot(self.frame.n).abs();
        if cos_ns < 1e-7 {
            return Vec3A::ZERO;
        }
        let factor = self.cosine_at(fc.n, wo, wi, cos_ns, mode);
        Vec3A::splat(l.coat_lobe(o, i) * fade_o * fade_i * factor)
    }

    /// The rough coat's pdf within its lobe when it samples in its own frame.
    #[inline(never)]
    fn own_coat_pdf(&self, l: &Layers, fc: &Frame, wo: Vec3A, wi: Vec3A) -> f32 {
        self.coat_pair(fc, wo, wi)
            .map_or(0.0, |(o, i, _, _)| l.coat_pdf(o, i))
    }

    /// The layered value from the base's value `f` at local `o`, `i`: the layers in
    /// the same frame, or the sheen here and the coat's hold-back from its own frame
    /// (its own lobe is added by `own_coat_value`).
    #[inline]
    fn layered(&self, l: &Layers, o: Vec3A, i: Vec3A, f: Vec3A, wo: Vec3A, wi: Vec3A) -> Vec3A {
        if self.coat_normal == Vec3A::ZERO {
            return l.combine(o, i, f);
        }
        let eco = self.coat_albedo_at(l, wo, o.z);
        let eci = self.coat_albedo_at(l, wi, i.z.abs());
        l.under(o, i, f, eco, eci)
    }

    /// What the layers pass on to a delta lobe of the base from `wo` to `wi` (at the
    /// shading normal, which delta lobes use).
    #[inline]
    fn delta_pass(&self, l: &Layers, wo: Vec3A, wi: Vec3A) -> f32 {
        let (co, ci) = (wo.dot(self.frame.n).abs(), wi.dot(self.frame.n).abs());
        l.pass(
            co,
            ci,
            self.coat_albedo_at(l, wo, co),
            self.coat_albedo_at(l, wi, ci),
        )
    }

    /// The paper's specularity W ∈ [0, 1] (docs/algorithm.md §3) at this point. It depends
    /// on the material only, not on directions, so every strategy that builds a path
    /// sees the same value: the lobe probabilities at normal incidence, delta lobes
    /// counting 1, the GGX lobe (1 − α)⁴ (rising to 1 as it narrows), the diffuse lobe 0.
    pub fn specularity(&self) -> f32 {
        let p = self.probs(1.0, self.ior);
        let glossy = |alpha: f32| (1.0 - alpha).clamp(0.0, 1.0).powi(4);
        let base = (p.r + p.t + (p.s + p.g) * glossy(self.ggx.alpha)).clamp(0.0, 1.0);
        let Some(l) = &self.layers else {
            return base;
        };
        let w = l.weights(1.0, l.coat_albedo(1.0), p.total);
        let coat = if l.coat_is_delta() {
            1.0
        } else {
            glossy(l.coat_alpha())
        };
        (w.coat * coat + w.base * base).clamp(0.0, 1.0)
    }

    /// Whether light can pass to the other side (any transmission).
    pub fn transmits(&self) -> bool {
        self.transmission > 0.0
    }

    /// True when every lobe is a delta: no connection can end here.
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.delta_only
    }

    /// `is_delta`, from the parameters (once per hit, not per join).
    fn all_lobes_delta(&self) -> bool {
        if let Some(l) = &self.layers {
            if l.has_sheen() || l.has_rough_coat() {
                return false;
            }
        }
        let opaque = (1.0 - self.metallic) * (1.0 - self.transmission);
        let diffuse = opaque > 0.0 && self.base.max_element() > 0.0;
        let glossy =
            self.rough && (self.metallic > 0.0 || opaque * self.specular > 0.0 || self.rough_glass);
        !(diffuse || glossy)
    }

    /// The ratio of refractive indices across the surface, n_t / n_i, for light
    /// leaving along `wo`'s side.
    fn eta_for(&self, wo: Vec3A) -> f32 {
        if !self.volume || wo.dot(self.ng) >= 0.0 {
            self.ior
        } else {
            1.0 / self.ior
        }
    }

    fn probs(&self, cos_o: f32, eta: f32) -> LobeProbs {
        if self.lambertian {
            let d = if self.base.max_element() > 0.0 {
                1.0
            } else {
                0.0
            };
            return LobeProbs {
                total: mean(self.base),
                d,
                ..Default::default()
            };
        }
        let m = self.metallic;
        let t = self.transmission;
        let fs = fresnel::schlick(self.f0, cos_o);
        let opaque = (1.0 - m) * (1.0 - t);
        let (diffuse, spec) = match &self.phong {
            Some(ph) => (mean(ph.kd), mean(ph.ks)),
            None => {
                let dielectric = opaque * self.specular * mean(fs);
                (
                    opaque * (1.0 - self.specular * fs.max_element()) * mean(self.base),
                    // Adding m·F_m = +0 for non-metals changes nothing: skipped.
                    if m == 0.0 {
                        dielectric
                    } else {
                        dielectric + m * mean(fresnel::schlick(self.base, cos_o))
                    },
                )
            }
        };
        let fe = if t > 0.0 {
            fresnel::dielectric(cos_o, eta)
        } else {
            0.0
        };
        let glass_r = (1.0 - m) * t * fe;
        let glass_t = (1.0 - m) * t * (1.0 - fe) * mean(self.base);
        let mut p = LobeProbs {
            total: 0.0,
            d: diffuse,
            s: if self.rough { spec } else { 0.0 },
            g: 0.0,
            r: if self.rough { 0.0 } else { spec },
            t: 0.0,
        };
        if self.rough_glass {
            p.g = glass_r + glass_t;
        } else {
            p.r += glass_r;
            p.t = glass_t;
        }
        let sum = p.d + p.s + p.g + p.r + p.t;
        p.total = sum;
        if sum > 0.0 && sum.is_finite() {
            let inv = 1.0 / sum;
            p.d *= inv;
            p.s *= inv;
            p.g *= inv;
            p.r *= inv;
            p.t *= inv;
        } else {
            p = LobeProbs::default();
        }
        p
    }

    /// Local directions oriented so that `wo` is in +z.
    #[inline]
    fn oriented(&self, wo: Vec3A, wi: Vec3A) -> (Vec3A, Vec3A) {
        local_pair(&self.frame, wo, wi)
    }

    /// The angle by which the shading normal turns towards the geometric one for `w`
    /// to keep at least [`KAPPA`] of its geometric cosine: n(θ) = cos θ·ns + sin θ·u,
    /// and σ·(w·n(θ)) = a cos θ + b sin θ = R cos(θ − δ) ≥ κ·|w·g| at the smallest θ.
    /// The geometric normal itself (θ = tilt) always satisfies it.
    #[inline]
    fn bend_angle(&self, t: &Tilt, w: Vec3A) -> f32 {
        // At the geometric normal on the shading normal's side (not stored with the
        // tilt: the BSDF is copied with every path vertex).
        let wg = w.dot(self.ng);
        let wg = if self.frame.n.dot(self.ng) < 0.0 {
            -wg
        } else {
            wg
        };
        let (sigma, c) = if wg < 0.0 { (-1.0, -wg) } else { (1.0, wg) };
        let a = sigma * w.dot(self.frame.n);
        let need = KAPPA * c;
        if a >= need {
            return 0.0;
        }
        let b = sigma * w.dot(t.u);
        let r = (a * a + b * b).sqrt();
        if r == 0.0 {
            return t.angle;
        }
        let theta = b.atan2(a) - (need / r).min(1.0).acos();
        theta.clamp(0.0, t.angle)
    }

    /// The shading frame turned by `theta` towards the geometric normal.
    #[inline]
    fn frame_at(&self, t: &Tilt, theta: f32) -> Frame {
        if theta == 0.0 {
            self.frame
        } else {
            let (s, c) = theta.sin_cos();
            Frame::from_normal((c * self.frame.n + s * t.u).normalize())
        }
    }

    /// Geometric and shading hemispheres must agree, or the BSDF is zero: a shading
    /// normal never moves a direction to the other side of the real surface. Both
    /// directions on one side is a reflection; on opposite sides, a transmission
    /// through the rough dielectric (the only non-delta lobe that transmits).
    #[inline]
    fn consistent(&self, wo: Vec3A, wi: Vec3A, o: Vec3A, i: Vec3A) -> bool {
        let side = wo.dot(self.ng) * wi.dot(self.ng);
        o.z > 0.0 && ((side > 0.0 && i.z > 0.0) || (self.rough_glass && side < 0.0 && i.z < 0.0))
    }

    /// Veach's adjoint correction for shading normals, applied to importance transport.
    #[inline]
    fn adjoint_factor(&self, wo: Vec3A, wi: Vec3A, mode: TransportMode) -> f32 {
        self.adjoint_about(self.frame.n, wo, wi, mode)
    }

    /// The adjoint correction for a lobe about normal `n`.
    #[inline]
    fn adjoint_about(&self, n: Vec3A, wo: Vec3A, wi: Vec3A, mode: TransportMode) -> f32 {
        if mode == TransportMode::Radiance {
            return 1.0;
        }
        let num = wo.dot(n).abs() * wi.dot(self.ng).abs();
        let den = wo.dot(self.ng).abs() * wi.dot(n).abs();
        if den == 0.0 {
            0.0
        } else {
            num / den
        }
    }

    /// Value of the non-delta lobes.
    pub fn eval(&self, wo: Vec3A, wi: Vec3A, mode: TransportMode) -> Vec3A {
        self.eval_pdfs(wo, wi, mode).0
    }

    /// Solid-angle pdf with which `sample` produces `wi` from `wo` (non-delta lobes).
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        if let Some(t) = &self.tilt {
            return self.pdf_in(t, &self.frame_at(t, self.bend_angle(t, wo)), wo, wi);
        }
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return 0.0;
        }
        self.pdf_local(o, i, self.eta_for(wo), wo, wi, true)
    }

    /// `pdf(wo, wi)` and `pdf(wi, wo)` in one pass.
    pub fn pdf_pair(&self, wo: Vec3A, wi: Vec3A) -> (f32, f32) {
        if self.tilt.is_some() {
            return (self.pdf(wo, wi), self.pdf(wi, wo));
        }
        if self.lambertian {
            let (_, fwd, rev) =
                self.lambertian_eval_pdfs(&Cosines::new(self, wo, wi), TransportMode::Radiance);
            return (fwd, rev);
        }
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return (0.0, 0.0);
        }
        (
            self.pdf_local(o, i, self.eta_for(wo), wo, wi, true),
            self.pdf_local(i, o, self.eta_for(wi), wi, wo, true),
        )
    }

    /// The pdf of sampling local direction `i` from `o` (world `wo`, `wi`); either
    /// may be below the frame's plane (both are flipped so that `o` is above).
    /// `in_frame`: whether the lobes sampled in this frame can reach `i` at all; a coat
    /// in its own frame may still.
    fn pdf_local(
        &self,
        mut o: Vec3A,
        mut i: Vec3A,
        eta: f32,
        wo: Vec3A,
        wi: Vec3A,
        in_frame: bool,
    ) -> f32 {
        let own_coat = self.coat_normal != Vec3A::ZERO;
        if !in_frame && !own_coat {
            return 0.0;
        }
        if o.z < 0.0 {
            o.z = -o.z;
            i.z = -i.z;
        }
        let p = self.probs(o.z, eta);
        let Some(l) = &self.layers else {
            return self.base_pdf(o, i, eta, &p);
        };
        let w = self.layer_weights(l, wo, o.z, p.total);
        let coat = match &self.coat_frame() {
            None => l.coat_pdf(o, i),
            Some(fc) => self.own_coat_pdf(l, fc, wo, wi),
        };
        let mut pdf = w.coat * coat;
        if in_frame {
            pdf += w.base * self.base_pdf(o, i, eta, &p) + w.sheen * l.sheen_pdf(i);
        }
        pdf
    }

    /// The base's pdf (o.z > 0), its lobe probabilities `p` at `o`.
    fn base_pdf(&self, o: Vec3A, i: Vec3A, eta: f32, p: &LobeProbs) -> f32 {
        let mut pdf = 0.0;
        if i.z > 0.0 {
            pdf += p.d * i.z * FRAC_1_PI;
            if p.s > 0.0 {
                pdf += p.s
                    * match &self.phong {
                        Some(ph) => ph.pdf(o, i),
                        None => self.ggx.pdf_reflect(o, i),
                    };
            }
        }
        if p.g > 0.0 {
            pdf += p.g * self.glass_pdf(o, i, eta);
        }
        pdf
    }

    /// The microfacet normal that takes `o` to `i` through the rough dielectric
    /// (o.z > 0), with cos θ at it for both and the Fresnel reflectance there; None
    /// where no facet facing `o` does. In f64: at a facet that one direction grazes,
    /// the other lies near the critical angle, where 1 − F is ill-conditioned, and both
    /// orders of the same pair must give the same value.
    #[inline]
    fn glass_normal(&self, o: Vec3A, i: Vec3A, eta: f32) -> Option<Facet> {
        let refracts = i.z < 0.0 && self.volume;
        // Renormalised: an f32 unit vector's length is off by ~10⁻⁷, which moves a
        // cosine near the critical angle as much as a 10⁻² error in the angle would.
        let (o, i) = (o.as_dvec3().normalize(), i.as_dvec3().normalize());
        let eta64 = eta as f64;
        // A thin wall's transmission is its reflection mirrored below.
        let up = glam::DVec3::new(i.x, i.y, i.z.abs());
        // Refraction's generalised half vector (Walter et al. 2007, eq. 16).
        let h = if refracts { o + eta64 * i } else { o + up };
        let mut h = h.normalize_or_zero();
        if h.z < 0.0 {
            h = -h;
        }
        let oh = o.dot(h);
        // Reflection needs both directions in front of the facet, refraction needs
        // `i` behind it.
        let ok = h != glam::DVec3::ZERO
            && oh > 0.0
            && if refracts {
                i.dot(h) < 0.0
            } else {
                up.dot(h) > 0.0
            };
        ok.then(|| {
            let ih = i.dot(h);
            // In f64 too: the denominator cancels where the two terms meet.
            let denom = ih + oh / eta64;
            Facet {
                h: h.as_vec3a(),
                oh: oh as f32,
                fresnel: fresnel::dielectric_f64(oh, eta64) as f32,
                dh_di: if refracts {
                    (ih.abs() / (denom * denom)) as f32
                } else {
                    0.0
                },
            }
        })
    }

    /// Lobe G's multiple scattering seen from `o` (o.z > 0; `eta` tells the side).
    #[inline]
    fn glass_ms_from(&self, o: Vec3A, eta: f32) -> Option<glass_albedo::MsView> {
        let inside = self.volume && eta != self.ior;
        self.glass_albedo
            .map(|t| t.lobe(self.ggx.alpha.sqrt(), self.volume).from(o.z, inside))
    }

    /// Lobe G's pdf (within the lobe) of `i` from `o` (o.z > 0): with the probability
    /// of the loss the multiple-scattering lobe, otherwise a visible normal, then
    /// reflection with probability F at it, refraction otherwise.
    fn glass_pdf(&self, o: Vec3A, i: Vec3A, eta: f32) -> f32 {
        let ms = self.glass_ms_from(o, eta);
        let (loss, ms_pdf) = ms.map_or((0.0, 0.0), |v| (v.loss, v.pdf(i.z)));
        let Some(m) = self.glass_normal(o, i, eta) else {
            return ms_pdf;
        };
        let (h, oh, f) = (m.h, m.oh, m.fresnel);
        let visible = self.ggx.g1(o) * self.ggx.d(h) * oh / o.z;
        let single = if i.z > 0.0 {
            visible / (4.0 * oh) * f
        } else if self.volume {
            visible * m.dh_di * (1.0 - f)
        } else {
            visible / (4.0 * oh) * (1.0 - f)
        };
        (1.0 - loss) * single + ms_pdf
    }

    /// Lobe G's value (o.z > 0), the adjoint factor excluded.
    fn glass_eval(&self, o: Vec3A, i: Vec3A, eta: f32, mode: TransportMode) -> Vec3A {
        let weight = (1.0 - self.metallic) * self.transmission;
        let ms = self
            .glass_ms_from(o, eta)
            .map_or(0.0, |v| weight * v.value(i.z));
        let Some(m) = self.glass_normal(o, i, eta) else {
            return if ms == 0.0 {
                Vec3A::ZERO
            } else if i.z > 0.0 {
                Vec3A::splat(ms)
            } else if self.volume && mode == TransportMode::Radiance {
                self.base * (ms / (eta * eta))
            } else {
                self.base * ms
            };
        };
        let (h, f) = (m.h, m.fresnel);
        let dg = self.ggx.d(h) * self.ggx.g2(o, i);
        let cos = o.z * i.z.abs();
        if i.z > 0.0 {
            return Vec3A::splat(weight * f * dg / (4.0 * cos) + ms);
        }
        if !self.volume {
            return self.base * (weight * (1.0 - f) * dg / (4.0 * cos) + ms);
        }
        let mut t = weight * (1.0 - f) * dg * m.oh * m.dh_di / cos + ms;
        if mode == TransportMode::Radiance {
            // Radiance is compressed into the smaller solid angle of the denser side.
            t /= eta * eta;
        }
        self.base * t
    }

    /// The value and both pdfs (`wo`→`wi` and `wi`→`wo`) in one pass.
    pub fn eval_pdfs(&self, wo: Vec3A, wi: Vec3A, mode: TransportMode) -> (Vec3A, f32, f32) {
        self.eval_with(wo, wi, mode, true)
    }

    /// `eval_pdfs`, the reverse density (`wi`→`wo`) only if `reverse` (else zero):
    /// sampling needs the value and the forward density alone.
    #[inline]
    fn eval_with(
        &self,
        wo: Vec3A,
        wi: Vec3A,
        mode: TransportMode,
        reverse: bool,
    ) -> (Vec3A, f32, f32) {
        match &self.tilt {
            None => self.eval_pdfs_untilted(wo, wi, mode, reverse),
            Some(t) => self.eval_pdfs_tilted(t, wo, wi, mode, reverse),
        }
    }

    /// With bent normals (`Tilt`): the value at the normal bent for both directions,
    /// each pdf in the frame bent for its own outgoing direction.
    fn eval_pdfs_tilted(
        &self,
        t: &Tilt,
        wo: Vec3A,
        wi: Vec3A,
        mode: TransportMode,
        reverse: bool,
    ) -> (Vec3A, f32, f32) {
        if !self.sides_allowed(wo, wi) {
            return (Vec3A::ZERO, 0.0, 0.0);
        }
        let cos_ns = wi.dot(self.frame.n).abs();
        let (to, ti) = (self.bend_angle(t, wo), self.bend_angle(t, wi));
        let (fo, fi) = (self.frame_at(t, to), self.frame_at(t, ti));
        let fs = if to >= ti { &fo } else { &fi };
        let (o, i) = local_pair(fs, wo, wi);
        let pdf = self.pdf_in(t, &fo, wo, wi);
        let pdf_rev = if reverse {
            self.pdf_in(t, &fi, wi, wo)
        } else {
            0.0
        };
        let side = wo.dot(self.ng) * wi.dot(self.ng);
        if o.z <= 0.0 || i.z * side <= 0.0 || cos_ns < 1e-7 {
            return (Vec3A::ZERO, pdf, pdf_rev);
        }
        let mut f = if self.lambertian {
            self.base * FRAC_1_PI
        } else {
            self.base_eval(o, i, self.eta_for(wo), mode)
        };
        if let Some(l) = &self.layers {
            f = self.layered(l, o, i, f, wo, wi);
        }
        let factor = self.cosine_at(fs.n, wo, wi, cos_ns, mode);
        (f * factor + self.own_coat(wo, wi, mode), pdf, pdf_rev)
    }

    /// The integrators multiply by |wi·ns| (`cos_ns`); a lobe about another normal
    /// `n` (a bent one, the coat's) needs its own cosine instead, and for importance
    /// the adjoint of it (Veach's correction at `n`): the factor that converts.
    #[inline]
    fn cosine_at(&self, n: Vec3A, wo: Vec3A, wi: Vec3A, cos_ns: f32, mode: TransportMode) -> f32 {
        match mode {
            TransportMode::Radiance => wi.dot(n).abs() / cos_ns,
            TransportMode::Importance => {
                let den = wo.dot(self.ng).abs() * cos_ns;
                if den == 0.0 {
                    0.0
                } else {
                    wo.dot(n).abs() * wi.dot(self.ng).abs() / den
                }
            }
        }
    }

    /// The coat's own lobe when it has its own frame (zero otherwise: then
    /// `Layers::combine` has it).
    #[inline]
    fn own_coat(&self, wo: Vec3A, wi: Vec3A, mode: TransportMode) -> Vec3A {
        if self.coat_normal == Vec3A::ZERO {
            return Vec3A::ZERO;
        }
        match (&self.layers, self.coat_frame()) {
            (Some(l), Some(fc)) => self.own_coat_value(l, &fc, wo, wi, mode),
            _ => Vec3A::ZERO,
        }
    }

    /// Reflection stays on its side of the geometric surface; only rough glass
    /// transmits through it (delta lobes are not evaluated).
    #[inline]
    fn sides_allowed(&self, wo: Vec3A, wi: Vec3A) -> bool {
        let side = wo.dot(self.ng) * wi.dot(self.ng);
        side > 0.0 || (self.rough_glass && side < 0.0)
    }

    /// The density of sampling `wi` from `wo` with bent normals: the lobes in `fo`
    /// (the frame bent for `wo`), and the geometric lobe.
    fn pdf_in(&self, t: &Tilt, fo: &Frame, wo: Vec3A, wi: Vec3A) -> f32 {
        if !self.sides_allowed(wo, wi) {
            return 0.0;
        }
        let (o, i) = local_pair(fo, wo, wi);
        // The lobes' directions count only on the geometric side their lobe sends
        // them to (`sample_in` drops the others).
        let side = wo.dot(self.ng) * wi.dot(self.ng);
        let lobes = self.pdf_local(
            o,
            i,
            self.eta_for(wo),
            wo,
            wi,
            o.z > 0.0 && i.z * side > 0.0,
        );
        let geometric = if self.rough_glass {
            0.25 * FRAC_1_PI
        } else {
            wi.dot(self.ng).abs() * FRAC_1_PI
        };
        (1.0 - t.eps) * lobes + t.eps * geometric
    }

    fn eval_pdfs_untilted(
        &self,
        wo: Vec3A,
        wi: Vec3A,
        mode: TransportMode,
        reverse: bool,
    ) -> (Vec3A, f32, f32) {
        if self.lambertian {
            return self.lambertian_eval_pdfs(&Cosines::new(self, wo, wi), mode);
        }
        let (o, i) = self.oriented(wo, wi);
        if !self.consistent(wo, wi, o, i) {
            return (Vec3A::ZERO, 0.0, 0.0);
        }
        let eta = self.eta_for(wo);
        let mut f = self.base_eval(o, i, eta, mode);
        if let Some(l) = &self.layers {
            f = self.layered(l, o, i, f, wo, wi);
        }
        (
            f * self.adjoint_factor(wo, wi, mode) + self.own_coat(wo, wi, mode),
            self.pdf_local(o, i, eta, wo, wi, true),
            if reverse {
                self.pdf_local(i, o, self.eta_for(wi), wi, wo, true)
            } else {
                0.0
            },
        )
    }

    /// `eval_pdfs` of the diffuse-only BSDF without a tilt, the commonest case, from
    /// its four cosines alone: the same operations on the same numbers as the general
    /// path (`oriented`, `consistent`, `adjoint_factor`), without the frame transforms
    /// whose other components it never reads.
    #[inline]
    fn lambertian_eval_pdfs(&self, c: &Cosines, mode: TransportMode) -> (Vec3A, f32, f32) {
        // `oriented`: wo in +z.
        let (o, i) = if c.o < 0.0 { (-c.o, -c.i) } else { (c.o, c.i) };
        // `consistent` (a diffuse-only BSDF has no rough glass).
        if !(o > 0.0 && c.go * c.gi > 0.0 && i > 0.0) {
            return (Vec3A::ZERO, 0.0, 0.0);
        }
        // `adjoint_factor`: |wo·n| = o and |wi·n| = i here.
        let adjoint = if mode == TransportMode::Radiance {
            1.0
        } else {
            let den = c.go.abs() * i;
            if den == 0.0 {
                0.0
            } else {
                o * c.gi.abs() / den
            }
        };
        let f = self.base * (FRAC_1_PI * adjoint);
        let on = if self.base.max_element() > 0.0 {
            FRAC_1_PI
        } else {
            0.0
        };
        (f, i * on, o * on)
    }

    /// The base's non-delta value (o.z > 0), the adjoint factor excluded.
    fn base_eval(&self, o: Vec3A, i: Vec3A, eta: f32, mode: TransportMode) -> Vec3A {
        if i.z < 0.0 {
            // Transmission: lobe G only.
            return self.glass_eval(o, i, eta, mode);
        }
        if let Some(ph) = &self.phong {
            let mut f = ph.kd * FRAC_1_PI;
            if self.rough {
                f += ph.glossy(o, i);
            }
            if self.rough_glass {
                f += self.glass_eval(o, i, eta, mode);
            }
            return f;
        }
        let m = self.metallic;
        let opaque = (1.0 - m) * (1.0 - self.transmission);
        let h = (o + i).normalize();
        let oh = o.dot(h);
        let fs = fresnel::schlick(self.f0, oh);
        // The specification weighs the diffuse base by 1 − s·F(v·h), which lets a white
        // base reflect slightly more than it receives. Using the larger of the two
        // directional Fresnel terms keeps the BSDF reciprocal and its albedo ≤ 1.
        let f_dir = fresnel::schlick(self.f0, o.z)
            .max_element()
            .max(fresnel::schlick(self.f0, i.z).max_element());
        let mut f = opaque * (1.0 - self.specular * f_dir) * self.base * FRAC_1_PI;
        if self.rough {
            let dg = self.ggx.d(h) * self.ggx.g2(o, i) / (4.0 * o.z * i.z);
            let dielectric = opaque * self.specular * fs;
            f += dg
                * if m == 0.0 {
                    dielectric
                } else {
                    dielectric + m * fresnel::schlick(self.base, oh)
                };
        }
        if self.rough_glass {
            f += self.glass_eval(o, i, eta, mode);
        }
        f
    }

    pub fn sample(
        &self,
        wo: Vec3A,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let Some(t) = &self.tilt else {
            if self.lambertian {
                return self.lambertian_sample(wo, u_lobe, u, mode);
            }
            return self.sample_in(&self.frame, 1.0, wo, u_lobe, u, mode);
        };
        if u_lobe < t.eps {
            // The geometric lobe: it reaches the directions between the bent sampling
            // frame's plane and the surface's, where the value is not zero.
            let wi = if self.rough_glass {
                crate::sampling::uniform_sphere(u)
            } else {
                let g = if wo.dot(self.ng) < 0.0 {
                    -self.ng
                } else {
                    self.ng
                };
                Frame::from_normal(g)
                    .to_world(cosine_hemisphere(u))
                    .normalize()
            };
            // Kept where the value is zero (rough glass has no facet for some
            // pairs): the lobe's pdf counts every direction.
            let (f, pdf, _) = self.eval_with(wo, wi, mode, false);
            return (pdf > 0.0).then_some(BsdfSample {
                wi,
                f,
                pdf,
                delta: false,
                transmitted: wo.dot(self.ng) * wi.dot(self.ng) < 0.0,
            });
        }
        let u_lobe = ((u_lobe - t.eps) / (1.0 - t.eps)).clamp(0.0, 1.0 - f32::EPSILON);
        let frame = self.frame_at(t, self.bend_angle(t, wo));
        self.sample_in(&frame, 1.0 - t.eps, wo, u_lobe, u, mode)
    }

    /// `sample` of the diffuse-only BSDF without a tilt, the commonest case: what
    /// `base_sample_in` does there (the one lobe, chosen with probability 1 unless the
    /// base is black; a cosine-weighted direction about the shading normal on `wo`'s
    /// side), with the same operations on the same numbers, without the local
    /// components of `wo` and the lobe probabilities it never reads.
    #[inline]
    fn lambertian_sample(
        &self,
        wo: Vec3A,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let o = wo.dot(self.frame.n);
        // `LocalView`: o.z == 0 has no side; the lobe's probability is 0 or 1.
        let d = if self.base.max_element() > 0.0 {
            1.0
        } else {
            0.0
        };
        if o == 0.0 || u_lobe >= d {
            return None;
        }
        let mut i = cosine_hemisphere(u);
        if i.z <= 0.0 {
            return None;
        }
        if o < 0.0 {
            i.z = -i.z;
        }
        let wi = self.frame.to_world(i).normalize();
        self.non_delta(&self.frame, wo, wi, mode, false)
    }

    /// A direction `wi` of a non-delta lobe sampled in `frame`, with the value and
    /// densities of all non-delta lobes there (one-sample MIS over the lobes); none
    /// where the lobe's side of the frame is not that side of the surface, or where
    /// the value is zero.
    fn non_delta(
        &self,
        frame: &Frame,
        wo: Vec3A,
        wi: Vec3A,
        mode: TransportMode,
        transmitted: bool,
    ) -> Option<BsdfSample> {
        let (f, pdf, _) = if self.lambertian && self.tilt.is_none() {
            // Sampled in the shading frame itself: `lobe_side_agrees` and the value
            // from the same four cosines.
            let c = Cosines::new(self, wo, wi);
            if !sides_agree(c.o, c.i, c.go, c.gi) {
                return None;
            }
            self.lambertian_eval_pdfs(&c, mode)
        } else {
            if !lobe_side_agrees(frame, self.ng, wo, wi) {
                return None;
            }
            self.eval_with(wo, wi, mode, false)
        };
        (pdf > 0.0 && f != Vec3A::ZERO).then_some(BsdfSample {
            wi,
            f,
            pdf,
            delta: false,
            transmitted,
        })
    }

    /// Sampling in `frame` (the shading frame bent for `wo`), the lobes' densities
    /// scaled by `keep` (what the geometric lobe leaves).
    #[allow(clippy::too_many_arguments)]
    fn sample_in(
        &self,
        frame: &Frame,
        keep: f32,
        wo: Vec3A,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let Some(l) = &self.layers else {
            return self.base_sample_in(frame, keep, wo, u_lobe, u, mode);
        };
        let view = LocalView::new(frame, wo);
        let o = view.o;
        if o.z == 0.0 {
            return None;
        }
        let w = self.layer_weights(l, wo, o.z, self.probs(o.z, self.eta_for(wo)).total);
        let unorient = |v: Vec3A| view.to_world(v);
        let non_delta =
            |wi: Vec3A, transmitted: bool| self.non_delta(frame, wo, wi, mode, transmitted);
        if u_lobe < w.coat {
            if l.coat_is_delta() {
                // A mirror about the coat's normal itself, never a bent one.
                let own = self.coat_frame();
                let n = own.as_ref().unwrap_or(&self.frame).n;
                let wi = (2.0 * wo.dot(n) * n - wo).normalize();
                let cos_i = wi.dot(self.frame.n).abs();
                let weight = match &own {
                    None if wo.dot(self.ng) * wi.dot(self.ng) > 0.0 => l.coat_albedo(cos_i),
                    None => return None,
                    Some(fc) => {
                        let (_, _, fade_o, fade_i) = self.coat_pair(fc, wo, wi)?;
                        fade_o * fade_i * l.coat_albedo(wo.dot(n).abs())
                    }
                };
                return Some(BsdfSample {
                    wi,
                    f: Vec3A::splat(weight * self.adjoint_about(n, wo, wi, mode)) / cos_i,
                    pdf: keep * w.coat,
                    delta: true,
                    transmitted: false,
                });
            }
            let own = self.coat_frame();
            // Below the coat's own plane the coat has no lobe (and no weight: w.coat
            // is then zero).
            if own.is_some() && self.coat_view(wo).0 <= 0.0 {
                return None;
            }
            let coat_frame = own.as_ref().unwrap_or(frame);
            let coat_view = LocalView::new(coat_frame, wo);
            let i = l.sample_coat(coat_view.o, u);
            return if i.z > 0.0 {
                self.non_delta(coat_frame, wo, coat_view.to_world(i), mode, false)
            } else {
                None
            };
        }
        if u_lobe < w.coat + w.sheen {
            return non_delta(unorient(cosine_hemisphere(u)), false);
        }
        if w.base <= 0.0 {
            return None;
        }
        let u_base = ((u_lobe - w.coat - w.sheen) / w.base).clamp(0.0, 1.0 - f32::EPSILON);
        let s = self.base_sample_in(frame, keep, wo, u_base, u, mode)?;
        if !s.delta {
            // Already valued and weighed by `eval_pdfs`, layers included.
            return Some(s);
        }
        // A delta lobe of the base, through the layers (which pass on by the cosines
        // at the shading normal the delta lobes use).
        let pass = self.delta_pass(l, wo, s.wi);
        Some(BsdfSample {
            f: s.f * pass,
            pdf: s.pdf * w.base,
            ..s
        })
    }

    /// Sampling of the base alone (no layers), as `sample_in`.
    #[allow(clippy::too_many_arguments)]
    fn base_sample_in(
        &self,
        frame: &Frame,
        keep: f32,
        wo: Vec3A,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let view = LocalView::new(frame, wo);
        let o = view.o;
        if o.z == 0.0 {
            return None;
        }
        let eta = self.eta_for(wo);
        let p = self.probs(o.z, eta);
        // A sampled direction of a non-delta lobe (local `i`).
        let non_delta = |i: Vec3A| self.non_delta(frame, wo, view.to_world(i), mode, i.z < 0.0);
        if u_lobe < p.d + p.s {
            let i = if u_lobe < p.d {
                cosine_hemisphere(u)
            } else if let Some(ph) = &self.phong {
                ph.sample(o, u)
            } else {
                let h = self.ggx.sample_visible_normal(o, u);
                2.0 * o.dot(h) * h - o
            };
            if i.z <= 0.0 {
                return None;
            }
            return non_delta(i);
        }
        if u_lobe < p.d + p.s + p.g {
            let mut u_rt = ((u_lobe - p.d - p.s) / p.g).clamp(0.0, 1.0);
            if let Some(ms) = self.glass_ms_from(o, eta) {
                if u_rt < ms.loss {
                    let i = ms.sample(u_rt / ms.loss, u);
                    if i.z == 0.0 {
                        return None;
                    }
                    return non_delta(i);
                }
                u_rt = ((u_rt - ms.loss) / (1.0 - ms.loss)).clamp(0.0, 1.0);
            }
            // Lobe G: a visible facet, then reflection with its Fresnel probability.
            let h = self.ggx.sample_visible_normal(o, u);
            let oh = o.dot(h);
            let reflected = 2.0 * oh * h - o;
            // A facet can send a direction to the wrong side of the macrosurface:
            // no sample (the pdf counts only directions on their lobe's side).
            let reflect = u_rt < fresnel::dielectric(oh, eta);
            let i = if self.volume && !reflect {
                fresnel::refract(o, h, eta).filter(|i| i.z < 0.0)?
            } else if reflected.z <= 0.0 {
                return None;
            } else if reflect {
                reflected
            } else {
                Vec3A::new(reflected.x, reflected.y, -reflected.z)
            };
            return non_delta(i);
        }
        // Delta lobes mirror and refract about the shading normal itself, never a
        // bent one: then each direction of a pair is the other's image both ways.
        let view = LocalView::new(&self.frame, wo);
        let o = view.o;
        let unorient = |v: Vec3A| view.to_world(v);
        let m = self.metallic;
        let t = self.transmission;
        let fe = if t > 0.0 {
            fresnel::dielectric(o.z, eta)
        } else {
            0.0
        };
        if u_lobe < p.d + p.s + p.g + p.r {
            let i = Vec3A::new(-o.x, -o.y, o.z);
            let wi = unorient(i);
            if wo.dot(self.ng) * wi.dot(self.ng) <= 0.0 {
                return None;
            }
            let mut weight = (1.0 - m) * t * fe * Vec3A::ONE;
            if let (Some(ph), false) = (&self.phong, self.rough) {
                // Phong's mirror limit: ks, without Fresnel.
                weight += ph.ks;
            } else if !self.rough {
                let opaque = (1.0 - m) * (1.0 - t);
                weight += opaque * self.specular * fresnel::schlick(self.f0, o.z)
                    + m * fresnel::schlick(self.base, o.z);
            }
            let cos_i = wi.dot(self.frame.n).abs();
            return Some(BsdfSample {
                wi,
                f: weight * self.adjoint_factor(wo, wi, mode) / cos_i,
                pdf: keep * p.r,
                delta: true,
                transmitted: false,
            });
        }
        if p.t <= 0.0 {
            return None;
        }
        let (i, radiance_scale) = if self.volume {
            let i = fresnel::refract(o, Vec3A::Z, eta)?;
            (i, 1.0 / (eta * eta))
        } else {
            (-o, 1.0)
        };
        let wi = unorient(i);
        if wo.dot(self.ng) * wi.dot(self.ng) >= 0.0 {
            return None;
        }
        let mut weight = (1.0 - m) * t * (1.0 - fe) * self.base;
        if mode == TransportMode::Radiance {
            weight *= radiance_scale;
        }
        let cos_i = wi.dot(self.frame.n).abs();
        Some(BsdfSample {
            wi,
            f: weight * self.adjoint_factor(wo, wi, mode) / cos_i,
            pdf: keep * p.t,
            delta: true,
            transmitted: true,
        })
    }
}

// Backend-independent and the slowest unit tests (2.5 min): the Embree build would
// only repeat them, so like the consistency suite they run in the default build.
#[cfg(all(test, not(feature = "embree")))]
mod tests;
