//! The scene model: plain data addressed by integer ids (see ARCHITECTURE.md).
//!
//! Meshes and instances keep the file's structure for reporting; the renderer works on
//! [`Geometry`], instances' triangles copied into world space (faster per ray, see
//! `accel/bvh.rs`), and on [`InstancedGeometry`] for meshes placed so many times that
//! copies would not fit: those are kept once in object space and instanced in the
//! acceleration structure (`Instancing` decides which).

mod accessor;
pub mod animation;
mod draco;
pub mod environment;
mod gltf_loader;
mod ktx2;
mod meshopt;
pub mod motion;
mod skinning;
mod tangents;
pub mod texture;

pub use gltf_loader::{has_animations, load, load_bytes, AnimationChoice, LoadOptions, PoseChoice};
pub use texture::{Texture, TextureRef, Wrap};

use glam::{Mat4, Vec2, Vec3, Vec4};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlphaMode {
    Opaque,
    Mask,
    Blend,
}

/// A material with every parameter docs/scenes.md names, factors already combined
/// (for example `emissive` is `emissiveFactor × emissiveStrength`).
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub base_color: Vec4,
    pub base_color_tex: Option<TextureRef>,
    pub metallic: f32,
    pub roughness: f32,
    /// Metallic in B, roughness in G (glTF convention).
    pub metallic_roughness_tex: Option<TextureRef>,
    pub normal_tex: Option<TextureRef>,
    pub normal_scale: f32,
    /// Kept for reporting; light transport computes occlusion itself.
    pub occlusion_tex: Option<TextureRef>,
    pub emissive: Vec3,
    pub emissive_tex: Option<TextureRef>,
    pub alpha_mode: AlphaMode,
    pub alpha_cutoff: f32,
    pub double_sided: bool,
    pub ior: f32,
    pub specular: f32,
    pub specular_tex: Option<TextureRef>,
    pub specular_color: Vec3,
    pub specular_color_tex: Option<TextureRef>,
    pub transmission: f32,
    pub transmission_tex: Option<TextureRef>,
    /// `KHR_materials_volume`: > 0 means the mesh bounds a refracting solid.
    pub thickness: f32,
    pub thickness_tex: Option<TextureRef>,
    pub attenuation_color: Vec3,
    pub attenuation_distance: f32,
    /// `KHR_materials_sheen`: colour in RGB (sRGB texture), roughness in A.
    pub sheen_color: Vec3,
    pub sheen_color_tex: Option<TextureRef>,
    pub sheen_roughness: f32,
    pub sheen_roughness_tex: Option<TextureRef>,
    /// `KHR_materials_clearcoat`: weight in R, roughness in G.
    pub clearcoat: f32,
    pub clearcoat_tex: Option<TextureRef>,
    pub clearcoat_roughness: f32,
    pub clearcoat_roughness_tex: Option<TextureRef>,
    /// The coat's own normal map (tangent space, like `normal_tex`) and its scale.
    pub clearcoat_normal_tex: Option<TextureRef>,
    pub clearcoat_normal_scale: f32,
}

impl Material {
    /// Whether some point of it can scatter by a delta lobe (a mirror, smooth glass):
    /// its roughness can fall below the delta threshold (the factor does, or a texture
    /// scales it) and it has a specular, metallic or transmitting part; or its clear
    /// coat can be that smooth.
    pub fn may_be_delta(&self) -> bool {
        let can_be_smooth = self.roughness * self.roughness < crate::bsdf::DELTA_ALPHA
            || self.metallic_roughness_tex.is_some();
        let coat_can_be_smooth = self.clearcoat_roughness * self.clearcoat_roughness
            < crate::bsdf::DELTA_ALPHA
            || self.clearcoat_roughness_tex.is_some();
        (can_be_smooth && (self.metallic > 0.0 || self.specular > 0.0 || self.transmission > 0.0))
            || (coat_can_be_smooth && self.clearcoat > 0.0)
    }
}

