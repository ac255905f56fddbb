//! glTF 2.0 → [`Scene`]. The `gltf` crate parses and validates the JSON; buffers,
//! images and accessors are read here, with every size checked before it is used.

use std::collections::{BTreeSet, HashMap};
use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use glam::{DMat4, DQuat, DVec3, Mat4, Vec2, Vec3, Vec4};
use gltf::accessor::Dimensions;

use super::accessor::Buffers;
use super::animation::{self, NodePose};
use super::draco;
use super::meshopt;
use super::skinning;
use super::texture::{texture_transform, Texture, TextureRef, Wrap};
use super::{
    instanced_meshes, split_instances, AlphaMode, AnimationSummary, Bounds, CameraDesc, Instance,
    Instancing, LoadStats, Material, Mesh, Projection, PunctualKind, PunctualLight, Scene,
};
use crate::error::LoadError;

/// Extensions whose meaning halfway implements (a file may require them).
pub const IMPLEMENTED_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_texture_transform",
    "KHR_mesh_quantization",
    // Variants only select alternative materials; the default mapping is the scene.
    "KHR_materials_variants",
    "KHR_materials_sheen",
    "KHR_materials_clearcoat",
    "EXT_mesh_gpu_instancing",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
    "EXT_texture_webp",
    "KHR_texture_basisu",
    "KHR_draco_mesh_compression",
];

#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Allow buffer and image URIs that resolve outside the scene file's folder.
    pub allow_outside_uris: bool,
    /// The animation frame to pose the scene in; `None`: the pose the file states
    /// without animation.
    pub pose: Option<PoseChoice>,
    /// Which instanced meshes stay instances in the acceleration structure.
    pub instancing: Instancing,
}

/// Which animation to sample, and when.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseChoice {
    pub animation: AnimationChoice,
    /// Seconds on the animation's clock.
    pub time: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub enum AnimationChoice {
    /// The file's first animation.
    First,
    /// Every animation at once (later ones win where two animate the same property).
    All,
    /// By name, or by index where no animation has that name.
    Named(String),
}

/// Whether the file at `path` has animations, from its JSON alone (a file that cannot
/// be read says yes: loading it reports what is wrong).
pub fn has_animations(path: &Path) -> bool {
    let Ok(bytes) = std::fs::read(path) else {
        return true;
    };
    gltf::Gltf::from_slice_without_validation(&bytes)
        .map(|g| g.animations().next().is_some())
        .unwrap_or(true)
}

/// Loads a `.gltf` (external or data-URI buffers) or `.glb` file.
pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene, LoadError> {
    let start = Instant::now();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let mut scene = load_bytes(path, &bytes, options)?;
    scene.stats.load_time = start.elapsed();
    Ok(scene)
}

/// Loads a scene from the bytes of a `.gltf` or `.glb` file; `path` names it in
/// errors and its folder resolves relative URIs (the fuzz target's entry point).
pub fn load_bytes(path: &Path, bytes: &[u8], options: &LoadOptions) -> Result<Scene, LoadError> {
    Loader::new(path, options, bytes)?.build()
}

struct Loader<'a> {
    file: &'a Path,
    dir: PathBuf,
    options: &'a LoadOptions,
    doc: gltf::Document,
    buffers: Buffers<'a>,
    warnings: BTreeSet<String>,
    textures: Vec<Texture>,
    texture_ids: HashMap<(usize, bool), u32>,
    images: HashMap<usize, Texture>,
    stats: LoadStats,
    /// Every byte the scene was read from: the file, then each external file by URI.
    digest: std::cell::RefCell<sha2::Sha256>,
    animations_json: Vec<serde_json::Value>,
    animations: Vec<AnimationSummary>,
    /// The frame posed, in words, where one was asked for.
    pose: Option<String>,
}

fn parse_error(file: &Path, e: gltf::Error) -> LoadError {
    match e {
        gltf::Error::Binary(b) => LoadError::Glb {
            file: file.to_path_buf(),
            message: b.to_string(),
        },
        gltf::Error::Deserialize(j) => LoadError::Json {
            file: file.to_path_buf(),
            message: j.to_string(),
        },
        other => LoadError::Json {
            file: file.to_path_buf(),
            message: other.to_string(),
        },
    }
}

/// What `parse` gives: the document, the GLB binary chunk, and the animations' JSON.
type Parsed = (gltf::Document, Option<Vec<u8>>, Vec<serde_json::Value>);

/// Parses the JSON (from a `.gltf` or a GLB's JSON chunk) into a document. Animations
/// are taken out before the typed parse and read by `animation::parse`: files using
/// `KHR_animation_pointer` omit fields the `gltf` crate insists on. Scenes without a
/// `nodes` array (legal: an empty scene) get an empty one for the same reason.
fn parse(file: &Path, bytes: &[u8]) -> Result<Parsed, LoadError> {
    let (json, blob) = if bytes.starts_with(b"glTF") {
        // gltf 1.4 subtracts the header size from the declared length unchecked (an
        // overflow panic found by fuzzing): check the declared length first.
        let declared = bytes
            .get(8..12)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
        if !declared.is_some_and(|n| (12..=bytes.len()).contains(&n)) {
            return Err(LoadError::Glb {
                file: file.to_path_buf(),
                message: format!(
                    "the header declares {} bytes, the file has {}",
                    declared.map_or("no".to_string(), |n| n.to_string()),
                    bytes.len()
                ),
            });
        }
        let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| parse_error(file, e))?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.to_vec(), None)
    };
    let json_err = |e: serde_json::Error| LoadError::Json {
        file: file.to_path_buf(),
        message: e.to_string(),
    };
    let mut value: serde_json::Value = serde_json::from_slice(&json).map_err(json_err)?;
    let obj = value.as_object_mut().ok_or_else(|| LoadError::Json {
        file: file.to_path_buf(),
        message: "the top level is not a JSON object".into(),
    })?;
    let animations = match obj.remove("animations") {
        None => Vec::new(),
        Some(serde_json::Value::Array(a)) => a,
        Some(_) => {
            return Err(LoadError::invalid(file, "animations", "is not an array"));
        }
    };
    // A texture whose only image is an extension's (KHR_texture_basisu without a
    // PNG fallback) omits `source`, which the crate requires: the extension's is used.
    if let Some(textures) = obj.get_mut("textures").and_then(|t| t.as_array_mut()) {
        for t in textures.iter_mut().filter_map(|t| t.as_object_mut()) {
            if !t.contains_key("source") {
                let extensions = t.get("extensions");
                if let Some(source) = extension_image(|name| extensions?.get(name)) {
                    t.insert("source".into(), serde_json::Value::from(source));
                }
            }
        }
    }
    if let Some(scenes) = obj.get_mut("scenes").and_then(|s| s.as_array_mut()) {
        for s in scenes.iter_mut().filter_map(|s| s.as_object_mut()) {
            s.entry("nodes")
                .or_insert_with(|| serde_json::Value::Array(Vec::new()));
        }
    }
    let root: gltf::json::Root = serde_json::from_value(value).map_err(json_err)?;
    Ok((
        gltf::Document::from_json_without_validation(root),
        blob,
        animations,
    ))
}

/// Image formats a texture may name in an extension instead of (or before) its
/// `source`, in the order halfway prefers them.
const IMAGE_EXTENSIONS: [&str; 2] = ["KHR_texture_basisu", "EXT_texture_webp"];

/// The image index a texture's extensions name, if any; `extension` looks one up by
/// name.
fn extension_image<'v>(extension: impl Fn(&str) -> Option<&'v serde_json::Value>) -> Option<u64> {
    IMAGE_EXTENSIONS
        .iter()
        .find_map(|name| extension(name)?.get("source")?.as_u64())
}

fn validation_message(e: &gltf::json::validation::Error) -> &'static str {
    use gltf::json::validation::Error as E;
    match e {
        E::IndexOutOfBounds => "index out of range",
        E::Invalid => "invalid value",
        E::Missing => "required value missing",
        E::Oversize => "size or offset too large",
        E::Unsupported => "unsupported",
    }
}

