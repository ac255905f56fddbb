//! `EXT_meshopt_compression` and `KHR_meshopt_compression`: buffer views stored as
//! meshoptimizer streams, decoded before any accessor reads them. The decoder is the
//! reference one, meshoptimizer itself (the `meshopt` crate builds its C++ source),
//! which is safe on untrusted input: a damaged stream fails or decodes to garbage that
//! the accessor checks downstream then refuse, never reads out of bounds.

use serde_json::Value;

/// The two names of the extension: the vendor one gltfpack writes, and the ratified
/// one (which adds the COLOR filter and the newer vertex codec version).
pub const NAMES: [&str; 2] = ["EXT_meshopt_compression", "KHR_meshopt_compression"];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
    Color,
}

/// One compressed buffer view: where its stream is and what it decodes to.
#[derive(Clone, Debug)]
pub struct Compressed {
    pub buffer: usize,
    pub offset: usize,
    pub length: usize,
    stride: usize,
    count: usize,
    mode: Mode,
    filter: Filter,
}

/// The meshopt codecs compress at most about 64:1 (two header bits per 16 bytes of a
/// byte lane); a stream claiming much more than this of output is refused before its
/// output is allocated.
const MAX_RATIO: usize = 128;

impl Compressed {
    /// Reads the extension object of a buffer view (`name` is the extension's).
    pub fn parse(name: &str, ext: &Value) -> Result<Compressed, String> {
        let uint = |key: &str, default: Option<usize>| -> Result<usize, String> {
            match ext.get(key) {
                None => default.ok_or_else(|| format!("{name}.{key} is missing")),
                Some(v) => v
                    .as_u64()
                    .map(|v| v as usize)
                    .ok_or_else(|| format!("{name}.{key} is not a non-negative integer")),
            }
        };
        let mode = match ext.get("mode").and_then(Value::as_str) {
            Some("ATTRIBUTES") => Mode::Attributes,
            Some("TRIANGLES") => Mode::Triangles,
            Some("INDICES") => Mode::Indices,
            _ => {
                return Err(format!(
                    "{name}.mode is not ATTRIBUTES, TRIANGLES or INDICES"
                ))
            }
        };
        let filter = match ext.get("filter").map(Value::as_str) {
            None | Some(Some("NONE")) => Filter::None,
            Some(Some("OCTAHEDRAL")) => Filter::Octahedral,
            Some(Some("QUATERNION")) => Filter::Quaternion,
            Some(Some("EXPONENTIAL")) => Filter::Exponential,
            Some(Some("COLOR")) if name == NAMES[1] => Filter::Color,
            _ => {
                return Err(format!(
                    "{name}.filter is not a filter the extension defines"
                ))
            }
        };
        let c = Compressed {
            buffer: uint("buffer", None)?,
            offset: uint("byteOffset", Some(0))?,
            length: uint("byteLength", None)?,
            stride: uint("byteStride", None)?,
            count: uint("count", None)?,
            mode,
            filter,
        };
        let stride_ok = match (mode, filter) {
            (Mode::Attributes, Filter::None) => {
                c.stride.is_multiple_of(4) && (4..=256).contains(&c.stride)
            }
            (Mode::Attributes, Filter::Octahedral | Filter::Color) => {
                c.stride == 4 || c.stride == 8
            }
            (Mode::Attributes, Filter::Quaternion) => c.stride == 8,
            (Mode::Attributes, Filter::Exponential) => {
                c.stride.is_multiple_of(4) && (4..=256).contains(&c.stride)
            }
            (_, Filter::None) => c.stride == 2 || c.stride == 4,
            _ => false,
        };
        if !stride_ok {
            return Err(format!(
                "{name}: byteStride {} does not suit mode {mode:?} with filter {filter:?}",
                c.stride
            ));
        }
        if mode == Mode::Triangles && !c.count.is_multiple_of(3) {
            return Err(format!(
                "{name}.count {} is not a whole number of triangles",
                c.count
            ));
        }
        let size = c.count.checked_mul(c.stride);
        if size.is_none_or(|s| s > c.length.saturating_mul(MAX_RATIO).saturating_add(4096)) {
            return Err(format!(
                "{name}: {} elements of {} bytes cannot come from a stream of {} bytes",
                c.count, c.stride, c.length
            ));
        }
        Ok(c)
    }