impl Default for Material {
    /// The glTF default material.
    fn default() -> Self {
        Material {
            name: "default".into(),
            base_color: Vec4::ONE,
            base_color_tex: None,
            metallic: 1.0,
            roughness: 1.0,
            metallic_roughness_tex: None,
            normal_tex: None,
            normal_scale: 1.0,
            occlusion_tex: None,
            emissive: Vec3::ZERO,
            emissive_tex: None,
            alpha_mode: AlphaMode::Opaque,
            alpha_cutoff: 0.5,
            double_sided: false,
            ior: 1.5,
            specular: 1.0,
            specular_tex: None,
            specular_color: Vec3::ONE,
            specular_color_tex: None,
            transmission: 0.0,
            transmission_tex: None,
            thickness: 0.0,
            thickness_tex: None,
            attenuation_color: Vec3::ONE,
            attenuation_distance: f32::INFINITY,
            sheen_color: Vec3::ZERO,
            sheen_color_tex: None,
            sheen_roughness: 0.0,
            sheen_roughness_tex: None,
            clearcoat: 0.0,
            clearcoat_tex: None,
            clearcoat_roughness: 0.0,
            clearcoat_roughness_tex: None,
            clearcoat_normal_tex: None,
            clearcoat_normal_scale: 1.0,
        }
    }
}

impl Material {
    /// Whether what a light point of this material emits, and how much of it is
    /// there (coverage), is the same everywhere on it: no emissive texture, opaque.
    pub fn emits_uniformly(&self) -> bool {
        self.emissive_tex.is_none() && self.alpha_mode == AlphaMode::Opaque
    }

    pub fn is_emissive(&self) -> bool {
        self.emissive.max_element() > 0.0
    }

    /// The absorption coefficient (per unit of length) inside the volume this material
    /// bounds (`KHR_materials_volume`): light keeps `attenuationColor` of itself over
    /// `attenuationDistance`, so σ = −ln(colour) / distance per channel. Zero for thin
    /// walls and clear volumes.
    pub fn absorption(&self) -> Vec3 {
        if self.thickness <= 0.0
            || !(self.attenuation_distance > 0.0 && self.attenuation_distance.is_finite())
        {
            return Vec3::ZERO;
        }
        let c = self.attenuation_color.clamp(Vec3::splat(1e-30), Vec3::ONE);
        Vec3::new(-c.x.ln(), -c.y.ln(), -c.z.ln()) / self.attenuation_distance
    }

    /// A coarse classification for `halfway info`.
    pub fn kind(&self) -> &'static str {
        if self.transmission > 0.0 {
            if self.thickness > 0.0 {
                "glass (volume)"
            } else {
                "glass (thin)"
            }
        } else if self.metallic >= 1.0 && self.roughness == 0.0 {
            "mirror"
        } else if self.metallic > 0.0 {
            "metal"
        } else if self.specular == 0.0 {
            "lambertian"
        } else if self.roughness == 0.0 {
            "smooth dielectric"
        } else {
            "glossy dielectric"
        }
    }
}

impl Mesh {
    /// Whether some triangle has an emitting material (such meshes are copied, never
    /// instanced: light sampling chooses among world triangles).
    pub fn emits(&self, materials: &[Material]) -> bool {
        self.triangle_material
            .iter()
            .any(|&k| materials.get(k as usize).is_some_and(Material::is_emissive))
    }
}

/// One mesh in object space: the concatenation of its primitives.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Present for all vertices or none (then triangles are flat-shaded).
    pub normals: Option<Vec<Vec3>>,
    pub tangents: Option<Vec<Vec4>>,
    pub uv0: Option<Vec<Vec2>>,
    pub uv1: Option<Vec<Vec2>>,
    pub colors: Option<Vec<Vec4>>,
    pub indices: Vec<[u32; 3]>,
    pub triangle_material: Vec<u32>,
    /// Per triangle: whether its vertices carry normals (primitives may differ).
    pub triangle_smooth: Vec<bool>,
}

