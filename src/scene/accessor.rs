//! Bounds-checked accessor reading. Every count, offset and stride comes from an
//! untrusted file, so each is checked against the buffer it claims before anything is
//! allocated from it.

use gltf::accessor::{DataType, Dimensions};
use std::path::Path;

use crate::error::LoadError;

/// Element count limit for accessors that no buffer backs (zero-filled, sparse only).
const MAX_UNBACKED_ELEMENTS: usize = 1 << 26;

pub struct Buffers<'a> {
    pub file: &'a Path,
    pub data: Vec<Vec<u8>>,
    /// Buffer views stored compressed, decoded (by view index): what accessors read
    /// in place of the view's own bytes.
    pub decoded_views: std::collections::HashMap<usize, Vec<u8>>,
    /// The accessors of the primitive being read whose data came out of a Draco
    /// stream (by accessor index): components, and indices kept whole.
    pub draco_values: std::collections::HashMap<usize, Vec<f32>>,
    pub draco_indices: std::collections::HashMap<usize, Vec<u32>>,
}

fn component_size(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn dims_name(d: Dimensions) -> &'static str {
    match d {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    }
}

#[inline]
fn read_component(bytes: &[u8], t: DataType, normalized: bool) -> f32 {
    match t {
        DataType::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
        DataType::U8 => {
            let v = bytes[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        DataType::I8 => {
            let v = bytes[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U32 => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f32,
    }
}

#[inline]
fn read_uint(bytes: &[u8], t: DataType) -> u32 {
    match t {
        DataType::U8 => bytes[0] as u32,
        DataType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as u32,
        _ => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
    }
}

impl<'a> Buffers<'a> {
    fn err(&self, what: &str, message: String) -> LoadError {
        LoadError::invalid(self.file, what, message)
    }

    /// The bytes of element `0..count` of a view region: (slice, stride), checked.
    fn view_region(
        &self,
        what: &str,
        view: &gltf::buffer::View,
        offset: usize,
        count: usize,
        elem_size: usize,
    ) -> Result<(&[u8], usize), LoadError> {
        let bytes = self.view_data(view)?;
        let stride = view.stride().unwrap_or(elem_size);
        if stride < elem_size {
            return Err(self.err(
                &format!("bufferViews[{}].byteStride", view.index()),
                format!("stride {stride} is smaller than the element size {elem_size}"),
            ));
        }
        if count > 0 {
            let need = (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(elem_size))
                .and_then(|x| x.checked_add(offset));
            match need {
                Some(n) if n <= bytes.len() => {}
                _ => {
                    return Err(self.err(
                        what,
                        format!(
                            "{count} elements of {elem_size} bytes (stride {stride}) at offset {offset} do not fit in bufferView {} of {} bytes",
                            view.index(),
                            bytes.len()
                        ),
                    ))
                }
            }
        }
        Ok((&bytes[offset.min(bytes.len())..], stride))
    }

    /// What a buffer view holds: its decoded bytes where it is stored compressed,
    /// else its bytes in its buffer.
    pub fn view_data(&self, view: &gltf::buffer::View) -> Result<&[u8], LoadError> {
        match self.decoded_views.get(&view.index()) {
            Some(decoded) => Ok(decoded),
            None => self.view_bytes(view),
        }
    }

    /// A buffer view's bytes in its buffer, checked.
    pub fn view_bytes(&self, view: &gltf::buffer::View) -> Result<&[u8], LoadError> {
        let buffer = view.buffer().index();
        let data = &self.data[buffer];
        let view_end = view
            .offset()
            .checked_add(view.length())
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                self.err(
                    &format!("bufferViews[{}]", view.index()),
                    format!(
                        "byteOffset {} + byteLength {} exceeds buffer {} ({} bytes)",
                        view.offset(),
                        view.length(),
                        buffer,
                        data.len()
                    ),
                )
            })?;
        Ok(&data[view.offset()..view_end])
    }

    /// Reads any numeric accessor as f32 components, `dims` per element, with sparse
    /// substitution. `what` is the JSON path used in errors.
    pub fn read_f32(
        &self,
        what: &str,
        acc: &gltf::Accessor,
        allowed: &[Dimensions],
    ) -> Result<(Vec<f32>, usize), LoadError> {
        let dims = acc.dimensions();
        if !allowed.contains(&dims) {
            let names: Vec<_> = allowed.iter().map(|d| dims_name(*d)).collect();
            return Err(self.err(
                what,
                format!(
                    "accessor {} is {}, expected {}",
                    acc.index(),
                    dims_name(dims),
                    names.join(" or ")
                ),
            ));
        }
        let n = dims.multiplicity();
        let t = acc.data_type();
        let cs = component_size(t);
        let count = acc.count();
        if let Some(v) = self.draco_values.get(&acc.index()) {
            // Checked against the accessor's count when decoded.
            return Ok((v.clone(), n));
        }
        let mut out = match acc.view() {
            Some(view) => {
                let (bytes, stride) = self.view_region(what, &view, acc.offset(), count, n * cs)?;
                let mut out = Vec::with_capacity(count * n);
                for i in 0..count {
                    let e = &bytes[i * stride..];
                    for c in 0..n {
                        out.push(read_component(&e[c * cs..], t, acc.normalized()));
                    }
                }
                out
            }
            None => {
                if acc.sparse().is_none() || count > MAX_UNBACKED_ELEMENTS {
                    return Err(self.err(
                        what,
                        format!(
                            "accessor {} has neither a bufferView nor sparse data of a sane size",
                            acc.index()
                        ),
                    ));
                }
                vec![0.0; count * n]
            }
        };
        if let Some(sparse) = acc.sparse() {
            let sc = sparse.count();
            if sc > count {
                return Err(self.err(
                    what,
                    format!("sparse count {sc} exceeds accessor count {count}"),
                ));
            }
            let iv = sparse.indices();
            let it = match iv.index_type() {
                gltf::accessor::sparse::IndexType::U8 => DataType::U8,
                gltf::accessor::sparse::IndexType::U16 => DataType::U16,
                gltf::accessor::sparse::IndexType::U32 => DataType::U32,
            };
            let isz = component_size(it);
            let (ib, istride) = self.view_region(
                &format!("{what}.sparse.indices"),
                &iv.view(),
                iv.offset(),
                sc,
                isz,
            )?;
            let vv = sparse.values();
            let (vb, vstride) = self.view_region(
                &format!("{what}.sparse.values"),
                &vv.view(),
                vv.offset(),
                sc,
                n * cs,
            )?;
            // Sparse index and value views are tightly packed by the specification.
            let istride = if iv.view().stride().is_some() {
                istride
            } else {
                isz
            };
            let vstride = if vv.view().stride().is_some() {
                vstride
            } else {
                n * cs
            };
            for k in 0..sc {
                let idx = read_uint(&ib[k * istride..], it) as usize;
                if idx >= count {
                    return Err(self.err(
                        what,
                        format!("sparse index {idx} out of range (count {count})"),
                    ));
                }
                for c in 0..n {
                    out[idx * n + c] =
                        read_component(&vb[k * vstride + c * cs..], t, acc.normalized());
                }
            }
        }
        Ok((out, n))
    }

    /// Reads an index accessor (unsigned scalar of any width).
    pub fn read_indices(&self, what: &str, acc: &gltf::Accessor) -> Result<Vec<u32>, LoadError> {
        if acc.dimensions() != Dimensions::Scalar {
            return Err(self.err(
                what,
                format!(
                    "accessor {} is {}, expected SCALAR",
                    acc.index(),
                    dims_name(acc.dimensions())
                ),
            ));
        }
        if let Some(v) = self.draco_indices.get(&acc.index()) {
            return Ok(v.clone());
        }
        let t = acc.data_type();
        if !matches!(t, DataType::U8 | DataType::U16 | DataType::U32) {
            return Err(self.err(
                what,
                format!(
                    "accessor {} has component type {t:?}, expected an unsigned integer",
                    acc.index()
                ),
            ));
        }
        if acc.sparse().is_some() || acc.view().is_none() {
            // Rare, but legal: go through the general path.
            let (v, _) = self.read_f32(what, acc, &[Dimensions::Scalar])?;
            return Ok(v.into_iter().map(|x| x as u32).collect());
        }
        let view = acc.view().expect("checked above");
        let cs = component_size(t);
        let (bytes, stride) = self.view_region(what, &view, acc.offset(), acc.count(), cs)?;
        Ok((0..acc.count())
            .map(|i| read_uint(&bytes[i * stride..], t))
            .collect())
    }
}
