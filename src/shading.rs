//! From a ray hit to what shading needs: the surface point with its normals and
//! texture coordinates, the material parameters with textures applied, emission and
//! alpha coverage, and ray origins that cannot re-hit the surface they leave.

use glam::{Vec2, Vec3A, Vec4};

use crate::accel::{alpha, Hit, Ray, NO_INSTANCE};
use crate::bsdf::{Bsdf, BsdfParams};
use crate::scene::motion::{self, Motion, MotionStep};
use crate::scene::{AlphaMode, Geometry, Placement, Scene, TextureRef};

#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    pub p: Vec3A,
    /// Geometric normal; points to the front (counter-clockwise) side.
    pub ng: Vec3A,
    /// Shading normal (interpolated vertex normal, perturbed by the material's normal
    /// map), on the same side as `ng`.
    pub ns: Vec3A,
    pub uv: [Vec2; 2],
    pub color: Vec4,
    pub prim: u32,
    /// The placement whose prototype `prim` is a triangle of, or `NO_INSTANCE`.
    pub inst: u32,
    /// Barycentrics (b1, b2) of the point in its triangle.
    pub b: Vec2,
    pub material: u32,
    /// The largest coordinate magnitude of the triangle's vertices: what the rounding
    /// error of the point and of a ray's intersection with the triangle scale with.
    pub scale: f32,
}

/// The cross product of triangle (a, b, c)'s edges as `n / m` and `m`, its largest
/// component's magnitude: for edges below about 10⁻¹⁰ the product's squared length
/// underflows f32 (a plain `normalize` gives NaN, a plain `length` 0), the scaled one's
/// does not. None when the product is zero or not finite.
#[inline]
fn scaled_cross(a: Vec3A, b: Vec3A, c: Vec3A) -> Option<(Vec3A, f32)> {
    let n = (b - a).cross(c - a);
    let m = n.abs().max_element();
    (m > 0.0 && m.is_finite()).then(|| (n / m, m))
}

/// The unit normal of triangle (a, b, c), counter-clockwise front; zero for a
/// degenerate triangle.
#[inline]
pub fn face_normal(a: Vec3A, b: Vec3A, c: Vec3A) -> Vec3A {
    match scaled_cross(a, b, c) {
        Some((n, _)) => n.normalize(),
        None => (b - a).cross(c - a).normalize_or_zero(),
    }
}

/// The area of triangle (a, b, c): an emitter of area 10⁻³⁰ (edges 10⁻¹⁵) that is
/// bright enough still carries power.
pub fn triangle_area(a: Vec3A, b: Vec3A, c: Vec3A) -> f32 {
    match scaled_cross(a, b, c) {
        Some((n, m)) => 0.5 * m * n.length(),
        // Zero, or the infinite/NaN area of a triangle with such coordinates.
        None => (b - a).cross(c - a).abs().max_element(),
    }
}

/// Where a triangle's world-space vertex data come from: the world's copies as
/// stored, or a prototype's object-space data through a placement. Shading is
/// generic over the two, so a scene without instances reads its arrays as before.
trait Vertices {
    fn geometry(&self) -> &Geometry;
    /// Whether the source turns the winding (a mirroring placement); its copy would
    /// have the winding turned back, so the face normal is flipped.
    fn mirror(&self) -> bool {
        false
    }
    fn position(&self, i: usize) -> Vec3A;
    fn normal(&self, i: usize) -> Vec3A;
    fn tangent(&self, i: usize) -> Vec4;
}

struct World<'a>(&'a Geometry);

impl Vertices for World<'_> {
    #[inline(always)]
    fn geometry(&self) -> &Geometry {
        self.0
    }
    #[inline(always)]
    fn position(&self, i: usize) -> Vec3A {
        Vec3A::from(self.0.positions[i])
    }
    #[inline(always)]
    fn normal(&self, i: usize) -> Vec3A {
        Vec3A::from(self.0.normals[i])
    }
    #[inline(always)]
    fn tangent(&self, i: usize) -> Vec4 {
        self.0.tangents[i]
    }
}

/// A prototype's vertices transformed as `scene::flatten` transforms a copy's, so that
/// an instance shades exactly as its copy would.
struct Placed<'a>(&'a Geometry, &'a Placement);