#[derive(Clone, Debug)]
pub struct Instance {
    pub mesh: u32,
    pub node_name: String,
    pub transform: Mat4,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualKind {
    Point,
    Spot { inner_cone: f32, outer_cone: f32 },
    Directional,
}

/// `KHR_lights_punctual`: `intensity` is colour × intensity, in W/sr (point, spot) or
/// W/m² (directional).
#[derive(Clone, Debug)]
pub struct PunctualLight {
    pub name: String,
    pub kind: PunctualKind,
    pub position: Vec3,
    /// Direction the light points to (node −Z), unit length.
    pub direction: Vec3,
    pub intensity: Vec3,
    pub range: Option<f32>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    Perspective { yfov: f32, aspect: Option<f32> },
    Orthographic { xmag: f32, ymag: f32 },
}

#[derive(Clone, Debug)]
pub struct CameraDesc {
    pub name: String,
    pub projection: Projection,
    /// Camera to world; the camera looks down local −Z with +Y up.
    pub transform: Mat4,
}

/// World-space triangles: what rays are shot at and what shading reads. Vectors are
/// stored as compact `Vec3` (12 bytes); shading converts what it reads to the `Vec3A`
/// the renderer computes with.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub tangents: Vec<Vec4>,
    pub uv0: Vec<Vec2>,
    pub uv1: Vec<Vec2>,
    pub colors: Vec<Vec4>,
    pub indices: Vec<[u32; 3]>,
    pub triangle_material: Vec<u32>,
    pub triangle_smooth: Vec<bool>,
    pub has_uv1: bool,
    pub has_colors: bool,
    pub has_tangents: bool,
    /// The vertices over the shutter, where something moves (`--shutter`); the arrays
    /// above then hold the first step.
    pub motion: Option<Box<motion::Motion>>,
}

impl Geometry {
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    #[inline]
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        let [a, b, c] = self.indices[prim as usize];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The box of every vertex, at every time step where the geometry moves.
    pub fn bounds(&self) -> Bounds {
        let mut b = Bounds::EMPTY;
        for p in &self.positions {
            b.grow(*p);
        }
        match &self.motion {
            Some(m) => b.union(&m.bounds()),
            None => b,
        }
    }
}

/// `accel::Hit::inst` and `SurfaceHit::inst` of a triangle that is not in an instance.
pub const NO_INSTANCE: u32 = u32::MAX;

/// Meshes instanced in the acceleration structure rather than copied: each prototype
/// is one mesh's triangles in object space (a `Geometry` of its own), each placement
/// one instance of it. A hit on one names the placement (`Hit::inst`) and the
/// prototype's triangle.
#[derive(Clone, Debug, Default)]
pub struct InstancedGeometry {
    pub prototypes: Vec<Geometry>,
    /// The scene mesh each prototype is.
    pub prototype_mesh: Vec<u32>,
    pub placements: Vec<Placement>,
}

/// One instance of a prototype: object to world, its inverse, the normals' matrix
/// (inverse transpose) and whether it mirrors (negative determinant).
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    pub prototype: u32,
    pub to_world: Mat4,
    pub to_object: Mat4,
    pub normal_to_world: glam::Mat3,
    pub mirror: bool,
}

impl Placement {
    /// None where the transform cannot be inverted (such an instance is copied).
    pub fn new(prototype: u32, to_world: Mat4) -> Option<Placement> {
        let m3 = glam::Mat3::from_mat4(to_world);
        let det = m3.determinant();
        let to_object = to_world.inverse();
        (det != 0.0 && det.is_finite() && to_object.is_finite()).then(|| Placement {
            prototype,
            to_world,
            to_object,
            normal_to_world: m3.inverse().transpose(),
            mirror: det < 0.0,
        })
    }
}

impl InstancedGeometry {
    pub fn is_empty(&self) -> bool {
        self.placements.is_empty()
    }

    /// Triangles the placements put in the world (not stored: counted).
    pub fn world_triangle_count(&self) -> u64 {
        self.placements
            .iter()
            .map(|p| self.prototypes[p.prototype as usize].triangle_count() as u64)
            .sum()
    }

    /// Vertices the placements put in the world.
    pub fn world_vertex_count(&self) -> u64 {
        self.placements
            .iter()
            .map(|p| self.prototypes[p.prototype as usize].positions.len() as u64)
            .sum()
    }

