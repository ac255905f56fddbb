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
        // MikkTSpace's bitangent follows increasing t, the OpenGL convention of t up the
        // image; glTF's v runs down the image while its normal maps' +Y is up, so the
        // bitangent must follow decreasing v (what Blender's exporter writes).
        let uv = self.uvs[face * 3 + vert];
        [uv.x, 1.0 - uv.y]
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
    debug_assert!(positions.len().is_multiple_of(3));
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
            // v grows along +y here, so image-up (the normal map's +Y) is −y.
            let b = Vec3::Z.cross(t.truncate()) * t.w;
            assert!((b + Vec3::Y).length() < 1e-4, "bitangent {b}");
        }
    }

    /// The tangents Blender's exporter wrote for Suzanne (MikkTSpace in Blender's
    /// v-up convention) are what the loader generates from the same mesh.
    #[test]
    fn generated_tangents_match_blenders_export() {
        use glam::{Vec2, Vec3};
        let path: &str = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/corpus/blender-roundtrip/02_suzanne/02_suzanne.gltf"
        );
        let scene = crate::scene::load(path.as_ref(), &Default::default()).unwrap();
        let mesh = &scene.meshes[0];
        let (pos, nrm) = (&mesh.positions, mesh.normals.as_ref().unwrap());
        let (uv, tan) = (mesh.uv0.as_ref().unwrap(), mesh.tangents.as_ref().unwrap());
        let idx: Vec<usize> = mesh.indices.iter().flatten().map(|&i| i as usize).collect();
        let pick = |i: &usize| (pos[*i], nrm[*i], uv[*i]);
        let corners: Vec<_> = idx.iter().map(pick).collect();
        let p: Vec<Vec3> = corners.iter().map(|c| c.0).collect();
        let n: Vec<Vec3> = corners.iter().map(|c| c.1).collect();
        let u: Vec<Vec2> = corners.iter().map(|c| c.2).collect();
        let ours = super::generate(&p, &n, &u).unwrap();
        let (mut same_sign, mut close) = (0, 0);
        for (k, i) in idx.iter().enumerate() {
            same_sign += (ours[k].w == tan[*i].w) as usize;
            close += (ours[k].truncate().dot(tan[*i].truncate()) > 0.9) as usize;
        }
        let total = idx.len();
        eprintln!("{same_sign}/{total} handedness equal, {close}/{total} tangents within 25°");
        assert!(same_sign as f64 > 0.99 * total as f64);
        assert!(close as f64 > 0.95 * total as f64);
    }
}
