//! The scene model: plain data addressed by integer ids (see ARCHITECTURE.md).
//!
//! Meshes and instances keep the file's structure for reporting; the renderer works on
//! [`Geometry`], every instance's triangles flattened into world space (see `accel/bvh.rs`
//! for why flattening rather than a two-level structure).

mod accessor;
pub mod animation;
mod draco;
pub mod environment;
mod gltf_loader;
mod ktx2;
mod meshopt;
mod skinning;
mod tangents;
pub mod texture;

pub use gltf_loader::{load, load_bytes, AnimationChoice, LoadOptions, PoseChoice};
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

    pub fn bounds(&self) -> Bounds {
        let mut b = Bounds::EMPTY;
        for p in &self.positions {
            b.grow(*p);
        }
        b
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
        for &m in &self.geometry.triangle_material {
            seen[m as usize] = true;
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

    pub fn triangle_count(&self) -> usize {
        self.geometry.triangle_count()
    }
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
