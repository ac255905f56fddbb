//! Emitters: every emissive triangle (sampled by power through an alias table, then
//! uniformly by area) and KHR_lights_punctual point and spot lights (delta positions;
//! spots with the specification's smooth cone falloff), and the emitters at infinity:
//! directional lights (a delta direction) and the environment. Light walks from an
//! emitter at infinity start on a disk covering the scene's bounding sphere.
//!
//! Selection: the emitters in the scene (triangles, points, spots) and those at
//! infinity (directional lights, the environment) each get half of the choices when
//! both kinds exist, and within a kind an emitter is chosen by power. A power-only
//! choice would weigh an emitter at infinity by the flux through the bounding sphere's
//! disk, which grows with the scene and would starve a lamp in a large room.

use glam::{Vec2, Vec3, Vec3A};
use std::f32::consts::PI;

use crate::environment::Environment;
use crate::sampling::{uniform_triangle, AliasTable, Frame, TriangleGrid};
use crate::scene::motion;
use crate::scene::{PunctualKind, Scene};
use crate::shading::{sampled_emission, surface_point, triangle_area};

#[derive(Clone, Debug)]
pub enum Emitter {
    /// `grid`: for textured emitters large enough in texels, the index of the table
    /// (`Lights::grids`) that samples its [`GRID`] sub-triangles by radiance.
    Triangle {
        prim: u32,
        area: f32,
        grid: Option<u32>,
    },
    Point {
        position: Vec3A,
        intensity: Vec3A,
    },
    /// Radiant intensity `intensity · falloff(cos θ)` about `frame.n` (the direction
    /// the spot points to).
    Spot {
        position: Vec3A,
        intensity: Vec3A,
        frame: Frame,
        cos_inner: f32,
        cos_outer: f32,
    },
    /// Irradiance `irradiance` (W/m²) from infinitely far away, travelling along
    /// `frame.n`. Light walks start on the scene's disk (`Lights::disk`)
    /// perpendicular to it: the "direction pdf" of such a start is the disk's density
    /// 1/(π·radius²), and the first surface point's area density that times |cos θ|
    /// (parallel rays).
    Directional {
        irradiance: Vec3A,
        frame: Frame,
    },
    /// `Lights::environment`: radiance from every direction at infinity. Light walks
    /// start on the same disk as a directional light's, perpendicular to the sampled
    /// direction.
    Environment,
}

/// The share of emitter choices that go to the emitters at infinity when the scene
/// also has emitters of its own (module documentation).
pub const INFINITE_SHARE: f32 = 0.5;

/// How `Lights::sample` chooses an emitter (`--light-choice`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LightChoice {
    /// By power within each kind, [`INFINITE_SHARE`] to the emitters at infinity when
    /// the scene has emitters of its own.
    #[default]
    Half,
    /// By power alone, an emitter at infinity weighed by the flux through the scene's
    /// disk.
    Power,
}

impl LightChoice {
    pub fn name(self) -> &'static str {
        match self {
            LightChoice::Half => "half",
            LightChoice::Power => "power",
        }
    }
}

/// A disk covering the scene's bounding sphere: the start of light walks from
/// emitters at infinity.
#[derive(Clone, Copy, Debug)]
pub struct SceneDisk {
    pub centre: Vec3A,
    pub radius: f32,
}

impl SceneDisk {
    pub fn of(scene: &Scene) -> SceneDisk {
        let b = scene.bounds();
        // Just outside the bounding sphere, so the disk lies outside every surface;
        // any disk will do for a scene without extent.
        let r = 0.5 * (b.max - b.min).length() * 1.01;
        if b.min.cmple(b.max).all() && r > 0.0 && r.is_finite() {
            SceneDisk {
                centre: Vec3A::from(0.5 * (b.min + b.max)),
                radius: r,
            }
        } else {
            SceneDisk {
                centre: Vec3A::ZERO,
                radius: 1.0,
            }
        }
    }

    /// The density of a point on the disk.
    pub fn pdf(&self) -> f32 {
        1.0 / (PI * self.radius * self.radius)
    }