impl Vertices for Placed<'_> {
    fn geometry(&self) -> &Geometry {
        self.0
    }
    fn mirror(&self) -> bool {
        self.1.mirror
    }
    fn position(&self, i: usize) -> Vec3A {
        Vec3A::from(self.1.to_world.transform_point3(self.0.positions[i]))
    }
    fn normal(&self, i: usize) -> Vec3A {
        Vec3A::from((self.1.normal_to_world * self.0.normals[i]).normalize_or_zero())
    }
    fn tangent(&self, i: usize) -> Vec4 {
        let t = self.0.tangents[i];
        let m = glam::Mat3::from_mat4(self.1.to_world);
        let w = if self.1.mirror { -t.w } else { t.w };
        (m * t.truncate()).normalize_or_zero().extend(w)
    }
}

/// The world's vertices at the sample's time, where the triangle moves during the
/// shutter: each interpolated linearly between the two time steps around it.
struct Moving<'a> {
    g: &'a Geometry,
    a: &'a MotionStep,
    b: &'a MotionStep,
    f: f32,
}

impl<'a> Moving<'a> {
    fn now(g: &'a Geometry, m: &'a Motion) -> Moving<'a> {
        let (k, f) = motion::segment(m.steps.len(), motion::sample_time());
        Moving {
            g,
            a: &m.steps[k],
            b: &m.steps[k + 1],
            f,
        }
    }
}

impl Vertices for Moving<'_> {
    fn geometry(&self) -> &Geometry {
        self.g
    }
    fn position(&self, i: usize) -> Vec3A {
        Vec3A::from(self.a.positions[i].lerp(self.b.positions[i], self.f))
    }
    fn normal(&self, i: usize) -> Vec3A {
        Vec3A::from(self.a.normals[i].lerp(self.b.normals[i], self.f)).normalize_or_zero()
    }
    fn tangent(&self, i: usize) -> Vec4 {
        let (ta, tb) = (self.a.tangents[i], self.b.tangents[i]);
        let t = ta
            .truncate()
            .lerp(tb.truncate(), self.f)
            .normalize_or_zero();
        t.extend(ta.w)
    }
}

/// The moving vertices of world triangle `prim` now, if it moves.
#[inline(always)]
fn moving(scene: &Scene, prim: u32) -> Option<Moving<'_>> {
    let g = &scene.geometry;
    match &g.motion {
        Some(m) if m.moving[prim as usize] => Some(Moving::now(g, m)),
        _ => None,
    }
}

/// What every point of a triangle has, whatever reads it: its vertex indices,
/// barycentrics, position, face normal and rounding scale.
struct TrianglePoint {
    indices: [usize; 3],
    b: [f32; 3],
    p: Vec3A,
    ng: Vec3A,
    scale: f32,
}

#[inline(always)]
fn triangle_point<V: Vertices>(v: &V, prim: u32, b1: f32, b2: f32) -> TrianglePoint {
    let g = v.geometry();
    let [i0, i1, i2] = g.indices[prim as usize].map(|i| i as usize);
    let b0 = 1.0 - b1 - b2;
    let (p0, p1, p2) = (v.position(i0), v.position(i1), v.position(i2));
    let ng = face_normal(p0, p1, p2);
    TrianglePoint {
        indices: [i0, i1, i2],
        b: [b0, b1, b2],
        p: b0 * p0 + b1 * p1 + b2 * p2,
        ng: if v.mirror() { -ng } else { ng },
        scale: p0.abs().max(p1.abs()).max(p2.abs()).max_element(),
    }
}

/// The point at barycentrics (b1, b2) of the world's triangle `prim` (at the sample's
/// time, where it moves).
pub fn surface_point(scene: &Scene, prim: u32, b1: f32, b2: f32) -> SurfaceHit {
    if let Some(v) = moving(scene, prim) {
        return surface_point_of(scene, &v, prim, b1, b2, NO_INSTANCE);
    }
    surface_point_of(scene, &World(&scene.geometry), prim, b1, b2, NO_INSTANCE)
}

/// The point at barycentrics (b1, b2) of triangle `prim` of placement `inst`'s
/// prototype (or of the world, for `NO_INSTANCE`).
pub fn instance_point(scene: &Scene, inst: u32, prim: u32, b1: f32, b2: f32) -> SurfaceHit {
    if inst == NO_INSTANCE {
        return surface_point(scene, prim, b1, b2);
    }
    let placement = &scene.instanced.placements[inst as usize];
    let g = &scene.instanced.prototypes[placement.prototype as usize];
    surface_point_of(scene, &Placed(g, placement), prim, b1, b2, inst)
}

