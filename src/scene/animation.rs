//! glTF animations: keyframe channels on node translation, rotation, scale and morph
//! weights, sampled at one time as the specification's Appendix C defines STEP, LINEAR
//! (rotations by spherical interpolation) and CUBICSPLINE (Hermite, rotations
//! renormalised). Before the first keyframe a channel holds its first value, after
//! the last its last.
//!
//! The JSON is read here rather than by the `gltf` crate: files using
//! `KHR_animation_pointer` omit the `node` the crate insists on, and a damaged
//! animation the user did not ask for must not refuse the file.

use std::path::Path;

use glam::{DMat4, DQuat, DVec3};

use crate::error::LoadError;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    Translation,
    Rotation,
    Scale,
    Weights,
}

impl Property {
    fn from_path(path: &str) -> Option<Property> {
        Some(match path {
            "translation" => Property::Translation,
            "rotation" => Property::Rotation,
            "scale" => Property::Scale,
            "weights" => Property::Weights,
            _ => return None,
        })
    }
}

/// One animated property of one node.
#[derive(Clone, Debug)]
pub struct Channel {
    pub node: usize,
    pub property: Property,
    pub interpolation: Interpolation,
    /// Keyframe times in seconds, strictly increasing.
    pub times: Vec<f32>,
    /// `width` values per keyframe; for CUBICSPLINE three groups of `width` per
    /// keyframe: in-tangent, value, out-tangent.
    pub values: Vec<f32>,
    /// Components per value: 3, 4 (a quaternion x, y, z, w) or the number of morph
    /// targets.
    pub width: usize,
}

impl Channel {
    fn key(&self, k: usize) -> &[f32] {
        let w = self.width;
        match self.interpolation {
            Interpolation::CubicSpline => &self.values[(3 * k + 1) * w..(3 * k + 2) * w],
            _ => &self.values[k * w..(k + 1) * w],
        }
    }

    /// The channel's value at time `t` (seconds), `width` components.
    pub fn sample(&self, t: f64) -> Vec<f64> {
        let n = self.times.len();
        let w = self.width;
        let widen = |s: &[f32]| s.iter().map(|&v| v as f64).collect::<Vec<f64>>();
        let last = n - 1;
        // The time is finite (checked where it is parsed).
        if n == 1 || t <= self.times[0] as f64 {
            return self.finish(widen(self.key(0)));
        }
        if t >= self.times[last] as f64 {
            return self.finish(widen(self.key(last)));
        }
        // The keyframe interval [t_k, t_k+1) holding t.
        let k = self.times.partition_point(|&x| x as f64 <= t) - 1;
        let (t0, t1) = (self.times[k] as f64, self.times[k + 1] as f64);
        let td = t1 - t0;
        let u = (t - t0) / td;
        let (a, b) = (self.key(k), self.key(k + 1));
        let out = match self.interpolation {
            Interpolation::Step => widen(a),
            Interpolation::Linear if self.property == Property::Rotation => {
                let q = slerp(quat(a), quat(b), u);
                vec![q.x, q.y, q.z, q.w]
            }
            Interpolation::Linear => (0..w)
                .map(|i| a[i] as f64 * (1.0 - u) + b[i] as f64 * u)
                .collect(),
            Interpolation::CubicSpline => {
                let out_tangent = &self.values[(3 * k + 2) * w..(3 * k + 3) * w];
                let in_tangent = &self.values[(3 * (k + 1)) * w..(3 * (k + 1) + 1) * w];
                let (u2, u3) = (u * u, u * u * u);
                let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h10 = u3 - 2.0 * u2 + u;
                let h01 = -2.0 * u3 + 3.0 * u2;
                let h11 = u3 - u2;
                (0..w)
                    .map(|i| {
                        h00 * a[i] as f64
                            + td * h10 * out_tangent[i] as f64
                            + h01 * b[i] as f64
                            + td * h11 * in_tangent[i] as f64
                    })
                    .collect()
            }
        };
        self.finish(out)
    }

    /// Rotations come out unit length whatever the interpolation gave.
    fn finish(&self, mut v: Vec<f64>) -> Vec<f64> {
        if self.property == Property::Rotation {
            let q = DQuat::from_xyzw(v[0], v[1], v[2], v[3]);
            let q = if q.length_squared() > 0.0 {
                q.normalize()
            } else {
                DQuat::IDENTITY
            };
            v = vec![q.x, q.y, q.z, q.w];
        }
        v
    }
}

/// A unit quaternion from four components (x, y, z, w), the identity for zeros.
pub(super) fn quat(s: &[f32]) -> DQuat {
    let q = DQuat::from_xyzw(s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64);
    if q.length_squared() > 0.0 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    }
}