    /// The start of a ray travelling along `travel` (unit) that crosses the scene: a
    /// point of the disk perpendicular to it, on the side it comes from.
    pub fn origin(&self, travel: Vec3A, u: Vec2) -> Vec3A {
        let frame = Frame::from_normal(travel);
        let d = crate::sampling::concentric_disk(u) * self.radius;
        self.centre - travel * self.radius + frame.s * d.x + frame.t * d.y
    }

    /// A point in direction `d` (unit) from `p` inside the scene, beyond every surface:
    /// where a shadow ray towards an emitter at infinity ends.
    pub fn far_point(&self, p: Vec3A, d: Vec3A) -> Vec3A {
        p + d * (4.0 * self.radius)
    }
}

impl Emitter {
    /// Directional lights and the environment.
    pub fn is_infinite(&self) -> bool {
        matches!(self, Emitter::Directional { .. } | Emitter::Environment)
    }
}

/// KHR_lights_punctual's spot falloff: 0 outside the outer cone, 1 inside the inner
/// one, and between them the square of the linear ramp in cos θ (the specification's
/// reference implementation).
pub fn spot_falloff(cos_theta: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    if cos_theta < cos_outer {
        return 0.0;
    }
    if cos_theta >= cos_inner {
        return 1.0;
    }
    let t = (cos_theta - cos_outer) / (cos_inner - cos_outer);
    t * t
}

/// ∫ falloff dω over the sphere: 2π [(1 − cos_inner) + (cos_inner − cos_outer) / 3].
pub fn spot_solid_angle(cos_inner: f32, cos_outer: f32) -> f32 {
    2.0 * PI * ((1.0 - cos_inner) + (cos_inner - cos_outer) / 3.0)
}

/// How many sub-triangles `GRID` has (each 1/this of the triangle's area).
fn grid_cells() -> f32 {
    (GRID.n * GRID.n) as f32
}

/// For a textured emissive triangle whose texture footprint is large enough: the mean
/// luminance of its radiance and the alias table over `GRID`'s slots, each weighted by
/// its luminance at four points (the sub-triangle's centroid and the midpoints from it
/// to the corners) plus `GRID_FLOOR` of the mean.
fn radiance_grid(scene: &Scene, prim: u32) -> Option<(f32, AliasTable)> {
    let g = &scene.geometry;
    let m = scene.material_of(prim);
    let tex = m.emissive_tex?;
    let t = &scene.textures[tex.texture as usize];
    let [i0, i1, i2] = g.indices[prim as usize].map(|i| i as usize);
    let uvs = if tex.texcoord == 0 { &g.uv0 } else { &g.uv1 };
    if uvs.is_empty() {
        return None;
    }
    let (a, b, c) = (tex.apply(uvs[i0]), tex.apply(uvs[i1]), tex.apply(uvs[i2]));
    let texels = 0.5 * (b - a).perp_dot(c - a).abs() * t.width as f32 * t.height as f32;
    if texels.is_nan() || texels < TEXELS_PER_CELL * grid_cells() {
        return None;
    }
    let mut weights = vec![0.0f32; GRID.slots()];
    let (mut sum, mut cells) = (0.0f32, 0);
    for (slot, w) in weights.iter_mut().enumerate() {
        if !GRID.valid(slot) {
            continue;
        }
        let [p, q, r] = GRID.corners(slot);
        let centre = (p + q + r) / 3.0;
        let mut lum = 0.0;
        for point in [
            centre,
            0.5 * (centre + p),
            0.5 * (centre + q),
            0.5 * (centre + r),
        ] {
            let hit = surface_point(scene, prim, point.x, point.y);
            lum += 0.25 * luminance(sampled_emission(scene, &hit, hit.ng));
        }
        *w = lum.max(0.0);
        sum += *w;
        cells += 1;
    }
    let mean = sum / cells as f32;
    if !(mean > 0.0 && mean.is_finite()) {
        return None;
    }
    for (slot, w) in weights.iter_mut().enumerate() {
        if GRID.valid(slot) {
            *w += GRID_FLOOR * mean;
        }
    }
    Some((mean, AliasTable::new(&weights)))
}