#[inline(always)]
fn surface_point_of<V: Vertices>(
    scene: &Scene,
    v: &V,
    prim: u32,
    b1: f32,
    b2: f32,
    inst: u32,
) -> SurfaceHit {
    let g = v.geometry();
    let TrianglePoint {
        indices: [i0, i1, i2],
        b,
        p,
        ng,
        scale,
    } = triangle_point(v, prim, b1, b2);
    let b0 = b[0];
    let n = vertex_normal(v, prim, b, ng);
    let uv0 = b0 * g.uv0[i0] + b1 * g.uv0[i1] + b2 * g.uv0[i2];
    let uv1 = if g.has_uv1 {
        b0 * g.uv1[i0] + b1 * g.uv1[i1] + b2 * g.uv1[i2]
    } else {
        Vec2::ZERO
    };
    let material = g.triangle_material[prim as usize];
    let m = &scene.materials[material as usize];
    let n = mapped_normal(
        scene,
        v,
        prim,
        b,
        n,
        ng,
        &m.normal_tex,
        m.normal_scale,
        &[uv0, uv1],
    );
    // Vertex normals may disagree with the winding; keep them on its side.
    let ns = if n.dot(ng) < 0.0 { -n } else { n };
    let color = if g.has_colors {
        b0 * g.colors[i0] + b1 * g.colors[i1] + b2 * g.colors[i2]
    } else {
        Vec4::ONE
    };
    SurfaceHit {
        p,
        ng,
        ns,
        uv: [uv0, uv1],
        color,
        prim,
        inst,
        b: Vec2::new(b1, b2),
        material,
        scale,
    }
}

/// The point at barycentrics (b1, b2) of emitter triangle `prim` where light sampling
/// chose it, as next-event estimation and the light walk's origin read it: its
/// position, face normal, rounding scale and material, for the emission (towards the
/// point lit, or the camera), the shadow ray's end and the light's densities. Where
/// the material emits uniformly (`Material::emits_uniformly`), nothing reads the rest,
/// so the shading normal is the face normal and there are no texture coordinates or
/// colour; elsewhere it is `surface_point` in full. A room's emitters are uniform: this
/// skips the normal and texture-coordinate interpolation, the normal-map test and the
/// material's lookups that `surface_point` makes for every light point. Emitters are
/// never instanced (`scene::Instancing`).
pub fn light_sample_point(scene: &Scene, prim: u32, b1: f32, b2: f32) -> SurfaceHit {
    let material = scene.geometry.triangle_material[prim as usize];
    if !scene.materials[material as usize].emits_uniformly() {
        return surface_point(scene, prim, b1, b2);
    }
    let TrianglePoint { p, ng, scale, .. } = match moving(scene, prim) {
        Some(v) => triangle_point(&v, prim, b1, b2),
        None => triangle_point(&World(&scene.geometry), prim, b1, b2),
    };
    SurfaceHit {
        p,
        ng,
        ns: ng,
        uv: [Vec2::ZERO; 2],
        color: Vec4::ONE,
        prim,
        inst: NO_INSTANCE,
        b: Vec2::new(b1, b2),
        material,
        scale,
    }
}

/// The interpolated vertex normal at barycentrics `b` of triangle `prim` where it is
/// smooth, else (or where the normals cancel) the geometric normal `ng`.
#[inline(always)]
fn vertex_normal<V: Vertices>(v: &V, prim: u32, b: [f32; 3], ng: Vec3A) -> Vec3A {
    let g = v.geometry();
    if !g.triangle_smooth[prim as usize] {
        return ng;
    }
    let [i0, i1, i2] = g.indices[prim as usize].map(|i| i as usize);
    let vn = (b[0] * v.normal(i0) + b[1] * v.normal(i1) + b[2] * v.normal(i2)).normalize_or_zero();
    if vn == Vec3A::ZERO {
        ng
    } else {
        vn
    }
}