impl<'a> Loader<'a> {
    fn new(file: &'a Path, options: &'a LoadOptions, bytes: &[u8]) -> Result<Self, LoadError> {
        let (document, blob, animations) = parse(file, bytes)?;

        for ext in document.extensions_required() {
            if !IMPLEMENTED_EXTENSIONS.contains(&ext) {
                return Err(LoadError::UnsupportedRequiredExtension {
                    file: file.to_path_buf(),
                    extension: ext.to_string(),
                });
            }
        }
        {
            use gltf::json::validation::Validate;
            let root = document.as_json();
            // gltf-json 1.4's validation indexes the POSITION accessor before checking
            // it exists (a panic found by fuzzing): check that index first.
            for (mi, mesh) in root.meshes.iter().enumerate() {
                for (pi, prim) in mesh.primitives.iter().enumerate() {
                    let position = gltf::json::validation::Checked::Valid(
                        gltf::json::mesh::Semantic::Positions,
                    );
                    if let Some(a) = prim.attributes.get(&position) {
                        if a.value() >= root.accessors.len() {
                            return Err(LoadError::invalid(
                                file,
                                format!("meshes[{mi}].primitives[{pi}].attributes.POSITION"),
                                "index out of range",
                            ));
                        }
                    }
                }
            }
            // Accessors a Draco stream fills have no bufferView, which the crate's
            // validation asks for.
            let draco_accessors: BTreeSet<String> = root
                .meshes
                .iter()
                .flat_map(|m| &m.primitives)
                .filter(|p| {
                    p.extensions
                        .as_ref()
                        .is_some_and(|e| e.others.contains_key(draco::NAME))
                })
                .flat_map(|p| {
                    p.attributes
                        .values()
                        .map(|a| a.value())
                        .chain(p.indices.map(|i| i.value()))
                })
                .map(|i| format!("accessors[{i}].bufferView"))
                .collect();
            let mut first: Option<(String, &'static str)> = None;
            root.validate(root, gltf::json::Path::new, &mut |path, err| {
                let p = path().to_string();
                // Required extensions were judged above, against what halfway implements.
                if first.is_none()
                    && !p.starts_with("extensionsRequired")
                    && !draco_accessors.contains(&p)
                {
                    first = Some((p, validation_message(&err)));
                }
            });
            if let Some((p, m)) = first {
                return Err(LoadError::invalid(file, p, m));
            }
        }

        let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut loader = Loader {
            file,
            dir,
            options,
            doc: document,
            buffers: Buffers {
                file,
                data: Vec::new(),
                decoded_views: HashMap::new(),
                draco_values: HashMap::new(),
                draco_indices: HashMap::new(),
            },
            warnings: BTreeSet::new(),
            textures: Vec::new(),
            texture_ids: HashMap::new(),
            images: HashMap::new(),
            stats: LoadStats::default(),
            digest: std::cell::RefCell::new(<sha2::Sha256 as sha2::Digest>::new()),
            animations_json: animations,
            animations: Vec::new(),
            pose: None,
        };
        loader.digest_part(b"file", bytes);
        if options.pose.is_some() {
            // The frame is part of what the scene is: split renders of different
            // frames must not merge.
            let pose = format!("{:?}", options.pose);
            loader.digest_part(b"pose", pose.as_bytes());
        }
        let mut blob = blob;
        let mut data = Vec::new();
        for buffer in loader.doc.buffers() {
            let what = format!("buffers[{}]", buffer.index());
            // A meshopt fallback buffer without a URI has no bytes: every view of it
            // is stored compressed elsewhere.
            let fallback = meshopt::NAMES.iter().any(|n| {
                buffer
                    .extension_value(n)
                    .and_then(|e| e.get("fallback"))
                    .and_then(|f| f.as_bool())
                    == Some(true)
            });
            if fallback
                && matches!(buffer.source(), gltf::buffer::Source::Bin)
                && buffer.index() > 0
            {
                data.push(Vec::new());
                continue;
            }
            let bytes = match buffer.source() {
                gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                    LoadError::invalid(
                        file,
                        &what,
                        "refers to the GLB binary chunk, which is missing",
                    )
                })?,
                gltf::buffer::Source::Uri(uri) => loader.read_uri(&format!("{what}.uri"), uri)?.0,
            };
            if bytes.len() < buffer.length() {
                return Err(LoadError::invalid(
                    file,
                    format!("{what}.byteLength"),
                    format!(
                        "declares {} bytes but only {} are present",
                        buffer.length(),
                        bytes.len()
                    ),
                ));
            }
            data.push(bytes);
        }
        loader.buffers.data = data;
        loader.decode_meshopt_views()?;
        Ok(loader)
    }

    /// Decodes every buffer view stored with meshopt compression.
    fn decode_meshopt_views(&mut self) -> Result<(), LoadError> {
        let mut decoded = HashMap::new();
        for view in self.doc.views() {
            let Some((name, ext)) = meshopt::NAMES
                .iter()
                .find_map(|n| view.extension_value(n).map(|e| (*n, e)))
            else {
                continue;
            };
            let what = format!("bufferViews[{}].extensions.{name}", view.index());
            let bad = |m: String| LoadError::invalid(self.file, &what, m);
            let c = meshopt::Compressed::parse(name, ext).map_err(bad)?;
            let stream = self
                .buffers
                .data
                .get(c.buffer)
                .and_then(|b| b.get(c.offset..c.offset.checked_add(c.length)?))
                .ok_or_else(|| {
                    bad(format!(
                        "byteOffset {} + byteLength {} lies outside buffer {}",
                        c.offset, c.length, c.buffer
                    ))
                })?;
            let bytes = c.decode(stream).map_err(bad)?;
            if bytes.len() < view.length() {
                return Err(bad(format!(
                    "decodes to {} bytes, the view declares {}",
                    bytes.len(),
                    view.length()
                )));
            }
            self.stats.meshopt_views += 1;
            decoded.insert(view.index(), bytes);
        }
        self.buffers.decoded_views = decoded;
        Ok(())
    }

    fn warn(&mut self, message: impl Into<String>) {
        self.warnings.insert(message.into());
    }

    /// Adds a named, length-prefixed part to the scene's content digest.
    fn digest_part(&self, name: &[u8], bytes: &[u8]) {
        use sha2::Digest;
        let mut d = self.digest.borrow_mut();
        for part in [name, bytes] {
            d.update((part.len() as u64).to_le_bytes());
            d.update(part);
        }
    }

    /// Resolves a buffer or image URI: data URIs are decoded, relative paths are read
    /// from the scene's folder (and may not leave it unless the options allow).
    fn read_uri(&self, what: &str, uri: &str) -> Result<(Vec<u8>, Option<String>), LoadError> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) = rest.split_once(',').ok_or_else(|| {
                LoadError::invalid(self.file, what, "malformed data URI (no comma)")
            })?;
            let mime = header
                .split(';')
                .next()
                .filter(|m| !m.is_empty())
                .map(str::to_string);
            if !header.ends_with(";base64") {
                return Err(LoadError::invalid(
                    self.file,
                    what,
                    "data URI is not base64-encoded",
                ));
            }
            use base64::Engine;
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(payload.trim())
                .map_err(|e| {
                    LoadError::invalid(self.file, what, format!("bad base64 in data URI: {e}"))
                })?;
            return Ok((bytes, mime));
        }
        if uri.contains("://") {
            return Err(LoadError::invalid(
                self.file,
                what,
                format!("'{uri}' is not a local file; only relative paths and data URIs are read"),
            ));
        }
        let decoded = percent_encoding::percent_decode_str(uri)
            .decode_utf8_lossy()
            .to_string();
        let rel = Path::new(&decoded);
        if !self.options.allow_outside_uris {
            let mut depth: i32 = 0;
            for c in rel.components() {
                match c {
                    Component::Normal(_) => depth += 1,
                    Component::CurDir => {}
                    Component::ParentDir => depth -= 1,
                    Component::RootDir | Component::Prefix(_) => depth = -1,
                }
                if depth < 0 {
                    return Err(LoadError::invalid(
                        self.file,
                        what,
                        format!("'{uri}' points outside the scene's folder (allow with --allow-outside-uris)"),
                    ));
                }
            }
        }
        let full = self.dir.join(rel);
        let bytes = std::fs::read(&full).map_err(|e| {
            LoadError::invalid(
                self.file,
                what,
                format!("cannot read '{}': {e}", full.display()),
            )
        })?;
        self.digest_part(uri.as_bytes(), &bytes);
        Ok((bytes, None))
    }

    fn image(&mut self, index: usize) -> Result<Texture, LoadError> {
        if let Some(t) = self.images.get(&index) {
            return Ok(t.clone());
        }
        let image = self.doc.images().nth(index).expect("validated index");
        let what = format!("images[{index}]");
        // `Image::source` unwraps these (a panic found by fuzzing): check them first.
        let json = &self.doc.as_json().images[index];
        if json.buffer_view.is_some() && json.mime_type.is_none() {
            return Err(LoadError::invalid(
                self.file,
                format!("{what}.mimeType"),
                "required with bufferView",
            ));
        }
        if json.buffer_view.is_none() && json.uri.is_none() {
            return Err(LoadError::invalid(
                self.file,
                what,
                "neither uri nor bufferView given",
            ));
        }
        let name = image.name().unwrap_or("").to_string();
        let (bytes, mime) = match image.source() {
            gltf::image::Source::View { view, mime_type } => (
                self.buffers.view_data(&view)?.to_vec(),
                Some(mime_type.to_string()),
            ),
            gltf::image::Source::Uri { uri, mime_type } => {
                let (b, m) = self.read_uri(&format!("{what}.uri"), uri)?;
                (b, mime_type.map(str::to_string).or(m))
            }
        };
        let tex = Texture::decode(&bytes, mime.as_deref(), &name)
            .map_err(|m| LoadError::invalid(self.file, &what, m))?;
        if bytes.starts_with(&super::ktx2::MAGIC) {
            self.stats.ktx2_images += 1;
        } else if bytes.get(8..12) == Some(b"WEBP") {
            self.stats.webp_images += 1;
        }
        self.images.insert(index, tex.clone());
        Ok(tex)
    }

    /// The id of texture `tex` in this colour space, decoding its image and reading
    /// its sampler the first time.
    fn texture_id(&mut self, tex: &gltf::texture::Texture, srgb: bool) -> Result<u32, LoadError> {
        let image_index = match extension_image(|name| tex.extension_value(name)) {
            Some(i) if (i as usize) < self.doc.images().len() => i as usize,
            Some(i) => {
                return Err(LoadError::invalid(
                    self.file,
                    format!("textures[{}].extensions", tex.index()),
                    format!("image {i} out of range"),
                ))
            }
            None => tex.source().index(),
        };
        let key = (tex.index(), srgb);
        let id = match self.texture_ids.get(&key) {
            Some(id) => *id,
            None => {
                let mut t = self.image(image_index)?;
                t.srgb = srgb;
                let sampler = tex.sampler();
                let wrap = |w: gltf::texture::WrappingMode| match w {
                    gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
                    gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
                    gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
                };
                t.wrap_s = wrap(sampler.wrap_s());
                t.wrap_t = wrap(sampler.wrap_t());
                t.nearest = matches!(
                    sampler.mag_filter(),
                    Some(gltf::texture::MagFilter::Nearest)
                );
                if t.name.is_empty() {
                    t.name = format!("image {image_index}");
                }
                let id = self.textures.len() as u32;
                self.textures.push(t);
                self.texture_ids.insert(key, id);
                id
            }
        };
        Ok(id)
    }

    /// A material's texture reference, decoding the image the first time it is used
    /// with this colour space.
    fn texture_ref(
        &mut self,
        info: &gltf::texture::Info,
        srgb: bool,
    ) -> Result<TextureRef, LoadError> {
        let id = self.texture_id(&info.texture(), srgb)?;
        let mut texcoord = info.tex_coord();
        let transform = info.texture_transform().map(|tt| {
            if let Some(tc) = tt.tex_coord() {
                texcoord = tc;
            }
            texture_transform(tt.offset(), tt.rotation(), tt.scale())
        });
        Ok(TextureRef {
            texture: id,
            texcoord,
            transform,
        })
    }

    fn opt_ref(
        &mut self,
        info: Option<gltf::texture::Info>,
        srgb: bool,
    ) -> Result<Option<TextureRef>, LoadError> {
        info.map(|i| self.texture_ref(&i, srgb)).transpose()
    }

    fn material(&mut self, m: &gltf::Material) -> Result<Material, LoadError> {
        let pbr = m.pbr_metallic_roughness();
        let mut out = Material {
            name: m.name().unwrap_or("").to_string(),
            base_color: Vec4::from_array(pbr.base_color_factor()),
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            emissive: Vec3::from_array(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0),
            alpha_mode: match m.alpha_mode() {
                gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
                gltf::material::AlphaMode::Mask => AlphaMode::Mask,
                gltf::material::AlphaMode::Blend => AlphaMode::Blend,
            },
            alpha_cutoff: m.alpha_cutoff().unwrap_or(0.5),
            double_sided: m.double_sided(),
            ior: m.ior().unwrap_or(1.5),
            ..Material::default()
        };
        out.base_color_tex = self.opt_ref(pbr.base_color_texture(), true)?;
        out.metallic_roughness_tex = self.opt_ref(pbr.metallic_roughness_texture(), false)?;
        out.emissive_tex = self.opt_ref(m.emissive_texture(), true)?;
        if let Some(n) = m.normal_texture() {
            out.normal_scale = n.scale();
            let tex = n.texture();
            let info = TextureRefSource {
                tex,
                tex_coord: n.tex_coord(),
                transform: n.extension_value("KHR_texture_transform"),
            };
            out.normal_tex = Some(self.plain_ref(info, false)?);
        }
        if let Some(o) = m.occlusion_texture() {
            let info = TextureRefSource {
                tex: o.texture(),
                tex_coord: o.tex_coord(),
                transform: o.extension_value("KHR_texture_transform"),
            };
            out.occlusion_tex = Some(self.plain_ref(info, false)?);
        }
        if let Some(s) = m.specular() {
            out.specular = s.specular_factor();
            out.specular_color = Vec3::from_array(s.specular_color_factor());
            out.specular_tex = self.opt_ref(s.specular_texture(), false)?;
            out.specular_color_tex = self.opt_ref(s.specular_color_texture(), true)?;
        }
        if let Some(t) = m.transmission() {
            out.transmission = t.transmission_factor();
            out.transmission_tex = self.opt_ref(t.transmission_texture(), false)?;
        }
        if let Some(v) = m.volume() {
            out.thickness = v.thickness_factor();
            out.thickness_tex = self.opt_ref(v.thickness_texture(), false)?;
            out.attenuation_color = Vec3::from_array(v.attenuation_color());
            out.attenuation_distance = v.attenuation_distance();
        }
        let what = format!("materials[{}]", m.index().unwrap_or(0));
        self.material_layers(m, &mut out, &what)?;
        let finite = out.base_color.is_finite()
            && out.emissive.is_finite()
            && out.metallic.is_finite()
            && out.roughness.is_finite()
            && out.ior.is_finite();
        if !finite {
            return Err(LoadError::invalid(
                self.file,
                what,
                "a factor is NaN or infinite",
            ));
        }
        out.base_color = out.base_color.clamp(Vec4::ZERO, Vec4::ONE);
        out.metallic = out.metallic.clamp(0.0, 1.0);
        out.roughness = out.roughness.clamp(0.0, 1.0);
        out.emissive = out.emissive.max(Vec3::ZERO);
        out.transmission = out.transmission.clamp(0.0, 1.0);
        out.specular = out.specular.clamp(0.0, 1.0);
        if out.ior < 1.0 {
            out.ior = 1.5;
            self.warn(format!("{what}: ior below 1 replaced by 1.5"));
        }
        if let Some(exts) = m.extensions() {
            for key in exts.keys() {
                if !IMPLEMENTED_EXTENSIONS.contains(&key.as_str()) {
                    self.warn(format!(
                        "{key} on material '{}' is not implemented and ignored",
                        out.name
                    ));
                }
            }
        }
        Ok(out)
    }

    fn plain_ref(&mut self, s: TextureRefSource, srgb: bool) -> Result<TextureRef, LoadError> {
        // Normal and occlusion textures are not `texture::Info` in the crate's API but
        // share its shape; KHR_texture_transform on them is read from the raw JSON.
        let id = self.texture_id(&s.tex, srgb)?;
        let (transform, texcoord) = match s.transform {
            Some(v) => {
                let (m, tc) = raw_transform(v);
                (Some(m), tc.unwrap_or(s.tex_coord))
            }
            None => (None, s.tex_coord),
        };
        Ok(TextureRef {
            texture: id,
            texcoord,
            transform,
        })
    }

    /// A texture reference in an extension the crate does not type (its raw JSON
    /// `{"index", "texCoord", "extensions"}`), checked here since the crate does not.
    fn raw_texture(
        &mut self,
        info: Option<&serde_json::Value>,
        srgb: bool,
        what: &str,
    ) -> Result<Option<TextureRef>, LoadError> {
        let Some(info) = info else {
            return Ok(None);
        };
        let index = info
            .get("index")
            .and_then(serde_json::Value::as_u64)
            .ok_or_else(|| {
                LoadError::invalid(self.file, what, "texture reference without an index")
            })?;
        let doc = self.doc.clone();
        let tex = doc.textures().nth(index as usize).ok_or_else(|| {
            LoadError::invalid(
                self.file,
                what,
                format!("texture index {index} out of range"),
            )
        })?;
        let source = TextureRefSource {
            tex,
            tex_coord: info
                .get("texCoord")
                .and_then(serde_json::Value::as_u64)
                .unwrap_or(0)
                .min(u32::MAX as u64) as u32,
            transform: info
                .get("extensions")
                .and_then(|e| e.get("KHR_texture_transform")),
        };
        self.plain_ref(source, srgb).map(Some)
    }

    /// `KHR_materials_sheen` and `KHR_materials_clearcoat`, which the crate reads only
    /// as raw JSON.
    fn material_layers(
        &mut self,
        m: &gltf::Material,
        out: &mut Material,
        what: &str,
    ) -> Result<(), LoadError> {
        let file = self.file;
        let number = |v: &serde_json::Value, key: &str, default: f32| match v.get(key) {
            None => Ok(default),
            Some(x) => x
                .as_f64()
                .map(|x| x as f32)
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    LoadError::invalid(file, what, format!("{key} is not a finite number"))
                }),
        };
        if let Some(v) = m.extension_value("KHR_materials_sheen") {
            let what = format!("{what}.KHR_materials_sheen");
            out.sheen_color = match v.get("sheenColorFactor") {
                None => Vec3::ZERO,
                Some(c) => c
                    .as_array()
                    .filter(|a| a.len() == 3)
                    .and_then(|a| {
                        let c: Option<Vec<f32>> =
                            a.iter().map(|x| x.as_f64().map(|x| x as f32)).collect();
                        c.map(|c| Vec3::new(c[0], c[1], c[2]))
                    })
                    .filter(|c| c.is_finite())
                    .ok_or_else(|| {
                        LoadError::invalid(file, &what, "sheenColorFactor is not 3 finite numbers")
                    })?,
            }
            .clamp(Vec3::ZERO, Vec3::ONE);
            out.sheen_roughness = number(v, "sheenRoughnessFactor", 0.0)?.clamp(0.0, 1.0);
            out.sheen_color_tex = self.raw_texture(v.get("sheenColorTexture"), true, &what)?;
            out.sheen_roughness_tex =
                self.raw_texture(v.get("sheenRoughnessTexture"), false, &what)?;
        }
        if let Some(v) = m.extension_value("KHR_materials_clearcoat") {
            let what = format!("{what}.KHR_materials_clearcoat");
            out.clearcoat = number(v, "clearcoatFactor", 0.0)?.clamp(0.0, 1.0);
            out.clearcoat_roughness = number(v, "clearcoatRoughnessFactor", 0.0)?.clamp(0.0, 1.0);
            out.clearcoat_tex = self.raw_texture(v.get("clearcoatTexture"), false, &what)?;
            out.clearcoat_roughness_tex =
                self.raw_texture(v.get("clearcoatRoughnessTexture"), false, &what)?;
            let normal = v.get("clearcoatNormalTexture");
            out.clearcoat_normal_tex = self.raw_texture(normal, false, &what)?;
            if let Some(n) = normal {
                out.clearcoat_normal_scale = match n.get("scale") {
                    None => 1.0,
                    Some(x) => x
                        .as_f64()
                        .map(|x| x as f32)
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            LoadError::invalid(
                                file,
                                &what,
                                "clearcoatNormalTexture.scale is not a finite number",
                            )
                        })?,
                };
            }
        }
        Ok(())
    }

    fn build(&mut self) -> Result<Scene, LoadError> {
        let doc = self.doc.clone();
        for ext in doc.extensions_used() {
            if !IMPLEMENTED_EXTENSIONS.contains(&ext) {
                self.warn(format!(
                    "extension {ext} is used by the file but not implemented; ignored"
                ));
            }
        }

        let mut materials = Vec::new();
        for m in doc.materials() {
            materials.push(self.material(&m)?);
        }
        let default_material = materials.len() as u32;
        materials.push(Material::default());

        // Which nodes are roots of the rendered scene.
        let roots: Vec<usize> = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => {
                let mut is_child = vec![false; doc.nodes().len()];
                for n in doc.nodes() {
                    for c in n.children() {
                        is_child[c.index()] = true;
                    }
                }
                if doc.nodes().len() > 0 {
                    self.warn("the file has no scene; every root node is rendered");
                }
                (0..is_child.len()).filter(|&i| !is_child[i]).collect()
            }
        };

        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let posed = self.pose_nodes(&nodes)?;
        let mut visited = vec![false; nodes.len()];
        // Transforms compose in double precision: a scene far from the origin is
        // moved next to it (see `recentre`) before anything is rounded to f32.
        let mut stack: Vec<(usize, DMat4)> =
            roots.iter().rev().map(|&r| (r, DMat4::IDENTITY)).collect();
        let mut instance_worlds = Vec::new();
        let mut camera_worlds = Vec::new();
        let mut light_worlds = Vec::new();
        // A mesh is shared by the nodes that show it with the same morph weights.
        let mut mesh_ids: HashMap<(usize, Vec<u32>), u32> = HashMap::new();
        let mut meshes = Vec::new();
        let mut instances = Vec::new();
        let mut cameras = Vec::new();
        let mut lights = Vec::new();
        while let Some((ni, parent)) = stack.pop() {
            if visited[ni] {
                return Err(LoadError::invalid(
                    self.file,
                    format!("nodes[{ni}]"),
                    "node is reached twice: the node hierarchy is not a tree",
                ));
            }
            visited[ni] = true;
            let node = &nodes[ni];
            let world = parent * posed.locals[ni];
            if !world.is_finite() {
                return Err(LoadError::invalid(
                    self.file,
                    format!("nodes[{ni}]"),
                    "transform is NaN or infinite",
                ));
            }
            let name = node
                .name()
                .map(str::to_string)
                .unwrap_or_else(|| format!("node {ni}"));
            if let Some(mesh) = node.mesh() {
                let weights = posed.weights[ni]
                    .clone()
                    .or_else(|| mesh.weights().map(<[f32]>::to_vec))
                    .unwrap_or_default();
                let morph_key: Vec<u32> = if weights.iter().all(|&w| w == 0.0) {
                    Vec::new()
                } else {
                    weights.iter().map(|w| w.to_bits()).collect()
                };
                let skin = node.skin();
                let (id, mesh_world) = if let Some(skin) = &skin {
                    // The skinned node's own transform is ignored: the joints place
                    // it. The vertices are posed relative to the node all the same
                    // (its inverse before the joints, itself as the instance's
                    // transform: the same world positions), so that single precision
                    // holds them near their own origin, not the file's. (Not through
                    // a mirroring node: flattening would turn the winding.)
                    let (to_node, mesh_world) = match world.determinant() {
                        d if d > 0.0 && d.is_finite() => (world.inverse(), world),
                        _ => (DMat4::IDENTITY, DMat4::IDENTITY),
                    };
                    let joints: Vec<DMat4> = self
                        .joint_matrices(skin, &posed)?
                        .into_iter()
                        .map(|j| to_node * j)
                        .collect();
                    let pose = MeshPose {
                        weights: &weights,
                        joints: Some(&joints),
                    };
                    let m = self.mesh(&mesh, &materials, default_material, &pose)?;
                    self.stats.skinned_meshes += 1;
                    if !morph_key.is_empty() {
                        self.stats.morphed_meshes += 1;
                    }
                    meshes.push(m);
                    ((meshes.len() - 1) as u32, mesh_world)
                } else {
                    let key = (mesh.index(), morph_key);
                    let id = match mesh_ids.get(&key) {
                        Some(id) => *id,
                        None => {
                            let pose = MeshPose {
                                weights: &weights,
                                joints: None,
                            };
                            let m = self.mesh(&mesh, &materials, default_material, &pose)?;
                            if !key.1.is_empty() {
                                self.stats.morphed_meshes += 1;
                            }
                            let id = meshes.len() as u32;
                            meshes.push(m);
                            mesh_ids.insert(key, id);
                            id
                        }
                    };
                    (id, world)
                };
                let gpu = node.extension_value("EXT_mesh_gpu_instancing");
                match gpu {
                    Some(ext) if skin.is_none() => {
                        // An instance kept in the acceleration structure costs its
                        // placement; a copy, the mesh again.
                        let m = &meshes[id as usize];
                        let copy_bytes = if self.options.instancing != Instancing::Copy
                            && !m.emits(&materials)
                        {
                            PLACEMENT_BYTES
                        } else {
                            world_bytes(m)
                        };
                        let transforms = self.gpu_instances(ni, ext, copy_bytes)?;
                        self.stats.gpu_instanced_nodes += 1;
                        self.stats.gpu_instances += transforms.len();
                        for (k, t) in transforms.into_iter().enumerate() {
                            instances.push(Instance {
                                mesh: id,
                                node_name: format!("{name} #{k}"),
                                transform: Mat4::IDENTITY,
                            });
                            instance_worlds.push(mesh_world * t);
                        }
                    }
                    _ => {
                        if gpu.is_some() {
                            self.warn("EXT_mesh_gpu_instancing on a skinned node is ignored: one copy renders");
                        }
                        instances.push(Instance {
                            mesh: id,
                            node_name: name.clone(),
                            transform: Mat4::IDENTITY,
                        });
                        instance_worlds.push(mesh_world);
                    }
                }
            }
            if let Some(cam) = node.camera() {
                let projection = match cam.projection() {
                    gltf::camera::Projection::Perspective(p) => Projection::Perspective {
                        yfov: p.yfov(),
                        aspect: p.aspect_ratio(),
                    },
                    gltf::camera::Projection::Orthographic(o) => Projection::Orthographic {
                        xmag: o.xmag(),
                        ymag: o.ymag(),
                    },
                };
                let ok = match projection {
                    Projection::Perspective { yfov, .. } => {
                        yfov.is_finite() && yfov > 0.0 && yfov < std::f32::consts::PI
                    }
                    Projection::Orthographic { xmag, ymag } => {
                        xmag.is_finite() && ymag.is_finite() && xmag != 0.0 && ymag != 0.0
                    }
                };
                if !ok {
                    return Err(LoadError::invalid(
                        self.file,
                        format!("cameras[{}]", cam.index()),
                        "field of view or magnification out of range",
                    ));
                }
                cameras.push(CameraDesc {
                    name: cam
                        .name()
                        .map(str::to_string)
                        .unwrap_or_else(|| name.clone()),
                    projection,
                    transform: Mat4::IDENTITY,
                });
                camera_worlds.push(world);
            }
            if let Some(light) = node.light() {
                let kind = match light.kind() {
                    gltf::khr_lights_punctual::Kind::Point => PunctualKind::Point,
                    gltf::khr_lights_punctual::Kind::Directional => PunctualKind::Directional,
                    gltf::khr_lights_punctual::Kind::Spot {
                        inner_cone_angle,
                        outer_cone_angle,
                    } => PunctualKind::Spot {
                        inner_cone: inner_cone_angle,
                        outer_cone: outer_cone_angle,
                    },
                };
                let intensity = Vec3::from_array(light.color()) * light.intensity();
                if !intensity.is_finite() {
                    return Err(LoadError::invalid(
                        self.file,
                        format!("KHR_lights_punctual.lights[{}]", light.index()),
                        "intensity is NaN or infinite",
                    ));
                }
                lights.push(PunctualLight {
                    name: light
                        .name()
                        .map(str::to_string)
                        .unwrap_or_else(|| name.clone()),
                    kind,
                    position: Vec3::ZERO,
                    direction: world
                        .transform_vector3(-DVec3::Z)
                        .as_vec3()
                        .normalize_or(-Vec3::Z),
                    intensity: intensity.max(Vec3::ZERO),
                    range: light.range(),
                });
                light_worlds.push(world);
            }
            for child in node.children().collect::<Vec<_>>().into_iter().rev() {
                stack.push((child.index(), world));
            }
        }

        let instanced_mesh =
            instanced_meshes(&meshes, &instances, &materials, self.options.instancing);
        check_flattened_size(self.file, &meshes, &instances, &instanced_mesh)?;
        let world_offset = recentre(&meshes, &instances, &instance_worlds);
        let shift = DMat4::from_translation(-world_offset);
        for (inst, w) in instances.iter_mut().zip(&instance_worlds) {
            inst.transform = (shift * *w).as_mat4();
        }
        for (cam, w) in cameras.iter_mut().zip(&camera_worlds) {
            cam.transform = (shift * *w).as_mat4();
        }
        for (light, w) in lights.iter_mut().zip(&light_worlds) {
            light.position = (shift * *w).transform_point3(DVec3::ZERO).as_vec3();
        }
        let (geometry, instanced) =
            split_instances(&meshes, &instances, &materials, self.options.instancing);
        if self.stats.degenerate_triangles > 0 {
            let n = self.stats.degenerate_triangles;
            self.warn(format!("{n} degenerate triangle(s) dropped"));
        }
        if geometry.triangle_count() == 0 && instanced.is_empty() {
            self.warn("the scene has no triangles");
        }
        Ok(Scene {
            source: self.file.to_path_buf(),
            meshes,
            instances,
            materials,
            textures: std::mem::take(&mut self.textures),
            punctual_lights: lights,
            cameras,
            geometry,
            instanced,
            world_offset,
            extensions_used: doc.extensions_used().map(str::to_string).collect(),
            animations: std::mem::take(&mut self.animations),
            pose: self.pose.take(),
            warnings: std::mem::take(&mut self.warnings).into_iter().collect(),
            stats: std::mem::take(&mut self.stats),
            brdf: crate::bsdf::BrdfModel::Gltf,
            content_digest: {
                use sha2::Digest;
                self.digest.replace(sha2::Sha256::new()).finalize().into()
            },
        })
    }

    /// Reads accessor `index` (by its JSON path `what` in errors).
    fn read_accessor(
        &self,
        what: &str,
        index: usize,
        dims: &[Dimensions],
    ) -> Result<(Vec<f32>, usize), LoadError> {
        let acc =
            self.doc.accessors().nth(index).ok_or_else(|| {
                LoadError::invalid(self.file, what, "accessor index out of range")
            })?;
        self.buffers.read_f32(what, &acc, dims)
    }

    /// Reads every animation, picks the ones the options ask for, and gives each
    /// node's local transform and morph weights in that frame.
    fn pose_nodes(&mut self, nodes: &[gltf::Node]) -> Result<Posed, LoadError> {
        let json = std::mem::take(&mut self.animations_json);
        let chosen: Vec<usize> = match &self.options.pose {
            None => Vec::new(),
            Some(p) => {
                let none = || {
                    LoadError::invalid(
                        self.file,
                        "animations",
                        "the file has no animations to pose it by (--frame-time, --animation)",
                    )
                };
                match &p.animation {
                    AnimationChoice::First if json.is_empty() => return Err(none()),
                    AnimationChoice::First => vec![0],
                    AnimationChoice::All if json.is_empty() => return Err(none()),
                    AnimationChoice::All => (0..json.len()).collect(),
                    AnimationChoice::Named(name) => {
                        let by_name = json
                            .iter()
                            .position(|a| a.get("name").and_then(|n| n.as_str()) == Some(name));
                        let by_index = name.parse::<usize>().ok().filter(|&i| i < json.len());
                        match by_name.or(by_index) {
                            Some(i) => vec![i],
                            None => {
                                let names: Vec<String> = json
                                    .iter()
                                    .enumerate()
                                    .map(|(i, a)| match a.get("name").and_then(|n| n.as_str()) {
                                        Some(n) => format!("{i} '{n}'"),
                                        None => i.to_string(),
                                    })
                                    .collect();
                                return Err(LoadError::invalid(
                                    self.file,
                                    "animations",
                                    if names.is_empty() {
                                        format!("no animation '{name}': the file has none")
                                    } else {
                                        format!(
                                            "no animation '{name}' (the file has {})",
                                            names.join(", ")
                                        )
                                    },
                                ));
                            }
                        }
                    }
                }
            }
        };
        let targets = |n: usize| {
            nodes[n]
                .mesh()
                .and_then(|m| m.primitives().map(|p| p.morph_targets().count()).max())
                .unwrap_or(0)
        };
        let mut animations = Vec::new();
        let mut warnings = Vec::new();
        let mut skipped = 0;
        for (i, a) in json.iter().enumerate() {
            let mut read =
                |what: &str, idx: usize, dims: &[Dimensions]| self.read_accessor(what, idx, dims);
            match animation::parse(self.file, i, a, &mut read, nodes.len(), &targets) {
                Ok((anim, s)) => {
                    skipped += s;
                    self.animations.push(AnimationSummary {
                        name: anim.name.clone(),
                        start: anim.start,
                        end: anim.end,
                        channels: anim.channels.len(),
                        error: None,
                    });
                    animations.push(Some(anim));
                }
                Err(e) if chosen.contains(&i) => return Err(e),
                Err(e) => {
                    let why = match &e {
                        LoadError::Invalid { what, message, .. } => format!("{what}: {message}"),
                        other => other.to_string(),
                    };
                    warnings.push(format!("{why}; the animation is ignored"));
                    self.animations.push(AnimationSummary {
                        name: a
                            .get("name")
                            .and_then(|n| n.as_str())
                            .map_or_else(|| format!("animation {i}"), str::to_string),
                        start: 0.0,
                        end: 0.0,
                        channels: 0,
                        error: Some(why),
                    });
                    animations.push(None);
                }
            }
        }
        for w in warnings {
            self.warn(w);
        }
        if skipped > 0 {
            self.warn(format!(
                "{skipped} animation channel(s) target no node (KHR_animation_pointer) and are ignored"
            ));
        }

        let mut poses: Vec<NodePose> = nodes
            .iter()
            .map(|n| {
                let (t, r, s) = n.transform().decomposed();
                NodePose {
                    translation: Vec3::from_array(t).as_dvec3(),
                    rotation: DQuat::from_array(r.map(f64::from)).normalize(),
                    scale: Vec3::from_array(s).as_dvec3(),
                    weights: n.weights().map(<[f32]>::to_vec),
                }
            })
            .collect();
        let mut moved = vec![false; nodes.len()];
        if let Some(p) = &self.options.pose {
            for &i in &chosen {
                if let Some(a) = &animations[i] {
                    for c in &a.channels {
                        moved[c.node] |= c.property != animation::Property::Weights;
                    }
                    a.apply(p.time, &mut poses);
                }
            }
            let what = match (&p.animation, chosen.as_slice()) {
                (AnimationChoice::All, _) => "every animation".to_string(),
                (_, [i]) => format!("animation {i} '{}'", self.animations[*i].name),
                _ => unreachable!("one animation unless all"),
            };
            self.pose = Some(format!("{what} at {} s", p.time));
        }
        // A node nothing moves keeps its matrix exactly as the file states it.
        let locals = nodes
            .iter()
            .zip(&poses)
            .zip(&moved)
            .map(|((n, pose), &moved)| {
                if moved {
                    pose.matrix()
                } else {
                    DMat4::from_cols_array_2d(&n.transform().matrix().map(|c| c.map(f64::from)))
                }
            })
            .collect();
        let mut parents = vec![None; nodes.len()];
        for n in nodes {
            for c in n.children() {
                parents[c.index()].get_or_insert(n.index());
            }
        }
        Ok(Posed {
            locals,
            weights: poses.into_iter().map(|p| p.weights).collect(),
            parents,
        })
    }

    /// The joints' matrices of a skin in the posed frame: each joint's world transform
    /// times its inverse bind matrix.
    fn joint_matrices(&self, skin: &gltf::Skin, posed: &Posed) -> Result<Vec<DMat4>, LoadError> {
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let what = format!("skins[{}].inverseBindMatrices", skin.index());
        let inverse_binds: Vec<DMat4> = match skin.inverse_bind_matrices() {
            Some(acc) => {
                let (v, _) = self.buffers.read_f32(&what, &acc, &[Dimensions::Mat4])?;
                if v.len() / 16 < joints.len() {
                    return Err(LoadError::invalid(
                        self.file,
                        what,
                        format!("has {} matrices for {} joints", v.len() / 16, joints.len()),
                    ));
                }
                v.chunks_exact(16)
                    .map(|c| {
                        DMat4::from_cols_slice(&c.iter().map(|&x| x as f64).collect::<Vec<_>>())
                    })
                    .collect()
            }
            None => vec![DMat4::IDENTITY; joints.len()],
        };
        let mut out = Vec::with_capacity(joints.len());
        for (&j, ibm) in joints.iter().zip(&inverse_binds) {
            let m = posed.world(j).ok_or_else(|| {
                LoadError::invalid(
                    self.file,
                    format!("nodes[{j}]"),
                    "the node hierarchy above this joint is a cycle",
                )
            })? * *ibm;
            if !m.is_finite() {
                return Err(LoadError::invalid(
                    self.file,
                    format!("skins[{}]", skin.index()),
                    "a joint matrix is NaN or infinite",
                ));
            }
            out.push(m);
        }
        Ok(out)
    }

    /// The transforms `EXT_mesh_gpu_instancing` gives a node's instances (TRS per
    /// instance, relative to the node).
    fn gpu_instances(
        &self,
        ni: usize,
        ext: &serde_json::Value,
        copy_bytes: u64,
    ) -> Result<Vec<DMat4>, LoadError> {
        let what = format!("nodes[{ni}].extensions.EXT_mesh_gpu_instancing");
        let attributes = ext
            .get("attributes")
            .and_then(|a| a.as_object())
            .ok_or_else(|| {
                LoadError::invalid(
                    self.file,
                    format!("{what}.attributes"),
                    "missing or not an object",
                )
            })?;
        let read = |name: &str, dims: &[Dimensions]| -> Result<Option<Vec<f32>>, LoadError> {
            let path = format!("{what}.attributes.{name}");
            match attributes.get(name) {
                None => Ok(None),
                Some(v) => {
                    let index = v.as_u64().ok_or_else(|| {
                        LoadError::invalid(self.file, &path, "not an accessor index")
                    })?;
                    let (v, _) = self.read_accessor(&path, index as usize, dims)?;
                    if v.iter().any(|x| !x.is_finite()) {
                        return Err(LoadError::invalid(
                            self.file,
                            &path,
                            "a value is NaN or infinite",
                        ));
                    }
                    Ok(Some(v))
                }
            }
        };
        let t = read("TRANSLATION", &[Dimensions::Vec3])?;
        let r = read("ROTATION", &[Dimensions::Vec4])?;
        let s = read("SCALE", &[Dimensions::Vec3])?;
        let counts: Vec<usize> = [
            t.as_ref().map(|v| v.len() / 3),
            r.as_ref().map(|v| v.len() / 4),
            s.as_ref().map(|v| v.len() / 3),
        ]
        .into_iter()
        .flatten()
        .collect();
        let Some(&count) = counts.first() else {
            return Err(LoadError::invalid(
                self.file,
                format!("{what}.attributes"),
                "names none of TRANSLATION, ROTATION, SCALE",
            ));
        };
        if counts.iter().any(|&c| c != count) {
            return Err(LoadError::invalid(
                self.file,
                format!("{what}.attributes"),
                format!("the attributes' counts differ ({counts:?})"),
            ));
        }
        // Each instance is a copy: refuse a count the memory cannot hold before the
        // transforms are made (the totals over the scene are checked again later).
        let bytes = (count as u64).saturating_mul(copy_bytes.max(1));
        if bytes > WORLD_GEOMETRY_LIMIT {
            return Err(LoadError::invalid(
                self.file,
                format!("{what}.attributes"),
                format!(
                    "{count} instances of a mesh whose copy takes {copy_bytes} bytes need about {:.1} GiB in world space, more than the limit of {} GiB",
                    bytes as f64 / (1u64 << 30) as f64,
                    WORLD_GEOMETRY_LIMIT >> 30
                ),
            ));
        }
        Ok((0..count)
            .map(|i| {
                let tr = t
                    .as_ref()
                    .map_or(DVec3::ZERO, |v| Vec3::from_slice(&v[3 * i..]).as_dvec3());
                let sc = s
                    .as_ref()
                    .map_or(DVec3::ONE, |v| Vec3::from_slice(&v[3 * i..]).as_dvec3());
                let ro = r
                    .as_ref()
                    .map_or(DQuat::IDENTITY, |v| animation::quat(&v[4 * i..4 * i + 4]));
                DMat4::from_scale_rotation_translation(sc, ro, tr)
            })
            .collect())
    }

    fn mesh(
        &mut self,
        mesh: &gltf::Mesh,
        materials: &[Material],
        default_material: u32,
        pose: &MeshPose,
    ) -> Result<Mesh, LoadError> {
        let mut out = Mesh {
            name: mesh
                .name()
                .map(str::to_string)
                .unwrap_or_else(|| format!("mesh {}", mesh.index())),
            ..Mesh::default()
        };
        let mut parts = Vec::new();
        for prim in mesh.primitives() {
            let what = format!("meshes[{}].primitives[{}]", mesh.index(), prim.index());
            if let Some(p) = self.primitive(&what, &prim, materials, default_material, pose)? {
                parts.push(p);
            }
        }
        let any = |f: fn(&Primitive) -> bool| parts.iter().any(f);
        let (has_n, has_t, has_uv0, has_uv1, has_c) = (
            any(|p| p.normals.is_some()),
            any(|p| p.tangents.is_some()),
            any(|p| p.uv0.is_some()),
            any(|p| p.uv1.is_some()),
            any(|p| p.colors.is_some()),
        );
        let mut normals = Vec::new();
        let mut tangents = Vec::new();
        let mut uv0 = Vec::new();
        let mut uv1 = Vec::new();
        let mut colors = Vec::new();
        for p in parts {
            let base = out.positions.len() as u32;
            let n = p.positions.len();
            out.positions.extend_from_slice(&p.positions);
            if has_n {
                normals.extend(p.normals.clone().unwrap_or_else(|| vec![Vec3::ZERO; n]));
            }
            if has_t {
                tangents.extend(p.tangents.unwrap_or_else(|| vec![Vec4::ZERO; n]));
            }
            if has_uv0 {
                uv0.extend(p.uv0.unwrap_or_else(|| vec![Vec2::ZERO; n]));
            }
            if has_uv1 {
                uv1.extend(p.uv1.unwrap_or_else(|| vec![Vec2::ZERO; n]));
            }
            if has_c {
                colors.extend(p.colors.unwrap_or_else(|| vec![Vec4::ONE; n]));
            }
            let smooth = p.normals.is_some();
            for t in p.triangles {
                out.indices.push([t[0] + base, t[1] + base, t[2] + base]);
                out.triangle_material.push(p.material);
                out.triangle_smooth.push(smooth);
            }
        }
        out.normals = has_n.then_some(normals);
        out.tangents = has_t.then_some(tangents);
        out.uv0 = has_uv0.then_some(uv0);
        out.uv1 = has_uv1.then_some(uv1);
        out.colors = has_c.then_some(colors);
        Ok(out)
    }

    /// Decodes a primitive's Draco stream into the values its accessors stand for.
    fn decode_draco(
        &mut self,
        what: &str,
        prim: &gltf::Primitive,
        ext: &serde_json::Value,
        positions: &gltf::Accessor,
    ) -> Result<(), LoadError> {
        let w = format!("{what}.extensions.{}", draco::NAME);
        let bad = |m: String| LoadError::invalid(self.file, &w, m);
        let view = ext
            .get("bufferView")
            .and_then(|v| v.as_u64())
            .and_then(|v| self.doc.views().nth(v as usize))
            .ok_or_else(|| bad("bufferView is missing or out of range".into()))?;
        let stream = self.buffers.view_data(&view)?;
        let ids = draco::attribute_ids(ext).map_err(bad)?;
        let points = positions.count();
        let index_count = prim.indices().map_or(points, |a| a.count());
        let decoded = draco::decode(stream, points, index_count / 3).map_err(bad)?;
        if decoded.points != points {
            return Err(bad(format!(
                "decodes to {} points, POSITION declares {points}",
                decoded.points
            )));
        }
        let mut values = HashMap::new();
        for (semantic, acc) in prim.attributes() {
            let Some(&id) = ids.get(&semantic.to_string()) else {
                continue;
            };
            let components = acc.dimensions().multiplicity();
            let v = decoded
                .attribute(id, components, acc.normalized())
                .map_err(bad)?;
            if acc.count() != points {
                return Err(bad(format!(
                    "accessor {} declares {} elements, the stream has {points}",
                    acc.index(),
                    acc.count()
                )));
            }
            values.insert(acc.index(), v);
        }
        let mut indices = HashMap::new();
        if let Some(acc) = prim.indices() {
            if decoded.indices.len() != acc.count() {
                return Err(bad(format!(
                    "decodes to {} indices, the accessor declares {}",
                    decoded.indices.len(),
                    acc.count()
                )));
            }
            indices.insert(acc.index(), decoded.indices);
        }
        self.stats.draco_primitives += 1;
        self.buffers.draco_values = values;
        self.buffers.draco_indices = indices;
        Ok(())
    }

    /// The morph targets of a primitive with a nonzero weight, read.
    fn morph_targets(
        &self,
        what: &str,
        prim: &gltf::Primitive,
        weights: &[f32],
        n: usize,
    ) -> Result<Vec<skinning::Target>, LoadError> {
        let mut out = Vec::new();
        for (ti, target) in prim.morph_targets().enumerate() {
            let weight = weights.get(ti).copied().unwrap_or(0.0);
            if weight == 0.0 {
                continue;
            }
            let read =
                |acc: Option<gltf::Accessor>, name: &str| -> Result<Option<Vec<Vec3>>, LoadError> {
                    let Some(acc) = acc else { return Ok(None) };
                    let w = format!("{what}.targets[{ti}].{name}");
                    let (v, _) = self.buffers.read_f32(&w, &acc, &[Dimensions::Vec3])?;
                    if v.len() / 3 != n {
                        return Err(LoadError::invalid(
                            self.file,
                            w,
                            format!("has {} elements but POSITION has {n}", v.len() / 3),
                        ));
                    }
                    if v.iter().any(|x| !x.is_finite()) {
                        return Err(LoadError::invalid(
                            self.file,
                            w,
                            "a value is NaN or infinite",
                        ));
                    }
                    Ok(Some(to_vec3(v)))
                };
            out.push(skinning::Target {
                weight,
                positions: read(target.positions(), "POSITION")?,
                normals: read(target.normals(), "NORMAL")?,
                tangents: read(target.tangents(), "TANGENT")?,
            });
        }
        Ok(out)
    }

    /// Every JOINTS_n / WEIGHTS_n pair of a skinned primitive, checked against the
    /// skin's joint count.
    fn influences(
        &self,
        what: &str,
        prim: &gltf::Primitive,
        n: usize,
        joint_count: usize,
    ) -> Result<Vec<skinning::Influences>, LoadError> {
        use gltf::accessor::DataType;
        let mut sets = Vec::new();
        for k in 0.. {
            let (ja, wa) = (
                prim.get(&gltf::Semantic::Joints(k)),
                prim.get(&gltf::Semantic::Weights(k)),
            );
            let (jw, ww) = (
                format!("{what}.attributes.JOINTS_{k}"),
                format!("{what}.attributes.WEIGHTS_{k}"),
            );
            let (ja, wa) = match (ja, wa) {
                (None, None) => break,
                (Some(j), Some(w)) => (j, w),
                (None, Some(_)) => {
                    return Err(LoadError::invalid(self.file, jw, "missing beside WEIGHTS"))
                }
                (Some(_), None) => {
                    return Err(LoadError::invalid(self.file, ww, "missing beside JOINTS"))
                }
            };
            if !matches!(ja.data_type(), DataType::U8 | DataType::U16) || ja.normalized() {
                return Err(LoadError::invalid(
                    self.file,
                    jw,
                    "joint indices must be unsigned bytes or shorts",
                ));
            }
            let (j, _) = self.buffers.read_f32(&jw, &ja, &[Dimensions::Vec4])?;
            let (w, _) = self.buffers.read_f32(&ww, &wa, &[Dimensions::Vec4])?;
            for (name, len) in [(&jw, j.len()), (&ww, w.len())] {
                if len / 4 != n {
                    return Err(LoadError::invalid(
                        self.file,
                        name.as_str(),
                        format!("has {} elements but POSITION has {n}", len / 4),
                    ));
                }
            }
            let mut joints = Vec::with_capacity(n);
            let mut weights = Vec::with_capacity(n);
            for (i, (jc, wc)) in j.chunks_exact(4).zip(w.chunks_exact(4)).enumerate() {
                let mut ji = [0u32; 4];
                let mut wi = [0f32; 4];
                for c in 0..4 {
                    if !wc[c].is_finite() {
                        return Err(LoadError::invalid(
                            self.file,
                            ww,
                            format!("vertex {i}: a weight is NaN or infinite"),
                        ));
                    }
                    // An unused slot (weight 0) may name any joint.
                    if wc[c] != 0.0 {
                        if jc[c] as usize >= joint_count {
                            return Err(LoadError::invalid(
                                self.file,
                                jw,
                                format!(
                                    "vertex {i} names joint {} of a skin with {joint_count}",
                                    jc[c]
                                ),
                            ));
                        }
                        ji[c] = jc[c] as u32;
                        wi[c] = wc[c];
                    }
                }
                joints.push(ji);
                weights.push(wi);
            }
            sets.push(skinning::Influences { joints, weights });
        }
        if sets.is_empty() {
            return Err(LoadError::invalid(
                self.file,
                format!("{what}.attributes.JOINTS_0"),
                "missing on a skinned mesh",
            ));
        }
        Ok(sets)
    }

    fn primitive(
        &mut self,
        what: &str,
        prim: &gltf::Primitive,
        materials: &[Material],
        default_material: u32,
        pose: &MeshPose,
    ) -> Result<Option<Primitive>, LoadError> {
        use gltf::mesh::Mode;
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.warn(format!(
                "primitives of mode {mode:?} are skipped (only triangles render)"
            ));
            self.stats.skipped_primitives += 1;
            return Ok(None);
        }
        let pos_acc = prim.get(&gltf::Semantic::Positions).ok_or_else(|| {
            LoadError::invalid(self.file, format!("{what}.attributes.POSITION"), "missing")
        })?;
        self.buffers.draco_values.clear();
        self.buffers.draco_indices.clear();
        if let Some(ext) = prim.extension_value(draco::NAME) {
            self.decode_draco(what, prim, ext, &pos_acc)?;
        }
        let pwhat = format!("{what}.attributes.POSITION");
        let mut positions = to_vec3(
            self.buffers
                .read_f32(&pwhat, &pos_acc, &[Dimensions::Vec3])?
                .0,
        );
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(LoadError::invalid(
                self.file,
                pwhat,
                format!(
                    "vertex {i} of accessor {} is NaN or infinite",
                    pos_acc.index()
                ),
            ));
        }
        let n = positions.len();
        let attr = |sem: gltf::Semantic,
                    name: &str,
                    dims: &[Dimensions]|
         -> Result<Option<(Vec<f32>, usize)>, LoadError> {
            match prim.get(&sem) {
                None => Ok(None),
                Some(acc) => {
                    let w = format!("{what}.attributes.{name}");
                    let (v, k) = self.buffers.read_f32(&w, &acc, dims)?;
                    if v.len() / k != n {
                        return Err(LoadError::invalid(
                            self.file,
                            w,
                            format!("has {} elements but POSITION has {n}", v.len() / k),
                        ));
                    }
                    Ok(Some((v, k)))
                }
            }
        };
        let mut normals =
            attr(gltf::Semantic::Normals, "NORMAL", &[Dimensions::Vec3])?.map(|(v, _)| {
                to_vec3(v)
                    .into_iter()
                    .map(|n| {
                        if n.is_finite() {
                            n.normalize_or_zero()
                        } else {
                            Vec3::ZERO
                        }
                    })
                    .collect::<Vec<_>>()
            });
        let mut tangents = attr(gltf::Semantic::Tangents, "TANGENT", &[Dimensions::Vec4])?
            .map(|(v, _)| to_vec4(v));
        if pose.weights.iter().any(|&w| w != 0.0) {
            let targets = self.morph_targets(what, prim, pose.weights, n)?;
            skinning::morph(
                &mut positions,
                normals.as_mut(),
                tangents.as_mut(),
                &targets,
            );
        }
        if let Some(joints) = pose.joints {
            let sets = self.influences(what, prim, n, joints.len())?;
            skinning::skin(
                &mut positions,
                normals.as_mut(),
                tangents.as_mut(),
                &sets,
                joints,
            );
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(LoadError::invalid(
                self.file,
                &pwhat,
                format!("vertex {i} is NaN or infinite once posed (morph targets, skin)"),
            ));
        }
        let uv0 = attr(
            gltf::Semantic::TexCoords(0),
            "TEXCOORD_0",
            &[Dimensions::Vec2],
        )?
        .map(|(v, _)| to_vec2(v));
        let uv1 = attr(
            gltf::Semantic::TexCoords(1),
            "TEXCOORD_1",
            &[Dimensions::Vec2],
        )?
        .map(|(v, _)| to_vec2(v));
        let colors = attr(
            gltf::Semantic::Colors(0),
            "COLOR_0",
            &[Dimensions::Vec3, Dimensions::Vec4],
        )?
        .map(|(v, k)| {
            if k == 3 {
                v.chunks_exact(3)
                    .map(|c| Vec4::new(c[0], c[1], c[2], 1.0))
                    .collect()
            } else {
                to_vec4(v)
            }
        });

        let index_list: Vec<u32> = match prim.indices() {
            Some(acc) => {
                let w = format!("{what}.indices");
                let idx = self.buffers.read_indices(&w, &acc)?;
                if let Some(bad) = idx.iter().find(|&&i| i as usize >= n) {
                    return Err(LoadError::invalid(
                        self.file,
                        w,
                        format!("index {bad} out of range: the primitive has {n} vertices"),
                    ));
                }
                idx
            }
            None => (0..n as u32).collect(),
        };
        let mut triangles: Vec<[u32; 3]> = match mode {
            Mode::Triangles => index_list
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            Mode::TriangleStrip => (0..index_list.len().saturating_sub(2))
                .map(|i| {
                    let odd = i % 2;
                    [
                        index_list[i],
                        index_list[i + 1 + odd],
                        index_list[i + 2 - odd],
                    ]
                })
                .collect(),
            _ => (1..index_list.len().saturating_sub(1))
                .map(|i| [index_list[i], index_list[i + 1], index_list[0]])
                .collect(),
        };
        let before = triangles.len();
        triangles.retain(|t| {
            let [a, b, c] = [
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            ];
            let area2 = (b - a).cross(c - a).length_squared();
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2] && area2 > 0.0 && area2.is_finite()
        });
        self.stats.degenerate_triangles += before - triangles.len();

        let material = prim
            .material()
            .index()
            .map(|i| i as u32)
            .unwrap_or(default_material);
        let mut p = Primitive {
            positions,
            normals,
            tangents,
            uv0,
            uv1,
            colors,
            triangles,
            material,
        };
        let mat = &materials[material as usize];
        // MikkTSpace tangents for the normal map, or else for the coat's own one.
        let mapped = mat
            .normal_tex
            .or(mat.clearcoat_normal_tex.filter(|_| mat.clearcoat > 0.0));
        if let (Some(nt), None) = (mapped, &p.tangents) {
            let uvs = if nt.texcoord == 0 { &p.uv0 } else { &p.uv1 };
            if uvs.is_some() {
                p = p.with_mikktspace_tangents(nt.texcoord);
            } else {
                self.warn(format!(
                    "{what}: normal map without TEXCOORD_{} is ignored",
                    nt.texcoord
                ));
            }
        }
        Ok(Some(p))
    }
}