/// A point chosen on an emitter.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub p: Vec3A,
    /// Geometric normal of an area emitter (front side); zero for point lights.
    pub n: Vec3A,
    pub prim: u32,
    pub b: Vec2,
    /// Area-measure pdf of the point, emitter selection included; for point lights
    /// the selection probability alone (a delta position).
    pub pdf_pos: f32,
    pub delta_pos: bool,
    /// Radiant intensity of a point light (W/sr), the radiance of the environment in
    /// direction `n`; zero for area lights.
    pub intensity: Vec3A,
    pub emitter: u32,
    /// An emitter at infinity: `n` is the unit direction from the scene towards it,
    /// and for the environment `pdf_pos` the solid-angle density of that direction
    /// (selection included).
    pub infinite: bool,
}

/// Textured emitters are sampled in proportion to their radiance, piecewise constant
/// over this grid of sub-triangles (docs/algorithm.md §1).
pub const GRID: TriangleGrid = TriangleGrid { n: 8 };

/// A textured emitter gets a radiance grid when its texture footprint holds at least
/// this many texels per sub-triangle; below, its radiance is close enough to flat.
const TEXELS_PER_CELL: f32 = 4.0;

/// Every sub-triangle keeps at least this share of the mean radiance as its weight,
/// so that radiance the grid's few lookups miss can still be sampled (no zero pdf
/// where there is light).
const GRID_FLOOR: f32 = 0.1;

pub struct Lights {
    pub emitters: Vec<Emitter>,
    /// Per gridded emitter: the alias table over `GRID`'s slots.
    grids: Vec<AliasTable>,
    table: AliasTable,
    /// Triangle id → emitter index (u32::MAX: not an emitter).
    emitter_of_prim: Vec<u32>,
    /// Per emitter, where the scene moves: a moving triangle's vertices at each time
    /// step of the shutter (None for the rest). Empty for a still scene.
    emitter_steps: Vec<Option<Box<[[Vec3; 3]]>>>,
    /// The power of the scene's own emitters and directional lights (W, luminance).
    pub total_power: f64,
    pub environment: Option<Environment>,
    /// The emitter index of the environment.
    environment_emitter: Option<u32>,
    pub disk: SceneDisk,
}

#[inline]
fn luminance(c: Vec3A) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Mean of a texture's texels (colour-space decoded), for power estimates.
fn texture_mean(scene: &Scene, tex: u32) -> Vec3A {
    let t = &scene.textures[tex as usize];
    let (w, h) = (t.width.min(64), t.height.min(64));
    let mut sum = Vec3A::ZERO;
    for y in 0..h {
        for x in 0..w {
            let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
            sum += Vec3A::from(t.lookup(uv).truncate());
        }
    }
    sum / (w * h) as f32
}

impl Lights {
    /// The scene's emitters, without an environment.
    pub fn build(scene: &Scene) -> Lights {
        Lights::with_environment(scene, None)
    }

    /// The scene's emitters and `environment`.
    pub fn with_environment(scene: &Scene, environment: Option<Environment>) -> Lights {
        Lights::with_choice(scene, environment, LightChoice::Half)
    }