/// `n` perturbed by the normal map `tex` (of `scale`) at barycentrics `b` of triangle
/// `prim`, texture coordinates `uv`, in the frame of the interpolated tangent; `n`
/// itself where there is no map or the scene has no tangents.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn mapped_normal<V: Vertices>(
    scene: &Scene,
    v: &V,
    prim: u32,
    b: [f32; 3],
    n: Vec3A,
    ng: Vec3A,
    tex: &Option<TextureRef>,
    scale: f32,
    uv: &[Vec2; 2],
) -> Vec3A {
    let (true, Some(tex)) = (v.geometry().has_tangents, tex) else {
        return n;
    };
    mapped_normal_at(scene, v, prim, b, n, ng, tex, scale, uv)
}

/// `mapped_normal` where there is a map: kept out of line, so that the common case
/// (no map) inlines into every hit.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn mapped_normal_at<V: Vertices>(
    scene: &Scene,
    v: &V,
    prim: u32,
    b: [f32; 3],
    n: Vec3A,
    ng: Vec3A,
    tex: &TextureRef,
    scale: f32,
    uv: &[Vec2; 2],
) -> Vec3A {
    let g = v.geometry();
    let texel = lookup_ref(scene, tex, uv);
    let [i0, i1, i2] = g.indices[prim as usize].map(|i| i as usize);
    let (t0, t1, t2) = (v.tangent(i0), v.tangent(i1), v.tangent(i2));
    let t = b[0] * t0 + b[1] * t1 + b[2] * t2;
    normal_mapped(n, ng, t, t0.w, texel, scale)
}

/// The clear coat's normal at a hit (`KHR_materials_clearcoat`): the interpolated
/// vertex normal, perturbed by the coat's own normal texture if it has one, never by
/// the base's normal map; on `ng`'s side. Derived here, only for coated materials,
/// rather than stored with every hit.
#[cold]
#[inline(never)]
pub fn coat_normal(scene: &Scene, hit: &SurfaceHit) -> Vec3A {
    if hit.inst == NO_INSTANCE {
        match moving(scene, hit.prim) {
            Some(v) => coat_normal_of(scene, &v, hit),
            None => coat_normal_of(scene, &World(&scene.geometry), hit),
        }
    } else {
        let placement = &scene.instanced.placements[hit.inst as usize];
        let g = &scene.instanced.prototypes[placement.prototype as usize];
        coat_normal_of(scene, &Placed(g, placement), hit)
    }
}

fn coat_normal_of<V: Vertices>(scene: &Scene, v: &V, hit: &SurfaceHit) -> Vec3A {
    let m = &scene.materials[hit.material as usize];
    let b = [1.0 - hit.b.x - hit.b.y, hit.b.x, hit.b.y];
    let n = vertex_normal(v, hit.prim, b, hit.ng);
    let (tex, scale) = (&m.clearcoat_normal_tex, m.clearcoat_normal_scale);
    let n = mapped_normal(scene, v, hit.prim, b, n, hit.ng, tex, scale, &hit.uv);
    if n.dot(hit.ng) < 0.0 {
        -n
    } else {
        n
    }
}

/// The shading normal a glTF normal map gives: the texel decoded to a tangent-space
/// direction (`(2·rgb − 1)`, x and y times `scale`), taken into the frame of the vertex
/// normal `n`, the interpolated tangent `t` (orthogonalised against `n`) and the
/// bitangent `w · n × t`. Where there is no usable frame, `n` is kept.
///
/// The guard: a map may point below the geometric surface (bad data, or a steep bump
/// on a curved low-poly mesh). Such a normal is mirrored in the geometric tangent
/// plane, which keeps its tangential part, continuous with the texels around it,
/// and puts it on the side of the surface that `n` is on. It is a property of the point
/// only, not of a direction, so light and eye walks see the same BSDF; the BSDF itself
/// keeps every direction on the side of the geometric surface it came from.
pub fn normal_mapped(n: Vec3A, ng: Vec3A, t: Vec4, w: f32, texel: Vec4, scale: f32) -> Vec3A {
    let t = Vec3A::from(t.truncate());
    let t = (t - n * n.dot(t)).normalize_or_zero();
    if t == Vec3A::ZERO || w == 0.0 || !texel.is_finite() {
        return n;
    }
    let b = n.cross(t) * w.signum();
    let c = Vec3A::from(texel.truncate()) * 2.0 - Vec3A::ONE;
    let mapped = (t * (c.x * scale) + b * (c.y * scale) + n * c.z).normalize_or_zero();
    if mapped == Vec3A::ZERO || !mapped.is_finite() {
        return n;
    }
    // The geometric normal on the vertex normal's side.
    let up = if n.dot(ng) < 0.0 { -ng } else { ng };
    let d = mapped.dot(up);
    if d < 0.0 {
        // A reflection keeps the length: no renormalising.
        mapped - 2.0 * d * up
    } else {
        mapped
    }
}