/// The specification's slerp: along the shorter arc, linear where the two are nearly
/// the same rotation (where sin θ would divide by almost zero).
fn slerp(a: DQuat, b: DQuat, u: f64) -> DQuat {
    let d = a.dot(b);
    let (b, d) = if d < 0.0 { (-b, -d) } else { (b, d) };
    if d > 1.0 - 1e-12 {
        return (a * (1.0 - u) + b * u).normalize();
    }
    let theta = d.min(1.0).acos();
    let s = theta.sin();
    a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s)
}

/// An animation: its channels and the time span its keyframes cover.
#[derive(Clone, Debug)]
pub struct Animation {
    pub name: String,
    pub channels: Vec<Channel>,
    pub start: f64,
    pub end: f64,
}

/// A node's local transform as translation, rotation and scale (what channels
/// replace), with its morph weights where it has any.
#[derive(Clone, Debug)]
pub struct NodePose {
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
    pub weights: Option<Vec<f32>>,
}

impl NodePose {
    pub fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

impl Animation {
    /// Replaces what the channels animate in `poses` (indexed by node) by their values
    /// at time `t`.
    pub fn apply(&self, t: f64, poses: &mut [NodePose]) {
        for c in &self.channels {
            let v = c.sample(t);
            let pose = &mut poses[c.node];
            match c.property {
                Property::Translation => pose.translation = DVec3::new(v[0], v[1], v[2]),
                Property::Rotation => pose.rotation = DQuat::from_xyzw(v[0], v[1], v[2], v[3]),
                Property::Scale => pose.scale = DVec3::new(v[0], v[1], v[2]),
                Property::Weights => {
                    pose.weights = Some(v.iter().map(|&w| w as f32).collect());
                }
            }
        }
    }
}

/// Reads a numeric accessor by index (the JSON path naming it in errors first): its
/// components and their count per element.
pub type ReadAccessor<'r> = dyn FnMut(&str, usize, &[gltf::accessor::Dimensions]) -> Result<(Vec<f32>, usize), LoadError>
    + 'r;

/// Parses `animations[index]` from the file's JSON. `read` reads an accessor by index
/// (the JSON path for errors first); `node_count` and `morph_targets(node)` (the
/// number of morph targets of the node's mesh) check targets. Channels that target
/// no node (`KHR_animation_pointer`) or an unknown path are skipped and counted in
/// the second value.
pub fn parse(
    file: &Path,
    index: usize,
    json: &serde_json::Value,
    read: &mut ReadAccessor,
    node_count: usize,
    morph_targets: &dyn Fn(usize) -> usize,
) -> Result<(Animation, usize), LoadError> {
    use gltf::accessor::Dimensions;
    let at = format!("animations[{index}]");
    let err = |path: String, m: &str| LoadError::invalid(file, path, m);
    let obj = json
        .as_object()
        .ok_or_else(|| err(at.clone(), "is not an object"))?;
    let name = match obj.get("name") {
        Some(serde_json::Value::String(s)) => s.clone(),
        _ => format!("animation {index}"),
    };
    let array = |key: &str| -> Result<&Vec<serde_json::Value>, LoadError> {
        obj.get(key)
            .and_then(|v| v.as_array())
            .ok_or_else(|| err(format!("{at}.{key}"), "missing or not an array"))
    };
    let samplers = array("samplers")?;
    let channels = array("channels")?;
    let uint = |v: Option<&serde_json::Value>, path: String| -> Result<usize, LoadError> {
        v.and_then(|v| v.as_u64())
            .map(|v| v as usize)
            .ok_or_else(|| err(path, "missing or not a non-negative integer"))
    };
    let mut out = Vec::new();
    let mut skipped = 0;
    let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
    for (ci, ch) in channels.iter().enumerate() {
        let cat = format!("{at}.channels[{ci}]");
        let target = ch
            .get("target")
            .ok_or_else(|| err(format!("{cat}.target"), "missing"))?;
        let path = target.get("path").and_then(|p| p.as_str()).unwrap_or("");
        let (Some(property), Some(node)) = (Property::from_path(path), target.get("node")) else {
            skipped += 1;
            continue;
        };
        let node = uint(Some(node), format!("{cat}.target.node"))?;
        if node >= node_count {
            return Err(err(format!("{cat}.target.node"), "index out of range"));
        }
        let si = uint(ch.get("sampler"), format!("{cat}.sampler"))?;
        let sampler = samplers
            .get(si)
            .ok_or_else(|| err(format!("{cat}.sampler"), "index out of range"))?;
        let sat = format!("{at}.samplers[{si}]");
        let interpolation = match sampler.get("interpolation").map(|v| v.as_str()) {
            None | Some(Some("LINEAR")) => Interpolation::Linear,
            Some(Some("STEP")) => Interpolation::Step,
            Some(Some("CUBICSPLINE")) => Interpolation::CubicSpline,
            _ => {
                return Err(err(
                    format!("{sat}.interpolation"),
                    "not LINEAR, STEP or CUBICSPLINE",
                ))
            }
        };
        let input = uint(sampler.get("input"), format!("{sat}.input"))?;
        let output = uint(sampler.get("output"), format!("{sat}.output"))?;
        let (times, _) = read(&format!("{sat}.input"), input, &[Dimensions::Scalar])?;
        if times.is_empty() {
            return Err(err(format!("{sat}.input"), "has no keyframes"));
        }
        if times.iter().any(|t| !t.is_finite()) {
            return Err(err(
                format!("{sat}.input"),
                "a keyframe time is NaN or infinite",
            ));
        }
        if times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(err(
                format!("{sat}.input"),
                "keyframe times are not strictly increasing",
            ));
        }
        let dims: &[Dimensions] = match property {
            Property::Translation | Property::Scale => &[Dimensions::Vec3],
            Property::Rotation => &[Dimensions::Vec4],
            Property::Weights => &[Dimensions::Scalar],
        };
        let (values, _) = read(&format!("{sat}.output"), output, dims)?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("{sat}.output"), "a value is NaN or infinite"));
        }
        let per_key = if interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        let width = match property {
            Property::Translation | Property::Scale => 3,
            Property::Rotation => 4,
            Property::Weights => {
                let targets = morph_targets(node);
                if targets == 0 {
                    return Err(err(
                        format!("{cat}.target"),
                        "animates morph weights of a node whose mesh has no morph targets",
                    ));
                }
                targets
            }
        };
        if values.len() != times.len() * per_key * width {
            return Err(LoadError::invalid(
                file,
                format!("{sat}.output"),
                format!(
                    "has {} components; {} keyframes need {}",
                    values.len(),
                    times.len(),
                    times.len() * per_key * width
                ),
            ));
        }
        start = start.min(times[0] as f64);
        end = end.max(times[times.len() - 1] as f64);
        out.push(Channel {
            node,
            property,
            interpolation,
            times,
            values,
            width,
        });
    }
    if out.is_empty() {
        (start, end) = (0.0, 0.0);
    }
    Ok((
        Animation {
            name,
            channels: out,
            start,
            end,
        },
        skipped,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(
        property: Property,
        interpolation: Interpolation,
        times: &[f32],
        values: &[f32],
        width: usize,
    ) -> Channel {
        Channel {
            node: 0,
            property,
            interpolation,
            times: times.to_vec(),
            values: values.to_vec(),
            width,
        }
    }

    #[test]
    fn linear_step_and_clamping() {
        let c = channel(
            Property::Translation,
            Interpolation::Linear,
            &[1.0, 3.0],
            &[0.0, 0.0, 0.0, 2.0, 4.0, -6.0],
            3,
        );
        assert_eq!(c.sample(0.0), vec![0.0, 0.0, 0.0]);
        assert_eq!(c.sample(2.0), vec![1.0, 2.0, -3.0]);
        assert_eq!(c.sample(9.0), vec![2.0, 4.0, -6.0]);
        let s = Channel {
            interpolation: Interpolation::Step,
            ..c
        };
        assert_eq!(s.sample(2.999), vec![0.0, 0.0, 0.0]);
        assert_eq!(s.sample(3.0), vec![2.0, 4.0, -6.0]);
    }

    #[test]
    fn slerp_follows_the_shorter_arc_at_constant_speed() {
        // 0 and 90 degrees about Z, the second given as its negative (the long way
        // round were it taken literally).
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let c = channel(
            Property::Rotation,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -h, -h],
            4,
        );
        for u in [0.25, 0.5, 0.75] {
            let v = c.sample(u);
            let q = DQuat::from_xyzw(v[0], v[1], v[2], v[3]);
            let angle = 2.0 * q.w.abs().acos();
            assert!(
                (angle - u * std::f64::consts::FRAC_PI_2).abs() < 1e-6,
                "{u}: {angle}"
            );
        }
    }

    #[test]
    fn cubic_spline_is_hermite() {
        // A value 0 → 1 with tangents 0 both ends: smoothstep; with slope 2 out of the
        // first key over an interval of 2 s the curve rises faster early.
        let values = [9.0, 0.0, 0.0, 0.0, 1.0, 9.0];
        let c = channel(
            Property::Weights,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &values,
            1,
        );
        assert!((c.sample(1.0)[0] - 0.5).abs() < 1e-12);
        assert!((c.sample(0.5)[0] - (3.0 * 0.0625 - 2.0 * 0.015625)).abs() < 1e-12);
        let values = [9.0, 0.0, 2.0, 0.0, 1.0, 9.0];
        let c = channel(
            Property::Weights,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &values,
            1,
        );
        // h10(0.5) · td · slope = 0.125 · 2 · 2.
        assert!((c.sample(1.0)[0] - (0.5 + 0.5)).abs() < 1e-12);
        // The in-tangent of the first key and the out-tangent of the last are never read.
        assert_eq!(c.sample(-1.0), vec![0.0]);
        assert_eq!(c.sample(5.0), vec![1.0]);
    }
}