    /// The scene's emitters and `environment`, chosen as `choice` says.
    pub fn with_choice(
        scene: &Scene,
        environment: Option<Environment>,
        choice: LightChoice,
    ) -> Lights {
        let g = &scene.geometry;
        let disk = SceneDisk::of(scene);
        let mut emitters = Vec::new();
        let mut power = Vec::new();
        let mut emitter_of_prim = vec![u32::MAX; g.triangle_count()];
        let mut emitter_steps = Vec::new();
        let mut grids = Vec::new();
        let tex_means: Vec<Option<Vec3A>> = scene
            .materials
            .iter()
            .map(|m| m.emissive_tex.map(|t| texture_mean(scene, t.texture)))
            .collect();
        for prim in 0..g.triangle_count() as u32 {
            let mid = g.triangle_material[prim as usize] as usize;
            let m = &scene.materials[mid];
            if !m.is_emissive() {
                continue;
            }
            let [a, b, c] = g.triangle(prim).map(Vec3A::from);
            let area = triangle_area(a, b, c);
            let steps = g
                .motion
                .as_ref()
                .filter(|m| m.moving[prim as usize])
                .map(|m| {
                    (0..m.steps.len())
                        .map(|k| m.triangle_at_step(g, prim, k))
                        .collect::<Box<[_]>>()
                });
            // A moving emitter is chosen by its largest area over the shutter, so that
            // one that grows from nothing is still chosen.
            let largest = steps.as_ref().map_or(area, |s| {
                s.iter()
                    .map(|t| triangle_area(t[0].into(), t[1].into(), t[2].into()))
                    .fold(area, f32::max)
            });
            let sides = if m.double_sided { 2.0 } else { 1.0 };
            let grid_table = radiance_grid(scene, prim);
            let lum = match &grid_table {
                Some((lum, _)) => *lum,
                None => luminance(Vec3A::from(m.emissive) * tex_means[mid].unwrap_or(Vec3A::ONE)),
            };
            let phi = PI * largest * lum * sides;
            if !(phi > 0.0 && phi.is_finite()) {
                continue;
            }
            if g.motion.is_some() {
                emitter_steps.resize(emitters.len(), None);
                emitter_steps.push(steps);
            }
            let grid = grid_table.map(|(_, table)| {
                grids.push(table);
                grids.len() as u32 - 1
            });
            emitter_of_prim[prim as usize] = emitters.len() as u32;
            emitters.push(Emitter::Triangle { prim, area, grid });
            power.push(phi);
        }
        for l in &scene.punctual_lights {
            match l.kind {
                PunctualKind::Point => {
                    let phi = 4.0 * PI * luminance(l.intensity.into());
                    if phi > 0.0 && phi.is_finite() {
                        emitters.push(Emitter::Point {
                            position: l.position.into(),
                            intensity: l.intensity.into(),
                        });
                        power.push(phi);
                    }
                }
                PunctualKind::Spot {
                    inner_cone,
                    outer_cone,
                } => {
                    let outer = outer_cone.clamp(0.0, std::f32::consts::FRAC_PI_2);
                    let cos_outer = outer.cos();
                    // An inner cone at or beyond the outer one is a hard edge.
                    let cos_inner = inner_cone.clamp(0.0, outer).cos().max(cos_outer);
                    let phi =
                        spot_solid_angle(cos_inner, cos_outer) * luminance(l.intensity.into());
                    if phi > 0.0 && phi.is_finite() && l.direction.is_finite() {
                        emitters.push(Emitter::Spot {
                            position: l.position.into(),
                            intensity: l.intensity.into(),
                            frame: Frame::from_normal(l.direction.normalize().into()),
                            cos_inner,
                            cos_outer,
                        });
                        power.push(phi);
                    }
                }
                PunctualKind::Directional => {
                    let phi = PI * disk.radius * disk.radius * luminance(l.intensity.into());
                    if phi > 0.0 && phi.is_finite() && l.direction.is_finite() {
                        emitters.push(Emitter::Directional {
                            irradiance: l.intensity.into(),
                            frame: Frame::from_normal(l.direction.normalize().into()),
                        });
                        power.push(phi);
                    }
                }
            }
        }
        // The scene's own emitters' power (an environment's depends on the disk).
        let total_power = power.iter().map(|&p| p as f64).sum();
        let mut environment_emitter = None;
        if let Some(env) = &environment {
            // The flux an environment sends through the disk, as a directional light's.
            let phi = PI * disk.radius * disk.radius * env.irradiance_scale();
            if phi > 0.0 && phi.is_finite() {
                environment_emitter = Some(emitters.len() as u32);
                emitters.push(Emitter::Environment);
                power.push(phi);
            }
        }
        // Half the choices to each kind when both exist, by power within a kind.
        let infinite: Vec<bool> = emitters.iter().map(Emitter::is_infinite).collect();
        let kind_power = |inf: bool| -> f64 {
            power
                .iter()
                .zip(&infinite)
                .filter(|(_, &i)| i == inf)
                .map(|(&p, _)| p as f64)
                .sum()
        };
        let (finite_total, infinite_total) = (kind_power(false), kind_power(true));
        if choice == LightChoice::Half && finite_total > 0.0 && infinite_total > 0.0 {
            for (p, &inf) in power.iter_mut().zip(&infinite) {
                *p = if inf {
                    (*p as f64 * INFINITE_SHARE as f64 / infinite_total) as f32
                } else {
                    (*p as f64 * (1.0 - INFINITE_SHARE as f64) / finite_total) as f32
                };
            }
        }
        Lights {
            grids,
            table: AliasTable::new(&power),
            emitters,
            emitter_of_prim,
            emitter_steps,
            total_power,
            environment: environment_emitter.and(environment),
            environment_emitter,
            disk,
        }
    }