    /// The decoded bytes of the view, `count × byteStride` long. `stream` is the
    /// compressed range itself.
    pub fn decode(&self, stream: &[u8]) -> Result<Vec<u8>, String> {
        let failed = |e: meshopt::Error| format!("the compressed stream does not decode ({e:?})");
        match self.mode {
            Mode::Attributes => {
                let mut bytes = decode_vertices(stream, self.count, self.stride).map_err(failed)?;
                self.unfilter(&mut bytes);
                Ok(bytes)
            }
            Mode::Triangles | Mode::Indices => {
                let triangles = self.mode == Mode::Triangles;
                Ok(match self.stride {
                    2 => {
                        let v: Vec<u16> = if triangles {
                            meshopt::decode_index_buffer(stream, self.count)
                        } else {
                            meshopt::decode_index_sequence(stream, self.count)
                        }
                        .map_err(failed)?;
                        v.iter().flat_map(|i| i.to_le_bytes()).collect()
                    }
                    _ => {
                        let v: Vec<u32> = if triangles {
                            meshopt::decode_index_buffer(stream, self.count)
                        } else {
                            meshopt::decode_index_sequence(stream, self.count)
                        }
                        .map_err(failed)?;
                        v.iter().flat_map(|i| i.to_le_bytes()).collect()
                    }
                })
            }
        }
    }

    /// Undoes the view's filter in place (the filters work on typed elements, so the
    /// bytes go through them and back).
    fn unfilter(&self, bytes: &mut [u8]) {
        let i16s = |b: &[u8]| -> Vec<[i16; 4]> {
            b.chunks_exact(8)
                .map(|e| std::array::from_fn(|k| i16::from_le_bytes([e[2 * k], e[2 * k + 1]])))
                .collect()
        };
        let put_i16s = |v: &[[i16; 4]], b: &mut [u8]| {
            for (e, x) in b.chunks_exact_mut(8).zip(v) {
                for k in 0..4 {
                    e[2 * k..2 * k + 2].copy_from_slice(&x[k].to_le_bytes());
                }
            }
        };
        let i8s = |b: &[u8]| -> Vec<[i8; 4]> {
            b.chunks_exact(4)
                .map(|e| std::array::from_fn(|k| e[k] as i8))
                .collect()
        };
        let put_i8s = |v: &[[i8; 4]], b: &mut [u8]| {
            for (e, x) in b.chunks_exact_mut(4).zip(v) {
                for k in 0..4 {
                    e[k] = x[k] as u8;
                }
            }
        };
        match (self.filter, self.stride) {
            (Filter::None, _) => {}
            // The filters see only bytes and the element size (the crate passes the
            // slice's pointer and stride), so one signed element type serves the
            // octahedral filter's signed and the colour filter's unsigned components.
            (Filter::Octahedral | Filter::Color, 4) => {
                let mut v = i8s(bytes);
                if self.filter == Filter::Octahedral {
                    meshopt::decode_filter_oct(&mut v);
                } else {
                    meshopt::decode_filter_color(&mut v);
                }
                put_i8s(&v, bytes);
            }
            (Filter::Octahedral | Filter::Color, _) => {
                let mut v = i16s(bytes);
                if self.filter == Filter::Octahedral {
                    meshopt::decode_filter_oct(&mut v);
                } else {
                    meshopt::decode_filter_color(&mut v);
                }
                put_i16s(&v, bytes);
            }
            (Filter::Quaternion, _) => {
                let mut v = i16s(bytes);
                meshopt::decode_filter_quat(&mut v);
                put_i16s(&v, bytes);
            }
            (Filter::Exponential, _) => {
                // Each 32-bit word decodes on its own: one-word elements cover any stride.
                let mut v: Vec<[u32; 1]> = bytes
                    .chunks_exact(4)
                    .map(|e| [u32::from_le_bytes([e[0], e[1], e[2], e[3]])])
                    .collect();
                meshopt::decode_filter_exp(&mut v);
                for (e, x) in bytes.chunks_exact_mut(4).zip(&v) {
                    e.copy_from_slice(&x[0].to_le_bytes());
                }
            }
        }
    }
}

/// An element of `N` bytes: the vertex codec works on elements of the view's stride.
#[derive(Clone, Copy)]
struct Element<const N: usize>([u8; N]);

impl<const N: usize> Default for Element<N> {
    fn default() -> Self {
        Element([0; N])
    }
}

fn decode_as<const N: usize>(stream: &[u8], count: usize) -> meshopt::Result<Vec<u8>> {
    let v: Vec<Element<N>> = meshopt::decode_vertex_buffer(stream, count)?;
    Ok(v.iter().flat_map(|e| e.0).collect())
}