/// What poses one mesh: its morph weights, and for a skinned one its joints' matrices.
struct MeshPose<'p> {
    weights: &'p [f32],
    joints: Option<&'p [DMat4]>,
}

/// Every node's local transform and morph weights in the chosen frame.
struct Posed {
    locals: Vec<DMat4>,
    weights: Vec<Option<Vec<f32>>>,
    parents: Vec<Option<usize>>,
}

impl Posed {
    /// A node's world transform, through its parents; `None` for a cycle.
    fn world(&self, mut node: usize) -> Option<DMat4> {
        let mut m = DMat4::IDENTITY;
        for _ in 0..=self.locals.len() {
            m = self.locals[node] * m;
            match self.parents[node] {
                None => return Some(m),
                Some(p) => node = p,
            }
        }
        None
    }
}

/// The most memory the world-space copies of the instances and their acceleration
/// structure may be estimated to need: a file of a few kilobytes can claim millions of
/// instances, and is refused from the claim rather than when the allocation fails.
pub const WORLD_GEOMETRY_LIMIT: u64 = 8 << 30;

/// A world-space triangle's indices, material and flag, and its share of the BVH.
const WORLD_BYTES_PER_TRIANGLE: u64 = 17 + 64;

/// A placement and its share of the top-level tree.
const PLACEMENT_BYTES: u64 = 256;