    /// Emitter `k`'s triangle at the sample's time, if it moves.
    #[inline]
    fn moving_triangle_now(&self, k: usize) -> Option<[Vec3A; 3]> {
        let steps = self.emitter_steps.get(k)?.as_ref()?;
        let (s, f) = motion::segment(steps.len(), motion::sample_time());
        Some([0, 1, 2].map(|i| Vec3A::from(steps[s][i].lerp(steps[s + 1][i], f))))
    }

    /// Emitter `k`'s triangle (world triangle `prim`) at the sample's time.
    #[inline]
    fn triangle_now(&self, scene: &Scene, k: usize, prim: u32) -> [Vec3A; 3] {
        self.moving_triangle_now(k)
            .unwrap_or_else(|| scene.geometry.triangle(prim).map(Vec3A::from))
    }

    /// Emitter `k`'s area (`area` where it does not move) at the sample's time.
    #[inline]
    fn area_now(&self, k: usize, area: f32) -> f32 {
        self.moving_triangle_now(k)
            .map_or(area, |[a, b, c]| triangle_area(a, b, c))
    }

    /// The probability that `sample` chooses emitter `k`.
    pub fn pmf(&self, k: u32) -> f32 {
        self.table.pmf(k as usize)
    }

    /// The environment's emitter index, if the scene has one that emits.
    pub fn environment_emitter(&self) -> Option<u32> {
        self.environment_emitter
    }

    /// Radiance from the environment in direction `d` (zero without one).
    pub fn environment_radiance(&self, d: Vec3A) -> Vec3A {
        self.environment
            .as_ref()
            .map_or(Vec3A::ZERO, |e| e.radiance(d))
    }