pub fn surface_hit(scene: &Scene, hit: &Hit) -> SurfaceHit {
    if hit.inst == NO_INSTANCE {
        surface_point(scene, hit.prim, hit.u, hit.v)
    } else {
        instance_point(scene, hit.inst, hit.prim, hit.u, hit.v)
    }
}

#[inline]
fn lookup(scene: &Scene, r: &Option<TextureRef>, hit: &SurfaceHit) -> Option<Vec4> {
    lookup_uv(scene, r, &hit.uv)
}

/// The texture `r` names, looked up at its texture coordinates among `uv`.
#[inline]
fn lookup_uv(scene: &Scene, r: &Option<TextureRef>, uv: &[Vec2; 2]) -> Option<Vec4> {
    r.as_ref().map(|r| lookup_ref(scene, r, uv))
}

#[inline]
fn lookup_ref(scene: &Scene, r: &TextureRef, uv: &[Vec2; 2]) -> Vec4 {
    let uv = uv[(r.texcoord as usize).min(1)];
    scene.textures[r.texture as usize].lookup(r.apply(uv))
}

/// Material parameters at the hit, every texture applied. A texture read here must be
/// listed in `params_are_uniform`.
pub fn material_params(scene: &Scene, hit: &SurfaceHit) -> BsdfParams {
    let m = &scene.materials[hit.material as usize];
    let mut base = m.base_color * hit.color;
    if let Some(t) = lookup(scene, &m.base_color_tex, hit) {
        base *= t;
    }
    let (mut metallic, mut roughness) = (m.metallic, m.roughness);
    if let Some(t) = lookup(scene, &m.metallic_roughness_tex, hit) {
        metallic *= t.z;
        roughness *= t.y;
    }
    let mut specular = m.specular;
    if let Some(t) = lookup(scene, &m.specular_tex, hit) {
        specular *= t.w;
    }
    let mut specular_color = Vec3A::from(m.specular_color);
    if let Some(t) = lookup(scene, &m.specular_color_tex, hit) {
        specular_color *= Vec3A::from(t.truncate());
    }
    let mut transmission = m.transmission;
    if let Some(t) = lookup(scene, &m.transmission_tex, hit) {
        transmission *= t.x;
    }
    let mut sheen_color = Vec3A::from(m.sheen_color);
    if let Some(t) = lookup(scene, &m.sheen_color_tex, hit) {
        sheen_color *= Vec3A::from(t.truncate());
    }
    let mut sheen_roughness = m.sheen_roughness;
    if let Some(t) = lookup(scene, &m.sheen_roughness_tex, hit) {
        sheen_roughness *= t.w;
    }
    let mut clearcoat = m.clearcoat;
    if let Some(t) = lookup(scene, &m.clearcoat_tex, hit) {
        clearcoat *= t.x;
    }
    let mut clearcoat_roughness = m.clearcoat_roughness;
    if let Some(t) = lookup(scene, &m.clearcoat_roughness_tex, hit) {
        clearcoat_roughness *= t.y;
    }
    BsdfParams {
        base_color: Vec3A::from(base.truncate()).clamp(Vec3A::ZERO, Vec3A::ONE),
        metallic: metallic.clamp(0.0, 1.0),
        roughness: roughness.clamp(0.0, 1.0),
        specular: specular.clamp(0.0, 1.0),
        specular_color: specular_color.max(Vec3A::ZERO),
        ior: m.ior,
        transmission: transmission.clamp(0.0, 1.0),
        volume: m.thickness > 0.0,
        phong: scene.brdf == crate::bsdf::BrdfModel::Phong,
        sheen_color: sheen_color.clamp(Vec3A::ZERO, Vec3A::ONE),
        sheen_roughness: sheen_roughness.clamp(0.0, 1.0),
        clearcoat: clearcoat.clamp(0.0, 1.0),
        clearcoat_roughness: clearcoat_roughness.clamp(0.0, 1.0),
    }
}