/// The least a copy of `mesh` costs in world space (its vertices' positions, normals,
/// tangents and texture coordinates, and its triangles).
fn world_bytes(mesh: &Mesh) -> u64 {
    mesh.positions.len() as u64 * 48 + mesh.indices.len() as u64 * WORLD_BYTES_PER_TRIANGLE
}

/// Instances are copied into world space: refuse a scene whose copies exceed what the
/// 32-bit vertex indices address, or the memory limit, before anything that size is
/// allocated. The estimate counts the flattened vertex and triangle arrays and the
/// built-in BVH's measured 64 bytes per triangle.
fn check_flattened_size(
    file: &Path,
    meshes: &[Mesh],
    instances: &[Instance],
    instanced_mesh: &[bool],
) -> Result<(), LoadError> {
    let (mut vertices, mut triangles, mut bytes) = (0u64, 0u64, 0u64);
    let mut counted = vec![false; meshes.len()];
    for inst in instances {
        let k = inst.mesh as usize;
        let m = &meshes[k];
        if instanced_mesh[k] {
            // Stored once, placed many times.
            bytes += PLACEMENT_BYTES;
            if !std::mem::replace(&mut counted[k], true) {
                bytes += world_bytes(m);
            }
            continue;
        }
        vertices += m.positions.len() as u64;
        triangles += m.indices.len() as u64;
        bytes += world_bytes(m);
    }
    // Second texture coordinates and colours are stored for every vertex once any
    // mesh has them.
    let uv1 = meshes.iter().any(|m| m.uv1.is_some());
    let colors = meshes.iter().any(|m| m.colors.is_some());
    bytes += vertices * (if uv1 { 8 } else { 0 } + if colors { 16 } else { 0 });
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    if vertices > u32::MAX as u64 || triangles > u32::MAX as u64 || bytes > WORLD_GEOMETRY_LIMIT {
        return Err(LoadError::invalid(
            file,
            "nodes",
            format!(
                "the instances make {triangles} triangles and {vertices} vertices in world space, about {:.1} GiB with the BVH: more than halfway takes (2³² − 1 of each, {:.0} GiB)",
                gib(bytes),
                gib(WORLD_GEOMETRY_LIMIT)
            ),
        ));
    }
    Ok(())
}