/// Decodes a vertex stream of `count` elements of `stride` bytes (a multiple of 4 up
/// to 256, checked by `parse`).
fn decode_vertices(stream: &[u8], count: usize, stride: usize) -> meshopt::Result<Vec<u8>> {
    macro_rules! by_stride {
        ($($n:literal)*) => {
            match stride {
                $($n => decode_as::<$n>(stream, count),)*
                _ => unreachable!("stride checked when parsed"),
            }
        };
    }
    by_stride!(4 8 12 16 20 24 28 32 36 40 44 48 52 56 60 64 68 72 76 80 84 88 92 96 100 104
        108 112 116 120 124 128 132 136 140 144 148 152 156 160 164 168 172 176 180 184 188
        192 196 200 204 208 212 216 220 224 228 232 236 240 244 248 252 256)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertex_and_index_streams_round_trip_through_the_reference_codec() {
        // 37 elements of 12 bytes with structure the codec exploits.
        let elements: Vec<[u8; 12]> = (0..37u8)
            .map(|i| std::array::from_fn(|k| i.wrapping_mul(7).wrapping_add(k as u8)))
            .collect();
        let stream = meshopt::encode_vertex_buffer(&elements).unwrap();
        let ext = serde_json::json!({"buffer": 0, "byteLength": stream.len(), "byteStride": 12,
            "count": 37, "mode": "ATTRIBUTES"});
        let c = Compressed::parse(NAMES[0], &ext).unwrap();
        assert_eq!(c.decode(&stream).unwrap(), elements.concat());

        let indices: Vec<u32> = vec![0, 1, 2, 2, 1, 3, 3, 1, 4, 7, 8, 9];
        let stream = meshopt::encode_index_buffer(&indices, 10).unwrap();
        let ext = serde_json::json!({"buffer": 0, "byteLength": stream.len(), "byteStride": 4,
            "count": 12, "mode": "TRIANGLES"});
        let c = Compressed::parse(NAMES[0], &ext).unwrap();
        let bytes = c.decode(&stream).unwrap();
        let back: Vec<u32> = bytes
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(back, indices);
        // A cut stream is an error, not garbage or a crash.
        assert!(c.decode(&stream[..stream.len() / 2]).is_err());
    }

    /// The colour filter through both element widths, against the colours the
    /// reference encoder was given (it quantises to the bits asked for).
    #[test]
    fn colour_filter_round_trips_in_8_and_16_bits() {
        let colours: Vec<[f32; 4]> = (0..40)
            .map(|i| {
                let t = i as f32 / 39.0;
                [t, 1.0 - t, (3.0 * t).fract(), 0.5 + 0.5 * t]
            })
            .collect();
        let decoded = |stride: usize, stream: Vec<u8>| {
            let ext = serde_json::json!({"buffer": 0, "byteLength": stream.len(),
                "byteStride": stride, "count": colours.len(), "mode": "ATTRIBUTES",
                "filter": "COLOR"});
            Compressed::parse(NAMES[1], &ext)
                .unwrap()
                .decode(&stream)
                .unwrap()
        };
        let bytes = decoded(
            4,
            meshopt::encode_vertex_buffer(&meshopt::encode_filter_color::<u8>(&colours, 8))
                .unwrap(),
        );
        for (c, d) in colours.iter().zip(bytes.chunks_exact(4)) {
            for k in 0..4 {
                let e = (d[k] as f32 / 255.0 - c[k]).abs();
                assert!(e <= 2.5 / 255.0, "{c:?} against {d:?}");
            }
        }
        let bytes = decoded(
            8,
            meshopt::encode_vertex_buffer(&meshopt::encode_filter_color::<u16>(&colours, 16))
                .unwrap(),
        );
        for (c, d) in colours.iter().zip(bytes.chunks_exact(8)) {
            for k in 0..4 {
                let v = u16::from_le_bytes([d[2 * k], d[2 * k + 1]]) as f32 / 65535.0;
                assert!((v - c[k]).abs() <= 3.0 / 65535.0, "{c:?} against {d:?}");
            }
        }
    }

    #[test]
    fn impossible_sizes_are_refused_before_decoding() {
        let ext = serde_json::json!({"buffer": 0, "byteLength": 10, "byteStride": 16,
            "count": 1_000_000_000u64, "mode": "ATTRIBUTES"});
        let e = Compressed::parse(NAMES[0], &ext).unwrap_err();
        assert!(e.contains("cannot come from a stream of 10 bytes"), "{e}");
        let ext = serde_json::json!({"buffer": 0, "byteLength": 10, "byteStride": 6,
            "count": 1, "mode": "ATTRIBUTES"});
        assert!(Compressed::parse(NAMES[0], &ext).is_err());
        let ext = serde_json::json!({"buffer": 0, "byteLength": 10, "byteStride": 8,
            "count": 1, "mode": "ATTRIBUTES", "filter": "COLOR"});
        assert!(
            Compressed::parse(NAMES[0], &ext).is_err(),
            "COLOR is the KHR extension's"
        );
        assert!(Compressed::parse(NAMES[1], &ext).is_ok());
    }
}