    /// World-space bounds: each prototype's box corners through each placement.
    pub fn bounds(&self) -> Bounds {
        let boxes: Vec<Bounds> = self.prototypes.iter().map(Geometry::bounds).collect();
        let mut b = Bounds::EMPTY;
        for p in &self.placements {
            b = b.union(&boxes[p.prototype as usize].transformed(&p.to_world));
        }
        b
    }

    /// What the prototypes and placements take in memory.
    pub fn memory_bytes(&self) -> u64 {
        let per_vertex = 12 + 12 + 16 + 8 + 8 + 16;
        let protos: u64 = self
            .prototypes
            .iter()
            .map(|g| g.positions.len() as u64 * per_vertex + g.triangle_count() as u64 * 17)
            .sum();
        protos + (self.placements.len() * std::mem::size_of::<Placement>()) as u64
    }
}

/// Which instanced meshes stay instances in the acceleration structure rather than
/// being copied into world space (`--instancing`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Instancing {
    /// Instance a mesh when its copies would make at least `AUTO_INSTANCE_TRIANGLES`
    /// triangles; copy the rest (faster per ray).
    #[default]
    Auto,
    /// Copy every instance.
    Copy,
    /// Instance every mesh placed more than once.
    Accel,
}

/// `Instancing::Auto`'s threshold: copies of one mesh of a million triangles or more
/// (about 150 MB with the BVH) are instanced instead.
pub const AUTO_INSTANCE_TRIANGLES: u64 = 1_000_000;