/// Whether no texture varies `material_params` over the material's surface: every
/// texture it reads is absent. (Normal, occlusion, emissive and thickness textures do
/// not enter the parameters.)
fn params_are_uniform(m: &crate::scene::Material) -> bool {
    [
        &m.base_color_tex,
        &m.metallic_roughness_tex,
        &m.specular_tex,
        &m.specular_color_tex,
        &m.transmission_tex,
        &m.sheen_color_tex,
        &m.sheen_roughness_tex,
        &m.clearcoat_tex,
        &m.clearcoat_roughness_tex,
    ]
    .iter()
    .all(|t| t.is_none())
}

/// Per material, its BSDF where its parameters are uniform (`params_are_uniform`),
/// made by `material_params` at a hit without vertex colour, for
/// `bsdf_at_with_uniform` to place at each such hit; None where a texture varies them.
pub fn uniform_bsdfs(scene: &Scene) -> Vec<Option<Bsdf>> {
    (0..scene.materials.len())
        .map(|k| {
            params_are_uniform(&scene.materials[k]).then(|| {
                let hit = SurfaceHit {
                    p: Vec3A::ZERO,
                    ng: Vec3A::Z,
                    ns: Vec3A::Z,
                    uv: [Vec2::ZERO; 2],
                    color: Vec4::ONE,
                    prim: 0,
                    inst: NO_INSTANCE,
                    b: Vec2::ZERO,
                    material: k as u32,
                    scale: 0.0,
                };
                Bsdf::of_material(&material_params(scene, &hit))
            })
        })
        .collect()
}

/// The BSDF at a hit.
pub fn bsdf_at(scene: &Scene, hit: &SurfaceHit) -> Bsdf {
    let p = material_params(scene, hit);
    let mut bsdf = Bsdf::new(&p, hit.ns, hit.ng);
    if p.clearcoat > 0.0 {
        bsdf.set_coat_normal(coat_normal(scene, hit));
    }
    bsdf
}

/// `bsdf_at`, with the scene's `uniform_bsdfs` placed where they apply (the walks').
pub fn bsdf_at_with_uniform(scene: &Scene, uniform: &[Option<Bsdf>], hit: &SurfaceHit) -> Bsdf {
    let mut slot = None;
    place_bsdf_at(scene, uniform, hit, &mut slot);
    slot.expect("placed")
}

/// `bsdf_at_with_uniform` written into `slot` (a walk vertex's): the template is
/// copied once, into the slot, and placed there. Built aside and moved into the
/// vertex, the 0.3 KB BSDF took three `memcpy` calls per hit.
#[inline]
pub fn place_bsdf_at(
    scene: &Scene,
    uniform: &[Option<Bsdf>],
    hit: &SurfaceHit,
    slot: &mut Option<Bsdf>,
) {
    match &uniform[hit.material as usize] {
        // Without vertex colour the parameters are the material's own, the template's.
        Some(b) if hit.color == Vec4::ONE => {
            let bsdf = slot.insert(*b);
            bsdf.place_at_normals(hit.ns, hit.ng);
            if scene.materials[hit.material as usize].clearcoat > 0.0 {
                bsdf.set_coat_normal(coat_normal(scene, hit));
            }
        }
        _ => *slot = Some(bsdf_at(scene, hit)),
    }
}

/// Radiance emitted from the hit towards `wo` (front side only unless double-sided).
pub fn emission(scene: &Scene, hit: &SurfaceHit, wo: Vec3A) -> Vec3A {
    let m = &scene.materials[hit.material as usize];
    if !m.is_emissive() || (!m.double_sided && wo.dot(hit.ng) <= 0.0) {
        return Vec3A::ZERO;
    }
    let mut le = Vec3A::from(m.emissive);
    if let Some(t) = lookup(scene, &m.emissive_tex, hit) {
        le *= Vec3A::from(t.truncate());
    }
    le
}

/// The coverage at a surface point: base-colour alpha × texture alpha × `COLOR_0` alpha.
pub fn coverage(scene: &Scene, hit: &SurfaceHit) -> f32 {
    let m = &scene.materials[hit.material as usize];
    if m.alpha_mode == AlphaMode::Opaque {
        return 1.0;
    }
    let mut alpha = m.base_color.w * hit.color.w;
    if let Some(r) = &m.base_color_tex {
        let uv = hit.uv[(r.texcoord as usize).min(1)];
        alpha *= scene.textures[r.texture as usize].lookup(r.apply(uv)).w;
    }
    alpha::coverage_of(m.alpha_mode, m.alpha_cutoff, alpha)
}

