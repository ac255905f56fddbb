//! Textures: decoded pixel arrays tagged sRGB or linear, and their filtered lookup.

use glam::{Vec2, Vec4};

/// Refuse images whose declared size would need more memory than this many texels
/// before decoding them (a tiny file can claim a huge canvas).
pub const MAX_TEXELS: u64 = 1 << 28;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

#[derive(Clone, Debug)]
pub enum Texels {
    Rgba8(Vec<[u8; 4]>),
    Rgba16(Vec<[u16; 4]>),
}

#[derive(Clone, Debug)]
pub struct Texture {
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// sRGB-encoded colour (base colour, emissive) is decoded to linear on lookup.
    pub srgb: bool,
    pub texels: Texels,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub nearest: bool,
}

/// A material's reference to a texture: which texture, which `TEXCOORD_n`, and the
/// `KHR_texture_transform` as a 2×3 affine matrix (row-major: u' = m0·u + m1·v + m2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    pub texture: u32,
    pub texcoord: u32,
    pub transform: Option<[f32; 6]>,
}

impl TextureRef {
    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        match self.transform {
            None => uv,
            Some(m) => Vec2::new(
                m[0] * uv.x + m[1] * uv.y + m[2],
                m[3] * uv.x + m[4] * uv.y + m[5],
            ),
        }
    }
}

