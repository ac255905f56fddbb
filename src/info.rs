//! `halfway info`: what a scene contains and what loading it cost.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Duration;

use crate::lights::{Emitter, Lights};
use crate::scene::{Projection, PunctualKind, Scene};

pub fn report(
    scene: &Scene,
    lights: &Lights,
    backend: &str,
    build_time: Duration,
    accel_bytes: Option<usize>,
) -> String {
    let mut s = String::new();
    let g = &scene.geometry;
    let _ = writeln!(s, "scene        {}", scene.source.display());
    let mesh_tris: usize = scene.meshes.iter().map(|m| m.indices.len()).sum();
    let _ = writeln!(
        s,
        "geometry     {} triangles in world space ({} in {} meshes, {} instances), {} vertices",
        scene.triangle_count(),
        mesh_tris,
        scene.meshes.len(),
        scene.instances.len(),
        g.positions.len() as u64 + scene.instanced.world_vertex_count()
    );
    let inst = &scene.instanced;
    if !inst.is_empty() {
        let proto_tris: usize = inst.prototypes.iter().map(|p| p.triangle_count()).sum();
        let mut names: Vec<String> = inst
            .prototype_mesh
            .iter()
            .take(4)
            .map(|&m| format!("'{}'", scene.meshes[m as usize].name))
            .collect();
        if inst.prototype_mesh.len() > 4 {
            names.push("…".into());
        }
        let _ = writeln!(
            s,
            "instancing   {} placements of {} meshes ({}; {} triangles) kept as instances in the acceleration structure, {} triangles copied; {:.1} MB for the instanced meshes and placements (--instancing)",
            inst.placements.len(),
            inst.prototypes.len(),
            names.join(", "),
            proto_tris,
            g.triangle_count(),
            inst.memory_bytes() as f64 / 1e6
        );
    }
    if scene.stats.degenerate_triangles > 0 {
        let _ = writeln!(
            s,
            "             {} degenerate triangles dropped",
            scene.stats.degenerate_triangles
        );
    }
    let st = &scene.stats;
    if st.skinned_meshes + st.morphed_meshes + st.gpu_instanced_nodes > 0 {
        let _ = writeln!(
            s,
            "             {} skinned, {} morphed; {} instances from EXT_mesh_gpu_instancing on {} nodes",
            st.skinned_meshes, st.morphed_meshes, st.gpu_instances, st.gpu_instanced_nodes
        );
    }
    let mut packed = Vec::new();
    if st.meshopt_views > 0 {
        packed.push(format!("{} buffer views by meshopt", st.meshopt_views));
    }
    if st.draco_primitives > 0 {
        packed.push(format!("{} primitives by Draco", st.draco_primitives));
    }
    if st.ktx2_images > 0 {
        packed.push(format!(
            "{} images in KTX2 (Basis Universal)",
            st.ktx2_images
        ));
    }
    if st.webp_images > 0 {
        packed.push(format!("{} images in WebP", st.webp_images));
    }
    if scene
        .extensions_used
        .iter()
        .any(|e| e == "KHR_mesh_quantization")
    {
        packed.push("quantized attributes (KHR_mesh_quantization)".into());
    }
    let _ = writeln!(
        s,
        "compression  {}",
        if packed.is_empty() {
            "none".to_string()
        } else {
            packed.join(", ")
        }
    );
    if scene.animations.is_empty() {
        let _ = writeln!(s, "animations   none");
    }
    for (i, a) in scene.animations.iter().enumerate() {
        let what = match &a.error {
            Some(e) => format!("unusable: {e}"),
            None => format!(
                "{} channels, {:.3} s ({:.3} to {:.3} s)",
                a.channels,
                a.end - a.start,
                a.start,
                a.end
            ),
        };
        let _ = writeln!(s, "animation {i:<3}'{}': {what}", a.name);
    }
    let _ = writeln!(
        s,
        "pose         {}",
        scene
            .pose
            .as_deref()
            .unwrap_or("as the file states it without animation (--frame-time, --animation)")
    );
    if let Some(m) = &scene.geometry.motion {
        let bytes: usize = m.steps.iter().map(|s| s.positions.len() * 40).sum();
        let _ = writeln!(
            s,
            "motion       {} of {} triangles moving over the shutter, posed at {} time steps ({:.1} MB)",
            m.moving_triangles(),
            g.triangle_count(),
            m.steps.len(),
            bytes as f64 / 1e6
        );
    }
    let b = scene.bounds();
    if b.is_empty() {
        let _ = writeln!(s, "bounds       empty");
    } else {
        let _ = writeln!(
            s,
            "bounds       min [{:.4}, {:.4}, {:.4}]  max [{:.4}, {:.4}, {:.4}]",
            b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
        );
    }
    let o = scene.world_offset;
    if o != glam::DVec3::ZERO {
        let _ = writeln!(
            s,
            "             relative to [{}, {}, {}]: the scene lies far from the file's origin and was moved next to it for precision",
            o.x, o.y, o.z
        );
    }
    let mut kinds: BTreeMap<&str, usize> = BTreeMap::new();
    // The default material is counted only where a primitive uses it.
    let used: std::collections::BTreeSet<u32> = g.triangle_material.iter().copied().collect();
    for (i, m) in scene.materials.iter().enumerate() {
        if i + 1 < scene.materials.len() || used.contains(&(i as u32)) {
            *kinds.entry(m.kind()).or_default() += 1;
        }
    }
    let kinds: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
    let alpha_count = |mode| {
        scene
            .materials
            .iter()
            .enumerate()
            .filter(|(i, m)| m.alpha_mode == mode && used.contains(&(*i as u32)))
            .count()
    };
    let (mask, blend) = (
        alpha_count(crate::scene::AlphaMode::Mask),
        alpha_count(crate::scene::AlphaMode::Blend),
    );
    let alpha = if mask + blend > 0 {
        format!("; alpha: {mask} mask, {blend} blend (hit filter installed)")
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "materials    {}{alpha}",
        if kinds.is_empty() {
            "none".into()
        } else {
            kinds.join(", ")
        }
    );
    let _ = writeln!(
        s,
        "textures     {} ({:.1} MiB decoded)",
        scene.textures.len(),
        scene
            .textures
            .iter()
            .map(|t| t.memory_bytes())
            .sum::<usize>() as f64
            / (1 << 20) as f64
    );
    let area = lights
        .emitters
        .iter()
        .filter(|e| matches!(e, Emitter::Triangle { .. }))
        .count();
    let point = scene
        .punctual_lights
        .iter()
        .filter(|l| l.kind == PunctualKind::Point)
        .count();
    let spot = scene
        .punctual_lights
        .iter()
        .filter(|l| matches!(l.kind, PunctualKind::Spot { .. }))
        .count();
    let dir = scene
        .punctual_lights
        .iter()
        .filter(|l| l.kind == PunctualKind::Directional)
        .count();
    let _ = writeln!(
        s,
        "lights       {area} emissive triangles, {point} point, {spot} spot, {dir} directional; emitted power {:.4} W (luminance)",
        lights.total_power
    );
    let _ = writeln!(
        s,
        "environment  {}",
        lights
            .environment
            .as_ref()
            .map_or_else(|| "none".to_string(), |e| e.describe())
    );
    if scene.cameras.is_empty() {
        let _ = writeln!(
            s,
            "cameras      none (the renderer frames the bounding box from +Z)"
        );
    }
    for (i, c) in scene.cameras.iter().enumerate() {
        let p = c.transform.transform_point3a(glam::Vec3A::ZERO);
        let proj = match c.projection {
            Projection::Perspective { yfov, aspect } => format!(
                "perspective, yfov {:.2}°{}",
                yfov.to_degrees(),
                aspect
                    .map(|a| format!(", aspect {a:.3}"))
                    .unwrap_or_default()
            ),
            Projection::Orthographic { xmag, ymag } => {
                format!("orthographic, xmag {xmag}, ymag {ymag}")
            }
        };
        let _ = writeln!(
            s,
            "camera {i:<6}'{}': {proj}, at [{:.3}, {:.3}, {:.3}]",
            c.name, p.x, p.y, p.z
        );
    }
    let _ = writeln!(
        s,
        "extensions   {}",
        if scene.extensions_used.is_empty() {
            "none".into()
        } else {
            scene.extensions_used.join(", ")
        }
    );
    let memory = accel_bytes
        .map(|b| format!(", {:.1} MiB", b as f64 / (1 << 20) as f64))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "backend      {backend}: built in {:.3} s{memory}",
        build_time.as_secs_f64()
    );
    let _ = writeln!(
        s,
        "loading      {:.3} s",
        scene.stats.load_time.as_secs_f64()
    );
    for w in &scene.warnings {
        let _ = writeln!(s, "warning      {w}");
    }
    s
}