impl Instancing {
    /// Whether `mesh`'s instances (`count` of them, with `emissive` saying whether it
    /// has an emitting material) are kept as instances. Emitters are always copied:
    /// light sampling chooses among world-space triangles.
    pub fn instances(self, mesh: &Mesh, count: u64, emissive: bool) -> bool {
        if emissive || count < 2 {
            return false;
        }
        match self {
            Instancing::Copy => false,
            Instancing::Accel => true,
            Instancing::Auto => count * mesh.indices.len() as u64 >= AUTO_INSTANCE_TRIANGLES,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Bounds {
    pub const EMPTY: Bounds = Bounds {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };
    #[inline]
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    #[inline]
    pub fn union(&self, o: &Bounds) -> Bounds {
        Bounds {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }
    /// The box around this one's corners through `m`.
    pub fn transformed(&self, m: &Mat4) -> Bounds {
        let mut b = Bounds::EMPTY;
        if self.is_empty() {
            return b;
        }
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 {
                    self.min.x
                } else {
                    self.max.x
                },
                if corner & 2 == 0 {
                    self.min.y
                } else {
                    self.max.y
                },
                if corner & 4 == 0 {
                    self.min.z
                } else {
                    self.max.z
                },
            );
            b.grow(m.transform_point3(p));
        }
        b
    }
    #[inline]
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
}

#[derive(Clone, Debug, Default)]
pub struct LoadStats {
    pub degenerate_triangles: usize,
    pub skipped_primitives: usize,
    /// Meshes posed by a skin (one per skinned node).
    pub skinned_meshes: usize,
    /// Meshes shown with nonzero morph weights (one per distinct set of weights).
    pub morphed_meshes: usize,
    /// Nodes with `EXT_mesh_gpu_instancing`, and the instances they make.
    pub gpu_instanced_nodes: usize,
    pub gpu_instances: usize,
    /// Buffer views decoded from meshopt compression.
    pub meshopt_views: usize,
    /// Primitives decoded from Draco streams.
    pub draco_primitives: usize,
    /// Images decoded from KTX2 (Basis Universal) and from WebP.
    pub ktx2_images: usize,
    pub webp_images: usize,
    pub load_time: Duration,
}

/// An animation of the file, for `info`.
#[derive(Clone, Debug)]
pub struct AnimationSummary {
    pub name: String,
    /// The time span its keyframes cover, in seconds.
    pub start: f64,
    pub end: f64,
    pub channels: usize,
    /// Why it cannot be sampled, where it cannot.
    pub error: Option<String>,
}

#[derive(Clone, Debug)]
pub struct Scene {
    pub source: PathBuf,
    pub meshes: Vec<Mesh>,
    pub instances: Vec<Instance>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub punctual_lights: Vec<PunctualLight>,
    pub cameras: Vec<CameraDesc>,
    pub geometry: Geometry,
    /// Meshes instanced in the acceleration structure instead of copied into `geometry`.
    pub instanced: InstancedGeometry,
    /// Where the file's origin moved: world coordinates here are the file's minus this
    /// (nonzero only for scenes far from the origin, see the loader's `recentre`).
    pub world_offset: glam::DVec3,
    pub extensions_used: Vec<String>,
    /// Every animation the file has, whether or not it posed the scene.
    pub animations: Vec<AnimationSummary>,
    /// The frame the scene is posed in, in words (`None`: the file's own pose).
    pub pose: Option<String>,
    pub warnings: Vec<String>,
    pub stats: LoadStats,
    /// The reflection model the materials are rendered with (`--brdf`); glTF's own
    /// unless asked otherwise.
    pub brdf: crate::bsdf::BrdfModel,
    /// SHA-256 over every byte the scene was read from (the file and each external
    /// buffer and image); zero for a scene built by hand.
    pub content_digest: [u8; 32],
}

impl Scene {
    /// The material of triangle `prim`.
    #[inline]
    pub fn material_of(&self, prim: u32) -> &Material {
        &self.materials[self.geometry.triangle_material[prim as usize] as usize]
    }

    /// Whether any triangle's material may scatter by a delta lobe.
    pub fn has_delta_surfaces(&self) -> bool {
        let mut seen = vec![false; self.materials.len()];
        let instanced = self.instanced.prototypes.iter();
        for g in std::iter::once(&self.geometry).chain(instanced) {
            for &m in &g.triangle_material {
                seen[m as usize] = true;
            }
        }
        self.materials
            .iter()
            .zip(seen)
            .any(|(m, used)| used && m.may_be_delta())
    }

    /// An empty scene to build by hand (tests, generated scenes).
    pub fn empty(source: impl Into<PathBuf>) -> Scene {
        Scene {
            source: source.into(),
            meshes: Vec::new(),
            instances: Vec::new(),
            materials: Vec::new(),
            textures: Vec::new(),
            punctual_lights: Vec::new(),
            cameras: Vec::new(),
            geometry: Geometry::default(),
            instanced: InstancedGeometry::default(),
            world_offset: glam::DVec3::ZERO,
            extensions_used: Vec::new(),
            animations: Vec::new(),
            pose: None,
            warnings: Vec::new(),
            stats: LoadStats::default(),
            brdf: crate::bsdf::BrdfModel::Gltf,
            content_digest: [0; 32],
        }
    }

    /// Adds a mesh and one instance of it, and re-flattens the world geometry.
    pub fn add_mesh_instance(&mut self, mesh: Mesh, transform: Mat4) {
        let id = self.meshes.len() as u32;
        self.instances.push(Instance {
            mesh: id,
            node_name: mesh.name.clone(),
            transform,
        });
        self.meshes.push(mesh);
        self.geometry = flatten(&self.meshes, &self.instances);
    }

    /// Triangles in the world: the copied ones and those the placements make.
    pub fn triangle_count(&self) -> usize {
        self.geometry.triangle_count() + self.instanced.world_triangle_count() as usize
    }

    /// Whether the world geometry moves during the shutter.
    #[inline]
    pub fn has_motion(&self) -> bool {
        self.geometry.motion.is_some()
    }

    /// World-space bounds of everything rays can hit.
    pub fn bounds(&self) -> Bounds {
        self.geometry.bounds().union(&self.instanced.bounds())
    }
}

/// Per mesh: whether `policy` keeps its instances as instances.
pub fn instanced_meshes(
    meshes: &[Mesh],
    instances: &[Instance],
    materials: &[Material],
    policy: Instancing,
) -> Vec<bool> {
    let mut count = vec![0u64; meshes.len()];
    for i in instances {
        count[i.mesh as usize] += 1;
    }
    meshes
        .iter()
        .zip(&count)
        .map(|(m, &n)| policy.instances(m, n, m.emits(materials)))
        .collect()
}

/// Splits the instances into those copied into world space (`flatten`ed) and those
/// kept as placements of prototypes, as `policy` decides per mesh.
pub fn split_instances(
    meshes: &[Mesh],
    instances: &[Instance],
    materials: &[Material],
    policy: Instancing,
) -> (Geometry, InstancedGeometry) {
    let keep = instanced_meshes(meshes, instances, materials, policy);
    let mut out = InstancedGeometry::default();
    let mut prototype_of = vec![u32::MAX; meshes.len()];
    let mut copied = Vec::new();
    for inst in instances {
        let mesh = inst.mesh as usize;
        if !keep[mesh] {
            copied.push(inst.clone());
            continue;
        }
        if prototype_of[mesh] == u32::MAX {
            prototype_of[mesh] = out.prototypes.len() as u32;
            let identity = Instance {
                mesh: 0,
                node_name: String::new(),
                transform: Mat4::IDENTITY,
            };
            out.prototypes
                .push(flatten(std::slice::from_ref(&meshes[mesh]), &[identity]));
            out.prototype_mesh.push(inst.mesh);
        }
        match Placement::new(prototype_of[mesh], inst.transform) {
            Some(p) => out.placements.push(p),
            None => copied.push(inst.clone()),
        }
    }
    (flatten(meshes, &copied), out)
}

/// Transforms every instance into world space. A mirroring transform (negative
/// determinant) swaps the winding so the geometric normal keeps pointing to the front.
pub fn flatten(meshes: &[Mesh], instances: &[Instance]) -> Geometry {
    let mut g = Geometry {
        has_uv1: meshes.iter().any(|m| m.uv1.is_some()),
        has_colors: meshes.iter().any(|m| m.colors.is_some()),
        has_tangents: meshes.iter().any(|m| m.tangents.is_some()),
        ..Default::default()
    };
    for inst in instances {
        let mesh = &meshes[inst.mesh as usize];
        let base = g.positions.len() as u32;
        let m = inst.transform;
        let nm = glam::Mat3::from_mat4(m).inverse().transpose();
        let mirror = glam::Mat3::from_mat4(m).determinant() < 0.0;
        for (i, p) in mesh.positions.iter().enumerate() {
            g.positions.push(m.transform_point3(*p));
            let n = mesh
                .normals
                .as_ref()
                .map(|n| (nm * n[i]).normalize_or_zero())
                .unwrap_or(Vec3::ZERO);
            g.normals.push(n);
            let t = mesh.tangents.as_ref().map(|t| t[i]).unwrap_or(Vec4::ZERO);
            let txyz = (glam::Mat3::from_mat4(m) * t.truncate()).normalize_or_zero();
            let w = if mirror { -t.w } else { t.w };
            g.tangents.push(txyz.extend(w));
            g.uv0
                .push(mesh.uv0.as_ref().map(|u| u[i]).unwrap_or(Vec2::ZERO));
            if g.has_uv1 {
                g.uv1
                    .push(mesh.uv1.as_ref().map(|u| u[i]).unwrap_or(Vec2::ZERO));
            }
            if g.has_colors {
                g.colors
                    .push(mesh.colors.as_ref().map(|c| c[i]).unwrap_or(Vec4::ONE));
            }
        }
        for (t, idx) in mesh.indices.iter().enumerate() {
            let [a, b, c] = *idx;
            g.indices.push(if mirror {
                [a + base, c + base, b + base]
            } else {
                [a + base, b + base, c + base]
            });
            g.triangle_material.push(mesh.triangle_material[t]);
            g.triangle_smooth.push(mesh.triangle_smooth[t]);
        }
    }
    g
}

/// Every shipped scene's glTF, and the named files of the Blender corpus.
#[cfg(test)]
pub(crate) fn shipped_scenes_and_corpus(names: &[&str]) -> Vec<std::path::PathBuf> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let corpus = root.join("tests/corpus/blender-roundtrip");
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(root.join("scenes"))
        .unwrap()
        .map(|e| {
            let dir = e.unwrap().path();
            let name = dir.file_name().unwrap().to_str().unwrap().to_owned();
            dir.join(format!("{name}.gltf"))
        })
        .filter(|p| p.exists())
        .collect();
    files.extend(
        names
            .iter()
            .map(|n| corpus.join(n).join(format!("{n}.gltf"))),
    );
    files
}