/// The glTF `KHR_texture_transform` matrix: T · R · S.
pub fn texture_transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> [f32; 6] {
    let (s, c) = rotation.sin_cos();
    [
        c * scale[0],
        s * scale[1],
        offset[0],
        -s * scale[0],
        c * scale[1],
        offset[1],
    ]
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// 8-bit sRGB → linear, computed once.
fn srgb8_lut() -> &'static [f32; 256] {
    static LUT: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

impl Texture {
    /// Decodes an encoded image (PNG, JPEG, WebP, or KTX2 with Basis Universal).
    /// `name` names it in errors.
    pub fn decode(bytes: &[u8], mime: Option<&str>, name: &str) -> Result<Texture, String> {
        use image::ImageDecoder;
        if mime == Some("image/ktx2") || (mime.is_none() && bytes.starts_with(&super::ktx2::MAGIC))
        {
            return super::ktx2::decode(bytes, name);
        }
        let format = match mime {
            Some("image/png") => Some(image::ImageFormat::Png),
            Some("image/jpeg") => Some(image::ImageFormat::Jpeg),
            Some("image/webp") => Some(image::ImageFormat::WebP),
            Some(other) => return Err(format!("unsupported image type {other}")),
            None => None,
        };
        let format = match format {
            Some(f) => f,
            None => image::guess_format(bytes).map_err(|_| {
                "unrecognised image format (PNG, JPEG, WebP or KTX2 expected)".to_string()
            })?,
        };
        if !matches!(
            format,
            image::ImageFormat::Png | image::ImageFormat::Jpeg | image::ImageFormat::WebP
        ) {
            return Err(format!("unsupported image format {format:?}"));
        }
        let reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let decoder = reader
            .into_decoder()
            .map_err(|e| format!("undecodable image: {e}"))?;
        let (w, h) = decoder.dimensions();
        if w == 0 || h == 0 {
            return Err("image has zero size".into());
        }
        if u64::from(w) * u64::from(h) > MAX_TEXELS {
            return Err(format!(
                "image of {w}×{h} texels exceeds the limit of {MAX_TEXELS}"
            ));
        }
        let sixteen = matches!(
            decoder.color_type(),
            image::ColorType::L16
                | image::ColorType::La16
                | image::ColorType::Rgb16
                | image::ColorType::Rgba16
        );
        let img = image::DynamicImage::from_decoder(decoder)
            .map_err(|e| format!("undecodable image: {e}"))?;
        let texels = if sixteen {
            Texels::Rgba16(img.into_rgba16().pixels().map(|p| p.0).collect())
        } else {
            Texels::Rgba8(img.into_rgba8().pixels().map(|p| p.0).collect())
        };
        Ok(Texture {
            name: name.to_string(),
            width: w,
            height: h,
            srgb: false,
            texels,
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            nearest: false,
        })
    }

    /// A texture from linear float texels (tests, generated scenes).
    pub fn from_rgba8(width: u32, height: u32, texels: Vec<[u8; 4]>, srgb: bool) -> Texture {
        assert_eq!(texels.len(), (width * height) as usize);
        Texture {
            name: String::new(),
            width,
            height,
            srgb,
            texels: Texels::Rgba8(texels),
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            nearest: false,
        }
    }

    #[inline]
    fn texel(&self, x: u32, y: u32) -> Vec4 {
        let i = (y * self.width + x) as usize;
        match &self.texels {
            Texels::Rgba8(t) => {
                let p = t[i];
                if self.srgb {
                    let lut = srgb8_lut();
                    Vec4::new(
                        lut[p[0] as usize],
                        lut[p[1] as usize],
                        lut[p[2] as usize],
                        p[3] as f32 / 255.0,
                    )
                } else {
                    Vec4::new(p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32) / 255.0
                }
            }
            Texels::Rgba16(t) => {
                let p = t[i];
                let v = Vec4::new(p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32) / 65535.0;
                if self.srgb {
                    Vec4::new(
                        srgb_to_linear(v.x),
                        srgb_to_linear(v.y),
                        srgb_to_linear(v.z),
                        v.w,
                    )
                } else {
                    v
                }
            }
        }
    }

    /// Wraps an integer texel coordinate into `0..n`.
    #[inline]
    fn wrap(i: i64, n: u32, mode: Wrap) -> u32 {
        let n = n as i64;
        let r = match mode {
            Wrap::Clamp => i.clamp(0, n - 1),
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::Mirror => {
                let p = i.rem_euclid(2 * n);
                if p < n {
                    p
                } else {
                    2 * n - 1 - p
                }
            }
        };
        r as u32
    }

    /// Linear RGBA at `uv` (glTF convention: v = 0 is the image's top row), bilinear
    /// unless the sampler asks for nearest.
    pub fn lookup(&self, uv: Vec2) -> Vec4 {
        if !uv.is_finite() {
            return self.texel(0, 0);
        }
        // Limit the range so the integer conversion below cannot overflow.
        let u = (uv.x as f64).clamp(-1e9, 1e9) * self.width as f64;
        let v = (uv.y as f64).clamp(-1e9, 1e9) * self.height as f64;
        if self.nearest {
            let x = Self::wrap(u.floor() as i64, self.width, self.wrap_s);
            let y = Self::wrap(v.floor() as i64, self.height, self.wrap_t);
            return self.texel(x, y);
        }
        let (fu, fv) = (u - 0.5, v - 0.5);
        let (x0, y0) = (fu.floor(), fv.floor());
        let (tx, ty) = ((fu - x0) as f32, (fv - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let xa = Self::wrap(x0, self.width, self.wrap_s);
        let xb = Self::wrap(x0 + 1, self.width, self.wrap_s);
        let ya = Self::wrap(y0, self.height, self.wrap_t);
        let yb = Self::wrap(y0 + 1, self.height, self.wrap_t);
        let top = self.texel(xa, ya).lerp(self.texel(xb, ya), tx);
        let bottom = self.texel(xa, yb).lerp(self.texel(xb, yb), tx);
        top.lerp(bottom, ty)
    }

    pub fn memory_bytes(&self) -> usize {
        match &self.texels {
            Texels::Rgba8(t) => t.len() * 4,
            Texels::Rgba16(t) => t.len() * 8,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_modes() {
        assert_eq!(Texture::wrap(-1, 4, Wrap::Repeat), 3);
        assert_eq!(Texture::wrap(4, 4, Wrap::Repeat), 0);
        assert_eq!(Texture::wrap(-1, 4, Wrap::Clamp), 0);
        assert_eq!(Texture::wrap(9, 4, Wrap::Clamp), 3);
        assert_eq!(Texture::wrap(4, 4, Wrap::Mirror), 3);
        assert_eq!(Texture::wrap(-1, 4, Wrap::Mirror), 0);
        assert_eq!(Texture::wrap(8, 4, Wrap::Mirror), 0);
    }

    #[test]
    fn bilinear_interpolates_between_texel_centres() {
        let t = Texture {
            wrap_s: Wrap::Clamp,
            wrap_t: Wrap::Clamp,
            ..Texture::from_rgba8(2, 1, vec![[0, 0, 0, 255], [255, 255, 255, 255]], false)
        };
        assert!((t.lookup(Vec2::new(0.25, 0.5)).x - 0.0).abs() < 1e-6);
        assert!((t.lookup(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        assert!((t.lookup(Vec2::new(0.75, 0.5)).x - 1.0).abs() < 1e-6);
    }

    #[test]
    fn srgb_decoding() {
        let t = Texture::from_rgba8(1, 1, vec![[188, 255, 0, 255]], true);
        let v = t.lookup(Vec2::splat(0.5));
        assert!((v.x - 0.5029).abs() < 1e-3, "{v}");
        assert_eq!(v.y, 1.0);
    }

    #[test]
    fn transform_matches_spec_order() {
        // Scale then rotate by 90° then offset, as KHR_texture_transform defines.
        let m = texture_transform([0.5, 0.0], std::f32::consts::FRAC_PI_2, [2.0, 1.0]);
        let r = TextureRef {
            texture: 0,
            texcoord: 0,
            transform: Some(m),
        };
        let p = r.apply(Vec2::new(1.0, 0.0));
        assert!((p - Vec2::new(0.5, -2.0)).length() < 1e-5, "{p}");
    }
}
