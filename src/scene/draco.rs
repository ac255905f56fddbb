//! `KHR_draco_mesh_compression`: a primitive's attributes and indices stored as one
//! Draco stream, decoded by `draco-core` (a pure-Rust decoder of the Draco bitstream,
//! tested by its authors against the reference C++ library's fixtures and checked
//! here against files from Draco's own encoder, see tests/compressed.rs). The decoded
//! values then stand in for the primitive's accessors, which in such a file describe
//! the data but have no bytes.

use std::collections::HashMap;

use draco_core::{DataType, DecodeLimits, DecoderBuffer, Mesh, MeshDecoder};

pub const NAME: &str = "KHR_draco_mesh_compression";

/// A decoded stream: its point count and triangles, and each attribute's values by
/// the unique id the extension names it with.
pub struct Decoded {
    pub points: usize,
    pub indices: Vec<u32>,
    mesh: Mesh,
}

/// Decodes a Draco mesh stream. `max_points` and `max_faces` are what the
/// primitive's accessors declare: a stream claiming more is refused before it is
/// allocated.
pub fn decode(stream: &[u8], max_points: usize, max_faces: usize) -> Result<Decoded, String> {
    let limits = DecodeLimits::default()
        .with_max_points(max_points as u64)
        .with_max_faces(max_faces as u64);
    let mut buffer = DecoderBuffer::new(stream).with_limits(limits);
    let mut mesh = Mesh::new();
    MeshDecoder::new()
        .decode(&mut buffer, &mut mesh)
        .map_err(|e| format!("the Draco stream does not decode ({e})"))?;
    let points = mesh.num_points();
    let mut indices = Vec::with_capacity(mesh.num_faces() * 3);
    for face in mesh.faces() {
        for p in face {
            if p.0 as usize >= points {
                return Err(format!("the Draco stream names point {} of {points}", p.0));
            }
            indices.push(p.0);
        }
    }
    Ok(Decoded {
        points,
        indices,
        mesh,
    })
}

impl Decoded {
    /// The values of the attribute with this unique id, `components` per point, as
    /// glTF reads them: integers of a normalized accessor scaled to [0, 1] or
    /// [−1, 1], others as they are.
    pub fn attribute(
        &self,
        unique_id: u32,
        components: usize,
        normalized: bool,
    ) -> Result<Vec<f32>, String> {
        let a = self
            .mesh
            .attribute_by_unique_id(unique_id)
            .ok_or_else(|| format!("the Draco stream has no attribute {unique_id}"))?;
        if (a.num_components() as usize) < components {
            return Err(format!(
                "Draco attribute {unique_id} has {} components, the accessor {components}",
                a.num_components()
            ));
        }
        let mut v = a.read_f32s(self.points, components);
        if normalized {
            let scale = match a.data_type() {
                DataType::Uint8 => Some((255.0, 0.0)),
                DataType::Int8 => Some((127.0, -1.0)),
                DataType::Uint16 => Some((65535.0, 0.0)),
                DataType::Int16 => Some((32767.0, -1.0)),
                _ => None,
            };
            if let Some((s, floor)) = scale {
                v.iter_mut().for_each(|x| *x = (*x / s).max(floor));
            }
        }
        Ok(v)
    }
}

/// The extension object's `attributes`: glTF semantic → Draco unique id.
pub fn attribute_ids(ext: &serde_json::Value) -> Result<HashMap<String, u32>, String> {
    let map = ext
        .get("attributes")
        .and_then(|a| a.as_object())
        .ok_or_else(|| format!("{NAME}.attributes is missing or not an object"))?;
    map.iter()
        .map(|(k, v)| {
            let id = v
                .as_u64()
                .filter(|&id| id <= u32::MAX as u64)
                .ok_or_else(|| format!("{NAME}.attributes.{k} is not a Draco attribute id"))?;
            Ok((k.clone(), id as u32))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_an_error() {
        assert!(decode(&[], 10, 10).is_err());
        assert!(decode(b"DRACO\x02\x02\x01\x01\x00\x00", 10, 10).is_err());
        let e = attribute_ids(&serde_json::json!({"attributes": {"POSITION": -1}})).unwrap_err();
        assert!(e.contains("POSITION"), "{e}");
    }
}
