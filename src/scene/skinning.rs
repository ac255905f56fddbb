//! Posing a primitive's vertices: morph targets, then the skin (glTF 2.0 §3.7.2.2 and
//! §3.7.3). Both are applied once at load time for the chosen frame, in double
//! precision, so the renderer sees ordinary triangles.

use glam::{DMat3, DMat4, DVec3, Vec3, Vec4};

/// One morph target's displacements (each the primitive's vertex count long, where
/// present) and its weight.
pub struct Target {
    pub weight: f32,
    pub positions: Option<Vec<Vec3>>,
    pub normals: Option<Vec<Vec3>>,
    pub tangents: Option<Vec<Vec3>>,
}

/// Adds each target's displacements times its weight. Normals come out unit length;
/// tangents are renormalised later, where the mesh is flattened.
pub fn morph(
    positions: &mut [Vec3],
    normals: Option<&mut Vec<Vec3>>,
    tangents: Option<&mut Vec<Vec4>>,
    targets: &[Target],
) {
    let live: Vec<&Target> = targets.iter().filter(|t| t.weight != 0.0).collect();
    if live.is_empty() {
        return;
    }
    // Vertex i of `base` plus the live targets' displacements of one attribute.
    let displaced = |i: usize, base: Vec3, of: fn(&Target) -> &Option<Vec<Vec3>>| {
        let mut d = base.as_dvec3();
        for t in &live {
            if let Some(delta) = of(t) {
                d += delta[i].as_dvec3() * t.weight as f64;
            }
        }
        d.as_vec3()
    };
    for (i, p) in positions.iter_mut().enumerate() {
        *p = displaced(i, *p, |t| &t.positions);
    }
    if let Some(normals) = normals {
        for (i, n) in normals.iter_mut().enumerate() {
            *n = displaced(i, *n, |t| &t.normals).normalize_or_zero();
        }
    }
    if let Some(tangents) = tangents {
        for (i, tan) in tangents.iter_mut().enumerate() {
            *tan = displaced(i, tan.truncate(), |t| &t.tangents).extend(tan.w);
        }
    }
}

/// One JOINTS_n / WEIGHTS_n pair: four joint indices and four weights per vertex.
pub struct Influences {
    pub joints: Vec<[u32; 4]>,
    pub weights: Vec<[f32; 4]>,
}

/// Moves the vertices by the weighted sum of their joints' matrices (each the joint's
/// world transform times its inverse bind matrix): the result is in world space. The
/// normals go by that sum's inverse transpose, the tangents by the sum itself.
/// Joint indices were checked against `joint_matrices` by the caller.
pub fn skin(
    positions: &mut [Vec3],
    normals: Option<&mut Vec<Vec3>>,
    tangents: Option<&mut Vec<Vec4>>,
    sets: &[Influences],
    joint_matrices: &[DMat4],
) {
    let matrices: Vec<DMat4> = (0..positions.len())
        .map(|i| {
            let mut m = DMat4::ZERO;
            for set in sets {
                for (j, w) in set.joints[i].iter().zip(set.weights[i]) {
                    if w != 0.0 {
                        m += joint_matrices[*j as usize] * w as f64;
                    }
                }
            }
            m
        })
        .collect();
    for (p, m) in positions.iter_mut().zip(&matrices) {
        *p = m.transform_point3(p.as_dvec3()).as_vec3();
    }
    if let Some(normals) = normals {
        for (n, m) in normals.iter_mut().zip(&matrices) {
            let m3 = DMat3::from_mat4(*m);
            let det = m3.determinant();
            *n = if det != 0.0 && det.is_finite() {
                (m3.inverse().transpose() * n.as_dvec3())
                    .normalize_or_zero()
                    .as_vec3()
            } else {
                Vec3::ZERO
            };
        }
    }
    if let Some(tangents) = tangents {
        for (t, m) in tangents.iter_mut().zip(&matrices) {
            let v: DVec3 = DMat3::from_mat4(*m) * t.truncate().as_dvec3();
            *t = v.normalize_or_zero().as_vec3().extend(t.w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_weights_average_two_joints() {
        let mut p = vec![Vec3::new(1.0, 0.0, 0.0)];
        let mut n = vec![Vec3::Y];
        let up = DMat4::from_translation(DVec3::new(0.0, 2.0, 0.0));
        let turned = DMat4::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let sets = [Influences {
            joints: vec![[0, 1, 0, 0]],
            weights: vec![[0.5, 0.5, 0.0, 0.0]],
        }];
        skin(&mut p, Some(&mut n), None, &sets, &[up, turned]);
        // (1,2,0)/2 + (0,1,0)/2
        assert!((p[0] - Vec3::new(0.5, 1.5, 0.0)).length() < 1e-6);
        assert!(n[0].is_normalized());
    }

    #[test]
    fn morph_adds_weighted_displacements() {
        let mut p = vec![Vec3::ZERO, Vec3::X];
        let targets = [
            Target {
                weight: 0.25,
                positions: Some(vec![Vec3::Y * 4.0, Vec3::ZERO]),
                normals: None,
                tangents: None,
            },
            Target {
                weight: 0.0,
                positions: Some(vec![Vec3::Z * 100.0; 2]),
                normals: None,
                tangents: None,
            },
        ];
        morph(&mut p, None, None, &targets);
        assert_eq!(p, vec![Vec3::Y, Vec3::X]);
    }
}