struct TextureRefSource<'a> {
    tex: gltf::texture::Texture<'a>,
    tex_coord: u32,
    /// The raw `KHR_texture_transform` object, if any.
    transform: Option<&'a serde_json::Value>,
}

/// `KHR_texture_transform` from its raw JSON: the matrix and the `texCoord` override.
/// Missing or malformed members take the extension's defaults.
fn raw_transform(v: &serde_json::Value) -> ([f32; 6], Option<u32>) {
    let pair = |key: &str, default: [f32; 2]| {
        v.get(key)
            .and_then(serde_json::Value::as_array)
            .filter(|a| a.len() == 2)
            .and_then(|a| Some([a[0].as_f64()? as f32, a[1].as_f64()? as f32]))
            .filter(|p| p.iter().all(|x| x.is_finite()))
            .unwrap_or(default)
    };
    let rotation = v
        .get("rotation")
        .and_then(serde_json::Value::as_f64)
        .map(|r| r as f32)
        .filter(|r| r.is_finite())
        .unwrap_or(0.0);
    let texcoord = v
        .get("texCoord")
        .and_then(serde_json::Value::as_u64)
        .map(|t| t.min(u32::MAX as u64) as u32);
    (
        texture_transform(
            pair("offset", [0.0, 0.0]),
            rotation,
            pair("scale", [1.0, 1.0]),
        ),
        texcoord,
    )
}