    /// The solid-angle density with which `sample` picks direction `d` of the
    /// environment, its selection included.
    pub fn pdf_environment(&self, d: Vec3A) -> f32 {
        match (&self.environment, self.environment_emitter) {
            (Some(e), Some(k)) => self.pmf(k) * e.pdf(d),
            _ => 0.0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }

    pub fn is_emitter(&self, prim: u32) -> bool {
        self.emitter_of_prim[prim as usize] != u32::MAX
    }

    /// Whether triangle `prim` of placement `inst` is an emitter (instances never
    /// are: `scene::Instancing`). Scalars rather than the hit, so that callers holding
    /// a hit by value need not store it.
    #[inline]
    pub fn is_emitter_in(&self, inst: u32, prim: u32) -> bool {
        inst == crate::accel::NO_INSTANCE && self.is_emitter(prim)
    }

    /// `pdf_pos` of triangle `prim` of placement `inst`: zero off the emitters.
    #[inline]
    pub fn pdf_pos_in(&self, inst: u32, prim: u32, b: Vec2) -> f32 {
        if inst == crate::accel::NO_INSTANCE {
            self.pdf_pos(prim, b)
        } else {
            0.0
        }
    }

    /// Chooses an emitter by power and a point on it.
    pub fn sample(&self, scene: &Scene, u_select: f32, u: Vec2) -> Option<LightSample> {
        let (k, pmf) = self.table.sample(u_select)?;
        Some(match self.emitters[k] {
            Emitter::Triangle { prim, area, grid } => {
                let (b1, b2, pdf_pos) = match grid {
                    None => {
                        let (b1, b2) = uniform_triangle(u);
                        (b1, b2, pmf / self.area_now(k, area))
                    }
                    Some(gi) => {
                        let table = &self.grids[gi as usize];
                        let (slot, _, ux) = table.sample_remap(u.x)?;
                        let b = GRID.sample(slot, Vec2::new(ux, u.y));
                        // The density of the slot the point falls in, as `pdf_pos`
                        // finds it: a point rounded onto a neighbour's side of an edge
                        // gets the same density from every strategy.
                        (b.x, b.y, self.pdf_pos(prim, b))
                    }
                };
                let [p0, p1, p2] = self.triangle_now(scene, k, prim);
                LightSample {
                    p: (1.0 - b1 - b2) * p0 + b1 * p1 + b2 * p2,
                    n: crate::shading::face_normal(p0, p1, p2),
                    prim,
                    b: Vec2::new(b1, b2),
                    pdf_pos,
                    delta_pos: false,
                    intensity: Vec3A::ZERO,
                    emitter: k as u32,
                    infinite: false,
                }
            }
            Emitter::Point {
                position,
                intensity,
            }
            | Emitter::Spot {
                position,
                intensity,
                ..
            } => LightSample {
                p: position,
                n: Vec3A::ZERO,
                prim: u32::MAX,
                b: Vec2::ZERO,
                pdf_pos: pmf,
                delta_pos: true,
                intensity,
                emitter: k as u32,
                infinite: false,
            },
            Emitter::Directional { irradiance, frame } => {
                // A point of the start disk; next-event estimation moves it behind
                // the point it lights (`SceneDisk::far_point`).
                LightSample {
                    p: self.disk.origin(frame.n, u),
                    n: -frame.n,
                    prim: u32::MAX,
                    b: Vec2::ZERO,
                    pdf_pos: pmf,
                    delta_pos: true,
                    intensity: irradiance,
                    emitter: k as u32,
                    infinite: true,
                }
            }
            Emitter::Environment => {
                // A direction; the light walk chooses its start on the disk, and
                // next-event estimation a point beyond the scene in it.
                let (d, radiance, pdf) = self.environment.as_ref()?.sample(u)?;
                LightSample {
                    p: self.disk.far_point(self.disk.centre, d),
                    n: d,
                    prim: u32::MAX,
                    b: Vec2::ZERO,
                    pdf_pos: pmf * pdf,
                    delta_pos: false,
                    intensity: radiance,
                    emitter: k as u32,
                    infinite: true,
                }
            }
        })
    }

    /// Radiant intensity (W/sr) of punctual emitter `k` in the unit direction `w`
    /// leaving it.
    pub fn punctual_intensity(&self, k: u32, w: Vec3A) -> Vec3A {
        match &self.emitters[k as usize] {
            Emitter::Point { intensity, .. } => *intensity,
            Emitter::Spot {
                intensity,
                frame,
                cos_inner,
                cos_outer,
                ..
            } => *intensity * spot_falloff(frame.n.dot(w), *cos_inner, *cos_outer),
            // A delta direction: every direction the walks use is its own.
            Emitter::Directional { irradiance, .. } => *irradiance,
            Emitter::Triangle { .. } | Emitter::Environment => Vec3A::ZERO,
        }
    }

    /// Samples the direction a light walk leaves punctual emitter `k` in: uniform
    /// over the sphere for points, over the outer cone for spots. Returns the
    /// direction and its solid-angle pdf.
    pub fn sample_punctual_dir(&self, k: u32, u: Vec2) -> (Vec3A, f32) {
        match &self.emitters[k as usize] {
            Emitter::Spot {
                frame, cos_outer, ..
            } => {
                let local = crate::sampling::uniform_cone(u, *cos_outer);
                (
                    frame.to_world(local),
                    crate::sampling::uniform_cone_pdf(*cos_outer),
                )
            }
            Emitter::Directional { frame, .. } => (frame.n, self.disk.pdf()),
            _ => (
                crate::sampling::uniform_sphere(u),
                crate::sampling::UNIFORM_SPHERE_PDF,
            ),
        }
    }

    /// The pdf of `sample_punctual_dir` producing `w`.
    pub fn punctual_pdf_dir(&self, k: u32, w: Vec3A) -> f32 {
        match &self.emitters[k as usize] {
            Emitter::Spot {
                frame, cos_outer, ..
            } => {
                if frame.n.dot(w) >= *cos_outer {
                    crate::sampling::uniform_cone_pdf(*cos_outer)
                } else {
                    0.0
                }
            }
            Emitter::Directional { .. } => self.disk.pdf(),
            _ => crate::sampling::UNIFORM_SPHERE_PDF,
        }
    }

    /// Area pdf with which `sample` picks the point at barycentrics `b` of emissive
    /// triangle `prim`.
    pub fn pdf_pos(&self, prim: u32, b: Vec2) -> f32 {
        let k = self.emitter_of_prim[prim as usize];
        if k == u32::MAX {
            return 0.0;
        }
        match self.emitters[k as usize] {
            Emitter::Triangle {
                area, grid: None, ..
            } => self.table.pmf(k as usize) / self.area_now(k as usize, area),
            Emitter::Triangle {
                area,
                grid: Some(gi),
                ..
            } => {
                let pmf_slot = self.grids[gi as usize].pmf(GRID.slot_of(b));
                let area = self.area_now(k as usize, area);
                self.table.pmf(k as usize) * pmf_slot * grid_cells() / area
            }
            Emitter::Point { .. }
            | Emitter::Spot { .. }
            | Emitter::Directional { .. }
            | Emitter::Environment => 0.0,
        }
    }

    /// Radiance leaving a sampled light point towards `w`.
    pub fn radiance(&self, scene: &Scene, s: &LightSample, w: Vec3A) -> Vec3A {
        if s.delta_pos || s.infinite {
            return Vec3A::ZERO;
        }
        let m = scene.material_of(s.prim);
        if m.emits_uniformly() {
            // No need to interpolate the surface point's attributes.
            return if m.double_sided || w.dot(s.n) > 0.0 {
                m.emissive.into()
            } else {
                Vec3A::ZERO
            };
        }
        let hit = surface_point(scene, s.prim, s.b.x, s.b.y);
        sampled_emission(scene, &hit, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shading::{coverage, light_sample_point};
    use glam::Vec3A;

    /// A light point as next-event estimation builds it gives the same emission,
    /// coverage, position, normal, scale and identity as the full surface point, on
    /// every emitter triangle of the shipped scenes and of corpus files with emissive
    /// textures, emission strength, alpha blending and masks; where emission or alpha
    /// vary it is the full point.
    #[test]
    fn light_sample_points_read_as_surface_points() {
        let files = crate::scene::shipped_scenes_and_corpus(&[
            "01_principled_material",
            "22_factors",
            "11_factors_and_textures",
            "09_texture_transform",
            "01_alpha_blend",
            "01_alpha_mask",
        ]);
        let (mut uniform, mut varying) = (0, 0);
        for file in files {
            let scene = crate::scene::load(&file, &Default::default()).unwrap();
            let lights = Lights::build(&scene);
            for prim in 0..scene.geometry.indices.len() as u32 {
                let m = &scene.materials[scene.geometry.triangle_material[prim as usize] as usize];
                if !lights.is_emitter(prim) && !m.is_emissive() {
                    continue;
                }
                for (b1, b2) in [(0.2, 0.3), (0.7, 0.1), (1.0 / 3.0, 1.0 / 3.0), (0.0, 0.999)] {
                    let want = surface_point(&scene, prim, b1, b2);
                    let got = light_sample_point(&scene, prim, b1, b2);
                    let what = format!("{} triangle {prim}", file.display());
                    assert_eq!(got.p, want.p, "{what}");
                    assert_eq!(got.ng, want.ng, "{what}");
                    assert_eq!(got.scale, want.scale, "{what}");
                    assert_eq!(
                        (got.prim, got.b, got.material),
                        (want.prim, want.b, want.material),
                        "{what}"
                    );
                    for wo in [want.ng, -want.ng, (want.ng + Vec3A::X).normalize_or_zero()] {
                        assert_eq!(
                            sampled_emission(&scene, &got, wo),
                            sampled_emission(&scene, &want, wo),
                            "{what}"
                        );
                    }
                    assert_eq!(coverage(&scene, &got), coverage(&scene, &want), "{what}");
                    if m.emits_uniformly() {
                        uniform += 1;
                    } else {
                        assert_eq!(format!("{got:?}"), format!("{want:?}"), "{what}");
                        varying += 1;
                    }
                }
            }
        }
        assert!(uniform > 100 && varying > 10, "{uniform} {varying}");
    }
}
