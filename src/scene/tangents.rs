//! MikkTSpace tangents for primitives that have a normal map but no TANGENT attribute,
//! as the glTF specification asks. Input must be de-indexed (one vertex per corner),
//! because MikkTSpace may give a shared vertex different tangents on different faces.

use glam::{Vec2, Vec3, Vec4};

struct Corners<'a> {
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    uvs: &'a [Vec2],
    tangents: &'a mut [Vec4],
}

impl bevy_mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.positions.len() / 3
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[face * 3 + vert].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[face * 3 + vert].to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[face * 3 + vert].to_array()
    }
    fn set_tangent(&mut self, ts: Option<bevy_mikktspace::TangentSpace>, face: usize, vert: usize) {
        if let Some(ts) = ts {
            self.tangents[face * 3 + vert] = Vec4::from_array(ts.tangent_encoded());
        }
    }
}

/// Tangents (xyz, handedness w) for de-indexed triangles. Returns None when MikkTSpace
/// gives up (e.g. every face degenerate in uv space).
pub fn generate(positions: &[Vec3], normals: &[Vec3], uvs: &[Vec2]) -> Option<Vec<Vec4>> {
    debug_assert!(positions.len() % 3 == 0);
    let mut tangents = vec![Vec4::ZERO; positions.len()];
    bevy_mikktspace::generate_tangents(&mut Corners {
        positions,
        normals,
        uvs,
        tangents: &mut tangents,
    })
    .ok()?;
    Some(tangents)
}

#[cfg(test)]
mod tests {
    #[test]
    fn planar_quad_tangent_follows_u() {
        use glam::{Vec2, Vec3};
        let p = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
        ];
        let n = [Vec3::Z; 3];
        let uv = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ];
        let t = super::generate(&p, &n, &uv).unwrap();
        for t in t {
            assert!((t.truncate() - Vec3::X).length() < 1e-4, "{t}");
            assert!(t.w.abs() == 1.0);
        }
    }
}