struct Primitive {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    tangents: Option<Vec<Vec4>>,
    uv0: Option<Vec<Vec2>>,
    uv1: Option<Vec<Vec2>>,
    colors: Option<Vec<Vec4>>,
    triangles: Vec<[u32; 3]>,
    material: u32,
}

impl Primitive {
    /// De-indexes the primitive and fills in MikkTSpace tangents (flat normals where
    /// the file has none).
    fn with_mikktspace_tangents(self, texcoord: u32) -> Primitive {
        let corners: Vec<u32> = self.triangles.iter().flatten().copied().collect();
        let pick3 = |v: &Vec<Vec3>| corners.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
        let pick2 = |v: &Vec<Vec2>| corners.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
        let positions = pick3(&self.positions);
        let normals = match &self.normals {
            Some(n) => pick3(n),
            None => positions
                .chunks_exact(3)
                .flat_map(|t| {
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
                    [n, n, n]
                })
                .collect(),
        };
        let uv0 = self.uv0.as_ref().map(pick2);
        let uv1 = self.uv1.as_ref().map(pick2);
        let uvs = if texcoord == 0 {
            uv0.as_ref()
        } else {
            uv1.as_ref()
        };
        let tangents = uvs.and_then(|uv| super::tangents::generate(&positions, &normals, uv));
        let colors = self
            .colors
            .as_ref()
            .map(|c| corners.iter().map(|&i| c[i as usize]).collect());
        let triangles = (0..self.triangles.len() as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        Primitive {
            positions,
            normals: Some(normals),
            tangents,
            uv0,
            uv1,
            colors,
            triangles,
            material: self.material,
        }
    }
}

/// The point the scene is moved to the origin from: the centre of its bounds when it
/// lies farther from the origin than four times its size, else zero. Single-precision
/// coordinates far out lose the scene's detail (at 10⁵ they are 1/128 apart) and the
/// ray offsets, a few ulps of those coordinates, grow with them; a rigid translation
/// changes no image.
fn recentre(meshes: &[Mesh], instances: &[Instance], worlds: &[DMat4]) -> DVec3 {
    let local_bounds: Vec<Bounds> = meshes
        .iter()
        .map(|m| {
            let mut b = Bounds::EMPTY;
            m.positions.iter().for_each(|&p| b.grow(p));
            b
        })
        .collect();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for (inst, w) in instances.iter().zip(worlds) {
        let local = &local_bounds[inst.mesh as usize];
        if local.is_empty() {
            continue;
        }
        let (a, b) = (local.min.as_dvec3(), local.max.as_dvec3());
        for corner in 0..8 {
            let p = DVec3::new(
                if corner & 1 == 0 { a.x } else { b.x },
                if corner & 2 == 0 { a.y } else { b.y },
                if corner & 4 == 0 { a.z } else { b.z },
            );
            let q = w.transform_point3(p);
            lo = lo.min(q);
            hi = hi.max(q);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return DVec3::ZERO;
    }
    let centre = (lo + hi) * 0.5;
    let size = (hi - lo).max_element();
    if centre.abs().max_element() > 4.0 * size {
        centre
    } else {
        DVec3::ZERO
    }
}

fn to_vec2(v: Vec<f32>) -> Vec<Vec2> {
    v.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect()
}
fn to_vec3(v: Vec<f32>) -> Vec<Vec3> {
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}
fn to_vec4(v: Vec<f32>) -> Vec<Vec4> {
    v.chunks_exact(4)
        .map(|c| Vec4::new(c[0], c[1], c[2], c[3]))
        .collect()
}