/// Radiance emitted towards `wo` from a point chosen on an emitter by light sampling
/// rather than reached by a ray: weighted by its alpha coverage, since a ray would
/// have stopped there only with that probability (see `accel::alpha`).
pub fn sampled_emission(scene: &Scene, hit: &SurfaceHit, wo: Vec3A) -> Vec3A {
    let le = emission(scene, hit, wo);
    if le == Vec3A::ZERO {
        return le;
    }
    le * coverage(scene, hit)
}

/// Origin for a ray leaving `p` towards `dir`: moved along the geometric normal, to
/// `dir`'s side, by 256 ulps of the triangle's largest coordinate (`scale`, see
/// `SurfaceHit::scale`), which bounds the rounding error of the hit point and of a
/// ray's intersection with the triangle, instead of a fixed epsilon.
///
/// The move is along the normal itself, not a per-coordinate shift of 256 ulps of
/// each coordinate (Wächter & Binder, Ray Tracing Gems ch. 6): coordinates of
/// different magnitudes make that shift leave the normal, and at a corner of a closed
/// box it pushed origins through the adjacent face by more than the hit point's own
/// distance from it (a path out of a closed box, `tests/stress_geometry.rs`). Along
/// the normal, the adjacent face sees only the addition's rounding, half an ulp.
#[inline]
pub fn offset_origin(p: Vec3A, ng: Vec3A, dir: Vec3A, scale: f32) -> Vec3A {
    let n = if ng.dot(dir) < 0.0 { -ng } else { ng };
    let e = scale.max(p.abs().max_element()) * (256.0 * f32::EPSILON);
    p + n * e
}

pub fn spawn_ray(p: Vec3A, ng: Vec3A, dir: Vec3A, scale: f32) -> Ray {
    Ray::new(offset_origin(p, ng, dir, scale), dir)
}

/// One end of a shadow ray: a point, its geometric normal (zero: no offset), a
/// direction on the side to offset it to, and its surface's `scale`.
#[derive(Clone, Copy, Debug)]
pub struct RayEnd {
    pub p: Vec3A,
    pub ng: Vec3A,
    pub side: Vec3A,
    pub scale: f32,
}

impl RayEnd {
    /// A point the ray reaches exactly, not offset (a camera, a point light).
    pub fn exact(p: Vec3A) -> RayEnd {
        RayEnd {
            p,
            ng: Vec3A::ZERO,
            side: Vec3A::ZERO,
            scale: 0.0,
        }
    }
}

/// A shadow ray between two points, both ends offset, to be tested on (0, 1).
pub fn shadow_ray(a: RayEnd, b: RayEnd) -> Ray {
    let end = |e: RayEnd| {
        if e.ng == Vec3A::ZERO {
            e.p
        } else {
            offset_origin(e.p, e.ng, e.side, e.scale)
        }
    };
    let (o, t) = (end(a), end(b));
    Ray::new(o, t - o)
}

/// Upper end of the shadow ray's range: just short of the target, whose end point is
/// already offset from its surface. The gap must stay below that offset: at 10⁻⁴ of
/// the ray's length it let a join through a box's wall to a floor point 6·10⁻⁵ from
/// it (`tests/stress_geometry.rs`).
pub const SHADOW_T_MAX: f32 = 1.0 - 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_map_follows_the_gltf_convention() {
        // n = +z, tangent +x, handedness 1: bitangent n × t = +y.
        let (n, t) = (Vec3A::Z, Vec4::new(1.0, 0.0, 0.0, 1.0));
        let texel = |c: Vec3A| (c * 0.5 + Vec3A::splat(0.5)).extend(1.0);
        let flat = normal_mapped(n, n, t, 1.0, texel(Vec3A::Z), 1.0);
        assert!((flat - Vec3A::Z).length() < 1e-6);
        // Red tilts towards the tangent, green towards the bitangent (+Y is up).
        let r = normal_mapped(n, n, t, 1.0, texel(Vec3A::new(0.6, 0.0, 0.8)), 1.0);
        assert!((r - Vec3A::new(0.6, 0.0, 0.8)).length() < 1e-6, "{r}");
        let g = normal_mapped(n, n, t, 1.0, texel(Vec3A::new(0.0, 0.6, 0.8)), 1.0);
        assert!((g - Vec3A::new(0.0, 0.6, 0.8)).length() < 1e-6, "{g}");
        // Handedness −1 mirrors the bitangent; the scale multiplies x and y only.
        let m = normal_mapped(n, n, t, -1.0, texel(Vec3A::new(0.0, 0.6, 0.8)), 1.0);
        assert!((m - Vec3A::new(0.0, -0.6, 0.8)).length() < 1e-6, "{m}");
        let s = normal_mapped(n, n, t, 1.0, texel(Vec3A::new(0.6, 0.0, 0.8)), 0.0);
        assert!((s - Vec3A::Z).length() < 1e-6, "{s}");
        // Below the surface: mirrored in the tangent plane.
        let b = normal_mapped(n, n, t, 1.0, texel(Vec3A::new(0.6, 0.0, -0.8)), 1.0);
        assert!((b - Vec3A::new(0.6, 0.0, 0.8)).length() < 1e-6, "{b}");
        // No usable frame or texel: the vertex normal stays.
        for (t, w, c) in [
            (Vec4::ZERO, 1.0, texel(Vec3A::X)),
            (Vec4::new(0.0, 0.0, 1.0, 1.0), 1.0, texel(Vec3A::X)),
            (t, 0.0, texel(Vec3A::X)),
            (t, 1.0, Vec4::splat(f32::NAN)),
            (t, 1.0, Vec4::splat(0.5)),
        ] {
            assert_eq!(normal_mapped(n, n, t, w, c, 1.0), n);
        }
    }

    /// A material's uniform BSDF, placed at a hit, is the BSDF `material_params` gives
    /// there (`bsdf_at`), field for field; textured materials (and vertex colours)
    /// have none and take the general path. Over every triangle of the shipped scenes
    /// and of corpus files with textures, vertex colours, sheen, clear coat and
    /// transmission.
    #[test]
    fn uniform_bsdfs_are_the_bsdfs_of_the_material_parameters() {
        let files = crate::scene::shipped_scenes_and_corpus(&[
            "01_textured_sphere",
            "01_color_attribute",
            "04_common_materials",
            "11_factors_and_textures",
            "15_transmission",
            "19_sheen",
            "22_factors",
            "22_vertex_color",
        ]);
        let (mut uniform_hits, mut varying_hits) = (0, 0);
        for file in files {
            let Ok(scene) = crate::scene::load(&file, &Default::default()) else {
                panic!("{} does not load", file.display());
            };
            let uniform = uniform_bsdfs(&scene);
            for prim in 0..scene.geometry.indices.len() as u32 {
                let hit = surface_point(&scene, prim, 0.2, 0.3);
                let want = bsdf_at(&scene, &hit);
                let got = bsdf_at_with_uniform(&scene, &uniform, &hit);
                assert_eq!(
                    format!("{got:?}"),
                    format!("{want:?}"),
                    "{}",
                    file.display()
                );
                if uniform[hit.material as usize].is_some() && hit.color == Vec4::ONE {
                    uniform_hits += 1;
                } else {
                    varying_hits += 1;
                }
            }
        }
        assert!(
            uniform_hits > 1000 && varying_hits > 100,
            "{uniform_hits} {varying_hits}"
        );
    }

    #[test]
    fn offset_moves_to_the_requested_side_at_every_scale() {
        for scale in [1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
            // A point of a triangle of that size, one with a coordinate at zero.
            for p in [Vec3A::new(0.3, -0.7, 0.11), Vec3A::new(0.3, -0.7, 0.0)] {
                let p = p * scale;
                let n = Vec3A::new(0.0, 0.0, 1.0);
                let up = offset_origin(p, n, n, scale);
                let down = offset_origin(p, n, -n, scale);
                assert!(up.z > p.z && down.z < p.z, "scale {scale}");
                // Small relative to the triangle, and larger than its rounding.
                assert!((up - p).length() <= 1e-3 * scale, "scale {scale}");
                assert!((up - p).length() >= 1e-6 * scale, "scale {scale}");
            }
        }
    }
}
